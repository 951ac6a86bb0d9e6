"""The committed fmus/ are what scripts/build_fmus.py makes from modelica/.

A fresh build in a temporary folder must reproduce the committed FMUs (byte
for byte when the compilers are the ones recorded in the FMUs, otherwise
everything but binaries and documentation) and the reference results; a
changed .mo file without rebuilt FMUs must be detected.
"""

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from support import spec_reference
from support.exporter_models import pymoca_cache  # noqa: F401  (autouse fixture)
from softarm import paths
from support import REPO_ROOT
from softarm.exporter import cli, reference_results as reference
from softarm.exporter.errors import ExportError
from softarm.exporter.frontend import source_hash
from softarm.exporter.packaging import read_fmu

COMMITTED = REPO_ROOT / "fmus"


@pytest.mark.slow
def test_committed_fmus_are_up_to_date(capsys):
    status = cli.main(["--check", "--out", str(COMMITTED)])
    output = capsys.readouterr().out
    assert status == 0, output


@pytest.mark.parametrize("version", [2, 3])
def test_recorded_source_hash_is_the_library(version):
    files = read_fmu(paths.plant_fmu(version))
    root = ET.fromstring(files["modelDescription.xml"])
    tag = "VendorAnnotations/Tool" if version == 2 else "Annotations/Annotation"
    recorded = root.find(tag).find("ModelicaSources").get("sha256")
    assert recorded == source_hash(paths.LIBRARY_DIR)
    assert recorded.encode() in files["documentation/index.html"]
    assert recorded.encode() in files["sources/model.c"]


@pytest.mark.slow
def test_changed_modelica_source_is_detected(tmp_path, capsys):
    library = tmp_path / "SoftArm"
    shutil.copytree(paths.LIBRARY_DIR, library)
    plant = library / "Plant.mo"
    text = plant.read_text()
    assert "D(min=0) = 1.91e-5" in text
    plant.write_text(text.replace("D(min=0) = 1.91e-5", "D(min=0) = 1.92e-5", 1))
    status = cli.main(["--check", "--library", str(library), "--out", str(COMMITTED),
                       "--fmi-version", "2"])
    output = capsys.readouterr().out
    assert status == 1
    assert "fmi2/SoftArm_Plant.fmu: modelDescription.xml differs" in output
    assert "fmus/ is stale" in output


def test_comment_only_change_is_detected_by_the_hash(tmp_path):
    library = tmp_path / "SoftArm"
    shutil.copytree(paths.LIBRARY_DIR, library)
    with open(library / "package.mo", "a") as handle:
        handle.write("// a comment\n")
    assert source_hash(library) != source_hash(paths.LIBRARY_DIR)


def test_failed_build_leaves_output_untouched(tmp_path, monkeypatch):
    out = tmp_path / "fmus"
    (out / "fmi2").mkdir(parents=True)
    sentinel = out / "fmi2" / "SoftArm_Plant.fmu"
    sentinel.write_bytes(b"previous build")
    calls = []

    def failing_reference(fmu_path, rel_tol):
        calls.append(Path(fmu_path))
        if "fmi3" in str(fmu_path):  # fail late: after the FMI 2 FMU is complete
            raise ExportError("SoftArm.Plant", "forced failure")
        return real_reference(fmu_path, rel_tol)

    real_reference = reference.reference_files
    monkeypatch.setattr(reference, "reference_files", failing_reference)
    status = cli.main(["--out", str(out)])
    assert status == 2 and len(calls) == 2
    assert sentinel.read_bytes() == b"previous build"
    assert sorted(p.name for p in out.rglob("*")) == ["SoftArm_Plant.fmu", "fmi2"]
    assert not list(tmp_path.glob(".build_fmus-*"))  # the staging folder is gone


def test_reference_files_layout():
    for version in (2, 3):
        folder = paths.plant_fmu(version).parent
        names, values = reference.read_csv((folder / "SoftArm_Plant_ref.csv").read_bytes())
        assert names == ["time", "q", "qd", "z"]
        in_names, inputs = reference.read_csv((folder / "SoftArm_Plant_in.csv").read_bytes())
        assert in_names == ["time", "F_tip_x", "F_tip_y", "tau_ext", "u"]
        assert values[0, 0] == 0.0 and values[-1, 0] == pytest.approx(20.0, abs=1e-12)
        assert inputs[0, 4] == pytest.approx(1e-3, abs=0)  # the step from rest
        options = (folder / "SoftArm_Plant_ref.opt").read_text().splitlines()
        assert [line.split(",")[0] for line in options] == \
            ["StartTime", "StopTime", "StepSize", "RelTol"]
        # Until the sinusoid starts at 10 s the input is the constant step, so
        # the reference must be the open-loop response of docs/model.md section 1
        # (independent transcription, scipy DOP853 at rtol 1e-12).
        before = values[:, 0] <= reference.SINE_START
        expected = _open_loop(values[before, 0])
        assert np.max(np.abs(values[before, 1:] - expected.T)) < 1e-6


def _open_loop(times):
    solution = solve_ivp(lambda t, x: spec_reference.rhs(t, x, spec_reference.PAPER,
                                                         u=reference.STEP_MOMENT),
                         (times[0], times[-1]), [0.0, 0.0, 0.0], method="DOP853",
                         rtol=1e-12, atol=1e-14, t_eval=times)
    return solution.y


def _fake_fmu(path, description=b"<md/>", binary=b"\x7fELF", compiler=b"gcc 12"):
    from softarm.exporter.packaging import write_fmu
    page = b"<ul>\n<li>Binaries linux64: " + compiler + b"</li>\n</ul>\n"
    return write_fmu({"modelDescription.xml": description, "binaries/linux64/m.so": binary,
                      "documentation/index.html": page}, path)


def test_compare_fmu_byte_for_byte_with_the_same_compilers(tmp_path):
    from softarm.exporter.staleness import compare_fmu
    old = _fake_fmu(tmp_path / "old.fmu")
    assert compare_fmu(_fake_fmu(tmp_path / "same.fmu"), old) == ([], [])
    problems, _ = compare_fmu(_fake_fmu(tmp_path / "bin.fmu", binary=b"other"), old)
    assert problems == ["old.fmu: binaries/linux64/m.so differs"]


def test_compare_fmu_skips_binaries_built_by_other_compilers(tmp_path):
    from softarm.exporter.staleness import compare_fmu
    old = _fake_fmu(tmp_path / "old.fmu")
    new = _fake_fmu(tmp_path / "new.fmu", binary=b"other", compiler=b"gcc 13")
    problems, notes = compare_fmu(new, old)
    assert problems == [] and "compilers differ" in notes[0]
    stale = _fake_fmu(tmp_path / "stale.fmu", description=b"<md2/>", compiler=b"gcc 13")
    assert compare_fmu(stale, old)[0] == ["old.fmu: modelDescription.xml differs"]


def test_command_line_help():
    import subprocess
    import sys
    result = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "build_fmus.py"),
                             "--help"], capture_output=True, text=True, check=True)
    for option in ("--library", "--out", "--fmi-version", "--model", "--check"):
        assert option in result.stdout


def test_command_line_reports_a_bad_library(tmp_path, capsys):
    out = tmp_path / "fmus"
    status = cli.main(["--library", str(tmp_path / "missing"), "--out", str(out)])
    error = capsys.readouterr().err
    assert status == 2 and "no .mo files" in error and "nothing was written" in error
    assert not out.exists() and not list(tmp_path.glob(".build_fmus-*"))
