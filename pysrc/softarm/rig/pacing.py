"""Fixed-rate real-time pacing with deadline monitoring.

:class:`Pacer` wakes the control loop on an absolute grid of deadlines
``t0 + k * period`` of a monotonic clock, so errors never accumulate (no
drift). To wake on time without a real-time kernel it sleeps until
``spin_margin`` seconds before the deadline (the OS may oversleep by tens of
microseconds, more under load), then spins on the clock.

It records, for every tick:

- the period error: actual time between two wakes minus the nominal period;
- the lateness: wake time minus deadline;
- the compute time: from the previous wake to the call of :meth:`Pacer.wait`,
  i.e. what the loop itself spent in the period.

A deadline is missed when the loop calls :meth:`Pacer.wait` more than
``miss_tolerance`` after it (the loop overran), or the OS wakes it that late.
The pacer then skips to the next grid point in the future and counts every
grid point it skipped, so a run that overran twice by 2.5 periods reports
the right number of lost ticks. :meth:`Pacer.stats` summarises it all.

The clock and sleep functions are injectable so that the logic is tested
with a fake clock; real timing is measured in ``benchmarks/``.
"""

from __future__ import annotations

import math
import time
from array import array
from typing import Callable, Dict, NamedTuple, Optional

import numpy as np

__all__ = ["Pacer", "PacingStats", "Tick"]


class Tick(NamedTuple):
    """What :meth:`Pacer.wait` returns."""

    index: int
    """Grid index ``k`` of this deadline (``t0 + k * period``)."""
    deadline: float
    """The deadline [s, pacer clock]."""
    woke: float
    """When the pacer returned [s, pacer clock]."""
    skipped: int
    """Grid points skipped since the previous tick because of a miss (0 normally)."""


class PacingStats(NamedTuple):
    """Summary of a paced run (times in milliseconds; percentiles of absolute values)."""

    ticks: int
    missed_deadlines: int
    period_ms: float
    period_error_p50_ms: float
    period_error_p99_ms: float
    period_error_max_ms: float
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    compute_mean_ms: float
    compute_p99_ms: float
    compute_max_ms: float
    compute_fraction: float
    """Mean compute time over the period (0.05 = 5 % of the period)."""

    def as_dict(self) -> Dict[str, float]:
        """Plain dictionary (for JSON)."""
        return dict(self._asdict())


class Pacer:
    """Wake a loop every ``period`` seconds on an absolute grid.

    Parameters
    ----------
    period
        Loop period [s].
    spin_margin
        Sleep until this long before the deadline, then spin [s].
    miss_tolerance
        Lateness beyond which a deadline counts as missed [s]; default a
        quarter of the period.
    clock, sleep
        Monotonic clock and sleep function (``time.monotonic``, ``time.sleep``).

    Examples
    --------
    >>> pacer = Pacer(0.01)
    >>> pacer.start()                                   # doctest: +SKIP
    >>> for _ in range(100):                            # doctest: +SKIP
    ...     tick = pacer.wait()
    ...     do_one_control_step()
    >>> pacer.stats().period_error_p99_ms               # doctest: +SKIP
    """

    def __init__(self, period: float, *, spin_margin: float = 0.001,
                 miss_tolerance: Optional[float] = None,
                 clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep):
        problems = []
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0.0):
            problems.append(f"period must be a finite number of seconds > 0, got {period!r}")
        if not (isinstance(spin_margin, (int, float)) and spin_margin >= 0.0):
            problems.append(f"spin_margin must be >= 0 s, got {spin_margin!r}")
        if miss_tolerance is not None and not (isinstance(miss_tolerance, (int, float)) and miss_tolerance >= 0.0):
            problems.append(f"miss_tolerance must be >= 0 s, got {miss_tolerance!r}")
        if problems:
            raise ValueError("Pacer: " + "; ".join(problems))
        self.period = float(period)
        self.spin_margin = float(spin_margin)
        self.miss_tolerance = 0.25 * self.period if miss_tolerance is None else float(miss_tolerance)
        self._clock = clock
        self._sleep = sleep
        self._t0: Optional[float] = None
        self._index = 0
        self._last_woke = 0.0
        self._missed = 0
        self._period_errors = array("d")
        self._lateness = array("d")
        self._compute = array("d")

    @property
    def started(self) -> bool:
        """True after :meth:`start`."""
        return self._t0 is not None

    @property
    def t0(self) -> float:
        """Origin of the deadline grid [s, pacer clock]."""
        if self._t0 is None:
            raise RuntimeError("Pacer.start() has not been called")
        return self._t0

    @property
    def missed_deadlines(self) -> int:
        """Grid points missed so far."""
        return self._missed

    def start(self, t0: Optional[float] = None) -> float:
        """Put the grid origin at ``t0`` (default: now); the first deadline is ``t0 + period``."""
        self._t0 = self._clock() if t0 is None else float(t0)
        self._index = 0
        self._last_woke = self._t0
        self._missed = 0
        self._period_errors = array("d")
        self._lateness = array("d")
        self._compute = array("d")
        return self._t0

    def wait(self) -> Tick:
        """Wait for the next deadline (skipping missed ones) and return the tick."""
        t0 = self.t0
        now = self._clock()
        self._compute.append(now - self._last_woke)
        index = self._index + 1
        deadline = t0 + index * self.period
        skipped = 0
        if now > deadline + self.miss_tolerance:
            # Overran: the next usable deadline is the first grid point after now.
            next_index = math.floor((now - t0) / self.period) + 1
            skipped = next_index - index
            self._missed += skipped
            index = next_index
            deadline = t0 + index * self.period
        if now < deadline:
            self._sleep_until(deadline)
        woke = self._clock()
        lateness = woke - deadline
        if lateness > self.miss_tolerance:
            # The OS woke us late: this deadline is missed; resume on the grid.
            self._missed += 1
        self._lateness.append(lateness)
        self._period_errors.append((woke - self._last_woke) - (index - self._index) * self.period)
        self._index = index
        self._last_woke = woke
        return Tick(index, deadline, woke, skipped)

    def _sleep_until(self, deadline: float) -> None:
        remaining = deadline - self.spin_margin - self._clock()
        if remaining > 0.0:
            self._sleep(remaining)
        while self._clock() < deadline:
            pass

    def stats(self) -> PacingStats:
        """Summary of every tick since :meth:`start`."""
        def pct(values: array, q: float) -> float:
            return float(np.percentile(np.abs(values), q)) * 1e3 if len(values) else 0.0

        compute = np.asarray(self._compute)
        return PacingStats(
            ticks=len(self._lateness),
            missed_deadlines=self._missed,
            period_ms=self.period * 1e3,
            period_error_p50_ms=pct(self._period_errors, 50),
            period_error_p99_ms=pct(self._period_errors, 99),
            period_error_max_ms=pct(self._period_errors, 100),
            lateness_p50_ms=pct(self._lateness, 50),
            lateness_p99_ms=pct(self._lateness, 99),
            lateness_max_ms=pct(self._lateness, 100),
            compute_mean_ms=float(compute.mean()) * 1e3 if len(compute) else 0.0,
            compute_p99_ms=pct(self._compute, 99),
            compute_max_ms=pct(self._compute, 100),
            compute_fraction=float(compute.mean()) / self.period if len(compute) else 0.0,
        )
