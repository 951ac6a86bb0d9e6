#!/usr/bin/env python3
"""Closed-loop speed, per-run overhead and study throughput, serial to Dask.

Prints (``--json``: one JSON object):

- ``loop``: the paper's 20 s sine at 1 kHz with the observer-based controller,
  simulated seconds per wall second of ``run_loop`` (recording in memory),
  and with the live CSV the command line streams (``run_scenario`` with an
  output folder); beside it a scipy ``solve_ivp`` (LSODA, rtol 1e-8, atol
  1e-10) of the same closed loop in continuous time (plant docs/model.md
  section 1, observer and controller sections 2-3, written here from
  ``softarm.model``), and the ratio loop / scipy;
- ``floor``: the FMU alone, ``FmuPlant.apply`` + ``advance`` per step with
  a constant moment (the doStep and the three crossings into C a closed
  loop needs through FMI: set u, doStep, get q/qd/z), as simulated seconds
  per wall second: no closed loop through this FMU can be faster; and
  ``one_crossing``, the doStep alone with its one crossing;
- ``parts``: the observer-based controller's ``step`` and the sine's
  ``sample`` alone, per call [us] (with the floor, most of a loop step);
- ``bare_loop``: the FMU, the controller and the reference stepped together
  with nothing else (no recording, checks or metrics): the floor of any
  closed loop of these Python objects through this FMU;
- ``overhead``: one study run as a worker does it (``sweep.execute``: run_scenario,
  the cached plant reset instead of re-instantiated, the row) against the
  loop alone, in percent; and a cold run (FMU extracted and instantiated);
- ``throughput``: runs/s of one ``--runs`` study (``--duration`` s sine
  runs) serial, on a local cluster of 1 and 2 workers, and against a
  ``dask scheduler`` with 2 ``dask worker`` processes on 127.0.0.1, with
  the speed-up of 2 workers over serial;
- ``montecarlo``: wall time of examples/studies/figure5_montecarlo.toml
  (1000 runs of the 20 s sine, both controllers) on a local cluster of
  ``--workers`` (skip with ``--no-montecarlo``).

Loop figures are the best of ``--repeat`` runs (best-of filters out the
other processes on a shared machine); throughput figures are the best of ``--throughput-repeat``
rounds, each executor in turn within a round; worker set-up (FMU shipped,
first instance built) is not in the rate.
"""

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "pysrc"))


def loop_speed(duration: float, repeat: int) -> dict:
    from softarm.experiments.runner import run_scenario
    from softarm.experiments.scenario import Scenario

    best = math.inf
    for _ in range(repeat):
        result, _, _ = run_scenario(Scenario(duration=duration), out_dir=None, plots=False)
        best = min(best, result.wall_time_s)
    live = math.inf
    with tempfile.TemporaryDirectory() as folder:
        for i in range(max(1, repeat // 2)):
            result, _, _ = run_scenario(Scenario(duration=duration), out_dir=Path(folder) / str(i), plots=False)
            live = min(live, result.wall_time_s)
    return {"duration_s": duration, "sim_s_per_wall_s": duration / best, "step_us": best / (duration * 1e3) * 1e6,
            "rmse": result.metrics.rmse, "live_csv_sim_s_per_wall_s": duration / live}


def scipy_closed_loop(duration: float, repeat: int) -> dict:
    """The same closed loop in continuous time, integrated by LSODA (a user's own solve_ivp)."""
    from scipy.integrate import solve_ivp

    from softarm.model import nominal_parameters

    p = nominal_parameters()
    a, Kc, lam, Lobs = p.alpha, 80.0, 12.0, 3000.0

    def bouc_wen(qd, z):
        az = abs(z) ** p.n
        return p.A * qd - p.beta * abs(qd) * math.copysign(az, z) - p.gamma * qd * az

    def rhs(t, x):
        q, qd, z, x3hat = x
        qr, dqr, ddqr = 0.5 * math.sin(t), 0.5 * math.cos(t), -0.5 * math.sin(t)
        M, dM, K, G = p.mass(q), p.mass_dq(q), p.stiffness(q), p.gravity(q)
        damping = 0.5 * dM * qd + p.D
        zhat = x3hat - Lobs * (1 - a) * M * qd
        r = (dqr - qd) + lam * (qr - q)
        u = a * K * q + damping * qd + G + (1 - a) * K * zhat + M * (ddqr + lam * (dqr - qd) + Kc * r)
        qdd = (u - a * K * q - (1 - a) * K * z - damping * qd - G) / M
        dx3hat = (Lobs * (1 - a) * dM * qd ** 2 + bouc_wen(qd, zhat)
                  + Lobs * (1 - a) * (u - a * K * q - damping * qd - (1 - a) * K * zhat - G))
        return [qd, qdd, bouc_wen(qd, z), dx3hat]

    best, sol = math.inf, None
    t_eval = [k * 1e-3 for k in range(int(round(duration * 1e3)) + 1)]
    for _ in range(repeat):
        start = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, duration), [0.0, 0.0, 0.0, 0.0], method="LSODA", rtol=1e-8, atol=1e-10,
                        t_eval=t_eval)
        best = min(best, time.perf_counter() - start)
    error = [0.5 * math.sin(t) - q for t, q in zip(sol.t, sol.y[0])]
    rmse = math.sqrt(sum(e * e for e in error) / len(error))
    return {"sim_s_per_wall_s": duration / best, "rhs_evaluations": int(sol.nfev), "rmse": rmse}


def fmu_timing(duration: float, repeat: int, timed) -> dict:
    """Best of ``repeat``: ``timed(plant, first_sample, steps)`` returns the wall time of its 1 ms steps."""
    from softarm.paths import plant_fmu
    from softarm.plants.fmu import FmuPlant

    steps = int(round(duration * 1e3))
    best = math.inf
    with FmuPlant(plant_fmu(2)) as plant:
        for _ in range(repeat):
            first = plant.start()
            best = min(best, timed(plant, first, steps))
            plant.stop()
    return {"sim_s_per_wall_s": duration / best, "step_us": best / steps * 1e6}


def floor(duration: float, repeat: int) -> dict:
    def timed(plant, first, steps):
        apply, advance = plant.apply, plant.advance
        start = time.perf_counter()
        for _ in range(steps):
            apply(1e-4)
            advance()
        return time.perf_counter() - start

    return {**fmu_timing(duration, repeat, timed), "one_crossing": one_crossing_floor(duration, repeat)}


def one_crossing_floor(duration: float, repeat: int) -> dict:
    """The issue's floor: the FMU's doStep and one crossing into C per step (no input set, no output read).

    Not a loop anyone can run (through FMI a closed loop also sets ``u`` and
    reads ``q, qd``: three crossings); it bounds what Python can reach here.
    """
    import ctypes

    from softarm.plants.fmu import _raw

    def timed(plant, first, steps):
        fmu = plant._fmu
        do_step = _raw(getattr(fmu, "_functions", {}).get("fmi2DoStep") or fmu.fmi2DoStep)
        t_arg, h = ctypes.c_double(0.0), 1e-3
        args = (ctypes.c_void_p(fmu.component), t_arg, ctypes.c_double(h), ctypes.c_int(1))
        start = time.perf_counter()
        for k in range(steps):
            t_arg.value = k * h
            do_step(*args)
        return time.perf_counter() - start

    return fmu_timing(duration, repeat, timed)


def parts(repeat: int, steps: int = 20000) -> dict:
    """Per-step cost of the controller's step and the reference's sample alone [us]."""
    from softarm.control import make_controller
    from softarm.control.base import Measurement
    from softarm.model import nominal_parameters
    from softarm.references import SineReference

    controller = make_controller("observer", nominal_parameters(), dt=1e-3)
    reference = SineReference()
    ref = reference.sample(0.1)
    m = Measurement(0.1, 0.2)
    best_c = best_r = math.inf
    for _ in range(repeat):
        controller.reset()
        step, sample = controller.step, reference.sample
        start = time.perf_counter()
        for k in range(steps):
            step(k * 1e-3, m, ref)
        best_c = min(best_c, time.perf_counter() - start)
        start = time.perf_counter()
        for k in range(steps):
            sample(k * 1e-3)
        best_r = min(best_r, time.perf_counter() - start)
    return {"observer_step_us": best_c / steps * 1e6, "sine_sample_us": best_r / steps * 1e6}


def bare_loop(duration: float, repeat: int) -> dict:
    """The architecture's own floor: FMU (through FMI), controller and reference, nothing else.

    Each 1 ms step calls the plant's ``apply_advance``, the observer-based
    controller's ``step`` and the sine's ``sample``: no recording, no checks,
    no metrics. A closed loop of Python controller objects stepped through
    this FMU cannot be faster than this.
    """
    from softarm.control import make_controller
    from softarm.model import nominal_parameters
    from softarm.references import SineReference

    def timed(plant, sample, steps):
        controller = make_controller("observer", nominal_parameters(), dt=1e-3)
        step, ref, apply_advance = controller.step, SineReference().sample, plant.apply_advance
        start = time.perf_counter()
        for k in range(steps):
            t = k * 1e-3
            sample = apply_advance(step(t, (sample[1], sample[2]), ref(t)))
        return time.perf_counter() - start

    return fmu_timing(duration, repeat, timed)


def overhead(duration: float, repeat: int) -> dict:
    from softarm.experiments import sweep
    from softarm.experiments.study_file import parse_study
    from softarm.experiments.runner import run_scenario
    from softarm.experiments.scenario import Scenario

    study = parse_study(f"[scenario]\nduration = {duration}\n")
    spec = study.runs()[0]
    sweep._FMU_FILES["bench"] = str(study.fmu_path)
    sweep.execute(spec.to_dict(), "bench")  # the worker's first run extracts and instantiates
    warm = loop = math.inf
    for _ in range(repeat):
        row = sweep.execute(spec.to_dict(), "bench")["row"]
        warm = min(warm, row["wall_time_s"])
        result, _, _ = run_scenario(Scenario(duration=duration), out_dir=None, plots=False)
        loop = min(loop, result.wall_time_s)
    start = time.perf_counter()
    run_scenario(Scenario(duration=duration), out_dir=None, plots=False)
    cold = time.perf_counter() - start
    return {"loop_s": loop, "worker_run_s": warm, "overhead_percent": 100.0 * (warm - loop) / loop,
            "cold_run_s": cold, "cold_overhead_percent": 100.0 * (cold - loop) / loop}


THROUGHPUT_STUDY = """\
name = "throughput"
seed = 1
samples = {runs}
[scenario]
controller = "observer"
reference = "sine"
duration = {duration}
[vary]
Delta = {{scales = ["plant.A", "plant.beta", "plant.gamma"], dist = "uniform", low = 0.5, high = 1.5}}
"""


def throughput(runs: int, duration: float, remote: bool, repeat: int) -> dict:
    """Runs/s of each executor, best of ``repeat`` rounds (serial, local 1, local 2 in turn)."""
    from distributed import Client

    from softarm.experiments.study_file import parse_study
    from softarm.experiments.cluster import local_cluster
    from softarm.experiments.sweep import run_study

    study = parse_study(THROUGHPUT_STUDY.format(runs=runs, duration=duration), source="throughput.toml")
    out = {"runs": runs, "duration_s": duration, "rounds": repeat}
    reference = None
    for _ in range(repeat):
        table = run_study(study, serial=True, plots=False)
        best(out, "serial_runs_per_s", table.executed / table.running_time_s)
        reference = [(r["run"], r["rmse"]) for r in table.rows]
        for n in (1, 2):
            with local_cluster(n) as cluster, Client(cluster) as client:
                client.wait_for_workers(n)
                table = run_study(study, client=client, plots=False)
            assert [(r["run"], r["rmse"]) for r in table.rows] == reference, "rows differ from serial"
            best(out, f"local_{n}_runs_per_s", table.executed / table.running_time_s)
    if remote:
        out["remote_2_runs_per_s"] = remote_throughput(study, reference)
    out["speedup_local_2_over_serial"] = out["local_2_runs_per_s"] / out["serial_runs_per_s"]
    return out


def best(out: dict, key: str, value: float) -> None:
    out[key] = max(out.get(key, 0.0), value)


def remote_throughput(study, reference) -> float:
    from distributed import Client

    from softarm.experiments.cluster import worker_config_yaml
    from softarm.experiments.sweep import run_study

    with tempfile.TemporaryDirectory() as folder:
        # The workers' Dask configuration, as docs/sweeps.md recommends.
        config = Path(folder) / "dask.yaml"
        config.write_text(worker_config_yaml())
        env = dict(os.environ, DASK_CONFIG=str(config),
                   PYTHONPATH=os.pathsep.join([str(REPO / "pysrc"), os.environ.get("PYTHONPATH", "")]))
        sched_file = Path(folder) / "scheduler.json"
        procs = [subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                   "--scheduler-file", str(sched_file)], env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, start_new_session=True)]
        try:
            while not sched_file.exists():
                time.sleep(0.1)
            for i in range(2):
                procs.append(subprocess.Popen(["dask", "worker", "--scheduler-file", str(sched_file), "--nthreads", "1",
                                               "--no-dashboard", "--host", "127.0.0.1", "--local-directory",
                                               str(Path(folder) / f"w{i}")], env=env, stdout=subprocess.DEVNULL,
                                              stderr=subprocess.DEVNULL, start_new_session=True))
            with Client(scheduler_file=str(sched_file)) as client:
                client.wait_for_workers(2, timeout=120)
                table = run_study(study, client=client, plots=False)
            assert [(r["run"], r["rmse"]) for r in table.rows] == reference, "rows differ from serial"
            return table.executed / table.running_time_s
        finally:
            for proc in reversed(procs):
                os.killpg(proc.pid, signal.SIGTERM)
            for proc in procs:
                proc.wait(timeout=30)


def montecarlo(workers: int) -> dict:
    from distributed import Client

    from softarm.experiments.study_file import load_study
    from softarm.experiments.cluster import local_cluster
    from softarm.experiments.sweep import run_study

    study = load_study(REPO / "examples" / "studies" / "figure5_montecarlo.toml")
    start = time.perf_counter()
    with local_cluster(workers) as cluster, Client(cluster) as client:
        with tempfile.TemporaryDirectory() as folder:
            table = run_study(study, client=client, out_dir=Path(folder) / "mc", plots=False)
            summary = table.summary()
    wall = time.perf_counter() - start
    by = {}
    # Runs 0..499 are the observer on the 500 drawn plants, 500..999 the adaptive
    # baseline on the same plants (controller is the outer grid, draws inner).
    rmse_of = {r["run"]: r["rmse"] for r in table.rows if r["status"] == "completed"}
    pairs = [(rmse_of[k], rmse_of[k + 500]) for k in range(500) if k in rmse_of and k + 500 in rmse_of]
    worse = sum(1 for obs, ada in pairs if obs > ada)
    for controller in ("observer", "adaptive"):
        rmse = [r["rmse"] for r in table.rows if r["controller"] == controller and r["status"] == "completed"]
        by[controller] = {"runs": len(rmse), "rmse_mean": sum(rmse) / len(rmse), "rmse_max": max(rmse)}
    return {"runs": len(table.rows), "workers": workers, "wall_time_s": wall,
            "running_time_s": table.running_time_s, "runs_per_s": table.executed / table.running_time_s,
            "completed": summary["completed"], "by_controller": by,
            "observer_worse_than_adaptive": f"{worse} of {len(pairs)} plants"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--repeat", type=int, default=5, help="best of this many loop runs (default 5)")
    parser.add_argument("--throughput-repeat", type=int, default=3,
                        help="best of this many rounds of the throughput study (default 3)")
    parser.add_argument("--runs", type=int, default=200, help="runs of the throughput study (default 200)")
    parser.add_argument("--duration", type=float, default=5.0,
                        help="simulated seconds per throughput run (default 5)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2,
                        help="local workers of the Monte Carlo (default: the cores)")
    parser.add_argument("--no-remote", action="store_true", help="skip the dask scheduler/worker processes")
    parser.add_argument("--no-montecarlo", action="store_true", help="skip the 1000-run Monte Carlo")
    parser.add_argument("--only", choices=("loop", "throughput", "montecarlo"), default=None,
                        help="run one part only")
    args = parser.parse_args(argv)
    report = {"cores": os.cpu_count()}
    if args.only in (None, "loop"):
        loop = loop_speed(20.0, args.repeat)
        scipy = scipy_closed_loop(20.0, max(1, args.repeat // 2))
        report["loop"] = {**loop, "scipy_lsoda": scipy,
                          "ratio_loop_over_scipy": loop["sim_s_per_wall_s"] / scipy["sim_s_per_wall_s"]}
        report["floor"] = floor(20.0, args.repeat)
        report["parts"] = parts(args.repeat)
        report["bare_loop"] = bare_loop(20.0, args.repeat)
        report["loop"]["fraction_of_bare_loop"] = (loop["sim_s_per_wall_s"]
                                                   / report["bare_loop"]["sim_s_per_wall_s"])
        report["loop"]["fraction_of_floor"] = loop["sim_s_per_wall_s"] / report["floor"]["sim_s_per_wall_s"]
        report["overhead"] = overhead(20.0, max(1, args.repeat // 2))
    if args.only in (None, "throughput"):
        report["throughput"] = throughput(args.runs, args.duration, remote=not args.no_remote,
                                          repeat=args.throughput_repeat)
    if args.only in (None, "montecarlo") and not args.no_montecarlo:
        report["montecarlo"] = montecarlo(args.workers)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        _print(report)
    return 0


def _print(report, indent=""):
    for key, value in report.items():
        if isinstance(value, dict):
            print(f"{indent}{key}:")
            _print(value, indent + "  ")
        else:
            print(f"{indent}{key}: {value:.4g}" if isinstance(value, float) else f"{indent}{key}: {value}")


if __name__ == "__main__":
    sys.exit(main())
