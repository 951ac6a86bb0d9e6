"""Running ``scripts/hil_experiment.py --emulator`` from the end-to-end tests, and reading its output."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from support import REPO_ROOT
from softarm.emulator.faults import read_event_log

HIL_SCRIPT = REPO_ROOT / "scripts" / "hil_experiment.py"
FAST_START_TOML = """
# Test rig configuration: the example's defaults, a shorter rest-pose capture.
[ports]
pressure_port = "set-by-the-emulator"
tracker_port = "set-by-the-emulator"

[calibration]
rest_pose_samples = 10
"""


def env():
    """Child environment: no display, and the package imported from this checkout."""
    child = dict(os.environ, MPLBACKEND="Agg")
    child["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT / "pysrc"), child.get("PYTHONPATH", "")])
    return child


def hil_command(out_dir, *args, config=None):
    command = [sys.executable, str(HIL_SCRIPT), "--emulator", "--realtime", "--json", "--no-plots",
               "--out", str(out_dir), *args]
    if config is not None:
        command += ["--config", str(config)]
    return command


HOST_STALL_MS = 40.0
"""A host period this much late means the machine froze the loop (not the code under test)."""


def run_hil(out_dir, *args, config=None, timeout=120):
    """Run the HIL script to the end; return (CompletedProcess, summary dict or None).

    This virtual machine sometimes freezes a process for 40-120 ms (a bare
    Python sleep loop, alone on the machine, measured 84 ms within 2 min),
    longer than the acknowledgement timeout and the device watchdog. The rig
    then faults and vents, which is the right reaction but not what a test
    asks about. So a run that stopped early while the host's pacer saw such
    a freeze, or the emulator logged itself ``descheduled``, is run once
    more; the second run's outcome counts, whatever it is.
    """
    proc, summary = _run_once(out_dir, args, config, timeout)
    if summary is not None and summary.get("stop_reason") != "completed" and _machine_froze(out_dir):
        for name in ("timeseries.csv", "metadata.json", "emulator_events.jsonl"):
            (Path(out_dir) / name).unlink(missing_ok=True)  # the emulator appends to its log
        proc, summary = _run_once(out_dir, args, config, timeout)
    return proc, summary


def _run_once(out_dir, args, config, timeout):
    proc = subprocess.run(hil_command(out_dir, *args, config=config), capture_output=True, text=True,
                          timeout=timeout, env=env())
    lines = [line for line in proc.stdout.splitlines() if line.strip()]
    # Strict JSON (no NaN): parse_constant rejects NaN/Infinity.
    summary = json.loads(lines[-1], parse_constant=_reject) if lines else None
    return proc, summary


def _machine_froze(out_dir) -> bool:
    out_dir = Path(out_dir)
    try:
        meta = json.loads((out_dir / "metadata.json").read_text(encoding="utf-8"))
        events = read_event_log(out_dir / "emulator_events.jsonl")
    except (OSError, ValueError):
        return False
    host_worst = (meta.get("pacing") or {}).get("period_error_max_ms") or 0.0
    return host_worst > HOST_STALL_MS or any(e.kind == "descheduled" for e in events)


def _reject(name):
    raise ValueError(f"{name} is not JSON")


def write_config(folder, extra=""):
    path = Path(folder) / "rig.toml"
    path.write_text(FAST_START_TOML + extra, encoding="utf-8")
    return path


def read_run(out_dir):
    """(time series structured array, metadata dict, emulator events) of a finished run."""
    out_dir = Path(out_dir)
    data = np.genfromtxt(out_dir / "timeseries.csv", delimiter=",", names=True)
    meta = json.loads((out_dir / "metadata.json").read_text(encoding="utf-8"))
    events = read_event_log(out_dir / "emulator_events.jsonl")
    return np.atleast_1d(data), meta, events


def assert_on_the_tick_grid(t, period, missed_deadlines):
    """Rows on the control grid from t = 0; a gap only where the pacer skipped a missed tick."""
    assert t[0] == 0.0
    steps = np.diff(t) / period
    whole = np.round(steps)
    np.testing.assert_allclose(steps, whole, atol=1e-6)
    assert np.all(whole >= 1)
    assert int(np.sum(whole - 1)) <= missed_deadlines
