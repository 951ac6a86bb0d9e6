"""The output folder of a study, the progress lines, re-running one run from its row.

Serial runs only (the executors are compared in test_sweep_dask.py). Expected
values: the summary statistics are recomputed here from runs.csv with numpy;
a re-run of one run must give its row's RMSE exactly (runs are deterministic
given their inputs and seed).
"""

import csv
import json
import subprocess

import numpy as np
import pytest

from support.sweeps import read_rows, subprocess_env, sweep_command, write_study
from softarm.experiments.study_file import parse_study
from softarm.experiments.sweep import rerun, run_study

STUDY = """\
name = "outputs"
seed = 9
repeats = 2
[scenario]
controller = "observer"
reference = "sine"
duration = 1.0
dt = 0.01
comm_step = 0.001
[scenario.rig_chain]
noise_rad = 0.01
[vary]
"gains.Kc" = [40.0, 80.0]
"gains.Lobs" = [1000.0, 3000.0]
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    base = tmp_path_factory.mktemp("outputs")
    study = write_study(base, STUDY)
    proc = subprocess.run(sweep_command(study, "--serial", "--out", base / "out", "--keep-timeseries"),
                          capture_output=True, text=True, env=subprocess_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    return base, proc


def test_progress_goes_to_stderr_and_a_summary_line_to_stdout(folder):
    _, proc = folder
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("sweep.py: 8/8 runs, 0 failed") and "runs/s" in lines[-1]
    assert "8 of 8 runs completed, 0 failed" in proc.stdout and "on serial" in proc.stdout


def test_the_folder_holds_table_copy_summary_plots_and_timeseries(folder):
    base, _ = folder
    out = base / "out"
    rows = read_rows(out / "runs.csv")
    with open(out / "runs.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header == ["run", "gains.Kc", "gains.Lobs", "repeat", "seed", "status", "rmse", "iae", "max_abs_error",
                      "settling_time", "ss_error", "steps", "wall_time_s", "message"]
    assert [int(r["run"]) for r in rows] == list(range(8))
    assert (out / "study.toml").read_text() == STUDY
    assert json.loads((out / "runs.json").read_text())["rows"][3]["rmse"] == float(rows[3]["rmse"])
    summary = json.loads((out / "summary.json").read_text())
    rmse = np.array([float(r["rmse"]) for r in rows])
    assert summary["metrics"]["rmse"]["mean"] == pytest.approx(rmse.mean(), rel=1e-12)
    assert summary["metrics"]["rmse"]["std"] == pytest.approx(rmse.std(ddof=1), rel=1e-12)
    assert summary["metrics"]["rmse"]["p50"] == pytest.approx(np.median(rmse), rel=1e-12)
    kc40 = rmse[[r["gains.Kc"] == "40.0" for r in rows]]
    assert summary["by_input"]["gains.Kc"]["40.0"]["rmse"]["mean"] == pytest.approx(kc40.mean(), rel=1e-12)
    plots = sorted(p.name for p in (out / "plots").iterdir())
    for name in ("rmse_vs_gains_Kc.png", "rmse_vs_gains_Lobs.png", "rmse_map.png", "worst_runs.png"):
        assert name in plots
    series = sorted((out / "timeseries").iterdir())
    assert len(series) == 8
    data = np.genfromtxt(series[5], delimiter=",", names=True)
    assert len(data) == 101  # 1 s at the 100 Hz control rate
    assert "q_true" in data.dtype.names  # the rig chain's true angle, which the metrics use
    error = data["q_ref"] - data["q_true"]
    assert np.sqrt(np.mean(error ** 2)) == pytest.approx(float(rows[5]["rmse"]), rel=1e-12)


def test_runs_parquet_holds_the_same_rows(folder):
    # Written when pyarrow is installed (the test extra installs it).
    pq = pytest.importorskip("pyarrow.parquet")
    base, _ = folder
    out = base / "out"
    table = pq.read_table(out / "runs.parquet").to_pylist()
    rows = json.loads((out / "runs.json").read_text())["rows"]
    assert len(table) == len(rows) == 8
    for written, row in zip(table, rows):
        assert written["run"] == row["run"] and written["status"] == row["status"]
        assert written["rmse"] == row["rmse"]  # bit for bit: both hold the run's float
        assert written["gains.Kc"] == row["gains.Kc"]


def test_one_run_is_re_run_alone_from_its_row(folder, tmp_path):
    base, _ = folder
    rows = read_rows(base / "out" / "runs.csv")
    study = parse_study(STUDY)
    result, meta, files = rerun(study, 6, tmp_path / "run-6", plots=False)
    data = result.data
    rmse = float(np.sqrt(np.mean((data["q_ref"] - data["q_true"]) ** 2)))
    assert rmse == float(rows[6]["rmse"])  # bitwise: same inputs, same seed
    assert meta["run"]["seed"] == int(rows[6]["seed"])
    proc = subprocess.run(sweep_command(base / "study.toml", "--run", "6", "--out", tmp_path, "--json",
                                        "--no-plots"),
                          capture_output=True, text=True, env=subprocess_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "run-6" / "timeseries.csv").is_file()


def test_run_study_without_a_folder_returns_the_table_and_writes_nothing(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    table = run_study(parse_study(STUDY.replace("repeats = 2", "repeats = 1")), serial=True)
    assert len(table) == 4 and table.complete and table.executor == "serial"
    assert table.column("run") == [0, 1, 2, 3]
    assert list(tmp_path.iterdir()) == []
