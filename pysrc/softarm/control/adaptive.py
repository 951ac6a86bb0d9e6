"""Adaptive baseline controller, eqs. (33)-(36) of the paper (docs/model.md section 4).

::

    nu = dqr + lam_a*(qr - q),  a = ddqr + lam_a*(dqr - qd),  r = nu - qd
    Y  = [1, q, q^2, q^3, q^4, q^5]
    u  = M(q)*a + (C(q,qd) + D)*nu + G(q) + F*r + Y . theta_hat
    dtheta_hat/dt = Gamma^-1 * Y^T * r

``Y . theta_hat`` estimates the whole elastic moment, the hysteresis
included. Discrete time: ``u`` is computed with ``theta_hat`` at the current
measurement, then ``theta_hat`` is advanced over the sample by forward Euler
from that measurement (``theta_hat += dt*Gamma^-1*Y*r``). Euler is enough
because the adaptation loop is slow next to ``dt``: through ``M*dr/dt ~
-Y.(theta - theta_hat)`` it oscillates at about ``sqrt(|Y|^2/(Gamma*M))``,
~85 rad/s at q = 0.5 with the simulation tuning (~57 rad/s with the
experiment tuning), i.e. < 0.1 rad per 1 ms sample.
"""

from __future__ import annotations

import math
from typing import Sequence, Tuple, Union

from softarm.control._checks import check_positive
from softarm.control.base import Measurement, ReferenceSample
from softarm.model import PlantParameters, nominal_parameters

__all__ = ["AdaptiveController", "EXPERIMENT_GAMMA", "GAMMA_PRESETS", "SIMULATION_GAMMA"]

#: Gamma of the paper's simulations: 200*I(6).
SIMULATION_GAMMA = 200.0
#: Gamma of the paper's experiments: diag(10000, 1000, 100, 10, 10, 10).
EXPERIMENT_GAMMA = (10000.0, 1000.0, 100.0, 10.0, 10.0, 10.0)
#: Named Gamma tunings for :class:`AdaptiveController` (``gamma_preset=`` or CLI use).
GAMMA_PRESETS = {"simulation": SIMULATION_GAMMA, "experiment": EXPERIMENT_GAMMA}


class AdaptiveController:
    """Adaptive sliding controller with a polynomial elastic-moment estimate.

    Parameters
    ----------
    params : PlantParameters, optional
        Nominal model (M, C, D, G); :func:`softarm.model.nominal_parameters` when omitted.
    dt : float
        Sample time [s].
    F : float
        Gain on ``r`` [N m s/rad] (paper: 0.00015).
    lam_a : float
        Sliding-surface slope ``lambda_a`` [1/s] (paper: 7).
    Gamma : float, sequence of 6 floats or str
        Adaptation gain matrix ``Gamma`` (its inverse scales the update):
        a scalar for ``Gamma*I``, six values for a diagonal, or a name from
        :data:`GAMMA_PRESETS` (``"simulation"`` = 200*I, ``"experiment"``).

    Attributes
    ----------
    theta_hat : tuple of 6 floats
        Current estimate of the elastic-moment coefficients [N m / rad^i].
    """

    name = "adaptive"

    def __init__(self, params: PlantParameters | None = None, dt: float = 1e-3,
                 F: float = 0.00015, lam_a: float = 7.0,
                 Gamma: Union[float, Sequence[float], str] = SIMULATION_GAMMA):
        self.params = nominal_parameters() if params is None else params
        self.dt = check_positive("dt", dt)
        self.F = check_positive("F", F)
        self.lam_a = check_positive("lam_a", lam_a)
        self.Gamma = _diagonal_gamma(Gamma)
        p = self.params
        a0, a2, a4 = p.mass_coefficients
        b1, b3, b5 = p.gravity_coefficients
        self._constants = (a0, a2, a4, 2.0 * a2, 4.0 * a4, b1, b3, b5, p.D,
                           self.F, self.lam_a)
        self._gains = tuple(self.dt / g for g in self.Gamma)
        self.reset()

    @property
    def gains(self) -> dict:
        """The gains as a plain dict (for result metadata)."""
        return dict(F=self.F, lam_a=self.lam_a, Gamma=list(self.Gamma))

    @property
    def bandwidth(self) -> float:
        """Fastest rate the sampled closed loop must follow [1/s]: ``F/M(0) + lam_a``.

        The feedback ``F*r`` acts on the inertia ``M``; with the simulation
        tuning that is about 167 1/s, and the co-simulated sine is stable at
        dt = 10 ms and divergent at 20 ms.
        """
        return self.F / self._constants[0] + self.lam_a

    def reset(self) -> None:
        """``theta_hat`` back to 0."""
        self.theta_hat: Tuple[float, ...] = (0.0,) * 6

    def step(self, t: float, measurement: Measurement, reference: ReferenceSample) -> float:
        """Return ``u`` [N m] for the measurement at ``t`` and advance ``theta_hat`` by ``dt``."""
        q, qd = measurement
        qr, dqr, ddqr = reference
        a0, a2, a4, da2, da4, b1, b3, b5, D, F, lam_a = self._constants
        q2 = q * q
        M = a0 + q2 * (a2 + q2 * a4)
        dM = q * (da2 + q2 * da4)
        G = q * (b1 + q2 * (b3 + q2 * b5))
        nu = dqr + lam_a * (qr - q)
        r = nu - qd
        t0, t1, t2, t3, t4, t5 = self.theta_hat
        u = (M * (ddqr + lam_a * (dqr - qd)) + (0.5 * dM * qd + D) * nu + G + F * r
             + t0 + q * (t1 + q * (t2 + q * (t3 + q * (t4 + q * t5)))))
        g0, g1, g2, g3, g4, g5 = self._gains
        y1 = q * r
        y2 = q * y1
        y3 = q * y2
        y4 = q * y3
        self.theta_hat = (t0 + g0 * r, t1 + g1 * y1, t2 + g2 * y2, t3 + g3 * y3,
                          t4 + g4 * y4, t5 + g5 * q * y4)
        return u


def _diagonal_gamma(gamma) -> Tuple[float, ...]:
    if isinstance(gamma, str):
        if gamma not in GAMMA_PRESETS:
            raise ValueError(f"unknown Gamma preset {gamma!r}; valid: {sorted(GAMMA_PRESETS)}")
        gamma = GAMMA_PRESETS[gamma]
    if isinstance(gamma, (int, float)):
        values = (gamma,) * 6
    else:
        try:
            values = tuple(gamma)
        except TypeError:
            raise ValueError(f"Gamma must be a number or 6 numbers, not {gamma!r}") from None
        if len(values) != 6:
            raise ValueError(f"Gamma needs 6 diagonal entries (one per Y term), got {len(values)}")
    bad = [f"Gamma[{i}] = {v!r}" for i, v in enumerate(values)
           if not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0.0]
    if bad:
        raise ValueError("Gamma must be finite and > 0: " + ", ".join(bad))
    return tuple(float(v) for v in values)
