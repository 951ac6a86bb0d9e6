"""RigPlant's fault checks and the vent-first order, with device doubles (no ports).

The doubles record every call in one shared log, so each test can check that
the chambers were vented *before* the fault was raised, and by which means.
End-to-end behaviour over real pseudo-terminals is in test_rig_e2e*.py.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from softarm.rig import safety
from softarm.rig.config import load_config
from softarm.rig.orientation import sensor_quaternion
from softarm.rig.pacing import Tick
from softarm.rig.plant import RigPlant, classify_link_error
from softarm.rig.pressure_link import PressureLinkError

PERIOD = 0.01
REST = (0.8660254037844387, 0.0, 0.5, 0.0)  # any non-trivial rest pose


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class FakeLink:
    def __init__(self, log):
        self.log = log
        self.is_open = False
        self.fail_next_set = None

    def connect(self):
        self.log.append("connect")
        self.is_open = True

    def start(self):
        self.log.append("arm")

    def set_pressures(self, pressures):
        if self.fail_next_set is not None:
            self.is_open = False  # the real link closes itself (writing VENT) on an error
            self.log.append("link-closed-itself")
            raise self.fail_next_set
        self.log.append(("set", tuple(pressures)))
        return tuple(pressures)

    def vent(self):
        self.log.append("vent")

    def close(self):
        self.log.append("close")
        self.is_open = False

    def wait_stats(self):
        return {}


class FakeTracker:
    """Frames at 40 Hz of the clock; the test sets the angle and the frame status."""

    def __init__(self, log, clock):
        self.log = log
        self.clock = clock
        self.q = 0.0
        self.status = "ok"
        self.frozen = False
        self._number = 0
        self._last = None

    def connect(self):
        self.log.append("tracker-connect")

    def start(self):
        self.log.append("tracker-start")

    def read(self):
        if self.frozen and self._last is not None:
            return self._last
        self._number += 1
        self._last = SimpleNamespace(t_host=self.clock(), frame_number=self._number,
                                     quaternion=tuple(sensor_quaternion(self.q, 0.0, REST)),
                                     status=self.status)
        return self._last

    def stop(self):
        self.log.append("tracker-stop")

    def close(self):
        self.log.append("tracker-close")


class FakePacer:
    def __init__(self, clock, period):
        self.clock = clock
        self.period = period
        self.started = False
        self.index = 0

    def start(self):
        self.started = True
        self.index = 0
        self.t0 = self.clock()
        return self.t0

    def wait(self):
        self.index += 1
        deadline = self.t0 + self.index * self.period
        self.clock.now = deadline
        return Tick(self.index, deadline, deadline, 0)


def make_plant(**limits):
    overrides = {"ports.pressure_port": "loop://", "ports.tracker_port": "loop://",
                 "calibration.rest_pose_samples": 5}
    overrides.update({f"limits.{k}": v for k, v in limits.items()})
    config = load_config(None, overrides)
    log = []
    clock = FakeClock()
    link, tracker = FakeLink(log), FakeTracker(log, clock)
    plant = RigPlant(config, link=link, tracker=tracker, pacer=FakePacer(clock, PERIOD), clock=clock)
    return plant, log, link, tracker, clock


def test_start_connects_captures_rest_pose_and_arms_in_that_order():
    plant, log, _, tracker, _ = make_plant()
    sample = plant.start()
    assert log[:3] == ["connect", "tracker-connect", "tracker-start"]
    assert log[3] == "arm"  # armed only after the rest pose was captured
    np.testing.assert_allclose(plant.rest_pose, REST, atol=1e-12)
    assert sample.t == 0.0 and abs(sample.q) < 1e-12 and math.isnan(sample.z)
    assert plant.step_size == pytest.approx(PERIOD)


def test_measured_angle_relative_to_the_rest_pose_reaches_the_controller():
    plant, _, _, tracker, _ = make_plant()
    plant.start()
    tracker.q = 0.3
    for _ in range(40):  # the alpha-beta estimate converges on a constant angle
        plant.apply(0.0)
        sample = plant.advance()
    assert plant.extra_values()[0] == pytest.approx(0.3, abs=1e-9)  # q_measured (orientation inverse)
    assert sample.q == pytest.approx(0.3, abs=1e-3)
    assert sample.t == pytest.approx(40 * PERIOD)


def test_apply_commands_clamped_allocated_pressures():
    plant, log, _, _, _ = make_plant(slew_rate=1000.0)
    plant.start()
    plant.apply(1e-3)
    sent = log[-1][1]
    assert log[-1][0] == "set"
    # Moment 1e-3 N m along chamber 1 (phi = 0) with gain 2e-3 N m/bar: the
    # allocation returns pressures whose in-plane moment is u (actuation module).
    moment = plant.actuation.geometry.moment(sent)
    assert moment == pytest.approx(1e-3, rel=1e-9)
    assert all(0.0 <= p <= plant.config.limits.p_max for p in sent)


@pytest.mark.parametrize("u", [math.nan, math.inf, -math.inf])
def test_non_finite_moment_vents_first(u):
    plant, log, _, _, _ = make_plant()
    plant.start()
    with pytest.raises(safety.NonFinite) as raised:
        plant.apply(u)
    assert log[-1] == "vent" and raised.value.vented
    assert not any(entry[0] == "set" for entry in log if isinstance(entry, tuple))


def test_angle_outside_limits_vents_then_raises():
    plant, log, _, tracker, _ = make_plant(angle_max=0.8)
    plant.start()
    tracker.q = 0.85
    plant.apply(0.0)
    with pytest.raises(safety.AngleLimit) as raised:
        plant.advance()
    assert log[-1] == "vent"
    assert "0.85" in str(raised.value) and "angle_max" in str(raised.value)
    assert raised.value.t == pytest.approx(PERIOD)


def test_stale_frames_fault_after_the_configured_number_of_tracker_periods():
    plant, log, _, tracker, _ = make_plant(max_stale_frames=3)
    plant.start()
    tracker.frozen = True
    ticks = 0
    with pytest.raises(safety.StaleFrame):
        while True:
            plant.apply(0.0)
            plant.advance()
            ticks += 1
    assert log[-1] == "vent"
    # (3 + 1) tracker periods of 25 ms = 100 ms of no new frame at 10 ms ticks:
    # the tick at 110 ms after the last new frame is the first beyond the limit.
    assert ticks == 10


def test_stale_frames_while_the_host_loop_kept_its_period_blame_the_frames():
    plant, log, _, tracker, _ = make_plant(max_stale_frames=3)
    plant.start()
    tracker.frozen = True
    with pytest.raises(safety.StaleFrame) as raised:
        while True:
            plant.apply(0.0)
            plant.advance()
    assert "the frames were late: the host loop kept its period (longest 10.0 ms, nominal 10.0 ms)" \
        in str(raised.value)


def test_stale_frames_after_the_host_loop_was_frozen_blame_the_host():
    # The process was not scheduled for 500 ms (seen on a loaded laptop without --realtime):
    # no new frame was read meanwhile, but the tracker was not at fault.
    plant, log, _, tracker, clock = make_plant(max_stale_frames=3)
    plant.start()
    pacer = plant.pacer
    real_wait = pacer.wait

    def frozen_wait():
        pacer.t0 += 0.5  # the loop wakes 500 ms after its deadline would have been
        tracker.frozen = True
        return real_wait()

    pacer.wait = frozen_wait
    with pytest.raises(safety.StaleFrame) as raised:
        plant.apply(0.0)
        plant.advance()
    message = str(raised.value)
    assert "the host loop was late: one of its periods took 510.0 ms (nominal 10.0 ms)" in message
    assert "--realtime" in message


@pytest.mark.parametrize("status, fault_type", [("missing", safety.MissingFrame),
                                                ("out_of_volume", safety.OutOfVolume)])
def test_frames_reported_missing_or_out_of_volume(status, fault_type):
    plant, log, _, tracker, _ = make_plant(max_stale_frames=2)
    plant.start()
    tracker.status = status
    advanced = 0
    with pytest.raises(fault_type) as raised:
        while True:
            plant.apply(0.0)
            plant.advance()
            advanced += 1
    assert advanced == 2  # two bad frames tolerated, the third is the fault
    assert log[-1] == "vent" and raised.value.vented


def test_pressure_link_error_is_classified_and_marked_unconfirmed():
    plant, log, link, _, _ = make_plant()
    plant.start()
    link.fail_next_set = PressureLinkError("pressure link 'x': no ACK within 0.005 s for request 7",
                                           "timeout")
    with pytest.raises(safety.HeartbeatAck) as raised:
        plant.apply(1e-4)
    fault = raised.value
    # The link had already closed itself (writing VENT): nothing can confirm it.
    assert fault.vent_status == "unconfirmed"
    assert "wrote VENT when it failed" in fault.report()
    assert "watchdog vents within 0.1 s" in fault.report()
    assert isinstance(fault.__cause__, PressureLinkError)


@pytest.mark.parametrize("kind, fault_type", [
    ("vanished", safety.PortVanished), ("open", safety.PortVanished),
    ("timeout", safety.HeartbeatAck), ("device_vented", safety.HeartbeatAck),
    ("corrupt", safety.SerialError), ("nak", safety.SerialError), ("protocol", safety.SerialError),
    ("setpoint", safety.NonFinite),
])
def test_link_error_classification(kind, fault_type):
    # Mapping documented in softarm.rig.plant._LINK_FAULTS (kinds from PressureLinkError).
    assert type(classify_link_error(PressureLinkError("x", kind), 1.0)) is fault_type


def test_signal_vents_before_the_next_tick():
    plant, log, _, _, _ = make_plant()
    plant.start()
    plant.guard.request_stop("SIGTERM")
    with pytest.raises(safety.Interrupted) as raised:
        plant.advance()
    assert log[-1] == "vent" and raised.value.exit_code == 130


def test_stop_vents_and_closes_everything_and_is_safe_twice():
    plant, log, _, _, _ = make_plant()
    plant.start()
    plant.stop()
    tail = log[-4:]
    assert tail == ["vent", "close", "tracker-stop", "tracker-close"]
    plant.stop()
    assert log[-4:] == tail and len(log) == len(log)


def test_stop_before_start_has_nothing_to_vent_and_does_not_fail():
    plant, log, _, _, _ = make_plant()
    plant.stop()  # never started: nothing was pressurised, nothing to report
    assert "vent" not in log


def test_a_failing_final_vent_is_reported_by_stop():
    plant, log, link, _, _ = make_plant()
    plant.start()

    def stalled_vent():
        raise PressureLinkError("no ACK within 0.02 s for VENT", "timeout")

    link.vent = stalled_vent
    with pytest.raises(RuntimeError, match="rig stop: .*no ACK within 0.02 s for VENT"):
        plant.stop()
    assert log[-3:] == ["close", "tracker-stop", "tracker-close"]  # the rest of the shutdown still ran


def test_a_missing_first_frame_is_a_fault():
    plant, log, _, tracker, _ = make_plant()
    original = tracker.read
    calls = {"n": 0}

    def read():
        calls["n"] += 1
        frame = original()
        if calls["n"] > plant.config.calibration.rest_pose_samples:
            frame.status = "missing"
        return frame

    tracker.read = read
    with pytest.raises(safety.MissingFrame):
        plant.start()
    assert log[-1] == "vent"


def test_an_arm_moving_during_the_rest_pose_capture_is_a_fault_before_arming():
    # 5 frames tilting 0.01 rad each: the two half means (2 and 3 frames) differ by
    # 0.025 rad; the frames have no noise, so the limit is rest_pose_max_drift (0.005 rad).
    plant, log, _, tracker, _ = make_plant()
    original = tracker.read

    def read():
        tracker.q += 0.01
        return original()

    tracker.read = read
    with pytest.raises(safety.RestPose, match="moved by 0.0250 rad"):
        plant.start()
    assert "arm" not in log
    assert plant.rest_pose_stats["drift"] == pytest.approx(0.025, rel=1e-6)
