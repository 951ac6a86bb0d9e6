#!/usr/bin/env python3
"""Fault table of the HIL path against the emulator: fault, detection, time to vent, exit code.

    python benchmarks/hil_faults.py [--json] [--realtime]

Runs ``scripts/hil_experiment.py --emulator`` once per injected fault (at 1 s
of emulator time, 3 s runs) and once with SIGINT, and reads back the host's
detection time (``metadata.json``) and the emulator's vent time and cause
(``emulator_events.jsonl``). ``detect_ms`` is injection -> detection,
``vent_ms`` detection -> vent (the goal: within one control period, 10 ms;
when the pressure port itself is lost the device's watchdog vents, within
its timeout).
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
}
CONFIG = '[ports]\npressure_port = "-"\ntracker_port = "-"\n[calibration]\nrest_pose_samples = 10\n'


def command(out, extra, realtime):
    cmd = [sys.executable, str(REPO / "scripts" / "hil_experiment.py"), "--emulator", "--json", "--no-plots",
           "--controller", "observer", "--reference", "sine", "--out", str(out),
           "--config", str(out / "rig.toml"), *extra]
    return cmd + (["--realtime"] if realtime else [])


def row(name, out, returncode, injected_at=None):
    meta = json.loads((out / "metadata.json").read_text())
    events = read_event_log(out / "emulator_events.jsonl")
    fault = meta["fault"]
    if injected_at is None:
        injected_at = next(e.monotonic for e in events if e.kind == "fault")
    vent = next(e for e in events if e.kind == "vent" and e.monotonic >= fault["detected_monotonic"] - 0.01)
    return {"fault": name, "kind": fault["kind"], "exit_code": returncode,
            "detect_ms": 1e3 * (fault["detected_monotonic"] - injected_at),
            "vent_ms": 1e3 * (vent.monotonic - fault["detected_monotonic"]), "vented_by": vent.detail,
            "vent_status": fault["vent_status"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--realtime", action="store_true", help="pass --realtime to the runs")
    args = parser.parse_args(argv)
    env = dict(os.environ, MPLBACKEND="Agg",
               PYTHONPATH=os.pathsep.join([str(REPO / "pysrc"), os.environ.get("PYTHONPATH", "")]))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, flags) in enumerate(FAULTS.items()):
            out = Path(tmp) / str(i)
            out.mkdir()
            (out / "rig.toml").write_text(CONFIG)
            extra = ["--duration", "3"] + [f"--emulator-arg={f}" for f in flags]
            proc = subprocess.run(command(out, extra, args.realtime), capture_output=True, text=True, env=env)
            rows.append(row(name, out, proc.returncode))
        out = Path(tmp) / "sigint"
        out.mkdir()
        (out / "rig.toml").write_text(CONFIG)
        proc = subprocess.Popen(command(out, ["--duration", "20"], args.realtime), stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True, env=env)
        while not ((out / "live.csv").exists() and (out / "live.csv").read_text().count("\n") > 50):
            time.sleep(0.05)
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        proc.communicate()
        rows.append(row("SIGINT", out, proc.returncode, injected_at=sent))
    if args.json:
        print(json.dumps(rows))
    else:
        print(f"{'fault':26s} {'kind':15s} {'exit':>4s} {'detect ms':>9s} {'vent ms':>8s}  vented by")
        for r in rows:
            print(f"{r['fault']:26s} {r['kind']:15s} {r['exit_code']:4d} {r['detect_ms']:9.1f} "
                  f"{r['vent_ms']:8.2f}  {r['vented_by']} ({r['vent_status']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
