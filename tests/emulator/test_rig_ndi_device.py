"""The emulated Aurora as a state machine: bytes in, bytes out, on an explicit clock."""

import math

import numpy as np
import pytest

from softarm.rig.protocols import ndi
from softarm.emulator.ndi_device import WIRED_HANDLE, AuroraDevice
from softarm.rig.orientation import bending_angle, sensor_quaternion

IDENTITY = (1.0, 0.0, 0.0, 0.0)


def ask(device, name, args="", now=0.0):
    return device.feed(ndi.encode_command(name, args), now)


def text(device, name, args="", now=0.0):
    return ndi.decode_reply(ask(device, name, args, now), name)


def tracking_device(**kwargs):
    device = AuroraDevice(**kwargs)
    text(device, "INIT")
    text(device, "PINIT", "0A")
    text(device, "PENA", "0AD")
    text(device, "TSTART")
    return device


def bx(device, now, option="0801"):
    transforms, _ = ndi.decode_bx(ask(device, "BX", option, now))
    return transforms[0]


def test_handshake_sequence_of_scikit_surgerynditracker():
    device = AuroraDevice()
    assert ask(device, "INIT") == b"OKAYA896\r"
    assert text(device, "COMM", "50000") == "OKAY" and device.baud == 115200
    assert "Freeze Tag: AURORA Rev 010" in text(device, "VER", "0")
    # PHSR 02: handles to initialise -> the wired sensor, occupied (0x001).
    assert ndi.decode_phsr(text(device, "PHSR", "02")) == [ndi.HandleState(WIRED_HANDLE, 0x001)]
    text(device, "PINIT", "0A")
    assert ndi.decode_phsr(text(device, "PHSR", "02")) == []
    assert ndi.decode_phsr(text(device, "PHSR", "03")) == [ndi.HandleState(WIRED_HANDLE, 0x011)]
    text(device, "PENA", "0AD")
    assert ndi.decode_phsr(text(device, "PHSR", "04")) == [ndi.HandleState(WIRED_HANDLE, 0x031)]
    assert text(device, "TSTART") == "OKAY" and device.tracking
    assert text(device, "BEEP", "2") == "1"
    assert text(device, "TSTOP") == "OKAY" and not device.tracking


@pytest.mark.parametrize("name, args, code", [
    ("TX", "0801", 0x0C),      # not tracking
    ("PINIT", "0B", 0x2B),     # handle not allocated
    ("PENA", "0AD", 0x0E),     # not initialised
    ("PENA", "0AX", 0x09),     # bad priority
    ("TSTART", "", 0x12),      # nothing enabled
    ("VER", "9", 0x23),
    ("FOO", "", 0x01),
])
def test_device_errors(name, args, code):
    device = AuroraDevice()
    text(device, "INIT")
    with pytest.raises(ndi.NdiDeviceError) as err:
        text(device, name, args)
    assert err.value.code == code


def test_framing_errors_and_the_space_form():
    device = AuroraDevice()
    assert device.feed(b"INIT:E3A6\r", 0.0) == ndi.encode_error(0x04)
    assert device.feed(b"PHSR 00\r", 0.0) == ndi.encode_error(0x10)  # space form: parsed, not initialised
    assert device.feed(b"INIT \r", 0.0) == ndi.OKAY
    # Split across feeds, and two commands in one feed.
    assert device.feed(b"BEEP:1", 0.0) == b""
    assert ndi.decode_reply(device.feed(ndi.encode_command("BEEP", "1")[6:] + b"", 0.0)) == "1"
    both = device.feed(ndi.encode_command("BEEP", "1") + ndi.encode_command("BEEP", "1"), 0.0)
    assert both == ndi.encode_reply("1") * 2
    assert device.feed(b"X" * 2000, 0.0) == ndi.encode_error(0x02)


def test_break_resets_to_9600_baud():
    device = tracking_device()
    text(device, "COMM", "50000")
    assert device.serial_break() == b"RESETBE6F\r"
    assert device.baud == 9600 and not device.initialized and not device.tracking


def test_tool_definition_via_phrq_and_pvwr():
    device = AuroraDevice()
    text(device, "INIT")
    handle = int(text(device, "PHRQ", "*********1****"), 16)
    assert handle != WIRED_HANDLE
    for address in range(0, 1024, 64):
        text(device, "PVWR", f"{handle:02X}{address:04X}" + "AB" * 64)
    with pytest.raises(ndi.NdiDeviceError):
        text(device, "PVWR", f"{handle:02X}0000" + "AB" * 10)  # short chunk
    text(device, "PINIT", f"{handle:02X}")
    text(device, "PENA", f"{handle:02X}D")
    text(device, "TSTART")
    transforms, _ = ndi.decode_bx(ask(device, "BX", "0801"))
    assert [t.handle for t in transforms] == [handle]


def test_frames_advance_at_40_hz_and_latch_the_pose():
    device = tracking_device()
    device.set_pose(sensor_quaternion(0.1, 0.0))
    first = bx(device, 0.001)
    device.set_pose(sensor_quaternion(0.5, 0.0))
    same = bx(device, 0.020)  # still inside the first 25 ms frame
    assert same.frame == first.frame
    assert bending_angle(same.quaternion, IDENTITY, 0.0) == pytest.approx(0.1, abs=1e-6)
    later = bx(device, 0.026)
    assert later.frame == first.frame + 1
    assert bending_angle(later.quaternion, IDENTITY, 0.0) == pytest.approx(0.5, abs=1e-6)
    # One second on the emulator's clock is 40 frames.
    assert bx(device, 1.026).frame - later.frame == 40


def test_tx_reports_the_same_pose_to_its_resolution():
    device = tracking_device()
    device.set_pose(sensor_quaternion(-0.3, 0.0), (10.0, -20.5, 300.25))
    transforms, _ = ndi.decode_tx(text(device, "TX", "0801", 0.0))
    assert bending_angle(transforms[0].quaternion, IDENTITY, 0.0) == pytest.approx(-0.3, abs=2e-4)
    assert transforms[0].position == pytest.approx((10.0, -20.5, 300.25), abs=0.005)


def test_noise_gives_the_requested_angle_spread():
    # Independent rotation noise of 0.035 rad per axis: the in-plane angle has a standard
    # deviation of 0.035 rad (first order); 4000 frames -> about 1.1 % standard error.
    device = tracking_device(noise_rad=0.035, seed=3)
    device.set_pose(sensor_quaternion(0.4, 0.0))
    angles = [bending_angle(bx(device, k / 40.0 + 0.001).quaternion, IDENTITY, 0.0) for k in range(4000)]
    assert np.mean(angles) == pytest.approx(0.4, abs=0.003)
    assert np.std(angles) == pytest.approx(0.035, rel=0.05)


def test_5dof_sensor_reports_no_roll_but_the_same_bend():
    device = tracking_device(dof=5)
    rolled = np.array(sensor_quaternion(0.6, 0.7))
    # Add 1 rad of roll about the sensor axis: a 5-DOF sensor cannot see it.
    roll = np.array([math.cos(0.5), 0.0, 0.0, math.sin(0.5)])
    from softarm.rig.orientation import multiply, rotate
    device.set_pose(multiply(rolled, roll))
    q = bx(device, 0.0).quaternion
    assert bending_angle(q, IDENTITY, 0.7) == pytest.approx(0.6, abs=1e-6)
    assert rotate(q, (0, 0, 1)) == pytest.approx(rotate(rolled, (0, 0, 1)), abs=1e-6)
    # No rotation about z in the reported quaternion (smallest rotation has w z - x y... = 0).
    w, x, y, z = q
    assert z == pytest.approx(0.0, abs=1e-7)


def test_missing_and_out_of_volume_faults():
    device = tracking_device()
    device.faults.missing = True
    entry = bx(device, 0.0)
    assert entry.status == ndi.HANDLE_MISSING
    transforms, _ = ndi.decode_tx(text(device, "TX", "0801", 0.0))
    assert transforms[0].status == ndi.HANDLE_MISSING
    device.faults.missing = False
    device.faults.out_of_volume = "partial"
    entry = bx(device, 0.0)
    assert entry.status == ndi.HANDLE_VALID and entry.port_status & ndi.PORT_PARTIALLY_OUT_OF_VOLUME
    device.faults.out_of_volume = "full"
    entry = bx(device, 0.0)
    assert entry.status == ndi.HANDLE_VALID and entry.port_status & ndi.PORT_OUT_OF_VOLUME
    # Without reply option 0x0800 the Aurora does not report out-of-volume transforms.
    assert bx(device, 0.0, option="0001").status == ndi.HANDLE_MISSING


def test_dropped_frames_repeat_the_frame_number():
    device = tracking_device(seed=5)
    device.faults.drop_probability = 0.3
    numbers = [bx(device, k / 40.0 + 0.001).frame for k in range(2000)]
    repeats = np.mean(np.diff(numbers) == 0)
    # Binomial(1999, 0.3): standard deviation 1 %; 4 % tolerance.
    assert repeats == pytest.approx(0.3, abs=0.04)


def test_corrupted_replies_fail_the_hosts_crc_check():
    device = tracking_device(seed=7)
    device.faults.corrupt_probability = 1.0
    for k in range(200):
        raw = ask(device, "BX", "0801", k * 0.01)
        with pytest.raises(ndi.NdiProtocolError):
            reply, rest = ndi.split_reply(raw)
            if reply is None or rest:
                raise ndi.NdiProtocolError("framing")
            ndi.decode_bx(reply)
        with pytest.raises(ndi.NdiProtocolError):
            ndi.decode_reply(ask(device, "BEEP", "1"))


def test_stall_swallows_everything():
    device = tracking_device()
    device.faults.stall = True
    assert ask(device, "BX", "0801") == b""
    device.faults.stall = False
    assert ask(device, "BEEP", "1") == ndi.encode_reply("1")


def test_bad_construction():
    with pytest.raises(ValueError, match="dof"):
        AuroraDevice(dof=3)
    with pytest.raises(ValueError, match="noise_rad"):
        AuroraDevice(noise_rad=-1.0)
