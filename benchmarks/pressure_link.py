"""Pressure link latency: host PressureLink against PressureDevice over a pseudo-terminal.

The device runs in a separate process (as the emulator does), polling its
pty; the host sends one setpoint per control period at the given rates, in
both acknowledgement modes, and reports the time ``set_pressures`` takes
(the loop's cost of the link): p50, p99 and max in milliseconds. A case that
fails (no ACK within 50 ms) is reported with its error and the exit code is 1.

    python benchmarks/pressure_link.py [--seconds 5] [--rates 100 500] [--json]
"""

import argparse
import json
import multiprocessing
import os
import select
import sys
import time
import tty

from softarm.emulator.pressure_device import PressureDevice
from softarm.rig.pressure_link import PressureLink, PressureLinkError


def serve(master: int, stop) -> None:
    """Device process: answer on the pty master until ``stop`` is set."""
    device = PressureDevice(p_max=2.5, watchdog_timeout=0.1)
    while not stop.is_set():
        ready, _, _ = select.select([master], [], [], 0.005)
        try:
            data = os.read(master, 4096) if ready else b""
        except OSError:
            return
        out = device.receive(data, time.monotonic()) if data else device.tick(time.monotonic())
        if out:
            os.write(master, out)


def run(port: str, rate: float, seconds: float, ack_mode: str) -> dict:
    """Paced setpoints for ``seconds`` at ``rate``; statistics of the time spent in the link."""
    # A generous timeout: this measures the distribution, it does not judge it.
    link = PressureLink(port, ack_mode=ack_mode, ack_timeout=0.05)
    period = 1.0 / rate
    steps = int(seconds * rate)
    error = None
    try:
        link.connect()
        link.start()
        next_tick = time.perf_counter()
        for k in range(steps):
            next_tick += period
            link.set_pressures((0.5 + 0.4 * ((k % 50) / 50.0), 0.2, 0.0))
            delay = next_tick - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
        link.stop()
    except PressureLinkError as exc:
        error = str(exc)
    finally:
        link.close()
    stats = link.wait_stats()
    waits_ms = [1e3 * w for w in link.ack_waits]
    return dict(rate_hz=rate, ack_mode=ack_mode, steps=len(waits_ms),
                p50_ms=round(stats["p50_ms"], 4), p99_ms=round(stats["p99_ms"], 4),
                max_ms=round(stats["max_ms"], 4),
                over_half_period=sum(w > 500.0 * period for w in waits_ms),
                share_of_period_p99=round(stats["p99_ms"] / (1e3 * period), 4), error=error)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=5.0, help="duration per case [s]")
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 500.0], help="control rates [Hz]")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    master, slave = os.openpty()
    tty.setraw(slave)
    stop = multiprocessing.get_context("fork").Event()
    device = multiprocessing.get_context("fork").Process(target=serve, args=(master, stop), daemon=True)
    device.start()
    results = []
    try:
        for rate in args.rates:
            for mode in ("sync", "pipelined"):
                results.append(run(os.ttyname(slave), rate, args.seconds, mode))
    finally:
        stop.set()
        device.join(2.0)
        os.close(master)
        os.close(slave)
    if args.json:
        print(json.dumps(dict(benchmark="pressure_link", transport="pty, device in a separate process",
                              cases=results)))
    else:
        for r in results:
            print(f"{r['rate_hz']:6.0f} Hz {r['ack_mode']:9s} steps {r['steps']:6d}  set_pressures "
                  f"p50 {r['p50_ms']:.3f} ms  p99 {r['p99_ms']:.3f} ms  max {r['max_ms']:.3f} ms  "
                  f"(p99 = {100 * r['share_of_period_p99']:.1f} % of the period, "
                  f"{r['over_half_period']} waits over half a period)")
            if r["error"]:
                print(f"    stopped early: {r['error']}")
    return 1 if any(r["error"] for r in results) else 0


if __name__ == "__main__":
    sys.exit(main())
