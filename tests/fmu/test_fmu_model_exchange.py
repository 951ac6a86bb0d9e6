"""Model Exchange of the committed FMUs, point by point: the generated right-hand
side, its Jacobian (directional derivatives) and the declared dependencies,
against the independent docs/model.md transcription (tests/support/spec_reference.py)."""

import math
from ctypes import c_double

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

import support.spec_reference as spec
from support.fmu_harness.cosim import model_description, unzipped

VERSIONS = [2, 3]
INPUTS = ("u", "tau_ext", "F_tip_x", "F_tip_y")
# docs/model.md state name -> the Plant's state (modelica/SoftArm/Plant.mo).
STATES = {"q": "segment.q", "qd": "segment.qd", "z": "hysteresis.z"}


class ModelExchange:
    """An initialized ME instance in continuous-time mode."""

    def __init__(self, version, params=None):
        md = model_description(version)
        self.version = version
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        # The state vector is ordered as the Derivatives of the ModelStructure.
        self.state_names = [d.variable.derivative.name for d in md.derivatives]
        self.derivative_vrs = [d.variable.valueReference for d in md.derivatives]
        cls = FMU2Model if version == 2 else FMU3Model
        self.fmu = cls(guid=md.guid, unzipDirectory=unzipped(version),
                       modelIdentifier=md.modelExchange.modelIdentifier, instanceName="me")
        self.fmu.instantiate()
        for name, value in (params or {}).items():
            self._set(name, value)
        if version == 2:
            self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        self.fmu.enterContinuousTimeMode()

    def _set(self, name, value):
        vr, kind = [self.vr[name]], self.types[name]
        if kind == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        elif self.version == 2:
            self.fmu.setReal(vr, [float(value)])
        else:
            self.fmu.setFloat64(vr, [float(value)])

    def derivatives(self, x, inputs):
        """dx/dt in docs/model.md order (q, qd, z) for model-ordered x."""
        by_name = dict(zip(("q", "qd", "z"), x))
        ordered = (c_double * 3)(*[by_name[next(k for k, v in STATES.items() if v == s)]
                                   for s in self.state_names])
        self.fmu.setContinuousStates(ordered, 3)
        for name, value in inputs.items():
            self._set(name, value)
        dx = (c_double * 3)()
        if self.version == 2:
            self.fmu.getDerivatives(dx, 3)
        else:
            self.fmu.getContinuousStateDerivatives(dx, 3)
        got = dict(zip(self.state_names, dx))
        return np.array([got[STATES[n]] for n in ("q", "qd", "z")])

    def jacobian(self):
        """d(dx/dt)/dx at the last point, docs/model.md order, from directional derivatives."""
        cols = []
        for name in ("q", "qd", "z"):
            unknowns = self.derivative_vrs
            column = self.fmu.getDirectionalDerivative(unknowns, [self.vr[STATES[name]]], [1.0])
            got = dict(zip(self.state_names, column))
            cols.append([got[STATES[n]] for n in ("q", "qd", "z")])
        return np.array(cols).T

    def free(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


def sample_points(seed=7, count=150):
    """States and inputs covering both signs, q = 0 and the series switch at |q| = 0.1."""
    rng = np.random.default_rng(seed)
    q = np.concatenate([[0.0, 1e-9, -1e-9, 0.1, -0.1, 0.0999999, 0.1000001, 1e-3],
                        rng.uniform(-2.0, 2.0, count)])
    qd = rng.uniform(-30.0, 30.0, len(q))
    z = rng.uniform(-0.5, 0.5, len(q))
    z[:3] = 0.0
    u = rng.uniform(-3e-3, 3e-3, len(q))
    tau = rng.uniform(-1e-3, 1e-3, len(q))
    fx, fy = rng.uniform(-0.2, 0.2, len(q)), rng.uniform(-0.2, 0.2, len(q))
    return list(zip(q, qd, z, u, tau, fx, fy))


def scale_of_qdd(q, qd, z, inputs, p):
    """Sum of the magnitudes of the moments in dqd/dt, over M: the size
    rounding errors are relative to (the terms may cancel)."""
    jx, jy = spec.tip_jacobian(q, p["L"])
    K = spec.stiffness(q, p)
    terms = [inputs["u"], inputs["tau_ext"], jx * inputs["F_tip_x"], jy * inputs["F_tip_y"],
             p["alpha"] * K * q, (1 - p["alpha"]) * K * z,
             (0.5 * spec.mass_dq(q, p) * qd + p["D"]) * qd, spec.gravity(q, p)]
    return sum(abs(t) for t in terms) / spec.mass(q, p)


def reference_tip_error(q, inputs, p):
    """Bound on the rounding error of spec_reference's tip-force moment over M.

    For |q| >= 1e-4 the reference evaluates the closed forms of Jx and Jy,
    whose numerators cancel: |dJx| <= L*eps*(1 + q^2)/q^2 and
    |dJy| <= 2*L*eps/|q| (the FMU uses series there and is more accurate).
    Below 1e-4 its two-term series are exact to 1e-18 relative.
    """
    if abs(q) < 1e-4:
        return 0.0
    eps, L = np.finfo(float).eps, p["L"]
    d_jx, d_jy = L * eps * (1 + q * q) / (q * q), 2 * L * eps / abs(q)
    return 4 * (abs(inputs["F_tip_x"]) * d_jx + abs(inputs["F_tip_y"]) * d_jy) / spec.mass(q, p)


LITERAL_K = (3e-4, 2e-4, 21e-4, 1e-4, 7.3e-4, 0.2e-4)
"""Positive on [-pi/2, pi/2] (the paper's k is refused with s = q)."""

PARAMETER_SETS = {
    "paper": {},
    "literal stiffness, real n": {"symmetricStiffness": False, "n": 1.5, "alpha": 0.3,
                                  "beta": 0.6, "gamma": 0.1, "A": 0.4, "L": 0.08, "m": 0.01,
                                  **{f"k[{i + 1}]": c for i, c in enumerate(LITERAL_K)}},
}


def spec_parameters(params):
    """docs/model.md parameters (``k`` a 6-tuple) from FMU names (``k[i]``)."""
    p = dict(spec.PAPER, **{k: v for k, v in params.items() if "[" not in k})
    if any(name.startswith("k[") for name in params):
        p["k"] = tuple(params.get(f"k[{i + 1}]", c) for i, c in enumerate(spec.PAPER["k"]))
    return p


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("case", sorted(PARAMETER_SETS))
def test_derivatives_match_the_spec_equations(version, case):
    params = PARAMETER_SETS[case]
    p = spec_parameters(params)
    me = ModelExchange(version, params)
    problems = []
    try:
        for q, qd, z, u, tau, fx, fy in sample_points():
            inputs = {"u": u, "tau_ext": tau, "F_tip_x": fx, "F_tip_y": fy}
            got = me.derivatives((q, qd, z), inputs)
            want = spec.rhs(0.0, (q, qd, z), p, u, tau, (fx, fy))
            # Rounding only: 1e-12 relative to the size of each equation's
            # terms, plus the reference's own cancellation error near q = 0.
            tol = 1e-12 * np.array([abs(qd), scale_of_qdd(q, qd, z, inputs, p),
                                    p["A"] * abs(qd) + (p["beta"] + p["gamma"]) * abs(qd)
                                    * abs(z) ** p["n"]]) + 1e-300
            tol[1] += reference_tip_error(q, inputs, p)
            if not np.all(np.abs(got - want) <= tol):
                problems.append(f"x=({q:.6g}, {qd:.6g}, {z:.6g}): got {got}, want {want}")
    finally:
        me.free()
    assert problems == []


@pytest.mark.parametrize("version", VERSIONS)
def test_directional_derivatives_match_finite_differences(version):
    me = ModelExchange(version)
    p = spec.PAPER
    problems = []
    try:
        for q, qd, z, u, tau, fx, fy in sample_points(seed=11, count=30):
            if abs(abs(q) - 0.1) < 1e-4 or abs(z) < 1e-3:
                continue  # FD across the series switch or the kink of |z|^n
            if abs(q) < 0.05:
                # The reference's closed-form Jx, Jy carry ~L*eps/q^2 of
                # cancellation noise, which finite differences amplify by 1/h.
                fx = fy = 0.0
            inputs = {"u": u, "tau_ext": tau, "F_tip_x": fx, "F_tip_y": fy}
            x = np.array([q, qd, z])
            me.derivatives(x, inputs)
            jac = me.jacobian()
            fd = np.empty((3, 3))
            for j in range(3):
                h = 1e-6 * max(1.0, abs(x[j]))
                e = np.zeros(3)
                e[j] = h
                fd[:, j] = (spec.rhs(0, x + e, p, u, tau, (fx, fy))
                            - spec.rhs(0, x - e, p, u, tau, (fx, fy))) / (2 * h)
            # Central differences: truncation and rounding about 1e-7 relative.
            if not np.allclose(jac, fd, rtol=1e-6, atol=1e-6 * np.max(np.abs(fd))):
                problems.append(f"x={x}: jacobian {jac.tolist()} vs FD {fd.tolist()}")
    finally:
        me.free()
    assert problems == []


@pytest.mark.parametrize("version", VERSIONS)
def test_declared_dependencies_are_those_of_the_equations(version):
    md = model_description(version)
    deps = {d.variable.derivative.name: {v.name for v in (d.dependencies or [])}
            for d in md.derivatives}
    # docs/model.md section 1: dq/dt = qd; dqd/dt depends on everything; dz/dt on qd, z.
    assert deps == {
        "segment.q": {"segment.qd"},
        "segment.qd": {"segment.q", "segment.qd", "hysteresis.z", *INPUTS},
        "hysteresis.z": {"segment.qd", "hysteresis.z"},
    }
    outputs = {o.variable.name: {v.name for v in (o.dependencies or [])} for o in md.outputs}
    assert outputs == {"q": {"segment.q"}, "qd": {"segment.qd"}, "z": {"hysteresis.z"}}


@pytest.mark.parametrize("version", VERSIONS)
def test_non_finite_state_is_rejected(version):
    me = ModelExchange(version)
    try:
        from support.fmu_harness.cosim import FMICallException
        with pytest.raises(FMICallException):
            me.fmu.setContinuousStates((c_double * 3)(0.1, math.nan, 0.0), 3)
    finally:
        me.fmu.freeInstance()
