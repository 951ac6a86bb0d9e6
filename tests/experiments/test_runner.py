"""The one experiment runner and the command line on top of it, tried as a new user would."""

import json
import os
import signal
import stat
import subprocess
import sys
import time

import numpy as np
import pytest
from fmpy.util import read_csv

from softarm.errors import ProblemsError
from softarm.experiments import cost, output, runner, validity
from softarm.experiments.cosim import main
from softarm.experiments.cost import estimate_cost
from softarm.experiments.runner import run_scenario_outcome
from softarm.experiments.scenario import Scenario
from support import REPO_ROOT

SCRIPT = REPO_ROOT / "scripts" / "cosimulate.py"


@pytest.fixture(autouse=True)
def headless(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


def test_a_long_run_states_its_cost_and_reports_progress(tmp_path, monkeypatch):
    monkeypatch.setattr(cost, "PROGRESS_EVERY_S", 0.0)
    monkeypatch.setattr(runner, "PROGRESS_AFTER_S", -1.0)  # this 1 s run counts as a long one
    lines = []
    outcome = run_scenario_outcome(Scenario(duration=1.0), out_dir=tmp_path, plots=False, report=lines.append)
    assert outcome.result.completed
    # 1000 steps of 1 ms, rows = steps + the first sample (+1 spare in the estimate).
    assert lines[0].startswith("running 1000 steps, about ") and "1002 rows" in lines[0]
    progress = [line for line in lines if line.lstrip().startswith("t = ")]
    assert progress and "%" in progress[-1] and "left" in progress[-1]
    assert outcome.metadata["cost"]["steps"] == 1000


def test_cost_estimate_counts_memory_and_file_size():
    estimate = estimate_cost(steps=1_000_000, columns=8, record_every=10)
    assert estimate.rows == 100_002
    assert estimate.memory_bytes == estimate.rows * 8 * cost.BYTES_PER_VALUE_IN_MEMORY
    assert estimate.csv_bytes == estimate.rows * 8 * cost.BYTES_PER_VALUE_IN_CSV


def test_a_run_that_cannot_fit_is_refused_before_anything_is_written(tmp_path):
    # 1e6 s at 1 kHz: 1e9 rows, about 128 GB in memory (16 bytes a value, 8 columns).
    with pytest.raises(ProblemsError) as info:
        run_scenario_outcome(Scenario(duration=1e6), out_dir=tmp_path / "big")
    text = str(info.value)
    assert "would not fit" in text and "--record-every" in text
    assert not (tmp_path / "big").exists()


def test_record_every_keeps_one_row_in_n_and_the_last(tmp_path, capsys):
    code = main(["--controller", "observer", "--reference", "sine", "--duration", "1", "--record-every", "10",
                 "--out", str(tmp_path), "--json", "--no-plots"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    data = read_csv(tmp_path / "timeseries.csv")
    # Rows at t = 0, 0.01, ..., 1.0: every 10th of the 1001 samples.
    assert len(data) == 101 == summary["samples"]
    np.testing.assert_allclose(data["time"], np.arange(101) * 0.01, rtol=0, atol=1e-12)


def test_out_that_is_a_file_is_one_line_and_exit_2(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("keep me")
    for out in (str(target), os.devnull):
        assert main(["--controller", "observer", "--reference", "sine", "--out", out]) == 2
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "exists and is not a folder" in err
    assert target.read_text() == "keep me"


def test_rerun_replaces_the_earlier_outputs(tmp_path, capsys):
    args = ["--controller", "observer", "--reference", "sine", "--duration", "0.5", "--out", str(tmp_path)]
    assert main(args) == 0 and (tmp_path / "plots" / "run.png").is_file()
    (tmp_path / "notes.txt").write_text("mine")
    assert main(args + ["--no-plots"]) == 0
    assert not (tmp_path / "plots").exists()  # no stale plot beside the new time series
    assert (tmp_path / "notes.txt").read_text() == "mine"  # only the run's own outputs are touched


def test_result_files_are_readable_by_group_and_others(tmp_path):
    run_scenario_outcome(Scenario(duration=0.5), out_dir=tmp_path)
    for path in [tmp_path / "timeseries.csv", tmp_path / "metadata.json", tmp_path / "plots" / "run.png"]:
        mode = stat.S_IMODE(path.stat().st_mode)
        assert mode & 0o044 == 0o044 & ~_umask(), (path, oct(mode))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_metadata_records_typed_overrides_and_the_commit(tmp_path, capsys):
    assert main(["--controller", "observer", "--reference", "sine", "--duration", "0.5", "--plant", "n=2",
                 "--plant", "symmetricStiffness=true", "--out", str(tmp_path), "--no-plots"]) == 0
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["scenario"]["plant"] == {"n": 2.0, "symmetricStiffness": True}
    assert meta["status"] == "completed" and meta["time_series"] == "timeseries.csv"
    commit = meta["versions"].get("git_commit")
    head = subprocess.run(["git", "-C", str(REPO_ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:
        assert commit.split("-")[0] == head.stdout.strip()


def test_leaving_the_valid_range_is_flagged(tmp_path):
    # A 1.5 rad sine asks for angles beyond the 1.2 rad where M, G and K hold (docs/model.md section 1).
    outcome = run_scenario_outcome(Scenario(duration=3.0, amplitude=1.5), out_dir=tmp_path)
    assert any("outside [-1.2, 1.2] rad" in w for w in outcome.warnings)
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["warnings"] == outcome.warnings
    assert "left the model's valid range" in output.full_title("t", outcome.result, outcome.warnings)


def test_a_too_slow_controller_is_warned_about_before_the_run(tmp_path):
    # Adaptive baseline, simulation tuning: F/M + lam_a = 166 1/s; at 50 Hz the sampled loop diverges
    # (measured: stable at dt = 10 ms, divergent at 20 ms).
    lines = []
    outcome = run_scenario_outcome(Scenario(controller="adaptive", duration=0.2, dt=0.02), out_dir=tmp_path,
                                   plots=False, report=lines.append)
    warned = [line for line in lines if line.startswith("warning: ")]
    assert warned and "bandwidth * dt = 3.3" in warned[0]
    assert not any(line.startswith("running ") for line in lines)  # a short run states no cost
    assert outcome.announced == 1
    from softarm.control import make_controller

    assert validity.sample_rate_warnings(make_controller("observer", dt=0.001)) == []


def test_a_duration_off_the_step_grid_is_warned_about(tmp_path):
    outcome = run_scenario_outcome(Scenario(duration=0.1005), out_dir=tmp_path, plots=False)
    assert any("not a whole number of 0.001 s steps: running 100 steps" in w for w in outcome.warnings)


@pytest.fixture
def started():
    """Start a long run; whatever happens in the test, it is not left running."""
    procs = []

    def start(tmp_path, *extra):
        procs.append(_start(tmp_path, *extra))
        return procs[-1]

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _start(tmp_path, *extra):
    return subprocess.Popen([sys.executable, str(SCRIPT), "--controller", "observer", "--reference", "sine",
                             "--duration", "100000", "--record-every", "5", "--out", "r", *extra],
                            cwd=tmp_path, env={**os.environ, "MPLBACKEND": "Agg"}, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for_rows(tmp_path, proc, size=200_000):
    live = tmp_path / "r" / "live.csv"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (live.exists() and live.stat().st_size > size):
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)


def _check_complete(folder, meta_status="interrupted"):
    data = read_csv(folder / "timeseries.csv")
    assert len(data) > 100 and np.all(np.diff(data["time"]) > 0) and np.all(np.isfinite(data["q"]))
    meta = json.loads((folder / "metadata.json").read_text())
    assert meta["stop_reason"] == meta_status == meta["status"]
    return data, meta


def test_sigterm_stops_and_saves_like_ctrl_c(tmp_path, started):
    proc = started(tmp_path, "--no-plots")
    _wait_for_rows(tmp_path, proc)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted at t = " in err and "saving the results" in err and "Traceback" not in err
    _check_complete(tmp_path / "r")


def test_a_second_ctrl_c_while_saving_still_leaves_the_time_series_and_metadata(tmp_path, started):
    proc = started(tmp_path)
    _wait_for_rows(tmp_path, proc, size=2_000_000)
    proc.send_signal(signal.SIGINT)
    # Wait for the "saving" line, then interrupt again while the results are written.
    line = ""
    deadline = time.monotonic() + 60
    while "saving the results" not in line and time.monotonic() < deadline:
        line = proc.stderr.readline()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "timeseries.csv" in err
    data, meta = _check_complete(tmp_path / "r")
    assert abs(len(data) - (meta["steps"] // 5 + 1)) <= 2  # every 5th step, and the last one
    assert not (tmp_path / "r" / "live.csv").exists()
