"""Every command: a console entry point, a thin script, and --help that lists its exit codes."""

import importlib
import re
import subprocess
import sys

import pytest

from softarm.errors import EXIT_CODES
from support import REPO_ROOT
from softarm.tomlcompat import tomllib

ENTRY_POINTS = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]["scripts"]


@pytest.mark.parametrize("command", sorted(ENTRY_POINTS))
def test_help_lists_the_exit_codes(command, capsys):
    module, _, function = ENTRY_POINTS[command].partition(":")
    main = getattr(importlib.import_module(module), function)
    with pytest.raises(SystemExit) as exited:
        main(["--help"])
    assert exited.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "Exit codes: 0 completed" in text
    for code in map(int, re.findall(r"(\d+) [a-z]", text.split("Exit codes:")[1])):
        assert code in EXIT_CODES or code == 1, code  # 1 of build-fmus --check: stale FMUs


def test_each_script_is_a_thin_wrapper_of_an_entry_point():
    targets = {value.partition(":")[0] for value in ENTRY_POINTS.values()}
    for script in sorted((REPO_ROOT / "scripts").glob("*.py")):
        text = script.read_text()
        assert len(text.splitlines()) <= 20, script
        assert any(f"from {t} import" in text for t in targets), script


def test_the_emulator_runs_as_a_module():
    done = subprocess.run([sys.executable, "-m", "softarm.emulator", "--help"], capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 0 and "Exit codes:" in done.stdout
