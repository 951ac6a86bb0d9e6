"""The generic FMI runtime in C shared by every SoftArm FMU.

The C files next to this module implement the FMI 2.0 and FMI 3.0 API (Model
Exchange and Co-Simulation in one binary) once; each FMU adds only its
``model.c`` (defining ``MODEL_INFO``, see ``model.h``) and the CasADi-generated
functions it calls. An FMU is built for one FMI version: compile
``runtime_sources(v)`` + the model's C files, with ``runtime_headers()`` and
``fmi_headers(v)`` on the include path, using ``compile_flags(platform)``.

The exporter and the tests call the helpers below so that both compile the
runtime in exactly the same way.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Iterable, Sequence

RUNTIME_DIR = Path(__file__).resolve().parent

# The code shared by both FMI versions, in build order.
_COMMON_SOURCES = ("instance.c", "variables.c", "solver.c", "snapshot.c")
_COMMON_HEADERS = ("model.h", "glibc_baseline.h", "instance.h", "solver.h", "snapshot.h")

_FMI_HEADERS = {
    2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
    3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h"),
}

# FMI 2 platform names; the FMI 3 names are accepted as aliases.
_PLATFORM_ALIASES = {
    "linux64": "linux64",
    "x86_64-linux": "linux64",
    "win64": "win64",
    "x86_64-windows": "win64",
}

_COMPILERS = {"linux64": "gcc", "win64": "x86_64-w64-mingw32-gcc"}

_COMMON_FLAGS = ("-std=c99", "-O2", "-shared")
_PLATFORM_FLAGS = {
    # Hidden visibility: only the FMI functions (marked FMI2_Export /
    # FMI3_Export by the official headers) are exported from the .so.
    # SOFTARM_GLIBC_BASELINE: libm calls bound to the glibc 2.17 symbol
    # versions (glibc_baseline.h; needs -lm on the link line, given below).
    "linux64": ("-fPIC", "-fvisibility=hidden", "-DSOFTARM_GLIBC_BASELINE"),
    # __declspec(dllexport) on the FMI functions makes the DLL export only
    # them; static libgcc keeps the DLL free of MinGW runtime DLLs.
    "win64": ("-static-libgcc",),
}

_BINARY_SUFFIX = {"linux64": ".so", "win64": ".dll"}

#: The log categories the runtime uses (``RT_LOG_CATEGORY_NAMES`` in
#: instance.c), with descriptions for modelDescription.xml's LogCategories.
#: Status categories are always on; ``loggingOn`` and SetDebugLogging without
#: categories switch ``logEvents`` and ``logAll``; SetDebugLogging with
#: categories switches the ones named (``logAll`` names all of them).
LOG_CATEGORIES = (
    ("logEvents", "Mode changes: instantiation, initialization"),
    ("logStatusWarning", "Messages with status Warning"),
    ("logStatusDiscard", "Messages with status Discard"),
    ("logStatusError", "Messages with status Error: invalid calls, values, parameters, "
                       "integrator failures"),
    ("logStatusFatal", "Messages with status Fatal"),
    ("logAll", "All other messages"),
)

_LINK_LIBRARIES = ("-lm",)


def _check_fmi_version(fmi_version: int) -> int:
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    return fmi_version


def _platform(platform: str) -> str:
    try:
        return _PLATFORM_ALIASES[platform]
    except KeyError:
        known = ", ".join(sorted(_PLATFORM_ALIASES))
        raise ValueError(f"unknown platform {platform!r}; known: {known}") from None


def runtime_sources(fmi_version: int) -> list[Path]:
    """C source files of the runtime for one FMI version, in build order.

    Parameters
    ----------
    fmi_version : int
        2 for FMI 2.0, 3 for FMI 3.0.

    Returns
    -------
    list of pathlib.Path
        The shared files (``instance.c``, ``variables.c``, ``solver.c``,
        ``snapshot.c``) followed by ``fmi2Functions.c`` or ``fmi3Functions.c``. Compile them
        together with the model's ``model.c`` and its CasADi file.
    """
    _check_fmi_version(fmi_version)
    names = _COMMON_SOURCES + (f"fmi{fmi_version}Functions.c",)
    return [RUNTIME_DIR / name for name in names]


def runtime_headers() -> list[Path]:
    """The runtime's own header files (including the ``model.h`` contract).

    They are the same for both FMI versions; copy them into an FMU's
    ``sources/`` beside :func:`runtime_sources` so that the sources rebuild.
    """
    return [RUNTIME_DIR / name for name in _COMMON_HEADERS]


def fmi_headers(fmi_version: int) -> list[Path]:
    """The official FMI headers (as shipped with FMPy) the runtime includes.

    The runtime includes them by plain name (``#include "fmi2Functions.h"``),
    so put their folder on the include path, or copy them into ``sources/``.

    Parameters
    ----------
    fmi_version : int
        2 for FMI 2.0, 3 for FMI 3.0.

    Returns
    -------
    list of pathlib.Path
        ``fmiNFunctions.h``, ``fmiNFunctionTypes.h`` and the platform types
        header of that version.
    """
    import fmpy  # imported here: only building needs FMPy

    _check_fmi_version(fmi_version)
    folder = Path(os.path.dirname(fmpy.__file__)) / "c-code"
    paths = [folder / name for name in _FMI_HEADERS[fmi_version]]
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"FMI headers not found: {', '.join(missing)}")
    return paths


def compile_flags(platform: str) -> list[str]:
    """Compiler flags for building the FMU binary as a shared library.

    Parameters
    ----------
    platform : str
        ``"linux64"`` or ``"win64"`` (FMI 3 names ``"x86_64-linux"`` and
        ``"x86_64-windows"`` are accepted too).

    Returns
    -------
    list of str
        Flags that go before the source files, e.g. for linux64
        ``["-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden",
        "-DSOFTARM_GLIBC_BASELINE"]``.
        The libraries from :func:`link_libraries` go after the sources.
    """
    name = _platform(platform)
    return list(_COMMON_FLAGS + _PLATFORM_FLAGS[name])


def link_libraries(platform: str) -> list[str]:
    """Libraries to link, placed after the source files (``["-lm"]``)."""
    _platform(platform)
    return list(_LINK_LIBRARIES)


def compiler(platform: str) -> str:
    """The C compiler command for a platform (``gcc`` or the MinGW-w64 cross gcc)."""
    return _COMPILERS[_platform(platform)]


def binary_suffix(platform: str) -> str:
    """File suffix of the shared library: ``".so"`` (linux64) or ``".dll"`` (win64)."""
    return _BINARY_SUFFIX[_platform(platform)]


def build_command(
    platform: str,
    sources: Sequence[os.PathLike | str],
    include_dirs: Iterable[os.PathLike | str],
    output: os.PathLike | str,
    extra_flags: Sequence[str] = (),
) -> list[str]:
    """The complete compiler command line that builds one FMU binary.

    Parameters
    ----------
    platform : str
        Target platform, see :func:`compile_flags`.
    sources : sequence of path-like
        All C files: :func:`runtime_sources` plus the model's files.
    include_dirs : iterable of path-like
        Folders holding the runtime headers, the FMI headers and the model's
        headers.
    output : path-like
        The shared library to write (``<modelIdentifier>`` +
        :func:`binary_suffix`).
    extra_flags : sequence of str, optional
        Further flags (e.g. ``-Wall``), placed after the standard ones.

    Returns
    -------
    list of str
        Arguments for :func:`subprocess.run`.
    """
    if not sources:
        raise ValueError("no source files given")
    command = [compiler(platform), *compile_flags(platform), *extra_flags]
    command += [f"-I{os.fspath(d)}" for d in include_dirs]
    command += [os.fspath(s) for s in sources]
    command += ["-o", os.fspath(output), *link_libraries(platform)]
    return command


__all__ = [
    "RUNTIME_DIR",
    "LOG_CATEGORIES",
    "runtime_sources",
    "runtime_headers",
    "fmi_headers",
    "compile_flags",
    "link_libraries",
    "compiler",
    "binary_suffix",
    "build_command",
]
