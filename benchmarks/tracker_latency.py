#!/usr/bin/env python3
"""Tracker read path over a pseudo-terminal: round trips, read() cost, frame age.

    python benchmarks/tracker_latency.py [--duration 5] [--backends pyserial ndicapi]
                                         [--replies bx tx] [--json]

An emulated Aurora (40 Hz frames) is served from a separate process on a
pseudo-terminal; for each backend and reply format an
:class:`~softarm.rig.tracker.AuroraTracker` runs its reader thread for
``--duration`` seconds while the main thread calls ``read()`` at 500 Hz, as
a control loop would. Reported, in milliseconds:

- ``round_trip``: one BX/TX poll of the reader (what polling inside the
  control loop would cost every period);
- ``read_call``: the cost of ``read()`` to the loop (a lock and a tuple);
- ``age_host``: time since the frame arrived at the host, at each read;
- ``age_frame``: time since the frame was measured (``t_frame``), at each read.

A pseudo-terminal has no transmission time: on the rig, add the serial
transfer (about 5 ms for a 60-byte BX reply at 115200 baud) and the USB
adapter's latency (FTDI default 16 ms) to the round trip.
"""

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pysrc"))

from softarm.emulator.ndi_device import AuroraDevice  # noqa: E402
from softarm.emulator.ndi_server import AuroraPtyServer  # noqa: E402
from softarm.rig.orientation import sensor_quaternion  # noqa: E402
from softarm.rig.tracker import AuroraTracker, TrackerSettings  # noqa: E402


def percentiles(values_s) -> dict:
    v = np.asarray(values_s) * 1e3
    return {"p50": float(np.percentile(v, 50)), "p99": float(np.percentile(v, 99)), "max": float(v.max())}


def measure(backend: str, reply: str, duration: float) -> dict:
    server = AuroraPtyServer(AuroraDevice(noise_rad=0.035), lambda t: sensor_quaternion(0.3, 0.0),
                             in_process=False).start()
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend, reply=reply))
    try:
        t0 = time.perf_counter()
        tracker.connect()
        connect_s = time.perf_counter() - t0
        tracker.start()
        calls, age_host, age_frame = [], [], []
        next_read = time.monotonic()
        end = next_read + duration
        while next_read < end:
            next_read += 0.002
            time.sleep(max(0.0, next_read - time.monotonic()))
            start = time.perf_counter()
            frame = tracker.read()
            calls.append(time.perf_counter() - start)
            now = time.monotonic()
            age_host.append(now - frame.t_host)
            age_frame.append(now - frame.t_frame)
        stats = tracker.poll_stats()
    finally:
        tracker.close()
        server.stop()
    return {
        "backend": backend, "reply": reply, "connect_s": connect_s,
        "polls": stats.polls, "frames": stats.frames, "bad_replies": stats.bad_replies,
        "round_trip_ms": {"p50": stats.round_trip_p50_ms, "p99": stats.round_trip_p99_ms,
                          "max": stats.round_trip_max_ms},
        "read_call_ms": percentiles(calls), "age_host_ms": percentiles(age_host),
        "age_frame_ms": percentiles(age_frame),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--backends", nargs="+", default=["pyserial", "ndicapi"])
    parser.add_argument("--replies", nargs="+", default=["bx", "tx"])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    runs = [measure(b, r, args.duration) for b in args.backends for r in args.replies]
    summary = {"load_average_1min": os.getloadavg()[0], "duration_s": args.duration, "runs": runs}
    if args.json:
        print(json.dumps(summary))
        return 0
    print(f"load average (1 min) {summary['load_average_1min']:.2f} on {os.cpu_count()} CPUs")
    for r in runs:
        print(f"{r['backend']:>8} {r['reply']}: connect {r['connect_s']:.2f} s; round trip p50/p99/max "
              f"{r['round_trip_ms']['p50']:.2f}/{r['round_trip_ms']['p99']:.2f}/{r['round_trip_ms']['max']:.2f} ms; "
              f"read() p50/p99 {1e3 * r['read_call_ms']['p50']:.1f}/{1e3 * r['read_call_ms']['p99']:.1f} us; "
              f"age since arrival p50/max {r['age_host_ms']['p50']:.1f}/{r['age_host_ms']['max']:.1f} ms; "
              f"since measurement p50/max {r['age_frame_ms']['p50']:.1f}/{r['age_frame_ms']['max']:.1f} ms; "
              f"{r['frames']} frames, {r['bad_replies']} bad replies")
    return 0


if __name__ == "__main__":
    sys.exit(main())
