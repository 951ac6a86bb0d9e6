"""Co-Simulation of the FMI runtime's embedded integrators, through FMPy.

The fixture (tests/support/runtime_fixture/model.c) is a damped oscillator with a
closed-form solution (``oscillator_exact``), so accuracy is measured against
mathematics, not against another integrator.
"""

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from support.runtime_fixture.fixture_fmu import (LogCollector, do_step, fmu2, fmu3, get_real,  # noqa: F401
                                         initialize, instantiate, oscillator_exact, run_cs,
                                         set_values)

FMUS = ["fmu2", "fmu3"]


@pytest.fixture(params=FMUS)
def fmu(request):
    return request.getfixturevalue(request.param)


def max_errors(rows, **params):
    s, v, w = oscillator_exact(rows[:, 0], **params)
    return (np.abs(rows[:, 1] - s).max(), np.abs(rows[:, 2] - v).max(),
            np.abs(rows[:, 3] - w).max())


@pytest.mark.parametrize("rel_tol", [1e-4, 1e-6, 1e-8, 1e-10])
def test_dopri5_global_error_follows_tolerance(fmu, rel_tol):
    # 20 s with 1 s communication steps, so the integrator chooses its own
    # steps. Measured here: max |s error| = 0.30-0.38 * relTol; the bound
    # 2 * relTol (s and v are O(1)) leaves margin for other compilers.
    inst = instantiate(fmu)
    initialize(inst, {"solver.relTol": rel_tol, "solver.absTol": rel_tol * 1e-2, "F": 0.3})
    rows = run_cs(inst, 20.0, 1.0)
    err_s, err_v, err_w = max_errors(rows, F=0.3)
    assert err_s <= 2.0 * rel_tol
    assert err_v <= 2.0 * rel_tol
    # w' = t is integrated exactly by a 5th order method: only round-off
    # (w reaches 200) remains, which proves every stage gets the right time.
    assert err_w <= 1e-11
    inst.freeInstance()


def test_dopri5_error_shrinks_with_tolerance(fmu2):
    errors = []
    for rel_tol in (1e-4, 1e-10):
        inst = instantiate(fmu2)
        initialize(inst, {"solver.relTol": rel_tol, "solver.absTol": rel_tol * 1e-2, "F": 0.3})
        errors.append(max_errors(run_cs(inst, 20.0, 1.0), F=0.3)[0])
        inst.freeInstance()
    # Six decades of tolerance buy at least five decades of accuracy
    # (measured: 3.3e-5 -> 3.8e-11).
    assert errors[1] < 1e-5 * errors[0]


def test_dopri5_default_settings_at_small_communication_steps(fmu):
    # Default solver settings (relTol 1e-6) and 10 ms steps, as a plant is
    # used in a control loop: measured max error 2.8e-12.
    inst = instantiate(fmu)
    initialize(inst, {"F": -0.2, "s0": 0.3, "v0": 1.0})
    rows = run_cs(inst, 10.0, 0.01)
    err_s, err_v, _ = max_errors(rows, F=-0.2, s0=0.3, v0=1.0)
    assert err_s <= 1e-9 and err_v <= 1e-9
    inst.freeInstance()


@pytest.mark.parametrize("fixed_step", [0.02, 0.01])
def test_rk4_is_fourth_order(fmu, fixed_step):
    def error(h):
        inst = instantiate(fmu)
        initialize(inst, {"solver.method": 2, "solver.fixedStep": h, "F": 0.3})
        e = max_errors(run_cs(inst, 10.0, 0.1), F=0.3)[0]
        inst.freeInstance()
        return e

    # Halving the step divides the error by 2^4 = 16 (measured 16.0).
    ratio = error(fixed_step) / error(fixed_step / 2)
    assert 14.0 < ratio < 18.0


def rk4_reference(x, t0, t1, fixed_step, F=0.3, m=1.0, k=4.0, c=0.4, g=2.0):
    """Classical RK4 of the fixture with the runtime's step sequence: steps of
    ``fixed_step`` from t0, the last one shortened onto t1."""
    def f(t, x):
        return np.array([x[1], (g * F - c * x[1] - k * x[0]) / m, t])

    n = int(np.ceil((t1 - t0) / fixed_step - 1e-9))
    for i in range(n):
        t = t0 + i * fixed_step
        h = (t1 if i == n - 1 else t0 + (i + 1) * fixed_step) - t
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def test_rk4_shortens_the_last_step_onto_the_communication_point(fmu):
    # fixedStep 0.03 does not divide the 0.1 communication step: each doStep
    # takes 0.03, 0.03, 0.03, 0.01. Expected values: an independent RK4 with
    # that step sequence (agreement to round-off, 1e-13).
    inst = instantiate(fmu)
    initialize(inst, {"solver.method": 2, "solver.fixedStep": 0.03, "F": 0.3})
    x = np.array([1.0, 0.0, 0.0])
    for i in range(20):
        t = i * 0.1
        do_step(inst, t, 0.1)
        x = rk4_reference(x, t, t + 0.1, 0.03)
        assert np.allclose(get_real(inst, "s", "v", "w"), x, rtol=0, atol=1e-13)
        assert get_real(inst, "time")[0] == t + 0.1  # exactly the communication point
    inst.freeInstance()


def test_dopri5_reaches_every_communication_point_exactly(fmu):
    inst = instantiate(fmu)
    initialize(inst, {"F": 0.1})
    t, h = 0.0, 0.37
    for _ in range(10):
        do_step(inst, t, h)
        t = t + h
        assert get_real(inst, "time")[0] == t
    inst.freeInstance()


def test_variable_communication_steps_and_start_time(fmu):
    # Starts at t0 = 2 (w = (t^2 - t0^2)/2 checks the start time arrives).
    inst = instantiate(fmu)
    initialize(inst, {"F": 0.3}, start_time=2.0)
    t = 2.0
    for h in (0.001, 0.5, 0.01, 2.0, 0.123):
        do_step(inst, t, h)
        t += h
    s, v, w = oscillator_exact(t, F=0.3, t0=2.0)
    assert np.allclose(get_real(inst, "s", "v", "w"), [s, v, w], rtol=0, atol=2e-6)
    inst.freeInstance()


def test_input_change_between_steps_is_zero_order_hold(fmu):
    # F = 0.3 until t = 1, then -0.5: the exact solution restarts at t = 1
    # from the state reached (closed form of both pieces).
    inst = instantiate(fmu)
    initialize(inst, {"F": 0.3, "solver.relTol": 1e-10, "solver.absTol": 1e-12})
    for i in range(10):
        do_step(inst, i * 0.1, 0.1)
    s1, v1, _ = oscillator_exact(1.0, F=0.3)
    set_values(inst, {"F": -0.5})
    for i in range(10, 30):
        do_step(inst, i * 0.1, 0.1)
    s, v, _ = oscillator_exact(3.0, F=-0.5, s0=s1, v0=v1, t0=1.0)
    assert np.allclose(get_real(inst, "s", "v"), [s, v], rtol=0, atol=1e-9)
    inst.freeInstance()


def test_outputs_include_direct_feedthrough(fmu):
    # y_v = v + d * G * F (model.c), evaluated at the communication point.
    inst = instantiate(fmu)
    initialize(inst, {"F": 0.3, "d": 0.5})
    do_step(inst, 0.0, 0.5)
    s, v = get_real(inst, "s", "v")
    y_s, y_v = get_real(inst, "y_s", "y_v")
    assert y_s == s
    assert y_v == pytest.approx(v + 0.5 * 2 * 0.3, abs=1e-15)
    set_values(inst, {"F": 1.0})  # outputs follow the new input at once
    assert get_real(inst, "y_v")[0] == pytest.approx(v + 0.5 * 2 * 1.0, abs=1e-15)
    inst.freeInstance()


# ---- failures: always an error with a message naming the time, never a hang ----


def failing_instance(fmu, values, t_step=(0.0, 1.0)):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst, values)
    with pytest.raises(FMICallException):
        do_step(inst, *t_step)
    return inst, log


def test_step_size_underflow_is_an_error_with_the_time(fmu):
    # Tolerance 1e-12 needs steps far below hMin = 0.5 s.
    inst, log = failing_instance(
        fmu, {"F": 0.3, "solver.relTol": 1e-12, "solver.absTol": 1e-14, "solver.hMin": 0.5})
    assert "step size underflow at t = 0" in log.text()
    inst.freeInstance()


def test_max_steps_is_an_error_with_the_time(fmu):
    inst, log = failing_instance(
        fmu, {"F": 0.3, "solver.relTol": 1e-10, "solver.maxSteps": 5}, t_step=(0.0, 10.0))
    text = log.text()
    assert "maximum number of internal steps reached at t = " in text
    assert "solver.maxSteps = 5" in text
    inst.freeInstance()


def test_rk4_max_steps_is_an_error(fmu):
    inst, log = failing_instance(
        fmu, {"solver.method": 2, "solver.fixedStep": 1e-3, "solver.maxSteps": 10})
    assert "RK4 needs more internal steps than solver.maxSteps from t = 0" in log.text()
    inst.freeInstance()


def test_overflowing_derivatives_fail_instead_of_returning_nan(fmu):
    # G F = 2e308 overflows to inf: an error naming the time, not a NaN state.
    inst, log = failing_instance(fmu, {"F": 1e308})
    assert "the derivatives are not finite at t = 0" in log.text()
    inst.freeInstance()


def test_overflow_with_rk4_is_an_error(fmu):
    inst, log = failing_instance(fmu, {"F": 1e308, "solver.method": 2})
    assert "the state is not finite after the RK4 step to t = " in log.text()
    inst.freeInstance()


@pytest.mark.parametrize("step", [0.0, -0.1, float("nan"), float("inf")])
def test_bad_communication_step_is_an_error(fmu, step):
    inst, log = failing_instance(fmu, {}, t_step=(0.0, step))
    assert "communication step size must be positive and finite" in log.text()
    inst.freeInstance()


def test_do_step_from_the_wrong_time_is_an_error(fmu):
    inst, log = failing_instance(fmu, {}, t_step=(0.5, 0.1))
    assert "the communication point 0.5 is not the FMU's time 0" in log.text()
    inst.freeInstance()


def test_stepping_past_the_stop_time_is_an_error(fmu):
    log = LogCollector()
    inst = instantiate(fmu, log=log)
    initialize(inst, {}, stop_time=1.0)
    do_step(inst, 0.0, 1.0)  # up to the stop time is fine
    with pytest.raises(FMICallException):
        do_step(inst, 1.0, 0.1)
    assert "past the stop time 1" in log.text()
    inst.freeInstance()


def test_after_an_error_the_instance_is_in_error_mode(fmu):
    inst, log = failing_instance(fmu, {}, t_step=(0.0, -1.0))
    with pytest.raises(FMICallException):
        do_step(inst, 0.0, 0.1)
    assert "must not be called in error mode" in log.text()
    # Reading values for diagnosis is still allowed in error mode.
    assert get_real(inst, "s")[0] == 1.0
    inst.freeInstance()


def test_two_instances_are_independent(fmu):
    a, b = instantiate(fmu, instance_name="a"), instantiate(fmu, instance_name="b")
    initialize(a, {"F": 0.3})
    initialize(b, {"F": -0.7, "k": 9.0, "solver.method": 2})
    for i in range(50):  # interleaved
        do_step(a, i * 0.1, 0.1)
        do_step(b, i * 0.1, 0.1)
    alone = instantiate(fmu, instance_name="alone")
    initialize(alone, {"F": 0.3})
    for i in range(50):
        do_step(alone, i * 0.1, 0.1)
    assert get_real(a, "s", "v", "w") == get_real(alone, "s", "v", "w")  # bit for bit
    s, v, _ = oscillator_exact(5.0, F=-0.7, k=9.0)
    assert np.allclose(get_real(b, "s", "v"), [s, v], atol=1e-6)
    for inst in (a, b, alone):
        inst.freeInstance()


def test_h_max_limits_the_internal_step(fmu):
    # At relTol 1e-3 the integrator takes long steps; capping them at 10 ms
    # must make the result far more accurate (measured 2.0e-4 -> 2.7e-12).
    def error(h_max):
        inst = instantiate(fmu)
        initialize(inst, {"F": 0.3, "solver.relTol": 1e-3, "solver.absTol": 1e-6,
                          "solver.hMax": h_max})
        e = max_errors(run_cs(inst, 10.0, 1.0), F=0.3)[0]
        inst.freeInstance()
        return e

    loose, capped = error(0.0), error(0.01)
    assert capped < 1e-3 * loose


def test_h_init_is_used_and_both_starts_are_accurate(fmu):
    rows = []
    for h_init in (0.0, 1e-5):
        inst = instantiate(fmu)
        initialize(inst, {"F": 0.3, "solver.hInit": h_init})
        rows.append(run_cs(inst, 2.0, 1.0))
        inst.freeInstance()
    # A different first step gives a different step sequence (results differ
    # in the last digits), each within the tolerance of the closed form.
    assert not np.array_equal(rows[0], rows[1])
    for r in rows:
        assert max_errors(r, F=0.3)[0] < 2e-6
