"""Compile an FMU's sources into its binaries (gcc for linux64, MinGW for win64).

The compilers run inside a temporary copy of ``sources/`` with relative file
names, no debug information, ``-ffile-prefix-map`` and (MinGW) no PE
timestamp, so the same sources and compilers give byte-identical binaries.
The command lines come from :func:`softarm.runtime.build_command`, the same
that the runtime's own tests use.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

from .. import runtime
from .errors import ExportError

__all__ = ["compile_binary", "compiler_version", "FMI3_PLATFORM", "platform_folder", "PLATFORMS"]

PLATFORMS = ("linux64", "win64")
"""Platforms every FMU is built for (FMI 2 names)."""

FMI3_PLATFORM = {"linux64": "x86_64-linux", "win64": "x86_64-windows"}

_DETERMINISM_FLAGS = {"linux64": [], "win64": ["-Wl,--no-insert-timestamp"]}


def platform_folder(platform: str, fmi_version: int) -> str:
    """Folder name under ``binaries/`` for a platform and FMI version."""
    return FMI3_PLATFORM[platform] if fmi_version == 3 else platform


def compiler_version(platform: str) -> str:
    """First line of ``<compiler> --version``, or ExportError if missing."""
    command = runtime.compiler(platform)
    if shutil.which(command) is None:
        raise ExportError("<build>", f"C compiler {command!r} for {platform} not found "
                          "(install gcc, and gcc-mingw-w64-x86-64 for win64)")
    result = subprocess.run([command, "--version"], capture_output=True, text=True, check=True)
    return result.stdout.splitlines()[0].strip()


def compile_binary(sources: dict[str, bytes], c_files: list[str], platform: str,
                   model_identifier: str, model_name: str = "<build>") -> bytes:
    """Compile the shared library of one platform.

    Parameters
    ----------
    sources : dict
        ``{file name: content}`` of every source and header (the FMU's
        ``sources/`` folder).
    c_files : list of str
        The C files to compile, in order.
    platform : str
        ``"linux64"`` or ``"win64"``.
    model_identifier : str
        Name of the library without suffix.

    Returns
    -------
    bytes
        The ``.so`` or ``.dll``.
    """
    compiler_version(platform)
    output = model_identifier + runtime.binary_suffix(platform)
    with tempfile.TemporaryDirectory(prefix="softarm-build-") as folder:
        for name, content in sources.items():
            (Path(folder) / name).write_bytes(content)
        flags = [f"-ffile-prefix-map={folder}=.", *_DETERMINISM_FLAGS[platform]]
        command = runtime.build_command(platform, c_files, ["."], output, extra_flags=flags)
        result = subprocess.run(command, cwd=folder, capture_output=True, text=True)
        if result.returncode != 0:
            raise ExportError(model_name, f"compiling for {platform} failed:\n"
                              f"{' '.join(command)}\n{result.stderr.strip()}")
        return (Path(folder) / output).read_bytes()
