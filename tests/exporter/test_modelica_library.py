"""Checks of the Modelica library ``modelica/SoftArm``.

rumoca (an independent Modelica compiler) must accept the library and its
examples, its simulations must agree with the independent docs/model.md transcription
in ``spec_reference``, and the library must follow the conventions the issue
asks for (one class per file, package.order, descriptions, Documentation, SI
units on every parameter).
"""

import math
import re
import shutil

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import support.spec_reference as ref
from softarm.paths import LIBRARY_DIR, MODELICA_DIR

rumoca = pytest.importorskip("rumoca")

MODELS = ["SoftArm.Plant", "SoftArm.Examples.OpenLoopStep",
          "SoftArm.Examples.HysteresisLoop", "SoftArm.Components.BoucWen",
          "SoftArm.Components.CurvedSegment",
          "SoftArm.Components.HystereticStiffness",
          "SoftArm.Components.TipForceJacobian"]

# rumoca's own integrator at these settings; the reference runs far tighter.
RUMOCA_TOLERANCES = dict(rtol=1e-10, atol=1e-12)
# Measured: the rumoca-vs-reference error is 2e-9 rad (open loop) and 3e-10 rad
# (hysteresis loop) at RUMOCA_TOLERANCES; 1e-7 leaves a wide margin yet is
# 10x below the 1e-6 accuracy the FMUs are held to.
Q_TOLERANCE = 1e-7


def load(model, source=None):
    """Compile ``model`` from the library, or from ``source`` using the library."""
    session = rumoca.Session(roots=[str(MODELICA_DIR)])
    if source is not None:
        return session.loads(source, model=model)
    return session.load(LIBRARY_DIR / "package.mo", model=model)


def simulate(model, t_end, dt, source=None):
    """Simulate with rumoca; returns (time, {name: values})."""
    result = load(model, source).simulate(
        (0.0, t_end), dt=dt, config=rumoca.SimConfig(**RUMOCA_TOLERANCES))
    data = result.to_dict()
    return np.asarray(data["time"]), {k: np.asarray(v) for k, v in data["data"].items()}


def reference(t, params=ref.PAPER, **inputs):
    """Independent solution of docs/model.md section 1 on the times ``t``."""
    x0 = [params.get("q0", 0.0), 0.0, 0.0]
    sol = solve_ivp(ref.rhs, (0.0, float(t[-1])), x0, method="DOP853",
                    rtol=1e-12, atol=1e-14, dense_output=True,
                    args=(params, inputs.get("u", 0.0), inputs.get("tau_ext", 0.0),
                          inputs.get("f_tip", (0.0, 0.0))))
    assert sol.success, sol.message
    return sol.sol(t)


# --- the library compiles ----------------------------------------------------

@pytest.mark.parametrize("model", MODELS)
def test_rumoca_validates_and_compiles(model):
    diagnostics = rumoca.validate(LIBRARY_DIR / "package.mo", model=model)
    problems = [f"{d.file}:{d.line}: {d.level}: {d.message}" for d in diagnostics
                if str(d.level).lower() in ("error", "warning")]
    assert problems == []
    # validate() alone does not resolve names (it passed a library with an
    # undefined variable); compiling the class does.
    load(model)


def test_compile_check_catches_an_unresolved_name(tmp_path):
    """The compile check above can fail: a typo in a component is reported."""
    broken = tmp_path / "SoftArm"
    shutil.copytree(LIBRARY_DIR, broken)
    path = broken / "Components" / "TipForceJacobian.mo"
    path.write_text(path.read_text().replace("Jy*F_y;", "Jy*F_yy;"))
    session = rumoca.Session(roots=[str(tmp_path)])
    with pytest.raises(rumoca.RumocaError, match="F_yy"):
        session.load(broken / "package.mo", model="SoftArm.Plant")


def test_plant_interface():
    """The Plant's inputs, outputs and states are the FMU interface of the issue."""
    plant = load("SoftArm.Plant")
    assert set(plant.inputs.names) == {"u", "tau_ext", "F_tip_x", "F_tip_y"}
    assert {"q", "qd", "z"} <= set(plant.outputs.names)
    assert len(plant.states.names) == 3
    expected = {"L": 0.056, "m": 0.006, "g": 9.81, "D": 1.91e-5, "alpha": 0.62,
                "A": 0.15, "beta": 0.98, "gamma": 0.25, "n": 3.0,
                "q0": 0.0, "qd0": 0.0, "z0": 0.0}  # docs/model.md section 1
    params = plant.parameters
    for name, value in expected.items():
        assert params[name].value == pytest.approx(value, rel=1e-15), name
    assert params["k"].dims == [6]
    assert "symmetricStiffness" in params.names


# --- simulations agree with the independent docs/model.md transcription ---------------

def test_open_loop_step_matches_reference():
    t, data = simulate("SoftArm.Examples.OpenLoopStep", 20.0, 1e-3)
    x = reference(t, u=1e-3)
    assert np.max(np.abs(data["plant.q"] - x[0])) <= Q_TOLERANCE
    assert np.max(np.abs(data["plant.qd"] - x[1])) <= 100 * Q_TOLERANCE
    assert np.max(np.abs(data["plant.z"] - x[2])) <= Q_TOLERANCE
    # Published behaviour (docs/model.md): peak about 0.770 rad near
    # t = 0.057 s, settling at about 0.5532 rad.
    assert np.max(data["plant.q"]) == pytest.approx(0.770, abs=1e-3)
    assert data["plant.q"][-1] == pytest.approx(0.5532, abs=1e-4)


def test_hysteresis_loop_matches_reference_and_is_a_loop():
    t, data = simulate("SoftArm.Examples.HysteresisLoop", 60.0, 1e-2)
    x = reference(t, u=lambda s: 1.5e-3 * math.sin(2 * math.pi * 0.05 * s))
    q, tau_el = data["plant.q"], data["tau_el"]
    assert np.max(np.abs(q - x[0])) <= Q_TOLERANCE
    # tau_el is the elastic moment alpha*K*q + (1-alpha)*K*z (docs/model.md eq. 1).
    k_ref = np.array([ref.stiffness(s, ref.PAPER) for s in x[0]])
    alpha = ref.PAPER["alpha"]
    assert np.allclose(tau_el, alpha * k_ref * x[0] + (1 - alpha) * k_ref * x[2],
                       rtol=0, atol=1e-10)
    # Over the last full period (40-60 s) the loop of q against tau_el encloses
    # the energy the Bouc-Wen element dissipates, oint tau_el dq > 0. With the
    # identified parameters the loop is thin (|z| stays far below the
    # saturation (A/(beta+gamma))^(1/n), so z is nearly A*q): compare its
    # area with the reference's, which is about 1.2e-7 J.
    last = t >= 40.0
    area = np.trapezoid(tau_el[last], q[last])
    k_last = k_ref[last]
    area_ref = np.trapezoid(alpha * k_last * x[0][last] + (1 - alpha) * k_last * x[2][last],
                            x[0][last])
    assert area_ref > 1e-8
    assert area == pytest.approx(area_ref, rel=1e-3)


LITERAL_K = (3e-4, 2e-4, 21e-4, 1e-4, 7.3e-4, 0.2e-4)
"""A stiffness polynomial positive on [-pi/2, pi/2] (min 2.95e-4 N m/rad at
q = -0.048), so that K at s = q passes the positivity assert; the paper's k
is negative for q < -0.046."""


def test_tip_force_negative_angles_and_literal_stiffness():
    """Tip force, external moment and K at s = q (symmetricStiffness = false),
    swinging through q < 0 and across the series switch at |q| = 0.1."""
    source = """
model TipForceTest "Exercises every input of the Plant"
  SoftArm.Plant plant(symmetricStiffness = false, q0 = -0.3,
    k = {3e-4, 2e-4, 21e-4, 1e-4, 7.3e-4, 0.2e-4});
equation
  plant.u = 1e-3*sin(2*time);
  plant.tau_ext = 2e-4*cos(3*time);
  plant.F_tip_x = 0.05;
  plant.F_tip_y = 0.02;
end TipForceTest;
"""
    t, data = simulate("TipForceTest", 5.0, 1e-2, source=source)
    params = dict(ref.PAPER, symmetricStiffness=False, q0=-0.3, k=LITERAL_K)
    x = reference(t, params, u=lambda s: 1e-3 * math.sin(2 * s),
                  tau_ext=lambda s: 2e-4 * math.cos(3 * s), f_tip=(0.05, 0.02))
    assert np.min(x[0]) < -0.1 < 0.1 < np.max(x[0])
    assert np.max(np.abs(data["plant.q"] - x[0])) <= Q_TOLERANCE
    jx = np.array([ref.tip_jacobian(s, ref.PAPER["L"])[0] for s in data["plant.q"]])
    # The series and closed forms agree to 3e-14 relative at the switch; allow
    # rumoca's own rounding on top.
    assert np.allclose(data["plant.tipForce.Jx"], jx, rtol=1e-12, atol=0)


def test_bouc_wen_real_exponent_is_finite_at_negative_z():
    """n = 0.5 and z swinging negative: sign(z)*|z|^n, never NaN (docs/model.md section 1)."""
    source = """
model BoucWenTest "Bouc-Wen driven by a sine rate, real exponent"
  SoftArm.Components.BoucWen bw(n = 0.5, z0 = -0.01);
equation
  bw.v = cos(time);
end BoucWenTest;
"""
    t, data = simulate("BoucWenTest", 10.0, 1e-2, source=source)
    p = dict(ref.PAPER, n=0.5)
    sol = solve_ivp(lambda s, z: [ref.bouc_wen_rate(math.cos(s), z[0], p)],
                    (0.0, 10.0), [-0.01], method="DOP853", rtol=1e-12, atol=1e-14,
                    dense_output=True)
    z = data["bw.z"]
    assert np.all(np.isfinite(z)) and np.min(z) < 0 < np.max(z)
    assert np.max(np.abs(z - sol.sol(t)[0])) <= Q_TOLERANCE


# --- conventions -------------------------------------------------------------

def library_files():
    return sorted(LIBRARY_DIR.rglob("*.mo"))


def test_package_order_lists_exactly_the_classes_present():
    problems = []
    for order in sorted(LIBRARY_DIR.rglob("package.order")):
        folder = order.parent
        listed = order.read_text().split()
        present = sorted([p.stem for p in folder.glob("*.mo") if p.name != "package.mo"]
                         + [p.name for p in folder.iterdir()
                            if p.is_dir() and (p / "package.mo").exists()])
        if sorted(listed) != present or len(set(listed)) != len(listed):
            problems.append(f"{order.relative_to(LIBRARY_DIR)}: lists {listed}, present {present}")
    folders = {p.parent for p in LIBRARY_DIR.rglob("package.mo")}
    problems += [f"{f.relative_to(LIBRARY_DIR)}: package.mo without package.order"
                 for f in sorted(folders) if not (f / "package.order").exists()]
    assert problems == []


def test_one_documented_class_per_file(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    parser = pytest.importorskip("pymoca.parser")
    problems = []
    for path in library_files():
        rel = path.relative_to(MODELICA_DIR)
        expected = list(rel.parent.parts) + ([] if path.name == "package.mo" else [path.stem])
        tree = parser.parse(path.read_text())
        # Walk the 'within' chain: exactly one class per level, ending in the
        # class named after the file, which holds no nested classes.
        classes, chain = tree.classes, []
        while classes:
            # pymoca adds its built-in types (Real, StateSelect...) at the top.
            user = [n for n in classes if n == "SoftArm" or chain]
            if len(user) != 1:
                problems.append(f"{rel}: {len(user)} classes at level {len(chain)}")
                break
            chain.append(user[0])
            leaf = classes[user[0]]
            classes = leaf.classes
        if chain != expected:
            problems.append(f"{rel}: class {'.'.join(chain)}, expected {'.'.join(expected)}")
        if chain and not leaf.comment.strip():
            problems.append(f"{rel}: class has no description string")
        # pymoca drops annotations of short class definitions, so look at the text.
        if "Documentation(info=" not in path.read_text().replace(" ", ""):
            problems.append(f"{rel}: no Documentation(info=...)")
    assert problems == []


BOOLEAN_PARAMETERS = {"symmetricStiffness", "positiveRise1", "positiveRise2", "positiveFall1",
                      "positiveFall2"}


def test_every_parameter_has_a_description_and_an_si_unit():
    problems = []
    for model in MODELS:
        params = load(model).parameters
        for name in params.names:
            info = params[name]
            if not (info.description or "").strip():
                problems.append(f"{model}.{name}: no description")
            # Boolean parameters carry no unit; every Real one must.
            if name.split(".")[-1] not in BOOLEAN_PARAMETERS and not info.unit:
                problems.append(f"{model}.{name}: no unit")
    assert problems == []


def test_examples_have_experiment_annotations():
    problems = []
    for path in sorted((LIBRARY_DIR / "Examples").glob("*.mo")):
        text = path.read_text().replace(" ", "")
        if path.name != "package.mo":
            for key in ("experiment(StartTime=", "StopTime=", "Tolerance="):
                if key not in text:
                    problems.append(f"{path.name}: no {key}")
    assert problems == []


def test_library_needs_nothing_but_itself():
    """No reference to the Modelica Standard Library outside strings and comments
    (the compile tests above also load with the library as the only root)."""
    code_refs = re.compile(r"\bModelica\.|\bimport\b|\buses\s*\(")
    strings_and_comments = re.compile(r'"(?:\\.|[^"\\])*"|//[^\n]*|/\*.*?\*/', re.S)
    uses = [str(p.relative_to(LIBRARY_DIR)) for p in library_files()
            if code_refs.search(strings_and_comments.sub("", p.read_text()))]
    assert uses == []
