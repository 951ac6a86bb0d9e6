"""The result folder of a run: prepared before it, completed after it.

:func:`prepare_output` refuses a path that is not a folder and removes the
outputs of an earlier run (only those); :func:`save_data` moves the streamed
time series into place and writes the final metadata; :func:`save_plots`
draws the plots (long runs decimated) with a title that says how the run
ended.
"""

from __future__ import annotations

import math
import os
import shutil
from pathlib import Path
from typing import Dict, List

from softarm.errors import Problem, ProblemsError
from softarm.simulation.loop import COMPLETED, INTERRUPTED, RunResult

__all__ = ["OUTPUT_NAMES", "PLOT_POINTS", "full_title", "prepare_output", "save_data", "save_plots"]

OUTPUT_NAMES = ("timeseries.csv", "live.csv", "metadata.json", "plots")
"""What a run writes into its folder; an earlier run's copies are removed first (nothing else is)."""
PLOT_POINTS = 200_000
"""Most points drawn per curve (longer runs are drawn decimated; the files keep every row)."""


def prepare_output(out_dir, also: tuple = ()) -> Path:
    """The result folder, created; outputs of an earlier run in it removed.

    ``also`` names further outputs of this kind of run (the emulator's event
    log, when the run starts the emulator itself).

    Raises
    ------
    ProblemsError
        When ``out_dir`` exists and is not a folder (a file, ``/dev/null``),
        or cannot be created.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ProblemsError([Problem("--out", f"{out} exists and is not a folder; give a folder for the results")])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ProblemsError([Problem("--out", f"cannot create the result folder {out}: {exc.strerror}")]) from None
    for name in OUTPUT_NAMES + tuple(also):
        stale = out / name
        if stale.is_dir() and not stale.is_symlink():
            shutil.rmtree(stale)
        elif stale.exists() or stale.is_symlink():
            stale.unlink()
    return out


def save_data(out: Path, result: RunResult, meta: dict, live) -> Dict[str, Path]:
    """Move the streamed time series into place (or write it), then the final metadata."""
    from softarm.simulation.files import write_csv, write_json

    csv = out / "timeseries.csv"
    if live is not None and Path(live).is_file():
        os.replace(live, csv)  # the streamed file is complete once the recorder closed
    else:
        write_csv(csv, result.data)
    meta["files"] = {"csv": csv.name, "json": "metadata.json"}
    meta["time_series"] = csv.name
    return {"csv": csv, "json": write_json(out / "metadata.json", meta)}


def save_plots(out: Path, result: RunResult, meta: dict, plant_parameters, title: str) -> Dict[str, Path]:
    """The plots (long runs drawn decimated), then the metadata naming them."""
    from softarm.simulation.files import write_json
    from softarm.simulation.plots import plot_run

    data = result.data
    if len(data) > PLOT_POINTS:
        data = data[:: int(math.ceil(len(data) / PLOT_POINTS))]
    drawn = plot_run(data, out / "plots", parameters=plant_parameters, title=title)
    meta["files"].update({k: str(Path(v).relative_to(out)) for k, v in drawn.items()})
    write_json(out / "metadata.json", meta)
    return dict(drawn)


def full_title(title: str, result: RunResult, notes: List[str]) -> str:
    parts = [title] if title else []
    if result.stop_reason == INTERRUPTED:
        parts.insert(0, f"INTERRUPTED at t = {result.fault_time or 0:.4g} s")
    elif result.stop_reason != COMPLETED:
        parts.insert(0, f"STOPPED ({result.stop_reason}) at t = {result.fault_time or 0:.4g} s")
    if any("valid" in n for n in notes):
        parts.append("left the model's valid range")
    parts.append(f"RMSE {result.metrics.rmse:.3g} rad")
    return "; ".join(parts)
