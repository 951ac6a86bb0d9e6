"""Issue 3 section 3 end to end: the loop, the controllers and the committed FMU."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import support.spec_reference as spec
from softarm.paths import plant_fmu
from softarm.experiments.runner import run_scenario
from softarm.experiments.scenario import Scenario


@pytest.fixture(scope="module", autouse=True)
def need_committed_fmu():
    if not plant_fmu(2).is_file():
        pytest.fail("the committed plant FMU is missing: fmus/fmi2/SoftArm_Plant.fmu")


@pytest.fixture(scope="module")
def sine_runs():
    """Eq. (37) sine, 20 s, 1 kHz, paper gains, both controllers (the paper's Table 1 setting)."""
    return {name: run_scenario(Scenario(controller=name, reference="sine", duration=20.0))[0]
            for name in ("observer", "adaptive")}


def test_sine_rmse_bands_of_table_1(sine_runs):
    obs, ada = (sine_runs[n] for n in ("observer", "adaptive"))
    assert obs.completed and ada.completed and obs.steps == ada.steps == 20000
    # Bands of issue 3 section 3, around Table 1 (paper: 0.0002 and 0.0098 rad).
    assert 0.0001 <= obs.metrics.rmse <= 0.0008
    assert 0.008 <= ada.metrics.rmse <= 0.012
    assert ada.metrics.rmse / obs.metrics.rmse >= 15


def test_zhat_tracks_z_on_the_sine(sine_runs):
    data = sine_runs["observer"].data
    z_scale = np.abs(data["z"]).max()
    # With the exact model and zhat(0) = z(0) = 0, docs/model.md section 2 keeps e at the
    # level of the discretisation error (measured: 9e-6 rad against |z| <= 0.075);
    # the bound is 0.1 % of the Bouc-Wen amplitude.
    assert z_scale > 0.05
    assert np.abs(data["z"] - data["zhat"]).max() < 1e-3 * z_scale
    assert np.all(np.isnan(sine_runs["adaptive"].data["zhat"]))  # the baseline has no observer


@pytest.mark.parametrize("delta", [0.5, 0.75, 1.0, 1.25, 1.5])
@pytest.mark.parametrize("controller", ["observer", "adaptive"])
def test_step_under_bouc_wen_mismatch_has_no_steady_state_error(controller, delta):
    # Paper Fig. 5: plant A, beta, gamma scaled by Delta, controller nominal. At rest
    # the Bouc-Wen terms vanish, so the observer's estimate becomes exact and the
    # error decays (time constant about 1.3 s here); after 20 s it is below 1e-5 rad
    # (2e-5 of the 0.5 rad step), the tolerance stated in the docs.
    p = spec.PAPER
    overrides = {"A": p["A"] * delta, "beta": p["beta"] * delta, "gamma": p["gamma"] * delta}
    result = run_scenario(Scenario(controller=controller, reference="step", duration=20.0,
                                   plant=overrides))[0]
    assert result.completed
    assert np.abs(result.data["error"][-1000:]).max() < 1e-5


def test_closed_loop_agrees_with_continuous_time_resimulation(sine_runs):
    """The FMU loop at 1 kHz against scipy on the continuous closed loop of docs/model.md 1-3.

    Written here from the docs/model.md (plant from tests/support/spec_reference.py, observer eq. 19
    and controller eq. 11 transcribed below); only the zero-order hold differs.
    """
    p = spec.PAPER
    Kc, lam, Lobs, a = 80.0, 12.0, 3000.0, p["alpha"]

    def rhs(t, x):
        q, qd, z, x3 = x
        M, dM, G, K = spec.mass(q, p), spec.mass_dq(q, p), spec.gravity(q, p), spec.stiffness(q, p)
        C = 0.5 * dM * qd
        zhat = x3 - Lobs * (1 - a) * M * qd
        qr, dqr, ddqr = 0.5 * math.sin(t), 0.5 * math.cos(t), -0.5 * math.sin(t)
        r = (dqr - qd) + lam * (qr - q)
        u = a * K * q + (C + p["D"]) * qd + G + (1 - a) * K * zhat + M * (ddqr + lam * (dqr - qd) + Kc * r)
        bw = spec.bouc_wen_rate(qd, zhat, p)
        dx3 = Lobs * (1 - a) * dM * qd**2 + bw + Lobs * (1 - a) * (
            u - a * K * q - (C + p["D"]) * qd - (1 - a) * K * zhat - G)
        return [*spec.rhs(t, (q, qd, z), p, u=u), dx3]

    data = sine_runs["observer"].data
    sol = solve_ivp(rhs, (0.0, 20.0), [0.0, 0.0, 0.0, 0.0], method="DOP853", rtol=1e-10,
                    atol=1e-12, t_eval=data["t"])
    q_ct = sol.y[0]
    rmse_ct = math.sqrt(np.mean((0.5 * np.sin(data["t"]) - q_ct) ** 2))
    # The 1 kHz hold adds an O(dt) error of the same order as the tracking error
    # itself (measured: max |dq| 4.2e-4 rad; RMSE 0.00040 discrete against 0.00027
    # continuous), so agreement is stated as: trajectories within 1e-3 rad, and
    # the discrete RMSE between 1 and 2 times the continuous one.
    assert np.abs(data["q"] - q_ct).max() < 1e-3
    assert 1.0 < sine_runs["observer"].metrics.rmse / rmse_ct < 2.0
