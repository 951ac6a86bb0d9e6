"""Observer-based tracking controller, eq. (11) of the paper (docs/model.md section 3).

With ``r = (dqr - qd) + lam*(qr - q)``::

    u = alpha*K*q + (C+D)*qd + G + (1-alpha)*K*zhat + M*(ddqr + lam*(dqr - qd) + Kc*r)

and ``zhat`` from the composed :class:`~softarm.control.observer.IIObserver`.
Each :meth:`ObserverBasedController.step` uses ``zhat`` at the current
measurement, then advances the observer over the sample with the returned
``u`` held (see the observer's module for the discrete-time scheme).
"""

from __future__ import annotations

import math

from softarm.control._checks import check_positive
from softarm.control.base import Measurement, ReferenceSample
from softarm.control.observer import IIObserver
from softarm.model import PlantParameters, nominal_parameters

__all__ = ["ObserverBasedController", "PAPER_GAINS"]

#: Gains the paper uses in simulation and on the rig.
PAPER_GAINS = dict(Kc=80.0, lam=12.0, Lobs=3000.0)


class ObserverBasedController:
    """Feedback linearisation with the I&I estimate of the hysteresis, eq. (11).

    Parameters
    ----------
    params : PlantParameters, optional
        The controller's (nominal) model; :func:`softarm.model.nominal_parameters`
        when omitted.
    dt : float
        Sample time [s].
    Kc : float
        Gain on the sliding variable ``r`` [1/s] (paper: 80).
    lam : float
        Sliding-surface slope ``lambda`` [1/s] (paper: 12).
    Lobs : float
        Observer gain (paper: 3000).

    Attributes
    ----------
    zhat : float
        Estimate of the Bouc-Wen state [rad] used for the latest ``u``.
    observer : IIObserver
        The composed observer.
    """

    name = "observer"

    def __init__(self, params: PlantParameters | None = None, dt: float = 1e-3,
                 Kc: float = PAPER_GAINS["Kc"], lam: float = PAPER_GAINS["lam"],
                 Lobs: float = PAPER_GAINS["Lobs"]):
        self.params = nominal_parameters() if params is None else params
        self.dt = check_positive("dt", dt)
        self.Kc = check_positive("Kc", Kc)
        self.lam = check_positive("lam", lam)
        self.observer = IIObserver(self.params, Lobs=Lobs, dt=self.dt)
        self.Lobs = self.observer.Lobs
        self._one_minus_alpha = 1.0 - self.params.alpha
        self.reset()

    @property
    def gains(self) -> dict:
        """The gains as a plain dict (for result metadata)."""
        return dict(Kc=self.Kc, lam=self.lam, Lobs=self.Lobs)

    @property
    def bandwidth(self) -> float:
        """Fastest rate the sampled closed loop must follow [1/s]: ``Kc + lam``.

        The error ``r`` decays at ``Kc`` and the position error at ``lam``;
        held over ``dt`` the loop loses stability near ``bandwidth * dt = 2.5``
        (co-simulated sine: stable at dt = 25 ms, divergent at 30 ms).
        """
        return self.Kc + self.lam

    def reset(self) -> None:
        """Reset the observer (``zhat`` back to 0 at the next measurement)."""
        self.observer.reset()
        self.zhat = 0.0

    def step(self, t: float, measurement: Measurement, reference: ReferenceSample) -> float:
        """Return ``u`` [N m] for the measurement at ``t`` and advance the observer by ``dt``."""
        # IIObserver._terms and IIObserver._advance written out in one
        # function (same operations in the same order, so bitwise the same
        # numbers): two calls and their attribute lookups are a measurable
        # share of a 1 kHz step in Python (benchmarks/sweep_scaling.py).
        q, qd = measurement
        qr, dqr, ddqr = reference
        obs = self.observer
        a0, a2, a4, da2, da4, b1, b3, b5, k0, k1, k2, k3, k4, k5, sym, D, alpha, A = obs._constants
        gain = obs._gain
        c = obs._c
        q2 = q * q
        s = abs(q) if sym else q
        K = k0 + s * (k1 + s * (k2 + s * (k3 + s * (k4 + s * k5))))
        M = a0 + q2 * (a2 + q2 * a4)
        dM = q * (da2 + q2 * da4)
        known = alpha * K * q + (0.5 * dM * qd + D) * qd + q * (b1 + q2 * (b3 + q2 * b5))
        measured = gain * (dM * qd * qd - known) + A * qd
        eta = gain * M * qd
        x3hat = obs._x3hat
        if x3hat is None:
            x3hat = eta
            zhat = 0.0
        else:  # end-point half of the trapezoid over the sample that just ended
            half_dt = obs._half_dt
            x3 = x3hat + half_dt * (measured - obs._measured + obs._coupling)
            zhat = (x3 - eta) / (1.0 + half_dt * c * K)
            x3hat = zhat + eta
        coupling = c * K * zhat
        velocity_error = dqr - qd
        lam = self.lam
        r = velocity_error + lam * (qr - q)
        u = (known + self._one_minus_alpha * K * zhat
             + M * (ddqr + lam * velocity_error + self.Kc * r))
        beta, gamma, n, gain, dt = obs._bw
        zn = abs(zhat) ** n
        rate = (measured + gain * u - coupling
                - beta * abs(qd) * math.copysign(zn, zhat) - gamma * qd * zn)
        obs._x3hat = x3hat + dt * rate
        obs._measured = measured
        obs._coupling = coupling
        obs._zhat = zhat
        self.zhat = zhat
        return u
