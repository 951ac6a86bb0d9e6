"""Helpers for the exporter tests: small Modelica libraries written on the fly.

``MiniLib`` (in this folder) exercises the features the exporter must get
right; :func:`write_library` writes one-off libraries for the error cases.
"""

import os
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
MINILIB = HERE / "MiniLib"


def write_library(folder: Path, name: str, body: str) -> Path:
    """Write ``package <name> ... end <name>;`` with ``body`` and return its folder."""
    library = Path(folder) / name
    library.mkdir(parents=True, exist_ok=True)
    (library / "package.mo").write_text(f"package {name}\n{body}\nend {name};\n")
    return library


@pytest.fixture(scope="module", autouse=True)
def pymoca_cache(tmp_path_factory):
    """Point pymoca's parse cache (XDG_CACHE_HOME) at a temporary folder."""
    old = os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(tmp_path_factory.mktemp("xdg-cache"))
    yield
    if old is None:
        os.environ.pop("XDG_CACHE_HOME", None)
    else:
        os.environ["XDG_CACHE_HOME"] = old
