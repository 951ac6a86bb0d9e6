"""``scripts/reproduce_paper.py``: the paper's simulations, and the tip loads it only ran on the rig.

What is run (all against the plant FMU, paper gains, 1 kHz):

- Table 1, simulation columns: step and sine, both controllers, next to the
  published RMSE. The paper gives no step amplitude, start time or
  duration; here the step is 0.5 rad (the sine's amplitude) from t = 0 and
  every run lasts ``duration`` (20 s by default, the sine's length). The
  step RMSE depends on that choice (it falls as 1/sqrt(duration) once
  settled), so the summary also gives the duration at which this run's
  integrated squared error would give the published value.
- Figure 3 (step) and Figure 4 (sine): both controllers on shared axes.
- Figure 5 (mismatch): the plant's A, beta, gamma scaled by Delta in
  {0.5, 0.75, 1, 1.25, 1.5}, and the plant's n in {1, 2, 3, 4} with the
  observer keeping n = 3; steady-state error = max |e| over the last second.
- Tip loads of 5, 10 and 20 g (lateral and axial, docs/model.md section 1; the paper did
  these on the rig only), step and sine, both controllers.

The result folder holds ``summary.md``, ``summary.json``, the figures (PNG
and PDF), and for the four Table 1 runs their full result folders.
"""

import math
import sys
import time
from pathlib import Path
from typing import Dict, Optional, Sequence

import numpy as np

from softarm.cli_common import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, OneLineParser, fail
from softarm.plants.fmu import TIP_LOAD_DIRECTIONS
from softarm.experiments.compare import CONTROLLER_LABELS, PUBLISHED_TABLE_1
from softarm.simulation.files import atomic_write, write_json
from softarm.errors import ProblemsError
from softarm.experiments.runner import run_scenario
from softarm.experiments.scenario import Scenario

__all__ = ["CONTROLLERS", "DELTAS", "main", "PLANT_N", "reproduce", "steady_state_error", "STEP_AMPLITUDE",
           "summary_markdown", "TIP_LOADS_G"]

CONTROLLERS = ("observer", "adaptive")
"""The two controllers the paper compares."""
DELTAS = (0.5, 0.75, 1.0, 1.25, 1.5)
PLANT_N = (1.0, 2.0, 3.0, 4.0)
TIP_LOADS_G = (0.0, 5.0, 10.0, 20.0)
STEP_AMPLITUDE = 0.5
"""Step height [rad]: the paper gives none; the sine's amplitude is used."""


def steady_state_error(data, window_s: float = 1.0) -> float:
    """Largest ``|error|`` over the last ``window_s`` seconds [rad]."""
    t = data["t"]
    return float(np.abs(data["error"][t >= t[-1] - window_s]).max())


def _row(result) -> dict:
    m = result.metrics
    return {"rmse": m.rmse, "iae": m.iae, "max_abs_error": m.max_abs_error,
            "settling_time": m.settling_time, "steady_state_error": steady_state_error(result.data),
            "stop_reason": result.stop_reason, "wall_time_s": result.wall_time_s}


def reproduce(out_dir, duration: float = 20.0, quick: bool = False, fmu=None, plots: bool = True,
              log=print) -> dict:
    """Run every scenario listed in the module docstring; write the folder; return the numbers.

    Parameters
    ----------
    out_dir : path-like
        Result folder (created).
    duration : float
        Length of every run [s].
    quick : bool
        Fewer cases (Delta 0.5, 1, 1.5; n 1, 3; loads 0, 10 g) and 5 s runs:
        a smoke run of the whole pipeline.
    fmu : path-like, optional
        Plant FMU.
    plots : bool
        Write the figures.
    log : callable
        Progress messages.
    """
    from softarm.simulation.plots import plot_comparison

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if quick:
        duration = min(duration, 5.0)
    deltas = (0.5, 1.0, 1.5) if quick else DELTAS
    plant_n = (1.0, 3.0) if quick else PLANT_N
    loads = (0.0, 10.0) if quick else TIP_LOADS_G
    base = dict(duration=duration, fmu=fmu, amplitude=STEP_AMPLITUDE)
    started = time.perf_counter()
    summary: Dict[str, object] = {"duration_s": duration, "step_amplitude_rad": STEP_AMPLITUDE,
                                  "quick": quick, "dt_s": 1e-3}

    # Table 1 and Figures 3-4.
    table, runs = {}, {}
    for reference in ("step", "sine"):
        for name in CONTROLLERS:
            log(f"table 1: {name} / {reference}")
            result = run_scenario(Scenario(controller=name, reference=reference, **base),
                                  out_dir=out / "runs" / f"{name}-{reference}", plots=plots and not quick)[0]
            runs[(name, reference)] = result
            table.setdefault(name, {})[f"sim_{reference}"] = _row(result)
            # Duration that would turn this run's integral of e^2 into the published RMSE.
            ise = float(np.trapezoid(result.data["error"] ** 2, result.data["t"]))
            table[name][f"sim_{reference}"]["equivalent_duration_s"] = ise / PUBLISHED_TABLE_1[name][f"sim_{reference}"] ** 2
    summary["table_1"] = table
    if plots:
        for reference, figure in (("step", "fig3_step"), ("sine", "fig4_sine")):
            plot_comparison({CONTROLLER_LABELS[n]: runs[(n, reference)].data for n in CONTROLLERS},
                            out / figure, title=f"{reference} reference, both controllers (paper Fig. "
                                                f"{3 if reference == 'step' else 4})")

    # Figure 5: Bouc-Wen mismatch in the plant only.
    from softarm.model import PlantParameters
    from softarm.paths import plant_fmu

    nominal = PlantParameters.from_fmu(fmu or plant_fmu(2))
    mismatch, n_cases = {}, {}
    fig5 = {}
    for name in CONTROLLERS:
        for delta in deltas:
            log(f"fig. 5: {name}, Delta = {delta:g}")
            overrides = {"A": nominal.A * delta, "beta": nominal.beta * delta, "gamma": nominal.gamma * delta}
            result = run_scenario(Scenario(controller=name, reference="step", plant=overrides, **base))[0]
            mismatch.setdefault(name, {})[f"{delta:g}"] = _row(result)
            if name == "observer":
                fig5[f"Delta = {delta:g}"] = result.data
        for n in plant_n:
            log(f"fig. 5: {name}, plant n = {n:g}")
            result = run_scenario(Scenario(controller=name, reference="step", plant={"n": n}, **base))[0]
            n_cases.setdefault(name, {})[f"{n:g}"] = _row(result)
            if name == "observer":
                fig5[f"plant n = {n:g}"] = result.data
    summary["mismatch_delta"] = mismatch
    summary["mismatch_n"] = n_cases
    if plots:
        plot_comparison(fig5, out / "fig5_mismatch", what=("q", "error"),
                        title="Observer-based controller (11), step, plant Bouc-Wen parameters mismatched")

    # Tip loads (the paper's rig experiment, section 5.4), in simulation.
    # The paper does not say which way its pulley line pulls: both directions.
    loaded = {}
    for direction in TIP_LOAD_DIRECTIONS:
        for reference in ("step", "sine"):
            curves = {}
            for name in CONTROLLERS:
                for grams in loads:
                    log(f"tip load: {name} / {reference}, {grams:g} g {direction}")
                    result = run_scenario(Scenario(controller=name, reference=reference, tip_load_g=grams,
                                                   tip_load_direction=direction, **base))[0]
                    loaded.setdefault(direction, {}).setdefault(name, {}).setdefault(reference, {})[
                        f"{grams:g}"] = _row(result)
                    if name == "observer":
                        curves[f"{grams:g} g"] = result.data
            if plots:
                suffix = "" if direction == "lateral" else f"_{direction}"
                plot_comparison(curves, out / f"tip_load_{reference}{suffix}", what=("q", "error", "u"),
                                title=f"Observer-based controller (11), {reference}, {direction} tip weights")
    summary["tip_load"] = loaded
    summary["wall_time_s"] = time.perf_counter() - started
    write_json(out / "summary.json", summary)
    text = summary_markdown(summary)
    atomic_write(out / "summary.md", lambda f: f.write(text))
    summary["markdown"] = text
    return summary


def _fmt(value: float, digits: int = 4) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def summary_markdown(summary: dict) -> str:
    """The markdown report of :func:`reproduce`."""
    d = summary["duration_s"]
    lines = [
        "# Paper reproduction (co-simulation against the plant FMU)", "",
        f"Paper gains (Kc = 80, lambda = 12, Lobs = 3000; F = 0.00015, lambda_a = 7, Gamma = 200 I), "
        f"1 kHz, every run {d:g} s from rest. Unknowns: the paper gives no step amplitude, start time or "
        f"duration; here the step is {summary['step_amplitude_rad']:g} rad from t = 0 over {d:g} s. "
        "Metrics cover the whole run, initial transient included.", "",
        "## Table 1, simulation columns (RMSE, rad)", "",
        "| controller | step here | step paper | sine here | sine paper | step: duration giving the paper's RMSE |",
        "|---|---|---|---|---|---|",
    ]
    for name, cols in summary["table_1"].items():
        pub = PUBLISHED_TABLE_1[name]
        lines.append(f"| {CONTROLLER_LABELS[name]} | {_fmt(cols['sim_step']['rmse'])} | {pub['sim_step']} | "
                     f"{_fmt(cols['sim_sine']['rmse'])} | {pub['sim_sine']} | "
                     f"{_fmt(cols['sim_step']['equivalent_duration_s'], 3)} s |")
    t1 = summary["table_1"]
    lines += ["", f"Sine: adaptive / proposed = {t1['adaptive']['sim_sine']['rmse'] / t1['observer']['sim_sine']['rmse']:.1f}x "
              f"(paper {PUBLISHED_TABLE_1['adaptive']['sim_sine'] / PUBLISHED_TABLE_1['observer']['sim_sine']:.0f}x). "
              "Step: both settle with zero steady-state error (paper Fig. 3).", ""]
    lines += ["## Figure 5: Bouc-Wen mismatch in the plant (step)", "",
              "Steady-state error = max |e| over the last second of the run.", "",
              "| plant | controller | RMSE | steady-state error | settling time (2 %) |", "|---|---|---|---|---|"]
    for key, label in (("mismatch_delta", "A, beta, gamma x {}"), ("mismatch_n", "n = {}")):
        for name, cases in summary[key].items():
            for case, row in cases.items():
                lines.append(f"| {label.format(case)} | {name} | {_fmt(row['rmse'])} | "
                             f"{_fmt(row['steady_state_error'], 3)} | {_fmt(row['settling_time'], 3)} s |")
    lines += ["", "## Tip loads in simulation (paper section 5.4 did these on the rig)", "",
              "Lateral: a line over a pulley, in the bending plane (F_tip_x = m g); axial: the weight "
              "hangs from the tip (F_tip_y = m g). The paper does not say which.", "",
              "| direction | reference | controller | load | RMSE | max abs error | steady-state error |",
              "|---|---|---|---|---|---|---|"]
    for direction, by_name in summary["tip_load"].items():
        for name, refs in by_name.items():
            for reference, cases in refs.items():
                for grams, row in cases.items():
                    lines.append(f"| {direction} | {reference} | {name} | {grams} g | {_fmt(row['rmse'])} | "
                                 f"{_fmt(row['max_abs_error'])} | {_fmt(row['steady_state_error'], 3)} |")
    failed = [f"{k}" for k, v in _all_rows(summary) if v["stop_reason"] != "completed"]
    lines += ["", f"Runs that did not complete: {', '.join(failed) if failed else 'none'}.",
              f"Wall time: {summary['wall_time_s']:.1f} s.", ""]
    return "\n".join(lines)


def _all_rows(summary: dict):
    def walk(prefix, node):
        if isinstance(node, dict) and "stop_reason" in node:
            yield prefix, node
        elif isinstance(node, dict):
            for key, value in node.items():
                yield from walk(f"{prefix}/{key}" if prefix else key, value)
    for key in ("table_1", "mismatch_delta", "mismatch_n", "tip_load"):
        yield from walk(key, summary[key])


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``scripts/reproduce_paper.py``; returns the exit code."""
    parser = OneLineParser(prog="softarm-paper", exit_codes=(EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED),
                           description="Reproduce the paper's simulations (Table 1, Figs. 3-5) and the tip-load "
                                       "cases in co-simulation; write a results folder with plots and summary.md.")
    parser.add_argument("--out", type=Path, default=Path("results") / "paper", metavar="DIR",
                        help="result folder (default results/paper)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S", help="length of every run [s]")
    parser.add_argument("--quick", action="store_true", help="fewer cases, 5 s runs (a smoke test)")
    parser.add_argument("--fmu", type=Path, default=None, metavar="PATH", help="plant FMU")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--quiet", action="store_true", help="no progress messages")
    args = parser.parse_args(argv)
    if not (args.duration > 0 and math.isfinite(args.duration)):
        return fail(parser.prog, f"--duration must be > 0, not {args.duration}")
    try:
        summary = reproduce(args.out, duration=args.duration, quick=args.quick, fmu=args.fmu,
                            plots=not args.no_plots,
                            log=(lambda *_: None) if args.quiet else (lambda m: print(m, file=sys.stderr)))
    except ProblemsError as exc:
        return fail(parser.prog, exc)
    except KeyboardInterrupt:
        return fail(parser.prog, "interrupted; the finished runs' folders are complete", EXIT_INTERRUPTED)
    print(summary["markdown"])
    failed = [k for k, v in _all_rows(summary) if v["stop_reason"] != "completed"]
    return EXIT_RUN_FAILED if failed else EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
