"""``scripts/sweep.py``: run a study file (see --help and docs/sweeps.md).

::

    sweep.py STUDY.toml [--workers N] [--scheduler ADDRESS] [--serial] [--out DIR]
             [--resume] [--json] [--keep-timeseries] [--no-plots] [--run N] [--check]
"""

from __future__ import annotations

import json
import math
import signal
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from softarm.cli_common import OneLineParser, fail
from softarm.errors import (EXIT_INTERRUPTED, EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, ProblemsError,
                            exit_codes_epilog)

__all__ = ["build_parser", "main", "PROG", "Progress"]

PROG = "sweep.py"


def build_parser() -> OneLineParser:
    """The argument parser of ``sweep.py``."""
    parser = OneLineParser(
        prog=PROG,
        description="Run a study (a TOML file: base scenario, variations, seeds) and write one table "
                    "of runs, a summary and plots. By default on an embedded Dask LocalCluster with "
                    "one single-threaded worker process per core.",
        epilog=exit_codes_epilog((EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_INTERRUPTED))
        + " Failed simulations are rows of the table (status, message), not an error; 1 means some "
          "runs could not be executed (lost workers) and --resume will run them.")
    parser.add_argument("study", type=Path, metavar="STUDY.toml", help="the study file")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="local cluster size (default: the number of cores)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="use an existing Dask cluster: tcp://HOST:PORT or a scheduler file")
    where.add_argument("--serial", action="store_true",
                       help="run in this process, one run after the other (debugging; the reference "
                            "for determinism)")
    parser.add_argument("--out", type=Path, default=None, metavar="DIR",
                        help="output folder (default results/sweeps/<study name>)")
    parser.add_argument("--resume", action="store_true",
                        help="keep the finished rows in DIR/runs.csv and run only the rest")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout; no progress")
    parser.add_argument("--keep-timeseries", action="store_true",
                        help="also write every run's time series (DIR/timeseries/run_NNNNNN.csv)")
    parser.add_argument("--no-plots", action="store_true", help="skip the plots")
    parser.add_argument("--run", type=int, default=None, metavar="N",
                        help="re-run run N alone (from its row: same inputs and seed) and write its "
                             "full result folder (time series, plots) to DIR/run-N")
    parser.add_argument("--plant-file", type=Path, default=None, metavar="PARAMS.toml",
                        help="the plant's parameters from a parameter file (identify.py's identified.toml); "
                             "replaces [scenario] plant_file, [scenario.plant] entries override it")
    parser.add_argument("--model-file", type=Path, default=None, metavar="PARAMS.toml",
                        help="the controller's model from a parameter file; replaces [scenario] model_file, "
                             "[scenario.model] entries override it")
    parser.add_argument("--check", action="store_true",
                        help="only check the study file and print its run count")
    return parser


class Progress:
    """Progress lines on stderr: runs done / total, failures, rate, ETA (at most one a second)."""

    def __init__(self, stream=sys.stderr, interval: float = 1.0):
        self.stream = stream
        self.interval = interval
        self._last = 0.0

    def dashboard(self, link: Optional[str]) -> None:
        if link:
            print(f"{PROG}: Dask dashboard at {link}", file=self.stream, flush=True)

    def __call__(self, done, total, failed, rate, eta, final) -> None:
        now = time.monotonic()
        if not final and now - self._last < self.interval:
            return
        self._last = now
        eta_text = f"ETA {eta:.0f} s" if math.isfinite(eta) else "ETA ?"
        text = (f"{PROG}: {done}/{total} runs, {failed} failed, "
                f"{rate:.2f} runs/s" if math.isfinite(rate) else f"{PROG}: {done}/{total} runs, {failed} failed")
        print(f"{text}, {eta_text}" if not final else text, file=self.stream, flush=True)


def _terminate(signum, frame):
    # SIGTERM (a batch system's time limit) stops the study like Ctrl-C: finished rows are kept.
    raise KeyboardInterrupt


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run ``sweep.py`` with ``argv``; return the exit code."""
    from softarm.experiments.study_file import load_study
    from softarm.experiments.cluster import connect
    from softarm.experiments.sweep import rerun, run_study

    args = build_parser().parse_args(argv)
    if args.workers is not None and args.workers < 1:
        return fail(PROG, f"--workers must be >= 1, not {args.workers}")
    try:
        study = load_study(args.study, files={"plant_file": args.plant_file, "model_file": args.model_file})
    except ProblemsError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    runs = study.runs()
    out = args.out if args.out is not None else Path("results") / "sweeps" / (study.name or args.study.stem)
    if args.check:
        print(json.dumps({"study": str(args.study), "runs": len(runs), "inputs": study.input_names})
              if args.json else f"{args.study}: {len(runs)} runs, varying {', '.join(study.input_names) or 'nothing'}")
        return EXIT_OK
    if args.run is not None:
        try:
            result, _, files = rerun(study, args.run, out / f"run-{args.run}", plots=not args.no_plots)
        except ProblemsError as exc:
            return fail(PROG, exc)
        m = result.metrics
        print(json.dumps({"run": args.run, "stop_reason": result.stop_reason, "rmse": m.rmse,
                          "out": str(out / f"run-{args.run}")}) if args.json
              else f"run {args.run}: {result.message}; RMSE {m.rmse:.6g} rad; results in {out / f'run-{args.run}'}")
        return EXIT_OK if result.completed else EXIT_RUN_FAILED
    client = None
    if args.scheduler is not None:
        try:
            client = connect(args.scheduler)
        except (OSError, TimeoutError, ValueError) as exc:
            return fail(PROG, f"cannot reach the Dask scheduler {args.scheduler}: {exc}")
    progress = None if args.json else Progress()
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        table = run_study(study, client=client, out_dir=out, workers=args.workers, serial=args.serial,
                          resume=args.resume, keep_timeseries=args.keep_timeseries, progress=progress,
                          plots=not args.no_plots)
    except ProblemsError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        from softarm.experiments.results_table import read_runs_csv

        saved = len(read_runs_csv(out / "runs.csv", study))
        return fail(PROG, f"interrupted: {saved} of {len(runs)} runs saved in {out / 'runs.csv'}; "
                    "--resume runs the rest", EXIT_INTERRUPTED)
    finally:
        signal.signal(signal.SIGTERM, previous)
        if client is not None:
            client.close()
    report = table.report()
    report["out"] = str(out)
    if args.json:
        print(json.dumps(report, allow_nan=False))
    else:
        rmse = report["metrics"]["rmse"]
        print(f"{study.source}: {report['completed']} of {report['runs']} runs completed, {report['failed']} "
              f"failed, {report['runs_per_s'] or float('nan'):.3g} runs/s on {report['executor']} "
              f"({report['workers']} workers); RMSE mean {rmse['mean'] if rmse['mean'] is not None else 'n/a'}; "
              f"results in {out}")
    if table.lost or not table.complete:
        return fail(PROG, f"{len(runs) - len(table.rows)} runs were lost with their workers; --resume runs "
                    "them", EXIT_RUN_FAILED)
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
