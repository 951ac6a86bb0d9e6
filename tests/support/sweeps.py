"""Helpers of the sweep tests: child environments, study files, a Dask cluster of real processes."""

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from support import REPO_ROOT

# The dask command line of this environment (a venv's bin/ need not be on PATH).
DASK = shutil.which("dask", path=os.path.dirname(sys.executable)) or shutil.which("dask") or "dask"

SWEEP = REPO_ROOT / "scripts" / "sweep.py"


def subprocess_env():
    """Child environment: no display, the package imported from this checkout."""
    child = dict(os.environ, MPLBACKEND="Agg")
    child["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT / "pysrc"), child.get("PYTHONPATH", "")])
    return child


def sweep_command(*args):
    return [sys.executable, str(SWEEP), *map(str, args)]


def read_rows(path):
    """runs.csv as a list of dicts, without the wall time (the one column that may differ)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    for row in rows:
        row.pop("wall_time_s")
    return rows


def write_study(folder, text, name="study.toml"):
    path = Path(folder) / name
    path.write_text(text)
    return path


class DaskProcesses:
    """``dask scheduler`` and ``dask worker`` started as separate processes on 127.0.0.1."""

    def __init__(self, folder, workers=2):
        self.folder = Path(folder)
        self.scheduler_file = self.folder / "scheduler.json"
        self.procs = []
        self.workers = []
        env = subprocess_env()
        self.procs.append(self._start([DASK, "scheduler", "--host", "127.0.0.1", "--port", "0",
                                       "--no-dashboard", "--scheduler-file", str(self.scheduler_file)],
                                      env, "scheduler"))
        deadline = time.monotonic() + 60
        while not self.scheduler_file.exists():
            if time.monotonic() > deadline or self.procs[0].poll() is not None:
                self.close()
                raise RuntimeError("the Dask scheduler did not start: " + self.log("scheduler"))
            time.sleep(0.1)
        for i in range(workers):
            proc = self._start([DASK, "worker", "--scheduler-file", str(self.scheduler_file),
                                "--nthreads", "1", "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1",
                                "--local-directory", str(self.folder / f"worker-{i}"), "--name", f"w{i}"],
                               env, f"worker-{i}")
            self.procs.append(proc)
            self.workers.append(proc)

    def _start(self, command, env, name):
        log = open(self.folder / f"{name}.log", "w")
        return subprocess.Popen(command, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)

    def log(self, name):
        path = self.folder / f"{name}.log"
        return path.read_text() if path.exists() else ""

    def address(self):
        import json

        return json.loads(self.scheduler_file.read_text())["address"]

    def wait_for_workers(self, count, timeout=90):
        from distributed import Client

        with Client(scheduler_file=str(self.scheduler_file), timeout=30) as client:
            client.wait_for_workers(count, timeout=timeout)

    def close(self):
        for proc in reversed(self.procs):
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGTERM)
        for proc in self.procs:
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
