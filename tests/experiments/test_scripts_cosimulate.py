"""scripts/cosimulate.py: the interface relied on outside the project."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

from softarm.paths import plant_fmu
from support import REPO_ROOT
from softarm.experiments.cosim import main

SCRIPT = REPO_ROOT / "scripts" / "cosimulate.py"


@pytest.fixture(autouse=True)
def headless(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


def run_script(*args, cwd):
    return subprocess.run([sys.executable, str(SCRIPT), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def test_json_summary_and_result_files(tmp_path, capsys):
    code = main(["--controller", "observer", "--reference", "sine", "--duration", "2",
                 "--out", str(tmp_path / "r"), "--json"])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads(out)  # exactly one JSON object on stdout
    for key in ("rmse", "iae", "max_abs_error", "steps", "wall_time_s"):
        assert isinstance(summary[key], (int, float)), key
    assert summary["steps"] == 2000
    data = read_csv(tmp_path / "r" / "timeseries.csv")
    assert len(data) == 2001
    # RMSE recomputed from the written file (metrics.py: over every sample).
    assert summary["rmse"] == pytest.approx(np.sqrt(np.mean(data["error"] ** 2)), rel=1e-12)
    meta = json.loads((tmp_path / "r" / "metadata.json").read_text())
    assert meta["plant"]["fmu_sha256"] and meta["controller"]["Kc"] == 80.0
    assert (tmp_path / "r" / "plots" / "run.png").is_file()
    assert not (tmp_path / "r" / "live.csv").exists()


def test_zero_order_hold_with_smaller_communication_step(tmp_path, capsys):
    code = main(["--controller", "observer", "--reference", "sine", "--duration", "2", "--dt", "0.002",
                 "--comm-step", "0.0005", "--out", str(tmp_path), "--json", "--no-plots"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 0 and summary["steps"] == 4000
    data = read_csv(tmp_path / "timeseries.csv")
    # u changes only every 4 communication steps (2 ms hold over 0.5 ms steps).
    changes = np.flatnonzero(np.diff(data["u"]) != 0) + 1
    assert len(changes) > 900 and np.all(changes % 4 == 0)
    # Over the first 2 s (start-up transient included) the 1 kHz run measures
    # RMSE 0.00087 rad and this 500 Hz one 0.00098: the slower hold costs little.
    assert 0.0005 < summary["rmse"] < 0.0015


def test_plant_override_keeps_controller_nominal(tmp_path, capsys):
    code = main(["--controller", "adaptive", "--reference", "step", "--duration", "1",
                 "--plant", "A=0.075", "--plant", "n=2", "--tip-load-g", "5",
                 "--out", str(tmp_path), "--json", "--no-plots"])
    assert code == 0
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["plant"]["overrides"] == {"A": 0.075, "n": 2.0}
    assert meta["plant"]["inputs"]["F_tip_x"] == pytest.approx(0.005 * 9.81)
    assert meta["controller"]["params"]["A"] == 0.15  # nominal, docs/model.md section 1
    assert meta["controller"]["params"]["n"] == 3.0


BAD_INPUTS = [
    (["--controller", "pid", "--reference", "sine"], "invalid choice: 'pid'"),
    (["--controller", "observer", "--reference", "ramp"], "invalid choice: 'ramp'"),
    (["--controller", "observer", "--reference", "sine", "--plant", "A"], "malformed --plant pair 'A'"),
    (["--controller", "observer", "--reference", "sine", "--plant", "=3"], "malformed --plant pair"),
    (["--controller", "observer", "--reference", "sine", "--plant", "Q=1"], "valid parameters: A, D"),
    (["--controller", "observer", "--reference", "sine", "--plant", "A=abc"], "'A' (Real)"),
    (["--controller", "observer", "--reference", "sine", "--duration", "-1"], "duration: must be > 0 [s], not -1"),
    (["--controller", "observer", "--reference", "sine", "--dt", "0"], "dt: must be > 0 [s], not 0"),
    (["--controller", "observer", "--reference", "sine", "--duration", "0.1", "--dt", "0.5"],
     "dt: 0.5 s is longer than duration = 0.1 s"),
    (["--controller", "observer", "--reference", "sine", "--record-every", "0"], "record_every: must be >= 1"),
    (["--controller", "observer", "--reference", "sine", "--gain", "Kc=-80"], "Kc must be finite and > 0"),
    (["--controller", "adaptive", "--reference", "sine", "--gain", "Kc=80"], "not ['Kc']"),
    (["--controller", "observer", "--reference", "sine", "--tip-load-g", "-5"], "tip_load_g: must be >= 0 [g]"),
    (["--controller", "observer", "--reference", "step", "--frequency", "2"], "sine reference only"),
    (["--controller", "observer", "--reference", "sine", "--duration", "x"], "invalid float value"),
    (["--controller", "observer", "--reference", "sine", "--fmu", "missing.fmu"], "FMU not found"),
    (["--controller", "observer", "--reference", "sine", "--plant", "D=-1"], "D must be > 0"),
    (["--controller", "observer", "--reference", "sine", "--dt", "0.0015", "--comm-step", "0.001"],
     "whole multiple"),
]


@pytest.mark.parametrize("argv, message", BAD_INPUTS, ids=[m for _, m in BAD_INPUTS])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as exited:
        code = main(argv + ["--out", str(tmp_path / "out")])
        raise SystemExit(code)
    err = capsys.readouterr().err
    assert exited.value.code == 2
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "timeseries.csv").exists()


def test_corrupt_fmu_subprocess_no_traceback(tmp_path):
    bad = tmp_path / "corrupt.fmu"
    bad.write_bytes(plant_fmu(2).read_bytes()[:500])  # truncated zip
    done = run_script("--controller", "observer", "--reference", "sine", "--fmu", str(bad), cwd=tmp_path)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "cannot read FMU" in done.stderr and len(done.stderr.strip().splitlines()) == 1


def test_plant_failure_mid_run_writes_partial_results(tmp_path):
    # gamma > beta with z0 outside the Bouc-Wen bound makes the plant blow up
    # (see test_plant_fmu.py).
    done = run_script("--controller", "observer", "--reference", "sine", "--plant", "beta=0",
                      "--plant", "gamma=100", "--plant", "z0=-0.5",
                      "--out", "r", "--json", "--no-plots", cwd=tmp_path)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    summary = json.loads(done.stdout)
    assert summary["stop_reason"] == "plant_error" and 0 < summary["fault_time"] < 1
    assert f"t = {summary['fault_time']:.6g} s" in done.stderr
    data = read_csv(tmp_path / "r" / "timeseries.csv")
    # Rows for the samples at steps 0..steps (the failing step adds none).
    assert len(data) == summary["steps"] + 1 > 1
    assert np.all(np.isfinite(data["q"]))
    meta = json.loads((tmp_path / "r" / "metadata.json").read_text())
    assert meta["stop_reason"] == "plant_error"


def test_sigint_writes_what_was_recorded(tmp_path):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen([sys.executable, str(SCRIPT), "--controller", "observer", "--reference",
                             "sine", "--duration", "100000", "--record-every", "10", "--out", "r", "--no-plots"],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        _interrupt_and_check(proc, tmp_path)
    finally:
        if proc.poll() is None:  # never leave a long run behind when the test fails
            proc.kill()
            proc.communicate()


def _interrupt_and_check(proc, tmp_path):
    live = tmp_path / "r" / "live.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (live.exists() and len(live.read_bytes()) > 10000):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    data = read_csv(tmp_path / "r" / "timeseries.csv")
    assert len(data) > 100 and np.all(np.diff(data["time"]) > 0)
    meta = json.loads((tmp_path / "r" / "metadata.json").read_text())
    # The interrupt may land between recording a row and counting its step.
    assert meta["stop_reason"] == "interrupted" and abs(len(data) - (meta["steps"] // 10 + 1)) <= 1


def test_help_lists_the_interface(tmp_path):
    done = run_script("--help", cwd=tmp_path)
    assert done.returncode == 0
    for flag in ("--controller", "--reference", "--amplitude", "--frequency", "--duration", "--dt",
                 "--plant", "--tip-load-g", "--fmu", "--out", "--json"):
        assert flag in done.stdout
