#!/usr/bin/env python3
"""HIL loop timing against the rig emulator: period error, missed deadlines, compute.

    python benchmarks/hil_loop.py [--rates 100 500] [--duration 60] [--json]

For each rate, runs the observer-based controller on the sine reference
through the whole HIL path (RigPlant -> pseudo-terminals -> the emulator
process with the FMU physics) and reports the pacer's statistics: period
error p50/p99/max [ms], missed deadlines, the loop's compute time per period
(from the tick to the next wait: tracker read, estimator, controller,
pressure command, recording) and the pressure link's ACK waits, plus the
tracking RMSE. Goal at 100 Hz: p99 period error <= 0.5 ms, no missed
deadline, compute <= 5 % of the period.
"""

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pysrc"))

GOAL_100HZ = {"period_error_p99_ms": 0.5, "missed_deadlines": 0, "compute_fraction": 0.05}


def run_rate(rate: float, duration: float, out_dir: Path, tracker_backend: str = "auto") -> dict:
    from softarm.rig.config import load_config
    from softarm.experiments.hil import EMULATOR_PORT_PLACEHOLDER, build_controller, build_reference, run_experiment

    overrides = {"ports.pressure_port": EMULATOR_PORT_PLACEHOLDER,
                 "ports.tracker_port": EMULATOR_PORT_PLACEHOLDER,
                 "rates.control_hz": rate, "tracker.backend": tracker_backend}
    config = load_config(None, overrides)
    outcome = run_experiment(config, build_controller("observer", config), build_reference("sine"),
                             duration=duration, out_dir=out_dir, emulator=True, plots=False,
                             reference_name="sine")
    p = outcome.pacing
    return {
        "rate_hz": rate, "duration_s": duration, "stop_reason": outcome.result.stop_reason,
        "message": outcome.fault_message or outcome.result.message,
        "ticks": p.get("ticks"), "missed_deadlines": p.get("missed_deadlines"),
        "period_error_p50_ms": p.get("period_error_p50_ms"),
        "period_error_p99_ms": p.get("period_error_p99_ms"),
        "period_error_max_ms": p.get("period_error_max_ms"),
        "lateness_p99_ms": p.get("lateness_p99_ms"),
        "compute_mean_ms": p.get("compute_mean_ms"), "compute_p99_ms": p.get("compute_p99_ms"),
        "compute_max_ms": p.get("compute_max_ms"), "compute_fraction": p.get("compute_fraction"),
        "ack_wait": outcome.metadata.get("pressure_ack_waits"),
        "rmse": outcome.result.metrics.rmse,
    }


def _strict(value):
    """NaN/inf as null, so the output is strict JSON."""
    if isinstance(value, dict):
        return {k: _strict(v) for k, v in value.items()}
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 500.0], metavar="HZ")
    parser.add_argument("--duration", type=float, default=60.0, metavar="S")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--tracker-backend", choices=("auto", "ndicapi", "pyserial"), default="auto",
                        help="tracker.backend of the run (default auto: pyserial)")
    parser.add_argument("--realtime", action="store_true",
                        help="run loop and emulator under SCHED_FIFO (softarm.rig.realtime)")
    args = parser.parse_args(argv)
    results = {"scheduling": "normal"}
    if args.realtime:
        from softarm.rig.realtime import enable_realtime

        why_not = enable_realtime()
        results["scheduling"] = "SCHED_FIFO" if why_not is None else f"normal ({why_not})"
    with tempfile.TemporaryDirectory() as tmp:
        for rate in args.rates:
            results[f"{rate:g}Hz"] = run_rate(rate, args.duration, Path(tmp) / f"{rate:g}",
                                               args.tracker_backend)
    first = results.get("100Hz")
    results["load_average"] = list(os.getloadavg())
    if first is not None:
        results["goal_100Hz_met"] = (first["stop_reason"] == "completed"
                                     and first["period_error_p99_ms"] <= GOAL_100HZ["period_error_p99_ms"]
                                     and first["missed_deadlines"] == 0
                                     and first["compute_fraction"] <= GOAL_100HZ["compute_fraction"])
    if args.json:
        print(json.dumps(_strict(results), allow_nan=False))
    else:
        for name, r in results.items():
            if not isinstance(r, dict) or "ticks" not in r:
                print(f"{name}: {r}")
                continue
            print(f"{name}: {r['ticks']} ticks, period error p50/p99/max "
                  f"{r['period_error_p50_ms']:.3f}/{r['period_error_p99_ms']:.3f}/"
                  f"{r['period_error_max_ms']:.3f} ms, missed {r['missed_deadlines']}, compute "
                  f"{r['compute_mean_ms']:.3f} ms mean ({100 * r['compute_fraction']:.1f} %), "
                  f"p99 {r['compute_p99_ms']:.3f} ms; RMSE {r['rmse']:.4f} rad; {r['stop_reason']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
