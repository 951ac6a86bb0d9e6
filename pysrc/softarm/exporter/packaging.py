"""Deterministic FMU archives: the same files give byte-identical zips.

Entries are sorted by name, every timestamp is 1980-01-01 00:00:00 (the zip
epoch), permissions are fixed (0644), the creator system is fixed and the
compression is deflate at a fixed level.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

__all__ = ["read_fmu", "write_fmu"]

_EPOCH = (1980, 1, 1, 0, 0, 0)


def write_fmu(files: dict[str, bytes], path: Path) -> Path:
    """Write ``{archive name: content}`` as a deterministic zip at ``path``."""
    path = Path(path)
    for name in files:
        if name.startswith("/") or ".." in name.split("/") or "\\" in name:
            raise ValueError(f"bad archive entry name {name!r}")
    with zipfile.ZipFile(path, "w") as archive:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.create_system = 3  # Unix, so that external_attr holds the permissions
            info.external_attr = 0o100644 << 16
            archive.writestr(info, files[name], compresslevel=9)
    return path


def read_fmu(path: Path) -> dict[str, bytes]:
    """All entries of an FMU (or any zip) as ``{name: content}``."""
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}
