"""Where the project's files are: the Modelica library and the committed FMUs.

The package is installed editable from the repository (``pip install -e .``),
so the repository root is two levels above this file. ``SOFTARM_FMU_DIR``
overrides the FMU folder (for example to test freshly built FMUs).
"""

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
MODELICA_DIR = REPO_ROOT / "modelica"
LIBRARY_DIR = MODELICA_DIR / "SoftArm"
RUNTIME_DIR = Path(__file__).resolve().parent / "runtime"


def fmu_dir() -> Path:
    """Folder holding the committed FMUs (``fmus/`` unless ``SOFTARM_FMU_DIR`` is set)."""
    return Path(os.environ.get("SOFTARM_FMU_DIR", REPO_ROOT / "fmus"))


def plant_fmu(fmi_version: int = 2) -> Path:
    """Path of the committed plant FMU for FMI 2.0 (``2``) or FMI 3.0 (``3``)."""
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    return fmu_dir() / f"fmi{fmi_version}" / "SoftArm_Plant.fmu"
