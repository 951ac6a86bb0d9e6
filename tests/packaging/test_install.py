"""The package outside the checkout: a built wheel, installed into a fresh virtual environment.

The wheel must carry everything the package needs at run time (the FMUs, the
Modelica library, the C runtime's sources) and find it through
``importlib.resources``, and its console commands must work from any folder.
"""

import json
import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

from support import REPO_ROOT

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    clean = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(REPO_ROOT)],
                           capture_output=True, text=True, timeout=600, env=clean)
    assert build.returncode == 0, build.stderr
    (path,) = out.glob("softarm-*.whl")
    return path


def test_the_wheel_carries_its_data(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("softarm/data/fmus/fmi2/SoftArm_Plant.fmu", "softarm/data/fmus/fmi3/SoftArm_Plant.fmu",
                   "softarm/data/fmus/fmi2/SoftArm_Plant_ref.csv", "softarm/data/modelica/SoftArm/package.mo",
                   "softarm/data/modelica/SoftArm/Plant.mo", "softarm/runtime/model.h",
                   "softarm/simulation/csv_writer.py", "softarm/data/firmware/core/softarm_protocol.c",
                   "softarm/data/firmware/native/sa_native.c"):
        assert needed in names, needed
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    for command in ("softarm-cosimulate", "softarm-compare", "softarm-paper", "softarm-hil", "softarm-emulator",
                    "softarm-build-fmus"):
        assert command in entry_points, command


def test_installed_wheel_cosimulates_from_another_folder(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    # Without PYTHONPATH: a checkout on it (its egg-info) would make pip think the package is installed.
    clean = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SOFTARM_FMU_DIR")}
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q",
                              str(wheel)], capture_output=True, text=True, timeout=300, env=clean)
    assert install.returncode == 0, install.stderr
    # The dependencies (numpy, FMPy, ...) come from this environment, the package itself only from the wheel.
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          capture_output=True, text=True, check=True).stdout.strip()
    Path(site, "_deps_of_the_test.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    work = tmp_path / "elsewhere"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SOFTARM_FMU_DIR")}
    env["MPLBACKEND"] = "Agg"
    where = subprocess.run([str(python), "-c", "import softarm, softarm.paths as p; "
                            "print(softarm.__file__); print(p.plant_fmu(2)); print(p.checkout_root())"],
                           cwd=work, env=env, capture_output=True, text=True, timeout=60)
    assert where.returncode == 0, where.stderr
    module, fmu, root = where.stdout.split()
    assert module.startswith(str(env_dir)) and fmu.startswith(str(env_dir)) and Path(fmu).is_file()
    assert root == "None"  # an installed copy, not a checkout
    run = subprocess.run([str(env_dir / "bin" / "softarm-cosimulate"), "--controller", "observer", "--reference",
                          "sine", "--duration", "2", "--out", "r", "--json", "--no-plots"],
                         cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    # Same closed loop as in the checkout (tests/experiments/test_scripts_cosimulate.py: 2 s of eq. 37
    # at 1 kHz measures RMSE 0.00087 rad including the start-up transient).
    assert summary["steps"] == 2000 and 0.0005 < summary["rmse"] < 0.0015
    assert (work / "r" / "timeseries.csv").is_file()
    rebuild = subprocess.run([str(env_dir / "bin" / "softarm-build-fmus")], cwd=work, env=env,
                             capture_output=True, text=True, timeout=60)
    assert rebuild.returncode == 2 and "give --out DIR" in rebuild.stderr
