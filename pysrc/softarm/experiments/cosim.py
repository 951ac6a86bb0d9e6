"""``softarm-cosimulate`` (``scripts/cosimulate.py``): one scenario from the command line.

The interface is relied on outside the project; keep it::

    cosimulate.py --controller {observer,adaptive} --reference {sine,step}
                  [--amplitude RAD] [--frequency RAD_PER_S] [--duration S] [--dt S]
                  [--plant NAME=VALUE ...] [--tip-load-g GRAMS] [--fmu PATH]
                  [--out DIR] [--json]

Exit codes (:mod:`softarm.errors`): 0 completed, 1 stopped early by the plant
or controller (results so far written), 2 bad input (nothing run), 130
Ctrl-C or SIGTERM (results so far written).
"""

import json
import sys
from pathlib import Path
from typing import Optional, Sequence

from softarm.cli_common import (EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, OneLineParser, fail,
                                number_or_text, parse_pairs)
from softarm.errors import ProblemsError
from softarm.experiments.scenario import REFERENCE_NAMES, Scenario, controller_names
from softarm.simulation.files import finite_or_none
from softarm.simulation.loop import INTERRUPTED

__all__ = ["build_parser", "main", "summary"]


def build_parser(prog: str = "softarm-cosimulate") -> OneLineParser:
    """The argument parser of ``softarm-cosimulate``."""
    from softarm.control.registry import CONTROLLERS

    parser = OneLineParser(
        prog=prog,
        description="Co-simulate one closed-loop scenario against the plant FMU and write "
                    "the result folder (timeseries.csv, metadata.json, plots/).",
        exit_codes=(EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED))
    parser.add_argument("--controller", required=True, choices=controller_names(),
                        help="; ".join(f"{name}: {entry.help}" for name, entry in CONTROLLERS.items()))
    parser.add_argument("--reference", required=True, choices=REFERENCE_NAMES,
                        help="sine: amplitude*sin(frequency*t), eq. (37) by default; step: amplitude from t = 0")
    parser.add_argument("--amplitude", type=float, default=0.5, metavar="RAD",
                        help="reference amplitude [rad] (default 0.5)")
    parser.add_argument("--frequency", type=float, default=None, metavar="RAD_PER_S",
                        help="sine angular frequency [rad/s] (default 1)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S", help="run length [s] (default 20)")
    parser.add_argument("--dt", type=float, default=1e-3, metavar="S",
                        help="controller sample time and plant communication step [s] (default 0.001)")
    parser.add_argument("--comm-step", type=float, default=None, metavar="S",
                        help="plant communication step [s] if smaller than --dt (dt must be a whole "
                             "multiple of it; the moment is held in between)")
    parser.add_argument("--plant", action="append", metavar="NAME=VALUE", default=[],
                        help="set a plant FMU parameter (repeatable); the controller keeps the nominal values")
    parser.add_argument("--plant-file", type=Path, default=None, metavar="PARAMS.toml",
                        help="plant parameters from a parameter file (identify.py's identified.toml, "
                             "docs/identification.md); --plant pairs override it")
    parser.add_argument("--model-file", type=Path, default=None, metavar="PARAMS.toml",
                        help="the controller's model from a parameter file (an identified.toml): the "
                             "controller is designed on it instead of the FMU's nominal values")
    parser.add_argument("--gain", action="append", metavar="NAME=VALUE", default=[],
                        help="set a controller gain (observer: Kc, lam, Lobs; adaptive: F, lam_a, Gamma)")
    parser.add_argument("--tip-load-g", type=float, default=0.0, metavar="GRAMS",
                        help="tip weight [g] (default 0), lateral unless --tip-load-direction axial")
    parser.add_argument("--tip-load-direction", choices=("lateral", "axial"), default="lateral",
                        help="lateral: F_tip_x = m*g (a line over a pulley, the default); "
                             "axial: F_tip_y = m*g (the weight hangs from the tip)")
    parser.add_argument("--fmu", type=Path, default=None, metavar="PATH",
                        help="plant FMU (default: the committed FMI 2.0 plant)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="result folder (default results/<controller>-<reference>); outputs of an "
                             "earlier run in it are replaced")
    parser.add_argument("--record-every", type=int, default=1, metavar="N",
                        help="record one communication step in N (default 1): long runs stay small "
                             "in memory and on disk")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG/PDF plots")
    parser.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    return parser


def summary(outcome, scenario: Scenario) -> dict:
    """The JSON summary printed by ``--json``."""
    result = outcome.result
    m = result.metrics
    return {"controller": scenario.controller, "reference": scenario.reference,
            "rmse": m.rmse, "iae": m.iae, "max_abs_error": m.max_abs_error,
            "settling_time": m.settling_time, "steps": result.steps, "samples": m.samples,
            "wall_time_s": result.wall_time_s, "stop_reason": result.stop_reason,
            "fault_time": result.fault_time, "message": outcome.message,
            "plant": scenario.plant, "tip_load_g": scenario.tip_load_g,
            "tip_load_direction": scenario.tip_load_direction, "warnings": outcome.warnings,
            "files": {k: str(v) for k, v in outcome.files.items()}}


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``softarm-cosimulate`` with ``argv``; return the exit code."""
    from softarm.experiments.runner import run_scenario_outcome

    parser = build_parser()
    args = parser.parse_args(argv)
    prog = parser.prog
    try:
        scenario = Scenario(
            controller=args.controller, reference=args.reference, amplitude=args.amplitude,
            frequency=args.frequency, duration=args.duration, dt=args.dt, comm_step=args.comm_step,
            plant={**_plant_file(args.plant_file),
                   **{k: number_or_text(v) for k, v in parse_pairs(args.plant, "--plant pair").items()}},
            gains={k: number_or_text(v) for k, v in parse_pairs(args.gain, "--gain pair").items()},
            tip_load_g=args.tip_load_g, tip_load_direction=args.tip_load_direction, fmu=args.fmu,
            record_every=args.record_every, model=_plant_file(args.model_file))
        out = args.out if args.out is not None else Path("results") / f"{args.controller}-{args.reference}"
        outcome = run_scenario_outcome(scenario, out_dir=out, plots=not args.no_plots,
                                       report=_report)
    except ProblemsError as exc:
        return fail(prog, exc)
    except KeyboardInterrupt:
        # Before the loop started, or between its end and the saving.
        return fail(prog, "interrupted before the run started; nothing was run", EXIT_INTERRUPTED)
    for note in outcome.warnings[outcome.announced:]:
        print(f"{prog}: warning: {note}", file=sys.stderr)
    result = outcome.result
    if args.json:
        print(json.dumps(finite_or_none(summary(outcome, scenario)), allow_nan=False, default=str))
    if result.completed and not outcome.save_interrupted:
        if not args.json:
            m = result.metrics
            print(f"{scenario.controller} / {scenario.reference}: RMSE {m.rmse:.6g} rad, "
                  f"IAE {m.iae:.6g} rad s, max |e| {m.max_abs_error:.6g} rad, "
                  f"{result.steps} steps in {result.wall_time_s:.3f} s; results in {out}")
        return EXIT_OK
    interrupted = result.stop_reason == INTERRUPTED or outcome.save_interrupted
    code = EXIT_INTERRUPTED if interrupted else EXIT_RUN_FAILED
    where = ("; kept " + ", ".join(str(p) for p in outcome.files.values())) if outcome.save_interrupted \
        else f"; results so far written to {out}"
    return fail(prog, f"{result.message}{where}", code)


def _plant_file(path) -> dict:
    """FMU overrides of ``--plant-file`` (empty without one); a bad file raises a ProblemsError."""
    if path is None:
        return {}
    from softarm.identification.params_file import load_parameter_file

    return load_parameter_file(path)


def _report(line: str) -> None:
    """The runner's lines on stderr (it decides which a run has); warnings named as this command's."""
    prefix = "softarm-cosimulate: " if line.startswith("warning: ") else ""
    print(prefix + line, file=sys.stderr, flush=True)

if __name__ == "__main__":
    sys.exit(main())
