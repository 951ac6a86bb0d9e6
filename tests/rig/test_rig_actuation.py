"""Moment -> chamber pressures (docs/model.md section 7) and the slew-rate limit."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softarm.rig.actuation import Actuation, ChamberGeometry, SlewRateLimiter
from softarm.rig.config import load_config

# No per-example deadline: shared CI machines stall at times.
relaxed = settings(deadline=None)

gains = st.floats(1e-4, 1e-1)
p_maxes = st.floats(0.1, 2.5)
phis = st.floats(-360.0, 360.0)
fractions = st.lists(st.floats(0.0, 0.9), min_size=3, max_size=3)


@st.composite
def geometries(draw):
    p_max = draw(p_maxes)
    offsets = [f * p_max for f in draw(fractions)]
    return ChamberGeometry(draw(gains), p_max, offsets, draw(phis))


def perpendicular(geometry, pressures):
    normal = np.array((-geometry.plane[1], geometry.plane[0]))
    return float(geometry.moment_vector(pressures) @ normal)


@relaxed
@given(geometries(), st.floats(-1e3, 1e3))
def test_allocation_never_leaves_the_pressure_range(geometry, u):
    p = geometry.allocate(u)
    assert p.shape == (3,)
    assert np.all(p >= 0.0) and np.all(p <= geometry.p_max)


@relaxed
@given(geometries(), st.floats(-1.0, 1.0))
def test_feasible_moment_is_reproduced_in_the_plane(geometry, fraction):
    u = fraction * geometry.max_moment(fraction)
    p = geometry.allocate(u)
    scale = geometry.moment_gain * geometry.p_max
    # Exact up to rounding (tolerance 1e-9 of the largest moment the chambers give).
    assert geometry.moment(p) == pytest.approx(u, abs=1e-9 * scale)
    assert abs(perpendicular(geometry, p)) <= 1e-9 * scale
    # Non-negative allocation: the least-used chamber sits at its dead band.
    assert np.min(p - geometry.offsets) == pytest.approx(0.0, abs=1e-12)


@relaxed
@given(geometries(), st.floats(1.0001, 1e4), st.sampled_from([-1.0, 1.0]))
def test_infeasible_moment_saturates_keeping_its_direction(geometry, factor, sign):
    u = sign * factor * geometry.max_moment(sign)
    p = geometry.allocate(u)
    scale = geometry.moment_gain * geometry.p_max
    assert geometry.moment(p) == pytest.approx(sign * geometry.max_moment(sign), abs=1e-9 * scale)
    assert abs(perpendicular(geometry, p)) <= 1e-9 * scale
    assert np.max(p) == pytest.approx(geometry.p_max, abs=1e-12)


@relaxed
@given(geometries(), st.floats(-1.0, 1.0), st.floats(0.0, 1.0))
def test_equal_extra_pressure_adds_no_moment(geometry, fraction, lift):
    p = geometry.allocate(fraction * geometry.max_moment(fraction))
    extra = lift * (geometry.p_max - np.max(p))
    scale = geometry.moment_gain * geometry.p_max
    assert np.allclose(geometry.moment_vector(p + extra), geometry.moment_vector(p), atol=1e-12 * scale)


def test_hand_derived_allocation_in_the_plane_of_chamber_one():
    # phi = 0 points at chamber 1: a positive moment uses chamber 1 alone
    # (p1 = u/gain); a negative one uses chambers 2 and 3 equally, since
    # cos(120) + cos(240) = -1 gives -gain*p in the plane.
    g = ChamberGeometry(moment_gain=2e-3, p_max=2.0)
    assert np.allclose(g.allocate(1e-3), (0.5, 0.0, 0.0), atol=1e-12)
    assert np.allclose(g.allocate(-1e-3), (0.0, 0.5, 0.5), atol=1e-12)
    assert np.allclose(g.allocate(0.0), (0.0, 0.0, 0.0))
    assert g.max_moment() == pytest.approx(2e-3 * 2.0)
    assert g.max_moment(-1.0) == pytest.approx(2e-3 * 2.0)


def test_capacity_depends_on_direction_with_unequal_offsets():
    # phi = 0: +u uses chamber 1 alone (headroom 2.0 - 1.0 bar), -u chambers 2
    # and 3 equally, limited by the smaller headroom 2.0 - 0.5 bar.
    g = ChamberGeometry(moment_gain=1e-3, p_max=2.0, offsets=(1.0, 0.5, 0.0))
    assert g.max_moment(+1.0) == pytest.approx(1e-3 * 1.0)
    assert g.max_moment(-1.0) == pytest.approx(1e-3 * 1.5)
    assert g.moment(g.allocate(-10.0)) == pytest.approx(-1.5e-3)


def test_hand_derived_worst_plane_capacity():
    # phi = 30 deg: the minimum-norm pressures are (2/3)|m|/g * (cos 30, cos 90,
    # cos 210) = (2/3)|m|/g * (sqrt3/2, 0, -sqrt3/2); shifted so that chamber 3 is
    # zero: (2/3)|m|/g * (sqrt3, sqrt3/2, 0). Chamber 1 at (2/sqrt3)|m|/g <= p_max
    # gives |m|max = g p_max sqrt(3)/2, and saturation at p_max = (2.5, 1.25, 0).
    g = ChamberGeometry(moment_gain=1e-3, p_max=2.5, plane_angle_deg=30.0)
    assert g.max_moment() == pytest.approx(1e-3 * 2.5 * math.sqrt(3) / 2, rel=1e-12)
    p = g.allocate(1.0)  # far beyond: saturates
    assert np.allclose(p, (2.5, 1.25, 0.0), atol=1e-12)


def test_offsets_are_added_and_the_inverse_ignores_the_dead_band():
    g = ChamberGeometry(moment_gain=2e-3, p_max=2.0, offsets=(0.2, 0.1, 0.3))
    p = g.allocate(1e-3)
    # Chamber 1 carries u/gain above its dead band; the others sit at theirs.
    assert np.allclose(p, (0.7, 0.1, 0.3), atol=1e-12)
    assert g.moment(p) == pytest.approx(1e-3, rel=1e-12)
    # Pressure below the dead band produces nothing.
    assert g.moment((0.2, 0.0, 0.0)) == pytest.approx(0.0, abs=1e-15)


def test_non_finite_moment_is_refused():
    g = ChamberGeometry(moment_gain=2e-3, p_max=2.0)
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="finite"):
            g.allocate(bad)


def test_bad_geometry_lists_every_problem():
    with pytest.raises(ValueError) as info:
        ChamberGeometry(moment_gain=-1.0, p_max=3.0, offsets=(0.0, 0.0), chamber_angles_deg=(0, 120))
    text = str(info.value)
    # The configuration's rules and locations (softarm.rig.config), not a copy of them.
    for fragment in ("calibration.moment_gain: must be in (0, 1]", "limits.p_max: must be in (0, 2.5] [bar]",
                     "calibration.offsets: must be a list of 3 numbers", "calibration.chamber_angles_deg"):
        assert fragment in text
    with pytest.raises(ValueError, match="do not balance"):
        ChamberGeometry(moment_gain=1e-3, p_max=2.0, chamber_angles_deg=(0, 90, 180))


@relaxed
@given(st.lists(st.lists(st.floats(0.0, 2.5), min_size=3, max_size=3), min_size=1, max_size=50),
       st.floats(0.1, 100.0), st.floats(1e-3, 0.05))
def test_slew_rate_limit_bounds_every_step(targets, rate, dt):
    limiter = SlewRateLimiter(rate, dt)
    previous = np.zeros(3)
    for target in targets:
        now = limiter.step(target)
        assert np.all(np.abs(now - previous) <= rate * dt * (1 + 1e-12))
        # Moves towards the target, never beyond it.
        assert np.all((now - previous) * (np.asarray(target) - previous) >= -1e-15)
        assert np.all(np.abs(np.asarray(target) - now) <= np.abs(np.asarray(target) - previous) + 1e-15)
        previous = now


def test_slew_rate_reaches_the_target_in_the_expected_number_of_steps():
    # 1 bar at 10 bar/s with dt = 0.01 s: 0.1 bar per step, so 10 steps.
    limiter = SlewRateLimiter(10.0, 0.01)
    steps = [limiter.step((1.0, 0.0, 0.5)) for _ in range(12)]
    assert np.allclose(steps[0], (0.1, 0.0, 0.1))
    assert np.allclose(steps[4], (0.5, 0.0, 0.5))
    assert np.allclose(steps[9], (1.0, 0.0, 0.5))
    limiter.reset()
    assert np.allclose(limiter.step((1.0, 1.0, 1.0)), (0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="slew rate"):
        SlewRateLimiter(0.0, 0.01)
    with pytest.raises(ValueError, match="control period"):
        SlewRateLimiter(1.0, -0.01)


def test_actuation_from_config_combines_allocation_and_slew(tmp_path):
    config = load_config(None, {"ports.pressure_port": "loop://", "ports.tracker_port": "loop://",
                                "limits.p_max": 1.5, "limits.slew_rate": 10.0,
                                "rates.control_hz": 100.0, "calibration.moment_gain": 1e-3})
    actuation = Actuation.from_config(config)
    # 1e-3 N m at 1e-3 N m/bar asks for 1 bar on chamber 1, reached at 0.1 bar per period.
    first = actuation.pressures(1e-3)
    assert first == pytest.approx((0.1, 0.0, 0.0))
    for _ in range(20):
        last = actuation.pressures(1e-3)
    assert last == pytest.approx((1.0, 0.0, 0.0))
    # A huge moment saturates at p_max, still rate limited.
    for _ in range(20):
        last = actuation.pressures(1.0)
    assert last == pytest.approx((1.5, 0.0, 0.0))
    actuation.reset()
    assert actuation.pressures(0.0) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        actuation.pressures(math.nan)


@relaxed
@given(st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=40))
def test_actuation_output_stays_in_range(moments):
    actuation = Actuation(ChamberGeometry(2e-3, 2.0, plane_angle_deg=17.0), slew_rate=50.0, dt=0.01)
    for u in moments:
        p = actuation.pressures(u)
        assert all(0.0 <= x <= 2.0 for x in p)
