"""A study's results: the table of runs, its output folder, the summary.

Output folder of a study (``out_dir``):

- ``runs.csv``: one row per run (``run``, the varied inputs under their
  names, ``repeat``, ``seed``, ``status``, the metrics, ``steps``,
  ``wall_time_s``, ``message``). While the study runs, each finished row is
  appended and ``fsync``-ed, in completion order; at the end the file is
  rewritten atomically in run order. Floats are written with ``repr``
  (every bit kept).
- ``runs.json`` (the same rows), ``runs.parquet`` when pyarrow is installed;
- ``study.toml`` (a copy of the file) and ``study.json`` (its fingerprint,
  which ``resume`` checks, the run count, the columns, and the parameter
  files read with their sha256);
- ``summary.json``: per metric over the completed runs mean, std, min, max,
  p5/p50/p95, and the same grouped by each varied grid input;
- ``plots/`` (:mod:`softarm.experiments.sweep_plots`), and with
  ``keep_timeseries`` every run's ``timeseries/run_NNNNNN.csv``.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

from softarm.errors import Problem
from softarm.experiments.study import METRIC_NAMES, Study, StudyError
from softarm.simulation.files import atomic_write, finite_or_none, sha256_of, write_csv, write_json

__all__ = ["ResultsFolder", "StudyTable", "read_runs_csv", "row_columns", "summarize"]

TAIL_COLUMNS = ("repeat", "seed", "status") + METRIC_NAMES + ("steps", "wall_time_s", "message")
INT_COLUMNS = ("run", "repeat", "seed", "steps")
TEXT_COLUMNS = ("status", "message")


def row_columns(study: Study) -> List[str]:
    """The table's columns, in order."""
    return ["run", *study.input_names, *TAIL_COLUMNS]


def _cell(value) -> str:
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _line(row: dict, columns) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([_cell(row[c]) for c in columns])
    return buffer.getvalue()


def _parse(column: str, text: str, numeric_inputs: set):
    if column in INT_COLUMNS:
        return int(text)
    if column in TEXT_COLUMNS:
        return text
    if column in numeric_inputs or column in METRIC_NAMES or column == "wall_time_s":
        return float(text)
    return text


def read_runs_csv(path, study: Study) -> Dict[int, dict]:
    """Rows of a ``runs.csv`` by run index; a torn last line (no newline) is ignored."""
    path = Path(path)
    if not path.is_file():
        return {}
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]  # the line being written when the process died
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    columns = row_columns(study)
    if header is None:
        return {}
    if header != columns:
        raise StudyError([Problem(str(path), f"columns {header} are not those of this study {columns}")])
    numeric = {a.name for a in study.axes if a.dist is not None or a.scaled
               or all(isinstance(v, (int, float)) for v in a.values)}
    rows: Dict[int, dict] = {}
    for cells in reader:
        if len(cells) != len(columns):
            continue
        row = {c: _parse(c, v, numeric) for c, v in zip(columns, cells)}
        rows.setdefault(row["run"], row)  # the first finished copy of a run wins
    return rows


class ResultsFolder:
    """The output folder of one study: appends rows as they finish, writes the rest at the end.

    Raises
    ------
    StudyError
        ``out_dir`` already holds results and ``resume`` is False, or it holds
        another study's results.
    """

    def __init__(self, out_dir, study: Study, resume: bool = False):
        self.path = Path(out_dir)
        self.study = study
        self.columns = row_columns(study)
        self.runs_csv = self.path / "runs.csv"
        meta = self.path / "study.json"
        fingerprint = study.fingerprint()
        if self.runs_csv.exists() and not resume:
            raise StudyError([Problem(str(self.path), "already holds a study's results (runs.csv): "
                                      "use --resume to complete them, or another --out")])
        if resume and meta.is_file():
            saved = json.loads(meta.read_text(encoding="utf-8"))
            if saved.get("fingerprint") != fingerprint:
                raise StudyError([Problem(str(self.path), "holds the results of a different study (its runs "
                                          "differ from this file's): resume needs the same study file")])
        self.path.mkdir(parents=True, exist_ok=True)
        self._done = read_runs_csv(self.runs_csv, study) if resume else {}
        atomic_write(self.path / "study.toml", lambda f: f.write(study.text))
        # The parameter files' values are in the fingerprint; their paths and
        # hashes say where they came from (study.toml may not name them).
        files = {key: {"path": path, "sha256": sha256_of(path)}
                 for key, path in study.parameter_files.items()}
        write_json(meta, {"fingerprint": fingerprint, "source": study.source, "runs": len(study.runs()),
                          "columns": self.columns, "inputs": study.input_names, "parameter_files": files})
        # Rewrite what survived (dropping a torn line), then append from there.
        text = _line(dict(zip(self.columns, self.columns)), self.columns)
        text += "".join(_line(self._done[r], self.columns) for r in sorted(self._done))
        atomic_write(self.runs_csv, lambda f: f.write(text))
        self._file = open(self.runs_csv, "a", encoding="utf-8", newline="")

    def done_runs(self) -> Dict[int, dict]:
        """Rows already finished (``resume``)."""
        return dict(self._done)

    def append(self, row: dict) -> None:
        """Append one finished row and push it to disk."""
        self._file.write(_line(row, self.columns))
        self._file.flush()
        os.fsync(self._file.fileno())

    def write_timeseries(self, run: int, data: np.ndarray) -> None:
        folder = self.path / "timeseries"
        folder.mkdir(exist_ok=True)
        write_csv(folder / f"run_{run:06d}.csv", data)

    def finish(self, table: "StudyTable", plots: bool = True) -> None:
        """Rewrite ``runs.csv`` in run order, write ``runs.json``, parquet, the summary and the plots."""
        self._file.close()
        text = _line(dict(zip(self.columns, self.columns)), self.columns)
        text += "".join(_line(row, self.columns) for row in table.rows)
        atomic_write(self.runs_csv, lambda f: f.write(text))
        write_json(self.path / "runs.json", {"columns": self.columns, "rows": table.rows})
        _write_parquet(self.path / "runs.parquet", table)
        write_json(self.path / "summary.json", table.summary())
        if plots and table.rows:
            from softarm.experiments.sweep_plots import plot_study

            plot_study(table, self.path / "plots")


def _write_parquet(path: Path, table: "StudyTable") -> None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return
    columns = {c: [row[c] for row in table.rows] for c in table.columns}
    pq.write_table(pa.table(columns), str(path))


def _stats(values) -> Dict[str, float]:
    v = np.asarray([x for x in values if isinstance(x, float) and math.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"n": 0, "mean": math.nan, "std": math.nan, "min": math.nan, "max": math.nan,
                "p5": math.nan, "p50": math.nan, "p95": math.nan}
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(v.size), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "min": float(v.min()), "max": float(v.max()), "p5": float(p5), "p50": float(p50),
            "p95": float(p95)}


def summarize(study: Study, rows: List[dict]) -> dict:
    """Per metric over the completed runs, overall and grouped by each varied grid input."""
    completed = [r for r in rows if r["status"] == "completed"]
    statuses: Dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    summary: Dict[str, Any] = {
        "runs": len(rows), "completed": len(completed), "statuses": statuses,
        "metrics": {m: _stats([r[m] for r in completed]) for m in METRIC_NAMES},
        "by_input": {},
    }
    for axis in study.axes:
        if axis.values is None:
            continue
        groups = {}
        for value in axis.values:
            group = [r for r in rows if r[axis.name] == value]
            done = [r for r in group if r["status"] == "completed"]
            groups[_cell(value)] = {"runs": len(group), "completed": len(done),
                                    **{m: _stats([r[m] for r in done]) for m in METRIC_NAMES}}
        summary["by_input"][axis.name] = groups
    return summary


class StudyTable:
    """The rows of a study (run order) and how they were produced."""

    def __init__(self, study: Study, rows: List[dict], executor: str = "serial", workers: int = 1,
                 wall_time_s: float = math.nan, executed: int = 0, lost: Optional[list] = None,
                 running_time_s: float = math.nan):
        self.study = study
        self.rows = rows
        self.columns = row_columns(study)
        self.executor = executor
        self.workers = workers
        self.wall_time_s = wall_time_s
        self.executed = executed
        self.lost = list(lost or [])
        self.running_time_s = running_time_s
        """Wall time from the first submitted run to the last result (no cluster start-up, no worker set-up) [s]."""

    def __len__(self) -> int:
        return len(self.rows)

    def column(self, name: str) -> list:
        """One column as a list."""
        return [row[name] for row in self.rows]

    @property
    def complete(self) -> bool:
        """True when every run of the study has a row."""
        return len(self.rows) == len(self.study.runs())

    def summary(self) -> dict:
        """See :func:`summarize`."""
        return summarize(self.study, self.rows)

    def to_pandas(self):
        """The rows as a :class:`pandas.DataFrame` (pandas must be installed)."""
        import pandas as pd

        return pd.DataFrame(self.rows, columns=self.columns)

    def report(self) -> dict:
        """The ``--json`` object of ``scripts/sweep.py``."""
        failed = sum(1 for r in self.rows if r["status"] != "completed")
        summary = self.summary()
        running = self.running_time_s
        rate = self.executed / running if running and running > 0 else math.nan
        return finite_or_none({
            "runs": len(self.study.runs()), "completed": len(self.rows) - failed, "failed": failed,
            "missing": len(self.study.runs()) - len(self.rows), "lost": len(self.lost),
            "executed": self.executed,
            "wall_time_s": self.wall_time_s, "running_time_s": running, "runs_per_s": rate,
            "executor": self.executor,
            "workers": self.workers,
            "metrics": {m: {k: s[k] for k in ("mean", "std", "min", "max")}
                        for m, s in summary["metrics"].items()},
        })
