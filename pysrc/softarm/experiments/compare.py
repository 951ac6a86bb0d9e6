"""The README's main job: the paper's sine (eq. 37) with both controllers.

:func:`compare_controllers` co-simulates the sine with the observer-based
controller (eq. 11) and the adaptive baseline (eqs. 33-36) against the plant
FMU, returns the RMSE table next to the paper's Table 1 (simulation, sine),
and writes a result folder: one sub-folder per controller (CSV, metadata,
plots), ``comparison.png``/``.pdf`` and ``summary.json``.
"""

import sys
from pathlib import Path
from typing import Dict, Optional, Sequence

from softarm.cli_common import EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, OneLineParser, fail
from softarm.simulation.files import write_json
from softarm.control.registry import CONTROLLERS
from softarm.errors import ProblemsError
from softarm.experiments.runner import run_scenario
from softarm.experiments.scenario import Scenario

__all__ = ["compare_controllers", "CONTROLLER_LABELS", "main", "PUBLISHED_TABLE_1", "rmse_table"]

PUBLISHED_TABLE_1 = {
    "adaptive": {"sim_step": 0.1226, "sim_sine": 0.0098, "exp_step": 0.1358, "exp_sine": 0.2030},
    "observer": {"sim_step": 0.1170, "sim_sine": 0.0002, "exp_step": 0.0769, "exp_sine": 0.1020},
}
"""Table 1 of the paper: RMSE [rad] (docs/model.md section 6); ``observer`` is the proposed controller (11)."""

CONTROLLER_LABELS = {name: entry.label for name, entry in CONTROLLERS.items()}
"""Table and plot labels, from the controller registry."""


def rmse_table(rmse: Dict[str, float], column: str) -> str:
    """Markdown table: controller, this co-simulation's RMSE, the paper's, and their ratio."""
    lines = ["| controller | RMSE here [rad] | paper [rad] | here / paper |", "|---|---|---|---|"]
    for name, value in rmse.items():
        published = PUBLISHED_TABLE_1[name][column]
        lines.append(f"| {CONTROLLER_LABELS[name]} | {value:.5f} | {published:.4f} | {value / published:.2f} |")
    if {"observer", "adaptive"} <= set(rmse):
        here = rmse["adaptive"] / rmse["observer"]
        paper = PUBLISHED_TABLE_1["adaptive"][column] / PUBLISHED_TABLE_1["observer"][column]
        lines.append(f"| adaptive / proposed | {here:.1f}x | {paper:.1f}x | |")
    return "\n".join(lines)


def compare_controllers(out_dir=None, duration: float = 20.0, dt: float = 1e-3, fmu=None,
                        plots: bool = True, amplitude: float = 0.5, frequency: float = 1.0) -> dict:
    """Co-simulate the sine with both controllers; return the summary.

    Parameters
    ----------
    out_dir : path-like, optional
        Result folder; nothing is written when None.
    duration, dt : float
        Run length and sample time [s]; the paper's setting is 20 s at 1 kHz.
    fmu : path-like, optional
        Plant FMU (the committed FMI 2.0 plant by default).
    plots : bool
        Write the plots.

    Returns
    -------
    dict
        ``rmse`` per controller, ``table`` (markdown), per-controller
        ``metrics`` and ``stop_reason``, ``published`` (Table 1 sine column).
    """
    out = Path(out_dir) if out_dir is not None else None
    results = {}
    for name in ("observer", "adaptive"):
        scenario = Scenario(controller=name, reference="sine", duration=duration, dt=dt, fmu=fmu,
                            amplitude=amplitude, frequency=frequency)
        results[name] = run_scenario(scenario, out_dir=None if out is None else out / name, plots=plots)[0]
    rmse = {name: r.metrics.rmse for name, r in results.items()}
    summary = {
        "reference": f"{amplitude:g}*sin({frequency:g}*t)", "duration_s": duration, "dt_s": dt,
        "rmse": rmse, "published": {n: PUBLISHED_TABLE_1[n]["sim_sine"] for n in rmse},
        "ratio_adaptive_to_observer": rmse["adaptive"] / rmse["observer"],
        "metrics": {n: r.metrics.as_dict() for n, r in results.items()},
        "stop_reason": {n: r.stop_reason for n, r in results.items()},
        "wall_time_s": {n: r.wall_time_s for n, r in results.items()},
        "table": rmse_table(rmse, "sim_sine"),
    }
    if out is not None:
        if plots:
            from softarm.simulation.plots import plot_comparison

            plot_comparison({CONTROLLER_LABELS[n]: r.data for n, r in results.items()}, out / "comparison",
                            title=f"Sine of eq. (37), {duration:g} s at {1 / dt:g} Hz: RMSE "
                                  + ", ".join(f"{n} {v:.2g} rad" for n, v in rmse.items()))
        write_json(out / "summary.json", summary)
    return summary


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``scripts/compare_controllers.py``; returns the exit code."""
    parser = OneLineParser(prog="softarm-compare", exit_codes=(EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED),
                           description="Co-simulate the paper's sine (eq. 37) with the observer-based and the "
                                       "adaptive controller; print the RMSE table against Table 1 and save the plot.")
    parser.add_argument("--out", type=Path, default=Path("results") / "sine", metavar="DIR",
                        help="result folder (default results/sine)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S", help="run length [s] (default 20)")
    parser.add_argument("--dt", type=float, default=1e-3, metavar="S", help="sample time [s] (default 0.001)")
    parser.add_argument("--fmu", type=Path, default=None, metavar="PATH", help="plant FMU")
    parser.add_argument("--no-plots", action="store_true", help="skip the plots")
    args = parser.parse_args(argv)
    try:
        summary = compare_controllers(args.out, duration=args.duration, dt=args.dt, fmu=args.fmu,
                                      plots=not args.no_plots)
    except ProblemsError as exc:
        return fail(parser.prog, exc)
    except KeyboardInterrupt:
        return fail(parser.prog, "interrupted; the finished runs' folders are complete", EXIT_INTERRUPTED)
    print(f"Sine of eq. (37), {args.duration:g} s, dt = {args.dt:g} s, paper gains:\n")
    print(summary["table"])
    print(f"\nresults: {args.out}" + ("" if args.no_plots else f" (plot: {args.out / 'comparison.png'})"))
    failed = {n: r for n, r in summary["stop_reason"].items() if r != "completed"}
    if failed:
        return fail(parser.prog, f"runs did not complete: {failed}", EXIT_RUN_FAILED)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
