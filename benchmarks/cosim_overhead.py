#!/usr/bin/env python3
"""Cost of the closed loop against the bare FMU round trip.

Prints (``--json``: one JSON object):

- ``fmu_round_trip_us``: set u + doStep + get (q, qd, z) of the bare plant FMU
  through FMPy's public ``FMU2Slave``/``FMU3Slave`` API (``setReal``,
  ``doStep``, ``getReal``), per communication step;
- ``fmu_fast_path_us``: the same round trip through ``FmuPlant.apply`` /
  ``advance`` (prebuilt ctypes arrays, NaN check, PlantSample);
- ``closed_loop_step_us``: ``run_loop`` with the observer-based controller at
  1 kHz on the sine of eq. (37), recording included, per step;
- ``ratio`` = closed_loop_step_us / fmu_round_trip_us (goal <= 2);
- ``observer_controller_step_us``, ``adaptive_controller_step_us``: one
  ``step`` call of each controller alone.

Each figure is the best of ``--repeat`` runs of ``--duration`` simulated
seconds (best-of filters out the other processes on a shared machine).
``--profile`` prints the top cProfile entries of one closed-loop run.
"""

import argparse
import cProfile
import io
import json
import pstats
import sys
import time
from pathlib import Path


def bare_round_trip_us(fmu_path: Path, steps: int) -> float:
    """Per-step cost of setReal/setFloat64 + doStep + getReal/getFloat64 via FMPy's API."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu_path))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu_path))
    cls = FMU2Slave if md.fmiVersion.startswith("2") else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="bench")
    fmu.instantiate()
    if cls is FMU2Slave:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        set_real, get_real = fmu.setReal, fmu.getReal
    else:
        fmu.enterInitializationMode(startTime=0.0)
        set_real, get_real = fmu.setFloat64, fmu.getFloat64
    fmu.exitInitializationMode()
    vr_u, vr_y = [vrs["u"]], [vrs["q"], vrs["qd"], vrs["z"]]
    h = 1e-3
    do_step = fmu.doStep
    start = time.perf_counter()
    for k in range(steps):
        # A small moment, so the plant moves as in a run (the solver works).
        set_real(vr_u, [1e-4])
        do_step(k * h, h)
        get_real(vr_y)
    elapsed = time.perf_counter() - start
    fmu.terminate()
    fmu.freeInstance()
    return elapsed / steps * 1e6


def fast_path_us(fmu_path: Path, steps: int) -> float:
    """Per-step cost of FmuPlant.apply + advance."""
    from softarm.plants.fmu import FmuPlant

    with FmuPlant(fmu_path) as plant:
        plant.start()
        apply, advance = plant.apply, plant.advance
        start = time.perf_counter()
        for _ in range(steps):
            apply(1e-4)
            advance()
        elapsed = time.perf_counter() - start
        plant.stop()
    return elapsed / steps * 1e6


def controller_step_us(fmu_path: Path, steps: int) -> dict:
    """Per-call cost of each controller's ``step`` alone, on a recorded-like sine measurement."""
    import math

    from softarm.control import AdaptiveController, Measurement, ObserverBasedController
    from softarm.model import PlantParameters
    from softarm.references import SineReference

    params = PlantParameters.from_fmu(fmu_path)
    reference = SineReference()
    samples = [(k * 1e-3, Measurement(0.5 * math.sin(k * 1e-3), 0.5 * math.cos(k * 1e-3)))
               for k in range(steps)]
    refs = [reference.sample(t) for t, _ in samples]
    figures = {}
    for name, controller in (("observer", ObserverBasedController(params, dt=1e-3)),
                             ("adaptive", AdaptiveController(params, dt=1e-3))):
        step = controller.step
        start = time.perf_counter()
        for (t, y), r in zip(samples, refs):
            step(t, y, r)
        figures[name] = (time.perf_counter() - start) / steps * 1e6
    return figures


def closed_loop(fmu_path: Path, duration: float, profile: bool = False):
    """Per-step cost of run_loop (observer-based controller, sine, 1 kHz); optional profile text."""
    from softarm.control import ObserverBasedController
    from softarm.model import PlantParameters
    from softarm.plants.fmu import FmuPlant
    from softarm.references import SineReference
    from softarm.simulation import run_loop

    controller = ObserverBasedController(PlantParameters.from_fmu(fmu_path), dt=1e-3)
    with FmuPlant(fmu_path, step_size=1e-3) as plant:
        profiler = cProfile.Profile() if profile else None
        if profiler:
            profiler.enable()
        result = run_loop(plant, controller, SineReference(), duration)
        if profiler:
            profiler.disable()
    if not result.completed:
        raise SystemExit(f"closed loop failed: {result.message}")
    text = None
    if profiler:
        stream = io.StringIO()
        pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(15)
        text = stream.getvalue()
    return result.wall_time_s / result.steps * 1e6, result, text


def main(argv=None) -> int:
    from softarm.paths import plant_fmu

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--fmu", type=Path, default=None, help="plant FMU (default: committed FMI 2.0)")
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure, best kept (default 5)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--profile", action="store_true", help="print the top cProfile entries")
    args = parser.parse_args(argv)
    fmu_path = args.fmu or plant_fmu(2)
    if not fmu_path.is_file():
        parser.exit(2, f"cosim_overhead.py: error: FMU not found: {fmu_path}\n")
    steps = int(round(args.duration / 1e-3))
    bare = min(bare_round_trip_us(fmu_path, steps) for _ in range(args.repeat))
    fast = min(fast_path_us(fmu_path, steps) for _ in range(args.repeat))
    controllers = [controller_step_us(fmu_path, steps) for _ in range(args.repeat)]
    loops = [closed_loop(fmu_path, args.duration) for _ in range(args.repeat)]
    loop_us, result, _ = min(loops, key=lambda item: item[0])
    figures = {
        "fmu": str(fmu_path), "steps": result.steps, "repeat": args.repeat,
        "fmu_round_trip_us": round(bare, 3), "fmu_fast_path_us": round(fast, 3),
        "closed_loop_step_us": round(loop_us, 3), "ratio": round(loop_us / bare, 3),
        "ratio_to_fast_path": round(loop_us / fast, 3),
        "observer_controller_step_us": round(min(c["observer"] for c in controllers), 3),
        "adaptive_controller_step_us": round(min(c["adaptive"] for c in controllers), 3),
        "closed_loop_rmse": result.metrics.rmse, "goal_ratio": 2.0,
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:>22}: {value}")
    if args.profile:
        _, _, text = closed_loop(fmu_path, args.duration, profile=True)
        print(text, file=sys.stderr if args.json else sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
