"""The fit: simulation error against the logged angle, global stage then least squares.

Parameters are searched as ``theta = log(p)`` (every estimated parameter is
positive) except ``alpha``, searched as ``logit(alpha)`` (it lies in (0, 1)),
inside bounds around the start values (:func:`default_bounds`). The global
stage is SciPy's differential evolution on a coarse simulation (RK4 steps
of up to 25 ms: the plant's poles are near 10 rad/s, so the response moves
by well under a milli-radian); its best members and the start point are then
refined by :func:`scipy.optimize.least_squares` (trust region reflective)
with the exact Jacobian of the fine simulation, and the best refined point
wins. Standard errors come from that Jacobian at the optimum (Gauss-Newton
covariance ``s^2 (J^T J)^-1``, ``s^2`` the residual variance).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from softarm.identification.simulate import MODEL_PARAMETERS, Simulator, parameter_vector

__all__ = ["FitProblem", "FitResult", "default_bounds", "fit", "rmse_of"]

COARSE_STEP = 0.025
"""RK4 step of the global stage [s]."""
FINE_STEP = 0.005
"""RK4 step of the local stage and of every reported figure [s]."""

_LOGIT = ("alpha",)


def default_bounds(start: Mapping[str, float]) -> Dict[str, Tuple[float, float]]:
    """Search bounds of each parameter around its start value.

    Stiffness coefficients, ``D``, ``A``, ``beta``, ``gamma``: a factor 10
    either way; ``alpha``: [0.02, 0.98]; ``n``: [1, 6].
    """
    bounds = {}
    for name, value in start.items():
        if name == "alpha":
            bounds[name] = (0.02, 0.98)
        elif name == "n":
            bounds[name] = (1.0, 6.0)
        else:
            bounds[name] = (value / 10.0, value * 10.0)
    return bounds


def _to_theta(name: str, value: float) -> float:
    return math.log(value / (1 - value)) if name in _LOGIT else math.log(value)


def _from_theta(name: str, theta):
    return 1.0 / (1.0 + np.exp(-theta)) if name in _LOGIT else np.exp(theta)


def _dvalue_dtheta(name: str, value: float) -> float:
    return value * (1 - value) if name in _LOGIT else value


class _Data:
    """One log with its fine and coarse simulators and measurement interpolation."""

    def __init__(self, log, geometry, symmetric, x0, coarse: bool):
        self.log = log
        self.fine = Simulator(log.t, log.u, geometry, symmetric, x0, max_step=FINE_STEP)
        self.idx, self.w = _interpolation(log.t, log.meas_t)
        self.coarse = None
        if coarse:
            # The global stage only ranks candidates: a log recorded faster than
            # COARSE_STEP (1 kHz co-simulation, 100 Hz HIL) is simulated on a
            # grid of about COARSE_STEP with the moment averaged over each block.
            t_c, u_c = _decimate(log.t, log.u, COARSE_STEP)
            self.coarse = Simulator(t_c, u_c, geometry, symmetric, x0, max_step=COARSE_STEP)
            self.coarse_idx, self.coarse_w = _interpolation(t_c, log.meas_t)

    def at_measurements(self, q_grid, coarse: bool = False):
        idx, w = (self.coarse_idx, self.coarse_w) if coarse else (self.idx, self.w)
        a, b = q_grid[idx], q_grid[idx + 1]
        with np.errstate(invalid="ignore"):
            return np.where(w > 0, (1 - w) * a + w * b, a)

    def jac_at_measurements(self, J):
        return (1 - self.w)[:, None] * J[self.idx] + self.w[:, None] * J[self.idx + 1]


def _interpolation(t, meas_t):
    """Interval index and weight of each measurement time on the grid ``t``."""
    idx = np.clip(np.searchsorted(t, meas_t, side="right") - 1, 0, len(t) - 2)
    return idx, np.clip((meas_t - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)


def _decimate(t, u, step: float):
    """Grid of every k-th time (k so that the spacing is about ``step``), ``u`` time-averaged per block."""
    k = max(1, int(round(step / float(np.median(np.diff(t))))))
    if k == 1:
        return t, u
    edges = np.arange(0, len(u), k)
    t_c = np.append(t[edges], t[-1])
    work = np.add.reduceat(u * np.diff(t), edges)
    return t_c, work / np.diff(t_c)


@dataclass
class FitResult:
    """Outcome of :func:`fit`.

    Attributes
    ----------
    values : dict
        Every model parameter (estimated and fixed), by name.
    free : list of str
        Estimated parameters, in order of the covariance.
    stderr : dict
        Standard error of each estimated parameter.
    covariance, correlation : ndarray
        Of the estimated parameters.
    rmse : float
        Root mean square of the angle residual on the estimation data [rad].
    at_bound : list of str
        Estimated parameters that ended on a search bound.
    """

    values: Dict[str, float]
    free: List[str]
    stderr: Dict[str, float]
    covariance: np.ndarray
    correlation: np.ndarray
    rmse: float
    start_rmse: float
    converged: bool
    message: str
    at_bound: List[str]
    bounds: Dict[str, Tuple[float, float]]
    evaluations: int
    wall_time_s: float
    stages: List[dict] = field(default_factory=list)

    def vector(self) -> np.ndarray:
        """All values as a :data:`MODEL_PARAMETERS` vector."""
        return np.array([self.values[n] for n in MODEL_PARAMETERS])


class FitProblem:
    """The identification problem: logs, start values, which parameters are free.

    Parameters
    ----------
    logs : sequence of LogData
        Estimation data.
    start : PlantParameters
        Start values (and the values of fixed parameters, and the geometry).
    free : sequence of str
        Names from :data:`MODEL_PARAMETERS` to estimate.
    fixed : mapping, optional
        Values to fix (overriding ``start``) for parameters not estimated.
    x0 : (q0, qd0, z0)
        Initial state of every log (the arm at rest).
    """

    def __init__(self, logs, start, free: Sequence[str], fixed: Optional[Mapping[str, float]] = None,
                 bounds: Optional[Mapping[str, Tuple[float, float]]] = None, x0=(0.0, 0.0, 0.0),
                 global_stage: bool = True):
        self.start_values = dict(zip(MODEL_PARAMETERS, parameter_vector(start)))
        self.start_values.update(fixed or {})
        self.free = [n for n in MODEL_PARAMETERS if n in set(free)]
        geometry = {"L": start.L, "m": start.m, "g": start.g}
        self.data = [_Data(log, geometry, start.symmetric_stiffness, x0, global_stage) for log in logs]
        self.bounds = default_bounds({n: self.start_values[n] for n in self.free})
        self.bounds.update({n: b for n, b in (bounds or {}).items() if n in self.free})
        self.lower = np.array([_to_theta(n, self.bounds[n][0]) for n in self.free])
        self.upper = np.array([_to_theta(n, self.bounds[n][1]) for n in self.free])
        self._free_idx = [MODEL_PARAMETERS.index(n) for n in self.free]
        self.evaluations = 0

    def full_vector(self, theta) -> np.ndarray:
        """Model parameter vector for the search variables ``theta``."""
        p = np.array([self.start_values[n] for n in MODEL_PARAMETERS])
        for i, (name, th) in zip(self._free_idx, zip(self.free, theta)):
            p[i] = _from_theta(name, th)
        return p

    def theta_of(self, values: Mapping[str, float]) -> np.ndarray:
        """Search variables of a parameter mapping, clipped into the bounds."""
        theta = np.array([_to_theta(n, values[n]) for n in self.free])
        return np.clip(theta, self.lower + 1e-9, self.upper - 1e-9)

    def residual(self, theta, coarse: bool = False) -> np.ndarray:
        """Simulated minus measured angle, all logs concatenated [rad]."""
        self.evaluations += 1
        p = self.full_vector(theta)
        parts = []
        for d in self.data:
            q, _ = (d.coarse if coarse else d.fine).simulate(p)
            parts.append(d.at_measurements(q, coarse) - d.log.meas_q)
        r = np.concatenate(parts)
        # A diverging candidate: a large, finite, bounded penalty instead of inf/overflow.
        return np.clip(np.where(np.isfinite(r), r, 1e3), -1e3, 1e3)

    def residual_and_jacobian(self, theta) -> Tuple[np.ndarray, np.ndarray]:
        """Residual and its Jacobian with respect to ``theta``."""
        self.evaluations += 1
        p = self.full_vector(theta)
        rs, js = [], []
        for d in self.data:
            q, J = d.fine.angle_and_jacobian(p)
            rs.append(d.at_measurements(q) - d.log.meas_q)
            js.append(d.jac_at_measurements(J[:, self._free_idx]))
        chain = np.array([_dvalue_dtheta(n, p[i]) for n, i in zip(self.free, self._free_idx)])
        r, J = np.concatenate(rs), np.vstack(js) * chain
        bad = ~np.isfinite(r) | ~np.all(np.isfinite(J), axis=1)
        r[bad] = 1e3
        J[bad] = 0.0
        return r, J


def rmse_of(r: np.ndarray) -> float:
    """Root mean square [same unit as ``r``]."""
    return float(np.sqrt(np.mean(np.square(r))))


def _local(problem: "FitProblem", theta0, max_nfev: int):
    from scipy.optimize import least_squares

    cache = {}

    def both(th):
        key = th.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = problem.residual_and_jacobian(th)
        return cache[key]

    return least_squares(lambda th: both(th)[0], theta0, jac=lambda th: both(th)[1],
                         bounds=(problem.lower, problem.upper), method="trf", x_scale="jac",
                         xtol=1e-8, ftol=1e-8, gtol=1e-8, max_nfev=max_nfev)


def fit(problem: "FitProblem", global_stage: bool = True, seed: int = 0, popsize: int = 8,
        maxiter: int = 40, refine: int = 2, max_nfev: int = 100, cluster=None) -> FitResult:
    """Estimate the free parameters of ``problem``.

    Parameters
    ----------
    global_stage : bool
        Run differential evolution first (else refine from the start values only).
    seed : int
        Seed of the global stage (results are reproducible).
    popsize, maxiter : int
        Differential evolution population factor and generations.
    refine : int
        How many distinct members of the final population (best first) are
        refined besides the start point.
    max_nfev : int
        Least-squares iterations per refinement.
    cluster : softarm.experiments.cluster.ClusterMap, optional
        Evaluate each generation of the global stage, and run the
        refinements, on this Dask cluster. Same numbers as without it (each
        candidate's error does not depend on where it is computed).
    """
    from scipy.optimize import differential_evolution

    t0 = time.perf_counter()
    stages = []
    theta_start = problem.theta_of(problem.start_values)
    start_rmse = rmse_of(problem.residual(theta_start))
    starts = [("start values", theta_start)]
    if global_stage and problem.free:
        de = differential_evolution(lambda th: float(np.sum(problem.residual(th, coarse=True) ** 2)),
                                    list(zip(problem.lower, problem.upper)), popsize=popsize,
                                    maxiter=maxiter, tol=1e-4, seed=seed, polish=False, init="sobol",
                                    x0=theta_start, updating="deferred",
                                    workers=cluster if cluster is not None else 1)
        order = np.argsort(de.population_energies)
        picked = []
        for i in order:
            cand = de.population[i]
            if all(np.max(np.abs(cand - other) / (problem.upper - problem.lower)) > 0.05 for other in picked):
                picked.append(cand)
            if len(picked) >= refine:
                break
        starts += [(f"global stage #{k + 1}", th) for k, th in enumerate(picked)]
        stages.append({"stage": "differential_evolution", "generations": int(de.nit),
                       "evaluations": int(de.nfev),
                       "best_rmse_coarse": math.sqrt(float(de.fun) / sum(len(d.log.meas_q) for d in problem.data)),
                       "wall_time_s": time.perf_counter() - t0})
    best = None
    if cluster is not None:
        refined = cluster.submit_each(_Refine(problem, max_nfev), [th for _, th in starts])
        # Evaluations made on the workers (by their copies of the problem).
        remote = sum(n for _, _, n in refined) + sum(s.get("evaluations", 0) for s in stages)
    else:
        refined = [_Refine(problem, max_nfev)(th) for _, th in starts]
        remote = 0
    for (label, _), (res, wall, _) in zip(starts, refined):
        rm = rmse_of(res.fun)
        stages.append({"stage": "least_squares", "from": label, "rmse": rm, "iterations": int(res.nfev),
                       "status": int(res.status), "wall_time_s": wall})
        if best is None or rm < best[1]:
            best = (res, rm)
    res, rm = best
    r, J = problem.residual_and_jacobian(res.x)
    p = problem.full_vector(res.x)
    cov, se, corr = _covariance(problem, p, r, J)
    values = dict(zip(MODEL_PARAMETERS, p.tolist()))
    span = problem.upper - problem.lower
    at_bound = [n for n, th, lo, hi, w in zip(problem.free, res.x, problem.lower, problem.upper, span)
                if min(th - lo, hi - th) < 1e-3 * w]
    return FitResult(values=values, free=list(problem.free), stderr=dict(zip(problem.free, se.tolist())),
                     covariance=cov, correlation=corr, rmse=rm, start_rmse=start_rmse,
                     converged=bool(res.status > 0), message=str(res.message), at_bound=at_bound,
                     bounds=problem.bounds, evaluations=problem.evaluations + remote,
                     wall_time_s=time.perf_counter() - t0, stages=stages)


class _Refine:
    """One local refinement from a start point (a picklable callable: it may run on a Dask worker)."""

    def __init__(self, problem: "FitProblem", max_nfev: int):
        self.problem = problem
        self.max_nfev = max_nfev

    def __call__(self, theta):
        t1, before = time.perf_counter(), self.problem.evaluations
        res = _local(self.problem, theta, self.max_nfev)
        return res, time.perf_counter() - t1, self.problem.evaluations - before


def _covariance(problem: "FitProblem", p, r, J):
    """Gauss-Newton covariance of the physical parameters from the Jacobian in ``theta``.

    Computed through the SVD of the column-scaled Jacobian (no normal
    equations, whose condition number is the square); directions with a
    singular value below 1e-12 of the largest get an infinite variance.
    """
    n = len(problem.free)
    if n == 0:
        return np.zeros((0, 0)), np.zeros(0), np.zeros((0, 0))
    chain = np.array([_dvalue_dtheta(name, p[MODEL_PARAMETERS.index(name)]) for name in problem.free])
    dof = max(1, len(r) - n)
    s2 = float(r @ r) / dof
    scale = np.linalg.norm(J, axis=0)
    scale[scale == 0] = 1.0
    _, sv, vt = np.linalg.svd(J / scale, full_matrices=False)
    inv = np.where(sv > 1e-12 * sv.max(), 1.0 / np.maximum(sv, 1e-300) ** 2, np.inf)
    with np.errstate(invalid="ignore"):
        cov_theta = (vt.T * inv) @ vt / np.outer(scale, scale) * s2
    cov_theta = np.where(np.isnan(cov_theta), np.inf, cov_theta)
    cov = cov_theta * np.outer(chain, chain)
    se = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    return cov, se, corr
