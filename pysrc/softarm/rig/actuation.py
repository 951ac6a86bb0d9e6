"""Bending moment -> three chamber pressures, and back (docs/model.md section 7).

Chamber ``i`` at angle ``theta_i`` (0, 120, 240 degrees) bends the arm towards
``d_i = (cos theta_i, sin theta_i)`` with a moment ``gain * e_i``, where
``e_i = max(p_i - offset_i, 0)`` is its effective pressure above the
calibrated dead band. The moment vector is ``gain * sum_i e_i d_i``; bending
in the plane at angle ``phi`` by a signed moment ``u`` asks for the vector
``u (cos phi, sin phi)`` (negative ``u`` bends towards ``phi + 180 deg``).

Because the ``d_i`` sum to zero, adding the same effective pressure to all
chambers adds no moment; the allocation uses that freedom to make the
smallest effective pressure zero (the least air that produces the moment).
A moment larger than the chambers can give within ``p_max`` is scaled down
as a whole: the direction is kept, the magnitude clipped to
:meth:`ChamberGeometry.max_moment` of that direction.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple

import numpy as np

from softarm.errors import ProblemsError
from softarm.rig.config import (P_MAX_HARDWARE, RigConfig, balance_problems, check_values,  # noqa: F401
                                offset_problems)

__all__ = ["Actuation", "ChamberGeometry", "SlewRateLimiter"]


class ChamberGeometry:
    """Allocation of moments to the chamber pressures, without memory.

    Parameters
    ----------
    moment_gain
        Moment per bar of effective pressure [N m/bar], > 0.
    p_max
        Highest pressure ever returned [bar], in (0, 2.5].
    offsets
        Per-chamber dead band [bar], each in [0, p_max).
    plane_angle_deg
        Bending plane angle phi [deg].
    chamber_angles_deg
        Chamber directions [deg]; their unit vectors must sum to zero.
    """

    def __init__(self, moment_gain: float, p_max: float,
                 offsets: Sequence[float] = (0.0, 0.0, 0.0), plane_angle_deg: float = 0.0,
                 chamber_angles_deg: Sequence[float] = (0.0, 120.0, 240.0)):
        # The configuration's own rules (softarm.rig.config), so both accept the same values.
        problems = check_values({"calibration.moment_gain": moment_gain, "limits.p_max": p_max,
                                 "calibration.offsets": tuple(offsets),
                                 "calibration.plane_angle_deg": plane_angle_deg,
                                 "calibration.chamber_angles_deg": tuple(chamber_angles_deg)})
        if not problems:
            problems = offset_problems(offsets, p_max) + balance_problems(chamber_angles_deg)
        if problems:
            raise ProblemsError(problems, "chamber geometry")
        angles = np.radians(np.asarray(chamber_angles_deg, dtype=float))
        self.directions = np.column_stack((np.cos(angles), np.sin(angles)))
        """Unit bending direction of each chamber, shape (3, 2)."""
        self.moment_gain = float(moment_gain)
        self.p_max = float(p_max)
        self.offsets = np.asarray(offsets, dtype=float)
        phi = math.radians(plane_angle_deg)
        self.plane = np.array((math.cos(phi), math.sin(phi)))
        """Unit vector of the bending plane."""
        # Minimum-norm solution of gain * D^T e = m is e = pinv(D^T) m / gain.
        self._pinv = np.linalg.pinv(self.directions.T)

    @classmethod
    def from_config(cls, config: RigConfig) -> "ChamberGeometry":
        """Geometry from the calibration and limits sections of a rig configuration."""
        cal = config.calibration
        return cls(cal.moment_gain, config.limits.p_max, cal.offsets, cal.plane_angle_deg,
                   cal.chamber_angles_deg)

    def max_moment(self, sign: float = 1.0) -> float:
        """Largest |u| [N m] the chambers give within p_max, bending towards ``sign``.

        The two directions of the plane use different chambers, so with
        unequal offsets (or a plane between chambers) they differ.
        """
        effective = self._shape(1.0 if sign >= 0 else -1.0)
        headroom = self.p_max - self.offsets
        return float(np.min(headroom[effective > 0] / effective[effective > 0]))

    def _shape(self, u: float) -> np.ndarray:
        """Effective pressures for moment ``u`` before any limit, smallest zero."""
        e = self._pinv @ (self.plane * (u / self.moment_gain))
        return e - e.min()

    def allocate(self, u: float) -> np.ndarray:
        """Chamber pressures [bar] for the in-plane moment ``u`` [N m].

        The result is always inside [0, p_max]; a moment beyond
        :meth:`max_moment` (of its sign) is reduced to it, keeping its sign.

        Raises
        ------
        ValueError
            If ``u`` is not finite (the caller must then vent).
        """
        if not math.isfinite(u):
            raise ValueError(f"moment must be finite, not {u!r}")
        effective = self._shape(u)
        headroom = self.p_max - self.offsets
        active = effective > 0
        if np.any(effective[active] > headroom[active]):
            effective *= np.min(headroom[active] / effective[active])
        # Chambers left at zero effective pressure sit at their dead band.
        return np.clip(effective + self.offsets, 0.0, self.p_max)

    def moment_vector(self, pressures: Sequence[float]) -> np.ndarray:
        """Moment vector [N m] (x, y) produced by the chamber pressures [bar]."""
        p = np.asarray(pressures, dtype=float)
        effective = np.maximum(p - self.offsets, 0.0)
        return self.moment_gain * (self.directions.T @ effective)

    def moment(self, pressures: Sequence[float]) -> float:
        """Moment [N m] in the bending plane produced by the pressures (the emulator's model)."""
        return float(self.moment_vector(pressures) @ self.plane)


class SlewRateLimiter:
    """Limits each chamber's pressure change to ``rate * dt`` per control period.

    Parameters
    ----------
    rate
        Largest change [bar/s], > 0.
    dt
        Control period [s], > 0.
    start
        Pressures before the first step (vented: zeros).
    """

    def __init__(self, rate: float, dt: float, start: Sequence[float] = (0.0, 0.0, 0.0)):
        if not (math.isfinite(rate) and rate > 0):
            raise ValueError(f"slew rate must be positive, not {rate!r} bar/s")
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"control period must be positive, not {dt!r} s")
        self.max_step = rate * dt
        self._start = np.asarray(start, dtype=float)
        self.previous = self._start.copy()

    def reset(self, start: Optional[Sequence[float]] = None) -> None:
        """Forget the history; the next step starts from ``start`` (default as built)."""
        self.previous = (self._start if start is None else np.asarray(start, dtype=float)).copy()

    def step(self, target: Sequence[float]) -> np.ndarray:
        """Pressures moved from the previous ones towards ``target`` by at most ``rate * dt``."""
        target = np.asarray(target, dtype=float)
        self.previous = self.previous + np.clip(target - self.previous, -self.max_step, self.max_step)
        return self.previous.copy()


class Actuation:
    """Moment -> pressures with clamp and slew-rate limit, one call per control period.

    Parameters
    ----------
    geometry
        The allocation.
    slew_rate
        Largest pressure change [bar/s].
    dt
        Control period [s].
    """

    def __init__(self, geometry: ChamberGeometry, slew_rate: float, dt: float):
        self.geometry = geometry
        self.limiter = SlewRateLimiter(slew_rate, dt)

    @classmethod
    def from_config(cls, config: RigConfig, dt: Optional[float] = None) -> "Actuation":
        """Actuation for a rig configuration (``dt`` defaults to its control period)."""
        return cls(ChamberGeometry.from_config(config), config.limits.slew_rate,
                   config.control_period if dt is None else dt)

    def reset(self) -> None:
        """Back to the vented state (after a vent, before arming again)."""
        self.limiter.reset()

    def pressures(self, u: float) -> Tuple[float, float, float]:
        """Pressures [bar] to command this period for the moment ``u`` [N m].

        Raises
        ------
        ValueError
            If ``u`` is not finite.
        """
        limited = self.limiter.step(self.geometry.allocate(u))
        return tuple(float(p) for p in np.clip(limited, 0.0, self.geometry.p_max))
