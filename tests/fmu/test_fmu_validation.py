"""The committed FMUs: FMPy validation, contents, interface, win64 exports.

A missing committed FMU fails these tests (they never skip for that).
"""

import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

import support.spec_reference as spec
from support.fmu_harness.cosim import binary, model_description, require_fmu, unzipped

VERSIONS = [2, 3]
IDENTIFIER = "SoftArm_Plant"

# docs/model.md section 1, the paper's identified values: the FMU's parameter defaults.
PARAMETER_DEFAULTS = {
    "L": 0.056, "m": 0.006, "g": 9.81, "D": 1.91e-5, "alpha": 0.62, "A": 0.15,
    "beta": 0.98, "gamma": 0.25, "n": 3.0, "q0": 0.0, "qd0": 0.0, "z0": 0.0,
    **{f"k[{i + 1}]": c for i, c in enumerate(spec.PAPER["k"])},
}
UNITS = {"u": "N.m", "tau_ext": "N.m", "F_tip_x": "N", "F_tip_y": "N",
         "q": "rad", "qd": "rad/s", "z": "rad", "L": "m", "m": "kg", "g": "m/s2",
         "D": "N.m.s/rad", "q0": "rad", "qd0": "rad/s", "z0": "rad"}
SOLVER_SETTINGS = {"solver.method": ("Integer", "Int32"), "solver.maxSteps": ("Integer", "Int32"),
                   **{f"solver.{n}": ("Real", "Float64")
                      for n in ("relTol", "absTol", "hInit", "hMin", "hMax", "fixedStep")}}


@pytest.mark.parametrize("version", VERSIONS)
def test_fmpy_validation_finds_no_problems(version):
    assert validate_fmu(str(require_fmu(version))) == []


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_contents(version):
    names = set(zipfile.ZipFile(require_fmu(version)).namelist())
    expected = {"modelDescription.xml", binary(version, "linux"), binary(version, "windows"),
                "documentation/index.html"}
    if version == 3:
        expected.add("sources/buildDescription.xml")
    assert expected <= names
    sources = [n for n in names if n.startswith("sources/") and n.endswith(".c")]
    assert sources, "no C sources in the FMU"
    md = model_description(version)
    # FMI 2 lists the sources in the modelDescription (SourceFiles), FMI 3 in
    # sources/buildDescription.xml; FMPy reads either into buildConfigurations.
    listed = {f"sources/{f}" for config in md.buildConfigurations
              for file_set in config.sourceFileSets for f in file_set.sourceFiles}
    assert listed and listed <= names
    assert set(sources) <= listed


@pytest.mark.parametrize("version", VERSIONS)
def test_interface(version):
    md = model_description(version)
    assert "Plant" in md.modelName
    assert md.coSimulation is not None and md.modelExchange is not None
    assert md.coSimulation.modelIdentifier == md.modelExchange.modelIdentifier == IDENTIFIER
    assert len(md.derivatives) == 3  # q, qd, z (docs/model.md section 1)
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    variables = {v.name: v for v in md.modelVariables}
    causality = {name: variables[name].causality for name in variables}
    problems = []
    for name in ("u", "tau_ext", "F_tip_x", "F_tip_y"):
        if causality.get(name) != "input":
            problems.append(f"{name}: causality {causality.get(name)}, expected input")
    for name in ("q", "qd", "z"):
        if causality.get(name) != "output":
            problems.append(f"{name}: causality {causality.get(name)}, expected output")
    for name, value in PARAMETER_DEFAULTS.items():
        v = variables.get(name)
        if v is None or v.causality != "parameter":
            problems.append(f"{name}: missing or not a parameter")
        elif float(v.start) != pytest.approx(value, rel=1e-15):
            problems.append(f"{name}: start {v.start}, expected {value}")
    sym = variables.get("symmetricStiffness")
    if sym is None or sym.type != "Boolean" or sym.start not in ("true", "1", True):
        problems.append("symmetricStiffness: missing, not Boolean or not true")
    for name, unit in UNITS.items():
        v = variables.get(name)
        declared = v and (v.unit or (v.declaredType and v.declaredType.unit))
        if declared != unit:
            problems.append(f"{name}: unit {declared}, expected {unit}")
    for name, types in SOLVER_SETTINGS.items():
        v = variables.get(name)
        if v is None or v.type not in types or v.causality != "parameter":
            problems.append(f"{name}: missing, or type/causality wrong")
    for name, v in variables.items():
        if v.causality in ("parameter", "input", "output") and not (v.description or "").strip():
            problems.append(f"{name}: no description")
    assert problems == []


def test_fmi2_and_fmi3_have_the_same_variables():
    names = [{(v.name, v.causality) for v in model_description(ver).modelVariables
              if v.causality in ("parameter", "input", "output")} for ver in VERSIONS]
    assert names[0] == names[1]


def test_default_experiment():
    for version in VERSIONS:
        experiment = model_description(version).defaultExperiment
        # From the Plant's experiment annotation (modelica/SoftArm/Plant.mo).
        assert experiment is not None
        assert float(experiment.stopTime) == 20.0 and float(experiment.tolerance) == 1e-8


# --- win64 DLL exports ---------------------------------------------------------

def promised_functions(version):
    """FMI functions FMPy binds for the interfaces the modelDescription declares
    (Model Exchange and Co-Simulation; none for Scheduled Execution)."""
    if version == 2:
        classes, excluded = (FMU2Model, FMU2Slave), set()
    else:
        classes = (FMU3Model, FMU3Slave)
        excluded = {"fmi3InstantiateScheduledExecution", "fmi3ActivateModelPartition"}
        assert model_description(3).scheduledExecution is None
    prefix = f"fmi{version}"
    names = {n for cls in classes for n in dir(cls) if re.fullmatch(prefix + r"[A-Z]\w+", n)}
    names -= excluded
    assert len(names) > 30
    return names


def dll_exports(path):
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    assert objdump, "objdump is needed to read the DLL's export table"
    text = subprocess.run([objdump, "-p", str(path)], check=True, capture_output=True,
                          text=True).stdout
    table = text[text.index("[Ordinal/Name Pointer] Table"):]
    return set(re.findall(r"\]\s+(fmi\w+)", table))


def so_exports(path):
    text = subprocess.run(["nm", "-D", "--defined-only", str(path)], check=True,
                          capture_output=True, text=True).stdout
    return {line.split()[-1] for line in text.splitlines() if " T " in line}


@pytest.mark.parametrize("version", VERSIONS)
def test_win64_dll_exports_every_promised_function(version):
    folder = Path(unzipped(version))
    exported = dll_exports(binary(version, "windows", folder))
    missing = sorted(promised_functions(version) - exported)
    assert missing == []
    # And the same FMI functions as the Linux binary, no more, no fewer.
    linux = {n for n in so_exports(binary(version, "linux", folder))
             if n.startswith(f"fmi{version}")}
    assert exported == linux


@pytest.mark.parametrize("version", VERSIONS)
def test_win64_dll_imports_only_system_libraries(version):
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    text = subprocess.run([objdump, "-p", str(binary(version, "windows", unzipped(version)))],
                          check=True, capture_output=True, text=True).stdout
    dlls = {d.lower() for d in re.findall(r"DLL Name:\s*(\S+)", text)}
    # A DLL that needs the mingw runtime (libgcc_s, libwinpthread) would not
    # load on a machine without it.
    assert dlls and dlls <= {"kernel32.dll", "msvcrt.dll"} | {d for d in dlls if d.startswith("api-ms-win-crt")}
