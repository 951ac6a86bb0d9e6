"""What an identification reports: figures, warnings, the JSON object, the plots."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Dict, List

import numpy as np

__all__ = ["RELATIVE_SE_LIMIT", "CORRELATION_LIMIT", "effective_stiffness", "warnings_of", "write_plots"]

RELATIVE_SE_LIMIT = 0.5
"""A parameter whose standard error exceeds this fraction of its value is reported as not determined."""
CORRELATION_LIMIT = 0.98
"""Pairs of estimates correlated beyond this are reported."""


def warnings_of(result) -> List[str]:
    """Warnings on what the data do not determine (relative error, bounds, correlations)."""
    found = []
    undetermined = [n for n in result.free
                    if not math.isfinite(result.stderr[n])
                    or result.stderr[n] > RELATIVE_SE_LIMIT * abs(result.values[n])]
    if undetermined:
        found.append("not determined by the data (standard error above "
                     f"{RELATIVE_SE_LIMIT:.0%} of the value): {', '.join(undetermined)}; fix them "
                     "(--fix NAME=VALUE) or excite more")
    if result.at_bound:
        found.append(f"ended on a search bound (the standard error there is not meaningful): "
                     f"{', '.join(result.at_bound)}")
    pairs = []
    for i, a in enumerate(result.free):
        for j in range(i + 1, len(result.free)):
            rho = result.correlation[i, j]
            if math.isfinite(rho) and abs(rho) > CORRELATION_LIMIT:
                pairs.append(f"{a}/{result.free[j]} ({rho:+.3f})")
    if pairs:
        found.append(f"strongly correlated estimates (|r| > {CORRELATION_LIMIT}): {', '.join(pairs)}")
    if not result.converged:
        found.append(f"the local refinement stopped before converging: {result.message}")
    return found


def effective_stiffness(result) -> Dict[str, dict]:
    """Small-signal stiffness ``k_i (alpha + (1-alpha) A)`` with standard errors (delta method).

    While ``|z|`` stays well below the Bouc-Wen bound, ``z`` is close to ``A q``
    and the data determine this total stiffness much better than its split
    into elastic and hysteretic parts (docs/identification.md section 3).
    """
    v = result.values
    c = v["alpha"] + (1 - v["alpha"]) * v["A"]
    index = {n: i for i, n in enumerate(result.free)}
    out = {}
    for i in range(1, 7):
        name = f"k{i}"
        grad = np.zeros(len(result.free))
        partials = {name: c, "alpha": v[name] * (1 - v["A"]), "A": v[name] * (1 - v["alpha"])}
        for p, g in partials.items():
            if p in index:
                grad[index[p]] = g
        with np.errstate(invalid="ignore"):
            var = float(grad @ result.covariance @ grad) if len(grad) else 0.0
        out[f"{name}_eff"] = {"value": v[name] * c, "stderr": math.sqrt(var) if var >= 0 else math.nan}
    return out


def write_plots(folder, runs: List[dict], result, params) -> Dict[str, Path]:
    """Measured vs simulated angle and residual per log, hysteresis loop, parameters with intervals.

    ``runs``: dicts with ``role``, ``name``, ``meas_t``, ``meas_q``, ``sim_q`` (at the
    measurements), ``t``, ``q`` and ``z`` (simulated on the grid).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    files = {}
    fig, axes = plt.subplots(2 * len(runs), 1, figsize=(9, 3.2 * len(runs)), squeeze=False, sharex=False)
    for k, run in enumerate(runs):
        ax, axr = axes[2 * k, 0], axes[2 * k + 1, 0]
        ax.plot(run["meas_t"], run["meas_q"], ".", ms=2, label="measured")
        ax.plot(run["meas_t"], run["sim_q"], "-", lw=1, label="simulated (identified)")
        ax.set_ylabel("q [rad]")
        ax.set_title(f"{run['role']}: {run['name']}")
        ax.legend(loc="upper right", fontsize=8)
        res = run["sim_q"] - run["meas_q"]
        axr.plot(run["meas_t"], res, lw=0.7)
        axr.set_ylabel("residual [rad]")
        axr.set_xlabel("t [s]")
        axr.set_title(f"RMSE {np.sqrt(np.mean(res ** 2)):.4g} rad", fontsize=9)
    fig.tight_layout()
    files["angle"] = folder / "angle.png"
    fig.savefig(files["angle"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for run in runs:
        q, z = run["q"], run["z"]
        K = params.stiffness(q)
        ax.plot(q, params.alpha * K * q + (1 - params.alpha) * K * z, lw=0.8, label=f"{run['role']}")
    ax.set_xlabel("q [rad]")
    ax.set_ylabel("alpha K q + (1-alpha) K z [N m]")
    ax.set_title("elastic + hysteretic moment (identified model)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    files["hysteresis"] = folder / "hysteresis.png"
    fig.savefig(files["hysteresis"], dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 0.45 * max(3, len(result.free)) + 1))
    names = result.free
    rel = [result.stderr[n] / abs(result.values[n]) if result.values[n] else math.inf for n in names]
    y = np.arange(len(names))
    ax.errorbar(np.ones(len(names)), y, xerr=[1.96 * min(r, 10) for r in rel], fmt="o", capsize=3)
    ax.set_yticks(y)
    ax.set_yticklabels([f"{n} = {result.values[n]:.4g}" for n in names])
    ax.axvline(1.0, color="grey", lw=0.5)
    ax.set_xlabel("estimate with 95 % interval, relative to the estimate")
    fig.tight_layout()
    files["parameters"] = folder / "parameters.png"
    fig.savefig(files["parameters"], dpi=110)
    plt.close(fig)
    return files
