"""The I&I observer (docs/model.md section 2) against the true plant integrated from tests/support/spec_reference.py."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.integrate import trapezoid as scipy_trapezoid

import support.spec_reference as sr
from softarm.control import IIObserver
from softarm.model import PlantParameters

DT = 1e-3


def _params(**changes):
    return PlantParameters.from_mapping(dict(sr.PAPER, **changes))


def _equilibrium_input(q, z, p):
    """u holding the plant at rest at (q, z): eq. (1) with qd = qdd = 0."""
    K = sr.stiffness(q, p)
    return p["alpha"] * K * q + (1 - p["alpha"]) * K * z + sr.gravity(q, p)


def _observe(p, x0, u0, du, w, duration, Lobs):
    """Integrate the true plant (solve_ivp, tight tolerances) under u(t) = u0 + du*sin(w*t) and
    run the discrete observer on its samples at 1 kHz. Returns t, q, qd, z, zhat at the samples.

    The observer integrates its input as held over each sample, so it is given the exact mean
    of u(t) over the sample: for the observer a held input and its mean are the same thing,
    while the plant sees the smooth input without the discontinuities of a hold.
    """
    t = np.arange(int(round(duration / DT)) + 1) * DT
    sol = solve_ivp(lambda s, x: sr.rhs(s, x, p, u0 + du * math.sin(w * s)), (0.0, t[-1]), x0,
                    t_eval=t, method="DOP853", rtol=1e-11, atol=1e-13)
    assert sol.success
    q, qd, z = sol.y
    u_mean = u0 + du * (np.cos(w * t) - np.cos(w * (t + DT))) / (w * DT)
    observer = IIObserver(PlantParameters.from_mapping(p), Lobs=Lobs, dt=DT)
    zhat = np.array([observer.update(q[k], qd[k], u_mean[k]) for k in range(len(t))])
    return t, q, qd, z, zhat


def test_error_decays_at_the_predicted_rate_at_rest():
    # At rest (qd = 0) the Bouc-Wen difference vanishes, so docs/model.md section 2 gives exactly
    # de/dt = -Lobs*(1-alpha)^2*K(q)*e: ln|e| is a line of slope -Lobs*(1-alpha)^2*K(0.5)
    # (= -0.84 1/s). Forward Euler at 1 ms changes the slope by a factor
    # -ln(1 - rate*dt)/(rate*dt) - 1 ~ 4e-4; allow 0.5 %.
    p, q0, z0, Lobs = dict(sr.PAPER), 0.5, 0.3, 3000.0
    u0 = _equilibrium_input(q0, z0, p)
    t, q, qd, z, zhat = _observe(p, [q0, 0.0, z0], u0, 0.0, 1.0, 4.0, Lobs)
    assert np.abs(q - q0).max() < 1e-9  # the plant really stays at rest
    e = z - zhat
    slope = np.polyfit(t, np.log(np.abs(e)), 1)[0]
    predicted = Lobs * (1 - p["alpha"]) ** 2 * sr.stiffness(q0, p)
    assert -slope == pytest.approx(predicted, rel=5e-3)


def test_error_decays_within_the_predicted_band_while_moving():
    # Moving, docs/model.md section 2 adds the Bouc-Wen difference: by the mean value theorem (n = 3)
    # de/dt = -(Lobs*(1-alpha)^2*K + n*xi^(n-1)*(beta*|qd| + gamma*qd*sign(xi)))*e with
    # |xi| <= max(|z|, |zhat|), so -ln|e(T)/e(0)| lies between the integral of
    # Lobs*(1-alpha)^2*K(q(t)) and that plus the integral of n*zmax^(n-1)*(beta+gamma)*|qd|.
    # 1 % slack covers Euler at 1 ms and the ZOH of the smooth input.
    p, q0, z0, Lobs = dict(sr.PAPER), 0.5, 0.3, 3000.0
    u0 = _equilibrium_input(q0, z0, p)
    t, q, qd, z, zhat = _observe(p, [q0, 0.0, z0], u0, 2e-4, 2.0, 4.0, Lobs)
    assert np.ptp(q) > 0.05  # it does move
    e = z - zhat
    decay = -math.log(abs(e[-1] / e[0]))
    k_rate = scipy_trapezoid(Lobs * (1 - p["alpha"]) ** 2 * np.array([sr.stiffness(v, p) for v in q]), t)
    zmax = np.maximum(np.abs(z), np.abs(zhat))
    bw_rate = scipy_trapezoid(p["n"] * zmax ** (p["n"] - 1) * (p["beta"] + p["gamma"]) * np.abs(qd), t)
    assert k_rate * 0.99 <= decay <= (k_rate + bw_rate) * 1.01
    assert bw_rate > 0.02 * k_rate  # the band is not degenerate: the motion matters


def test_zhat_tracks_z():
    # With a fast observer (rate Lobs*(1-alpha)^2*K ~ 5.6 1/s at q = 0.5) the initial error
    # of 0.3 rad is below 0.3*exp(-5.6*3) ~ 1e-8 after 3 s; what remains is the error of the
    # discrete-time scheme (observer module docstring), second order in dt except for the
    # small Bouc-Wen shape terms: bound it by 5e-6 rad over the last 2 s (measured 1.3e-6;
    # plain forward Euler leaves 1.2e-5 here, and 4e-4 on the paper's closed-loop sine).
    p = dict(sr.PAPER)
    u0 = _equilibrium_input(0.5, 0.3, p)
    t, q, qd, z, zhat = _observe(p, [0.5, 0.0, 0.3], u0, 3e-4, 3.0, 5.0, 20000.0)
    late = t >= 3.0
    assert np.ptp(z[late]) > 0.01  # z really varies, so tracking is not trivial
    assert np.abs(z - zhat)[late].max() < 5e-6


@pytest.mark.parametrize("n", [1.0, 2.5, 3.0])
def test_real_exponent_and_negative_z(n):
    # Any real n > 0 (docs/model.md section 2) with z < 0: |z|^(n-1)*z must not go NaN, and the error
    # must still shrink by at least the K-term's decay (the Bouc-Wen difference is
    # dissipative for beta > gamma here), 1 % slack for the discretisation.
    p = dict(sr.PAPER, n=n)
    u0 = _equilibrium_input(-0.4, -0.1, p)
    Lobs = 3000.0
    t, q, qd, z, zhat = _observe(p, [-0.4, 0.0, -0.1], u0, 2e-4, 2.0, 3.0, Lobs)
    assert np.all(np.isfinite(zhat))
    assert np.any(zhat < 0.0) and np.all(z < 0.0)
    e = z - zhat
    k_rate = scipy_trapezoid(Lobs * (1 - p["alpha"]) ** 2 * np.array([sr.stiffness(v, p) for v in q]), t)
    assert -math.log(abs(e[-1] / e[0])) >= 0.99 * k_rate


def test_two_updates_match_spec_formula():
    # Expected: docs/model.md section 2's dx3hat/dt written here from support.spec_reference, integrated as
    # the observer module documents: u exact (held), the measurement-driven part m and the
    # term -c*K*zhat by the trapezoid (implicit in the new zhat, solved here by fixed-point
    # iteration rather than the closed form), the Bouc-Wen shape terms by Euler.
    p = dict(sr.PAPER)
    a, L = p["alpha"], 3000.0
    c0, c = L * (1 - a), L * (1 - a) ** 2
    observer = IIObserver(PlantParameters.from_mapping(p), Lobs=L, dt=DT)

    def m_part(q, qd):
        K, dM = sr.stiffness(q, p), sr.mass_dq(q, p)
        return (c0 * (dM * qd**2 - a * K * q - (0.5 * dM * qd + p["D"]) * qd - sr.gravity(q, p))
                + p["A"] * qd)

    def eta(q, qd):
        return c0 * sr.mass(q, p) * qd

    def shape(qd, zhat):
        return sr.bouc_wen_rate(qd, zhat, p) - p["A"] * qd

    samples = [(0.3, -0.2, 1e-3), (0.2998, -0.19, 1.2e-3), (0.2996, -0.18, 0.9e-3)]
    x3, zhat = eta(*samples[0][:2]), 0.0
    assert observer.update(*samples[0]) == 0.0
    for (q0, qd0, u0), (q1, qd1, u1) in zip(samples, samples[1:]):
        explicit = x3 + DT * (0.5 * m_part(q0, qd0) + 0.5 * m_part(q1, qd1) + c0 * u0
                              - 0.5 * c * sr.stiffness(q0, p) * zhat + shape(qd0, zhat))
        new = zhat
        for _ in range(50):
            new = explicit - 0.5 * DT * c * sr.stiffness(q1, p) * new - eta(q1, qd1)
        x3, zhat = new + eta(q1, qd1), new
        assert observer.update(q1, qd1, u1) == pytest.approx(zhat, rel=1e-10)
        assert observer.zhat == pytest.approx(zhat, rel=1e-10)


def test_reset_and_misuse():
    observer = IIObserver(_params(), dt=DT)
    observer.update(0.1, 0.2, 1e-3)
    observer.update(0.1, 0.2, 1e-3)
    assert observer.zhat != 0.0
    observer.reset()
    assert observer.zhat == 0.0 and observer.x3hat is None
    with pytest.raises(RuntimeError, match="estimate"):
        observer.advance(1e-3)
    observer.estimate(0.1, 0.2)
    with pytest.raises(RuntimeError, match="called twice"):
        observer.estimate(0.1, 0.2)
    for bad in (dict(Lobs=0.0), dict(Lobs=-3.0), dict(dt=0.0), dict(dt=float("nan")),
                dict(Lobs=float("inf"))):
        with pytest.raises(ValueError, match="must be finite and > 0"):
            IIObserver(_params(), **bad)
    with pytest.raises(TypeError, match="PlantParameters"):
        IIObserver(dict(sr.PAPER))
