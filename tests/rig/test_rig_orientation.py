"""Bending angle from sensor quaternions, its inverse, and rest-pose averaging."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from softarm.rig import orientation as ori

IDENTITY = (1.0, 0.0, 0.0, 0.0)


def test_hand_computed_bend_in_the_x_z_plane():
    # phi = 0: the bend axis is y; a rotation by 0.3 rad about y is
    # (cos 0.15, 0, sin 0.15, 0) and tilts z towards +x.
    quaternion = (math.cos(0.15), 0.0, math.sin(0.15), 0.0)
    assert ori.sensor_quaternion(0.3, 0.0) == pytest.approx(quaternion, abs=1e-15)
    assert ori.bending_angle(quaternion, IDENTITY, 0.0) == pytest.approx(0.3, abs=1e-14)
    # The tip axis after the bend is (sin 0.3, 0, cos 0.3).
    assert ori.rotate(quaternion, (0, 0, 1)) == pytest.approx((math.sin(0.3), 0.0, math.cos(0.3)), abs=1e-15)


def test_hand_computed_bend_in_the_y_z_plane():
    # phi = 90 deg: the bend axis is n = (-1, 0, 0): quaternion (cos(q/2), -sin(q/2), 0, 0),
    # which tilts z towards +y.
    q = -0.4
    quaternion = (math.cos(q / 2), -math.sin(q / 2), 0.0, 0.0)
    assert ori.sensor_quaternion(q, math.pi / 2) == pytest.approx(quaternion, abs=1e-15)
    assert ori.bending_angle(quaternion, IDENTITY, math.pi / 2) == pytest.approx(q, abs=1e-14)
    # Seen in the x-z plane, that bend is entirely out of plane.
    angles = ori.bending_angles(quaternion, IDENTITY, 0.0)
    assert angles.in_plane == pytest.approx(0.0, abs=1e-15)
    assert abs(angles.out_of_plane) == pytest.approx(0.4, abs=1e-14)


def test_relative_to_a_tilted_rest_pose():
    # Rest: 60 deg about the tracker's y axis (as the rig emulator mounts the sensor).
    rest = ori.from_axis_angle((0, 1, 0), math.radians(60))
    bent = ori.sensor_quaternion(0.25, 0.0, rest)
    assert ori.bending_angle(bent, rest, 0.0) == pytest.approx(0.25, abs=1e-14)
    # Without the rest pose, the same frame would read 60 deg + 0.25 rad.
    assert ori.bending_angle(bent, IDENTITY, 0.0) == pytest.approx(math.radians(60) + 0.25, abs=1e-14)


def test_quaternion_sign_and_norm_do_not_matter():
    q = ori.sensor_quaternion(0.7, 0.3)
    assert ori.bending_angle(-q, IDENTITY, 0.3) == pytest.approx(0.7, abs=1e-14)
    assert ori.bending_angle(2.5 * q, IDENTITY, 0.3) == pytest.approx(0.7, abs=1e-14)


def test_roll_about_the_sensor_axis_does_not_change_the_angle():
    # A 5-DOF sensor's roll is arbitrary: only the axis direction may count.
    q = ori.sensor_quaternion(0.5, 0.2)
    rolled = ori.multiply(q, ori.from_axis_angle((0, 0, 1), 1.1))
    assert ori.bending_angle(rolled, IDENTITY, 0.2) == pytest.approx(0.5, abs=1e-14)


quaternions = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda v: np.linalg.norm(v) > 0.1)


@settings(max_examples=200, deadline=None)
@given(st.floats(-3.1, 3.1), st.floats(-math.pi, math.pi), quaternions)
def test_round_trip(q, phi, rest):
    angles = ori.bending_angles(ori.sensor_quaternion(q, phi, rest), rest, phi)
    assert angles.in_plane == pytest.approx(q, abs=1e-9)
    assert angles.out_of_plane == pytest.approx(0.0, abs=1e-9)


def test_bad_quaternions_are_rejected():
    with pytest.raises(ValueError, match="zero norm"):
        ori.bending_angle((0, 0, 0, 0), IDENTITY, 0.0)
    with pytest.raises(ValueError, match="four finite"):
        ori.bending_angle((1, 0, 0), IDENTITY, 0.0)
    with pytest.raises(ValueError, match="four finite"):
        ori.bending_angle((math.nan, 0, 0, 1), IDENTITY, 0.0)


def test_mean_orientation_with_flipped_signs_and_its_spread():
    rest = ori.from_axis_angle((1, 2, 3), 0.8)
    offsets = [ori.from_axis_angle(axis, 0.01) for axis in ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0))]
    frames = [ori.multiply(rest, d) * (-1) ** i for i, d in enumerate(offsets)]
    mean, spread = ori.mean_orientation(frames)
    # Symmetric 0.01 rad offsets average to the rest pose; each is 0.01 rad from it.
    assert abs(float(mean @ rest)) == pytest.approx(1.0, abs=1e-9)
    assert spread == pytest.approx(0.01, rel=1e-3)
    with pytest.raises(ValueError):
        ori.mean_orientation([])


def _capture(rng, n, sigma, drift=0.0, swing=0.0):
    """n frames of a tilted rest pose with independent noise of sigma per axis (as the emulated
    Aurora), tilting by ``drift`` over the capture or swinging by ``swing`` at 0.7 Hz (40 Hz)."""
    rest = ori.normalized(ori.from_axis_angle((1.0, 1.0, 0.0), 0.7))
    out = []
    for k in range(n):
        q = ori.multiply(rest, ori.from_axis_angle((0.0, 1.0, 0.0),
                                                   drift * k / (n - 1) + swing * math.sin(2 * math.pi * 0.7 * k / 40)))
        for axis in np.eye(3):
            q = ori.multiply(q, ori.from_axis_angle(axis, rng.normal(0.0, sigma)))
        out.append(q)
    return out


def _moving(stats, max_drift=0.005, max_spread=0.02, sigmas=6.0):
    """The rig plant's rule (softarm.rig.plant.RigPlant._capture_rest_pose, REST_POSE_SIGMAS = 6)."""
    return stats.drift > max_drift + sigmas * stats.drift_noise or stats.spread > max_spread + sigmas * stats.noise


def test_rest_pose_noise_and_drift_estimates_follow_the_noise_model():
    # Successive differences of independent frames have twice the noise variance: the
    # estimate over 200 captures of 40 frames is within 3 % of the noise put in; the
    # drift (difference of two means of 20) has 2 sigma / sqrt(40) per axis.
    rng = np.random.default_rng(0)
    for sigma in (0.005, 0.035):
        stats = [ori.rest_pose_stats(_capture(rng, 40, sigma)) for _ in range(200)]
        assert np.mean([s.noise for s in stats]) == pytest.approx(sigma, rel=0.03)
        drifts = np.array([s.drift for s in stats])
        # |drift| of a 3-D normal vector with that sigma per axis: RMS = sqrt(3) sigma_d.
        assert math.sqrt(np.mean(drifts ** 2)) == pytest.approx(math.sqrt(3) * 2 * sigma / math.sqrt(40), rel=0.15)


@pytest.mark.parametrize("sigma", [0.0, 0.005, 0.035])
def test_a_still_arm_passes_the_rest_pose_check_at_any_configured_noise(sigma):
    # The former rule (largest deviation of 40 raw frames <= 0.02 rad) failed every
    # still capture at the paper's 0.035 rad and a few per cent at 0.005 rad.
    rng = np.random.default_rng(1)
    captures = [_capture(rng, 40, sigma) for _ in range(300)]
    assert not any(_moving(ori.rest_pose_stats(c)) for c in captures)
    if sigma == 0.035:
        assert all(ori.mean_orientation(c)[1] > 0.02 for c in captures)


@pytest.mark.parametrize("sigma, drift, swing", [(0.0, 0.02, 0.0), (0.005, 0.05, 0.0), (0.005, 0.0, 0.03),
                                                  (0.035, 0.2, 0.0), (0.035, 0.0, 0.15)])
def test_a_moving_arm_fails_the_rest_pose_check(sigma, drift, swing):
    # Detection limits (measured over 200 captures of 40 frames, 6 sigma rule): a drift of
    # 0.05 rad within the capture at 0.005 rad noise, 0.2 rad at 0.035 rad; more frames
    # (calibration.rest_pose_samples) lower them as 1 / sqrt(n).
    rng = np.random.default_rng(2)
    assert all(_moving(ori.rest_pose_stats(_capture(rng, 40, sigma, drift, swing))) for _ in range(100))
