"""Angle and velocity estimates from 40 Hz tracker frames, at a faster control rate.

The tracker measures the tip angle ``q`` every frame (25 ms on the Aurora);
the controller needs ``q`` and ``qd`` every control period (1-10 ms). Both
estimators here are constant-velocity filters: between frames they predict
(``q += qd * dt``), and when a new frame arrives they correct with the
residual ``r = q_measured - q_predicted``.

Alpha-beta filter (:class:`AlphaBetaFilter`)
    ``q <- q_pred + alpha * r``, ``qd <- qd + (beta / T) * r`` with ``T`` the
    time since the previous frame. ``alpha`` [-] and ``beta`` [-] are gains
    per frame. Stable for ``0 < alpha``, ``0 < beta`` and
    ``4 - 2 alpha - beta > 0``; it then follows a ramp (constant velocity)
    with zero steady-state error. With white measurement noise of variance
    ``s^2`` and a fixed ``T``, the steady-state variances after a correction
    are (Kalata 1984; Brookner, *Tracking and Kalman Filtering Made Easy*)

        var(q)  / s^2 = (2 alpha^2 + 2 beta - 3 alpha beta) / (alpha (4 - 2 alpha - beta))
        var(qd) / s^2 = (2 beta^2 / T^2)                   / (alpha (4 - 2 alpha - beta))

    (:func:`alpha_beta_noise_ratios`). The defaults ``alpha = 0.5``,
    ``beta = 0.1`` give a var(q) ratio of 0.38 and, at 40 Hz with the Aurora's
    0.035 rad, a velocity noise of about 0.17 rad/s.

Kalman filter (:class:`KalmanVelocityFilter`)
    The same model as a Kalman filter with continuous white acceleration of
    spectral density ``accel_noise`` [rad^2/s^3] and measurement noise
    ``measurement_noise`` [rad] (standard deviation); the gains adapt to the
    actual interval between frames, so a dropped frame is handled exactly.

Both return :class:`Estimate` and never touch a clock: times are passed in.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Optional, Tuple

import numpy as np

__all__ = ["alpha_beta_noise_ratios", "alpha_beta_poles", "alpha_beta_problems", "AlphaBetaFilter",
           "Estimate", "KalmanVelocityFilter", "make_estimator"]


class Estimate(NamedTuple):
    """Estimated angle [rad] and angular velocity [rad/s] at one time."""

    q: float
    qd: float


def alpha_beta_problems(alpha: float, beta: float) -> list:
    """Reasons why ``(alpha, beta)`` is not a stable alpha-beta filter (empty when fine)."""
    problems = []
    for name, value in (("alpha", alpha), ("beta", beta)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
            problems.append(f"{name} must be a finite number > 0, got {value!r}")
    if not problems and 4.0 - 2.0 * alpha - beta <= 0.0:
        problems.append(f"4 - 2*alpha - beta must be > 0 for stability, got {4.0 - 2.0 * alpha - beta:.3g}")
    return problems


def alpha_beta_noise_ratios(alpha: float, beta: float, frame_period: float) -> Tuple[float, float]:
    """Steady-state ``(var(q), var(qd))`` after a correction, per unit measurement variance.

    ``var(qd)`` is in ``1/s^2`` (multiply by the measurement variance in rad^2).
    """
    denominator = alpha * (4.0 - 2.0 * alpha - beta)
    position = (2.0 * alpha ** 2 + 2.0 * beta - 3.0 * alpha * beta) / denominator
    velocity = 2.0 * beta ** 2 / frame_period ** 2 / denominator
    return position, velocity


def alpha_beta_poles(alpha: float, beta: float) -> np.ndarray:
    """Poles of the prediction-error dynamics: roots of ``z^2 - (2 - alpha - beta) z + (1 - alpha)``."""
    return np.roots([1.0, -(2.0 - alpha - beta), 1.0 - alpha])


class AlphaBetaFilter:
    """Alpha-beta filter for ``(q, qd)`` (see the module docstring).

    Parameters
    ----------
    alpha
        Position gain per frame [-].
    beta
        Velocity gain per frame [-] (scaled by ``1/T`` for the velocity).
    """

    def __init__(self, alpha: float = 0.5, beta: float = 0.1):
        problems = alpha_beta_problems(alpha, beta)
        if problems:
            raise ValueError("alpha-beta filter: " + "; ".join(problems))
        self.alpha = float(alpha)
        self.beta = float(beta)
        self._t: Optional[float] = None
        self._q = 0.0
        self._qd = 0.0

    @property
    def started(self) -> bool:
        """True once :meth:`reset` was given a first measurement."""
        return self._t is not None

    def reset(self, t: float, q: float, qd: float = 0.0) -> None:
        """Start at time ``t`` [s] from angle ``q`` [rad] and velocity ``qd`` [rad/s]."""
        self._t, self._q, self._qd = float(t), float(q), float(qd)

    def predict(self, t: float) -> Estimate:
        """Estimate at time ``t`` (no new frame); does not change the state."""
        self._require_started()
        return Estimate(self._q + self._qd * (t - self._t), self._qd)

    def update(self, t: float, q_measured: float) -> Estimate:
        """Correct with a frame measured at time ``t``; return the estimate at ``t``."""
        self._require_started()
        interval = t - self._t
        if interval <= 0.0:
            raise ValueError(f"frame time {t!r} is not after the previous one ({self._t!r})")
        predicted = self._q + self._qd * interval
        residual = float(q_measured) - predicted
        self._q = predicted + self.alpha * residual
        self._qd += self.beta / interval * residual
        self._t = float(t)
        return Estimate(self._q, self._qd)

    def _require_started(self) -> None:
        if self._t is None:
            raise RuntimeError("call reset(t, q) with the first frame before predict/update")


class KalmanVelocityFilter:
    """Constant-velocity Kalman filter for ``(q, qd)`` (see the module docstring).

    Parameters
    ----------
    accel_noise
        Spectral density of the white angular acceleration [rad^2/s^3].
    measurement_noise
        Standard deviation of one measured angle [rad].
    """

    def __init__(self, accel_noise: float = 50.0, measurement_noise: float = 0.035):
        for name, value in (("accel_noise", accel_noise), ("measurement_noise", measurement_noise)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise ValueError(f"Kalman filter: {name} must be a finite number > 0, got {value!r}")
        self.accel_noise = float(accel_noise)
        self.measurement_noise = float(measurement_noise)
        self._t: Optional[float] = None
        self._x = np.zeros(2)
        self._p = np.eye(2)

    @property
    def started(self) -> bool:
        """True once :meth:`reset` was given a first measurement."""
        return self._t is not None

    @property
    def covariance(self) -> np.ndarray:
        """Covariance of ``(q, qd)`` after the latest correction."""
        return self._p.copy()

    def reset(self, t: float, q: float, qd: float = 0.0, qd_std: float = 1.0) -> None:
        """Start at time ``t`` from a measured ``q``; ``qd_std`` [rad/s] is the initial velocity doubt."""
        self._t = float(t)
        self._x = np.array([float(q), float(qd)])
        self._p = np.diag([self.measurement_noise ** 2, float(qd_std) ** 2])

    def predict(self, t: float) -> Estimate:
        """Estimate at time ``t`` (no new frame); does not change the state."""
        self._require_started()
        return Estimate(self._x[0] + self._x[1] * (t - self._t), self._x[1])

    def update(self, t: float, q_measured: float) -> Estimate:
        """Correct with a frame measured at time ``t``; return the estimate at ``t``."""
        self._require_started()
        dt = t - self._t
        if dt <= 0.0:
            raise ValueError(f"frame time {t!r} is not after the previous one ({self._t!r})")
        f = np.array([[1.0, dt], [0.0, 1.0]])
        process = self.accel_noise * np.array([[dt ** 3 / 3.0, dt ** 2 / 2.0], [dt ** 2 / 2.0, dt]])
        x = f @ self._x
        p = f @ self._p @ f.T + process
        innovation_var = p[0, 0] + self.measurement_noise ** 2
        gain = p[:, 0] / innovation_var
        x = x + gain * (float(q_measured) - x[0])
        # Joseph form keeps P symmetric and positive over long runs.
        i_kh = np.eye(2) - np.outer(gain, [1.0, 0.0])
        self._p = i_kh @ p @ i_kh.T + self.measurement_noise ** 2 * np.outer(gain, gain)
        self._x = x
        self._t = float(t)
        return Estimate(float(x[0]), float(x[1]))

    def _require_started(self) -> None:
        if self._t is None:
            raise RuntimeError("call reset(t, q) with the first frame before predict/update")


def make_estimator(kind: str, *, alpha: float = 0.5, beta: float = 0.1,
                   accel_noise: float = 50.0, measurement_noise: float = 0.035):
    """Build the estimator named by ``kind`` (``"alpha_beta"`` or ``"kalman"``)."""
    if kind == "alpha_beta":
        return AlphaBetaFilter(alpha, beta)
    if kind == "kalman":
        return KalmanVelocityFilter(accel_noise, measurement_noise)
    raise ValueError(f"unknown velocity estimator {kind!r}: use 'alpha_beta' or 'kalman'")
