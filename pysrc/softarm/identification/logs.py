"""Identification data from time-series CSV files, checked.

:func:`read_log` reads the project's own time series (co-simulation and HIL
``timeseries.csv``) and any CSV with time, angle and moment columns named by
the caller. What is taken from a file:

- the input: the moment ``u`` of each row, held until the next row (the loop
  holds ``u`` over a control period);
- the data: the angle. In a HIL log the angle is the raw tracker angle
  ``q_measured``, and only rows where ``frame_number`` changes are
  measurements (the rig's loop runs faster than the tracker's 40 Hz, and
  between frames it holds the last one); each is placed at the time the
  frame arrived, ``t - frame_age``. Elsewhere every row is a measurement.

Every problem with a file (missing column, non-numeric or non-finite cell,
time not increasing, too short, no excitation) is collected into one
:class:`LogError`, a :class:`~softarm.errors.ProblemsError`.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from softarm.errors import Problem, ProblemsError
from softarm.simulation.files import sha256_of

__all__ = ["LogData", "LogError", "MIN_MEASUREMENTS", "MIN_SPAN_S", "read_log"]

MIN_MEASUREMENTS = 50
"""Fewest angle measurements a log must have."""
MIN_SPAN_S = 5.0
"""Shortest time span a log must cover [s]."""
MIN_ANGLE_RANGE = 0.02
"""Smallest peak-to-peak angle [rad] counted as excitation (below it the arm barely moved)."""


class LogError(ProblemsError):
    """A log that cannot be used; ``problems`` lists each problem with its file and line."""


@dataclass
class LogData:
    """One log, ready for simulation and fitting.

    Attributes
    ----------
    path : str
    sha256 : str
    kind : str
        ``"hil"`` (frame column present) or ``"timeseries"``.
    t : ndarray (N+1,)
        Row times [s]: the simulation grid.
    u : ndarray (N,)
        Moment [N m] held over ``[t[i], t[i+1])``.
    meas_t, meas_q : ndarray
        Times [s] and angles [rad] of the measurements.
    columns : dict
        Which column gave what.
    """

    path: str
    sha256: str
    kind: str
    t: np.ndarray
    u: np.ndarray
    meas_t: np.ndarray
    meas_q: np.ndarray
    columns: dict = field(default_factory=dict)
    rows: int = 0

    @property
    def duration(self) -> float:
        """Time span of the log [s]."""
        return float(self.t[-1] - self.t[0])

    def describe(self) -> dict:
        """JSON-ready summary (path, sha256, counts)."""
        return {"path": self.path, "sha256": self.sha256, "kind": self.kind, "rows": self.rows,
                "measurements": int(len(self.meas_q)), "duration_s": self.duration,
                "columns": self.columns}


def _pick(header: List[str], given: Optional[str], defaults, what: str, flag: str, where: str,
          problems: list) -> Optional[str]:
    if given is not None:
        if given not in header:
            problems.append(Problem(where, f"no column {given!r} ({flag}); the header has {header}"))
            return None
        return given
    for name in defaults:
        if name in header:
            return name
    problems.append(Problem(where, f"no {what} column (looked for {', '.join(defaults)}; name it "
                                   f"with {flag}); the header has {header}"))
    return None


def read_log(path, time_column: Optional[str] = None, angle_column: Optional[str] = None,
             moment_column: Optional[str] = None, frame_column: Optional[str] = None) -> LogData:
    """Read and check one log.

    Parameters
    ----------
    path : path-like
        CSV with a header row.
    time_column, angle_column, moment_column : str, optional
        Column names; default ``t`` (or ``time``), ``q_measured`` (or ``q``)
        and ``u``.
    frame_column : str, optional
        Frame-number column; default ``frame_number`` when present. Use
        ``""`` to treat every row as a measurement.

    Raises
    ------
    LogError
        Listing every problem found.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise LogError([Problem(path, "no such file")])
    with open(path, newline="", encoding="utf-8", errors="replace") as handle:
        rows = [row for row in csv.reader(handle) if any(cell.strip() for cell in row)]
    problems: list = []
    if not rows:
        raise LogError([Problem(path, "empty file: expected a header row and data rows")])
    header = [cell.strip() for cell in rows[0]]
    where = f"{path}: line 1"
    t_name = _pick(header, time_column, ("t", "time"), "time", "--time-column", where, problems)
    q_name = _pick(header, angle_column, ("q_measured", "q"), "angle", "--angle-column", where, problems)
    u_name = _pick(header, moment_column, ("u",), "moment", "--moment-column", where, problems)
    if frame_column == "":
        f_name = None
    elif frame_column is not None:
        f_name = _pick(header, frame_column, (), "frame", "--frame-column", where, problems)
    else:
        f_name = "frame_number" if "frame_number" in header else None
    age_name = "frame_age" if f_name is not None and "frame_age" in header else None
    if problems:
        raise LogError(problems)
    names = [n for n in (t_name, q_name, u_name, f_name, age_name) if n is not None]
    index = {n: header.index(n) for n in names}
    values = {n: np.full(len(rows) - 1, np.nan) for n in names}
    bad_cells = []
    for i, row in enumerate(rows[1:]):
        for n in names:
            cell = row[index[n]].strip() if index[n] < len(row) else ""
            try:
                number = float(cell)
            except ValueError:
                bad_cells.append(Problem(f"{path}: line {i + 2}", f"{n} = {cell!r} is not a number"))
                continue
            values[n][i] = number
    problems.extend(bad_cells[:20])
    if len(bad_cells) > 20:
        problems.append(Problem(path, f"... and {len(bad_cells) - 20} more non-numeric cells"))
    t = values[t_name]
    measured = np.ones(len(t), dtype=bool)
    if f_name is not None:
        frames = values[f_name]
        measured = np.concatenate(([True], np.diff(frames) != 0)) | ~np.isfinite(frames)
    for n in names:
        # Between tracker frames a HIL log leaves the raw angle empty (NaN): only
        # the rows that carry a new frame must have one.
        check = measured if n in (q_name, age_name) else np.ones(len(t), dtype=bool)
        bad = np.flatnonzero(~np.isfinite(values[n]) & check)
        bad = [int(b) for b in bad if not any(p.location == f"{path}: line {b + 2}" for p in bad_cells)]
        if bad:
            lines = ", ".join(str(b + 2) for b in bad[:10]) + (f" and {len(bad) - 10} more" if len(bad) > 10 else "")
            problems.append(Problem(f"{path}: lines {lines}", f"{n} is NaN or infinite"))
    finite_t = np.isfinite(t)
    steps = np.flatnonzero(~(np.diff(t) > 0) & finite_t[1:] & finite_t[:-1])
    for s in steps[:10]:
        problems.append(Problem(f"{path}: line {s + 3}", f"time {t[s + 1]!r} does not increase "
                                                          f"(line {s + 2}: {t[s]!r})"))
    if len(steps) > 10:
        problems.append(Problem(path, f"... time does not increase at {len(steps) - 10} more rows"))
    if problems:
        raise LogError(problems)
    q, u = values[q_name], values[u_name]
    if f_name is not None:
        new = measured
        meas_t = t[new] - (values[age_name][new] if age_name else 0.0)
        meas_q = q[new]
        keep = meas_t >= t[0]
        meas_t, meas_q = meas_t[keep], meas_q[keep]
        kind = "hil"
    else:
        meas_t, meas_q, kind = t.copy(), q.copy(), "timeseries"
    if len(meas_q) < MIN_MEASUREMENTS or t[-1] - t[0] < MIN_SPAN_S:
        problems.append(Problem(path, f"too short: {len(meas_q)} measurements over {t[-1] - t[0]:.3g} s; "
                                      f"at least {MIN_MEASUREMENTS} over {MIN_SPAN_S:g} s are needed"))
    elif np.ptp(u[:-1]) == 0.0 or np.ptp(meas_q) < MIN_ANGLE_RANGE:
        problems.append(Problem(path, f"no excitation: the moment spans {np.ptp(u[:-1]):.3g} N m and the "
                                      f"angle {np.ptp(meas_q):.3g} rad (at least {MIN_ANGLE_RANGE} rad "
                                      "is needed); run an excitation (docs/identification.md)"))
    if problems:
        raise LogError(problems)
    columns = {"time": t_name, "angle": q_name, "moment": u_name}
    if f_name:
        columns["frame"] = f_name
    if age_name:
        columns["frame_age"] = age_name
    return LogData(path=path, sha256=sha256_of(path), kind=kind, t=t, u=u[:-1], meas_t=meas_t,
                   meas_q=meas_q, columns=columns, rows=len(t))
