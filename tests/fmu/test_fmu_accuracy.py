"""Accuracy of the committed FMUs against an independent solution of docs/model.md section 1.

The reference is tests/support/spec_reference.py integrated by scipy (DOP853, rtol
1e-11) with the inputs held over each communication step, as a
Co-Simulation master applies them. Tolerances are the issue's (max |q error|
<= 1e-6 rad with the FMU's default solver settings) unless stated.
"""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu

import support.spec_reference as spec
from support.fmu_harness.cosim import require_fmu, simulate, sine
from support.fmu_harness.reference import zoh_solution

VERSIONS = [2, 3]
Q_TOL = 1e-6      # issue 2 section 4
QD_TOL = 1e-5     # qd is about 30x faster than q in the transient (peak 25 rad/s)
Z_TOL = 1e-6


def max_errors(result, x):
    return {name: float(np.max(np.abs(result[name] - x[:, j])))
            for j, name in enumerate(("q", "qd", "z"))}


@pytest.fixture(scope="module", params=VERSIONS)
def open_loop(request):
    """Open loop from rest, u = 1e-3 N.m for 20 s, 1 ms communication step."""
    return request.param, simulate(request.param, 20.0, 1e-3, inputs={"u": 1e-3})


def test_open_loop_matches_reference(open_loop):
    version, result = open_loop
    errors = max_errors(result, zoh_solution(result["time"], u=1e-3))
    assert errors["q"] <= Q_TOL and errors["z"] <= Z_TOL and errors["qd"] <= QD_TOL, errors


def test_open_loop_published_behaviour(open_loop):
    # docs/model.md: q peaks at about 0.770 rad (t = 0.057 s), settles at 0.5532 rad.
    version, result = open_loop
    q = result["q"]
    assert np.max(q) == pytest.approx(0.770, abs=1e-3)
    assert result["time"][np.argmax(q)] == pytest.approx(0.057, abs=2e-3)
    assert q[-1] == pytest.approx(0.5532, abs=1e-4)
    assert np.max(np.abs(q[-1000:] - q[-1])) < 1e-4  # settled over the last second


@pytest.mark.parametrize("version", VERSIONS)
def test_sinusoidal_moment_matches_reference(version):
    u = sine(1.5e-3, 0.5)
    result = simulate(version, 10.0, 1e-2, inputs={"u": u})
    errors = max_errors(result, zoh_solution(result["time"], u=u))
    assert np.ptp(result["q"]) > 1.0  # a real swing, both directions
    assert errors["q"] <= Q_TOL and errors["z"] <= Z_TOL and errors["qd"] <= QD_TOL, errors


@pytest.mark.parametrize("version", VERSIONS)
def test_every_input_and_changed_parameters_match_reference(version):
    """Tip force, external moment, literal stiffness (K at s = q), q0 < 0 and
    changed Bouc-Wen parameters with a real exponent."""
    # A stiffness positive on [-pi/2, pi/2] (the paper's is negative for q < -0.046
    # and is refused with s = q by the positivity check).
    stiffness = (3e-4, 2e-4, 21e-4, 1e-4, 7.3e-4, 0.2e-4)
    params = {"symmetricStiffness": False, "q0": -0.3, "n": 1.5, "beta": 0.7,
              "gamma": 0.2, "A": 0.3, "alpha": 0.5, "D": 3e-5,
              **{f"k[{i + 1}]": c for i, c in enumerate(stiffness)}}
    ref_params = dict(spec.PAPER, k=stiffness,
                      **{k: v for k, v in params.items() if k != "q0" and "[" not in k})
    u = lambda t: 1e-3 * math.sin(2 * t)
    tau = lambda t: 2e-4 * math.cos(3 * t)
    inputs = {"u": u, "tau_ext": tau, "F_tip_x": 0.05, "F_tip_y": 0.02}
    result = simulate(version, 5.0, 1e-2, inputs=inputs, params=params)
    x = zoh_solution(result["time"], ref_params, u=u, tau_ext=tau, f_tip=(0.05, 0.02),
                     x0=(-0.3, 0.0, 0.0))
    errors = max_errors(result, x)
    assert np.min(x[:, 0]) < -0.1 < 0.1 < np.max(x[:, 0])  # both sides of the series switch
    assert errors["q"] <= Q_TOL and errors["z"] <= Z_TOL and errors["qd"] <= QD_TOL, errors


@pytest.mark.parametrize("version", VERSIONS)
def test_rk4_option_matches_reference(version):
    # TOOLCHAIN.md measured 2.3e-7 rad for RK4 at 1 ms on this open loop.
    params = {"solver.method": 2, "solver.fixedStep": 1e-3}
    result = simulate(version, 20.0, 1e-2, inputs={"u": 1e-3}, params=params)
    errors = max_errors(result, zoh_solution(result["time"], u=1e-3))
    assert errors["q"] <= Q_TOL, errors


def test_fmi2_and_fmi3_agree():
    # One runtime and one generated model for both: the same arithmetic.
    u = sine(1.5e-3, 0.5)
    r2, r3 = (simulate(v, 5.0, 1e-2, inputs={"u": u}) for v in VERSIONS)
    for name in ("q", "qd", "z"):
        assert np.max(np.abs(r2[name] - r3[name])) <= 1e-14, name


@pytest.mark.parametrize("version", VERSIONS)
def test_model_exchange_with_cvode_matches_co_simulation(version):
    cs = simulate(version, 20.0, 1e-3, inputs={"u": 1e-3})
    me = simulate_fmu(str(require_fmu(version)), fmi_type="ModelExchange", solver="CVode",
                      relative_tolerance=1e-10, output_interval=1e-3, stop_time=20.0,
                      start_values={"u": 1e-3}, output=["q", "qd", "z"])
    assert len(me) == len(cs["time"]) and np.allclose(me["time"], cs["time"], atol=1e-9)
    # CVode (BDF, rtol 1e-10, atol 1e-10*nominal) and the embedded DOPRI5 are
    # independent integrators; each is within 1e-6 of the reference.
    assert np.max(np.abs(me["q"] - cs["q"])) <= 2 * Q_TOL
    assert np.max(np.abs(me["z"] - cs["z"])) <= 2 * Z_TOL


def test_rumoca_simulation_of_the_example_agrees_with_the_fmu():
    rumoca = pytest.importorskip("rumoca")
    from softarm.paths import LIBRARY_DIR, MODELICA_DIR
    session = rumoca.Session(roots=[str(MODELICA_DIR)])
    model = session.load(LIBRARY_DIR / "package.mo", model="SoftArm.Examples.OpenLoopStep")
    run = model.simulate((0.0, 20.0), dt=1e-3, config=rumoca.SimConfig(rtol=1e-10, atol=1e-12))
    data = run.to_dict()
    fmu = simulate(2, 20.0, 1e-3, inputs={"u": 1e-3})
    q_rumoca = np.interp(fmu["time"], np.asarray(data["time"]),
                         np.asarray(data["data"]["plant.q"]))
    # rumoca at rtol 1e-10 is within 2e-9 rad of the reference
    # (test_modelica_library), so the FMU's own error dominates.
    assert np.max(np.abs(q_rumoca - fmu["q"])) <= Q_TOL


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("n", [0.5, 1.0])
def test_other_bouc_wen_exponents_match_reference(version, n):
    """n = 1 (the paper's eq. 4 case) and a real n < 1, which is not Lipschitz
    at z = 0 (sign(z)*|z|^n must stay finite there)."""
    u = sine(1.5e-3, 0.5)
    result = simulate(version, 10.0, 1e-2, inputs={"u": u}, params={"n": n})
    errors = max_errors(result, zoh_solution(result["time"], dict(spec.PAPER, n=n), u=u))
    assert errors["q"] <= Q_TOL and errors["z"] <= Z_TOL and errors["qd"] <= QD_TOL, errors


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("n", [1.0, 3.0])
def test_bouc_wen_state_stays_within_its_bound(version, n):
    """docs/model.md section 1: with beta > gamma, |z| <= (A/(beta+gamma))^(1/n) when it
    starts inside. A large A drives z close to the bound (60-80 % of it)."""
    params = {"A": 1.0, "beta": 2.0, "gamma": 0.5, "n": n}
    u = sine(2e-3, 0.5)
    result = simulate(version, 10.0, 1e-2, inputs={"u": u}, params=params)
    bound = (params["A"] / (params["beta"] + params["gamma"])) ** (1 / n)
    z_max = np.max(np.abs(result["z"]))
    assert 0.5 * bound < z_max <= bound
    x = zoh_solution(result["time"], dict(spec.PAPER, **params), u=u)
    assert max_errors(result, x)["q"] <= Q_TOL
