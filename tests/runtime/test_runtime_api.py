"""The FMI API of the runtime through FMPy: initialization checks, modes,
variable access, logging, directional derivatives, Model Exchange, life cycle.
"""

import sys
from ctypes import POINTER, byref, c_bool, c_double, c_int, c_size_t, c_uint, c_void_p

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from support.runtime_fixture.fixture_fmu import (TOKEN, VR, LogCollector, do_step, fmu2,  # noqa: F401
                                         fmu3, get_real, initialize, instantiate,
                                         oscillator_exact, run_cs, set_values)

OK, DISCARD, ERROR = 0, 2, 3


@pytest.fixture(params=["fmu2", "fmu3"])
def fmu(request):
    return request.getfixturevalue(request.param)


def raw(inst, name, argtypes, restype=c_int):
    """A C function of the FMU binary called without FMPy's wrapper, to see
    the status it returns."""
    function = getattr(inst.dll, name)
    function.argtypes = argtypes
    function.restype = restype
    return function


def errors_of(log):
    return [m for status, _, m in log.records if status == ERROR]


# ---- initialization ----


def test_violated_checks_fail_initialization_naming_every_parameter(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    with pytest.raises(FMICallException):
        initialize(inst, {"m": -1.0, "k": -2.0, "solver.relTol": -1.0, "solver.maxSteps": 0})
    text = log.text()
    # check_messages of model.c, every one, plus the solver settings' problems
    assert "parameter check failed: m must be > 0 (parameter m, the mass)" in text
    assert "parameter check failed: k must be >= 0 (parameter k, the stiffness)" in text
    assert "solver.relTol = -1: must be in [1e-14, 0.1] (its declared min and max)" in text
    assert "solver.maxSteps = 0: must be an integer in [1, 1000000] (its declared min and max)" in text
    assert "initialization failed: 4 problems" in text
    assert all(status == ERROR for status, _, _ in log.records)
    assert all(category == "logStatusError" for _, category, _ in log.records)
    inst.freeInstance()


def test_valid_parameters_initialize_and_states_start_from_them(fmu):
    inst = instantiate(fmu, kind="me")
    initialize(inst, {"s0": 0.25, "v0": -1.5, "F": 0.1, "gain": 3, "m": 2.0})
    assert get_real(inst, "s", "v", "w") == [0.25, -1.5, 0.0]
    # der(v) = (G F - c v - k s) / m with G = 3 (model.c)
    assert get_real(inst, "der(v)")[0] == pytest.approx((3 * 0.1 + 0.4 * 1.5 - 4 * 0.25) / 2.0,
                                                        abs=1e-15)
    inst.freeInstance()


def test_values_in_initialization_mode_follow_the_parameters(fmu):
    inst = instantiate(fmu)
    if inst.fmi_version == 2:
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
    else:
        inst.enterInitializationMode(startTime=0.0)
    set_values(inst, {"s0": 0.5})
    assert get_real(inst, "s", "y_s") == [0.5, 0.5]
    set_values(inst, {"s0": 0.75})  # initial states are recomputed from p
    assert get_real(inst, "s", "y_s") == [0.75, 0.75]
    inst.exitInitializationMode()
    inst.freeInstance()


def test_wrong_token_fails_instantiation(fmu):
    log = LogCollector()
    with pytest.raises(Exception, match="Failed to instantiate"):
        instantiate(fmu, log=log, guid="{00000000-0000-0000-0000-000000000000}")
    assert f"does not match the model's {TOKEN}" in log.text()


# ---- modes ----


def test_get_before_initialization_is_an_error(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    with pytest.raises(FMICallException):
        get_real(inst, "s")
    assert "GetReal must not be called in instantiated mode" in log.text() \
        or "GetFloat64 must not be called in instantiated mode" in log.text()
    inst.freeInstance()


def test_do_step_in_initialization_mode_is_an_error(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    if inst.fmi_version == 2:
        inst.setupExperiment(startTime=0.0)
        inst.enterInitializationMode()
    else:
        inst.enterInitializationMode(startTime=0.0)
    with pytest.raises(FMICallException):
        do_step(inst, 0.0, 0.1)
    assert "DoStep must not be called in initialization mode" in log.text()
    inst.freeInstance()


def test_exit_initialization_twice_is_an_error(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst)
    with pytest.raises(FMICallException):
        inst.exitInitializationMode()
    assert "ExitInitializationMode must not be called in step mode" in log.text()
    inst.freeInstance()


@pytest.mark.parametrize("name, message", [
    ("m", "m is a fixed parameter: it can only be set before initialization ends, not in step mode"),
    ("solver.relTol", "solver.relTol is a fixed parameter"),
    ("s", "s is a continuous state and cannot be set"),
    ("der(v)", "der(v) is a state derivative and cannot be set"),
    ("y_s", "y_s is an output and cannot be set"),
    ("time", "time is the independent variable and cannot be set"),
])
def test_setting_what_may_not_be_set_is_an_error(fmu, name, message):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst)
    with pytest.raises(FMICallException):
        set_values(inst, {name: 1.0})
    assert message in log.text()
    inst.freeInstance()


def test_model_exchange_function_on_co_simulation_instance_is_an_error(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst)
    set_time = raw(inst, f"fmi{inst.fmi_version}SetTime", [c_void_p, c_double])
    assert set_time(inst.component, 1.0) == ERROR
    assert "SetTime must not be called in step mode" in log.text() or \
        "is a Model Exchange function; this instance is Co-Simulation" in log.text()
    inst.freeInstance()


# ---- values ----


@pytest.mark.parametrize("name, value", [("F", float("nan")), ("F", float("inf")),
                                         ("m", float("-inf")), ("c", float("nan"))])
def test_non_finite_values_are_rejected_naming_the_variable(fmu, name, value):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    with pytest.raises(FMICallException):
        set_values(inst, {name: value})
    assert f"cannot set {name} to" in log.text() and "must be finite" in log.text()
    inst.freeInstance()


def test_non_finite_input_during_simulation_is_rejected(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst)
    do_step(inst, 0.0, 0.1)
    with pytest.raises(FMICallException):
        set_values(inst, {"F": float("nan")})
    assert "cannot set F to nan" in log.text()
    inst.freeInstance()


def test_unknown_value_reference_and_wrong_type_are_errors(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst)
    getter = inst.getReal if inst.fmi_version == 2 else inst.getFloat64
    with pytest.raises(FMICallException):
        getter([999])
    assert "no variable has the value reference 999" in log.text()
    other = instantiate(fmu, log=log)
    initialize(other)
    int_getter = other.getInteger if other.fmi_version == 2 else other.getInt32
    with pytest.raises(FMICallException):
        int_getter([VR["m"]])
    assert "m (value reference 1) is Real, not Integer" in log.text()
    inst.freeInstance()
    other.freeInstance()


def test_integer_and_boolean_parameters(fmu):
    inst = instantiate(fmu)
    initialize(inst, {"gain": 3, "F": 0.4, "solver.method": 2, "solver.fixedStep": 0.01})
    get_int = inst.getInteger if inst.fmi_version == 2 else inst.getInt32
    assert get_int([VR["gain"], VR["solver.method"], VR["solver.maxSteps"]]) == [3, 2, 100000]
    assert inst.getBoolean([VR["enableInput"]]) == [True]
    rows = run_cs(inst, 2.0, 0.1)
    s, _, _ = oscillator_exact(rows[:, 0], gain=3, F=0.4)
    assert np.abs(rows[:, 1] - s).max() < 1e-8  # RK4 at 10 ms: measured 4e-10
    inst.freeInstance()

    off = instantiate(fmu)
    initialize(off, {"enableInput": False, "F": 0.4})
    rows = run_cs(off, 2.0, 0.1)
    s, _, _ = oscillator_exact(rows[:, 0], enableInput=False, F=0.4)
    assert np.abs(rows[:, 1] - s).max() < 1e-7
    assert off.getBoolean([VR["enableInput"]]) == [False]
    off.freeInstance()


# ---- logging ----


def test_debug_logging_follows_logging_on_and_categories(fmu):
    quiet, chatty = LogCollector(), LogCollector()
    a = instantiate(fmu, log=quiet, logging_on=False)
    initialize(a)
    b = instantiate(fmu, log=chatty, logging_on=True)
    initialize(b)
    assert quiet.records == []
    assert ("logEvents", "initialized at t = 0") in [(c, m) for _, c, m in chatty.records]
    # Switching errors off is honoured too.
    a.setDebugLogging(False, ["logStatusError"])
    with pytest.raises(FMICallException):
        do_step(a, 0.0, -1.0)
    assert quiet.records == []
    a.freeInstance()
    b.freeInstance()


def test_log_all_switches_every_category(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log, logging_on=False)
    inst.setDebugLogging(True, ["logAll"])
    initialize(inst)
    assert "initialized at t = 0" in log.text()  # a logEvents message
    inst.setDebugLogging(False, ["logAll"])
    with pytest.raises(FMICallException):
        do_step(inst, 0.0, -1.0)
    assert "communication step" not in log.text()  # errors were switched off too
    inst.freeInstance()


def test_unknown_log_category_is_a_warning_and_ignored(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    inst.setDebugLogging(True, ["logNoSuchThing"])  # FMPy raises on Error, not on Warning
    assert 'unknown log category "logNoSuchThing" ignored' in log.text()
    initialize(inst, {})  # still usable
    inst.freeInstance()


# ---- directional derivatives ----

UNKNOWNS = ["der(s)", "der(v)", "der(w)", "y_s", "y_v"]
KNOWNS = ["s", "v", "w", "F"]


def jacobian_by_finite_differences(fmu, x, F, t, params):
    """Central differences through ME calls (the fixture is linear, so they
    are exact to round-off)."""
    me = instantiate(fmu, kind="me")
    initialize(me, params)
    me.enterContinuousTimeMode()
    me.setTime(t)
    n = 3

    def evaluate(x_, F_):
        set_values(me, {"F": F_})
        me.setContinuousStates((c_double * n)(*x_), n)
        dx = (c_double * n)()
        (me.getDerivatives if me.fmi_version == 2 else me.getContinuousStateDerivatives)(dx, n)
        return np.array(list(dx) + get_real(me, "y_s", "y_v"))

    delta = 1e-4
    columns = []
    for j in range(4):
        up, down = np.append(x, F).copy(), np.append(x, F).copy()
        up[j] += delta
        down[j] -= delta
        columns.append((evaluate(up[:3], up[3]) - evaluate(down[:3], down[3])) / (2 * delta))
    me.freeInstance()
    return np.array(columns).T


def test_directional_derivatives_match_finite_differences(fmu):
    params = {"m": 2.0, "k": 3.0, "c": 0.7, "d": 0.25, "gain": 3, "F": 0.3}
    inst = instantiate(fmu)
    initialize(inst, params)
    for i in range(10):
        do_step(inst, i * 0.1, 0.1)
    x, F = get_real(inst, "s", "v", "w"), 0.3
    unknowns, knowns = [VR[n] for n in UNKNOWNS], [VR[n] for n in KNOWNS]
    columns = []
    for j in range(len(knowns)):
        seed = [1.0 if i == j else 0.0 for i in range(len(knowns))]
        columns.append(inst.getDirectionalDerivative(unknowns, knowns, seed))
    directional = np.array(columns).T
    expected = jacobian_by_finite_differences(fmu, x, F, 1.0, params)
    assert np.allclose(directional, expected, rtol=0, atol=1e-8)
    # And the closed form of model.c: d der(v)/d s = -k/m, d y_v/d F = d G.
    assert directional[1, 0] == -3.0 / 2.0 and directional[4, 3] == 0.25 * 3
    # A combined seed is the matching combination of columns.
    combined = inst.getDirectionalDerivative(unknowns, knowns, [0.5, -2.0, 0.0, 3.0])
    assert np.allclose(combined, directional @ [0.5, -2.0, 0.0, 3.0], atol=1e-14)
    inst.freeInstance()


def test_adjoint_derivatives_are_the_transpose(fmu3):
    inst = instantiate(fmu3)
    initialize(inst, {"m": 2.0, "k": 3.0, "c": 0.7, "d": 0.25, "F": 0.3})
    unknowns, knowns = [VR[n] for n in UNKNOWNS], [VR[n] for n in KNOWNS]
    J = np.array([inst.getDirectionalDerivative(unknowns, knowns, np.eye(4)[j])
                  for j in range(4)]).T
    for i in range(len(unknowns)):
        row = inst.getAdjointDerivative(unknowns, knowns, np.eye(5)[i], nSensitivity=4)
        assert np.array_equal(row, J[i])
    inst.freeInstance()


def test_directional_derivative_with_parameter_as_known_is_an_error(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst)
    with pytest.raises(FMICallException):
        inst.getDirectionalDerivative([VR["der(v)"], VR["m"]], [VR["k"], VR["s"]], [1.0, 0.0])
    text = log.text()
    assert "m is a parameter; unknown variables must be state derivatives or outputs" in text
    assert "k is a parameter; known variables must be continuous states or inputs" in text
    assert "2 invalid value references" in text
    inst.freeInstance()


# ---- Model Exchange ----


def test_model_exchange_with_cvode_matches_the_closed_form(fmu):
    # FMPy integrates ME with CVode; its own tolerance sets the error.
    result = simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=10.0,
                          relative_tolerance=1e-9, output_interval=0.05,
                          start_values={"F": 0.3}, output=["s", "v", "y_s"])
    s, v, _ = oscillator_exact(result["time"], F=0.3)
    assert np.abs(result["s"] - s).max() < 1e-6
    assert np.abs(result["v"] - v).max() < 1e-6
    assert np.array_equal(result["s"], result["y_s"])


def test_co_simulation_through_simulate_fmu(fmu):
    result = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=10.0,
                          output_interval=0.01, start_values={"F": 0.3}, output=["s", "v"])
    s, v, _ = oscillator_exact(result["time"], F=0.3)
    assert np.abs(result["s"] - s).max() < 1e-9


def test_model_exchange_basics(fmu):
    inst = instantiate(fmu, kind="me")
    initialize(inst, {"F": 0.3})
    nominal = (c_double * 3)()
    inst.getNominalsOfContinuousStates(nominal, 3)
    assert list(nominal) == [1.0, 1.0, 1.0]
    inst.enterContinuousTimeMode()
    enter_event, terminate = inst.completedIntegratorStep()
    assert not enter_event and not terminate
    inst.setTime(2.0)
    dx = (c_double * 3)()
    (inst.getDerivatives if inst.fmi_version == 2 else inst.getContinuousStateDerivatives)(dx, 3)
    assert dx[2] == 2.0  # der(w) = t
    bad = (c_double * 3)(0.0, float("nan"), 0.0)
    with pytest.raises(FMICallException):
        inst.setContinuousStates(bad, 3)
    inst.freeInstance()


def test_model_exchange_event_mode_cycle(fmu):
    inst = instantiate(fmu, kind="me")
    initialize(inst)
    # FMPy returns (newDiscreteStatesNeeded/discreteStatesNeedUpdate, terminateSimulation,
    # nominalsChanged, valuesChanged, nextEventTimeDefined, nextEventTime).
    info = inst.newDiscreteStates() if inst.fmi_version == 2 else inst.updateDiscreteStates()
    assert not any(info[:5])
    inst.enterContinuousTimeMode()
    inst.enterEventMode()
    inst.enterContinuousTimeMode()
    inst.terminate()
    inst.freeInstance()


# ---- life cycle ----


def test_reset_restores_the_start_values(fmu):
    inst = instantiate(fmu)
    initialize(inst, {"F": 0.3, "k": 9.0})
    first = run_cs(inst, 1.0, 0.1)
    inst.reset()
    initialize(inst, {"F": 0.3})
    again = run_cs(inst, 1.0, 0.1)
    fresh = instantiate(fmu)
    initialize(fresh, {"F": 0.3})
    assert np.array_equal(again, run_cs(fresh, 1.0, 0.1))
    assert not np.array_equal(first, again)  # k = 9 was forgotten
    inst.freeInstance()
    fresh.freeInstance()


def rss_kib() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/self/statm")
def test_ten_thousand_instantiate_free_cycles_do_not_grow_memory(fmu2):
    from support.runtime_fixture.fixture_fmu import fmi2_callbacks

    inst = instantiate(fmu2)
    callbacks = fmi2_callbacks(LogCollector())
    instantiate_fn = raw(inst, "fmi2Instantiate",
                         [c_char_p_t(), c_int, c_char_p_t(), c_char_p_t(), c_void_p, c_int, c_int],
                         restype=c_void_p)
    free_fn = raw(inst, "fmi2FreeInstance", [c_void_p], restype=None)
    enter = raw(inst, "fmi2EnterInitializationMode", [c_void_p])

    def cycles(n):
        for _ in range(n):
            c = instantiate_fn(b"loop", 1, TOKEN.encode(), b"", byref(callbacks), 0, 0)
            assert c and enter(c) == OK
            free_fn(c)

    cycles(1000)  # warm up the allocator
    before = rss_kib()
    cycles(10_000)
    growth = rss_kib() - before
    # One leaked 16-byte block per cycle would be 160 KiB.
    assert growth < 100, f"resident memory grew by {growth} KiB"
    inst.freeInstance()


def c_char_p_t():
    from ctypes import c_char_p
    return c_char_p


# ---- functions this FMU does not support: error and a message ----


def test_unsupported_fmi2_functions(fmu2):
    log = LogCollector()
    inst = instantiate(fmu2, log=log)
    initialize(inst)
    set_derivatives = raw(inst, "fmi2SetRealInputDerivatives",
                          [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_int), POINTER(c_double)])
    vr, order, value = (c_uint * 1)(30), (c_int * 1)(1), (c_double * 1)(0.0)
    assert set_derivatives(inst.component, vr, 1, order, value) == ERROR
    assert "fmi2SetRealInputDerivatives is not supported by this FMU" in log.text()
    inst.freeInstance()


def test_fmi2_status_queries(fmu2):
    log = LogCollector()
    inst = instantiate(fmu2, log=log)
    initialize(inst)
    do_step(inst, 0.0, 0.25)
    real_status = raw(inst, "fmi2GetRealStatus", [c_void_p, c_int, POINTER(c_double)])
    value = c_double()
    assert real_status(inst.component, 2, byref(value)) == OK  # fmi2LastSuccessfulTime
    assert value.value == 0.25
    status = raw(inst, "fmi2GetStatus", [c_void_p, c_int, POINTER(c_int)])
    out = c_int()
    assert status(inst.component, 0, byref(out)) == DISCARD  # fmi2DoStepStatus
    inst.freeInstance()


def test_unsupported_fmi3_functions(fmu3):
    log = LogCollector()
    inst = instantiate(fmu3, log=log)
    initialize(inst)
    enter_configuration = raw(inst, "fmi3EnterConfigurationMode", [c_void_p])
    assert enter_configuration(inst.component) == ERROR
    assert "no structural parameters" in log.text()
    other = instantiate(fmu3, log=log)
    get_clock = raw(other, "fmi3GetClock", [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_bool)])
    vr, clocks = (c_uint * 1)(0), (c_bool * 1)()
    initialize(other)
    assert get_clock(other.component, vr, 1, clocks) == ERROR
    assert "the model has no Clock variables" in log.text()
    scheduled = raw(inst, "fmi3InstantiateScheduledExecution", [c_void_p] * 10, restype=c_void_p)
    assert not scheduled(None, None, None, None, None, None, None, None, None, None)
    inst.freeInstance()
    other.freeInstance()


def test_fmi3_scalar_count_mismatch_is_an_error(fmu3):
    log = LogCollector()
    inst = instantiate(fmu3, log=log)
    initialize(inst)
    get = raw(inst, "fmi3GetFloat64",
              [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double), c_size_t])
    vr, values = (c_uint * 1)(10), (c_double * 2)()
    assert get(inst.component, vr, 1, values, 2) == ERROR
    assert "2 values for 1 value references" in log.text()
    inst.freeInstance()


def test_fmi3_co_simulation_with_event_mode(fmu3):
    log = LogCollector()
    inst = instantiate(fmu3, log=log, event_mode_used=True)
    initialize(inst, {"F": 0.3})
    with pytest.raises(FMICallException):  # in event mode until enterStepMode
        do_step(inst, 0.0, 0.1)
    assert "DoStep must not be called in event mode" in log.text()
    inst.freeInstance()

    inst = instantiate(fmu3, event_mode_used=True)
    initialize(inst, {"F": 0.3})
    inst.updateDiscreteStates()
    inst.enterStepMode()
    do_step(inst, 0.0, 0.5)
    inst.enterEventMode()
    inst.updateDiscreteStates()
    inst.enterStepMode()
    do_step(inst, 0.5, 0.5)
    s, _, _ = oscillator_exact(1.0, F=0.3)
    assert get_real(inst, "s")[0] == pytest.approx(s, abs=1e-6)
    inst.freeInstance()
