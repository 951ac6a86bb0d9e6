"""Row recorder for the closed loop: in memory, optionally streamed to CSV.

The loop appends one tuple of floats per communication step. Appending a
tuple to a Python list is the cheapest way to record from Python (no per-value
NumPy scalar work); the structured array is built once, at the end. For long
runs on the rig the rows can also be streamed to a CSV file while the run goes,
so a crash or a power cut loses at most ``flush_rows`` rows or
``flush_interval_s`` seconds of data.
"""

import os
import time
from pathlib import Path
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

BASE_COLUMNS: Tuple[str, ...] = ("t", "q_ref", "q", "qd", "z", "zhat", "u", "error")
"""Columns every run records, in this order; plant ``extra_columns`` follow.

``t`` [s], ``q_ref`` reference angle [rad], ``q``/``qd`` measured angle [rad]
and velocity [rad/s], ``z`` true Bouc-Wen state (NaN on the rig), ``zhat`` the
controller's estimate (NaN if it has none), ``u`` the moment applied over the
next step [N m], ``error`` = ``q_ref - q`` [rad].
"""


def csv_header(columns: Sequence[str]) -> str:
    """CSV header line: ``t`` is written as ``time`` (FMI cross-check CSV, FMPy's ``read_csv``)."""
    return ",".join("time" if c == "t" else c for c in columns) + "\n"


def format_row(row: Sequence[float]) -> str:
    """One CSV line; ``repr`` keeps every float exactly (17 significant digits)."""
    return ",".join([repr(float(v)) for v in row]) + "\n"


class Recorder:
    """Collects the loop's rows; optionally streams them to a CSV file.

    Parameters
    ----------
    columns : sequence of str
        Column names, ``t`` first (the loop passes
        ``BASE_COLUMNS + plant.extra_columns``).
    stream_path : path-like, optional
        If given, rows are appended to this CSV file during the run (header
        first), flushed and ``fsync``-ed every ``flush_rows`` rows or
        ``flush_interval_s`` seconds, whichever comes first.
    flush_rows : int
        Maximum number of rows kept unwritten when streaming.
    flush_interval_s : float
        Maximum wall-clock age of unwritten rows when streaming [s].

    Notes
    -----
    The streamed file's first column is called ``time`` (see
    :func:`csv_header`). It is a live log for the rig; the final result CSV written
    by :func:`softarm.simulation.results.write_results` is written atomically
    from :meth:`to_array`.
    """

    def __init__(self, columns: Sequence[str], stream_path: Optional[Union[str, os.PathLike]] = None,
                 flush_rows: int = 100, flush_interval_s: float = 0.1):
        columns = tuple(columns)
        problems = []
        if not columns or columns[0] != "t":
            problems.append("the first column must be 't'")
        duplicates = sorted({c for c in columns if columns.count(c) > 1})
        if duplicates:
            problems.append(f"duplicate column names {duplicates}")
        if flush_rows < 1:
            problems.append(f"flush_rows must be >= 1, not {flush_rows}")
        if not flush_interval_s > 0:
            problems.append(f"flush_interval_s must be > 0, not {flush_interval_s}")
        if problems:
            raise ValueError("Recorder: " + "; ".join(problems))
        self.columns = columns
        self.rows: List[Tuple[float, ...]] = []
        self.stream_path = Path(stream_path) if stream_path is not None else None
        self._flush_rows = int(flush_rows)
        self._flush_interval = float(flush_interval_s)
        self._file = None
        self._written = 0
        self._last_flush = time.monotonic()
        if self.stream_path is not None:
            self._file = open(self.stream_path, "w", encoding="utf-8", newline="")
            self._file.write(csv_header(self.columns))
            self._file.flush()
            # Streaming needs a check per row; without it append is list.append.
            self.append = self._append_streaming
        else:
            self.append = self.rows.append

    def __len__(self) -> int:
        return len(self.rows)

    def append(self, row: Tuple[float, ...]) -> None:
        """Record one row (a tuple with one float per column)."""
        self.rows.append(row)

    def _append_streaming(self, row: Tuple[float, ...]) -> None:
        self.rows.append(row)
        if (len(self.rows) - self._written >= self._flush_rows
                or time.monotonic() - self._last_flush >= self._flush_interval):
            self.flush()

    def flush(self) -> None:
        """Write the rows not yet streamed and push them to disk (no-op without streaming)."""
        if self._file is None:
            return
        pending = self.rows[self._written:]
        if pending:
            self._file.write("".join(format_row(r) for r in pending))
            self._written += len(pending)
        self._file.flush()
        os.fsync(self._file.fileno())
        self._last_flush = time.monotonic()

    def close(self) -> None:
        """Flush and close the stream file, if any. Safe to call twice."""
        if self._file is not None:
            try:
                self.flush()
            finally:
                self._file.close()
                self._file = None

    def to_array(self) -> np.ndarray:
        """All rows so far as a structured array with one float64 field per column."""
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        if not self.rows:
            return np.zeros(0, dtype=dtype)
        plain = np.asarray(self.rows, dtype=np.float64)
        if plain.ndim != 2 or plain.shape[1] != len(self.columns):
            raise ValueError(f"rows have {plain.shape[-1]} values, expected {len(self.columns)} "
                             f"({', '.join(self.columns)})")
        return np.ascontiguousarray(plain).view(dtype).reshape(-1)
