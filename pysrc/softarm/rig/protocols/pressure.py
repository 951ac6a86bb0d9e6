"""Wire codec of the pressure link between the host and the regulator board.

The protocol is specified for firmware authors in ``docs/pressure-protocol.md``;
this module is its reference implementation, shared by the host adapter
(:mod:`softarm.rig.pressure_link`) and the device model
(:mod:`softarm.emulator.pressure_device`).

A frame on the wire is ``COBS(type | seq | body | crc16) 0x00``:

- ``type``  one byte, a :class:`MessageType`;
- ``seq``   one byte; requests carry 1..255, replies echo the request's, 0
  marks a frame that answers no request (unsolicited status, rejected junk);
- ``body``  little-endian fields, layout fixed per type (see ``BODY_SIZES``);
- ``crc16`` CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no
  final xor) of ``type | seq | body``, big-endian; ``b"123456789"`` -> 0x29B1.

Pressures are unsigned 16-bit millibar (0..65535 mbar, 1 mbar resolution).
"""

from __future__ import annotations

import binascii
import enum
import struct
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

from cobs import cobs as _cobs

__all__ = ["ACK_TYPES", "bar_to_mbar", "BODY_SIZES", "cobs_decode", "cobs_encode", "crc16", "decode_payload",
           "DELIMITER", "DeviceState", "encode", "encode_frame", "ErrorCode", "Frame", "FrameDecoder",
           "FrameError", "MAX_FRAME_BYTES", "mbar_to_bar", "MessageType", "PROTOCOL_VERSION",
           "SEQ_UNSOLICITED", "UnknownTypeError", "VentReason"]

PROTOCOL_VERSION = 1
"""Protocol version spoken by this host; HELLO replies must match it."""

DELIMITER = 0x00
MAX_FRAME_BYTES = 64
"""Longest decoded frame accepted; longer runs between delimiters are junk."""

SEQ_UNSOLICITED = 0
"""Sequence number of device frames that answer no particular request."""


class MessageType(enum.IntEnum):
    """Frame types. Host requests are below 0x80, device replies above."""

    HELLO = 0x01
    ARM = 0x02
    SET_PRESSURES = 0x03
    VENT = 0x04
    HEARTBEAT = 0x05
    GET_STATUS = 0x06
    ACK = 0x80
    HELLO_REPLY = 0x81
    NAK = 0x82
    STATUS = 0x83
    ACK_MEASURED = 0x84
    """ACK of a device with pressure sensors: also the measured pressures."""
    HELLO_REPLY_SENSED = 0x85
    """HELLO_REPLY of a device with pressure sensors: also which chambers have one."""


class ErrorCode(enum.IntEnum):
    """Reason carried by a NAK."""

    BAD_FRAME = 1
    """CRC or COBS error, or a frame too long (sent with seq 0)."""
    UNKNOWN_TYPE = 2
    BAD_LENGTH = 3
    """Reserved: version 1 devices report a wrong body length as BAD_FRAME."""
    NOT_ARMED = 4
    """SET_PRESSURES or HEARTBEAT before ARM (or after the device vented)."""
    OUT_OF_RANGE = 5
    """A setpoint above the device's p_max; the device vents."""
    VERSION_MISMATCH = 6
    """Reserved: version 1 devices answer HELLO with their version, then refuse ARM."""
    NO_HELLO = 7
    """ARM before a successful HELLO."""


class DeviceState(enum.IntEnum):
    """State of the device, reported in ACK and STATUS frames."""

    DISARMED = 0
    """Vented, waiting for HELLO/ARM (power-up state)."""
    ARMED = 1
    """Accepting setpoints; the watchdog runs."""
    TRIPPED = 2
    """Vented on its own (watchdog, corrupt frames, bad setpoint); needs ARM."""


class VentReason(enum.IntEnum):
    """Why the device is vented, reported in STATUS frames."""

    NONE = 0
    COMMAND = 1
    """The host sent VENT."""
    WATCHDOG = 2
    """No valid frame within the watchdog timeout while armed."""
    CORRUPT_FRAMES = 3
    """Too many corrupt frames in a row."""
    OUT_OF_RANGE = 4
    """A setpoint above p_max was received."""
    POWER_UP = 5


# Body layout of each type (struct format, little-endian).
_BODY_FORMATS = {
    MessageType.HELLO: "<B",            # host protocol version
    MessageType.ARM: "<",
    MessageType.SET_PRESSURES: "<3H",   # setpoints [mbar]
    MessageType.VENT: "<",
    MessageType.HEARTBEAT: "<",
    MessageType.GET_STATUS: "<",
    MessageType.ACK: "<B3H",            # state, held setpoints [mbar]
    MessageType.HELLO_REPLY: "<BBHH",   # version, channels, p_max [mbar], watchdog [ms]
    MessageType.NAK: "<B",              # error code
    MessageType.STATUS: "<BB3H",        # state, vent reason, held setpoints [mbar]
    MessageType.ACK_MEASURED: "<B6H",   # state, held setpoints [mbar], measured pressures [mbar]
    MessageType.HELLO_REPLY_SENSED: "<BBHHB",  # as HELLO_REPLY, then sensor bit mask (bit i: chamber i+1)
}
ACK_TYPES = (MessageType.ACK, MessageType.ACK_MEASURED)
"""The two acknowledgement types (a device sends one of them, always the same)."""
BODY_SIZES = {t: struct.calcsize(f) for t, f in _BODY_FORMATS.items()}


class FrameError(ValueError):
    """A byte sequence between two delimiters is not a valid frame."""


class UnknownTypeError(FrameError):
    """A frame intact on the wire (COBS and CRC good) whose type byte is not a known type.

    Not line noise: a device answers it with NAK UNKNOWN_TYPE echoing ``seq``
    (docs/pressure-protocol.md, "Device behaviour").
    """

    def __init__(self, type_byte: int, seq: int):
        super().__init__(f"unknown message type 0x{type_byte:02x}")
        self.type_byte = type_byte
        self.seq = seq


@dataclass(frozen=True)
class Frame:
    """One decoded frame: its type, sequence number and body fields."""

    type: MessageType
    seq: int
    fields: Tuple[int, ...] = ()


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE of ``data`` (check value 0x29B1 for ``b"123456789"``)."""
    return binascii.crc_hqx(data, 0xFFFF)


def cobs_encode(data: bytes) -> bytes:
    """Consistent Overhead Byte Stuffing (the ``cobs`` package): ``data`` without any zero byte."""
    return _cobs.encode(data)


def cobs_decode(data: bytes) -> bytes:
    """Inverse of :func:`cobs_encode`; raises :class:`FrameError` on bad input."""
    try:
        return _cobs.decode(data)
    except _cobs.DecodeError as exc:
        raise FrameError(f"bad COBS block: {exc}") from None


def encode_frame(frame: Frame) -> bytes:
    """Bytes to write for ``frame``, delimiter included."""
    return encode(frame.type, frame.seq, *frame.fields)


def encode(message_type: MessageType, seq: int, *fields: int) -> bytes:
    """Bytes to write for one frame, delimiter included.

    Parameters
    ----------
    message_type
        The frame type.
    seq
        Sequence number, 0..255.
    *fields
        Body fields in the order of the type's layout (see the module docs).

    Raises
    ------
    ValueError
        For a sequence number or field out of range, or the wrong field count.
    """
    message_type = MessageType(message_type)
    if not 0 <= seq <= 255:
        raise ValueError(f"sequence number must be 0..255, not {seq}")
    try:
        body = struct.pack(_BODY_FORMATS[message_type], *fields)
    except struct.error as exc:
        raise ValueError(f"{message_type.name} fields {fields!r}: {exc}") from None
    payload = bytes((message_type, seq)) + body
    payload += crc16(payload).to_bytes(2, "big")
    return cobs_encode(payload) + bytes((DELIMITER,))


def decode_payload(encoded: bytes) -> Frame:
    """Decode the bytes between two delimiters into a :class:`Frame`.

    Raises
    ------
    FrameError
        On a COBS error, a CRC mismatch, an unknown type or a wrong body length.
    """
    if len(encoded) > MAX_FRAME_BYTES:
        raise FrameError(f"frame of {len(encoded)} bytes is longer than {MAX_FRAME_BYTES}")
    payload = cobs_decode(encoded)
    if len(payload) < 4:
        raise FrameError(f"frame of {len(payload)} bytes is shorter than the 4-byte minimum")
    if crc16(payload[:-2]) != int.from_bytes(payload[-2:], "big"):
        raise FrameError("CRC mismatch")
    try:
        message_type = MessageType(payload[0])
    except ValueError:
        raise UnknownTypeError(payload[0], payload[1]) from None
    body = payload[2:-2]
    if len(body) != BODY_SIZES[message_type]:
        raise FrameError(
            f"{message_type.name} body has {len(body)} bytes, expected {BODY_SIZES[message_type]}"
        )
    return Frame(message_type, payload[1], struct.unpack(_BODY_FORMATS[message_type], body))


class FrameDecoder:
    """Incremental decoder: feed any chunks of the byte stream, get frames out.

    Junk between delimiters (noise, a partial frame after a reconnect) is
    dropped and counted, so the stream resynchronises at the next 0x00.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self._overflow = False
        self.errors: List[FrameError] = []
        """Every rejected run of bytes since construction (most recent last)."""

    def feed(self, data: bytes) -> List[Frame]:
        """Consume ``data``; return the frames completed by it, in order."""
        frames, _ = self.feed_with_errors(data)
        return frames

    def feed_with_errors(self, data: bytes) -> Tuple[List[Frame], List[Optional[FrameError]]]:
        """Like :meth:`feed`, also returning one entry per delimiter seen.

        The second list has ``None`` for a good frame and the :class:`FrameError`
        for a rejected one, in stream order, so a caller can count errors in a
        row (the device does).
        """
        frames: List[Frame] = []
        outcomes: List[Optional[FrameError]] = []
        for byte in data:
            if byte != DELIMITER:
                if len(self._buffer) < MAX_FRAME_BYTES:
                    self._buffer.append(byte)
                else:
                    self._overflow = True
                continue
            if not self._buffer and not self._overflow:
                continue  # empty frames are allowed as idle fill
            try:
                if self._overflow:
                    raise FrameError(f"frame longer than {MAX_FRAME_BYTES} bytes")
                frames.append(decode_payload(bytes(self._buffer)))
                outcomes.append(None)
            except FrameError as exc:
                self.errors.append(exc)
                outcomes.append(exc)
            self._buffer.clear()
            self._overflow = False
        return frames, outcomes


def bar_to_mbar(pressures: Sequence[float]) -> Tuple[int, ...]:
    """Round pressures [bar] to the wire's millibar integers, clipped to 0..65535."""
    return tuple(min(max(int(round(p * 1000.0)), 0), 0xFFFF) for p in pressures)


def mbar_to_bar(values: Sequence[int]) -> Tuple[float, ...]:
    """Wire millibar integers to pressures [bar]."""
    return tuple(v / 1000.0 for v in values)
