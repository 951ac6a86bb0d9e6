#!/usr/bin/env python3
"""Real-time pacing of softarm.rig.pacing.Pacer on this machine.

    python benchmarks/pacing.py [--rates 100 500] [--duration 10] [--work-ms 0.2]
                                [--spin-margin-ms 1.0] [--with-tracker {none,thread,process}] [--json]

For each rate, a loop paced by :class:`~softarm.rig.pacing.Pacer` does
``--work-ms`` of busy work per period (a stand-in for controller + I/O) and
the pacer's statistics are printed: period error p50/p99/max, lateness,
missed deadlines, compute time. ``--with-tracker`` runs an
:class:`~softarm.rig.tracker.AuroraTracker` (pyserial backend, reader
thread at 80 Hz) against an emulated Aurora on a pseudo-terminal at the same
time, served from a thread of this process or from a separate process, and
reads its latest frame every period, as the rig loop does; it shows what the
reader thread costs the loop (they share the GIL).
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pysrc"))

from softarm.rig.pacing import Pacer  # noqa: E402


def busy(seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def run(rate: float, duration: float, work: float, spin_margin: float, tracker) -> dict:
    pacer = Pacer(1.0 / rate, spin_margin=spin_margin)
    pacer.start()
    ticks = int(duration * rate)
    for _ in range(ticks):
        pacer.wait()
        if tracker is not None:
            tracker.read()
        busy(work)
    result = pacer.stats().as_dict()
    result["rate_hz"] = rate
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 500.0])
    parser.add_argument("--duration", type=float, default=10.0, help="seconds per rate")
    parser.add_argument("--work-ms", type=float, default=0.2, help="busy work per period [ms]")
    parser.add_argument("--spin-margin-ms", type=float, default=1.0)
    parser.add_argument("--with-tracker", choices=("none", "thread", "process"), default="none")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    server = tracker = None
    if args.with_tracker != "none":
        from softarm.emulator.ndi_device import AuroraDevice
        from softarm.emulator.ndi_server import AuroraPtyServer
        from softarm.rig.orientation import sensor_quaternion
        from softarm.rig.tracker import AuroraTracker, TrackerSettings

        server = AuroraPtyServer(AuroraDevice(noise_rad=0.035), lambda t: sensor_quaternion(0.5, 0.0),
                                 in_process=args.with_tracker == "thread").start()
        tracker = AuroraTracker(TrackerSettings(port=server.name, backend="pyserial"))
        tracker.connect()
        tracker.start()
    try:
        results = [run(rate, args.duration, args.work_ms * 1e-3, args.spin_margin_ms * 1e-3, tracker)
                   for rate in args.rates]
    finally:
        if tracker is not None:
            tracker.close()
        if server is not None:
            server.stop()
    summary = {"load_average_1min": os.getloadavg()[0], "duration_s": args.duration, "work_ms": args.work_ms, "spin_margin_ms": args.spin_margin_ms,
               "with_tracker": args.with_tracker, "runs": results}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"load average (1 min) {summary['load_average_1min']:.2f} on {os.cpu_count()} CPUs")
        for r in results:
            print(f"{r['rate_hz']:7.1f} Hz: period error p50 {r['period_error_p50_ms']:.4f} ms, "
                  f"p99 {r['period_error_p99_ms']:.4f} ms, max {r['period_error_max_ms']:.3f} ms; "
                  f"lateness p99 {r['lateness_p99_ms']:.4f} ms; missed {r['missed_deadlines']} "
                  f"of {r['ticks']}; compute {100 * r['compute_fraction']:.1f} % of the period")
    return 0


if __name__ == "__main__":
    sys.exit(main())
