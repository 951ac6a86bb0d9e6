"""Independent re-implementation of docs/model.md section 1 (the plant) for the tests.

Written from the docs/model.md equations only; it imports nothing from ``softarm``, so
tests that compare the FMUs or the package's model code against it are checks
against a second, separate transcription of the equations.
"""

import math

import numpy as np

PAPER = dict(
    L=0.056, m=0.006, g=9.81, D=1.91e-5, alpha=0.62, A=0.15, beta=0.98,
    gamma=0.25, n=3.0, k=(0.91e-4, 21e-4, 21e-4, 18e-4, 7.3e-4, 1.2e-4),
    symmetricStiffness=True,
)


def mass(q, p):
    return p["L"] ** 2 * p["m"] * (q**4 / 25920.0 - q**2 / 504.0 + 1.0 / 20.0)


def mass_dq(q, p):
    return p["L"] ** 2 * p["m"] * (q**3 / 6480.0 - q / 252.0)


def gravity(q, p):
    return p["L"] * p["g"] * p["m"] * (q**5 / 6720.0 - q**3 / 180.0 + q / 12.0)


def stiffness(q, p):
    s = abs(q) if p["symmetricStiffness"] else q
    return sum(c * s**i for i, c in enumerate(p["k"]))


def tip_jacobian(q, L):
    """(Jx, Jy) of the tip position p(q) = L((1-cos q)/q, sin q/q)."""
    if abs(q) < 1e-4:
        return L * (0.5 - q**2 / 8.0), L * (-q / 3.0 + q**3 / 30.0)
    return (L * (q * math.sin(q) - (1.0 - math.cos(q))) / q**2,
            L * (q * math.cos(q) - math.sin(q)) / q**2)


def bouc_wen_rate(qd, z, p):
    n = p["n"]
    az = abs(z)
    return p["A"] * qd - p["beta"] * abs(qd) * math.copysign(az**n, z) - p["gamma"] * qd * az**n


def rhs(t, x, p, u=0.0, tau_ext=0.0, f_tip=(0.0, 0.0)):
    """dx/dt for x = (q, qd, z); u, tau_ext and f_tip may be callables of t."""
    q, qd, z = x
    u = u(t) if callable(u) else u
    tau = tau_ext(t) if callable(tau_ext) else tau_ext
    fx, fy = f_tip(t) if callable(f_tip) else f_tip
    jx, jy = tip_jacobian(q, p["L"])
    K = stiffness(q, p)
    M = mass(q, p)
    C = 0.5 * mass_dq(q, p) * qd
    qdd = (u + tau + jx * fx + jy * fy - p["alpha"] * K * q - (1 - p["alpha"]) * K * z
           - (C + p["D"]) * qd - gravity(q, p)) / M
    return np.array([qd, qdd, bouc_wen_rate(qd, z, p)])
