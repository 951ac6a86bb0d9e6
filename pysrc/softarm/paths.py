"""Where the package's files are: the committed FMUs, the Modelica library, the C runtime, the firmware.

All three are package data, found through :mod:`importlib.resources`, so an
installed wheel finds them as a checkout does. In a checkout,
``softarm/data/fmus``, ``softarm/data/modelica`` and ``softarm/data/firmware``
are links to the top-level folders of those names (the wheel holds copies).
``SOFTARM_FMU_DIR`` overrides the FMU folder (for example to run freshly
built FMUs).

:func:`checkout_root` is the repository root when the package runs from a
source checkout (editable install), else None: only the FMU rebuild writes
there.
"""

import os
from importlib import resources
from pathlib import Path
from typing import Optional

__all__ = ["DATA_DIR", "FIRMWARE_DIR", "LIBRARY_DIR", "MODELICA_DIR", "RUNTIME_DIR", "checkout_root", "fmu_dir", "plant_fmu"]

_PACKAGE = Path(str(resources.files("softarm")))
DATA_DIR = _PACKAGE / "data"
MODELICA_DIR = DATA_DIR / "modelica"
LIBRARY_DIR = MODELICA_DIR / "SoftArm"
FIRMWARE_DIR = DATA_DIR / "firmware"
"""The reference pressure-controller firmware's sources (the emulator can run its C core)."""
RUNTIME_DIR = _PACKAGE / "runtime"


def checkout_root() -> Optional[Path]:
    """The source checkout this package runs from, or None for an installed copy."""
    root = _PACKAGE.resolve().parents[1]
    if (root / "pyproject.toml").is_file() and (root / "fmus").is_dir() and (root / "modelica").is_dir():
        return root
    return None


def fmu_dir() -> Path:
    """Folder holding the committed FMUs (``fmus/`` unless ``SOFTARM_FMU_DIR`` is set)."""
    override = os.environ.get("SOFTARM_FMU_DIR")
    return Path(override) if override else DATA_DIR / "fmus"


def plant_fmu(fmi_version: int = 2) -> Path:
    """Path of the committed plant FMU for FMI 2.0 (``2``) or FMI 3.0 (``3``).

    Raises
    ------
    ValueError
        For a version other than 2 or 3.
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    return fmu_dir() / f"fmi{fmi_version}" / "SoftArm_Plant.fmu"
