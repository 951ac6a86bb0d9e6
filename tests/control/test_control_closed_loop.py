"""The controllers in closed loop with the true plant of tests/support/spec_reference.py.

The plant is integrated here (RK4 over each sample with the moment held, the
zero-order hold of a 1 kHz controller), the controllers are softarm's.
"""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import support.spec_reference as sr
from softarm.control import AdaptiveController, Measurement, ObserverBasedController
from softarm.model import PlantParameters
from softarm.references import SineReference, StepReference

NOMINAL = PlantParameters.from_mapping(sr.PAPER)


def closed_loop(controller, reference, duration, plant=sr.PAPER):
    """Run controller + plant; return t, q, qd, z, zhat, qr at the sample instants."""
    dt = controller.dt
    x = np.zeros(3)
    rows = []
    for k in range(int(round(duration / dt))):
        t = k * dt
        ref = reference.sample(t)
        u = controller.step(t, Measurement(x[0], x[1]), ref)
        rows.append((t, x[0], x[1], x[2], getattr(controller, "zhat", math.nan), ref.q))
        k1 = sr.rhs(t, x, plant, u)
        k2 = sr.rhs(t, x + 0.5 * dt * k1, plant, u)
        k3 = sr.rhs(t, x + 0.5 * dt * k2, plant, u)
        k4 = sr.rhs(t, x + dt * k3, plant, u)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert np.all(np.isfinite(x)), f"plant state not finite at t = {t}"
    return np.array(rows).T


def rmse(q, qr):
    return math.sqrt(np.mean((qr - q) ** 2))


def test_sine_rmse_matches_the_paper():
    # docs/model.md section 6 / issue 3 section 3: sine of eq. (37), 20 s, 1 kHz. Paper Table 1:
    # 0.0002 (proposed) and 0.0098 (adaptive); a tight re-simulation gives ~0.0003-0.0004 and
    # ~0.0100. Bands from the issue: [0.0001, 0.0008], [0.008, 0.012], ratio >= 15.
    # (Measured here: 0.00040 and 0.01009, ratio 25.)
    _, q, _, z, zhat, qr = closed_loop(ObserverBasedController(NOMINAL), SineReference(), 20.0)
    observer_rmse = rmse(q, qr)
    _, q_a, _, _, _, qr_a = closed_loop(AdaptiveController(NOMINAL), SineReference(), 20.0)
    adaptive_rmse = rmse(q_a, qr_a)
    assert 0.0001 <= observer_rmse <= 0.0008
    assert 0.008 <= adaptive_rmse <= 0.012
    assert adaptive_rmse / observer_rmse >= 15.0
    # And the estimate the controller used tracks the true z (2e-5 rad: the discrete scheme's
    # error with the paper's gains, measured 9e-6; plain forward Euler leaves 4e-4).
    assert np.abs(z - zhat).max() < 2e-5


def continuous_closed_loop(duration, Kc=80.0, lam=12.0, Lobs=3000.0):
    """docs/model.md sections 2-3 in continuous time, written here from the docs/model.md (states q, qd, z, x3hat)."""
    p, a = sr.PAPER, sr.PAPER["alpha"]

    def rhs(t, x):
        q, qd, z, x3hat = x
        qr, dqr, ddqr = 0.5 * math.sin(t), 0.5 * math.cos(t), -0.5 * math.sin(t)
        M, dM, K, G = sr.mass(q, p), sr.mass_dq(q, p), sr.stiffness(q, p), sr.gravity(q, p)
        damping = 0.5 * dM * qd + p["D"]
        zhat = x3hat - Lobs * (1 - a) * M * qd
        r = (dqr - qd) + lam * (qr - q)
        u = (a * K * q + damping * qd + G + (1 - a) * K * zhat
             + M * (ddqr + lam * (dqr - qd) + Kc * r))
        dx3hat = (Lobs * (1 - a) * dM * qd**2 + sr.bouc_wen_rate(qd, zhat, p)
                  + Lobs * (1 - a) * (u - a * K * q - damping * qd - (1 - a) * K * zhat - G))
        return [*sr.rhs(t, (q, qd, z), p, u), dx3hat]

    sol = solve_ivp(rhs, (0.0, duration), [0.0, 0.0, 0.0, 0.0], method="DOP853",
                    rtol=1e-11, atol=1e-14, dense_output=True)
    assert sol.success
    return sol.sol


def test_discrete_controller_converges_to_the_continuous_closed_loop():
    # The discrete controller (1 kHz, held moment) must approach the continuous closed loop of
    # docs/model.md sections 2-3 at first order in dt (the hold delays the moment by dt/2 on average):
    # max |q_discrete - q_continuous| over 3 s of the sine below 1e-3 rad at dt = 1 ms
    # (measured 4.2e-4), |zhat difference| below 2e-4 rad (measured 6.7e-5), and halving dt
    # halves both (ratio within [0.4, 0.6]; measured 0.50 and 0.48).
    duration = 3.0
    continuous = continuous_closed_loop(duration)
    errors = {}
    for dt in (1e-3, 5e-4):
        t, q, qd, z, zhat, _ = closed_loop(ObserverBasedController(NOMINAL, dt=dt),
                                           SineReference(), duration)
        q_c, qd_c, z_c, x3_c = continuous(t)
        zhat_c = x3_c - 3000.0 * (1 - sr.PAPER["alpha"]) * sr.mass(q_c, sr.PAPER) * qd_c
        errors[dt] = (np.abs(q - q_c).max(), np.abs(zhat - zhat_c).max())
    assert errors[1e-3][0] < 1e-3
    assert errors[1e-3][1] < 2e-4
    for which in (0, 1):
        assert 0.4 <= errors[5e-4][which] / errors[1e-3][which] <= 0.6


@pytest.mark.parametrize("delta", [0.5, 1.0, 1.5])
def test_step_under_bouc_wen_mismatch_has_zero_steady_state_error(delta):
    # Paper Fig. 5: the plant's A, beta, gamma scaled by delta, the controller nominal. At rest
    # the Bouc-Wen terms vanish in plant and observer alike, so e decays at
    # Lobs*(1-alpha)^2*K(0.5) ~ 0.84 1/s (docs/model.md section 2) and the error with it: after 10 s the
    # step error must be below 1e-4 rad (measured at most 1.4e-5, at delta = 1.5) and still
    # shrinking.
    p = sr.PAPER
    plant = dict(p, A=p["A"] * delta, beta=p["beta"] * delta, gamma=p["gamma"] * delta)
    t, q, _, z, zhat, qr = closed_loop(ObserverBasedController(NOMINAL), StepReference(0.5),
                                       10.0, plant=plant)
    error = np.abs(qr - q)
    assert error[-1] < 1e-4
    assert error[t >= 9.0].max() < 1e-4
    assert error[-1] < error[np.searchsorted(t, 7.0)]
    assert abs(z[-1] - zhat[-1]) < 1e-4
