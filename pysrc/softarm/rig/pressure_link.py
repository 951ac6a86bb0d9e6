"""Host adapter of the pressure link (pyserial; protocol in ``docs/pressure-protocol.md``).

Life cycle: construct (checks the settings, opens nothing) -> :meth:`connect`
(opens the port, HELLO handshake, version check) -> :meth:`start` (ARM) ->
:meth:`set_pressures` once per control period (and :meth:`keep_alive` when no
setpoint is due) -> :meth:`stop` (VENT) -> :meth:`close` (vents if it still
can; safe to call twice).

Any protocol error (corrupt frame, NAK, missing or out-of-order ACK, the
device venting on its own, a vanished port) first sends VENT, then closes the
port, then raises :class:`PressureLinkError` saying what to check.
"""

from __future__ import annotations

import math
import time
from array import array
from collections import deque
from dataclasses import dataclass
from typing import Callable, Deque, List, Optional, Sequence, Tuple

import numpy as np
import serial

from softarm.rig.protocols import pressure as wire
from softarm.errors import Problem, ProblemsError
from softarm.rig.config import RigConfig, check_values
from softarm.rig.protocols.pressure import DeviceState, ErrorCode, Frame, MessageType, VentReason

__all__ = ["Ack", "DeviceInfo", "MAX_READ", "PressureLink", "PressureLinkError"]

_HINT_WIRE = ("check the cable, the port name, that the baud rate matches the firmware's, "
              "and that nothing else has the port open")


MAX_READ = 4096
"""Most bytes taken from the port in one read pass (about 300 ACKs)."""


class PressureLinkError(RuntimeError):
    """The pressure link failed; VENT was sent first (if the port still worked).

    ``kind`` says which failure it was, for callers that map errors to faults:
    ``"open"`` (port cannot be opened), ``"usage"`` (called out of order),
    ``"handshake"`` (no or wrong HELLO reply), ``"vanished"`` (read or write
    failed), ``"corrupt"`` (bad frame from the device), ``"timeout"`` (no reply
    in time), ``"device_vented"`` (the device vented on its own: watchdog,
    corrupt frames), ``"nak"`` (request refused), ``"protocol"`` (wrong type,
    sequence number, state or setpoints in a reply), ``"setpoint"`` (a
    non-finite setpoint from the caller).
    """

    def __init__(self, message: str, kind: str = "protocol"):
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class DeviceInfo:
    """What the device reported in its HELLO reply."""

    protocol_version: int
    channels: int
    p_max: float
    """Device's own setpoint limit [bar]."""
    watchdog_timeout: float
    """Device's watchdog timeout [s]."""
    sensors: int = 0
    """Bit mask of the chambers with a pressure sensor (bit 0: chamber 1); 0 without sensors."""


@dataclass(frozen=True)
class Ack:
    """A device acknowledgement: its state and the setpoints it now holds [bar]."""

    seq: int
    state: DeviceState
    pressures: Tuple[float, float, float]
    measured: Optional[Tuple[float, float, float]] = None
    """Measured chamber pressures [bar] (devices with sensors), else None."""


class PressureLink:
    """Host end of the pressure link.

    Parameters
    ----------
    port
        pyserial URL: ``/dev/ttyACM0``, ``socket://host:port``, ``loop://``...
    baud
        Baud rate (ignored by pseudo-terminals and sockets).
    p_max
        Host-side pressure limit [bar], in (0, 2.5]; setpoints are clamped to it
        and to the device's own limit.
    ack_timeout
        Longest wait for an acknowledgement [s].
    heartbeat_period
        :meth:`keep_alive` sends a HEARTBEAT when nothing was sent for this long [s].
    ack_mode
        ``"sync"``: :meth:`set_pressures` waits for its own ACK.
        ``"pipelined"``: it matches the ACKs that have arrived to the setpoints
        sent before, sends the new one and returns at once; only an ACK
        older than ``ack_timeout`` is a fault (after a brief last wait).
    connect_timeout
        Longest wait for the HELLO reply [s].
    watchdog_limit
        Longest device watchdog accepted [s] (``limits.watchdog_timeout``): the
        handshake refuses a device that would take longer to vent on its own
        than the host's messages promise.
    serial_for_url
        Port factory (``serial.serial_for_url``); replaceable for tests.

    Raises
    ------
    ValueError
        Listing every bad setting, before any port is touched.
    """

    def __init__(self, port: str, baud: int = 115200, *, p_max: float = 2.0, ack_timeout: float = 0.02,
                 heartbeat_period: float = 0.02, ack_mode: str = "pipelined", connect_timeout: float = 1.0,
                 watchdog_limit: float = 0.1, serial_for_url: Optional[Callable[..., serial.SerialBase]] = None):
        # The configuration's own rules (softarm.rig.config): the link accepts what it does.
        problems = check_values({"ports.pressure_port": port, "ports.pressure_baud": baud, "limits.p_max": p_max,
                                 "limits.ack_timeout": ack_timeout, "limits.heartbeat_period": heartbeat_period,
                                 "limits.watchdog_timeout": watchdog_limit, "ports.pressure_ack_mode": ack_mode})
        if not (isinstance(connect_timeout, (int, float)) and math.isfinite(connect_timeout) and connect_timeout > 0):
            problems.append(Problem("connect_timeout", f"must be a positive number of seconds, not {connect_timeout!r}"))
        if problems:
            raise ProblemsError(problems, "pressure link settings")
        self.port_url = port
        self.baud = baud
        self.p_max = float(p_max)
        self.ack_timeout = float(ack_timeout)
        self.heartbeat_period = float(heartbeat_period)
        self.ack_mode = ack_mode
        self.connect_timeout = float(connect_timeout)
        self.watchdog_limit = float(watchdog_limit)
        self._factory = serial_for_url or serial.serial_for_url
        self._port: Optional[serial.SerialBase] = None
        self._decoder = wire.FrameDecoder()
        self._frames: List[Frame] = []
        self._seq = 0
        # Pipelined setpoints not yet acknowledged: (seq, mbar, time sent), oldest first.
        self._outstanding: Deque[Tuple[int, Tuple[int, ...], float]] = deque()
        self._last_sent = -math.inf
        self.device: Optional[DeviceInfo] = None
        """Set by :meth:`connect`."""
        self.armed = False
        self.last_ack: Optional[Ack] = None
        self.ack_waits = array("d")
        """Time spent in each :meth:`set_pressures` call [s] (the loop's cost of the link)."""

    @classmethod
    def from_config(cls, config: RigConfig, **kwargs) -> "PressureLink":
        """Link for a validated rig configuration (keyword arguments override it)."""
        settings = dict(port=config.ports.pressure_port, baud=config.ports.pressure_baud,
                        p_max=config.limits.p_max, ack_timeout=config.limits.ack_timeout,
                        heartbeat_period=config.limits.heartbeat_period,
                        ack_mode=config.ports.pressure_ack_mode,
                        watchdog_limit=config.limits.watchdog_timeout)
        settings.update(kwargs)
        return cls(**settings)

    # -- life cycle ---------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        """True between a successful :meth:`connect` and :meth:`close`."""
        return self._port is not None

    @property
    def unacknowledged(self) -> int:
        """Pipelined setpoints sent whose ACK has not been matched yet."""
        return len(self._outstanding)

    def connect(self) -> DeviceInfo:
        """Open the port and handshake; return the device's description.

        Raises
        ------
        PressureLinkError
            If the port cannot be opened, the device does not answer, or its
            version, channel count or limits do not fit.
        """
        if self._port is not None:
            raise PressureLinkError("connect() called twice; close() first", "usage")
        self._decoder = wire.FrameDecoder()  # nothing of a previous session survives
        self._frames.clear()
        # Reads block for at most this long, so deadlines overshoot by little.
        poll = min(self.ack_timeout / 2.0, 0.002)
        try:
            self._port = self._factory(self.port_url, baudrate=self.baud, timeout=poll, write_timeout=0.5)
        except (serial.SerialException, OSError, ValueError) as exc:
            self._port = None
            raise PressureLinkError(f"cannot open pressure port {self.port_url!r}: {exc}; check the port "
                                    "name (ls /dev/ttyACM*), that the board is plugged in and that "
                                    "nothing else has the port open", "open") from exc
        try:
            self._port.reset_input_buffer()
        except (serial.SerialException, OSError):
            pass  # sockets and some adapters cannot flush; the decoder resynchronises anyway
        # A lone delimiter ends whatever partial frame the device may hold.
        self._write(bytes((wire.DELIMITER,)))
        seq = self._send(MessageType.HELLO, wire.PROTOCOL_VERSION)
        reply = self._await(seq, self.connect_timeout, (MessageType.HELLO_REPLY, MessageType.HELLO_REPLY_SENSED),
                            "no HELLO reply within {timeout:g} s from {port!r}: " + _HINT_WIRE
                            + ", and that the firmware implements the SoftArm pressure protocol",
                            handshake=True)
        version, channels, p_max_mbar, watchdog_ms, *sensors = reply.fields
        info = DeviceInfo(version, channels, p_max_mbar / 1000.0, watchdog_ms / 1000.0,
                          sensors[0] if sensors else 0)
        problems = []
        if version != wire.PROTOCOL_VERSION:
            problems.append(f"device speaks protocol version {version}, this host {wire.PROTOCOL_VERSION}: "
                            "update the firmware or the host software")
        if channels != 3:
            problems.append(f"device reports {channels} channels, the arm has 3: check the firmware build")
        if info.p_max <= 0:
            problems.append(f"device reports p_max = {info.p_max:g} bar: check the firmware configuration")
        if info.watchdog_timeout <= self.heartbeat_period:
            problems.append(f"device watchdog {info.watchdog_timeout:g} s is not longer than the heartbeat "
                            f"period {self.heartbeat_period:g} s: lower limits.heartbeat_period")
        if info.watchdog_timeout > self.watchdog_limit + 0.5e-3:  # the wire carries whole ms
            problems.append(f"device watchdog {info.watchdog_timeout:g} s is longer than "
                            f"limits.watchdog_timeout {self.watchdog_limit:g} s: the device would vent that late "
                            "if the host stopped; set the firmware's watchdog to at most the limit")
        if problems:
            self._fail("; ".join(problems), "handshake")
        self.device = info
        self.p_max = min(self.p_max, info.p_max)
        return info

    def start(self) -> None:
        """Arm the device (pressures start at 0 bar; the watchdog starts)."""
        self._require_open("start")
        self._settle(wait_all=True)
        seq = self._send(MessageType.ARM)
        ack = self._await_ack(seq)
        if ack.state != DeviceState.ARMED:
            self._fail(f"device did not arm (state {ack.state.name})")
        self.armed = True

    def set_pressures(self, pressures: Sequence[float]) -> Tuple[float, float, float]:
        """Command the three chamber pressures [bar]; return what was sent.

        Values are clamped to [0, p_max] here again, whatever the caller did.

        Raises
        ------
        PressureLinkError
            On any protocol error or a non-finite pressure (after venting).
        """
        self._require_open("set_pressures")
        if not self.armed:
            raise PressureLinkError("set_pressures() before start() (or after vent()/stop()): the device "
                                    "is disarmed and would refuse it", "usage")
        values = [float(p) for p in pressures]
        if len(values) != 3 or not all(math.isfinite(p) for p in values):
            self._fail(f"refusing setpoints {values!r}: need 3 finite pressures (bug in the caller)", "setpoint")
        clamped = tuple(min(max(p, 0.0), self.p_max) for p in values)
        mbar = wire.bar_to_mbar(clamped)
        started = time.perf_counter()
        if self.ack_mode == "sync":
            self._settle(wait_all=True)
            self._check_set_ack(self._await_ack(self._send(MessageType.SET_PRESSURES, *mbar)), mbar)
        else:
            self._settle(wait_all=False)
            seq = self._send(MessageType.SET_PRESSURES, *mbar)
            self._outstanding.append((seq, mbar, self._last_sent))
        self.ack_waits.append(time.perf_counter() - started)
        return wire.mbar_to_bar(mbar)

    def heartbeat(self) -> None:
        """Send a HEARTBEAT and wait for its ACK (keeps the device's watchdog fed)."""
        self._require_open("heartbeat")
        self._settle(wait_all=True)
        ack = self._await_ack(self._send(MessageType.HEARTBEAT))
        if ack.state != DeviceState.ARMED:
            self._fail(f"device is no longer armed (state {ack.state.name})")

    def keep_alive(self) -> bool:
        """Send a heartbeat if nothing was sent for ``heartbeat_period``; True if it did."""
        if self.armed and time.monotonic() - self._last_sent >= self.heartbeat_period:
            self.heartbeat()
            return True
        return False

    def vent(self) -> None:
        """Vent all chambers (0 bar) and wait for the ACK; the device is disarmed."""
        self._require_open("vent")
        self._settle(wait_all=True)
        self.armed = False
        ack = self._await_ack(self._send(MessageType.VENT))
        if any(ack.pressures):
            self._fail(f"device acknowledged VENT but holds {ack.pressures} bar")

    def stop(self) -> None:
        """Vent and disarm; the port stays open (for :meth:`start` again or :meth:`close`)."""
        if self._port is not None:
            self.vent()

    def close(self) -> bool:
        """Write VENT if still possible, then close the port. Safe to call twice.

        Returns
        -------
        bool
            True if VENT was written (it is not awaited); False if the port
            was already closed or the write failed (the device's watchdog
            then vents on its own).
        """
        port, self._port = self._port, None
        if port is None:
            return False
        self.armed = False
        self._outstanding.clear()
        written = True
        try:
            port.write(wire.encode(MessageType.VENT, self._next_seq()))
        except (serial.SerialException, OSError, ValueError):
            written = False  # the port is gone; the device's watchdog vents on its own
        try:
            port.close()
        except (serial.SerialException, OSError):
            pass
        return written

    def __enter__(self) -> "PressureLink":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def wait_stats(self) -> dict:
        """Statistics of :attr:`ack_waits` in milliseconds (count, p50, p99, max)."""
        if not self.ack_waits:
            return dict(count=0, p50_ms=math.nan, p99_ms=math.nan, max_ms=math.nan)
        waits = np.asarray(self.ack_waits) * 1e3
        return dict(count=len(waits), p50_ms=float(np.percentile(waits, 50)),
                    p99_ms=float(np.percentile(waits, 99)), max_ms=float(waits.max()))

    # -- internals ----------------------------------------------------------------

    def _require_open(self, what: str) -> None:
        if self._port is None:
            raise PressureLinkError(f"{what}() on a pressure link that is not connected; call connect() first", "usage")

    def _next_seq(self) -> int:
        self._seq = self._seq % 255 + 1  # 1..255; 0 is reserved for unsolicited frames
        return self._seq

    def _fail(self, message: str, kind: str = "protocol") -> None:
        """Vent (best effort), close, raise."""
        watchdog = f"{self.device.watchdog_timeout:g} s" if self.device else "its timeout"
        if self.close():
            outcome = (f"VENT sent and the port closed (the device's watchdog vents within {watchdog} "
                       "should it not arrive)")
        else:
            outcome = (f"VENT could not be written; the device's watchdog vents within {watchdog} "
                       "if the board is still powered")
        raise PressureLinkError(f"pressure link {self.port_url!r}: {message}; {outcome}", kind)

    def _write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except (serial.SerialException, OSError) as exc:
            self._fail(f"write failed ({exc}): the port vanished? " + _HINT_WIRE, "vanished")

    def _send(self, message_type: MessageType, *fields: int) -> int:
        seq = self._next_seq()
        self._write(wire.encode(message_type, seq, *fields))
        self._last_sent = time.monotonic()
        return seq

    def _read_frames(self, tolerate_corrupt: bool = False) -> None:
        """Read what has arrived (waiting at most the port's timeout for a first byte) and decode it."""
        try:
            data = self._port.read(max(1, self._port.in_waiting))
            # Then everything else already buffered: in_waiting is a count on a serial
            # port but only 0 or 1 ("something") on pyserial's socket://, so read until
            # it says nothing is left (bounded, so a flooding device cannot hold the loop).
            while data and len(data) < MAX_READ:
                more = self._port.in_waiting
                if not more:
                    break
                data += self._port.read(more)
        except (serial.SerialException, OSError) as exc:
            self._fail(f"read failed ({exc}): the port vanished? " + _HINT_WIRE, "vanished")
        frames, outcomes = self._decoder.feed_with_errors(data)
        bad = [e for e in outcomes if e is not None]
        if bad and not tolerate_corrupt:
            self._fail(f"corrupt frame from the device ({bad[0]}): " + _HINT_WIRE, "corrupt")
        self._frames.extend(frames)

    def _await(self, seq: int, timeout: float, expected, timeout_message: str,
               handshake: bool = False) -> Frame:
        """The reply to request ``seq``; any other frame is a protocol error.

        With ``handshake``, what a previous session left on the line (its
        late replies, a partial frame) is skipped rather than fatal: the
        session begins with the reply to this HELLO.
        """
        deadline = time.monotonic() + timeout
        accepted = expected if isinstance(expected, tuple) else (expected,)
        while True:
            while self._frames:
                frame = self._frames.pop(0)
                if handshake and frame.type >= 0x80 and (frame.type not in accepted or frame.seq != seq):
                    continue
                self._check_unexpected(frame, seq)
                if frame.type not in accepted:
                    self._fail(f"expected {accepted[0].name} for request {seq}, got {frame.type.name}: "
                               "is another program writing to the port, or is it a loopback?")
                return frame
            if time.monotonic() >= deadline:
                self._fail(timeout_message.format(timeout=timeout, port=self.port_url),
                           "handshake" if handshake else "timeout")
            self._read_frames(tolerate_corrupt=handshake)

    def _check_unexpected(self, frame: Frame, seq: int) -> None:
        if frame.type == MessageType.STATUS and frame.seq == wire.SEQ_UNSOLICITED:
            reason = _name(VentReason, frame.fields[1])
            self._fail(f"device vented on its own (reason {reason}): "
                       + ("the host stopped sending in time (loop stalled?)" if reason == "WATCHDOG"
                          else "check the cable and baud rate"), "device_vented")
        if frame.type == MessageType.NAK:
            code = _name(ErrorCode, frame.fields[0])
            what = "a corrupt frame" if code == "BAD_FRAME" else f"request {frame.seq}"
            self._fail(f"device rejected {what} with {code}: " + (_HINT_WIRE if code == "BAD_FRAME"
                                                                   else "check the firmware version"), "nak")
        if frame.seq != seq:
            self._fail(f"reply {frame.type.name} carries sequence number {frame.seq}, expected {seq}: "
                       "a lost or duplicated frame; " + _HINT_WIRE)

    def _await_ack(self, seq: int) -> Ack:
        frame = self._await(seq, self.ack_timeout, wire.ACK_TYPES,
                            "no ACK within {timeout:g} s for request " + str(seq)
                            + " from {port!r}: the device stalled or the link is too slow; " + _HINT_WIRE
                            + " (and lower the USB adapter's latency timer)")
        return self._ack_from(frame)

    def _ack_from(self, frame: Frame) -> Ack:
        state, *mbar = frame.fields
        try:
            device_state = DeviceState(state)
        except ValueError:
            self._fail(f"ACK reports unknown device state {state}: check the firmware version")
        sensing = bool(self.device and self.device.sensors)
        if (frame.type == MessageType.ACK_MEASURED) != sensing and self.device is not None:
            self._fail(f"device sent {frame.type.name} although its HELLO reply "
                       + ("announced" if sensing else "did not announce") + " pressure sensors: check the firmware")
        measured = wire.mbar_to_bar(mbar[3:]) if frame.type == MessageType.ACK_MEASURED else None
        self.last_ack = Ack(frame.seq, device_state, wire.mbar_to_bar(mbar[:3]), measured)
        return self.last_ack

    def _check_set_ack(self, ack: Ack, mbar: Tuple[int, ...]) -> None:
        if ack.state != DeviceState.ARMED:
            self._fail(f"device is not armed (state {ack.state.name})")
        if wire.bar_to_mbar(ack.pressures) != tuple(mbar):
            self._fail(f"device holds {ack.pressures} bar instead of {wire.mbar_to_bar(mbar)}: "
                       "check the firmware")

    def _poll(self) -> None:
        """Take in whatever has arrived, without waiting."""
        try:
            waiting = self._port.in_waiting
        except (serial.SerialException, OSError) as exc:
            self._fail(f"read failed ({exc}): the port vanished? " + _HINT_WIRE, "vanished")
        if waiting:
            self._read_frames()

    def _settle(self, wait_all: bool) -> None:
        """Match the ACKs that arrived to the outstanding setpoints, oldest first.

        Only an ACK older than ``ack_timeout`` is waited for (briefly, in case
        it is on the wire), and its absence is a fault; with ``wait_all``
        every outstanding ACK is awaited up to its deadline.
        """
        while self._outstanding:
            seq, mbar, sent = self._outstanding[0]
            if not self._frames:
                self._poll()
            if not self._frames:
                overdue = time.monotonic() >= sent + self.ack_timeout
                if not (overdue or wait_all):
                    return
                self._read_frames()  # blocks for at most the poll interval
                if not self._frames and overdue:
                    self._fail(f"no ACK within {self.ack_timeout:g} s for setpoint request {seq} from "
                               f"{self.port_url!r}: the device stalled or the link is too slow; "
                               + _HINT_WIRE + " (and lower the USB adapter's latency timer)", "timeout")
                continue
            frame = self._frames.pop(0)
            self._check_unexpected(frame, seq)
            if frame.type not in wire.ACK_TYPES:
                self._fail(f"expected ACK for request {seq}, got {frame.type.name}: "
                           "is another program writing to the port?")
            self._outstanding.popleft()
            self._check_set_ack(self._ack_from(frame), mbar)


def _name(enum_type, value: int) -> str:
    try:
        return enum_type(value).name
    except ValueError:
        return f"code {value}"
