"""Conformance of a pressure board over its serial port, in real time: run it against your board on the bench.

    SOFTARM_PRESSURE_PORT=/dev/ttyACM0 python -m pytest --hardware tests/firmware/test_bench_conformance.py

Without ``--hardware`` the same checks run against the reference firmware's
native build on a pseudo-terminal and against the Python reference device,
so the suite itself is tested. Each check talks raw frames
(``softarm.rig.protocols.pressure``), not through the host's link, so that it
can send what the host never sends (an unknown type, seq 0, corrupt frames, a
setpoint above p_max). docs/firmware.md explains the expected output.
"""

import json
import os
import select
import shutil
import signal
import subprocess
import time

import pytest
import serial

from softarm.rig.protocols import pressure as wire
from softarm.rig.protocols.pressure import DeviceState, ErrorCode, Frame, MessageType, VentReason
from support.rig_fuzz import FuzzPressureServer, Mutator

HOST_SLACK = 0.02
"""Host-side scheduling allowance on timing checks [s] (a shared machine; a board is exact)."""


class Board:
    """Raw frames to and from a board on a serial port."""

    def __init__(self, port):
        self.serial = serial.serial_for_url(port, baudrate=115200, timeout=0.001)
        self.decoder = wire.FrameDecoder()
        self.frames = []
        self.seq = 0
        self.serial.write(b"\x00")

    def close(self):
        self.serial.close()

    def send_raw(self, data):
        self.serial.write(data)
        return time.monotonic()

    def send(self, message_type, *fields, seq=None):
        if seq is None:
            self.seq = self.seq % 255 + 1
            seq = self.seq
        return self.send_raw(wire.encode(message_type, seq, *fields))

    def read(self, count=1, timeout=0.5):
        """The next ``count`` frames (fewer on timeout), and when the last arrived."""
        deadline = time.monotonic() + timeout
        arrived = None
        self.longest_gap = 0.0  # this process's own longest pause between reads (descheduled?)
        previous = time.monotonic()
        while len(self.frames) < count and time.monotonic() < deadline:
            data = self.serial.read(max(1, self.serial.in_waiting))
            now = time.monotonic()
            self.longest_gap, previous = max(self.longest_gap, now - previous), now
            if data:
                self.frames += self.decoder.feed(data)
                arrived = time.monotonic()
        got, self.frames = self.frames[:count], self.frames[count:]
        return got, arrived

    def request(self, message_type, *fields, count=1):
        self.send(message_type, *fields)
        return self.read(count)[0]

    def hello_and_arm(self):
        reply = self.request(MessageType.HELLO, 1)
        assert reply and reply[0].type == MessageType.HELLO_REPLY, reply
        assert self.request(MessageType.ARM)[0].fields[0] == DeviceState.ARMED
        return reply[0]


def _native_pty():
    from softarm.emulator import native_firmware

    proc = subprocess.Popen([str(native_firmware.build_executable())], stdout=subprocess.PIPE, text=True)
    ready, _, _ = select.select([proc.stdout], [], [], 10)
    assert ready
    return json.loads(proc.stdout.readline())["pressure_port"], proc


@pytest.fixture(params=["native", "python", pytest.param("bench", marks=pytest.mark.hardware)])
def board(request):
    stop = None
    if request.param == "native":
        if shutil.which("gcc") is None:
            pytest.skip("no C compiler")
        port, proc = _native_pty()

        def stop():
            proc.send_signal(signal.SIGTERM)
            proc.wait(5)
    elif request.param == "python":
        server = FuzzPressureServer(Mutator(0, 0.0)).start()  # the reference device, replies intact
        port, stop = server.name, server.close
    else:
        port = os.environ.get("SOFTARM_PRESSURE_PORT")
        if not port:
            pytest.fail("set SOFTARM_PRESSURE_PORT to the board's serial port")
    b = Board(port)
    yield b
    try:
        b.send(MessageType.VENT)
        b.close()
    finally:
        if stop:
            stop()


def test_hello_reply_announces_version_channels_limit_and_watchdog(board):
    reply = board.request(MessageType.HELLO, 1)
    assert len(reply) == 1 and reply[0].type == MessageType.HELLO_REPLY and reply[0].seq == board.seq
    version, channels, p_max, watchdog = reply[0].fields
    print(f"board: protocol {version}, {channels} channels, p_max {p_max} mbar, watchdog {watchdog} ms")
    assert (version, channels) == (1, 3) and 0 < p_max <= 65535 and 0 < watchdog <= 100


def test_requests_in_order_and_their_answers(board):
    assert board.request(MessageType.HELLO, 1)[0].type == MessageType.HELLO_REPLY
    assert board.request(MessageType.SET_PRESSURES, 100, 0, 0) == [
        Frame(MessageType.NAK, board.seq, (ErrorCode.NOT_ARMED,))]
    assert board.request(MessageType.ARM) == [Frame(MessageType.ACK, board.seq, (DeviceState.ARMED, 0, 0, 0))]
    assert board.request(MessageType.SET_PRESSURES, 300, 200, 100) == [
        Frame(MessageType.ACK, board.seq, (DeviceState.ARMED, 300, 200, 100))]
    assert board.request(MessageType.HEARTBEAT)[0].fields == (DeviceState.ARMED, 300, 200, 100)
    assert board.request(MessageType.GET_STATUS) == [
        Frame(MessageType.STATUS, board.seq, (DeviceState.ARMED, VentReason.NONE, 300, 200, 100))]
    assert board.request(MessageType.VENT) == [Frame(MessageType.ACK, board.seq, (DeviceState.DISARMED, 0, 0, 0))]


def test_reply_time(board):
    board.hello_and_arm()
    trips = []
    for k in range(100):
        sent = board.send(MessageType.SET_PRESSURES, k, 0, 0)
        frames, arrived = board.read()
        assert frames and frames[0].fields[1] == k
        trips.append(arrived - sent)
    trips.sort()
    print(f"round trip p50 {trips[50] * 1e3:.2f} ms, max {trips[-1] * 1e3:.2f} ms")
    assert trips[50] < 0.005  # the spec asks for 1 ms from the last byte; a pty adds scheduling


def test_unknown_type_and_seq_0(board):
    board.hello_and_arm()
    payload = bytes((0x42, 9))
    board.send_raw(wire.cobs_encode(payload + wire.crc16(payload).to_bytes(2, "big")) + b"\x00")
    assert board.read()[0] == [Frame(MessageType.NAK, 9, (ErrorCode.UNKNOWN_TYPE,))]
    board.send(MessageType.SET_PRESSURES, 900, 900, 900, seq=0)
    assert board.read()[0] == [Frame(MessageType.NAK, 0, (ErrorCode.BAD_FRAME,))]
    assert board.request(MessageType.GET_STATUS)[0].fields[2:] == (0, 0, 0)  # not acted on


def test_corrupt_frames_in_a_row_trip_the_board(board):
    board.hello_and_arm()
    board.request(MessageType.SET_PRESSURES, 500, 0, 0)
    bad = bytearray(wire.encode(MessageType.HEARTBEAT, 77))
    bad[2] ^= 0x40
    for _ in range(3):
        board.send_raw(bytes(bad))
    frames, _ = board.read(4)
    assert frames[:3] == [Frame(MessageType.NAK, 0, (ErrorCode.BAD_FRAME,))] * 3
    assert frames[3] == Frame(MessageType.STATUS, 0, (DeviceState.TRIPPED, VentReason.CORRUPT_FRAMES, 0, 0, 0))


def test_a_setpoint_above_p_max_vents(board):
    p_max = board.hello_and_arm().fields[2]
    board.request(MessageType.SET_PRESSURES, 100, 100, 100)
    assert board.request(MessageType.SET_PRESSURES, p_max + 1, 0, 0)[0].fields == (ErrorCode.OUT_OF_RANGE,)
    assert board.request(MessageType.GET_STATUS)[0].fields == (DeviceState.TRIPPED, VentReason.OUT_OF_RANGE, 0, 0, 0)


def test_the_watchdog_vents_within_its_bounds(board):
    for attempt in range(2):
        watchdog = board.hello_and_arm().fields[3] / 1000.0
        board.request(MessageType.SET_PRESSURES, 400, 0, 0)
        last = board.send(MessageType.HEARTBEAT)
        assert board.read()[0][0].type == MessageType.ACK
        frames, arrived = board.read(timeout=watchdog + 0.5)
        assert frames == [Frame(MessageType.STATUS, 0, (DeviceState.TRIPPED, VentReason.WATCHDOG, 0, 0, 0))]
        late = arrived - last
        print(f"watchdog {watchdog * 1e3:.0f} ms: vented {late * 1e3:.1f} ms after the last request")
        # Measured once more only if this test process itself was not running for a while.
        if late <= watchdog + 0.005 + HOST_SLACK or board.longest_gap < HOST_SLACK:
            break
    assert watchdog <= late + 0.001 and late <= watchdog + 0.005 + HOST_SLACK
