"""What the FMUs tell tools about their limits, and that they enforce them:
min/max and displayUnit in the modelDescription (from the Modelica
declarations), units on every Real, the stiffness positivity check, the
bounded solver settings, a step that rounds to zero and unknown log
categories."""

import math
import re
import xml.etree.ElementTree as ET
from ctypes import POINTER, byref, c_bool, c_char_p, c_double, c_int, c_size_t, c_void_p

import numpy as np
import pytest
from fmpy import read_model_description
from hypothesis import HealthCheck, given, settings, strategies as st

from softarm import paths
from softarm.exporter import solver_settings
from support.fmu_harness.cosim import CoSim, FMICallException, require_fmu, unzipped

VERSIONS = [2, 3]

# The declarations of modelica/SoftArm/Plant.mo (min, max); the list:
# alpha in (0, 1), n > 0, A, beta, gamma, D, L, m > 0.
DECLARED = {"alpha": (0.0, 1.0), "n": (0.0, None), "A": (0.0, None), "beta": (0.0, None),
            "gamma": (0.0, None), "D": (0.0, None), "L": (0.0, None), "m": (0.0, None)}
SOLVER = {"solver.method": (1, 2), "solver.relTol": (1e-14, 0.1),
          "solver.absTol": (1e-16, 1.0), "solver.hInit": (0.0, None), "solver.hMin": (0.0, None),
          "solver.hMax": (0.0, None), "solver.fixedStep": (1e-9, None),
          "solver.maxSteps": (1, 1000000)}
ANGLES = ("q", "z", "q0", "z0")
LITERAL_K = (3e-4, 2e-4, 21e-4, 1e-4, 7.3e-4, 0.2e-4)
"""Positive on [-pi/2, pi/2] (minimum 2.95e-4 at q = -0.048)."""
Q_MAX = math.pi / 2
"""The model's angle range |q| <= pi/2 (HystereticStiffness documentation)."""


def variables(version):
    return {v.name: v for v in read_model_description(str(require_fmu(version))).modelVariables}


def _float(text):
    return None if text is None else float(text)


@pytest.mark.parametrize("version", VERSIONS)
def test_min_and_max_of_the_declarations_are_in_the_model_description(version):
    table = variables(version)
    for name, (low, high) in {**DECLARED, **SOLVER}.items():
        v = table[name]
        assert (_float(v.min), _float(v.max)) == (low, high), name
    # Nothing else is bounded: the limits come from the declarations only.
    bounded = {n for n, v in table.items() if v.min is not None or v.max is not None}
    assert bounded == set(DECLARED) | set(SOLVER)


def test_solver_bounds_match_the_runtime_header():
    """model.h's SOLVER_*_MIN/MAX (what the C code checks) = the exporter's."""
    header = (paths.RUNTIME_DIR / "model.h").read_text()
    macros = {m[1]: float(m[2]) for m in re.finditer(r"#define (SOLVER_\w+_M(?:IN|AX)) ([0-9.e+-]+)",
                                                     header)}
    assert macros == {"SOLVER_REL_TOL_MIN": solver_settings.REL_TOL_MIN,
                      "SOLVER_REL_TOL_MAX": solver_settings.REL_TOL_MAX,
                      "SOLVER_ABS_TOL_MIN": solver_settings.ABS_TOL_MIN,
                      "SOLVER_ABS_TOL_MAX": solver_settings.ABS_TOL_MAX,
                      "SOLVER_FIXED_STEP_MIN": solver_settings.FIXED_STEP_MIN,
                      "SOLVER_MAX_STEPS_MAX": solver_settings.MAX_STEPS_MAX}


@pytest.mark.parametrize("version", VERSIONS)
def test_every_real_has_a_unit_and_angles_display_in_degrees(version):
    root = ET.parse(f"{unzipped(version)}/modelDescription.xml").getroot()
    table = variables(version)
    reals = [v for v in table.values() if v.type in ("Real", "Float64")]
    assert [v.name for v in reals if not v.unit] == []
    for name in ANGLES:
        assert table[name].unit == "rad" and table[name].displayUnit == "deg", name
    units = {u.get("name"): u for u in root.iter("Unit")}
    displays = [(d.get("name"), float(d.get("factor")), float(d.get("offset") or 0.0))
                for d in units["rad"].iter("DisplayUnit")]
    # deg = rad * 180/pi (FMI: display value = factor * value + offset)
    assert displays == [("deg", 180.0 / math.pi, 0.0)]
    for name in ("solver.relTol", "solver.absTol"):
        assert table[name].unit == "1"


def initialization_errors(version, params):
    sim = CoSim(version)
    try:
        sim.initialize(params=params)
    except FMICallException:
        return sim.errors()
    finally:
        sim.free()
    return None


def _outside(low, high):
    cases = []
    if low is not None:
        cases.append(low - max(abs(low), 1.0) * 1e-9 if low != 0 else -1e-300)
    if high is not None:
        cases.append(high + max(abs(high), 1.0) * 1e-9)
    return cases


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", sorted(DECLARED))
def test_values_outside_min_max_fail_initialization_with_the_check_message(version, name):
    low, high = DECLARED[name]
    for value in _outside(low, high):
        errors = initialization_errors(version, {name: value})
        assert errors is not None, (name, value)
        text = "\n".join(errors)
        bound = f"[{low:g}, {high:g}]" if high is not None else f">= {low:g}"
        assert f"parameter check failed: {name} must be" in text and bound in text, text
        assert "(its declared min" in text
        assert re.search(r"initialization failed: \d+ problems?", text)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", sorted(SOLVER))
def test_solver_settings_outside_their_bounds_fail_initialization(version, name):
    low, high = SOLVER[name]
    for value in _outside(low, high):
        if name in ("solver.method", "solver.maxSteps"):
            value = math.floor(value) if value < low else math.ceil(value)
        errors = initialization_errors(version, {name: value})
        assert errors is not None, (name, value)
        assert any(e.startswith(f"{name} = ") for e in errors), errors


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name,value", [("solver.relTol", 1e-300), ("solver.maxSteps", 2**31 - 1),
                                        ("solver.absTol", 1e-300)])
def test_the_settings_that_made_one_step_run_for_half_an_hour_are_refused(version, name, value):
    errors = initialization_errors(version, {name: value})
    assert errors and f"{name} = " in errors[0]


@pytest.mark.parametrize("version", VERSIONS)
def test_tightest_settings_still_finish_a_step(version):
    """At the bounds (relTol 1e-14, absTol 1e-16, maxSteps 1e6) a 10 ms step
    near the 0.77 rad peak either completes or stops at maxSteps with an
    error; it cannot run for more than 1e6 internal steps."""
    sim = CoSim(version)
    try:
        sim.initialize(params={"solver.relTol": 1e-14, "solver.absTol": 1e-16,
                               "solver.maxSteps": 1000000})
        sim.set({"u": 1e-3})
        for _ in range(10):
            sim.step(0.01)
        q = sim.get(["q"])[0]
    finally:
        sim.free()
    # Same trajectory as the default tolerances to about their 1e-8 relative.
    ref = CoSim(version)
    try:
        ref.initialize()
        ref.set({"u": 1e-3})
        for _ in range(10):
            ref.step(0.01)
        assert q == pytest.approx(ref.get(["q"])[0], rel=1e-6, abs=1e-9)
    finally:
        ref.free()


# ---- stiffness positivity ----

def stiffness(k, s):
    return sum(c * s**i for i, c in enumerate(k))


def k_params(k, symmetric=True):
    return {"symmetricStiffness": symmetric, **{f"k[{i + 1}]": c for i, c in enumerate(k)}}


@pytest.mark.parametrize("version", VERSIONS)
def test_negative_k1_fails_initialization_with_a_clear_message(version):
    errors = initialization_errors(version, {"k[1]": -1.0})
    assert errors is not None
    assert "parameter check failed: the stiffness K(s)" in errors[0]
    assert "must be positive over the model's angle range |q| <= pi/2" in errors[0]


@pytest.mark.parametrize("version", VERSIONS)
def test_literal_paper_stiffness_is_refused_and_a_positive_one_accepted(version):
    # The paper's K(q) < 0 for q < -0.046 (docs/model.md section 1).
    assert stiffness((0.91e-4, 21e-4, 21e-4, 18e-4, 7.3e-4, 1.2e-4), -0.3) < 0
    assert initialization_errors(version, {"symmetricStiffness": False}) is not None
    assert initialization_errors(version, k_params(LITERAL_K, symmetric=False)) is None
    assert min(stiffness(LITERAL_K, s) for s in np.linspace(-Q_MAX, Q_MAX, 10001)) > 0


@pytest.mark.parametrize("version", VERSIONS)
def test_a_stiffness_negative_only_inside_the_range_is_refused(version):
    # K(0) > 0 and K(pi/2) > 0 but K < 0 around s = 0.4 (min -1.6e-4).
    k = (2e-4, -20e-4, 25e-4, 0.0, 0.0, 0.0)
    grid = np.linspace(0.0, Q_MAX, 10001)
    assert stiffness(k, 0.0) > 0 and stiffness(k, Q_MAX) > 0 and stiffness(k, grid).min() < 0
    assert initialization_errors(version, k_params(k)) is not None


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(k=st.lists(st.floats(-30e-4, 30e-4, allow_subnormal=False), min_size=6, max_size=6),
       symmetric=st.booleans())
def test_the_positivity_check_is_sound(k, symmetric):
    """Accepted => K > 0 on a dense grid of the range (the check is a
    sufficient condition); K <= 0 somewhere on the grid => refused."""
    grid = np.linspace(0.0 if symmetric else -Q_MAX, Q_MAX, 20001)
    lowest = stiffness(k, grid).min()
    errors = initialization_errors(2, k_params(k, symmetric))
    refused = errors is not None and any("stiffness K(s)" in e for e in errors)
    if not refused:
        assert lowest > 0, (k, symmetric, lowest)
    if lowest <= 0:
        assert refused, (k, symmetric, lowest)


# ---- a step that rounds to zero, log categories ----

@pytest.mark.parametrize("version", VERSIONS)
def test_step_that_rounds_to_zero_is_a_warning_and_the_instance_goes_on(version):
    sim = CoSim(version)
    try:
        sim.initialize()
        sim.set({"u": 1e-3})
        for _ in range(1000):
            sim.step(0.01)
        assert sim.time == pytest.approx(10.0)
        t = sim.time
        assert t + 1e-17 == t
        before = sim.get(["q", "qd", "z"])
        assert _do_step(sim, t, 1e-17) == 1  # fmi2Warning / fmi3Warning
        assert any("rounds to zero" in m for s, m in sim.messages if s == "Warning")
        assert sim.get(["q", "qd", "z"]) == before  # nothing done
        sim.fmu.doStep(t, 0.01)  # still usable
        after = sim.get(["q", "qd", "z"])
    finally:
        sim.free()
    ref = CoSim(version)
    try:
        ref.initialize()
        ref.set({"u": 1e-3})
        for _ in range(1001):
            ref.step(0.01)
        assert ref.get(["q", "qd", "z"]) == after  # bit for bit the same trajectory
    finally:
        ref.free()


def _do_step(sim, t, h):
    """The status of one doStep (FMPy's wrappers do not return it)."""
    function = sim.fmu.dll[f"fmi{sim.version}DoStep"]
    function.restype = c_int
    if sim.version == 2:
        function.argtypes = [c_void_p, c_double, c_double, c_int]
        return function(sim.fmu.component, t, h, 1)
    flags = [c_bool(False) for _ in range(3)]  # fmi3Boolean is C bool
    last = c_double(0.0)
    function.argtypes = [c_void_p, c_double, c_double, c_bool, POINTER(c_bool), POINTER(c_bool),
                         POINTER(c_bool), POINTER(c_double)]
    return function(sim.fmu.component, t, h, True, *[byref(f) for f in flags], byref(last))


def _set_debug_logging(sim, names):
    function = sim.fmu.dll[f"fmi{sim.version}SetDebugLogging"]
    boolean = c_int if sim.version == 2 else c_bool
    function.argtypes = [c_void_p, boolean, c_size_t, POINTER(c_char_p) if names is not None
                         else c_void_p]
    function.restype = c_int
    if names is None:
        return function(sim.fmu.component, 1, 2, None)
    array = (c_char_p * len(names))(*[n.encode() if n is not None else None for n in names])
    handle = sim.fmu.component
    return function(handle, 1, len(names), array)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("names", [["noSuchCategory"], ["logEvents", None], None,
                                   ["logAll", "bogus"]], ids=["unknown", "null-entry",
                                                              "null-array", "mixed"])
def test_unknown_or_null_log_categories_warn_and_are_ignored(version, names):
    sim = CoSim(version)
    try:
        assert _set_debug_logging(sim, names) == 1  # Warning
        warnings = [m for s, m in sim.messages if s == "Warning"]
        assert warnings and "ignored" in warnings[0]
        assert sim.errors() == []
        sim.initialize()  # the instance is not in error mode
        sim.step(0.01)
        assert np.all(np.isfinite(sim.get(["q", "qd", "z"])))
        assert _set_debug_logging(sim, ["logEvents"]) == 0  # known ones are fine
    finally:
        sim.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_default_experiment_step_size_is_the_reference_results_step(version):
    md = read_model_description(str(require_fmu(version)))
    opt = dict(line.split(", ") for line in
               (require_fmu(version).parent / "SoftArm_Plant_ref.opt").read_text().splitlines())
    assert float(md.defaultExperiment.stepSize) == float(opt["StepSize"]) == 0.01
    assert float(md.defaultExperiment.stopTime) == float(opt["StopTime"])


@pytest.mark.parametrize("version", VERSIONS)
def test_documentation_page_gives_limits_importers_and_pitfalls(version):
    text = open(f"{unzipped(version)}/documentation/index.html", encoding="utf-8").read()
    for phrase in ("<h2>Importers tested</h2>", "<h2>Known importer pitfalls</h2>",
                   "do not restart their Model", "libcosim", "fmu-manipulation-toolbox",
                   "glibc 2.17", "[1e-14, 0.1]", "<th>min</th>", "<th>display unit</th>"):
        assert phrase in text, phrase
    # alpha's row: start, min, max, unit
    assert re.search(r"<td>alpha</td>.*?<td>0.62</td><td>0.0</td><td>1.0</td><td>1</td>", text)
