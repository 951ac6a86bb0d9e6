"""Plots of a study: each metric against each varied input, heat maps, the worst runs.

- ``<metric>_vs_<input>.png``: the metric's mean over the runs sharing a
  value of the input, with error bars of one standard deviation (over
  repeats and the other inputs), for a grid input; a scatter for a drawn
  input. Grouped by a second grid input (one line per value) when there is one;
- ``<metric>_map.png``: a heat map of the mean for a study of two grid inputs;
- ``worst_runs.png``: the time series of the three completed runs with the
  largest RMSE, re-run in this process (runs are deterministic given their row).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import List

import numpy as np

__all__ = ["plot_study"]

PLOTTED = ("rmse", "max_abs_error", "ss_error")


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", name)


def _mean_std(rows, metric):
    v = np.array([r[metric] for r in rows if r["status"] == "completed"], dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else 0.0


def _x(values):
    try:
        return [float(v) for v in values], False
    except (TypeError, ValueError):
        return list(range(len(values))), True


def plot_study(table, folder, worst: int = 3) -> List[Path]:
    """Write the plots of a :class:`~softarm.experiments.results_table.StudyTable`; return the files."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    study, rows = table.study, table.rows
    grids = [a for a in study.axes if a.values is not None]
    files = []
    for axis in study.axes:
        others = [g for g in grids if g.name != axis.name]
        for metric in PLOTTED:
            fig, ax = plt.subplots(figsize=(6, 4))
            if axis.values is None:
                done = [r for r in rows if r["status"] == "completed"]
                ax.plot([r[axis.name] for r in done], [r[metric] for r in done], ".", alpha=0.6)
                bad = [r for r in rows if r["status"] != "completed"]
                if bad:
                    ax.plot([r[axis.name] for r in bad], [0.0] * len(bad), "rx", label="failed")
                    ax.legend()
            else:
                x, categorical = _x(axis.values)
                series = [(None, rows)] if not others else [
                    (f"{others[0].name} = {v:g}" if isinstance(v, float) else f"{others[0].name} = {v}",
                     [r for r in rows if r[others[0].name] == v]) for v in others[0].values]
                for label, subset in series:
                    stats = [_mean_std([r for r in subset if r[axis.name] == v], metric) for v in axis.values]
                    ax.errorbar(x, [s[0] for s in stats], yerr=[s[1] for s in stats], marker="o",
                                capsize=3, label=label)
                if categorical:
                    ax.set_xticks(x, [str(v) for v in axis.values])
                if others:
                    ax.legend(fontsize="small")
            ax.set_xlabel(axis.name)
            ax.set_ylabel(f"{metric} [rad{' s' if metric == 'iae' else ''}]")
            ax.set_title(f"{study.name or study.source}: {metric}", fontsize="medium")
            ax.grid(True, alpha=0.3)
            fig.tight_layout()
            path = folder / f"{metric}_vs_{_safe(axis.name)}.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            files.append(path)
    if len(grids) == 2:
        a, b = grids
        for metric in PLOTTED:
            grid = np.array([[_mean_std([r for r in rows if r[a.name] == va and r[b.name] == vb], metric)[0]
                              for va in a.values] for vb in b.values])
            fig, ax = plt.subplots(figsize=(6, 4.5))
            image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(a.values)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in a.values])
            ax.set_yticks(range(len(b.values)), [f"{v:.3g}" if isinstance(v, float) else str(v) for v in b.values])
            ax.set_xlabel(a.name)
            ax.set_ylabel(b.name)
            fig.colorbar(image, label=f"mean {metric} [rad] (blank: no completed run)")
            ax.set_title(f"{study.name or study.source}: {metric}", fontsize="medium")
            fig.tight_layout()
            path = folder / f"{metric}_map.png"
            fig.savefig(path, dpi=110)
            plt.close(fig)
            files.append(path)
    files.extend(_plot_worst(table, folder, worst, plt))
    return files


def _plot_worst(table, folder, count, plt) -> List[Path]:
    from softarm.experiments.study_rerun import rerun

    done = [r for r in table.rows if r["status"] == "completed" and math.isfinite(r["rmse"])]
    done.sort(key=lambda r: -r["rmse"])
    picked = done[:count]
    if not picked:
        return []
    fig, axes = plt.subplots(len(picked), 1, figsize=(7, 2.4 * len(picked)), squeeze=False)
    for ax, row in zip(axes[:, 0], picked):
        result, _, _ = rerun(table.study, row["run"], out_dir=None, plots=False)
        data = result.data
        q = data["q_true"] if "q_true" in data.dtype.names else data["q"]
        ax.plot(data["t"], data["q_ref"], "k--", lw=1, label="q_ref")
        ax.plot(data["t"], q, lw=1, label="q")
        ax.plot(data["t"], data["q_ref"] - q, lw=1, label="error")
        inputs = ", ".join(f"{n} = {row[n]:.4g}" if isinstance(row[n], float) else f"{n} = {row[n]}"
                           for n in table.study.input_names)
        ax.set_title(f"run {row['run']} ({inputs}): RMSE {row['rmse']:.3g} rad", fontsize="small")
        ax.set_ylabel("rad")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize="small", loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    fig.tight_layout()
    path = folder / "worst_runs.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]
