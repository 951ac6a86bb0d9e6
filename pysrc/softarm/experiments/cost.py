"""What a run will cost, said before it starts, and how far it has got while it runs.

:func:`estimate_cost` gives the steps, time, rows, memory and file size of a
run; :meth:`Cost.problems` says why it would not fit on this machine (with
the ``--record-every`` that would); :class:`Progress` prints the progress of
a long run.
"""

from __future__ import annotations

import math
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import List, Optional

from softarm.errors import Problem

__all__ = ["Cost", "LineStream", "Progress", "estimate_cost", "free_disk", "free_memory"]

STEPS_PER_SECOND = 60_000.0
"""Communication steps per wall-clock second assumed by the cost estimate before a run
(the observer-based loop with streaming does about 100,000 on a 2-core machine)."""
BYTES_PER_VALUE_IN_MEMORY = 16
"""A recorded float64 held in a block, plus its copy when the run's array is assembled."""
BYTES_PER_VALUE_IN_CSV = 21
"""A float's shortest round-trip text with its separator, on average."""
PROGRESS_AFTER_S = 5.0
"""Runs estimated longer than this report their cost first and their progress as they go."""
PROGRESS_EVERY_S = 2.0
"""Wall-clock seconds between two progress lines."""


@dataclass
class Cost:
    """What a run will cost, estimated before it starts."""

    steps: int
    rows: int
    seconds: float
    memory_bytes: int
    csv_bytes: int

    def describe(self) -> str:
        """One line: ``"20000 steps, about 0.3 s, 20001 rows (3.4 MB in memory, 3.4 MB of CSV)"``."""
        return (f"{self.steps} steps, about {_duration(self.seconds)}, {self.rows} rows "
                f"({_size(self.memory_bytes)} in memory, {_size(self.csv_bytes)} of CSV)")

    def problems(self, free_memory: Optional[int], free_disk: Optional[int], record_every: int) -> List[Problem]:
        """Why the run cannot fit on this machine (empty when it can)."""
        found = []
        fits = []
        if free_memory is not None and self.memory_bytes > 0.8 * free_memory:
            fits.append(self.memory_bytes / (0.8 * free_memory))
            found.append(Problem("record_every", f"recording {self.rows} rows needs about "
                                                 f"{_size(self.memory_bytes)}, more than the "
                                                 f"{_size(free_memory)} of free memory"))
        if free_disk is not None and self.csv_bytes > 0.9 * free_disk:
            fits.append(self.csv_bytes / (0.9 * free_disk))
            found.append(Problem("record_every", f"the time series would take about {_size(self.csv_bytes)}, "
                                                 f"more than the {_size(free_disk)} free on the result disk"))
        if found:
            needed = int(math.ceil(record_every * max(fits) * 1.1))
            found.append(Problem("record_every", f"record every {needed}th step or more "
                                                 f"(--record-every {needed}), or shorten the run"))
        return found


def estimate_cost(steps: int, columns: int, record_every: int = 1) -> Cost:
    """The :class:`Cost` of ``steps`` communication steps recording ``columns`` values per row."""
    rows = steps // record_every + 2
    return Cost(steps=steps, rows=rows, seconds=steps / STEPS_PER_SECOND,
                memory_bytes=rows * columns * BYTES_PER_VALUE_IN_MEMORY,
                csv_bytes=rows * columns * BYTES_PER_VALUE_IN_CSV)


def _size(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def free_memory() -> Optional[int]:
    """Available memory [bytes] (``MemAvailable``), or None where it cannot be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def free_disk(folder) -> Optional[int]:
    """Free bytes on the disk that holds (or will hold) ``folder``."""
    path = Path(folder).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return None


class Progress:
    """Reports ``t = 12/20 s (60 %), 3 s so far, about 2 s left`` at most every ``interval_s``."""

    def __init__(self, duration: float, stream=None, interval_s: Optional[float] = None):
        self.duration = duration
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = PROGRESS_EVERY_S if interval_s is None else interval_s
        self._start = time.monotonic()
        self._last = self._start

    def __call__(self, t: float) -> None:
        now = time.monotonic()
        if now - self._last < self.interval_s or self.duration <= 0:
            return
        self._last = now
        done = min(max(t / self.duration, 0.0), 1.0)
        elapsed = now - self._start
        left = elapsed * (1 - done) / done if done > 0 else math.inf
        print(f"  t = {t:.6g}/{self.duration:g} s ({100 * done:.0f} %), {_duration(elapsed)} so far, "
              f"about {_duration(left)} left", file=self.stream, flush=True)


class LineStream:
    """A file-like ``write`` that forwards whole lines to ``say``."""

    def __init__(self, say):
        self._say = say

    def write(self, text: str) -> None:
        text = text.rstrip("\n")
        if text:
            self._say(text)

    def flush(self) -> None:
        pass
