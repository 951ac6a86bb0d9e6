"""``scripts/cosimulate.py``: one scenario from the command line.

The interface is relied on outside the project; keep it::

    cosimulate.py --controller {observer,adaptive} --reference {sine,step}
                  [--amplitude RAD] [--frequency RAD_PER_S] [--duration S] [--dt S]
                  [--plant NAME=VALUE ...] [--tip-load-g GRAMS] [--fmu PATH]
                  [--out DIR] [--json]

Exit codes: 0 completed, 1 stopped early by the plant or controller (results
so far written), 2 bad input (nothing run), 130 Ctrl-C (results so far
written).
"""

import json
import sys
from pathlib import Path
from typing import Optional, Sequence

from softarm.cli_common import (EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, OneLineParser,
                                UsageError, fail, number_or_text, parse_pairs)
from softarm.simulation.loop import INTERRUPTED
from softarm.simulation.files import finite_or_none
from softarm.experiments.scenario import CONTROLLER_NAMES, REFERENCE_NAMES, Scenario, ScenarioError, run_scenario

PROG = "cosimulate.py"


def build_parser() -> OneLineParser:
    """The argument parser of ``cosimulate.py``."""
    parser = OneLineParser(
        prog=PROG,
        description="Co-simulate one closed-loop scenario against the plant FMU and write "
                    "the result folder (timeseries.csv, metadata.json, plots/).")
    parser.add_argument("--controller", required=True, choices=CONTROLLER_NAMES,
                        help="observer: eq. (11) with the I&I observer; adaptive: eqs. (33)-(36)")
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
                        help="plant parameters from a parameter file (identify.py's identified.toml); "
                             "--plant pairs override it")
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
                        help="result folder (default results/<controller>-<reference>)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG/PDF plots")
    parser.add_argument("--json", action="store_true", help="print one JSON summary object on stdout")
    return parser


def summary(result, scenario: Scenario, files: dict) -> dict:
    """The JSON summary printed by ``--json``."""
    m = result.metrics
    return {"controller": scenario.controller, "reference": scenario.reference,
            "rmse": m.rmse, "iae": m.iae, "max_abs_error": m.max_abs_error,
            "settling_time": m.settling_time, "steps": result.steps, "samples": m.samples,
            "wall_time_s": result.wall_time_s, "stop_reason": result.stop_reason,
            "fault_time": result.fault_time, "message": result.message,
            "plant": scenario.plant, "tip_load_g": scenario.tip_load_g,
            "tip_load_direction": scenario.tip_load_direction,
            "files": {k: str(v) for k, v in files.items()}}


def _plant_file(path) -> dict:
    """FMU overrides of ``--plant-file`` (empty without one); a bad file is a UsageError."""
    if path is None:
        return {}
    from softarm.identification.params_file import ParameterFileError, load_parameter_file

    try:
        return load_parameter_file(path)
    except ParameterFileError as exc:
        raise UsageError(str(exc)) from None


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``cosimulate.py`` with ``argv``; return the exit code."""
    from softarm.plants.fmu import FmuError

    args = build_parser().parse_args(argv)
    try:
        scenario = Scenario(
            controller=args.controller, reference=args.reference, amplitude=args.amplitude,
            frequency=args.frequency, duration=args.duration, dt=args.dt, comm_step=args.comm_step,
            plant={**_plant_file(args.plant_file), **parse_pairs(args.plant, "--plant pair")},
            gains={k: number_or_text(v) for k, v in parse_pairs(args.gain, "--gain pair").items()},
            tip_load_g=args.tip_load_g, tip_load_direction=args.tip_load_direction, fmu=args.fmu)
        out = args.out if args.out is not None else Path("results") / f"{args.controller}-{args.reference}"
        result, _, files = run_scenario(scenario, out_dir=out, plots=not args.no_plots)
    except (UsageError, ScenarioError, FmuError, FileNotFoundError) as exc:
        return fail(PROG, exc)
    except ValueError as exc:  # e.g. an FMU without the plant's parameters
        return fail(PROG, exc)
    except KeyboardInterrupt:
        # Outside the loop (loading, or writing the files): every file is
        # written atomically, so each one is either complete or absent.
        return fail(PROG, "interrupted outside the simulation loop; result files are complete or absent",
                    EXIT_INTERRUPTED)
    if args.json:
        print(json.dumps(finite_or_none(summary(result, scenario, files)), allow_nan=False, default=str))
    if result.completed:
        if not args.json:
            m = result.metrics
            print(f"{scenario.controller} / {scenario.reference}: RMSE {m.rmse:.6g} rad, "
                  f"IAE {m.iae:.6g} rad s, max |e| {m.max_abs_error:.6g} rad, "
                  f"{result.steps} steps in {result.wall_time_s:.3f} s; results in {out}")
        return EXIT_OK
    code = EXIT_INTERRUPTED if result.stop_reason == INTERRUPTED else EXIT_RUN_FAILED
    return fail(PROG, f"{result.message}; results so far written to {out}", code)


if __name__ == "__main__":
    sys.exit(main())
