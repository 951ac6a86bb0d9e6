"""Conformance of a pressure device to docs/pressure-protocol.md ("Device behaviour").

Every test runs against both implementations of the device side: the Python
reference (``softarm.emulator.pressure_device.PressureDevice``) and the
reference firmware's C core (``firmware/core``, through
``softarm.emulator.native_firmware.NativePressureDevice``). Times are whole
milliseconds where the firmware's millisecond clock matters.
"""

import shutil

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from softarm.rig.protocols import pressure as wire
from softarm.emulator.pressure_device import PressureDevice
from softarm.rig.protocols.pressure import DeviceState, ErrorCode, Frame, MessageType, VentReason


IMPLEMENTATIONS = ["python", pytest.param("native", marks=pytest.mark.skipif(
    shutil.which("gcc") is None, reason="no C compiler for the firmware"))]


def make(implementation, **kwargs):
    """A device of the given implementation with the PressureDevice keyword arguments."""
    if implementation == "native":
        from softarm.emulator.native_firmware import NativePressureDevice
        return NativePressureDevice(**kwargs)
    return PressureDevice(**kwargs)


class Host:
    """Talks to a device in frames, with an explicit clock."""

    def __init__(self, device):
        self.device = device
        self.decoder = wire.FrameDecoder()
        self.seq = 0

    def send(self, message_type, *fields, t=0.0, raw=None):
        self.seq = self.seq % 255 + 1
        data = raw if raw is not None else wire.encode(message_type, self.seq, *fields)
        return self.decoder.feed(self.device.receive(data, t))

    def tick(self, t):
        return self.decoder.feed(self.device.tick(t))

    def arm(self, t=0.0):
        assert self.send(MessageType.HELLO, 1, t=t)[0].type == MessageType.HELLO_REPLY
        return self.send(MessageType.ARM, t=t)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_power_up_is_vented_and_refuses_setpoints(implementation):
    device = make(implementation)
    host = Host(device)
    assert device.vented and device.state == DeviceState.DISARMED
    assert device.vent_reason == VentReason.POWER_UP
    assert host.send(MessageType.SET_PRESSURES, 100, 100, 100) == [
        Frame(MessageType.NAK, 1, (ErrorCode.NOT_ARMED,))]
    assert host.send(MessageType.ARM) == [Frame(MessageType.NAK, 2, (ErrorCode.NO_HELLO,))]
    assert host.send(MessageType.HEARTBEAT) == [Frame(MessageType.NAK, 3, (ErrorCode.NOT_ARMED,))]
    assert device.vented


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_handshake_arm_and_setpoints(implementation):
    device = make(implementation, p_max=2.5, watchdog_timeout=0.1)
    host = Host(device)
    # HELLO_REPLY: version, 3 channels, p_max in mbar, watchdog in ms.
    assert host.send(MessageType.HELLO, 1) == [Frame(MessageType.HELLO_REPLY, 1, (1, 3, 2500, 100))]
    assert host.send(MessageType.ARM) == [Frame(MessageType.ACK, 2, (DeviceState.ARMED, 0, 0, 0))]
    assert host.send(MessageType.SET_PRESSURES, 1500, 0, 750, t=0.01) == [
        Frame(MessageType.ACK, 3, (DeviceState.ARMED, 1500, 0, 750))]
    assert device.pressures == (1.5, 0.0, 0.75)
    assert host.send(MessageType.GET_STATUS, t=0.02) == [
        Frame(MessageType.STATUS, 4, (DeviceState.ARMED, VentReason.NONE, 1500, 0, 750))]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_bytes_may_arrive_one_at_a_time(implementation):
    device = make(implementation)
    Host(device).arm()
    data = wire.encode(MessageType.SET_PRESSURES, 9, 10, 20, 30)
    replies = b"".join(device.receive(data[i:i + 1], 0.001 * i) for i in range(len(data)))
    assert wire.FrameDecoder().feed(replies) == [Frame(MessageType.ACK, 9, (1, 10, 20, 30))]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_vent_command(implementation):
    device = make(implementation)
    host = Host(device)
    host.arm()
    host.send(MessageType.SET_PRESSURES, 500, 600, 700, t=0.01)
    reply = host.send(MessageType.VENT, t=0.02)
    assert reply[0].type == MessageType.ACK and reply[0].fields == (DeviceState.DISARMED, 0, 0, 0)
    assert device.vented and device.state == DeviceState.DISARMED
    assert device.vent_events[-1].reason == VentReason.COMMAND and device.vent_events[-1].t == 0.02
    assert host.send(MessageType.SET_PRESSURES, 1, 1, 1)[0].fields == (ErrorCode.NOT_ARMED,)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_watchdog_vents_when_commands_stop_and_heartbeats_feed_it(implementation):
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm(t=0.0)
    host.send(MessageType.SET_PRESSURES, 1000, 0, 0, t=0.05)
    for t in (0.12, 0.19, 0.26):  # heartbeats 70 ms apart keep it armed
        assert host.tick(t - 1e-3) == []
        assert host.send(MessageType.HEARTBEAT, t=t)[0].type == MessageType.ACK
    assert device.pressures == (1.0, 0.0, 0.0)
    assert host.tick(0.26 + 0.1) == []  # exactly the timeout: not yet
    # One clock step later it has (the firmware's clock counts milliseconds; the Python
    # reference trips 1 us after the timeout already).
    status = host.tick(0.26 + 0.1 + (1e-3 if implementation == "native" else 1e-6))
    assert status == [Frame(MessageType.STATUS, 0, (DeviceState.TRIPPED, VentReason.WATCHDOG, 0, 0, 0))]
    assert device.vented and device.vent_events[-1].reason == VentReason.WATCHDOG
    assert host.tick(1.0) == []  # trips once
    assert host.send(MessageType.SET_PRESSURES, 1, 1, 1, t=1.0)[0].fields == (ErrorCode.NOT_ARMED,)
    # Re-arming starts a fresh watchdog period.
    assert host.send(MessageType.ARM, t=2.0)[0].fields[0] == DeviceState.ARMED
    assert host.tick(2.05) == []


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_any_valid_frame_feeds_the_watchdog(implementation):
    # Spec: "every valid frame (any type) restarts it", GET_STATUS included.
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm(t=0.0)
    for t in (0.08, 0.16, 0.24):
        assert host.tick(t - 0.001) == []
        assert host.send(MessageType.GET_STATUS, t=t)[0].type == MessageType.STATUS
    assert device.state == DeviceState.ARMED
    assert host.tick(0.341)[0].fields[1] == VentReason.WATCHDOG


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_receive_runs_the_watchdog_first(implementation):
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm(t=0.0)
    assert host.tick(0.05) == [] and host.tick(0.1) == []
    # A setpoint arriving 160 ms after the last valid frame finds the device tripped.
    replies = host.send(MessageType.SET_PRESSURES, 100, 100, 100, t=0.16)
    assert [f.type for f in replies] == [MessageType.STATUS, MessageType.NAK]
    assert device.vented


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_a_late_caller_does_not_trip_on_bytes_that_waited_for_it(implementation):
    # The emulator was descheduled for 0.5 s: the setpoint may have arrived on
    # time, so it is served; the watchdog then counts from it.
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm(t=0.0)
    assert host.send(MessageType.SET_PRESSURES, 100, 100, 100, t=0.5)[0].type == MessageType.ACK
    assert host.tick(0.55) == []
    assert host.tick(0.601)[0].fields[:2] == (DeviceState.TRIPPED, VentReason.WATCHDOG)
    # A late caller with nothing valid in the batch still trips.
    host.send(MessageType.ARM, t=1.0)
    replies = host.send(None, raw=b"\x13\x37\x00", t=1.5)
    assert [f.type for f in replies] == [MessageType.NAK, MessageType.STATUS]
    assert device.vented


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_corrupt_frames_beyond_the_limit_vent(implementation):
    device = make(implementation, corrupt_limit=3)
    host = Host(device)
    host.arm()
    host.send(MessageType.SET_PRESSURES, 800, 0, 0)
    bad = bytearray(wire.encode(MessageType.SET_PRESSURES, 50, 900, 0, 0))
    bad[3] ^= 0x10
    for _ in range(2):
        assert host.send(None, raw=bytes(bad)) == [Frame(MessageType.NAK, 0, (ErrorCode.BAD_FRAME,))]
    assert device.pressures == (0.8, 0.0, 0.0)  # two in a row are tolerated
    host.send(MessageType.HEARTBEAT)  # a valid frame resets the count
    for _ in range(2):
        host.send(None, raw=bytes(bad))
    assert not device.vented
    replies = host.send(None, raw=bytes(bad))
    assert replies == [Frame(MessageType.NAK, 0, (ErrorCode.BAD_FRAME,)),
                       Frame(MessageType.STATUS, 0, (DeviceState.TRIPPED, VentReason.CORRUPT_FRAMES, 0, 0, 0))]
    assert device.vented and device.corrupt_frames == 5


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_setpoint_above_p_max_vents(implementation):
    device = make(implementation, p_max=2.0)
    host = Host(device)
    host.arm()
    host.send(MessageType.SET_PRESSURES, 1000, 1000, 0)
    reply = host.send(MessageType.SET_PRESSURES, 2001, 0, 0)
    assert reply == [Frame(MessageType.NAK, host.seq, (ErrorCode.OUT_OF_RANGE,))]
    assert device.vented and device.state == DeviceState.TRIPPED
    assert device.vent_reason == VentReason.OUT_OF_RANGE


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_wrong_version_cannot_arm_and_hello_vents_an_armed_device(implementation):
    device = make(implementation)
    host = Host(device)
    assert host.send(MessageType.HELLO, 7)[0].fields[0] == 1  # reports its own version
    assert host.send(MessageType.ARM)[0].fields == (ErrorCode.NO_HELLO,)
    host.arm()
    host.send(MessageType.SET_PRESSURES, 300, 300, 300)
    host.send(MessageType.HELLO, 1)
    assert device.vented and device.state == DeviceState.DISARMED


def _raw_frame(type_byte, seq, body=b""):
    """An intact frame (COBS, CRC) of any type byte, known or not."""
    payload = bytes((type_byte, seq)) + body
    return wire.cobs_encode(payload + wire.crc16(payload).to_bytes(2, "big")) + b"\x00"


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_device_to_host_types_are_refused(implementation):
    device = make(implementation)
    host = Host(device)
    assert host.send(MessageType.ACK, 1, 0, 0, 0) == [Frame(MessageType.NAK, 1, (ErrorCode.UNKNOWN_TYPE,))]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_an_unknown_type_is_refused_by_name_and_changes_nothing_else(implementation):
    # Spec (Device behaviour 9): an intact frame of an unknown type gets NAK UNKNOWN_TYPE
    # with its own seq; it neither feeds the watchdog nor counts as a corrupt frame. (The
    # reference device used to answer BAD_FRAME with seq 0 and count it towards the trip.)
    device = make(implementation, watchdog_timeout=0.1, corrupt_limit=3)
    host = Host(device)
    host.arm(t=0.0)
    host.send(MessageType.SET_PRESSURES, 500, 0, 0, t=0.0)
    for k, t in enumerate((0.03, 0.06, 0.09)):
        assert host.send(None, raw=_raw_frame(0x42, 17 + k), t=t) == [
            Frame(MessageType.NAK, 17 + k, (ErrorCode.UNKNOWN_TYPE,))]
    assert device.state == DeviceState.ARMED and device.corrupt_frames == 0
    # No watchdog feed: 0.1 s after the last setpoint (t = 0) the device vents.
    assert host.tick(0.101)[0].fields[:2] == (DeviceState.TRIPPED, VentReason.WATCHDOG)
    # Reply types sent to the device do not feed it either.
    host.arm(t=1.0)
    host.send(MessageType.ACK, 1, 0, 0, 0, t=1.05)
    assert host.tick(1.101)[0].fields[1] == VentReason.WATCHDOG


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_a_request_with_seq_0_is_malformed(implementation):
    # Spec: hosts number requests 1..255; seq 0 marks device frames that answer no
    # request, so a request carrying it is not acted on: NAK BAD_FRAME (seq 0), counted
    # towards the corrupt-frame trip, like any malformed frame.
    device = make(implementation, corrupt_limit=3)
    host = Host(device)
    host.arm()
    host.send(MessageType.SET_PRESSURES, 700, 0, 0)
    zero = wire.encode(MessageType.SET_PRESSURES, 0, 900, 900, 900)
    assert host.send(None, raw=zero) == [Frame(MessageType.NAK, 0, (ErrorCode.BAD_FRAME,))]
    assert device.pressures == (0.7, 0.0, 0.0) and device.corrupt_frames == 1
    host.send(None, raw=zero)
    replies = host.send(None, raw=zero)
    assert replies[-1] == Frame(MessageType.STATUS, 0, (DeviceState.TRIPPED, VentReason.CORRUPT_FRAMES, 0, 0, 0))


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_arm_while_armed_keeps_the_setpoints_and_arm_after_a_trip_needs_no_new_hello(implementation):
    # Spec (Device behaviour 3): ARM while ARMED changes nothing (ACK with the setpoints
    # held); after the device tripped, ARM re-arms at 0 bar within the same session.
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm(t=0.0)
    host.send(MessageType.SET_PRESSURES, 400, 300, 200, t=0.01)
    assert host.send(MessageType.ARM, t=0.02) == [Frame(MessageType.ACK, host.seq, (DeviceState.ARMED, 400, 300, 200))]
    assert host.tick(0.2)[0].fields[:2] == (DeviceState.TRIPPED, VentReason.WATCHDOG)
    assert host.send(MessageType.SET_PRESSURES, 1, 1, 1, t=0.21)[0].fields == (ErrorCode.NOT_ARMED,)
    assert host.send(MessageType.HEARTBEAT, t=0.22)[0].fields == (ErrorCode.NOT_ARMED,)
    assert host.send(MessageType.ARM, t=0.23) == [Frame(MessageType.ACK, host.seq, (DeviceState.ARMED, 0, 0, 0))]


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_watchdog_accuracy_bounds(implementation):
    # Spec (Device behaviour 7): not before the announced timeout after the last valid
    # frame, and within 5 ms after it (the reference checks on every call; the emulator
    # calls it every millisecond).
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm(t=1.0)
    t = 1.0
    while True:
        t += 0.0005
        out = host.tick(t)
        if out:
            break
    assert 0.1 < t - 1.0 <= 0.1 + 0.005


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_a_device_with_sensors_announces_them_and_reports_them_in_every_ack(implementation):
    # docs/pressure-protocol.md, "Measured pressures": HELLO_REPLY_SENSED (bit mask of the
    # chambers with a sensor), then ACK_MEASURED: held setpoints, then what the sensors read.
    reading = [(0, 0, 0)]
    device = make(implementation, sensors=lambda now: reading[0])
    host = Host(device)
    assert host.send(MessageType.HELLO, 1) == [Frame(MessageType.HELLO_REPLY_SENSED, 1, (1, 3, 2500, 100, 0b111))]
    assert host.send(MessageType.ARM) == [Frame(MessageType.ACK_MEASURED, 2, (DeviceState.ARMED, 0, 0, 0, 0, 0, 0))]
    reading[0] = (1480, 3, 744)
    assert host.send(MessageType.SET_PRESSURES, 1500, 0, 750, t=0.01) == [
        Frame(MessageType.ACK_MEASURED, 3, (DeviceState.ARMED, 1500, 0, 750, 1480, 3, 744))]
    assert host.send(MessageType.VENT, t=0.02)[0].type == MessageType.ACK_MEASURED


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
def test_fault_hooks_corrupt_replies_and_stall(implementation):
    device = make(implementation, watchdog_timeout=0.1)
    host = Host(device)
    host.arm()
    device.faults.corrupt_replies = 1
    assert host.send(MessageType.HEARTBEAT) == []
    assert len(host.decoder.errors) == 1 and "CRC" in str(host.decoder.errors[0])
    assert host.send(MessageType.HEARTBEAT)[0].type == MessageType.ACK  # only one was corrupted
    device.faults.stalled = True
    assert host.send(MessageType.SET_PRESSURES, 500, 0, 0, t=0.01) == []
    assert host.tick(5.0) == []  # a hung firmware runs no watchdog either
    assert device.pressures == (0.0, 0.0, 0.0)


def test_bad_construction():
    with pytest.raises(ValueError, match="p_max"):
        PressureDevice(p_max=0.0)
    with pytest.raises(ValueError, match="watchdog_timeout"):
        PressureDevice(watchdog_timeout=0.0)
    with pytest.raises(ValueError, match="corrupt_limit"):
        PressureDevice(corrupt_limit=0)


@pytest.mark.parametrize("implementation", IMPLEMENTATIONS)
@settings(deadline=None, max_examples=200)
@given(st.lists(st.one_of(
    st.binary(max_size=30),
    st.tuples(st.sampled_from(list(MessageType)), st.integers(0, 255),
              st.lists(st.integers(0, 0xFFFF), max_size=5)),
), max_size=30))
def test_no_byte_stream_crashes_the_device_or_exceeds_p_max(implementation, chunks):
    """Fuzz: junk and well-formed frames with random fields, interleaved."""
    device = make(implementation, p_max=2.0)
    Host(device).arm(t=0.0)  # armed, so random setpoints are applied or refused
    t = 0.0
    for chunk in chunks:
        if isinstance(chunk, tuple):
            kind, seq, fields = chunk
            try:
                chunk = wire.encode(kind, seq, *fields)
            except ValueError:
                continue  # wrong field count or range for that type
        t += 0.01
        reply = device.receive(chunk, t)
        for frame in wire.FrameDecoder().feed(reply):
            assert frame.type >= 0x80  # the device only ever sends device frames
        assert all(0.0 <= p <= 2.0 for p in device.pressures)
        assert device.state in tuple(DeviceState)
