"""Reference results beside each committed FMU (FMI cross-check style):
<id>_ref.csv, <id>_in.csv, <id>_ref.opt exist, parse, agree with a fresh
simulation of the FMU and with the independent docs/model.md solution."""

import csv

import numpy as np
import pytest
from fmpy import simulate_fmu

from support.fmu_harness.cosim import model_description, require_fmu
from support.fmu_harness.reference import zoh_solution

VERSIONS = [2, 3]
OPTIONS = ("StartTime", "StopTime", "StepSize", "RelTol")


def read_table(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = rows[0]
    values = np.array([[float(x) for x in row] for row in rows[1:] if row])
    return names, values


def read_options(path):
    options = {}
    for line in path.read_text().splitlines():
        if line.strip():
            key, value = (part.strip() for part in line.split(","))
            options[key] = float(value)
    return options


def reference_files(version):
    fmu = require_fmu(version)
    stem = fmu.with_suffix("").name
    files = {kind: fmu.parent / f"{stem}_{kind}" for kind in ("ref.csv", "in.csv", "ref.opt")}
    missing = [str(p.name) for p in files.values() if not p.is_file()]
    assert missing == [], f"reference files missing beside {fmu.name}: {missing}"
    return files


@pytest.mark.parametrize("version", VERSIONS)
def test_reference_files_exist_and_parse(version):
    files = reference_files(version)
    options = read_options(files["ref.opt"])
    assert set(options) == set(OPTIONS)
    assert options["StopTime"] > options["StartTime"] and options["StepSize"] > 0
    md = model_description(version)
    outputs = sorted(v.name for v in md.modelVariables if v.causality == "output")
    inputs = sorted(v.name for v in md.modelVariables if v.causality == "input")
    ref_names, ref = read_table(files["ref.csv"])
    in_names, inp = read_table(files["in.csv"])
    assert ref_names[0] == "time" and sorted(ref_names[1:]) == outputs
    assert in_names[0] == "time" and sorted(in_names[1:]) == inputs
    n = int(round((options["StopTime"] - options["StartTime"]) / options["StepSize"])) + 1
    assert ref.shape == (n, len(ref_names)) and np.all(np.isfinite(ref))
    assert ref[0, 0] == options["StartTime"] and ref[-1, 0] == pytest.approx(options["StopTime"])


@pytest.mark.parametrize("version", VERSIONS)
def test_reference_results_agree_with_a_fresh_simulation(version):
    files = reference_files(version)
    options = read_options(files["ref.opt"])
    ref_names, ref = read_table(files["ref.csv"])
    in_names, inp = read_table(files["in.csv"])
    signal = np.zeros(len(inp), dtype=[(n, float) for n in in_names])
    for j, name in enumerate(in_names):
        signal[name] = inp[:, j]
    result = simulate_fmu(str(require_fmu(version)), fmi_type="CoSimulation",
                          start_time=options["StartTime"], stop_time=options["StopTime"],
                          output_interval=options["StepSize"],
                          relative_tolerance=options["RelTol"], input=signal,
                          output=ref_names[1:])
    assert len(result) == len(ref)
    # The CSV holds repr() of doubles: the same FMU reproduces them to rounding.
    for j, name in enumerate(ref_names[1:], start=1):
        assert np.max(np.abs(result[name] - ref[:, j])) <= 1e-12, name


@pytest.mark.parametrize("version", VERSIONS)
def test_reference_results_agree_with_the_spec_solution(version):
    files = reference_files(version)
    ref_names, ref = read_table(files["ref.csv"])
    in_names, inp = read_table(files["in.csv"])
    time = ref[:, 0]
    columns = {name: inp[:, j] for j, name in enumerate(in_names)}
    assert np.allclose(inp[:, 0], time)

    def held(name):
        # The master applies the tabulated value at each communication point.
        values = columns[name]
        return lambda t: float(values[min(int(round((t - time[0]) / (time[1] - time[0]))),
                                          len(values) - 1)])

    x = zoh_solution(time, u=held("u"), tau_ext=held("tau_ext"),
                     f_tip=lambda t: (held("F_tip_x")(t), held("F_tip_y")(t)))
    q = ref[:, ref_names.index("q")]
    assert np.max(np.abs(q - x[:, 0])) <= 1e-6  # issue 2 section 4
