"""Reference trajectories: ``sample(t) -> ReferenceSample(q, dq, ddq)``.

- :class:`SineReference`: eq. (37) of the paper by default,
  ``qr = 0.5*sin(t)``.
- :class:`StepReference`: the paper gives no amplitude or start time for its
  step; the default is 0.5 rad (the sine's amplitude, inside the identified
  range) from ``t = 0`` (the arm starts at rest at ``q = 0``). An ideal step
  has impulsive derivatives, reported as 0.
- :class:`CsvReference`: a user trajectory read from CSV, derivatives
  computed if absent.
- the excitation signals of :mod:`softarm.excitation` (``multisine``,
  ``cycles``, ``staircase``, ``chirp``), for identification experiments.

:func:`make_reference` builds one by name.
"""

from __future__ import annotations

import bisect
import csv
import inspect
import math
import os
from typing import List, Sequence

import numpy as np

from softarm.control.base import ReferenceSample
from softarm.errors import ProblemsError

__all__ = ["CsvReference", "CsvReferenceError", "make_reference", "read_reference_csv", "REFERENCES",
           "SineReference", "StepReference"]

_new_sample = tuple.__new__


class StepReference:
    """``q = amplitude`` for ``t >= start_time``, else 0 (derivatives 0).

    Parameters
    ----------
    amplitude : float
        Step height [rad]; default 0.5 (the paper gives none).
    start_time : float
        Time of the step [s]; default 0.
    """

    name = "step"

    def __init__(self, amplitude: float = 0.5, start_time: float = 0.0):
        self.amplitude = _finite("amplitude", amplitude)
        self.start_time = _finite("start_time", start_time)
        self._before = ReferenceSample(0.0, 0.0, 0.0)
        self._after = ReferenceSample(self.amplitude, 0.0, 0.0)

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        return self._after if t >= self.start_time else self._before


class SineReference:
    """``q = amplitude*sin(frequency*t)``; defaults give eq. (37), ``0.5*sin(t)``.

    Parameters
    ----------
    amplitude : float
        Amplitude [rad].
    frequency : float
        Angular frequency [rad/s] (> 0).
    """

    name = "sine"

    def __init__(self, amplitude: float = 0.5, frequency: float = 1.0):
        self.amplitude = _finite("amplitude", amplitude)
        self.frequency = _finite("frequency", frequency)
        if self.frequency <= 0.0:
            raise ValueError(f"frequency must be > 0 rad/s, not {frequency!r}")
        self._amp_w = self.amplitude * self.frequency
        self._amp_w2 = self.amplitude * self.frequency**2

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        wt = self.frequency * t
        s = math.sin(wt)
        # tuple.__new__: a NamedTuple's own __new__ is a Python call per sample.
        return _new_sample(ReferenceSample, (self.amplitude * s, self._amp_w * math.cos(wt), -self._amp_w2 * s))


#: How many problems the message of a :class:`CsvReferenceError` spells out (all are kept).
_SHOWN_PROBLEMS = 10


class CsvReferenceError(ProblemsError):
    """A malformed reference CSV; ``problems`` lists every problem with its line."""

    def __init__(self, path, problems: Sequence[str]):
        self.path = os.fspath(path)
        super().__init__(list(problems), source=f"reference CSV {self.path}", shown=_SHOWN_PROBLEMS)


class CsvReference:
    """A trajectory from a CSV file with a header and columns ``t, q[, dq[, ddq]]``.

    Times [s] must be strictly increasing and values finite; other columns
    are ignored. Missing derivatives are computed with :func:`numpy.gradient`
    (second-order central differences on the possibly non-uniform grid,
    second-order one-sided at the ends): ``dq`` from ``q``, ``ddq`` from
    ``dq``. No smoothing is applied, so a noisy trajectory should be given
    with its own derivatives. Between samples each of ``q, dq, ddq`` is
    interpolated linearly; before the first sample the first row holds,
    after the last the last ``q`` holds with zero derivatives.

    Raises
    ------
    FileNotFoundError
        No such file.
    CsvReferenceError
        Missing ``t`` or ``q`` column, non-numeric or non-finite values,
        fewer than 2 rows, or times not strictly increasing (all problems
        listed, with line numbers).
    """

    name = "csv"

    def __init__(self, path: "str | os.PathLike"):
        self.path = os.fspath(path)
        columns = read_reference_csv(self.path)
        self.t: List[float] = columns["t"].tolist()
        self.q: List[float] = columns["q"].tolist()
        self.dq: List[float] = columns["dq"].tolist()
        self.ddq: List[float] = columns["ddq"].tolist()
        self.derived = tuple(name for name in ("dq", "ddq") if columns.get("derived_" + name))
        self._first = ReferenceSample(self.q[0], self.dq[0], self.ddq[0])
        self._last = ReferenceSample(self.q[-1], 0.0, 0.0)

    @property
    def duration(self) -> float:
        """Time of the last sample [s]."""
        return self.t[-1]

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s], linearly interpolated."""
        times = self.t
        if t <= times[0]:
            return self._first
        if t >= times[-1]:
            return self._last
        i = bisect.bisect_right(times, t) - 1
        w = (t - times[i]) / (times[i + 1] - times[i])
        q, dq, ddq = self.q, self.dq, self.ddq
        return ReferenceSample(q[i] + w * (q[i + 1] - q[i]), dq[i] + w * (dq[i + 1] - dq[i]),
                               ddq[i] + w * (ddq[i + 1] - ddq[i]))


def read_reference_csv(path: "str | os.PathLike") -> dict:
    """Read and validate a reference CSV; return arrays ``t, q, dq, ddq``.

    Flags ``derived_dq`` / ``derived_ddq`` are True where the column was
    computed. Raises :class:`CsvReferenceError` listing every problem.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(f"reference CSV not found: {os.fspath(path)}")
    with open(path, newline="") as handle:
        rows = list(csv.reader(handle))
    problems = []
    while rows and not any(cell.strip() for cell in rows[0]):
        rows.pop(0)
    if not rows:
        raise CsvReferenceError(path, ["empty file: expected a header row with t, q[, dq, ddq]"])
    header = [cell.strip() for cell in rows[0]]
    missing = [name for name in ("t", "q") if name not in header]
    if missing:
        raise CsvReferenceError(path, [f"line 1: missing column(s) {missing}; header is {header}, "
                                       "expected t, q and optionally dq, ddq"])
    wanted = [name for name in ("t", "q", "dq", "ddq") if name in header]
    index = {name: header.index(name) for name in wanted}
    values = {name: [] for name in wanted}
    for line, row in enumerate(rows[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        for name in wanted:
            cell = row[index[name]].strip() if index[name] < len(row) else ""
            try:
                number = float(cell)
            except ValueError:
                problems.append(f"line {line}: {name} = {cell!r} is not a number")
                number = math.nan
            else:
                if not math.isfinite(number):
                    problems.append(f"line {line}: {name} = {cell!r} is not finite")
            values[name].append((line, number))
    times = values["t"]
    if len(times) < 2:
        problems.append(f"{len(times)} data row(s): at least 2 are needed")
    for (line_a, t_a), (line_b, t_b) in zip(times, times[1:]):
        if math.isfinite(t_a) and math.isfinite(t_b) and not t_b > t_a:
            problems.append(f"line {line_b}: t = {t_b!r} does not increase (line {line_a}: {t_a!r})")
    if problems:
        raise CsvReferenceError(path, problems)
    arrays = {name: np.array([v for _, v in values[name]]) for name in wanted}
    edge_order = 2 if len(times) >= 3 else 1
    for name, source in (("dq", "q"), ("ddq", "dq")):
        if name not in arrays:
            arrays[name] = np.gradient(arrays[source], arrays["t"], edge_order=edge_order)
            arrays["derived_" + name] = True
    return arrays


#: Reference classes by name, for :func:`make_reference`.
REFERENCES = {cls.name: cls for cls in (SineReference, StepReference, CsvReference)}


def _register_excitations():
    # Imported here: softarm.excitation builds on this module's sample type only.
    from softarm.excitation import EXCITATIONS

    REFERENCES.update(EXCITATIONS)


_register_excitations()


def make_reference(name: str, **kwargs):
    """Build a reference by name (``sine``, ``step``, ``csv``, or an excitation) with its keyword arguments.

    Raises ValueError for an unknown name or keyword, listing the valid ones.
    """
    if name not in REFERENCES:
        raise ValueError(f"unknown reference {name!r}; valid: {', '.join(sorted(REFERENCES))}")
    cls = REFERENCES[name]
    accepted = [p for p in inspect.signature(cls.__init__).parameters if p != "self"]
    unknown = sorted(set(kwargs) - set(accepted))
    if unknown:
        raise ValueError(f"reference {name!r} takes {accepted}, not {unknown}")
    return cls(**kwargs)


def _finite(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, not {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"{name} must be finite, not {value!r}")
    return number
