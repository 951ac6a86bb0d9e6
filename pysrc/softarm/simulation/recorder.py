"""Row recorder for the closed loop: in memory, optionally streamed to CSV.

The loop appends one tuple of floats per communication step. Appending a
tuple to a Python list is the cheapest way to record from Python (no per-value
NumPy scalar work); the structured array is built once, at the end. For long
runs on the rig the rows can also be streamed to a CSV file while the run goes,
so a crash or a power cut loses at most ``flush_rows`` rows or
``flush_interval_s`` seconds of data.
"""

import itertools
import os
import time
from pathlib import Path
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np

__all__ = ["BASE_COLUMNS", "csv_header", "DecimatingRecorder", "format_row", "Recorder", "StreamedRecorder"]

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

    def last_time(self) -> Optional[float]:
        """Time of the latest recorded row, or None before the first."""
        return self.rows[-1][0] if self.rows else None

    def to_array(self) -> np.ndarray:
        """All rows so far as a structured array with one float64 field per column."""
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        if not self.rows:
            return np.zeros(0, dtype=dtype)
        # fromiter over the flattened rows: about 1.6x faster than asarray on
        # the list of tuples (a 20 s run's 20 000 rows: 4.4 ms against 6.8).
        width = len(self.columns)
        flat = np.fromiter(itertools.chain.from_iterable(self.rows), dtype=np.float64)
        if flat.size != width * len(self.rows) or len(self.rows[0]) != width:
            raise ValueError(f"rows have {len(self.rows[0])} values, expected {width} "
                             f"({', '.join(self.columns)})")
        return flat.view(dtype)


class StreamedRecorder:
    """Records the loop's rows compactly and streams them to a CSV file written by another process.

    Rows are kept in memory as float64 blocks (8 bytes per value, where a
    tuple of Python floats takes about 40), and each block is handed as raw
    bytes to :mod:`softarm.simulation.csv_writer`, which formats and appends
    it to ``stream_path`` on another core. The file always ends on a complete
    row; it is complete once :meth:`close` returns.

    Parameters
    ----------
    columns : sequence of str
        Column names, ``t`` first.
    stream_path : path-like
        The CSV file (created; an existing file is replaced).
    block_rows : int
        Rows per block handed to the writer.
    on_block : callable, optional
        Called with the latest recorded time after each block (progress
        reports); must be quick.
    """

    def __init__(self, columns: Sequence[str], stream_path: Union[str, os.PathLike], block_rows: int = 4096,
                 on_block=None):
        import subprocess
        import sys

        columns = tuple(columns)
        if not columns or columns[0] != "t" or len(set(columns)) != len(columns):
            raise ValueError(f"StreamedRecorder: columns must start with 't' and be unique, not {columns}")
        self.columns = columns
        self.stream_path = Path(stream_path)
        self._block_rows = max(1, int(block_rows))
        self._on_block = on_block
        self.rows: List[Tuple[float, ...]] = []
        self._blocks: List[np.ndarray] = []
        self._recorded = 0
        # Run as a file, not a module: importing the package would cost the writer numpy's start-up.
        self._writer = subprocess.Popen(
            [sys.executable, "-S", str(Path(__file__).with_name("csv_writer.py")), str(self.stream_path),
             str(len(columns)), csv_header(columns).rstrip("\n")],
            stdin=subprocess.PIPE, start_new_session=False)

    def __len__(self) -> int:
        return self._recorded + len(self.rows)

    def append(self, row: Tuple[float, ...]) -> None:
        """Record one row (a tuple with one float per column)."""
        rows = self.rows
        rows.append(row)
        if len(rows) >= self._block_rows:
            self._hand_over()

    def _hand_over(self) -> None:
        if not self.rows:
            return
        block = np.asarray(self.rows, dtype=np.float64)
        self.rows = []
        self._blocks.append(block)
        self._recorded += len(block)
        if self._writer is not None:
            self._writer.stdin.write(block.astype("<f8", copy=False).tobytes())
        if self._on_block is not None:
            self._on_block(float(block[-1, 0]))

    def last_time(self) -> Optional[float]:
        """Time of the latest recorded row, or None before the first."""
        if self.rows:
            return self.rows[-1][0]
        return float(self._blocks[-1][-1, 0]) if self._blocks else None

    def close(self) -> None:
        """Hand over the rest, wait for the writer. Safe to call twice."""
        self._hand_over()
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.stdin.close()
            if writer.wait() != 0:
                raise OSError(f"the CSV writer for {self.stream_path} failed (exit {writer.returncode})")

    def to_array(self) -> np.ndarray:
        """All rows recorded so far as a structured array with one float64 field per column."""
        dtype = np.dtype([(name, np.float64) for name in self.columns])
        parts = list(self._blocks)
        if self.rows:
            parts.append(np.asarray(self.rows, dtype=np.float64))
        if not parts:
            return np.zeros(0, dtype=dtype)
        plain = np.ascontiguousarray(np.concatenate(parts))
        return plain.view(dtype).reshape(-1)


class DecimatingRecorder:
    """Keeps one row in ``every`` (the first, and at :meth:`close` the last) of the rows given to it.

    It wraps another recorder (in memory or streamed), which records what is
    kept: long runs stay bounded in memory and on disk.
    """

    def __init__(self, inner, every: int):
        if not (isinstance(every, int) and every >= 1):
            raise ValueError(f"record_every must be an integer >= 1, not {every!r}")
        self._inner = inner
        self.columns = inner.columns
        self.stream_path = getattr(inner, "stream_path", None)
        self._every = every
        self._count = 0
        self._skipped = None

    def __len__(self) -> int:
        return len(self._inner)

    def append(self, row) -> None:
        """Offer one row; every ``every``-th is recorded."""
        if self._count % self._every == 0:
            self._inner.append(row)
            self._skipped = None
        else:
            self._skipped = row
        self._count += 1

    def last_time(self):
        """Time of the latest row offered, or None before the first."""
        return self._skipped[0] if self._skipped is not None else self._inner.last_time()

    def close(self) -> None:
        """Record the last row offered (a run's final sample), then close the inner recorder."""
        if self._skipped is not None:
            self._inner.append(self._skipped)
            self._skipped = None
        self._inner.close()

    def to_array(self):
        """What the inner recorder holds."""
        return self._inner.to_array()
