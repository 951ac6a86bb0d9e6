"""The two controllers, one sample at a time, against docs/model.md sections 3-4 written out here."""

import math

import pytest

import support.spec_reference as sr
from softarm.control import (EXPERIMENT_GAMMA, AdaptiveController, Controller, Measurement,
                             ObserverBasedController, ReferenceSample, make_controller)
from softarm.model import PlantParameters

NOMINAL = PlantParameters.from_mapping(sr.PAPER)
P = sr.PAPER
SAMPLES = [(Measurement(0.3, 0.2), ReferenceSample(0.31, 0.25, -0.1)),
           (Measurement(-0.2, -0.4), ReferenceSample(-0.18, -0.3, 0.05)),
           (Measurement(0.0, 0.0), ReferenceSample(0.5, 0.0, 0.0))]


def test_both_satisfy_the_controller_protocol():
    for controller in (ObserverBasedController(NOMINAL), AdaptiveController(NOMINAL)):
        assert isinstance(controller, Controller)
        assert controller.dt == 1e-3


@pytest.mark.parametrize("measurement, reference", SAMPLES)
def test_observer_based_first_step_is_eq_11(measurement, reference):
    # Expected: eq. (11) (docs/model.md section 3) with zhat = 0 at the first sample (x3hat(0) = eta(0)).
    q, qd = measurement
    Kc, lam, a = 80.0, 12.0, P["alpha"]
    r = (reference.dq - qd) + lam * (reference.q - q)
    M, K = sr.mass(q, P), sr.stiffness(q, P)
    expected = (a * K * q + (0.5 * sr.mass_dq(q, P) * qd + P["D"]) * qd + sr.gravity(q, P)
                + M * (reference.ddq + lam * (reference.dq - qd) + Kc * r))
    controller = ObserverBasedController(NOMINAL)
    assert controller.step(0.0, measurement, reference) == pytest.approx(expected, rel=1e-12)
    assert controller.zhat == 0.0


def test_observer_based_uses_the_observers_estimate():
    # Expected: u changes by (1-alpha)*K(q)*zhat when zhat is not zero (eq. 11); the second
    # sample's zhat comes from the composed observer.
    controller = ObserverBasedController(NOMINAL, Kc=50.0, lam=10.0, Lobs=5000.0)
    first, second = SAMPLES[0], SAMPLES[1]
    controller.step(0.0, *first)
    u = controller.step(1e-3, *second)
    zhat = controller.zhat
    assert zhat != 0.0 and zhat == controller.observer.zhat
    fresh = ObserverBasedController(NOMINAL, Kc=50.0, lam=10.0, Lobs=5000.0)
    u_without = fresh.step(0.0, *second)  # same sample with zhat = 0
    q = second[0].q
    assert u - u_without == pytest.approx((1 - P["alpha"]) * sr.stiffness(q, P) * zhat, rel=1e-9)
    assert controller.gains == dict(Kc=50.0, lam=10.0, Lobs=5000.0)


def test_reset_repeats_the_run():
    # After reset() the same inputs must give exactly the same outputs.
    for controller in (ObserverBasedController(NOMINAL), AdaptiveController(NOMINAL)):
        first = [controller.step(k * 1e-3, m, r) for k, (m, r) in enumerate(SAMPLES)]
        controller.reset()
        again = [controller.step(k * 1e-3, m, r) for k, (m, r) in enumerate(SAMPLES)]
        assert first == again


@pytest.mark.parametrize("gamma", [200.0, EXPERIMENT_GAMMA, "experiment"])
def test_adaptive_step_and_update_are_eqs_33_to_36(gamma):
    # Expected: eqs. (33)-(36) (docs/model.md section 4) for two samples, with theta_hat(0) = 0 and the
    # documented forward-Euler update theta += dt*Gamma^-1*Y*r.
    dt, F, lam = 1e-3, 0.00015, 7.0
    diagonal = (gamma,) * 6 if isinstance(gamma, float) else EXPERIMENT_GAMMA
    controller = AdaptiveController(NOMINAL, dt=dt, Gamma=gamma)
    theta = [0.0] * 6
    for measurement, reference in SAMPLES[:2]:
        q, qd = measurement
        nu = reference.dq + lam * (reference.q - q)
        acc = reference.ddq + lam * (reference.dq - qd)
        r = nu - qd
        Y = [q**i for i in range(6)]
        expected = (sr.mass(q, P) * acc + (0.5 * sr.mass_dq(q, P) * qd + P["D"]) * nu
                    + sr.gravity(q, P) + F * r + sum(y * th for y, th in zip(Y, theta)))
        assert controller.step(0.0, measurement, reference) == pytest.approx(expected, rel=1e-12)
        theta = [th + dt * y * r / g for th, y, g in zip(theta, Y, diagonal)]
        assert controller.theta_hat == pytest.approx(theta, rel=1e-12, abs=1e-300)


@pytest.mark.parametrize("kwargs, message", [
    (dict(dt=0.0), "dt must be finite and > 0"),
    (dict(dt=-1e-3), "dt must be finite and > 0"),
    (dict(Kc=-80.0), "Kc must be finite and > 0"),
    (dict(lam=float("nan")), "lam must be finite and > 0"),
    (dict(Lobs=float("inf")), "Lobs must be finite and > 0"),
    (dict(Kc="fast"), "Kc must be a number"),
])
def test_observer_based_rejects_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ObserverBasedController(NOMINAL, **kwargs)


@pytest.mark.parametrize("kwargs, message", [
    (dict(F=0.0), "F must be finite and > 0"),
    (dict(lam_a=-7.0), "lam_a must be finite and > 0"),
    (dict(dt=float("nan")), "dt must be finite and > 0"),
    (dict(Gamma=0.0), r"Gamma must be finite and > 0: Gamma\[0\] = 0.0"),
    (dict(Gamma=(1.0, 2.0, -3.0, 4.0, 5.0, float("inf"))),
     r"Gamma\[2\] = -3.0, Gamma\[5\] = inf"),
    (dict(Gamma=(1.0, 2.0)), "Gamma needs 6 diagonal entries"),
    (dict(Gamma="lab"), r"unknown Gamma preset 'lab'; valid: \['experiment', 'simulation'\]"),
])
def test_adaptive_rejects_bad_arguments(kwargs, message):
    with pytest.raises(ValueError, match=message):
        AdaptiveController(NOMINAL, **kwargs)


def test_make_controller():
    controller = make_controller("observer", NOMINAL, dt=2e-3, Kc=40.0)
    assert isinstance(controller, ObserverBasedController)
    assert (controller.dt, controller.Kc, controller.lam) == (2e-3, 40.0, 12.0)
    adaptive = make_controller("adaptive", NOMINAL, Gamma="experiment")
    assert adaptive.Gamma == EXPERIMENT_GAMMA
    with pytest.raises(ValueError, match="unknown controller 'pid'; valid: observer, adaptive"):
        make_controller("pid", NOMINAL)
    # The registry's rig tuning (softarm.control.registry): paper experiment Gamma, F lowered to 5e-5.
    rig = make_controller("adaptive", NOMINAL, dt=0.01, tuning="rig")
    assert (rig.F, rig.lam_a, rig.Gamma) == (5e-5, 7.0, EXPERIMENT_GAMMA)
    assert make_controller("adaptive", NOMINAL, tuning="rig", F=1e-4).F == 1e-4
    with pytest.raises(ValueError, match="unknown tuning 'fast'"):
        make_controller("adaptive", NOMINAL, tuning="fast")
    with pytest.raises(ValueError, match=r"takes gains \['Kc', 'lam', 'Lobs'\], not \['F'\]"):
        make_controller("observer", NOMINAL, F=1.0)


def test_step_never_returns_nan_for_negative_z_and_real_n():
    # |z|^(n-1)*z for z < 0 and non-integer n must stay finite (docs/model.md section 2): a step to
    # -0.3 rad drives z below 0 (plant integrated here by RK4, 1 ms, moment held).
    import numpy as np

    plant = dict(P, n=2.5)
    controller = ObserverBasedController(NOMINAL.with_overrides(n=2.5))
    x, dt, moments = np.zeros(3), 1e-3, []
    for k in range(500):
        u = controller.step(k * dt, Measurement(x[0], x[1]), ReferenceSample(-0.3, 0.0, 0.0))
        moments.append(u)
        k1 = sr.rhs(0.0, x, plant, u)
        k2 = sr.rhs(0.0, x + 0.5 * dt * k1, plant, u)
        k3 = sr.rhs(0.0, x + 0.5 * dt * k2, plant, u)
        k4 = sr.rhs(0.0, x + dt * k3, plant, u)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert x[2] < 0.0 and controller.zhat < 0.0
    assert all(math.isfinite(u) for u in moments)
