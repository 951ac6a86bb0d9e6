"""``python scripts/build_fmus.py``: rebuild ``fmus/`` from ``modelica/``.

Every FMU is built, validated with FMPy and simulated for its reference
results inside a temporary folder; only when all of that succeeded are the
files moved into place (each move is atomic), so a failure never leaves
half-written FMUs. ``--check`` builds the same way and compares with the
committed files instead of writing them.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from .. import paths
from ..errors import EXIT_OK, EXIT_USAGE, exit_codes_epilog
from . import assemble, packaging, reference_results
from .errors import ExportError
from .frontend import load
from .ode import to_ode
from .solver_settings import DEFAULT_REL_TOL
from .staleness import compare_trees

__all__ = ["build_into", "default_out", "main", "MODELS"]

MODELS = {
    "SoftArm.Plant": {},
}
"""Models exported into ``fmus/``, with their export options."""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="build_fmus.py",
        description="Regenerate the FMUs in fmus/ (FMI 2.0 and 3.0, Model Exchange and "
                    "Co-Simulation, linux64 and win64 binaries, sources) and their "
                    "reference results from the Modelica library.",
        epilog=exit_codes_epilog((EXIT_OK, EXIT_USAGE)) + " With --check: 1 when fmus/ is stale.")
    parser.add_argument("--library", type=Path, default=paths.LIBRARY_DIR,
                        help="Modelica library folder (default: modelica/SoftArm)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default: fmus/ of the repository)")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3), action="append",
                        dest="fmi_versions", help="FMI version to build; repeat for both "
                        "(default: 2 and 3)")
    parser.add_argument("--model", action="append", dest="models", choices=sorted(MODELS),
                        help="Modelica class to export (default: all of %(choices)s)")
    parser.add_argument("--check", action="store_true",
                        help="build in a temporary folder and compare with --out; exit 1 if "
                             "the committed files are stale; writes nothing")
    return parser


def build_into(folder: Path, library: Path, models: list[str], fmi_versions: list[int],
               log=print) -> list[Path]:
    """Build, validate and simulate every FMU into ``folder``/fmiN/.

    Returns the files written. Raises ExportError on any failure.
    """
    from fmpy.validation import validate_fmu

    written = []
    for model in models:
        flat = load(library, model, **MODELS.get(model, {}))
        for warning in flat.warnings:
            log(f"note: {model}: {warning}")
        ode = to_ode(flat)
        rel_tol = flat.experiment.get("Tolerance", DEFAULT_REL_TOL)
        for version in fmi_versions:
            target = folder / f"fmi{version}" / f"{assemble.model_identifier(model)}.fmu"
            target.parent.mkdir(parents=True, exist_ok=True)
            packaging.write_fmu(assemble.fmu_files(ode, version), target)
            problems = validate_fmu(str(target))
            if problems:
                raise ExportError(model, f"FMI {version} FMU fails validation:\n  "
                                  + "\n  ".join(problems))
            written.append(target)
            for name, content in reference_results.reference_files(target, rel_tol).items():
                (target.parent / name).write_bytes(content)
                written.append(target.parent / name)
            log(f"built {target.relative_to(folder)} ({target.stat().st_size} bytes)")
    return written


def default_out() -> Path | None:
    """Where the FMUs are rebuilt by default: ``SOFTARM_FMU_DIR``, else the checkout's ``fmus/``."""
    if os.environ.get("SOFTARM_FMU_DIR"):
        return paths.fmu_dir()
    root = paths.checkout_root()
    return None if root is None else root / "fmus"


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    args = _parser().parse_args(argv)
    out = args.out or default_out()
    if out is None:
        print("error: this is an installed copy of softarm, not a source checkout: "
              "give --out DIR for the FMUs", file=sys.stderr)
        return 2
    versions = sorted(set(args.fmi_versions or [2, 3]))
    models = args.models or sorted(MODELS)
    parent = out.parent if not args.check else None
    if parent is not None:
        parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=".build_fmus-", dir=parent))
    try:
        try:
            written = build_into(staging, args.library, models, versions)
        except ExportError as error:
            print(f"error: {error}", file=sys.stderr)
            print("nothing was written", file=sys.stderr)
            return 2
        if args.check:
            problems, notes = compare_trees(staging, out, [f"fmi{v}" for v in versions])
            for note in notes:
                print(f"note: {note}")
            for problem in problems:
                print(f"stale: {problem}")
            print("fmus/ is up to date" if not problems else
                  "fmus/ is stale: run python scripts/build_fmus.py")
            return 1 if problems else 0
        for path in written:
            destination = out / path.relative_to(staging)
            destination.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, destination)
        print(f"wrote {len(written)} files to {out}")
        return 0
    finally:
        shutil.rmtree(staging, ignore_errors=True)
