"""AuroraTracker: settings, life cycle, frames and every failure, over real pseudo-terminals."""

import importlib.util
import math
import socket
import threading
import time

import numpy as np
import pytest

from softarm.rig.protocols import ndi
from softarm.emulator.ndi_device import WIRED_HANDLE, AuroraDevice
from softarm.emulator.ndi_server import AuroraPtyServer
from softarm.rig.orientation import bending_angle, sensor_quaternion
from softarm.rig.tracker import AuroraTracker, FrameStatus, TrackerError, TrackerSettings

IDENTITY = (1.0, 0.0, 0.0, 0.0)
BACKENDS = ["pyserial", pytest.param("ndicapi", marks=pytest.mark.skipif(
    importlib.util.find_spec("ndicapy") is None, reason="ndicapi not installed"))]


def ramp(t):
    return sensor_quaternion(0.1 + 0.2 * t, 0.0)


@pytest.fixture
def device():
    return AuroraDevice()


@pytest.fixture
def server(device):
    with AuroraPtyServer(device, ramp) as running:
        yield running


def wait_until(predicate, timeout=3.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.005)
    return False


def read_error(tracker, timeout=3.0):
    """The TrackerError read() raises within ``timeout`` (None if it never does)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            tracker.read()
        except TrackerError as exc:
            return exc
        time.sleep(0.005)
    return None


# -- settings ------------------------------------------------------------------

def test_each_bad_setting_has_its_own_message_and_nothing_is_opened(monkeypatch):
    import serial
    opened = []
    monkeypatch.setattr(serial, "serial_for_url", lambda *a, **k: opened.append(a))
    settings = TrackerSettings(port=" ", baud=12345, backend="magic", port_handle=300, rom_path="/no/such.rom",
                               reply="gx", frame_rate=0.0, reply_timeout=-1, reset_timeout=100,
                               poll_period=5.0, max_bad_replies=-1)
    problems = settings.problems()
    fields = [p.split(":")[0] for p in problems]
    assert fields == ["port", "baud", "backend", "port_handle", "rom_path", "reply", "frame_rate",
                      "poll_period", "reply_timeout", "reset_timeout", "max_bad_replies"]
    # The same rule as the configuration's ports.tracker_baud (the rates NDI COMM can set).
    assert "must be one of 9600, 14400, 19200, 38400, 57600, 115200, 921600, 1228739" in problems[1]
    with pytest.raises(ValueError) as err:
        AuroraTracker(settings)
    assert all(p in str(err.value) for p in problems)
    assert TrackerSettings(port="socket://h:1", backend="ndicapi").problems() == [
        "backend: ndicapi opens device paths only, not the URL 'socket://h:1'; use 'pyserial'"]
    # A valid configuration opens nothing either, until connect().
    AuroraTracker(TrackerSettings(port="/dev/ttyUSB9", backend="pyserial"))
    assert opened == []


def test_auto_backend():
    assert TrackerSettings(port="socket://h:1").resolved_backend() == "pyserial"
    assert TrackerSettings(port="/dev/ttyUSB0", backend="pyserial").resolved_backend() == "pyserial"
    # Not ndicapi, even where it is installed: its C parser crashes on some replies.
    assert TrackerSettings(port="/dev/ttyUSB0").resolved_backend() == "pyserial"
    assert TrackerSettings(port="/dev/ttyUSB0", backend="ndicapi").resolved_backend() == "ndicapi"


@pytest.mark.skipif(importlib.util.find_spec("ndicapy") is None, reason="ndicapi not installed")
def test_ndicapi_runs_outside_the_host_process_and_its_crash_is_a_tracker_error(server):
    import os
    import signal

    tracker = AuroraTracker(TrackerSettings(port=server.name, backend="ndicapi"))
    tracker.connect()
    try:
        tracker.start()
        worker = tracker._backend._worker._process  # ndicapi runs in this child, not in the host
        assert worker.pid != os.getpid() and worker.poll() is None
        os.kill(worker.pid, signal.SIGSEGV)  # what ndicapi did on a garbled BX reply
        error = read_error(tracker)
        assert error is not None and error.kind == "crashed"
        assert "SIGSEGV" in str(error) and "pyserial" in str(error)
    finally:
        tracker.close()
        tracker.close()


def test_from_rig_config():
    from softarm.rig.config import PortsConfig, RigConfig
    config = RigConfig(ports=PortsConfig(pressure_port="loop://", tracker_port="/dev/ttyUSB3"))
    tracker = AuroraTracker.from_config(config)
    assert tracker.settings.port == "/dev/ttyUSB3" and tracker.settings.baud == config.ports.tracker_baud
    assert tracker.state == "closed"


# -- normal operation --------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("reply", ["bx", "tx"])
def test_life_cycle_and_frames(server, device, backend, reply, monkeypatch):
    import serial.tools.list_ports
    # Pinned port: enumerating serial ports is never needed.
    monkeypatch.setattr(serial.tools.list_ports, "comports", lambda *a: pytest.fail("ports enumerated"))
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend, reply=reply))
    with pytest.raises(TrackerError, match="start"):
        tracker.read()
    tracker.connect()
    assert tracker.handle == WIRED_HANDLE and "AURORA" in tracker.firmware
    first = tracker.start()
    assert first.status is FrameStatus.OK
    frame = tracker.wait_for_frame(first.frame_number + 7, timeout=2.0)
    assert frame is not None and frame.frame_number > first.frame_number + 7
    assert read_latest_angle(tracker) == pytest.approx(0.1 + 0.2 * device_time(server, device), abs=0.02)
    # Frames are stamped when they first arrived: age below one frame plus a poll period.
    latest = tracker.read()
    assert 0.0 <= time.monotonic() - latest.t_host < 0.025 + 0.0125 + 0.02
    stats = tracker.poll_stats()
    assert stats.bad_replies == 0 and stats.frames >= 8 and stats.round_trip_p50_ms < 20.0
    tracker.stop()
    tracker.stop()
    tracker.close()
    tracker.close()
    assert list(device.commands)[-2:] == ["TSTOP", "COMM"]  # back to 9600 for the next session
    assert device.baud == 9600


def read_latest_angle(tracker):
    return bending_angle(tracker.read().quaternion, IDENTITY, 0.0)


def device_time(server, device):
    # The device's latched frame k covers [k, k+1) / 40 s of server time.
    return (device.frame_number(0.0) - 1) / 40.0


def test_connect_twice_and_start_before_connect_are_errors(server):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend="pyserial"))
    with pytest.raises(TrackerError, match="connect"):
        tracker.start()
    tracker.connect()
    with pytest.raises(TrackerError, match="while connected"):
        tracker.connect()
    tracker.close()


def test_requested_port_handle_must_exist(server):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend="pyserial", port_handle=0x0B))
    with pytest.raises(TrackerError, match=r"0x0B is not enabled .* \(enabled: 0x0A\); check that the sensor"):
        tracker.connect()
    assert tracker.state == "closed"


@pytest.mark.parametrize("backend", BACKENDS)
def test_tool_definition_file_is_written_with_pvwr(server, device, tmp_path, backend):
    rom = tmp_path / "tool.rom"
    rom.write_bytes(bytes(range(100)))
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend, rom_path=str(rom)))
    tracker.connect()
    # 64-byte PVWR chunks, zero padded: 100 bytes -> 2 chunks.
    assert list(device.commands).count("PVWR") == 2
    assert tracker.handle == 0x01  # the PHRQ handle comes first among the enabled ones
    assert tracker.start().status is FrameStatus.OK
    tracker.close()


def test_socket_url(device):
    # Any pyserial URL works with the pyserial backend: here socket://.
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    stop = threading.Event()

    def serve():
        connection, _ = listener.accept()
        connection.settimeout(0.01)
        t0 = time.monotonic()
        with connection:
            while not stop.is_set():
                try:
                    data = connection.recv(4096)
                except socket.timeout:
                    continue
                if not data:
                    break
                connection.sendall(device.feed(data, time.monotonic() - t0))

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        tracker = AuroraTracker(TrackerSettings(port=f"socket://127.0.0.1:{port}", backend="auto"))
        tracker.connect()
        assert tracker.start().status is FrameStatus.OK
        tracker.close()
    finally:
        stop.set()
        thread.join()
        listener.close()


# -- sensor status -------------------------------------------------------------------

@pytest.mark.parametrize("fault, value, status", [
    ("missing", True, FrameStatus.MISSING),
    ("out_of_volume", "partial", FrameStatus.OUT_OF_VOLUME),
    ("out_of_volume", "full", FrameStatus.OUT_OF_VOLUME),
])
@pytest.mark.parametrize("backend", BACKENDS)
def test_sensor_status_is_reported(server, device, fault, value, status, backend):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend))
    tracker.connect()
    first = tracker.start()
    setattr(device.faults, fault, value)
    frame = tracker.wait_for_frame(first.frame_number + 2, timeout=2.0)
    assert frame.status is status
    if status is FrameStatus.MISSING:
        assert all(math.isnan(c) for c in frame.quaternion)
    tracker.close()


# -- failures ---------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
def test_corrupted_replies_fail_after_the_tolerated_number(server, device, backend):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend, max_bad_replies=3))
    tracker.connect()
    tracker.start()
    device.faults.corrupt_probability = 1.0
    error = read_error(tracker)
    assert error is not None and error.kind == "protocol"
    assert "check the cable" in str(error)
    assert tracker.poll_stats().bad_replies == 3
    tracker.close()


def test_occasional_corruption_is_tolerated(server, device):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend="pyserial", max_bad_replies=6))
    tracker.connect()
    first = tracker.start()
    # One reply in five corrupted: six in a row (the limit) has probability 6e-5 per poll.
    device.faults.corrupt_probability = 0.2
    frame = tracker.wait_for_frame(first.frame_number + 20, timeout=3.0)
    assert frame is not None
    assert tracker.poll_stats().bad_replies > 0
    tracker.close()


@pytest.mark.parametrize("backend", BACKENDS)
def test_stall_gives_stale_frames_then_a_timeout(server, device, backend):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend, reply_timeout=0.2))
    tracker.connect()
    tracker.start()
    device.faults.stall = True
    time.sleep(0.05)
    stale = tracker.read().frame_number
    time.sleep(0.05)
    assert tracker.read().frame_number == stale  # no new frame, and read() does not block
    error = read_error(tracker, timeout=7.0)  # ndicapi waits its own 5 s
    assert error is not None and error.kind == "timeout" and "timed out" in str(error)
    start = time.monotonic()
    tracker.close()
    assert time.monotonic() - start < 1.0


@pytest.mark.parametrize("backend", BACKENDS)
def test_vanished_port(device, backend):
    server = AuroraPtyServer(device, ramp).start()
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend, reply_timeout=0.2))
    tracker.connect()
    tracker.start()
    server.stop()
    error = read_error(tracker, timeout=7.0)
    assert error is not None and error.kind in ("vanished", "timeout")
    assert "switched on" in str(error)
    tracker.close()
    tracker.close()


def test_no_device_on_the_port_times_out_with_advice():
    from softarm.emulator.pty_port import PtyPort
    silent = PtyPort("tracker")  # nobody answers
    try:
        tracker = AuroraTracker(TrackerSettings(port=silent.name, backend="pyserial", reply_timeout=0.1,
                                                reset_timeout=0.2))
        with pytest.raises(TrackerError) as err:
            tracker.connect()
    finally:
        silent.close()
    assert err.value.kind == "timeout"
    assert "no reply to BREAK" in str(err.value) and "switched on" in str(err.value)
    assert tracker.state == "closed"


class BaudAwareSerial:
    """In-memory serial port: the device only understands the host at its own baud rate."""

    def __init__(self, device):
        self.device = device
        self.baudrate = 9600
        self.is_open = True
        self._out = bytearray()
        self.breaks = 0
        self.t0 = time.monotonic()

    def write(self, data):
        if self.baudrate == self.device.baud:
            self._out += self.device.feed(data, time.monotonic() - self.t0)
        return len(data)

    @property
    def in_waiting(self):
        return len(self._out)

    def read(self, size=1):
        if not self._out:
            time.sleep(0.001)
        data, self._out[:] = bytes(self._out[:size]), self._out[size:]
        return data

    def reset_input_buffer(self):
        self._out.clear()

    def send_break(self, duration=0.25):
        self.breaks += 1
        self._out += self.device.serial_break()

    def close(self):
        self.is_open = False


def test_a_device_left_at_115200_is_reset_with_a_break():
    # A previous session crashed after COMM: the device listens at 115200, the host
    # starts at 9600, INIT gets no answer; the break brings the device back to 9600.
    from softarm.rig.tracker_backends import SerialBackend
    device = AuroraDevice()
    device.baud = 115200
    port = BaudAwareSerial(device)
    settings = TrackerSettings(port="/dev/ttyUSB0", backend="pyserial", reply_timeout=0.05)
    tracker = AuroraTracker(settings, backend=SerialBackend(settings, serial_for_url=lambda *a, **k: port))
    tracker.connect()
    assert port.breaks == 1 and port.baudrate == 115200 == device.baud
    assert tracker.start().status is FrameStatus.OK
    tracker.close()
    assert device.baud == 9600  # left at 9600 for the next session


def test_frame_clock_removes_the_arrival_jitter():
    # Frames measured every 25 ms arrive 2-14 ms later (polling phase and transfer).
    # Once the shortest delay (2 ms) has been seen, t_frame = measured + 2 ms exactly.
    from softarm.rig.tracker import FrameClock
    rng = np.random.default_rng(4)
    clock = FrameClock(40.0)
    delays = rng.uniform(0.002, 0.014, 400)
    delays[10] = 0.002
    times = [clock.time(n, 5.0 + n / 40.0 + delays[n]) for n in range(400)]
    for n in range(11, 400):
        assert times[n] == pytest.approx(5.0 + n / 40.0 + 0.002, abs=2e-4 * ((n - 10) / 40 + 0.012) + 1e-9)  # drift allowance
    assert all(t <= 5.0 + n / 40.0 + d + 1e-12 for n, (t, d) in enumerate(zip(times, delays)))


def test_frame_clock_follows_a_drifting_tracker_clock():
    # Tracker clock 100 ppm slow (within the 200 ppm allowance), constant 3 ms delay:
    # the estimate stays within a fraction of a millisecond of the truth over 10 minutes.
    from softarm.rig.tracker import FrameClock
    clock = FrameClock(40.0)
    for n in range(0, 24000, 7):
        true = n / 40.0 * (1 + 1e-4)
        assert clock.time(n, true + 0.003) == pytest.approx(true + 0.003, abs=5e-4)


def test_frame_times_over_a_pseudo_terminal(server):
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend="pyserial"))
    tracker.connect()
    frame = tracker.start()
    frames = [frame]
    for _ in range(20):
        frame = tracker.wait_for_frame(frame.frame_number, timeout=1.0)
        frames.append(frame)
    tracker.close()
    assert all(f.t_frame <= f.t_host + 1e-12 for f in frames)
    assert all(b.t_frame > a.t_frame for a, b in zip(frames, frames[1:]))


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_device_left_tracking_by_a_dead_host_is_stopped_first(server, device, backend):
    # INIT is refused (ERROR0C) while tracking: the adapter sends TSTOP and INIT again.
    for command in ("INIT", "PINIT", "PENA", "TSTART"):
        device.feed(ndi.encode_command(command, {"PINIT": "0A", "PENA": "0AD"}.get(command, "")), 0.0)
    assert device.tracking
    tracker = AuroraTracker(TrackerSettings(port=server.name, backend=backend))
    tracker.connect()
    assert tracker.start().status is FrameStatus.OK
    tracker.close()
    assert list(device.commands)[4:7] == ["INIT", "TSTOP", "INIT"]


def test_frame_clock_stamps_give_the_velocity_estimate_of_exact_stamps():
    # Sine of eq. (37) sampled at 40 Hz with 0.035 rad noise, arriving after a uniform
    # 0-12.5 ms polling delay; alpha-beta filter read at 100 Hz. Stamping frames with
    # FrameClock gives the velocity error of exact measurement times (to 2 %), and a
    # smaller one than stamping them with their arrival (by more than 5 %; measured 12 %).
    from softarm.rig.tracker import FrameClock
    from softarm.rig.velocity import AlphaBetaFilter
    rng = np.random.default_rng(0)
    n = 40 * 60
    measured_at = np.arange(1, n + 1) / 40.0
    z = 0.5 * np.sin(measured_at) + rng.normal(0.0, 0.035, n)
    arrival = measured_at + rng.uniform(0.0, 0.0125, n) + 0.0006
    clock = FrameClock(40.0)
    frame_clock = np.array([clock.time(k + 1, a) for k, a in enumerate(arrival)])

    def velocity_rms(stamps):
        f = AlphaBetaFilter(0.5, 0.1)
        f.reset(stamps[0], z[0])
        k, errors = 1, []
        for tick in np.arange(arrival[1], measured_at[-1], 0.01):
            while k < n and arrival[k] <= tick:
                f.update(stamps[k], z[k])
                k += 1
            errors.append(f.predict(tick).qd - 0.5 * np.cos(tick))
        return np.sqrt(np.mean(np.square(errors[500:])))

    exact, by_clock, by_arrival = velocity_rms(measured_at), velocity_rms(frame_clock), velocity_rms(arrival)
    assert by_clock == pytest.approx(exact, rel=0.02)
    assert by_clock < 0.95 * by_arrival
