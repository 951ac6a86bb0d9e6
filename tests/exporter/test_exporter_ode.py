"""The explicit ODE the back end derives, evaluated numerically.

Expected values are worked out by hand from the MiniLib equations (quoted in
each test); the ODE is evaluated through CasADi functions of (t, x, u, p).
"""

import casadi as ca
import numpy as np
import pytest

from support.exporter_models import MINILIB, pymoca_cache  # noqa: F401  (autouse fixture)
from softarm.exporter import load, to_ode


def _ode(model):
    return to_ode(load(MINILIB, f"MiniLib.{model}"))


def _functions(ode):
    args = [ode.t, ode.x, ode.u, ode.p]
    return (ca.Function("f", args, [ode.xdot]), ca.Function("g", args, [ode.y]),
            ca.Function("x0", [ode.p], [ode.x0]))


def test_linear_loop_is_solved_exactly():
    ode = _ode("LinearLoop")
    f, g, _ = _functions(ode)
    a, x, u = 2.0, 0.7, -0.3
    # v1 + a v2 = x, a v1 - v2 = u  =>  v1 = (x + a u)/(1 + a^2), v2 = (a x - u)/(1 + a^2)
    assert float(f(0, x, u, a)) == pytest.approx(-(x + a * u) / (1 + a * a), rel=1e-15)
    assert float(g(0, x, u, a)) == pytest.approx((a * x - u) / (1 + a * a), rel=1e-15)


def test_oscillator_ode_jacobians_and_parameters():
    ode = _ode("Oscillator")
    assert [v.name for v in ode.parameters] == ["J", "d", "k[1]", "k[2]", "q0", "useAbs"]
    assert [v.name for v in ode.states] == ["inertia.q", "inertia.w"]
    f, _, x0 = _functions(ode)
    J, d, k1, k2, q0 = 2.0, 0.5, 4.0, 1.0, 0.1
    q, w, u = -0.3, 0.2, 0.05
    for use_abs in (1.0, 0.0):
        p = [J, d, k1, k2, q0, use_abs]
        s = abs(q) if use_abs else q
        # J der(w) = u - (k1 + k2 s) q - d w,  der(q) = w
        expected = [w, (u - (k1 + k2 * s) * q - d * w) / J]
        assert np.allclose(np.array(f(0, [q, w], u, p)).ravel(), expected, rtol=1e-15)
    assert np.array(x0([J, d, k1, k2, q0, 1.0])).ravel().tolist() == [q0, 0.0]
    a, b, c, dd = (np.array(ca.Function("j", [ode.t, ode.x, ode.u, ode.p], [m])(
        0, [q, w], u, [J, d, k1, k2, q0, 1.0])) for m in ode.jacobians())
    # A = [[0, 1], [-(k1 + 2 k2 |q|)/J, -d/J]] (d/dq of (k1 + k2|q|) q, q < 0), B = [0, 1/J]
    assert np.allclose(a, [[0, 1], [-(k1 + 2 * k2 * abs(q)) / J, -d / J]], rtol=1e-15)
    assert np.allclose(b.ravel(), [0, 1 / J]) and np.allclose(c, np.eye(2))
    assert np.allclose(dd, 0)


def test_parameter_checks_from_asserts():
    ode = _ode("Oscillator")
    checks = ca.Function("c", [ode.p], [ode.checks])
    assert ode.check_messages == ["J must be > 0", "d must be >= 0"]
    # J > 0 and d >= 0: (1, 0) holds both, (0, -1) neither.
    assert np.array(checks([1.0, 0.0, 4, 0, 0, 1])).ravel().tolist() == [1.0, 1.0]
    assert np.array(checks([0.0, -1.0, 4, 0, 0, 1])).ravel().tolist() == [0.0, 0.0]


def test_initial_equation_gives_x0():
    ode = _ode("InitialEquation")
    _, _, x0 = _functions(ode)
    assert float(x0(1.25)) == 2.5  # initial equation x = 2*c


def test_array_states_with_each_modifiers():
    ode = _ode("ArrayStates")
    assert [v.name for v in ode.states] == ["w[1]", "w[2]", "x[1]", "x[2]"]
    f, g, x0 = _functions(ode)
    p = [1.5, 2.5, 3.0]  # a[1], a[2], w0
    # each start = 1 for x, each start = w0 for w; der(x[i]) = -a[i] x[i]; der(w[i]) = -w[i]
    assert np.array(x0(p)).ravel().tolist() == [3.0, 3.0, 1.0, 1.0]
    x = [0.1, 0.2, 0.3, 0.4]
    assert np.allclose(np.array(f(0, x, [], p)).ravel(), [-0.1, -0.2, -0.45, -1.0], rtol=1e-15)
    assert float(g(0, x, [], p)) == pytest.approx(0.7, rel=1e-15)


def _plant_parameters(ode, overrides):
    from support import spec_reference
    values = dict(spec_reference.PAPER, **overrides)
    p = []
    for v in ode.parameters:
        if v.name.startswith("k["):
            p.append(values["k"][int(v.name[2:-1]) - 1])
        elif v.name in values:
            p.append(float(values[v.name]))
        else:
            p.append(0.0)  # q0, qd0, z0
    return values, p


@pytest.mark.parametrize("overrides", [{}, {"symmetricStiffness": False}, {"n": 1.5}])
def test_plant_rhs_matches_spec_transcription(overrides):
    """The exported SoftArm.Plant right-hand side is docs/model.md section 1.

    Expected values: tests/support/spec_reference.py, written from the docs/model.md without
    the exporter. The library switches the tip-force Jacobian to its series at
    |q| < 0.1 and the reference at |q| < 1e-4; both are accurate to ~1e-14.
    """
    from support import spec_reference
    from softarm import paths
    ode = to_ode(load(paths.LIBRARY_DIR, "SoftArm.Plant", state_events="continuous"))
    assert [v.name for v in ode.states] == ["hysteresis.z", "segment.q", "segment.qd"]
    assert [v.name for v in ode.inputs] == ["F_tip_x", "F_tip_y", "tau_ext", "u"]
    assert [v.name for v in ode.outputs] == ["q", "qd", "z"]
    values, p = _plant_parameters(ode, overrides)
    f, g, x0 = _functions(ode)
    rng = np.random.default_rng(7)
    for _ in range(200):
        q, qd, z = rng.uniform(-1.2, 1.2), rng.uniform(-3, 3), rng.uniform(-0.4, 0.4)
        u, tau, fx, fy = rng.uniform(-3e-3, 3e-3, size=4) * [1, 1, 0.1, 0.1]
        got = np.array(f(0, [z, q, qd], [fx, fy, tau, u], p)).ravel()
        expected = spec_reference.rhs(0, [q, qd, z], values, u=u, tau_ext=tau, f_tip=(fx, fy))
        assert np.allclose([got[1], got[2], got[0]], expected, rtol=1e-10, atol=1e-12)
        assert np.array(g(0, [z, q, qd], [fx, fy, tau, u], p)).ravel().tolist() == [q, qd, z]
    assert np.array(x0(p)).ravel().tolist() == [0.0, 0.0, 0.0]


def test_example_with_time_and_constants():
    """SoftArm.Examples.HysteresisLoop: u = uAmplitude*sin(2*pi*f*time) inside the ODE.

    Expected: tests/support/spec_reference.py with the same u(t) (docs/model.md section 1).
    """
    import math

    from support import spec_reference
    from softarm import paths
    ode = to_ode(load(paths.LIBRARY_DIR, "SoftArm.Examples.HysteresisLoop",
                      state_events="continuous"))
    assert ode.u.numel() == 0 and [v.name for v in ode.states] == [
        "plant.hysteresis.z", "plant.segment.q", "plant.segment.qd"]
    names = [v.name for v in ode.parameters]
    values = dict(spec_reference.PAPER)
    p = []
    for name in names:
        key = name.removeprefix("plant.")
        if key.startswith("k["):
            p.append(values["k"][int(key[2:-1]) - 1])
        else:
            p.append(float({"uAmplitude": 1.5e-3, "f": 0.05}.get(key, values.get(key, 0.0))))
    f = ca.Function("f", [ode.t, ode.x, ode.u, ode.p], [ode.xdot])
    for t in (0.0, 3.7, 12.5, 41.0):
        x = [0.05, 0.3, -0.2]  # z, q, qd
        u = 1.5e-3 * math.sin(2 * math.pi * 0.05 * t)
        expected = spec_reference.rhs(t, [x[1], x[2], x[0]], values, u=u)
        got = np.array(f(t, x, [], p)).ravel()
        assert np.allclose([got[1], got[2], got[0]], expected, rtol=1e-10, atol=1e-12)
