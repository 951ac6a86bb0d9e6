"""Result files, one writer each: atomic writes, the CSV time series, JSON.

Every file is written atomically: into a temporary file next to the target,
flushed and ``fsync``-ed, then moved over it with :func:`os.replace`, so a
reader (or a crash) never sees a half-written file. Files are left readable
by the group and others (0644), as ordinary result files are.

The CSV has one header line, ``time`` first (FMI cross-check style), and is
readable with ``fmpy.util.read_csv``; floats are written with ``repr`` (exact
round trip), NaN as ``nan``.
"""

import hashlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Callable, Union

import numpy as np

from softarm.simulation.recorder import csv_header, format_row

__all__ = ["atomic_write", "finite_or_none", "sha256_of", "write_csv", "write_json"]

PathLike = Union[str, os.PathLike]

_UMASK = os.umask(0o022)
os.umask(_UMASK)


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
        os.fchmod(fd, 0o666 & ~_UMASK)  # mkstemp makes it 0600; a result file is as readable as any other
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
