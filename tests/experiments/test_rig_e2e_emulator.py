"""The emulator's physics coupling, over its real pseudo-terminals, with a physics double.

Run in-process (the emulator serves from a thread): the host side is the
real PressureLink and AuroraTracker; the physics is a double that records the
moments it is given and holds a chosen angle, so the two couplings are
checked exactly: pressures -> moment through the host's calibration model
(``ChamberGeometry.moment``), and plant angle -> sensor orientation -> the
host's bending angle relative to the captured rest pose.
"""

import math
import time

import pytest

from softarm.plants.base import PlantSample
from softarm.rig.config import load_config
from softarm.emulator.rig import REST_POSE, EmulatorOptions, RigEmulator
from softarm.emulator.faults import FaultPlan
from softarm.rig.orientation import bending_angle
from softarm.rig.pressure_link import PressureLink
from softarm.rig.tracker import AuroraTracker


class HeldAngle:
    """Physics double: the angle stays at ``q``; every applied moment is recorded."""

    extra_columns = ()

    def __init__(self, q=0.0, step_size=1e-3):
        self.q, self.step_size, self.moments, self.t = q, step_size, [], 0.0

    def start(self, start_time=0.0):
        self.t = start_time
        return PlantSample(self.t, self.q, 0.0, 0.0)

    def apply(self, u):
        self.moments.append(u)

    def advance(self):
        self.t += self.step_size
        return PlantSample(self.t, self.q, 0.0, 0.0)

    def extra_values(self):
        return ()

    def stop(self):
        pass


def config(**calibration):
    overrides = {"ports.pressure_port": "x", "ports.tracker_port": "x"}
    overrides.update({f"calibration.{k}": v for k, v in calibration.items()})
    return load_config(None, overrides)


def test_commanded_pressures_become_the_calibrated_moment():
    cfg = config(moment_gain=3e-3, plane_angle_deg=30.0, offsets=[0.1, 0.0, 0.2])
    physics = HeldAngle()
    with RigEmulator(cfg, EmulatorOptions(noise_rad=0.0), physics=lambda: physics) as emulator:
        link = PressureLink(emulator.ports.pressure_port, ack_mode="sync", ack_timeout=0.1)
        link.connect()
        link.start()
        link.set_pressures((1.1, 0.4, 0.2))
        time.sleep(0.05)
        moment = emulator.moment
        link.close()  # writes VENT
        time.sleep(0.05)
        after_close = (emulator.pressures, emulator.moment)
    # ChamberGeometry: gain * sum_i max(p_i - offset_i, 0) d_i . plane, with chambers at
    # 0/120/240 deg and the plane at 30 deg: 3e-3 * (1.0 cos 30 + 0.4 cos 90 + 0 cos 210).
    expected = 3e-3 * (1.0 * math.cos(math.radians(30)) + 0.4 * math.cos(math.radians(90)))
    assert moment == pytest.approx(expected, rel=1e-9)
    assert expected in physics.moments
    # After the host closed (VENT written), the emulator applies no moment any more.
    assert after_close == ((0.0, 0.0, 0.0), 0.0) and physics.moments[-1] == 0.0


def test_the_host_reads_the_plant_angle_relative_to_the_rest_pose():
    cfg = config(plane_angle_deg=-50.0)
    physics = HeldAngle(q=0.0)
    with RigEmulator(cfg, EmulatorOptions(noise_rad=0.0), physics=lambda: physics) as emulator:
        tracker = AuroraTracker.from_config(
            load_config(None, {"ports.pressure_port": "x", "ports.tracker_port": emulator.ports.tracker_port}))
        tracker.connect()
        first = tracker.start()
        physics.q = 0.3
        frame = tracker.wait_for_frame(first.frame_number + 3, timeout=2.0)
        tracker.close()
    assert first.status == "ok"
    # The emulator mounts the sensor at REST_POSE; bending by q in the plane at phi
    # (softarm.rig.orientation's inverse) must read back as q on the host.
    assert bending_angle(first.quaternion, REST_POSE, math.radians(-50.0)) == pytest.approx(0.0, abs=1e-4)
    assert bending_angle(frame.quaternion, first.quaternion, math.radians(-50.0)) == pytest.approx(0.3, abs=1e-4)


def test_fault_plan_is_checked_before_anything_opens():
    with pytest.raises(ValueError) as raised:
        RigEmulator(config(), EmulatorOptions(noise_rad=2.0, faults=FaultPlan(stall_after=-1.0,
                                                                               close_port="gps")))
    message = str(raised.value)
    for problem in ("noise_rad", "stall_after", "close_port"):
        assert problem in message


class FrozenOnce(HeldAngle):
    """Physics double whose tenth step blocks for 0.1 s, as a frozen process would."""

    def advance(self):
        if len(self.moments) == 10 and not getattr(self, "frozen", False):
            self.frozen = True
            time.sleep(0.1)
        return super().advance()


def test_a_frozen_emulator_logs_that_it_was_descheduled():
    # A service round takes about one physics step (1 ms); a 0.1 s gap is the
    # process not running, and the log must say so, so that a fault it causes
    # on the host (a late ACK) can be told apart from the code under test.
    physics = FrozenOnce()
    with RigEmulator(config(), EmulatorOptions(noise_rad=0.0), physics=lambda: physics) as emulator:
        deadline = time.monotonic() + 2.0
        while not emulator.events.events("descheduled") and time.monotonic() < deadline:
            time.sleep(0.01)
        events = emulator.events.events("descheduled")
    # The 0.1 s freeze, once (a loaded machine may add shorter gaps above DESCHEDULED_S).
    gaps_ms = [float(e.detail.split()[0]) for e in events]
    assert len([g for g in gaps_ms if g >= 90]) == 1
    assert all(g <= 1000 for g in gaps_ms)
