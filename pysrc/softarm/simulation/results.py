"""A run's result folder: metadata (what ran, with what, how it ended) and its files.

:func:`run_metadata` describes a run; :func:`write_results` writes
``timeseries.csv``, ``metadata.json`` and the plots through
:mod:`softarm.simulation.files` and :mod:`softarm.simulation.plots`.
"""

import functools
import platform
import sys
from pathlib import Path
from typing import Dict, Optional

import numpy as np

from softarm.simulation.files import PathLike, sha256_of, write_csv, write_json

__all__ = ["describe", "git_commit", "run_metadata", "software_versions", "write_results"]


def software_versions() -> Dict[str, str]:
    """Versions of the package, Python and the libraries a run depends on."""
    import fmpy

    import softarm

    versions = {"softarm": softarm.__version__, "python": platform.python_version(),
                "numpy": np.__version__, "fmpy": fmpy.__version__, "platform": sys.platform}
    commit = git_commit()
    if commit is not None:
        versions["git_commit"] = commit
    return versions


@functools.lru_cache(maxsize=1)
def git_commit() -> Optional[str]:
    """The checkout's commit (``"<sha>"``, ``"<sha>-dirty"`` with local changes), or None outside one.

    Asked once per process (the code a process runs is the code it imported):
    two ``git`` processes per run were most of a sweep's per-run overhead.
    """
    import subprocess

    from softarm.paths import checkout_root

    root = checkout_root()
    if root is None or not (root / ".git").exists():
        return None
    try:
        sha = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{sha}-dirty" if dirty else sha


def run_metadata(result, *, plant=None, controller=None, reference=None, duration=None,
                 extra: Optional[dict] = None) -> dict:
    """JSON-ready description of a run: what ran, with what, and how it ended.

    Parameters
    ----------
    result : RunResult
    plant : object, optional
        If it has ``describe()`` (the FMU plant does), its output is stored;
        an ``fmu_path`` attribute adds the FMU's SHA-256.
    controller, reference : object, optional
        Class name and public attributes (gains, dt, amplitude...) are stored;
        ``describe()`` is used if present.
    duration : float, optional
        Planned duration [s].
    extra : dict, optional
        Anything else (the command line, a scenario name...).
    """
    fault = result.fault
    meta = {
        "versions": software_versions(),
        "stop_reason": result.stop_reason,
        "message": result.message,
        "fault": (fault.as_dict() if hasattr(fault, "as_dict") else
                  (f"{type(fault).__name__}: {fault}" if fault is not None else None)),
        "fault_time": result.fault_time,
        "stop_error": result.stop_error,
        "wall_time_s": result.wall_time_s,
        "steps": result.steps,
        "planned_duration_s": duration,
        "metrics": result.metrics.as_dict(),
        "columns": list(result.data.dtype.names),
        **result.info,
    }
    if plant is not None:
        meta["plant"] = describe(plant)
        meta["dt_plant_s"] = getattr(plant, "step_size", None)
        fmu_path = getattr(plant, "fmu_path", None)
        if fmu_path is not None and Path(fmu_path).is_file():
            meta["plant"]["fmu_sha256"] = sha256_of(fmu_path)
    if controller is not None:
        meta["controller"] = describe(controller)
        meta["dt_controller_s"] = getattr(controller, "dt", None)
    if reference is not None:
        meta["reference"] = describe(reference)
    if extra:
        meta.update(extra)
    return meta


def describe(obj) -> dict:
    """Class name plus ``describe()`` or the public scalar attributes of ``obj``."""
    info = {"class": f"{type(obj).__module__}.{type(obj).__qualname__}"}
    if hasattr(obj, "describe") and callable(obj.describe):
        info.update(obj.describe())
        return info
    for name, value in sorted(vars(obj).items()) if hasattr(obj, "__dict__") else []:
        if name.startswith("_"):
            continue
        if isinstance(value, (bool, int, float, str)) or value is None:
            info[name] = value
        elif isinstance(value, (tuple, list)) and all(isinstance(v, (int, float)) for v in value):
            info[name] = list(value)
        elif isinstance(value, np.ndarray) and value.size <= 64:
            info[name] = value.tolist()
        elif hasattr(value, "__dataclass_fields__"):
            import dataclasses
            info[name] = dataclasses.asdict(value)
    return info


def write_results(out_dir: PathLike, result, metadata: dict, plots: bool = True,
                  plant_parameters: Optional[dict] = None, title: str = "") -> Dict[str, Path]:
    """Write ``timeseries.csv``, ``metadata.json`` and (optionally) the plots.

    Parameters
    ----------
    out_dir : path-like
        Created if missing.
    result : RunResult
    metadata : dict
        From :func:`run_metadata`; the names of the files written are added.
    plots : bool
        Also write the PNG and PDF plots (:func:`softarm.simulation.plots.plot_run`).
    plant_parameters : dict, optional
        Plant parameters (FMU names) for the hysteresis-loop plot.
    title : str
        Plot title.

    Returns
    -------
    dict
        ``{"csv": path, "json": path, "png": path, "pdf": path}`` (plots only if written).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = {"csv": write_csv(out / "timeseries.csv", result.data)}
    if plots and len(result.data) > 1:
        from softarm.simulation.plots import plot_run

        written.update(plot_run(result.data, out / "plots", parameters=plant_parameters, title=title))
    metadata = dict(metadata)
    metadata["files"] = {k: str(Path(v).relative_to(out)) for k, v in written.items()} | {"json": "metadata.json"}
    written["json"] = write_json(out / "metadata.json", metadata)
    return written
