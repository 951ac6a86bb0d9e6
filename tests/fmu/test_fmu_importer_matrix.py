"""The importer matrix: the committed FMUs run by every importer that installs
from the package index, in Co-Simulation, on the reference inputs
(``*_in.csv``), agree with the reference results (``*_ref.csv``) to 1e-9.

- FMPy 0.3.32 ``simulate_fmu`` (FMI 2 and 3; it also made ``_ref.csv``, so
  this checks that the committed binaries reproduce it exactly);
- libcosim through libcosimpy 0.0.6 (FMI 2; its communication points are
  integer nanoseconds, the adaptive steps differ by rounding);
- fmu-manipulation-toolbox 2.0's FMU container (its own C runtime,
  ``container.so``, wrapping the FMI 2 FMU; run with FMPy).

Model Exchange is not in the matrix: FMPy 0.3.32 and fmusim do not restart
their integrators when an input changes (docs/runtime.md, importer pitfalls).
The figures measured are in docs/runtime.md.
"""

import shutil
import subprocess
import sys

import numpy as np
import pytest

from softarm.exporter.reference_results import read_csv
from support.fmu_harness.cosim import model_description, require_fmu

TOLERANCE = 1e-9
OUTPUTS = ("q", "qd", "z")
NS = 1_000_000_000


def reference(version):
    folder = require_fmu(version).parent
    in_names, inputs = read_csv((folder / "SoftArm_Plant_in.csv").read_bytes())
    ref_names, ref = read_csv((folder / "SoftArm_Plant_ref.csv").read_bytes())
    options = dict(line.split(", ") for line in
                   (folder / "SoftArm_Plant_ref.opt").read_text().splitlines())
    signal = np.zeros(len(inputs), dtype=[(n, float) for n in in_names])
    for j, name in enumerate(in_names):
        signal[name] = inputs[:, j]
    expected = {n: ref[:, ref_names.index(n)] for n in ("time",) + OUTPUTS}
    return signal, expected, {k: float(v) for k, v in options.items()}


def max_errors(result, expected):
    assert len(result["time"]) == len(expected["time"])
    assert np.allclose(result["time"], expected["time"], rtol=0, atol=1e-9)
    return {n: float(np.max(np.abs(np.asarray(result[n]) - expected[n]))) for n in OUTPUTS}


def fmpy_run(path, signal, options):
    from fmpy import simulate_fmu
    return simulate_fmu(str(path), fmi_type="CoSimulation", start_time=options["StartTime"],
                        stop_time=options["StopTime"], output_interval=options["StepSize"],
                        input=signal, output=list(OUTPUTS))


@pytest.mark.parametrize("version", [2, 3])
def test_fmpy_reproduces_the_reference_results(version):
    signal, expected, options = reference(version)
    errors = max_errors(fmpy_run(require_fmu(version), signal, options), expected)
    assert all(e <= TOLERANCE for e in errors.values()), errors


def test_libcosim_agrees_with_the_reference_results():
    pytest.importorskip("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    signal, expected, options = reference(2)
    vr = {v.name: v.valueReference for v in model_description(2).modelVariables}
    step_ns = int(round(options["StepSize"] * NS))
    inputs = [n for n in signal.dtype.names if n != "time"]
    refs = [vr[n] for n in OUTPUTS]

    def record():
        values = observer.last_real_values(slave_index=index, variable_references=refs)
        for name, value in zip(OUTPUTS, values):
            rows[name].append(value)
    # The inputs of each communication point are applied before its step.
    execution = CosimExecution.from_step_size(step_size=step_ns)
    index = execution.add_local_slave(
        local_slave=CosimLocalSlave(fmu_path=str(require_fmu(2)), instance_name="plant"))
    manipulator = CosimManipulator.create_override()
    execution.add_manipulator(manipulator=manipulator)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    for name in inputs:
        execution.real_initial_value(slave_index=index, variable_reference=vr[name],
                                     value=float(signal[name][0]))
    rows = {n: [expected[n][0]] for n in OUTPUTS}  # t = 0: the start values (from rest)
    for i in range(len(signal) - 1):
        for name in inputs:
            manipulator.slave_real_values(slave_index=index, variable_references=[vr[name]],
                                          values=[float(signal[name][i])])
        assert execution.step()
        record()
    result = {"time": signal["time"], **{n: np.array(v) for n, v in rows.items()}}
    errors = max_errors(result, expected)
    assert all(e <= TOLERANCE for e in errors.values()), errors


def test_fmu_container_agrees_with_the_reference_results(tmp_path):
    pytest.importorskip("fmu_manipulation_toolbox")
    tool = shutil.which("fmucontainer")
    command = [tool] if tool else [sys.executable, "-m", "fmu_manipulation_toolbox.cli.fmucontainer"]
    signal, expected, options = reference(2)
    shutil.copy(require_fmu(2), tmp_path / "plant.fmu")
    rows = ["rule;from_fmu;from_port;to_fmu;to_port", "FMU;plant.fmu;;;"]
    rows += [f"INPUT;;{n};plant.fmu;{n}" for n in signal.dtype.names if n != "time"]
    rows += [f"OUTPUT;plant.fmu;{n};;{n}" for n in OUTPUTS]
    (tmp_path / "plant_container.csv").write_text("\n".join(rows) + "\n")
    done = subprocess.run(command + ["-container", f"plant_container.csv:{options['StepSize']}",
                                     "-no-auto-input", "-no-auto-output"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    container = tmp_path / "plant_container.fmu"
    assert container.is_file(), done.stdout + done.stderr
    errors = max_errors(fmpy_run(container, signal, options), expected)
    assert all(e <= TOLERANCE for e in errors.values()), errors
