"""Simulation of eq. (1) for many parameter sets, with exact parameter sensitivities.

The identification needs the plant's response to a logged moment for
thousands of candidate parameter sets, and its Jacobian with respect to them.
The FMU through FMPy costs one FMI round trip per communication step and
gives no sensitivities, so the same equations (docs/model.md section 1: those
of :mod:`softarm.model` and of the Modelica source) are written here once in
CasADi: one classical Runge-Kutta (RK4) step, and its forward sensitivity
``S+ = dF/dx S + dF/dp`` (forward automatic differentiation), rolled over a
fixed-length chunk of steps with ``mapaccum``. The chunk functions do not
depend on the log, so they are generated as C and compiled once (cached under
the user cache folder); without a C compiler CasADi's virtual machine runs
them, about ten times slower. ``tests/identification/test_simulate.py``
checks the result against the committed FMU.

The moment is held constant over each interval of the log's time grid (as the
loop holds ``u`` over a control period); each interval is split into equal
RK4 steps of at most ``max_step`` seconds.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

__all__ = ["MODEL_PARAMETERS", "GEOMETRY", "Simulator", "parameter_vector"]

#: Parameters of eq. (1) the identification can estimate, in vector order.
#: ``k1..k6`` are the FMU's ``k[1]..k[6]`` (``K = k1 + k2*s + ... + k6*s^5``).
MODEL_PARAMETERS = ("k1", "k2", "k3", "k4", "k5", "k6", "D", "alpha", "A", "beta", "gamma", "n")

#: Geometry, fixed during identification: length, mass, gravity.
GEOMETRY = ("L", "m", "g")

CHUNK = 400
"""RK4 steps per call of the compiled functions (the tail of a log is padded with zero-length steps)."""

_TINY = 1e-30  # keeps d(|z|^n)/dn finite at z = 0 (0*log 0 would be NaN)
_NP = len(MODEL_PARAMETERS)


def parameter_vector(params) -> np.ndarray:
    """The :data:`MODEL_PARAMETERS` of a :class:`~softarm.model.PlantParameters` as a vector."""
    return np.array(list(params.k) + [params.D, params.alpha, params.A, params.beta,
                                      params.gamma, params.n], dtype=float)


def _rhs(ca, x, u, p, geo):
    """Eq. (1) right-hand side; ``geo = (L, m, g, symmetric)``."""
    q, qd, z = x[0], x[1], x[2]
    k = [p[i] for i in range(6)]
    D, alpha, A, beta, gamma, n = (p[i] for i in range(6, 12))
    L, m, g, sym = geo[0], geo[1], geo[2], geo[3]
    c_m = L * L * m
    c_g = L * g * m
    q2 = q * q
    M = c_m * (q2 * q2 / 25920.0 - q2 / 504.0 + 1.0 / 20.0)
    dM = c_m * (q2 * q / 6480.0 - q / 252.0)
    G = c_g * q * (q2 * q2 / 6720.0 - q2 / 180.0 + 1.0 / 12.0)
    s = sym * ca.fabs(q) + (1.0 - sym) * q
    K = k[0] + s * (k[1] + s * (k[2] + s * (k[3] + s * (k[4] + s * k[5]))))
    C = 0.5 * dM * qd
    tau_el = alpha * K * q + (1.0 - alpha) * K * z
    qdd = (u - tau_el - (C + D) * qd - G) / M
    az_n = ca.exp(n * ca.log(ca.fmax(ca.fabs(z), _TINY)))
    zd = A * qd - beta * ca.fabs(qd) * ca.sign(z) * az_n - gamma * qd * az_n
    return ca.vertcat(qd, qdd, zd)


def _chunk_functions():
    """``roll(x0, P, geo, U, H) -> X`` and ``sens(x0, S0, P, geo, U, H) -> (X, Sq, S_end)``."""
    import casadi as ca

    x = ca.SX.sym("x", 3)
    S = ca.SX.sym("S", 3, _NP)
    p = ca.SX.sym("p", _NP)
    geo = ca.SX.sym("geo", 4)
    u = ca.SX.sym("u")
    h = ca.SX.sym("h")
    f = lambda xx: _rhs(ca, xx, u, p, geo)
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    xn = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    Sn = ca.mtimes(ca.jacobian(xn, x), S) + ca.jacobian(xn, p)
    step = ca.Function("step", [x, p, geo, u, h], [xn])
    sstep = ca.Function("sstep", [ca.vertcat(x, ca.vec(S)), p, geo, u, h],
                        [ca.vertcat(xn, ca.vec(Sn))])
    roll = step.mapaccum("roll", CHUNK, [0], [0])
    sroll = sstep.mapaccum("sroll", CHUNK, [0], [0])
    X0 = ca.MX.sym("x0", 3)
    S0 = ca.MX.sym("S0", 3, _NP)
    P = ca.MX.sym("P", _NP)
    GEO = ca.MX.sym("geo", 4)
    U = ca.MX.sym("U", 1, CHUNK)
    H = ca.MX.sym("H", 1, CHUNK)
    X = roll(X0, P, GEO, U, H)
    f_roll = ca.Function("sa_roll", [X0, P, GEO, U, H], [X])
    Y = sroll(ca.vertcat(X0, ca.vec(S0)), P, GEO, U, H)
    # S is stored column-major: entries 3 + 3*j + 0 are dq/dp_j.
    Sq = Y[[3 + 3 * j for j in range(_NP)], :]
    S_end = ca.reshape(Y[3:, -1], 3, _NP)
    f_sens = ca.Function("sa_sens", [X0, S0, P, GEO, U, H], [Y[:3, :], Sq, S_end])
    return f_roll, f_sens


_COMPILED = None


def _functions():
    """The chunk functions, compiled to C once per CasADi version and source (cached)."""
    global _COMPILED
    if _COMPILED is not None:
        return _COMPILED
    import casadi as ca

    f_roll, f_sens = _chunk_functions()
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None or os.environ.get("SOFTARM_IDENTIFY_NO_COMPILE"):
        _COMPILED = (f_roll, f_sens)
        return _COMPILED
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator("sa_ident.c")
        cg.add(f_roll)
        cg.add(f_sens)
        source = Path(tmp) / "sa_ident.c"
        cg.generate(str(Path(tmp)) + os.sep)
        text = source.read_bytes()
        key = hashlib.sha256(text + ca.__version__.encode()).hexdigest()[:16]
        cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "softarm"
        library = cache / f"identify-{key}.so"
        if not library.is_file():
            cache.mkdir(parents=True, exist_ok=True)
            partial = cache / f".identify-{key}-{os.getpid()}.so"
            result = subprocess.run([compiler, "-O2", "-shared", "-fPIC", str(source), "-o", str(partial)],
                                    capture_output=True, text=True)
            if result.returncode != 0:
                _COMPILED = (f_roll, f_sens)
                return _COMPILED
            os.replace(partial, library)
    _COMPILED = (ca.external("sa_roll", str(library)), ca.external("sa_sens", str(library)))
    return _COMPILED


class Simulator:
    """Angle response of eq. (1) to a logged moment, for any parameter vector.

    Parameters
    ----------
    t : array (N+1,)
        Time grid [s], strictly increasing; the response is returned on it.
    u : array (N,)
        Moment [N m] held over ``[t[i], t[i+1])``.
    geometry : mapping
        ``L``, ``m``, ``g`` (fixed).
    symmetric_stiffness : bool
        Evaluate ``K`` at ``|q|`` (the FMU's default).
    x0 : (q0, qd0, z0)
        Initial state.
    max_step : float
        Largest RK4 step [s]. The plant's poles are near 10 rad/s, so 5 ms
        keeps the integration error far below any tracker's noise (the FMU
        comparison test measures it).
    """

    def __init__(self, t: Sequence[float], u: Sequence[float], geometry: Mapping[str, float],
                 symmetric_stiffness: bool = True, x0=(0.0, 0.0, 0.0), max_step: float = 5e-3):
        t = np.asarray(t, dtype=float)
        u = np.asarray(u, dtype=float)
        if t.ndim != 1 or len(t) < 2 or u.shape != (len(t) - 1,):
            raise ValueError(f"need t of N+1 times and u of N moments, got {t.shape} and {u.shape}")
        dt = np.diff(t)
        if not np.all(dt > 0):
            raise ValueError("time grid must be strictly increasing")
        self.t = t
        sub = np.maximum(1, np.ceil(dt / max_step - 1e-9).astype(int))
        steps = int(sub.sum())
        self.steps = steps
        chunks = -(-steps // CHUNK)
        U = np.zeros(chunks * CHUNK)
        H = np.zeros(chunks * CHUNK)
        U[:steps] = np.repeat(u, sub)
        H[:steps] = np.repeat(dt / sub, sub)
        self._U = U.reshape(chunks, 1, CHUNK)
        self._H = H.reshape(chunks, 1, CHUNK)
        # Index (into the concatenated step outputs) of the state at t[1..N].
        self._pick = np.cumsum(sub) - 1
        self._geo = np.array([geometry["L"], geometry["m"], geometry["g"],
                              1.0 if symmetric_stiffness else 0.0])
        self.x0 = np.asarray(x0, dtype=float)
        self._roll, self._sens = _functions()

    def simulate(self, p: Sequence[float]) -> tuple:
        """``(q, z)`` on the time grid for the parameter vector ``p`` (:data:`MODEL_PARAMETERS` order).

        Non-finite values (a diverging parameter set) are returned as they come.
        """
        p = np.asarray(p, dtype=float)
        x = self.x0
        out = []
        for U, H in zip(self._U, self._H):
            X = np.asarray(self._roll(x, p, self._geo, U, H))
            out.append(X)
            x = X[:, -1]
        X = np.concatenate(out, axis=1)[:, self._pick]
        return (np.concatenate(([self.x0[0]], X[0])), np.concatenate(([self.x0[2]], X[2])))

    def angle_and_jacobian(self, p: Sequence[float]) -> tuple:
        """``(q, dq/dp)``: the angle on the grid and its ``(N+1, 12)`` sensitivity."""
        p = np.asarray(p, dtype=float)
        x = self.x0
        S = np.zeros((3, _NP))
        qs, js = [], []
        for U, H in zip(self._U, self._H):
            X, Sq, S = self._sens(x, S, p, self._geo, U, H)
            X = np.asarray(X)
            qs.append(X[0])
            js.append(np.asarray(Sq))
            x = X[:, -1]
            S = np.asarray(S)
        q = np.concatenate(qs)[self._pick]
        J = np.concatenate(js, axis=1)[:, self._pick].T
        return np.concatenate(([self.x0[0]], q)), np.vstack((np.zeros((1, _NP)), J))
