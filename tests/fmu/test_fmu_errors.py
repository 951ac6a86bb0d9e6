"""Bad input to the committed FMUs: clear errors with messages, never NaN or a hang.

Each case checks that the FMI call reports an error (FMPy raises
FMICallException on fmi2Error/fmi3Error) and that the FMU logged a message
naming what is wrong.
"""

import math
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from support.fmu_harness.cosim import CoSim, FMICallException, require_fmu

VERSIONS = [2, 3]
TESTS_DIR = Path(__file__).resolve().parents[1]

BAD_PARAMETERS = [
    ("alpha", 0.0), ("alpha", 1.0), ("alpha", -0.2), ("alpha", 1.5),
    ("n", 0.0), ("n", -1.0),
    ("L", 0.0), ("L", -0.056), ("m", 0.0), ("m", -1.0),
    ("D", 0.0), ("D", -1e-5), ("A", 0.0), ("A", -0.15),
]


def initialize_expecting_error(sim, params):
    with pytest.raises(FMICallException):
        sim.initialize(params=params)
    return sim.errors()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name,value", BAD_PARAMETERS)
def test_out_of_domain_parameter_fails_initialization(version, name, value):
    sim = CoSim(version)
    try:
        errors = initialize_expecting_error(sim, {name: value})
    finally:
        sim.free()
    # The message names the parameter (the Modelica assert's text, e.g.
    # "alpha must be in (0, 1)").
    assert any(re.search(rf"\b{re.escape(name)}\b", e) for e in errors), errors


@pytest.mark.parametrize("version", VERSIONS)
def test_every_violated_check_is_reported(version):
    sim = CoSim(version)
    try:
        errors = initialize_expecting_error(sim, {"alpha": 2.0, "L": -1.0, "A": 0.0})
    finally:
        sim.free()
    text = "\n".join(errors)
    for name in ("alpha", "L", "A"):
        assert re.search(rf"\b{name}\b", text), (name, errors)


@pytest.mark.parametrize("version", VERSIONS)
def test_valid_boundary_neighbours_initialize(version):
    # Just inside the domain: must be accepted (the checks are not too strict).
    sim = CoSim(version)
    try:
        sim.initialize(params={"alpha": 1e-6, "n": 1e-3, "A": 1e-9})
        sim.step(1e-3)
        assert all(math.isfinite(v) for v in sim.get(["q", "qd", "z"]))
    finally:
        sim.free()


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", ["u", "tau_ext", "F_tip_x", "F_tip_y"])
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_is_an_error(version, name, value):
    sim = CoSim(version)
    try:
        sim.initialize()
        with pytest.raises(FMICallException):
            # Either setReal rejects the value or the next doStep does; both
            # are allowed, a silent NaN in the outputs is not.
            sim.set({name: value})
            sim.step(1e-3)
        errors = sim.errors()
    finally:
        sim.free()
    assert any(re.search(rf"\b{name}\b", e) for e in errors), errors


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("step", [0.0, -1e-3, math.nan])
def test_bad_communication_step_is_an_error(version, step):
    sim = CoSim(version)
    try:
        sim.initialize()
        with pytest.raises(FMICallException):
            sim.fmu.doStep(0.0, step)
        errors = sim.errors()
    finally:
        sim.free()
    assert any("step" in e.lower() for e in errors), errors


# Integrator failures run in a subprocess with a timeout: a hang fails the
# test instead of stopping the suite.
FAILURE_SCRIPT = textwrap.dedent("""
    import json, sys
    sys.path.insert(0, {tests!r})
    from support.fmu_harness.cosim import CoSim, FMICallException
    sim = CoSim({version})
    sim.initialize(params={params!r})
    sim.set({{"u": 1e-3}})
    failed = False
    try:
        for _ in range(20):
            sim.step(0.5)
    except FMICallException:
        failed = True
    print(json.dumps({{"failed": failed, "errors": sim.errors(), "time": sim.time}}))
    sim.free()
""")

INTEGRATOR_FAILURES = {
    # DOPRI5 needs steps of about 1e-4 s in the transient: a 0.1 s floor fails.
    "step size underflow": {"solver.hMin": 0.1, "solver.relTol": 1e-10},
    # A 0.5 s communication step needs many more than 3 internal steps.
    "too many steps": {"solver.maxSteps": 3},
}


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("case", sorted(INTEGRATOR_FAILURES))
def test_integrator_failure_is_an_error_naming_the_time(version, case):
    import json
    require_fmu(version)
    script = FAILURE_SCRIPT.format(tests=str(TESTS_DIR), version=version,
                                   params=INTEGRATOR_FAILURES[case])
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         timeout=60)
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout.strip().splitlines()[-1])
    assert report["failed"], report
    text = "\n".join(report["errors"])
    # The time of the failure itself ("... at t = 0.0019..."), not only the
    # step's start ("DoStep from t = 0 ...").
    assert re.search(r"\bat (t|time)\s*=?\s*[-+]?[0-9]", text), text
