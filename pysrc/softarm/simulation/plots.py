"""Plots of one run, or of several runs side by side (matplotlib, no display).

Figures are made with :class:`matplotlib.figure.Figure` directly (no
``pyplot``, no GUI backend), so plotting works headless, and saved as PNG and
PDF atomically.
"""

from pathlib import Path
from typing import Dict, Mapping, Optional, Sequence

import numpy as np
from matplotlib.figure import Figure

from softarm.simulation.files import atomic_write

__all__ = ["elastic_moment", "plot_comparison", "plot_run", "save_figure"]


def elastic_moment(q, z, parameters: Mapping) -> np.ndarray:
    """``alpha*K(q)*q + (1-alpha)*K(q)*z`` [N m] (docs/model.md section 1) from FMU parameter names.

    ``parameters`` needs ``alpha``, ``k[1]``..``k[6]`` (or ``k`` as a
    6-sequence) and optionally ``symmetricStiffness`` (default true).
    """
    q = np.asarray(q, dtype=float)
    z = np.asarray(z, dtype=float)
    if "k" in parameters:
        k = [float(c) for c in parameters["k"]]
    else:
        k = [float(parameters[f"k[{i}]"]) for i in range(1, 7)]
    s = np.abs(q) if bool(parameters.get("symmetricStiffness", True)) else q
    stiffness = np.polynomial.polynomial.polyval(s, k)
    alpha = float(parameters["alpha"])
    return alpha * stiffness * q + (1.0 - alpha) * stiffness * z


def save_figure(fig: Figure, stem: Path) -> Dict[str, Path]:
    """Save ``fig`` as ``stem.png`` (150 dpi) and ``stem.pdf``, atomically."""
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = {}
    for fmt in ("png", "pdf"):
        path = stem.with_suffix("." + fmt)
        atomic_write(path, lambda f, fmt=fmt: fig.savefig(f, format=fmt, dpi=150), mode="wb")
        written[fmt] = path
    return written


def plot_run(data: np.ndarray, out_dir, parameters: Optional[Mapping] = None,
             title: str = "", stem: str = "run") -> Dict[str, Path]:
    """Five panels of one run: tracking, error, zhat vs z, moment u, hysteresis loop.

    Parameters
    ----------
    data : numpy.ndarray
        A run's structured array (``RunResult.data``).
    out_dir : path-like
        Folder for ``<stem>.png`` and ``<stem>.pdf``.
    parameters : mapping, optional
        Plant parameters for the elastic moment of the hysteresis panel; without
        them the panel shows ``z`` against ``q`` instead.
    title : str
        Figure title.

    Returns
    -------
    dict
        ``{"png": path, "pdf": path}``.
    """
    t = data["t"]
    fig = Figure(figsize=(11, 8.5), layout="constrained")
    axes = fig.subplots(3, 2)
    ax = axes[0, 0]
    ax.plot(t, data["q_ref"], "k--", lw=1, label="reference $q_r$")
    ax.plot(t, data["q"], lw=1.2, label="$q$")
    ax.set(ylabel="angle [rad]", title="tracking")
    ax.legend(loc="best", fontsize=8)
    ax = axes[0, 1]
    ax.plot(t, data["error"], lw=1)
    ax.set(ylabel="$q_r - q$ [rad]", title="tracking error")
    # On the rig z is not measured (NaN): the panels fall back to the
    # observer's estimate, or to the applied moment when there is none.
    has_z, has_zhat = np.any(np.isfinite(data["z"])), np.any(np.isfinite(data["zhat"]))
    ax = axes[1, 0]
    if has_z:
        ax.plot(t, data["z"], lw=1.2, label="true $z$")
    if has_zhat:
        ax.plot(t, data["zhat"], "--", lw=1, label=r"estimate $\hat z$")
    if not (has_z or has_zhat):
        ax.text(0.5, 0.5, "z not measured and not estimated", ha="center", va="center",
                transform=ax.transAxes)
    ax.set(ylabel="$z$ [rad]", title="Bouc-Wen state and its estimate")
    if has_z or has_zhat:
        ax.legend(loc="best", fontsize=8)
    ax = axes[1, 1]
    ax.plot(t, data["u"], lw=1)
    ax.set(ylabel="$u$ [N m]", title="control moment")
    ax = axes[2, 0]
    z_col, which = ("z", "") if has_z else ("zhat", r"\hat ")
    if parameters is not None and (has_z or has_zhat):
        ax.plot(data["q"], elastic_moment(data["q"], data[z_col], parameters), lw=1)
        ax.set(xlabel="$q$ [rad]", ylabel=rf"$\alpha K q + (1-\alpha) K {which}z$ [N m]")
    elif has_z or has_zhat:
        ax.plot(data["q"], data[z_col], lw=1)
        ax.set(xlabel="$q$ [rad]", ylabel=f"${which}z$ [rad]")
    else:
        ax.plot(data["q"], data["u"], lw=1)
        ax.set(xlabel="$q$ [rad]", ylabel="applied moment $u$ [N m]")
    ax.set_title("hysteresis loop" if has_z else "hysteresis loop (estimated)" if has_zhat
                 else "moment against angle")
    ax = axes[2, 1]
    ax.semilogy(t, np.maximum(np.abs(data["error"]), 1e-12), lw=1, label="$|q_r - q|$")
    if np.any(np.isfinite(data["zhat"])) and np.any(np.isfinite(data["z"])):
        ax.semilogy(t, np.maximum(np.abs(data["z"] - data["zhat"]), 1e-12), lw=1,
                    label=r"$|z - \hat z|$")
    ax.set(xlabel="time [s]", title="errors (log scale)")
    ax.legend(loc="best", fontsize=8)
    for a in axes[:2].ravel():
        a.set_xlabel("time [s]")
        a.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return save_figure(fig, Path(out_dir) / stem)


def plot_comparison(runs: Mapping[str, np.ndarray], out_stem, title: str = "",
                    what: Sequence[str] = ("q", "error", "u")) -> Dict[str, Path]:
    """Several runs on shared axes: the reference once, then ``q``, error and ``u`` per run.

    Parameters
    ----------
    runs : mapping
        ``{label: RunResult.data}``.
    out_stem : path-like
        Target without suffix; ``.png`` and ``.pdf`` are written.
    """
    fig = Figure(figsize=(10, 2.6 * len(what) + 0.5), layout="constrained")
    axes = np.atleast_1d(fig.subplots(len(what), 1, sharex=True))
    labels = {"q": "angle [rad]", "error": "$q_r - q$ [rad]", "u": "$u$ [N m]",
              "z": "$z$ [rad]", "zhat": r"$\hat z$ [rad]"}
    first = next(iter(runs.values()))
    for ax, name in zip(axes, what):
        if name == "q":
            ax.plot(first["t"], first["q_ref"], "k--", lw=1, label="reference")
        for label, data in runs.items():
            ax.plot(data["t"], data[name], lw=1, label=label)
        ax.set_ylabel(labels.get(name, name))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    if title:
        fig.suptitle(title)
    return save_figure(fig, Path(out_stem))
