"""Velocity estimators against alpha-beta and Kalman filter theory."""

import numpy as np
import pytest
from scipy import linalg

from softarm.rig.velocity import (AlphaBetaFilter, KalmanVelocityFilter, alpha_beta_noise_ratios,
                                  alpha_beta_poles, alpha_beta_problems, make_estimator)

T = 0.025  # Aurora frame period [s]


def test_ramp_is_tracked_with_zero_steady_state_error():
    # A constant-velocity input is in the alpha-beta filter's model: the error decays
    # geometrically with the poles (|z| < 1), so after 400 frames it is at rounding level.
    f = AlphaBetaFilter(0.5, 0.1)
    f.reset(0.0, 0.0)
    for k in range(1, 400):
        est = f.update(k * T, 0.3 * k * T)
    assert est.q == pytest.approx(0.3 * 399 * T, abs=1e-9)
    assert est.qd == pytest.approx(0.3, abs=1e-9)
    # Between frames the filter predicts along the ramp.
    assert f.predict(399 * T + 0.01).q == pytest.approx(0.3 * (399 * T + 0.01), abs=1e-9)


def test_step_response_follows_the_characteristic_recurrence():
    # Prediction error e_k = z_k - q_pred,k for a unit step obeys
    # e_{k+2} = (2 - a - b) e_{k+1} - (1 - a) e_k (characteristic polynomial of the filter).
    a, b = 0.5, 0.1
    f = AlphaBetaFilter(a, b)
    f.reset(0.0, 0.0)
    errors = []
    for k in range(1, 40):
        errors.append(1.0 - f.predict(k * T).q)
        f.update(k * T, 1.0)
    e = np.array(errors)
    assert e[0] == 1.0
    # By hand: after the first update q = a and qd = b / T, so the prediction one frame
    # later is a + b.
    assert e[1] == pytest.approx(1.0 - a - b, abs=1e-14)
    np.testing.assert_allclose(e[2:], (2 - a - b) * e[1:-1] - (1 - a) * e[:-2], atol=1e-13)
    # ...and decays like the largest pole.
    assert max(abs(alpha_beta_poles(a, b))) < 1.0


def test_noise_variance_matches_theory_and_the_lyapunov_equation():
    a, b, sigma = 0.5, 0.1, 0.035
    pos_ratio, vel_ratio = alpha_beta_noise_ratios(a, b, T)
    # Independent check of the closed forms: steady-state covariance of the error
    # x_{k+1} = (I - K H) F x_k + K v_k from the discrete Lyapunov equation.
    F = np.array([[1.0, T], [0.0, 1.0]])
    K = np.array([[a], [b / T]])
    A = (np.eye(2) - K @ np.array([[1.0, 0.0]])) @ F
    P = linalg.solve_discrete_lyapunov(A, K @ K.T)
    assert P[0, 0] == pytest.approx(pos_ratio, rel=1e-12)
    assert P[1, 1] == pytest.approx(vel_ratio, rel=1e-12)
    # Monte Carlo on a ramp with white noise: 40000 frames, the sample variance of a
    # correlated series is good to a few percent; 6 % tolerance.
    rng = np.random.default_rng(1)
    f = AlphaBetaFilter(a, b)
    f.reset(0.0, 0.0, 0.2)
    n = 40000
    times = np.arange(1, n + 1) * T
    noise = rng.normal(0.0, sigma, n)
    est = np.array([f.update(t, 0.2 * t + w) for t, w in zip(times, noise)])
    q_err = est[1000:, 0] - 0.2 * times[1000:]
    qd_err = est[1000:, 1] - 0.2
    assert np.var(q_err) / sigma ** 2 == pytest.approx(pos_ratio, rel=0.06)
    assert np.var(qd_err) / sigma ** 2 == pytest.approx(vel_ratio, rel=0.06)
    # The documented default: about 0.17 rad/s velocity noise at the Aurora's 0.035 rad.
    assert sigma * np.sqrt(vel_ratio) == pytest.approx(0.164, abs=0.002)


def test_kalman_steady_state_gain_solves_the_riccati_equation():
    accel, sigma = 50.0, 0.035
    f = KalmanVelocityFilter(accel, sigma)
    f.reset(0.0, 0.0)
    for k in range(1, 400):
        f.update(k * T, 0.0)
    F = np.array([[1.0, T], [0.0, 1.0]])
    Q = accel * np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])
    H = np.array([[1.0, 0.0]])
    # Predicted covariance: DARE of the dual (estimation) problem.
    P_pred = linalg.solve_discrete_are(F.T, H.T, Q, np.array([[sigma ** 2]]))
    K = P_pred @ H.T / (P_pred[0, 0] + sigma ** 2)
    P_upd = (np.eye(2) - K @ H) @ P_pred
    np.testing.assert_allclose(f.covariance, P_upd, rtol=1e-8)


def test_kalman_error_matches_its_covariance_on_its_own_model():
    # Truth drawn from the filter's model (white acceleration, exact discretisation
    # with covariance Q) plus white measurement noise: the estimation error must have
    # zero mean and the covariance the filter reports (sample variances to 8 %).
    accel, sigma = 50.0, 0.035
    rng = np.random.default_rng(2)
    Q = accel * np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])
    F = np.array([[1.0, T], [0.0, 1.0]])
    f = KalmanVelocityFilter(accel, sigma)
    f.reset(0.0, 0.0)
    n = 20000
    truth = np.zeros(2)
    errors = []
    process = rng.multivariate_normal([0.0, 0.0], Q, n)
    for k in range(n):
        truth = F @ truth + process[k]
        est = f.update((k + 1) * T, truth[0] + rng.normal(0.0, sigma))
        errors.append((est.q - truth[0], est.qd - truth[1]))
    err = np.array(errors[500:])
    P = f.covariance
    assert abs(err[:, 0].mean()) < 0.1 * np.sqrt(P[0, 0])
    assert np.var(err[:, 0]) == pytest.approx(P[0, 0], rel=0.08)
    assert np.var(err[:, 1]) == pytest.approx(P[1, 1], rel=0.08)


def test_kalman_copes_with_a_dropped_frame():
    # With a frame missing the interval is 2T; the filter must stay on a noiseless ramp.
    f = KalmanVelocityFilter()
    f.reset(0.0, 0.0, 1.0)
    for k in [1, 2, 3, 5, 6, 9, 10] + list(range(11, 200)):
        est = f.update(k * T, 1.0 * k * T)
    assert est.qd == pytest.approx(1.0, abs=1e-6)


def test_validation_and_factory():
    assert alpha_beta_problems(0.5, 0.1) == []
    assert len(alpha_beta_problems(0.0, -1.0)) == 2
    assert "stability" in alpha_beta_problems(1.9, 0.5)[0]
    with pytest.raises(ValueError, match="alpha must be"):
        AlphaBetaFilter(float("nan"), 0.1)
    with pytest.raises(ValueError, match="measurement_noise"):
        KalmanVelocityFilter(1.0, 0.0)
    with pytest.raises(RuntimeError, match="reset"):
        AlphaBetaFilter().predict(0.0)
    f = AlphaBetaFilter()
    f.reset(1.0, 0.0)
    with pytest.raises(ValueError, match="not after"):
        f.update(1.0, 0.0)
    assert isinstance(make_estimator("kalman"), KalmanVelocityFilter)
    assert isinstance(make_estimator("alpha_beta", alpha=0.3, beta=0.05), AlphaBetaFilter)
    with pytest.raises(ValueError, match="unknown"):
        make_estimator("median")
