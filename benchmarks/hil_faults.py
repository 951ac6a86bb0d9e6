#!/usr/bin/env python3
"""Fault table of the HIL path against the emulator: fault, exit code, detection, vent, log, pressure.

    python benchmarks/hil_faults.py [--json] [--realtime] [--pressure-firmware {python,native}]

Runs ``scripts/hil_experiment.py --emulator`` once per injected fault (at 1 s
of emulator time, 3 s runs) and once with SIGINT, and reads back the host's
detection time (``metadata.json``) and the emulator's vent time and cause
(``emulator_events.jsonl``). ``detect_ms`` is injection -> detection,
``vent_ms`` detection -> vent (the goal: within one control period, 10 ms;
when the pressure port itself is lost the device's watchdog vents, within
its timeout). ``log`` says whether ``timeseries.csv`` has a row every period
from t = 0 to the tick before the fault (gaps only where the pacer skipped a
missed deadline); ``p_max`` is the highest commanded chamber pressure in the
log (the host limit is 2.0 bar).
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pysrc"))

from softarm.emulator.faults import read_event_log  # noqa: E402

FAULTS = {
    "drop tracker frames": ["--drop-tracker-frames-after=1"],
    "corrupt tracker replies": ["--corrupt-tracker-after=1"],
    "corrupt pressure replies": ["--corrupt-pressure-after=1"],
    "stall (no replies)": ["--stall-after=1"],
    "tracker port closed": ["--close-port-after=1", "--close-port=tracker"],
    "pressure port closed": ["--close-port-after=1", "--close-port=pressure"],
    "sensor missing": ["--sensor-missing-after=1"],
    "stuck regulator (sensors)": ["--pressure-sensors", "--stuck-regulator-after=1"],
}
EXTRA_CONFIG = {"stuck regulator (sensors)": "[limits]\npressure_band = 0.1\npressure_band_time = 0.2\n",
                "angle limit": "[limits]\nangle_max = 0.3\n"}
CONFIG = '[ports]\npressure_port = "-"\ntracker_port = "-"\n[calibration]\nrest_pose_samples = 10\n'


def command(out, extra, realtime):
    cmd = [sys.executable, str(REPO / "scripts" / "hil_experiment.py"), "--emulator", "--json", "--no-plots",
           "--controller", "observer", "--reference", "sine", "--out", str(out),
           "--config", str(out / "rig.toml"), *extra]
    return cmd + (["--realtime"] if realtime else [])


def log_complete(out, meta, period=0.01):
    """Rows on the tick grid from t = 0 up to the tick before the fault (see the docstring)."""
    import numpy as np

    data = np.atleast_1d(np.genfromtxt(out / "timeseries.csv", delimiter=",", names=True))
    t = data["time"]
    steps = np.diff(t) / period
    on_grid = t[0] == 0.0 and np.allclose(steps, np.round(steps), atol=1e-6) and np.all(np.round(steps) >= 1)
    skipped = int(np.sum(np.round(steps) - 1))
    ends = meta["fault"]["t"] - 2 * period - 1e-9 <= t[-1] <= meta["fault"]["t"] + 1e-9
    p_max = float(max(np.nanmax(data[c]) for c in ("p1", "p2", "p3")))
    return bool(on_grid and ends and skipped <= meta["pacing"]["missed_deadlines"]), p_max


def row(name, out, returncode, injected_at=None):
    meta = json.loads((out / "metadata.json").read_text())
    events = read_event_log(out / "emulator_events.jsonl")
    fault = meta["fault"]
    if injected_at is None:
        injected_at = next((e.monotonic for e in events if e.kind == "fault"), None)
    vent = next(e for e in events if e.kind == "vent" and e.monotonic >= fault["detected_monotonic"] - 0.01)
    complete, p_max = log_complete(out, meta)
    return {"fault": name, "kind": fault["kind"], "exit_code": returncode,
            "stop_reason": meta["stop_reason"],
            "detect_ms": None if injected_at is None else 1e3 * (fault["detected_monotonic"] - injected_at),
            "vent_ms": 1e3 * (vent.monotonic - fault["detected_monotonic"]), "vented_by": vent.detail,
            "vent_status": fault["vent_status"], "log_complete": complete, "p_max_bar": p_max}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--realtime", action="store_true", help="pass --realtime to the runs")
    parser.add_argument("--pressure-firmware", choices=("python", "native"), default="python",
                        help="what answers on the emulated pressure port (native: the reference firmware)")
    args = parser.parse_args(argv)
    board = [f"--emulator-arg=--pressure-firmware={args.pressure_firmware}"]
    faults = dict(FAULTS)
    if args.pressure_firmware == "native":
        del faults["stuck regulator (sensors)"]  # the native port has no sensors
    faults["angle limit"] = ["--noise-rad=0"]
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(REPO / "pysrc"), os.environ.get("PYTHONPATH", "")]))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, flags) in enumerate(faults.items()):
            out = Path(tmp) / str(i)
            out.mkdir()
            (out / "rig.toml").write_text(CONFIG + EXTRA_CONFIG.get(name, ""))
            extra = ["--duration", "3"] + [f"--emulator-arg={f}" for f in flags] + board
            proc = subprocess.run(command(out, extra, args.realtime), capture_output=True, text=True, env=env)
            rows.append(row(name, out, proc.returncode))
        for sig in (signal.SIGINT, signal.SIGTERM):
            out = Path(tmp) / sig.name
            out.mkdir()
            (out / "rig.toml").write_text(CONFIG)
            proc = subprocess.Popen(command(out, ["--duration", "20"] + board, args.realtime),
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
            while not ((out / "live.csv").exists() and (out / "live.csv").read_text().count("\n") > 50):
                time.sleep(0.05)
            sent = time.monotonic()
            proc.send_signal(sig)
            proc.communicate()
            rows.append(row(sig.name, out, proc.returncode, injected_at=sent))
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"{'fault':26s} {'kind':17s} {'exit':>4s} {'detect ms':>9s} {'vent ms':>8s} {'log':>4s} "
              f"{'p max':>5s}  vented by")
        for r in rows:
            detect = "-" if r["detect_ms"] is None else f"{r['detect_ms']:.1f}"
            print(f"{r['fault']:26s} {r['kind']:17s} {r['exit_code']:4d} {detect:>9s} "
                  f"{r['vent_ms']:8.2f} {'yes' if r['log_complete'] else 'NO':>4s} {r['p_max_bar']:5.3f}  "
                  f"{r['vented_by']} ({r['vent_status']}; {r['stop_reason']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
