"""Device side of the pressure link as a pure state machine.

:class:`PressureDevice` is what the regulator board's firmware does, written
without any I/O: bytes in (with the time they arrived), bytes out. The rig
emulator serves it on a pseudo-terminal, the tests drive it directly, and a
firmware author can read it next to ``docs/pressure-protocol.md``.

States (``DeviceState``): DISARMED at power-up (vented); HELLO with the right
version, then ARM, make it ARMED, where SET_PRESSURES and HEARTBEAT are
accepted and the watchdog runs. It vents on VENT (back to DISARMED), and on
its own (TRIPPED: a new ARM is needed) when nothing valid arrives for
``watchdog_timeout`` seconds, after ``corrupt_limit`` corrupt frames in a row,
or on a setpoint above ``p_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence, Tuple

from softarm.rig.protocols import pressure as wire
from softarm.rig.protocols.pressure import DeviceState, ErrorCode, Frame, MessageType, VentReason

__all__ = ["DeviceFaults", "PressureDevice", "VentEvent"]


@dataclass
class DeviceFaults:
    """Faults the emulator injects into the device's behaviour."""

    corrupt_replies: int = 0
    """Number of coming replies to send with one byte flipped (-1: all)."""
    stalled: bool = False
    """Ignore everything received and send nothing (a hung firmware)."""


@dataclass
class VentEvent:
    """One transition to the vented state."""

    t: float
    reason: VentReason


class PressureDevice:
    """The regulator board's protocol logic: three setpoints, watchdog, vent.

    Parameters
    ----------
    p_max
        Highest setpoint accepted [bar]; higher ones vent the device.
    watchdog_timeout
        Vent when armed and no valid frame arrives for this long [s].
    corrupt_limit
        Vent after this many corrupt frames in a row.
    channels
        Number of regulators reported in HELLO_REPLY (the protocol carries 3).
    protocol_version
        Version answered in HELLO_REPLY.
    """

    def __init__(self, p_max: float = 2.5, watchdog_timeout: float = 0.1, corrupt_limit: int = 3,
                 channels: int = 3, protocol_version: int = wire.PROTOCOL_VERSION,
                 sensors: Optional[Callable[[float], Sequence[int]]] = None):
        if not (math.isfinite(p_max) and 0 < p_max <= 65.535):
            raise ValueError(f"p_max must be in (0, 65.535] bar, not {p_max!r}")
        if not (0 < watchdog_timeout <= 65.535):
            raise ValueError(f"watchdog_timeout must be in (0, 65.535] s, not {watchdog_timeout!r}")
        if corrupt_limit < 1:
            raise ValueError(f"corrupt_limit must be >= 1, not {corrupt_limit!r}")
        self.p_max_mbar = wire.bar_to_mbar([p_max])[0]
        self.watchdog_timeout = float(watchdog_timeout)
        self.corrupt_limit = int(corrupt_limit)
        self.channels = int(channels)
        self.protocol_version = int(protocol_version)
        self.sensors = sensors
        """Measured chamber pressures [mbar] at a time [s], or None without sensors: with them,
        the device answers HELLO with HELLO_REPLY_SENSED and every ACK is an ACK_MEASURED."""
        self._now = 0.0
        self.faults = DeviceFaults()
        self.state = DeviceState.DISARMED
        self.vent_reason = VentReason.POWER_UP
        self.setpoints_mbar: Tuple[int, int, int] = (0, 0, 0)
        self.vent_events: List[VentEvent] = []
        """Every vent since construction, with its time and reason."""
        self.frames_received = 0
        self.corrupt_frames = 0
        self._corrupt_in_row = 0
        self._hello_done = False
        self._last_valid: Optional[float] = None
        self._last_poll: Optional[float] = None
        self._decoder = wire.FrameDecoder()

    @property
    def pressures(self) -> Tuple[float, float, float]:
        """Current regulator setpoints [bar] (zeros when vented)."""
        return wire.mbar_to_bar(self.setpoints_mbar)

    @property
    def vented(self) -> bool:
        """True when every chamber is at 0 bar."""
        return not any(self.setpoints_mbar)

    def receive(self, data: bytes, now: float) -> bytes:
        """Process bytes that arrived at time ``now`` [s]; return the bytes to send back.

        The watchdog runs first, so frames arriving after the timeout find the
        device tripped. A caller that was itself late (more than the watchdog
        timeout since its previous call, e.g. an emulator descheduled on a busy
        machine) cannot tell when the bytes arrived: they then count as on
        time, and the watchdog runs after them. Firmware timestamps bytes in
        its receive interrupt and has no such case.
        """
        caller_late = self._last_poll is not None and now - self._last_poll > self.watchdog_timeout
        self._last_poll = now
        if self.faults.stalled:
            return b""
        out = bytearray() if caller_late else bytearray(self._watchdog(now))
        frames, outcomes = self._decoder.feed_with_errors(data)
        good = iter(frames)
        for outcome in outcomes:
            if outcome is None:
                frame = next(good)
                if frame.seq == wire.SEQ_UNSOLICITED:
                    out += self._corrupt(now)  # requests are numbered 1..255: seq 0 is malformed
                elif frame.type >= 0x80:
                    out += self._nak(frame, ErrorCode.UNKNOWN_TYPE)  # a reply type sent to the device
                else:
                    out += self._handle(frame, now)
            elif isinstance(outcome, wire.UnknownTypeError):
                # Intact but of a type this device does not know: refused by name, and
                # nothing else changes (neither the watchdog nor the corrupt-frame count).
                out += self._reply(MessageType.NAK, outcome.seq, ErrorCode.UNKNOWN_TYPE)
            else:
                out += self._corrupt(now)
        if caller_late:
            out += self._watchdog(now)
        return bytes(out)

    def tick(self, now: float) -> bytes:
        """Run the watchdog at time ``now`` [s]; return an unsolicited STATUS if it tripped.

        Call it whenever no bytes arrived (the emulator polls every
        millisecond or so).
        """
        self._last_poll = now
        if self.faults.stalled:
            return b""
        return self._watchdog(now)

    def _watchdog(self, now: float) -> bytes:
        if self.state != DeviceState.ARMED or self._last_valid is None:
            return b""
        if now - self._last_valid > self.watchdog_timeout:
            self._vent(now, VentReason.WATCHDOG, DeviceState.TRIPPED)
            return self._reply(MessageType.STATUS, wire.SEQ_UNSOLICITED, *self._status_fields())
        return b""

    def _vent(self, now: float, reason: VentReason, state: DeviceState) -> None:
        self.setpoints_mbar = (0, 0, 0)
        self.state = state
        self.vent_reason = reason
        self.vent_events.append(VentEvent(now, reason))

    def _corrupt(self, now: float) -> bytes:
        self.corrupt_frames += 1
        self._corrupt_in_row += 1
        out = self._reply(MessageType.NAK, wire.SEQ_UNSOLICITED, ErrorCode.BAD_FRAME)
        if self._corrupt_in_row >= self.corrupt_limit and self.state == DeviceState.ARMED:
            self._vent(now, VentReason.CORRUPT_FRAMES, DeviceState.TRIPPED)
            out += self._reply(MessageType.STATUS, wire.SEQ_UNSOLICITED, *self._status_fields())
        return out

    def _status_fields(self) -> Tuple[int, ...]:
        return (self.state, self.vent_reason, *self.setpoints_mbar)

    def _ack(self, frame: Frame) -> bytes:
        if self.sensors is not None:
            measured = tuple(min(max(int(v), 0), 0xFFFF) for v in self.sensors(self._now))
            return self._reply(MessageType.ACK_MEASURED, frame.seq, self.state, *self.setpoints_mbar, *measured)
        return self._reply(MessageType.ACK, frame.seq, self.state, *self.setpoints_mbar)

    def _nak(self, frame: Frame, code: ErrorCode) -> bytes:
        return self._reply(MessageType.NAK, frame.seq, code)

    def _handle(self, frame: Frame, now: float) -> bytes:
        self._now = now
        self.frames_received += 1
        self._corrupt_in_row = 0
        self._last_valid = now  # any valid frame feeds the watchdog
        kind = frame.type
        if kind == MessageType.HELLO:
            # A HELLO always starts a new session from the vented state.
            if self.state == DeviceState.ARMED:
                self._vent(now, VentReason.COMMAND, DeviceState.DISARMED)
            self.state = DeviceState.DISARMED
            self._hello_done = frame.fields[0] == self.protocol_version
            if self.sensors is not None:
                return self._reply(MessageType.HELLO_REPLY_SENSED, frame.seq, self.protocol_version,
                                   self.channels, self.p_max_mbar, int(round(self.watchdog_timeout * 1000)), 0b111)
            return self._reply(MessageType.HELLO_REPLY, frame.seq, self.protocol_version, self.channels,
                               self.p_max_mbar, int(round(self.watchdog_timeout * 1000)))
        if kind == MessageType.ARM:
            if not self._hello_done:
                return self._nak(frame, ErrorCode.NO_HELLO)
            self.state = DeviceState.ARMED
            self.vent_reason = VentReason.NONE
            return self._ack(frame)
        if kind == MessageType.VENT:
            self._vent(now, VentReason.COMMAND, DeviceState.DISARMED)
            return self._ack(frame)
        if kind == MessageType.GET_STATUS:
            return self._reply(MessageType.STATUS, frame.seq, *self._status_fields())
        if kind in (MessageType.SET_PRESSURES, MessageType.HEARTBEAT):
            if self.state != DeviceState.ARMED:
                return self._nak(frame, ErrorCode.NOT_ARMED)
            if kind == MessageType.SET_PRESSURES:
                if any(v > self.p_max_mbar for v in frame.fields):
                    self._vent(now, VentReason.OUT_OF_RANGE, DeviceState.TRIPPED)
                    return self._nak(frame, ErrorCode.OUT_OF_RANGE)
                self.setpoints_mbar = tuple(frame.fields)
            return self._ack(frame)
        raise AssertionError(f"unhandled request type {kind!r}")  # pragma: no cover - receive() filters

    def _reply(self, message_type: MessageType, seq: int, *fields: int) -> bytes:
        data = wire.encode(message_type, seq, *fields)
        if self.faults.corrupt_replies:
            if self.faults.corrupt_replies > 0:
                self.faults.corrupt_replies -= 1
            # Flip a bit of the CRC: the frame stays delimited but fails its check.
            data = data[:-2] + bytes((data[-2] ^ 0x01 or 0x02,)) + data[-1:]
        return data
