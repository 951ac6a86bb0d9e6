"""Result files of a run: CSV time series, JSON metadata, plots.

Every file is written atomically: into a temporary file next to the target,
flushed and ``fsync``-ed, then moved over it with :func:`os.replace`, so a
reader (or a crash) never sees a half-written file.

The CSV has one header line, ``time`` first (FMI cross-check style), and is
readable with ``fmpy.util.read_csv``; floats are written with ``repr`` (exact
round trip), NaN as ``nan``.
"""

import hashlib
import json
import math
import os
import platform
import sys
import tempfile
from pathlib import Path
from typing import Callable, Dict, Optional, Union

import numpy as np

from softarm.simulation.recorder import csv_header, format_row

PathLike = Union[str, os.PathLike]


def atomic_write(path: PathLike, write: Callable, mode: str = "w") -> Path:
    """Call ``write(file)`` on a temporary file, then move it to ``path``.

    Parameters
    ----------
    path : path-like
        Final file; its folder must exist.
    write : callable
        Receives the open temporary file.
    mode : str
        ``"w"`` (text, UTF-8) or ``"wb"``.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8", "newline": ""})) as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_csv(path: PathLike, data: np.ndarray) -> Path:
    """Write a structured array as CSV (header first, ``time`` first column)."""
    names = data.dtype.names
    if not names or names[0] != "t":
        raise ValueError(f"the first field must be 't', got {names}")
    plain = data.view(np.float64).reshape(len(data), len(names)) if len(data) else np.zeros((0, len(names)))

    def write(f):
        f.write(csv_header(names))
        for row in plain.tolist():
            f.write(format_row(row))

    return atomic_write(path, write)


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, BaseException):
        return f"{type(value).__name__}: {value}"
    return repr(value)


def finite_or_none(value):
    """JSON has no NaN: replace non-finite floats by None, recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value


def write_json(path: PathLike, payload: dict) -> Path:
    """Write ``payload`` as indented JSON (NaN and infinities become ``null``)."""
    text = json.dumps(finite_or_none(payload), indent=2, sort_keys=False, default=_json_default)
    return atomic_write(path, lambda f: f.write(text + "\n"))


def sha256_of(path: PathLike) -> str:
    """Hex SHA-256 of a file."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def software_versions() -> Dict[str, str]:
    """Versions of the package, Python and the libraries a run depends on."""
    import fmpy

    import softarm

    return {"softarm": softarm.__version__, "python": platform.python_version(),
            "numpy": np.__version__, "fmpy": fmpy.__version__, "platform": sys.platform}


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
