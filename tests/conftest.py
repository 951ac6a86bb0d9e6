"""Shared pytest options: tests marked ``hardware`` need the real rig.

They are skipped unless ``--hardware`` is given (the marker itself is declared
in pyproject.toml).
"""

import pytest


def pytest_addoption(parser):
    parser.addoption("--hardware", action="store_true", default=False,
                     help="run tests that need the real rig (pressure controller and NDI Aurora)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--hardware"):
        return
    skip = pytest.mark.skip(reason="needs the real rig; run with --hardware")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)
