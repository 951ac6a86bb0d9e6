"""Excitation signals for identification experiments, as references.

Each signal is a reference object (``sample(t) -> ReferenceSample`` with
exact first and second derivatives), so it can be tracked by a closed-loop
controller or turned into a moment by the open-loop controller
(:class:`softarm.control.open_loop.OpenLoopController`). Angles are in rad.

- :class:`MultisineReference`: a sum of sines on a frequency band, random
  phases (fixed by a seed), scaled to a peak amplitude;
- :class:`CyclesReference`: slow sine cycles of growing then shrinking
  amplitude; each amplitude change falls on a zero crossing, so the signal
  stays smooth in angle and traces nested hysteresis loops;
- :class:`StaircaseReference`: a staircase of levels (steps, derivatives 0);
- :class:`ChirpReference`: a linear frequency sweep;
- :class:`SequenceReference`: signals one after the other;
- :func:`identification_excitation`: the default experiment, cycles then a
  multisine (60 s).
"""

from __future__ import annotations

import math
from typing import Sequence, Tuple

import numpy as np

from softarm.control.base import ReferenceSample

__all__ = ["ChirpReference", "CyclesReference", "MultisineReference", "SequenceReference",
           "StaircaseReference", "EXCITATIONS", "identification_excitation"]

_ZERO = ReferenceSample(0.0, 0.0, 0.0)


def _positive(name: str, value) -> float:
    number = float(value)
    if not (math.isfinite(number) and number > 0):
        raise ValueError(f"{name} must be a positive number, not {value!r}")
    return number


class MultisineReference:
    """``q = a * sum_i sin(2 pi f_i t + phi_i)``, peak ``amplitude``, on ``[f_min, f_max]``.

    Parameters
    ----------
    amplitude : float
        Peak |q| over one period of the multisine [rad].
    f_min, f_max : float
        Band [Hz]; ``components`` frequencies spaced logarithmically in it.
    components : int
        Number of sines.
    seed : int
        Seed of the random phases (the same seed gives the same signal).
    duration : float
        Length [s]; 0 after it (with a smooth fade over the last and first
        ``fade`` seconds, so the arm starts and ends at rest).
    fade : float
        Raised-cosine fade-in/out length [s].
    """

    name = "multisine"

    def __init__(self, amplitude: float = 0.4, f_min: float = 0.05, f_max: float = 1.0,
                 components: int = 10, seed: int = 0, duration: float = 40.0, fade: float = 2.0):
        self.amplitude = _positive("amplitude", amplitude)
        self.f_min = _positive("f_min", f_min)
        self.f_max = _positive("f_max", f_max)
        if self.f_max <= self.f_min:
            raise ValueError(f"f_max ({f_max!r}) must exceed f_min ({f_min!r})")
        if int(components) < 1:
            raise ValueError(f"components must be >= 1, not {components!r}")
        self.duration = _positive("duration", duration)
        self.fade = float(fade)
        if not 0 <= self.fade <= self.duration / 2:
            raise ValueError(f"fade must be in [0, duration/2], not {fade!r}")
        rng = np.random.default_rng(int(seed))
        self.omegas = 2 * math.pi * np.geomspace(self.f_min, self.f_max, int(components))
        self.phases = rng.uniform(0, 2 * math.pi, int(components))
        grid = np.linspace(0.0, self.duration, 20001)
        peak = np.abs(np.sin(np.outer(grid, self.omegas) + self.phases).sum(axis=1)).max()
        self.scale = self.amplitude / peak

    def _window(self, t: float) -> Tuple[float, float, float]:
        T, f = self.duration, self.fade
        if f <= 0 or f <= t <= T - f:
            return 1.0, 0.0, 0.0
        tau = t if t < f else T - t
        sign = 1.0 if t < f else -1.0
        w = math.pi / f
        return 0.5 - 0.5 * math.cos(w * tau), sign * 0.5 * w * math.sin(w * tau), 0.5 * w * w * math.cos(w * tau)

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        if t < 0 or t > self.duration:
            return _ZERO
        arg = self.omegas * t + self.phases
        s, c = np.sin(arg), np.cos(arg)
        x = self.scale * float(s.sum())
        dx = self.scale * float((self.omegas * c).sum())
        ddx = -self.scale * float((self.omegas ** 2 * s).sum())
        w, dw, ddw = self._window(t)
        return ReferenceSample(w * x, dw * x + w * dx, ddw * x + 2 * dw * dx + w * ddx)


class CyclesReference:
    """Sine cycles ``a_k sin(2 pi f t)``, ``cycles`` of each amplitude in turn.

    Parameters
    ----------
    amplitudes : sequence of float
        Amplitudes [rad], in the order applied (default 0.1 up to 0.5 and
        back: nested loops).
    frequency : float
        Cycle frequency [Hz] (slow: the hysteresis, not the inertia, shapes
        the loop).
    cycles : int
        Full cycles per amplitude.
    """

    name = "cycles"

    def __init__(self, amplitudes: Sequence[float] = (0.1, 0.25, 0.4, 0.5, 0.3, 0.15),
                 frequency: float = 0.15, cycles: int = 1):
        self.amplitudes = tuple(float(a) for a in amplitudes)
        if not self.amplitudes or not all(math.isfinite(a) for a in self.amplitudes):
            raise ValueError(f"amplitudes must be finite numbers, not {amplitudes!r}")
        self.frequency = _positive("frequency", frequency)
        self.cycles = int(cycles)
        if self.cycles < 1:
            raise ValueError(f"cycles must be >= 1, not {cycles!r}")
        self.period = 1.0 / self.frequency
        self.duration = self.period * self.cycles * len(self.amplitudes)

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        if t < 0 or t >= self.duration:
            return _ZERO
        a = self.amplitudes[int(t // (self.period * self.cycles))]
        w = 2 * math.pi * self.frequency
        s, c = math.sin(w * t), math.cos(w * t)
        return ReferenceSample(a * s, a * w * c, -a * w * w * s)


class StaircaseReference:
    """Levels held ``hold`` seconds each (ideal steps: derivatives 0).

    Parameters
    ----------
    levels : sequence of float
        Angles [rad] in order.
    hold : float
        Time on each level [s].
    """

    name = "staircase"

    def __init__(self, levels: Sequence[float] = (0.1, 0.2, 0.3, 0.4, 0.2, 0.0, -0.2, 0.0),
                 hold: float = 3.0):
        self.levels = tuple(float(v) for v in levels)
        if not self.levels or not all(math.isfinite(v) for v in self.levels):
            raise ValueError(f"levels must be finite numbers, not {levels!r}")
        self.hold = _positive("hold", hold)
        self.duration = self.hold * len(self.levels)

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        if t < 0 or t >= self.duration:
            return _ZERO
        return ReferenceSample(self.levels[int(t // self.hold)], 0.0, 0.0)


class ChirpReference:
    """``q = a sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T)))`` for ``0 <= t <= T``.

    Parameters
    ----------
    amplitude : float
        [rad].
    f0, f1 : float
        Start and end frequency [Hz].
    duration : float
        ``T`` [s].
    """

    name = "chirp"

    def __init__(self, amplitude: float = 0.3, f0: float = 0.05, f1: float = 1.5,
                 duration: float = 30.0):
        self.amplitude = _positive("amplitude", amplitude)
        self.f0 = _positive("f0", f0)
        self.f1 = _positive("f1", f1)
        self.duration = _positive("duration", duration)
        self._rate = (self.f1 - self.f0) / self.duration

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        if t < 0 or t > self.duration:
            return _ZERO
        two_pi = 2 * math.pi
        phase = two_pi * (self.f0 * t + 0.5 * self._rate * t * t)
        w = two_pi * (self.f0 + self._rate * t)
        dw = two_pi * self._rate
        a, s, c = self.amplitude, math.sin(phase), math.cos(phase)
        return ReferenceSample(a * s, a * w * c, a * (dw * c - w * w * s))


class SequenceReference:
    """Signals one after the other, each from its own ``t = 0``; 0 after the last.

    Parameters
    ----------
    parts : sequence
        Signals with a ``duration`` attribute.
    """

    name = "sequence"

    def __init__(self, parts: Sequence):
        self.parts = tuple(parts)
        if not self.parts:
            raise ValueError("a sequence needs at least one signal")
        self.starts = np.cumsum([0.0] + [p.duration for p in self.parts[:-1]]).tolist()
        self.duration = float(sum(p.duration for p in self.parts))

    def sample(self, t: float) -> ReferenceSample:
        """Reference at time ``t`` [s]."""
        for start, part in zip(reversed(self.starts), reversed(self.parts)):
            if t >= start:
                return part.sample(t - start)
        return _ZERO


def identification_excitation(amplitude: float = 0.45, seed: int = 0,
                              multisine_duration: float = 40.0) -> SequenceReference:
    """The default identification experiment: nested cycles (20 s at 0.4 Hz), then a multisine.

    60 s in all with the defaults: cycles of 0.2, 0.45, 0.3 and 0.1
    times ``amplitude/0.45`` at 0.4 Hz, each twice (hysteresis loops, nested),
    then a 0.03-1.2 Hz multisine of peak ``amplitude`` (dynamics).
    """
    scale = amplitude / 0.45
    cycles = CyclesReference(amplitudes=tuple(scale * a for a in (0.2, 0.45, 0.3, 0.1)),
                             frequency=0.4, cycles=2)
    multisine = MultisineReference(amplitude=amplitude, f_min=0.03, f_max=1.2, components=10,
                                   seed=seed, duration=multisine_duration)
    return SequenceReference([cycles, multisine])


#: Excitation classes by name (also registered in :data:`softarm.references.REFERENCES`).
EXCITATIONS = {cls.name: cls for cls in (MultisineReference, CyclesReference, StaircaseReference,
                                         ChirpReference)}
