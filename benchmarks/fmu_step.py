#!/usr/bin/env python3
"""Per-step cost of the committed plant FMUs from Python, and their sizes.

    python benchmarks/fmu_step.py [--steps 20000] [--dt 0.001] [--repeat 3] [--json]
    python benchmarks/fmu_step.py --worst-case [--json]

For each committed FMU (FMI 2.0 and FMI 3.0), in Co-Simulation through
FMPy's public API: one communication step = set u + doStep + get (q, qd, z),
timed one by one with perf_counter_ns on the open loop of the issue
(u = 1e-3 N.m from rest, 1 ms steps, default solver settings). Reports
p50, mean and p99 in microseconds (the best of --repeat runs, which filters
out other processes on a shared machine), the doStep call alone (p50), and
the file sizes of each FMU and of its binaries.

--worst-case times the longest one doStep can take with the bounded solver
settings: a 1 s step that needs more than solver.maxSteps = 1e6 internal
steps (DOPRI5 with solver.hMax = 1e-9, ending in the maxSteps error; RK4
with solver.fixedStep = 1e-6, exactly 1e6 steps).
"""

import argparse
import json
import math
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pysrc"))

from softarm.paths import plant_fmu  # noqa: E402


def time_steps(fmu_path, steps, dt):
    """Arrays of per-step round-trip and doStep-only times [us]."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    with tempfile.TemporaryDirectory() as folder:
        unzipdir = extract(str(fmu_path), unzipdir=folder)
        fmi2 = md.fmiVersion.startswith("2")
        fmu = (FMU2Slave if fmi2 else FMU3Slave)(
            guid=md.guid, unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
        fmu.instantiate()
        if fmi2:
            fmu.setupExperiment(startTime=0.0)
            set_real, get_real = fmu.setReal, fmu.getReal
        else:
            set_real, get_real = fmu.setFloat64, fmu.getFloat64
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        vr_u, vr_out = [vr["u"]], [vr["q"], vr["qd"], vr["z"]]
        round_trip = np.empty(steps)
        do_step = np.empty(steps)
        clock = time.perf_counter_ns
        t = 0.0
        for i in range(steps):
            start = clock()
            set_real(vr_u, [1e-3])
            before_step = clock()
            fmu.doStep(t, dt)
            after_step = clock()
            y = get_real(vr_out)
            end = clock()
            round_trip[i] = end - start
            do_step[i] = after_step - before_step
            t = (i + 1) * dt
        assert all(math.isfinite(v) for v in y)
        fmu.terminate()
        fmu.freeInstance()
    return round_trip / 1e3, do_step / 1e3


WORST_CASES = {
    "dopri5_1e6_steps": {"solver.hMax": 1e-9, "solver.hMin": 0.0, "solver.maxSteps": 1000000},
    "rk4_1e6_steps": {"solver.method": 2, "solver.fixedStep": 1e-6, "solver.maxSteps": 1000000},
}


def worst_case(fmu_path):
    """Seconds of one 1 s doStep at solver.maxSteps = 1e6, per WORST_CASES entry."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave
    from fmpy.fmi3 import FMU3Slave

    md = read_model_description(str(fmu_path))
    variables = {v.name: v for v in md.modelVariables}
    fmi2 = md.fmiVersion.startswith("2")
    figures = {}
    with tempfile.TemporaryDirectory() as folder:
        unzipdir = extract(str(fmu_path), unzipdir=folder)
        for case, params in WORST_CASES.items():
            fmu = (FMU2Slave if fmi2 else FMU3Slave)(
                guid=md.guid, unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
            fmu.instantiate()
            for name, value in params.items():
                vr = [variables[name].valueReference]
                if variables[name].type in ("Integer", "Int32"):
                    (fmu.setInteger if fmi2 else fmu.setInt32)(vr, [int(value)])
                else:
                    (fmu.setReal if fmi2 else fmu.setFloat64)(vr, [float(value)])
            if fmi2:
                fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            (fmu.setReal if fmi2 else fmu.setFloat64)([variables["u"].valueReference], [1e-3])
            start = time.perf_counter()
            try:
                fmu.doStep(0.0, 1.0)
                ended = "ok"
            except FMICallException:
                ended = "error (maxSteps)"
            figures[case] = {"seconds": time.perf_counter() - start, "ended": ended}
            fmu.freeInstance()
    return figures


def summary(fmu_path, steps, dt, repeat):
    best = None
    for _ in range(repeat):
        round_trip, do_step = time_steps(fmu_path, steps, dt)
        figures = {
            "round_trip_p50_us": float(np.percentile(round_trip, 50)),
            "round_trip_mean_us": float(np.mean(round_trip)),
            "round_trip_p99_us": float(np.percentile(round_trip, 99)),
            "do_step_p50_us": float(np.percentile(do_step, 50)),
        }
        if best is None or figures["round_trip_p50_us"] < best["round_trip_p50_us"]:
            best = figures
    with zipfile.ZipFile(fmu_path) as archive:
        binaries = {info.filename: info.file_size for info in archive.infolist()
                    if info.filename.startswith("binaries/") and not info.is_dir()}
    return {**best, "fmu_bytes": fmu_path.stat().st_size, "binary_bytes": binaries}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per run (default 20000)")
    parser.add_argument("--dt", type=float, default=1e-3, help="communication step [s]")
    parser.add_argument("--repeat", type=int, default=3, help="runs per FMU, best kept")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--worst-case", action="store_true",
                        help="time the longest doStep the solver bounds allow instead")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.repeat < 1 or not args.dt > 0:
        parser.error("--steps and --repeat must be >= 1 and --dt > 0")

    if args.worst_case:
        results = {f"fmi{v}": worst_case(plant_fmu(v)) for v in (2, 3)}
        if args.json:
            print(json.dumps(results, indent=2))
        else:
            for key, cases in results.items():
                for case, r in cases.items():
                    print(f"{key} {case}: {r['seconds']:.2f} s, {r['ended']}")
        return 0
    results = {}
    for version in (2, 3):
        path = plant_fmu(version)
        if not path.is_file():
            results[f"fmi{version}"] = {"error": f"missing: {path.relative_to(REPO)}"}
            continue
        results[f"fmi{version}"] = summary(path, args.steps, args.dt, args.repeat)
    results["settings"] = {"steps": args.steps, "dt": args.dt, "repeat": args.repeat,
                           "step": "set u + doStep + get q,qd,z (FMPy, Co-Simulation)"}
    if args.json:
        print(json.dumps(results, indent=2))
        return 1 if any("error" in v for k, v in results.items() if k != "settings") else 0
    for key in ("fmi2", "fmi3"):
        r = results[key]
        if "error" in r:
            print(f"{key}: {r['error']}")
            continue
        print(f"{key}: set+doStep+get p50 {r['round_trip_p50_us']:.2f} us, "
              f"mean {r['round_trip_mean_us']:.2f} us, p99 {r['round_trip_p99_us']:.2f} us; "
              f"doStep alone p50 {r['do_step_p50_us']:.2f} us; "
              f"FMU {r['fmu_bytes']} bytes")
        for name, size in sorted(r["binary_bytes"].items()):
            print(f"    {name}: {size} bytes")
    return 1 if any("error" in v for k, v in results.items() if k != "settings") else 0


if __name__ == "__main__":
    sys.exit(main())
