"""Host pressure link against the device state machine over real pseudo-terminals and sockets."""

import math
import os
import select
import socket
import threading
import time
import tty

import pytest

from softarm.rig.protocols import pressure as wire
from softarm.emulator.pressure_device import PressureDevice
from softarm.rig.pressure_link import DeviceInfo, PressureLink, PressureLinkError
from softarm.rig.protocols.pressure import DeviceState, Frame, MessageType, VentReason


# Generous, for tests whose subject is not the timeout: a busy machine can
# hold the serving thread off for tens of milliseconds.
ACK_TIMEOUT = 0.5


class PtyDeviceServer:
    """Serves a PressureDevice on the master side of a pseudo-terminal, in a thread."""

    def __init__(self, device, reply_filter=None):
        self.device = device
        self.reply_filter = reply_filter
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo before the host configures the port
        self.name = os.ttyname(self._slave)
        self.lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self.master], [], [], 0.001)
                data = os.read(self.master, 4096) if ready else b""
            except OSError:
                return  # the master was closed (vanish) or the slave hung up
            with self.lock:
                out = self.device.receive(data, time.monotonic()) if data else self.device.tick(time.monotonic())
            if out and self.reply_filter is not None:
                out = self.reply_filter(out)
            if out:
                try:
                    os.write(self.master, out)
                except OSError:
                    return

    def vanish(self):
        """Like pulling the USB cable: the device end disappears."""
        self._stop.set()
        self._thread.join(1.0)
        os.close(self.master)
        self.master = None

    def close(self):
        self._stop.set()
        self._thread.join(1.0)
        for fd in (self.master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass


@pytest.fixture
def serve():
    servers = []

    def start(device=None, **kwargs):
        server = PtyDeviceServer(device or PressureDevice(p_max=2.5, watchdog_timeout=0.1), **kwargs)
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.close()


def wait_for(condition, timeout=1.0):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.001)
    return True


def assert_safe_failure(info, link, fragment, kind):
    """The error says what went wrong and what to check, and the link is closed."""
    assert info.value.kind == kind
    text = str(info.value)
    assert fragment in text, text
    assert "VENT sent" in text or "VENT could not be written" in text
    assert not link.is_open


@pytest.mark.parametrize("ack_mode", ["sync", "pipelined"])
def test_handshake_set_ack_vent_over_a_pty(serve, ack_mode):
    server = serve()
    device = server.device
    link = PressureLink(server.name, ack_mode=ack_mode, ack_timeout=ACK_TIMEOUT)
    # Device reply: protocol 1, 3 channels, p_max 2.5 bar, watchdog 100 ms.
    assert link.connect() == DeviceInfo(1, 3, 2.5, 0.1)
    link.start()
    assert device.state == DeviceState.ARMED and device.vented
    for i in range(50):
        sent = link.set_pressures((0.5, 1.0, 0.01 * i))
        assert sent == pytest.approx((0.5, 1.0, 0.01 * i), abs=5e-4)  # 1 mbar wire resolution
    link.heartbeat()  # also collects the last pipelined ACK
    assert device.pressures == pytest.approx((0.5, 1.0, 0.49))
    assert link.last_ack.state == DeviceState.ARMED
    assert link.wait_stats()["count"] == 50
    link.vent()
    assert device.vented and device.state == DeviceState.DISARMED
    assert device.vent_events[-1].reason == VentReason.COMMAND
    with pytest.raises(PressureLinkError, match="before start") as info:
        link.set_pressures((0.2, 0.2, 0.2))  # disarmed: refused on the host
    assert info.value.kind == "usage" and link.is_open
    link.start()  # arming again after a vent is allowed
    link.set_pressures((0.2, 0.2, 0.2))
    link.stop()
    assert device.vented
    link.close()
    link.close()  # safe twice
    assert not link.is_open


def test_setpoints_are_clamped_to_the_lower_of_host_and_device_limits(serve):
    server = serve(PressureDevice(p_max=1.2))
    link = PressureLink(server.name, p_max=2.0, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    link.connect()
    assert link.p_max == 1.2
    link.start()
    assert link.set_pressures((3.0, -1.0, 0.7)) == (1.2, 0.0, 0.7)
    assert server.device.pressures == (1.2, 0.0, 0.7)
    assert server.device.state == DeviceState.ARMED  # never saw a setpoint above its limit
    link.close()


def test_keep_alive_holds_the_device_armed_without_setpoints(serve):
    server = serve()
    link = PressureLink(server.name, heartbeat_period=0.02, ack_timeout=ACK_TIMEOUT)
    link.connect()
    link.start()
    link.set_pressures((0.3, 0.0, 0.0))
    assert not link.keep_alive()  # just sent a setpoint: nothing due
    time.sleep(0.021)
    assert link.keep_alive()  # due after one heartbeat period
    assert not link.keep_alive()  # and not again at once
    sent = 0
    end = time.monotonic() + 0.25  # 2.5 watchdog periods
    while time.monotonic() < end:
        sent += link.keep_alive()
        time.sleep(0.002)
    # About 12 heartbeats at 20 ms; a busy machine may delay some, so ask for few.
    assert sent >= 3
    assert server.device.state == DeviceState.ARMED
    assert server.device.pressures == (0.3, 0.0, 0.0)
    assert not any(e.reason == VentReason.WATCHDOG for e in server.device.vent_events)
    link.close()


def test_watchdog_vents_when_commands_stop_and_the_host_then_fails_safe(serve):
    server = serve()
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    link.connect()
    link.start()
    before = time.monotonic()  # the device hears the setpoint after this, and nothing more
    link.set_pressures((1.0, 0.5, 0.0))
    assert server.device.pressures == (1.0, 0.5, 0.0)
    assert wait_for(lambda: server.device.vented, timeout=1.0)
    # The device vented on its own after its 100 ms watchdog (the server polls every 1 ms).
    event = server.device.vent_events[-1]
    assert event.reason == VentReason.WATCHDOG
    assert 0.1 <= event.t - before < 0.3
    with pytest.raises(PressureLinkError) as info:
        link.set_pressures((1.0, 0.5, 0.0))
    assert_safe_failure(info, link, "device vented on its own (reason WATCHDOG)", "device_vented")


@pytest.mark.parametrize("ack_mode", ["sync", "pipelined"])
def test_corrupt_reply_vents_then_raises(serve, ack_mode):
    server = serve()
    link = PressureLink(server.name, ack_mode=ack_mode, ack_timeout=ACK_TIMEOUT)
    link.connect()
    link.start()
    link.set_pressures((0.8, 0.0, 0.0))
    link.heartbeat()
    server.device.faults.corrupt_replies = 1
    with pytest.raises(PressureLinkError) as info:
        for _ in range(100):  # pipelined: the corrupt ACK is found at a later call
            link.set_pressures((0.9, 0.0, 0.0))
            time.sleep(0.002)
    assert_safe_failure(info, link, "corrupt frame from the device", "corrupt")
    assert "check the cable" in str(info.value)
    # The host sent VENT before giving up.
    assert wait_for(lambda: server.device.vented)
    assert server.device.vent_events[-1].reason == VentReason.COMMAND


def test_stalled_device_times_out(serve):
    server = serve()
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=0.1)
    link.connect()
    link.start()
    server.device.faults.stalled = True
    started = time.monotonic()
    with pytest.raises(PressureLinkError) as info:
        link.set_pressures((0.5, 0.5, 0.5))
    assert_safe_failure(info, link, "no ACK within 0.1 s", "timeout")
    assert time.monotonic() - started < 1.0


def test_pipelined_setpoints_do_not_wait_for_their_acks(serve):
    def slow(data):
        time.sleep(0.003)  # a slow device: every reply 3 ms late
        return data

    server = serve(reply_filter=slow)
    link = PressureLink(server.name, ack_mode="pipelined", ack_timeout=ACK_TIMEOUT)
    link.connect()
    link.start()
    in_flight = []
    for i in range(20):
        link.set_pressures((0.05 * i, 0.0, 0.0))
        in_flight.append(link.unacknowledged)
    # Back-to-back setpoints pile up unacknowledged (none was waited for) ...
    assert max(in_flight) >= 5
    link.heartbeat()  # ... and every ACK is matched, in order, before the heartbeat
    assert link.unacknowledged == 0
    assert server.device.pressures == pytest.approx((0.95, 0.0, 0.0))
    link.close()


def test_pipelined_overdue_ack_is_a_fault(serve):
    server = serve()
    link = PressureLink(server.name, ack_mode="pipelined", ack_timeout=0.1)
    link.connect()
    link.start()
    link.set_pressures((0.5, 0.0, 0.0))
    link.heartbeat()  # that ACK matched
    server.device.faults.stalled = True
    link.set_pressures((0.6, 0.0, 0.0))  # its ACK will never come
    time.sleep(0.12)
    with pytest.raises(PressureLinkError) as info:
        link.set_pressures((0.7, 0.0, 0.0))
    assert_safe_failure(info, link, "no ACK within 0.1 s for setpoint request", "timeout")


def test_nak_vents_then_raises(serve):
    server = serve()
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    link.connect()
    link.start()
    with server.lock:  # the board reset behind the host's back
        server.device.state = DeviceState.DISARMED
    with pytest.raises(PressureLinkError) as info:
        link.set_pressures((0.5, 0.5, 0.5))
    assert_safe_failure(info, link, "device rejected request", "nak")
    assert "NOT_ARMED" in str(info.value)


def test_reply_with_the_wrong_sequence_number_vents_then_raises(serve):
    def shift_ack_seq(data):
        out = b""
        for frame in wire.FrameDecoder().feed(data):
            seq = frame.seq % 255 + 1 if frame.type == MessageType.ACK else frame.seq
            out += wire.encode_frame(Frame(frame.type, seq, frame.fields))
        return out

    server = serve(reply_filter=shift_ack_seq)
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    link.connect()  # HELLO_REPLY is untouched
    with pytest.raises(PressureLinkError) as info:
        link.start()
    assert_safe_failure(info, link, "carries sequence number", "protocol")
    assert wait_for(lambda: server.device.state == DeviceState.DISARMED)


def test_handshake_skips_what_a_previous_session_left_on_the_line(serve):
    # A late ACK of the previous session's closing VENT and a torn frame can
    # arrive after the host flushed its input; the session starts at HELLO_REPLY.
    first = [True]

    def stale_then_reply(data):
        if first[0]:
            first[0] = False
            return wire.encode(MessageType.ACK, 200, 0, 0, 0, 0) + b"\x12\x34\x00" + data
        return data

    server = serve(reply_filter=stale_then_reply)
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    assert link.connect().protocol_version == 1
    link.start()
    link.set_pressures((0.1, 0.2, 0.3))
    assert server.device.pressures == (0.1, 0.2, 0.3)
    link.close()


def test_two_sessions_in_a_row_on_the_same_port(serve):
    server = serve()
    for _ in range(3):
        link = PressureLink(server.name, ack_timeout=ACK_TIMEOUT)
        link.connect()
        link.start()
        link.set_pressures((0.4, 0.0, 0.0))
        link.stop()
        link.close()  # writes one more VENT whose ACK nobody reads
    assert server.device.vented


def test_version_mismatch_is_refused(serve):
    server = serve(PressureDevice(protocol_version=2))
    link = PressureLink(server.name, ack_timeout=ACK_TIMEOUT)
    with pytest.raises(PressureLinkError) as info:
        link.connect()
    assert_safe_failure(info, link, "device speaks protocol version 2, this host 1", "handshake")
    assert "update the firmware" in str(info.value)


def test_vanished_port_vents_what_it_can_then_raises(serve):
    server = serve()
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    link.connect()
    link.start()
    server.vanish()
    with pytest.raises(PressureLinkError) as info:
        link.set_pressures((0.5, 0.5, 0.5))
    text = str(info.value)
    assert info.value.kind == "vanished" and "the port vanished?" in text, text
    assert "VENT" in text and not link.is_open


def test_silent_port_fails_the_handshake(serve):
    master, slave = os.openpty()
    try:
        tty.setraw(slave)
        link = PressureLink(os.ttyname(slave), connect_timeout=0.1)
        with pytest.raises(PressureLinkError) as info:
            link.connect()
        assert_safe_failure(info, link, "no HELLO reply within 0.1 s", "handshake")
        assert "port name" in str(info.value) and "baud rate" in str(info.value)
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.parametrize("device_watchdog, accepted", [(5.0, False), (0.101, False), (0.1, True), (0.05, True)])
def test_a_device_slower_than_the_watchdog_limit_is_refused(serve, device_watchdog, accepted):
    server = serve(PressureDevice(watchdog_timeout=device_watchdog))
    link = PressureLink(server.name, watchdog_limit=0.1, ack_timeout=ACK_TIMEOUT)
    if accepted:
        assert link.connect().watchdog_timeout == device_watchdog
        link.close()
        return
    with pytest.raises(PressureLinkError) as info:
        link.connect()
    assert_safe_failure(info, link, f"device watchdog {device_watchdog:g} s is longer than "
                                    "limits.watchdog_timeout 0.1 s", "handshake")
    assert server.device.state == DeviceState.DISARMED  # never armed


def test_loopback_is_detected():
    # loop:// echoes the host's own HELLO back: not a device.
    link = PressureLink("loop://", connect_timeout=0.1)
    with pytest.raises(PressureLinkError) as info:
        link.connect()
    assert_safe_failure(info, link, "expected HELLO_REPLY for request 1, got HELLO", "protocol")


def test_unopenable_port_says_what_to_check():
    link = PressureLink("/dev/softarm-no-such-port")
    with pytest.raises(PressureLinkError, match="cannot open pressure port .* check the port name") as info:
        link.connect()
    assert info.value.kind == "open"
    assert not link.is_open


def test_calls_before_connect_are_errors_and_close_is_always_safe():
    link = PressureLink("loop://")
    for call in (link.start, link.heartbeat, link.vent, lambda: link.set_pressures((0, 0, 0))):
        with pytest.raises(PressureLinkError, match="not connected"):
            call()
    link.stop()  # nothing to vent
    link.close()
    link.close()
    assert not link.keep_alive()


def test_non_finite_setpoint_vents_and_raises(serve):
    server = serve()
    with PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT) as link:
        link.connect()
        link.start()
        link.set_pressures((0.5, 0.0, 0.0))
        with pytest.raises(PressureLinkError) as info:
            link.set_pressures((math.nan, 0.0, 0.0))
        assert_safe_failure(info, link, "need 3 finite pressures", "setpoint")
    assert wait_for(lambda: server.device.vented)


class SocketDeviceServer:
    """Serves a PressureDevice on a TCP socket (``socket://127.0.0.1:PORT``), in a thread."""

    def __init__(self, device):
        self.device = device
        self.listener = socket.create_server(("127.0.0.1", 0))
        self.name = f"socket://127.0.0.1:{self.listener.getsockname()[1]}"
        self.lock = threading.Lock()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        conn, _ = self.listener.accept()
        with conn:
            conn.settimeout(0.001)
            while True:
                try:
                    data = conn.recv(4096)
                    if not data:
                        return
                except socket.timeout:
                    data = b""
                except OSError:
                    return
                with self.lock:
                    out = self.device.receive(data, time.monotonic()) if data else self.device.tick(time.monotonic())
                if out:
                    conn.sendall(out)

    def close(self):
        self._thread.join(1.0)
        self.listener.close()


@pytest.mark.parametrize("ack_mode", ["sync", "pipelined"])
@pytest.mark.parametrize("transport", ["pty", "socket"])
def test_every_documented_url_kind_in_every_ack_mode(serve, transport, ack_mode):
    # pyserial's socket:// in_waiting reports 0 or 1 whatever is buffered; a host that read
    # in_waiting bytes per period took one byte of each 13-byte ACK and failed at the
    # third setpoint in pipelined mode. 300 setpoints at a 5 ms period, every ACK checked.
    # A 1 s watchdog: the subject is the reads, not a test thread descheduled for 0.1 s.
    device = PressureDevice(p_max=2.5, watchdog_timeout=1.0)
    server = serve(device) if transport == "pty" else SocketDeviceServer(device)
    try:
        link = PressureLink(server.name, ack_mode=ack_mode, ack_timeout=ACK_TIMEOUT, watchdog_limit=1.0)
        assert link.connect().channels == 3
        link.start()
        for k in range(300):
            p = (k % 1000) / 1000  # whole mbar, so what is sent is exactly this
            assert link.set_pressures((p, 2 * p, 0.5)) == (p, 2 * p, 0.5)
            time.sleep(0.005)
        link.stop()  # settles every outstanding ACK first
        assert link.unacknowledged == 0 and link.last_ack.pressures == (0.0, 0.0, 0.0)
        # HELLO, ARM, 300 setpoints, VENT: every frame reached the device intact.
        assert device.vented and device.frames_received == 303 and device.corrupt_frames == 0
        link.close()
    finally:
        if transport == "socket":
            server.close()


def test_a_device_with_sensors_announces_them_and_every_ack_carries_measured_pressures(serve):
    measured = [(0, 0, 0)]
    server = serve(PressureDevice(sensors=lambda now: measured[0]))
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    assert link.connect().sensors == 0b111
    link.start()
    measured[0] = (480, 10, 0)
    link.set_pressures((0.5, 0.0, 0.0))
    assert link.last_ack.pressures == (0.5, 0.0, 0.0) and link.last_ack.measured == (0.48, 0.01, 0.0)
    link.close()


def test_measured_acks_from_a_device_that_announced_no_sensors_are_refused(serve):
    device = PressureDevice()
    server = serve(device)
    link = PressureLink(server.name, ack_mode="sync", ack_timeout=ACK_TIMEOUT)
    assert link.connect().sensors == 0
    device.sensors = lambda now: (0, 0, 0)  # the firmware changes its mind
    with pytest.raises(PressureLinkError) as info:
        link.start()
    assert_safe_failure(info, link, "ACK_MEASURED although its HELLO reply did not announce", "protocol")
