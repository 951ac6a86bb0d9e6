"""Immersion-and-Invariance observer of the Bouc-Wen state (docs/model.md section 2, eqs. 3, 4, 19).

The estimate is ``zhat = x3hat - eta`` with ``eta = Lobs*(1-alpha)*M(q)*qd``
and the observer state ``x3hat`` driven by::

    dx3hat/dt = Lobs*(1-alpha)*M'(q)*qd^2
              + A*qd - beta*|qd|*|zhat|^(n-1)*zhat - gamma*qd*|zhat|^n
              + Lobs*(1-alpha)*(u - alpha*K*q - (C+D)*qd - (1-alpha)*K*zhat - G)

so that, with an exact model, ``e = z - zhat`` obeys
``de/dt = -Lobs*(1-alpha)^2*K(q)*e - (Bouc-Wen difference)``.

Discrete time
-------------
The observer is sampled every ``dt``; the input is held over the sample
(zero-order hold) and ``eta`` is recomputed exactly from every measurement,
so only the integral of ``dx3hat/dt`` over each sample is approximated.
Write ``dx3hat/dt = m + c0*u - c*K(q)*zhat + b`` with ``c0 = Lobs*(1-alpha)``,
``c = c0*(1-alpha)``, the measurement-driven part
``m = c0*(M'*qd^2 - alpha*K*q - (C+D)*qd - G) + A*qd`` and the Bouc-Wen shape
terms ``b = -beta*|qd|*|zhat|^(n-1)*zhat - gamma*qd*|zhat|^n``. Over the
sample from ``t_k`` to ``t_k+1``:

- ``c0*u`` is constant, integrated exactly;
- ``m`` and ``-c*K*zhat`` by the trapezoidal rule; the end-point half is
  applied when the measurement at ``t_k+1`` arrives, and since it is linear
  in ``zhat_k+1`` it is solved in closed form:
  ``zhat_k+1 = (x3' - eta_k+1)/(1 + dt/2*c*K_k+1)`` with ``x3'`` the state
  after the explicit parts. No future value is ever needed;
- ``b`` by forward Euler from the start of the sample (it is small: ~5e-3
  1/s against ~1 1/s for the other terms with the paper's values).

Why not plain forward Euler: ``m`` and ``c*K*zhat`` are large (~1 1/s with
the paper's gains) and balance only on average, so the left-endpoint rule
leaves a bias of order ``dt/2`` times their rate of change in ``zhat``:
about 4e-4 rad on the paper's sine at 1 kHz, as large as the tracking error
itself. The scheme above is second order in ``dt`` for everything but
``b``. ``|z|^(n-1)*z`` is written as ``copysign(|z|^n, z)``, finite for
every real ``n > 0``.
"""

from __future__ import annotations

import math

from softarm.control._checks import check_positive
from softarm.model import PlantParameters

__all__ = ["IIObserver"]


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
                           p.symmetric_stiffness, p.D, p.alpha, p.A)
        self._bw = (p.beta, p.gamma, p.n, gain, self.dt)
        self._c = gain * (1.0 - p.alpha)
        self._half_dt = 0.5 * self.dt
        self.reset()

    def reset(self) -> None:
        """Forget the state: the next measurement starts ``x3hat = eta`` so that ``zhat = 0``."""
        self._x3hat = None
        self._zhat = 0.0
        self._measured = 0.0
        self._coupling = 0.0
        self._pending = None

    @property
    def zhat(self) -> float:
        """Estimate of ``z`` [rad] at the latest measurement (0 before the first)."""
        return self._zhat

    @property
    def x3hat(self) -> float:
        """Observer state ``x3hat`` [rad] (None before the first measurement).

        After :meth:`advance` it holds the explicit part of the step to the next
        sample; the end-point half is added with the next measurement.
        """
        return self._x3hat

    def estimate(self, q: float, qd: float) -> float:
        """Take the measurement at the start of a sample and return ``zhat`` there.

        Each measurement is taken once: call :meth:`advance` before the next one.
        """
        if self._pending is not None:
            raise RuntimeError("estimate() called twice for one sample: call advance(u) first")
        self._terms(q, qd)
        self._pending = qd
        return self._zhat

    def advance(self, u: float) -> None:
        """Advance ``x3hat`` by ``dt`` with ``u`` [N m] held, from the last :meth:`estimate`."""
        if self._pending is None:
            raise RuntimeError("advance() needs a measurement first: call estimate(q, qd)")
        qd = self._pending
        self._pending = None
        self._advance(qd, u)

    def update(self, q: float, qd: float, u: float) -> float:
        """Measurement at the start of a sample, input held over it; return ``zhat`` at the start."""
        zhat = self.estimate(q, qd)
        self.advance(u)
        return zhat

    # ObserverBasedController calls _terms and _advance directly: it needs
    # the same model terms, so the model is evaluated once per sample.
    def _terms(self, q, qd):
        """Take a measurement and set ``zhat``.

        Returns ``(M, K, known)`` with ``known = alpha*K*q + (C+D)*qd + G``.
        """
        a0, a2, a4, da2, da4, b1, b3, b5, k0, k1, k2, k3, k4, k5, sym, D, alpha, A = self._constants
        gain = self._gain
        q2 = q * q
        s = abs(q) if sym else q
        K = k0 + s * (k1 + s * (k2 + s * (k3 + s * (k4 + s * k5))))
        M = a0 + q2 * (a2 + q2 * a4)
        dM = q * (da2 + q2 * da4)
        known = alpha * K * q + (0.5 * dM * qd + D) * qd + q * (b1 + q2 * (b3 + q2 * b5))
        measured = gain * (dM * qd * qd - known) + A * qd
        eta = gain * M * qd
        if self._x3hat is None:
            self._x3hat = eta
            zhat = 0.0
        else:  # end-point half of the trapezoid over the sample that just ended
            half_dt = self._half_dt
            x3 = self._x3hat + half_dt * (measured - self._measured + self._coupling)
            zhat = (x3 - eta) / (1.0 + half_dt * self._c * K)
            self._x3hat = zhat + eta
        self._measured = measured
        self._coupling = self._c * K * zhat
        self._zhat = zhat
        return M, K, known

    def _advance(self, qd, u):
        beta, gamma, n, gain, dt = self._bw
        zhat = self._zhat
        zn = abs(zhat) ** n
        rate = (self._measured + gain * u - self._coupling
                - beta * abs(qd) * math.copysign(zn, zhat) - gamma * qd * zn)
        self._x3hat += dt * rate
