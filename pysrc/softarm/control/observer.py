"""Immersion-and-Invariance observer of the Bouc-Wen state (SPEC section 2, eqs. 3, 4, 19).

The estimate is ``zhat = x3hat - eta`` with ``eta = Lobs*(1-alpha)*M(q)*qd``
and the observer state ``x3hat`` driven by::

    dx3hat/dt = Lobs*(1-alpha)*M'(q)*qd^2
              + A*qd - beta*|qd|*|zhat|^(n-1)*zhat - gamma*qd*|zhat|^n
              + Lobs*(1-alpha)*(u - alpha*K*q - (C+D)*qd - (1-alpha)*K*zhat - G)

so that, with an exact model, ``e = z - zhat`` obeys
``de/dt = -Lobs*(1-alpha)^2*K(q)*e - (Bouc-Wen difference)``.

Discrete time
-------------
The observer is sampled every ``dt`` with the input held over the sample
(zero-order hold), and ``x3hat`` is advanced by forward Euler from the
measurement at the start of the sample. Why Euler is enough: ``eta`` is
recomputed exactly from every new measurement, so only the *integral* of the
right-hand side is approximated; ``u`` is constant over the sample, so its
term is integrated exactly; and the left-endpoint rule's error on the smooth
remainder telescopes over the run to ``dt/2`` times the change of that
remainder, which for the identified model is of order 1e-7 rad at 1 kHz (the
error dynamics themselves are slow, ``Lobs*(1-alpha)^2*K*dt`` ~ 1e-3, so
stability is not the constraint). ``|z|^(n-1)*z`` is written as
``copysign(|z|^n, z)``, finite for every real ``n > 0``.
"""

from __future__ import annotations

import math

from softarm.control._checks import check_positive
from softarm.model import PlantParameters


class IIObserver:
    """Discrete-time I&I observer of the Bouc-Wen state ``z``.

    Parameters
    ----------
    params : PlantParameters
        The model the observer assumes (nominal values).
    Lobs : float
        Observer gain ``L`` of eq. (3) [1/(N m s)]; the paper uses 3000.
    dt : float
        Sample time [s].

    Notes
    -----
    Use :meth:`update` with the measurement at the start of a sample and the
    input held over it; or, inside a controller that needs ``zhat`` before it
    can compute ``u``, :meth:`estimate` then :meth:`advance`.
    """

    def __init__(self, params: PlantParameters, Lobs: float = 3000.0, dt: float = 1e-3):
        if not isinstance(params, PlantParameters):
            raise TypeError(f"params must be a PlantParameters, not {type(params).__name__}")
        self.params = params
        self.Lobs = check_positive("Lobs", Lobs)
        self.dt = check_positive("dt", dt)
        p = params
        a0, a2, a4 = p.mass_coefficients
        b1, b3, b5 = p.gravity_coefficients
        gain = self._gain = self.Lobs * (1.0 - p.alpha)
        # Everything step-invariant, in the order _terms/advance unpack it.
        self._constants = (a0, a2, a4, 2.0 * a2, 4.0 * a4, b1, b3, b5, *p.k,
                           p.symmetric_stiffness, p.D, p.alpha)
        self._bw = (p.A, p.beta, p.gamma, p.n, gain, 1.0 - p.alpha, self.dt)
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next measurement starts ``x3hat = eta`` so that ``zhat = 0``."""
        self._x3hat = None
        self._zhat = 0.0
        self._pending = None

    @property
    def zhat(self) -> float:
        """Estimate of ``z`` [rad] at the latest measurement (0 before the first)."""
        return self._zhat

    @property
    def x3hat(self) -> float:
        """Observer state ``x3hat`` [rad] (None before the first measurement)."""
        return self._x3hat

    def estimate(self, q: float, qd: float) -> float:
        """Take the measurement at the start of a sample and return ``zhat`` there."""
        self._pending = (qd, self._terms(q, qd))
        return self._zhat

    def advance(self, u: float) -> None:
        """Advance ``x3hat`` by ``dt`` with ``u`` [N m] held, from the last :meth:`estimate`."""
        if self._pending is None:
            raise RuntimeError("advance() needs a measurement first: call estimate(q, qd)")
        qd, (_, K, known, dm_qd2) = self._pending
        self._pending = None
        self._advance(qd, dm_qd2, known, K, u)

    def update(self, q: float, qd: float, u: float) -> float:
        """Measurement at the start of a sample, input held over it; return ``zhat`` at the start."""
        zhat = self.estimate(q, qd)
        self.advance(u)
        return zhat

    # ObserverBasedController calls _terms and _advance directly: it needs
    # the same model terms, so the model is evaluated once per sample.
    def _terms(self, q, qd):
        """Set ``zhat`` at (q, qd); return ``(M, K, known, M'*qd^2)`` with
        ``known = alpha*K*q + (C+D)*qd + G``."""
        a0, a2, a4, da2, da4, b1, b3, b5, k0, k1, k2, k3, k4, k5, sym, D, alpha = self._constants
        q2 = q * q
        s = abs(q) if sym else q
        K = k0 + s * (k1 + s * (k2 + s * (k3 + s * (k4 + s * k5))))
        M = a0 + q2 * (a2 + q2 * a4)
        dM = q * (da2 + q2 * da4)
        G = q * (b1 + q2 * (b3 + q2 * b5))
        known = alpha * K * q + (0.5 * dM * qd + D) * qd + G
        eta = self._gain * M * qd
        if self._x3hat is None:
            self._x3hat = eta
        self._zhat = self._x3hat - eta
        return M, K, known, dM * qd * qd

    def _advance(self, qd, dm_qd2, known, K, u):
        A, beta, gamma, n, gain, one_minus_alpha, dt = self._bw
        zhat = self._zhat
        zn = abs(zhat) ** n
        rate = (gain * (dm_qd2 + u - known - one_minus_alpha * K * zhat)
                + A * qd - beta * abs(qd) * math.copysign(zn, zhat) - gamma * qd * zn)
        self._x3hat += dt * rate
