"""``scripts/identify.py``: identify the plant's parameters from logs.

::

    identify.py LOG.csv [LOG2.csv ...] [--validate LOG.csv ...] [--fix NAME=VALUE ...]
                [--free NAME ...] [--initial PARAMS.toml] [--out DIR] [--ssv] [--json]

Writes ``identified.toml``, ``report.json`` and ``plots/`` into ``--out``
(default ``results/identification``). Exit codes: 0 done, 2 bad input
(nothing fitted), 1 the fit failed.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from softarm.errors import EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, ProblemsError, exit_codes_epilog

__all__ = ["build_parser", "DEFAULT_FREE", "identify", "main", "PROG", "summary_of", "write_outputs"]

PROG = "identify.py"
DEFAULT_FREE = ("k1", "k2", "k3", "k4", "k5", "k6", "D", "alpha", "beta", "gamma", "n")
"""Estimated by default: everything but the normalisation (A) and the geometry."""


def build_parser():
    """The argument parser of ``identify.py``."""
    from softarm.cli_common import OneLineParser

    parser = OneLineParser(
        prog=PROG,
        description="Identify the soft arm's plant parameters (stiffness k1..k6, D, alpha, beta, gamma, "
                    "n; A fixed as the normalisation) from time-series logs by simulation error, and "
                    "write the parameter set, its uncertainty, the fit figures and plots.",
        epilog=exit_codes_epilog((0, 1, 2)))
    parser.add_argument("logs", nargs="+", metavar="LOG.csv", help="estimation logs (timeseries.csv)")
    parser.add_argument("--validate", nargs="+", default=[], metavar="LOG.csv",
                        help="validation logs (not fitted; the RMSE on them is reported)")
    parser.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                        help="fix a parameter at a value (k1..k6, D, alpha, A, beta, gamma, n)")
    parser.add_argument("--free", action="append", default=[], metavar="NAME",
                        help="estimate this parameter too (e.g. --free A, then fix the normalisation "
                             "some other way)")
    parser.add_argument("--initial", metavar="PARAMS.toml",
                        help="start values (a parameter file); nominal (the committed FMU) by default")
    parser.add_argument("--out", type=Path, default=Path("results/identification"), metavar="DIR",
                        help="output folder (default results/identification)")
    parser.add_argument("--time-column", metavar="NAME", help="time column (default t or time)")
    parser.add_argument("--angle-column", metavar="NAME", help="angle column (default q_measured or q)")
    parser.add_argument("--moment-column", metavar="NAME", help="moment column (default u)")
    parser.add_argument("--frame-column", metavar="NAME",
                        help="frame-number column (default frame_number when present; '' for none)")
    parser.add_argument("--no-global", action="store_true", help="skip the global stage (local fit only)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the global stage (default 0)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run the fit on an embedded Dask cluster of N worker processes (default: in "
                            "this process); same result")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the fit on an existing Dask cluster: tcp://HOST:PORT or a scheduler file "
                            "(as softarm-sweep --scheduler)")
    parser.add_argument("--ssv", action="store_true", help="also write identified.ssv (SSP 1.0)")
    parser.add_argument("--no-plots", action="store_true", help="skip the plots")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return parser


def _settings(args):
    from softarm.cli_common import UsageError as LineUsage, parse_pairs
    from softarm.errors import Problem, UsageError
    from softarm.identification.normalisation import DEFAULT_NORMALISATION
    from softarm.identification.params_file import plant_parameters
    from softarm.identification.simulate import MODEL_PARAMETERS

    problems = []
    try:
        fixes = parse_pairs(args.fix, "--fix pair")
    except LineUsage as exc:
        raise UsageError([str(exc)]) from None
    fixed = {}
    for name, text in fixes.items():
        key = name.replace("[", "").replace("]", "")
        if key not in MODEL_PARAMETERS:
            problems.append(Problem(f"--fix {name}", f"unknown; choose from {', '.join(MODEL_PARAMETERS)}"))
            continue
        try:
            fixed[key] = float(text)
        except ValueError:
            problems.append(Problem(f"--fix {name}", f"{text!r} is not a number"))
    for name in args.free:
        if name not in MODEL_PARAMETERS:
            problems.append(Problem(f"--free {name}", f"unknown; choose from {', '.join(MODEL_PARAMETERS)}"))
        if name in fixed:
            problems.append(Problem(f"--free {name}", "also given to --fix"))
    if problems:
        raise UsageError(problems)
    start = plant_parameters(args.initial) if args.initial else None
    if start is None:
        from softarm.model import nominal_parameters

        start = nominal_parameters()
    free = [n for n in MODEL_PARAMETERS if (n in DEFAULT_FREE or n in args.free) and n not in fixed]
    normalisation = None if "A" in free else DEFAULT_NORMALISATION
    if normalisation is not None and "A" not in fixed:
        fixed["A"] = normalisation.value
    elif "A" in fixed and normalisation is not None:
        from softarm.identification.normalisation import Normalisation

        normalisation = Normalisation("A", fixed["A"])
    return start, free, fixed, normalisation


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``identify.py``; return the exit code."""
    from softarm.cli_common import fail
    from softarm.identification.logs import read_log

    args = build_parser().parse_args(argv)
    t_start = time.perf_counter()
    try:
        start, free, fixed, normalisation = _settings(args)
        columns = dict(time_column=args.time_column, angle_column=args.angle_column,
                       moment_column=args.moment_column, frame_column=args.frame_column)
        problems, logs, validation = [], [], []
        for group, paths in ((logs, args.logs), (validation, args.validate)):
            for path in paths:
                try:
                    group.append(read_log(path, **columns))
                except ProblemsError as exc:
                    problems.extend(exc.problems)
        if problems:
            raise ProblemsError(problems)
    except ProblemsError as exc:
        for problem in exc.problems:
            print(f"{PROG}: error: {problem}", file=sys.stderr)
        return EXIT_USAGE
    if args.workers is not None and args.workers < 1:
        return fail(PROG, f"--workers must be >= 1, not {args.workers}")
    try:
        with _cluster(args) as cluster:
            outcome = identify(logs, validation, start, free, fixed, normalisation,
                               global_stage=not args.no_global, seed=args.seed, cluster=cluster)
    except (OSError, TimeoutError) as exc:
        return fail(PROG, f"cannot reach the Dask scheduler {args.scheduler}: {exc}")
    except (ArithmeticError, ValueError, RuntimeError) as exc:
        return fail(PROG, f"the fit failed: {exc}", EXIT_RUN_FAILED)
    outcome["wall_time_s"] = time.perf_counter() - t_start
    files = write_outputs(args.out, outcome, ssv=args.ssv, plots=not args.no_plots)
    outcome["wall_time_s"] = time.perf_counter() - t_start
    summary = summary_of(outcome, files)
    if args.json:
        from softarm.simulation.files import finite_or_none

        print(json.dumps(finite_or_none(summary), allow_nan=False))
    else:
        print(f"fit RMSE {summary['fit_rmse_rad']:.4g} rad, validation RMSE "
              f"{_fmt(summary['validation_rmse_rad'])} rad (nominal model: {_fmt(outcome['nominal_validation_rmse_rad'])}); "
              f"{summary['normalisation']}; {summary['wall_time_s']:.1f} s; results in {args.out}")
        for warning in summary["warnings"]:
            print(f"{PROG}: warning: {warning}", file=sys.stderr)
    return EXIT_OK


@contextlib.contextmanager
def _cluster(args):
    """The ClusterMap of --workers / --scheduler (None: in this process); closed on exit."""
    if args.workers is None and args.scheduler is None:
        yield None
        return
    from softarm.experiments.cluster import ClusterMap, connect, local_client

    own = None
    if args.scheduler is not None:
        client = connect(args.scheduler)
    else:
        own, client = local_client(args.workers)
    try:
        yield ClusterMap(client)
    finally:
        client.close()
        if own is not None:
            own.close()


def _fmt(value) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.4g}"


def identify(logs, validation, start, free, fixed, normalisation, global_stage=True, seed=0,
             cluster=None) -> dict:
    """Fit, then simulate every log with the result; a dict of everything reported.

    ``cluster``: a :class:`~softarm.experiments.cluster.ClusterMap` the fit's
    global stage and refinements run on (the same result as without).
    """
    from softarm.identification.fit import FitProblem, fit, rmse_of
    from softarm.identification.report import warnings_of

    problem = FitProblem(logs, start, free, fixed, global_stage=global_stage)
    result = fit(problem, global_stage=global_stage, seed=seed, cluster=cluster)
    check = FitProblem(validation, start, [], result.values, global_stage=False) if validation else None
    runs = []
    for role, data in (("estimation", problem.data), ("validation", check.data if check else [])):
        for d in data:
            q, z = d.fine.simulate(result.vector())
            runs.append({"role": role, "name": d.log.path, "meas_t": d.log.meas_t, "meas_q": d.log.meas_q,
                         "sim_q": d.at_measurements(q), "t": d.log.t, "q": q, "z": z, "log": d.log})
    val_rmse = rmse_of(np.concatenate([r["sim_q"] - r["meas_q"] for r in runs if r["role"] == "validation"])) \
        if validation else math.nan
    nominal_val = math.nan
    if check is not None:
        nominal = FitProblem(validation, start, [], fixed={}, global_stage=False)
        nominal_val = rmse_of(nominal.residual(np.zeros(0)))
    from softarm.identification.params_file import plant_parameters

    params = plant_parameters(result.values, base=start)
    return {"result": result, "runs": runs, "params": params, "normalisation": normalisation,
            "validation_rmse_rad": val_rmse, "nominal_validation_rmse_rad": nominal_val,
            "nominal_fit_rmse_rad": result.start_rmse, "warnings": warnings_of(result),
            "logs": logs, "validation": validation, "fixed": fixed}


def summary_of(outcome: dict, files: dict) -> dict:
    """The ``--json`` object (see docs/identification.md)."""
    result = outcome["result"]
    return {
        "parameters": [{"name": n, "value": result.values[n],
                        "stderr": result.stderr.get(n) if n in result.free else None,
                        "estimated": n in result.free} for n in result.values],
        "fit_rmse_rad": result.rmse,
        "validation_rmse_rad": outcome["validation_rmse_rad"],
        "nominal_validation_rmse_rad": outcome["nominal_validation_rmse_rad"],
        "normalisation": (outcome["normalisation"].describe() if outcome["normalisation"]
                          else "none (A estimated; the result is one member of an equivalent family)"),
        "converged": result.converged,
        "wall_time_s": outcome["wall_time_s"],
        "warnings": outcome["warnings"],
        "files": {k: str(v) for k, v in files.items()},
    }


def write_outputs(out: Path, outcome: dict, ssv: bool = False, plots: bool = True) -> dict:
    """``identified.toml``, ``report.json``, plots and optionally ``identified.ssv``."""
    from softarm.identification.params_file import to_fmu_names, write_parameter_file
    from softarm.identification.report import effective_stiffness, write_plots
    from softarm.identification.ssp import write_ssv
    from softarm.simulation.files import write_json

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    result, params = outcome["result"], outcome["params"]
    fmu_values = to_fmu_names(result.values)
    fmu_values.update(L=params.L, m=params.m, g=params.g)
    norm = outcome["normalisation"]
    fit_table = {"rmse_rad": result.rmse, "validation_rmse_rad": outcome["validation_rmse_rad"],
                 "nominal_fit_rmse_rad": outcome["nominal_fit_rmse_rad"],
                 "nominal_validation_rmse_rad": outcome["nominal_validation_rmse_rad"],
                 "converged": result.converged, "estimated": ", ".join(result.free),
                 "wall_time_s": outcome["wall_time_s"]}
    sources = [{"role": "estimation", **{k: v for k, v in log.describe().items() if k in ("path", "sha256")}}
               for log in outcome["logs"]]
    sources += [{"role": "validation", **{k: v for k, v in log.describe().items() if k in ("path", "sha256")}}
                for log in outcome["validation"]]
    files = {"parameters": out / "identified.toml", "report": out / "report.json"}
    write_parameter_file(files["parameters"], fmu_values,
                         stderr=to_fmu_names({n: result.stderr[n] for n in result.free}),
                         normalisation=norm.as_dict() if norm else {"fixed": "none"},
                         fit=fit_table, sources=sources,
                         header="SoftArm plant parameters identified by identify.py (docs/identification.md).\n"
                                "Use: cosimulate.py --plant-file THIS, hil_experiment.py (controller model).")
    report = {"parameters": {n: {"value": result.values[n], "stderr": result.stderr.get(n),
                                 "estimated": n in result.free,
                                 "ci95": ([result.values[n] - 1.96 * result.stderr[n],
                                           result.values[n] + 1.96 * result.stderr[n]]
                                          if n in result.free else None),
                                 "bounds": result.bounds.get(n)} for n in result.values},
              "free": result.free, "correlation": result.correlation.tolist(),
              "effective_stiffness": effective_stiffness(result),
              "normalisation": norm.as_dict() if norm else None,
              "fit_rmse_rad": result.rmse, "validation_rmse_rad": outcome["validation_rmse_rad"],
              "nominal_fit_rmse_rad": outcome["nominal_fit_rmse_rad"],
              "nominal_validation_rmse_rad": outcome["nominal_validation_rmse_rad"],
              "converged": result.converged, "message": result.message, "stages": result.stages,
              "evaluations": result.evaluations, "warnings": outcome["warnings"],
              "logs": [log.describe() | {"role": "estimation"} for log in outcome["logs"]]
              + [log.describe() | {"role": "validation"} for log in outcome["validation"]],
              "wall_time_s": outcome["wall_time_s"]}
    write_json(files["report"], report)
    if ssv:
        files["ssv"] = write_ssv(out / "identified.ssv",
                                 {k: v for k, v in fmu_values.items() if not isinstance(v, bool)})
    if plots:
        files.update({f"plot_{k}": v for k, v in write_plots(out / "plots", outcome["runs"], result, params).items()})
    return files


if __name__ == "__main__":
    sys.exit(main())
