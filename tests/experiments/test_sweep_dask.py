"""Studies on real Dask clusters (no mocks): an in-test LocalCluster, and a scheduler
plus two workers started with the ``dask`` command line on 127.0.0.1.

The reference is always the in-process (``--serial``) run of the same study:
rows must be equal value for value (floats compared as written, ``repr``:
every bit), except ``wall_time_s``.
"""

import json
import os
import signal
import subprocess
import time

import pytest

from support.sweeps import DaskProcesses, read_rows, subprocess_env, sweep_command, write_study
from softarm.experiments.study_file import parse_study
from softarm.experiments.sweep import run_study

pytestmark = pytest.mark.slow

# Short runs with both kinds of row: the rig chain with noise (seeds matter),
# and a lateral tip load that throws the arm past the angle limit at once.
MIXED = """\
name = "mixed"
seed = 3
repeats = 2
angle_limit = 1.5
[scenario]
controller = "observer"
reference = "sine"
duration = 1.0
dt = 0.01
comm_step = 0.001
[scenario.rig_chain]
tracker_hz = 40.0
noise_rad = 0.01
[vary]
"gains.Kc" = [80.0, 160.0]
"tip_load_g" = [0.0, 40.0]
"""

# Longer runs (about 0.1 s of wall time each), for interrupting mid-study.
LONG = """\
name = "long"
seed = 11
repeats = 3
[scenario]
controller = "observer"
reference = "sine"
duration = 8.0
[vary]
"plant.A" = [0.1, 0.15, 0.2, 0.25]
"plant.n" = [2.0, 3.0]
"""


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    """Serial runs of both studies: the rows every executor must reproduce."""
    folder = tmp_path_factory.mktemp("serial")
    out = {}
    for name, text in (("mixed", MIXED), ("long", LONG)):
        run_study(parse_study(text, source=f"{name}.toml"), serial=True, out_dir=folder / name, plots=False)
        out[name] = read_rows(folder / name / "runs.csv")
    return out


def test_the_serial_reference_has_every_kind_of_row(references):
    rows = references["mixed"]
    assert [int(r["run"]) for r in rows] == list(range(8))
    statuses = {(r["tip_load_g"], r["status"]) for r in rows}
    assert statuses == {("0.0", "completed"), ("40.0", "angle_limit")}
    assert all("beyond the angle limit 1.5 rad" in r["message"] for r in rows if r["status"] == "angle_limit")
    # Repeats differ (their seeds set the tracker noise), so the comparisons below can fail.
    done = [r for r in rows if r["status"] == "completed" and r["gains.Kc"] == "80.0"]
    assert len(done) == 2 and done[0]["rmse"] != done[1]["rmse"] and done[0]["seed"] != done[1]["seed"]


def test_a_local_cluster_gives_the_serial_rows(references, tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        table = run_study(parse_study(MIXED, source="mixed.toml"), client=client, out_dir=tmp_path / "out",
                          plots=False)
        address = client.scheduler.address
    assert table.executor == address and table.workers == 2
    assert read_rows(tmp_path / "out" / "runs.csv") == references["mixed"]
    assert [r["run"] for r in json.loads((tmp_path / "out" / "runs.json").read_text())["rows"]] == list(range(8))


def test_the_embedded_cluster_of_the_command_line(references, tmp_path):
    study = write_study(tmp_path, MIXED)
    proc = subprocess.run(sweep_command(study, "--workers", "2", "--out", tmp_path / "out", "--json", "--no-plots"),
                          capture_output=True, text=True, env=subprocess_env(), timeout=300)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["executor"] == "local" and report["workers"] == 2
    assert (report["runs"], report["completed"], report["failed"]) == (8, 4, 4)
    assert set(report["metrics"]["rmse"]) == {"mean", "std", "min", "max"}
    assert proc.stderr == ""  # quiet with --json
    assert read_rows(tmp_path / "out" / "runs.csv") == references["mixed"]


def test_a_remote_scheduler_gives_the_serial_rows_and_survives_a_killed_worker(references, tmp_path):
    mixed = write_study(tmp_path, MIXED, "mixed.toml")
    long = write_study(tmp_path, LONG, "long.toml")
    with DaskProcesses(tmp_path, workers=2) as cluster:
        cluster.wait_for_workers(2)
        address = cluster.address()
        assert address.startswith("tcp://127.0.0.1:")
        proc = subprocess.run(sweep_command(mixed, "--scheduler", address, "--out", tmp_path / "mixed", "--json",
                                            "--no-plots"),
                              capture_output=True, text=True, env=subprocess_env(), timeout=300)
        assert proc.returncode == 0, proc.stderr
        assert json.loads(proc.stdout)["executor"] == address
        assert read_rows(tmp_path / "mixed" / "runs.csv") == references["mixed"]

        # Kill one worker (its whole process group: nanny and worker) once a few rows are in.
        runs_csv = tmp_path / "long" / "runs.csv"
        sweep = subprocess.Popen(sweep_command(long, "--scheduler", cluster.scheduler_file, "--out",
                                               tmp_path / "long", "--no-plots"),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env())
        try:
            deadline = time.monotonic() + 120
            while (not runs_csv.exists() or len(runs_csv.read_text().splitlines()) < 4) and sweep.poll() is None:
                assert time.monotonic() < deadline, "no rows appeared"
                time.sleep(0.05)
            rows_at_kill = len(runs_csv.read_text().splitlines()) - 1
            os.killpg(cluster.workers[0].pid, signal.SIGKILL)
            out, err = sweep.communicate(timeout=300)
        finally:
            if sweep.poll() is None:
                sweep.kill()
    assert sweep.returncode == 0, err
    assert rows_at_kill < 24, "the study ended before the kill: make the runs longer"
    rows = read_rows(runs_csv)
    assert sorted(int(r["run"]) for r in rows) == list(range(24))  # none lost, none doubled
    assert rows == references["long"]


def test_sigint_keeps_finished_rows_and_resume_completes_them(references, tmp_path):
    study = write_study(tmp_path, LONG)
    out = tmp_path / "out"
    runs_csv = out / "runs.csv"
    proc = subprocess.Popen(sweep_command(study, "--serial", "--out", out, "--no-plots"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env())
    try:
        deadline = time.monotonic() + 120
        while (not runs_csv.exists() or len(runs_csv.read_text().splitlines()) < 4) and proc.poll() is None:
            assert time.monotonic() < deadline, "no rows appeared"
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    kept = read_rows(runs_csv)
    assert 3 <= len(kept) < 24 and "--resume runs the rest" in err
    reference = {r["run"]: r for r in references["long"]}
    assert all(reference[r["run"]] == r for r in kept)  # every kept row is a finished, correct one

    # Without --resume the folder is refused (nothing is overwritten) ...
    again = subprocess.run(sweep_command(study, "--serial", "--out", out), capture_output=True, text=True,
                           env=subprocess_env(), timeout=120)
    assert again.returncode == 2 and "use --resume" in again.stderr
    # ... with another study it is refused too ...
    other = write_study(tmp_path, LONG.replace("seed = 11", "seed = 12"), "other.toml")
    wrong = subprocess.run(sweep_command(other, "--serial", "--out", out, "--resume"), capture_output=True,
                           text=True, env=subprocess_env(), timeout=120)
    assert wrong.returncode == 2 and "different study" in wrong.stderr
    # ... and --resume runs only the rest: the final table equals the uninterrupted run.
    resumed = subprocess.run(sweep_command(study, "--workers", "2", "--out", out, "--resume", "--json", "--no-plots"),
                             capture_output=True, text=True, env=subprocess_env(), timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    report = json.loads(resumed.stdout)
    assert report["completed"] == 24 and report["executed"] == 24 - len(kept)
    assert read_rows(runs_csv) == references["long"]
