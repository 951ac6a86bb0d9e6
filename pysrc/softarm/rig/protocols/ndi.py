"""The subset of the NDI Combined API (Aurora) serial protocol that the rig uses.

Shared by the host adapter (:mod:`softarm.rig.tracker`) and the device
emulation (:mod:`softarm.emulator.ndi_device`); ``docs/tracker.md`` describes the
exchanges. Everything here is pure: bytes in, values out.

Commands
    ``NAME:args`` followed by the CRC-16 of everything before it as four
    upper-case hex digits, then ``CR`` (``INIT:E3A5\\r``); or the space form
    ``NAME args\\r`` without CRC.
Text replies
    ``text`` + CRC-16 of ``text`` (four hex digits) + ``CR``:
    ``OKAYA896\\r``, ``ERRORxx`` + CRC, ``RESETBE6F\\r`` after a serial break.
Binary replies (``BX``)
    ``C4 A5``, body length (uint16 LE), header CRC (over the first four
    bytes), body, body CRC; all little-endian, floats IEEE-754 single.

The CRC is CRC-16/ARC (polynomial 0x8005 reflected, initial value 0), the
"CalcCRC16" of the NDI API guide; ``crc16(b"INIT:") == 0xE3A5`` and
``crc16(b"OKAY") == 0xA896`` as ndicapi's probe expects.
"""

from __future__ import annotations

import re
import struct
from typing import Iterable, List, NamedTuple, Optional, Sequence, Tuple

__all__ = ["BAUD_CODES", "BX_HEADER_SIZE", "BX_START", "CODE_FOR_BAUD", "comm_args", "Command", "CR",
           "crc16", "decode_bx", "decode_phsr", "decode_reply", "decode_tx", "encode_bx", "encode_command",
           "encode_error", "encode_phsr", "encode_reply", "encode_tx", "ERROR_MESSAGES", "HANDLE_DISABLED",
           "HANDLE_MISSING", "HANDLE_VALID", "HandleState", "missing_transform", "NdiDeviceError",
           "NdiProtocolError", "OKAY", "parse_comm_args", "parse_command", "parse_handle", "PHSR_ALL",
           "PHSR_ENABLED", "PHSR_TO_ENABLE", "PHSR_TO_FREE", "PHSR_TO_INITIALIZE", "PORT_ENABLED",
           "PORT_INITIALIZED", "PORT_OCCUPIED", "PORT_OUT_OF_VOLUME", "PORT_PARTIALLY_OUT_OF_VOLUME",
           "REPLY_ALL_TRANSFORMS", "REPLY_TRANSFORMS", "RESET", "split_reply", "ToolTransform"]

CR = b"\r"
BX_START = b"\xc4\xa5"
BX_HEADER_SIZE = 6

# Baud-rate digit of COMM (NDI API guide, COMM).
BAUD_CODES = {0: 9600, 1: 14400, 2: 19200, 3: 38400, 4: 57600, 5: 115200, 6: 921600, 7: 1228739}
CODE_FOR_BAUD = {baud: code for code, baud in BAUD_CODES.items()}

# Reply options of TX/BX.
REPLY_TRANSFORMS = 0x0001
REPLY_ALL_TRANSFORMS = 0x0800
"""Also report transforms that are out of volume (flagged in the port status)."""

# Port status bits (TX 8 hex digits, BX uint32).
PORT_OCCUPIED = 0x01
PORT_INITIALIZED = 0x10
PORT_ENABLED = 0x20
PORT_OUT_OF_VOLUME = 0x40
PORT_PARTIALLY_OUT_OF_VOLUME = 0x80

# BX handle status byte.
HANDLE_VALID = 0x01
HANDLE_MISSING = 0x02
HANDLE_DISABLED = 0x04

# PHSR reply options.
PHSR_ALL = 0x00
PHSR_TO_FREE = 0x01
PHSR_TO_INITIALIZE = 0x02
PHSR_TO_ENABLE = 0x03
PHSR_ENABLED = 0x04

ERROR_MESSAGES = {
    0x01: "invalid command",
    0x02: "command too long",
    0x03: "command too short",
    0x04: "invalid CRC calculated for command",
    0x05: "time-out on command execution",
    0x06: "unable to set up new communication parameters",
    0x07: "incorrect number of command parameters",
    0x08: "invalid port handle selected",
    0x09: "invalid tracking priority selected (must be S, D or B)",
    0x0C: "command is invalid while in the current mode",
    0x0D: "no tool assigned to the selected port handle",
    0x0E: "selected port handle not initialized",
    0x0F: "selected port handle not enabled",
    0x10: "system not initialized",
    0x11: "unable to stop tracking",
    0x12: "unable to start tracking",
    0x14: "invalid position sensor or field generator characterization parameters",
    0x15: "unable to initialize the measurement system",
    0x23: "command parameter out of range",
    0x2B: "requested handle has not been allocated",
    0x2C: "requested handle has become unoccupied",
    0x2D: "all handles have been allocated",
}


class NdiProtocolError(ValueError):
    """Bytes that do not form a valid command or reply (bad CRC, bad framing, bad fields)."""


class NdiDeviceError(RuntimeError):
    """The device answered ``ERRORxx``; ``code`` is ``xx``."""

    def __init__(self, code: int, command: str = ""):
        self.code = code
        self.command = command
        what = ERROR_MESSAGES.get(code, "unrecognised error code")
        where = f" to {command!r}" if command else ""
        super().__init__(f"NDI device replied ERROR{code:02X}{where}: {what}")


def _crc_table() -> Tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
        table.append(crc)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes, crc: int = 0) -> int:
    """CRC-16/ARC of ``data`` (continue a running CRC by passing ``crc``)."""
    table = _CRC_TABLE
    for byte in data:
        crc = (crc >> 8) ^ table[(crc ^ byte) & 0xFF]
    return crc


# --------------------------------------------------------------------------- commands

class Command(NamedTuple):
    """A parsed command."""

    name: str
    """Upper-case command name (``"INIT"``, ``"BX"``...)."""
    args: str
    """Everything between the separator and the CRC (may be empty)."""
    with_crc: bool
    """True for the colon form (CRC checked), False for the space form."""


_COMMAND_NAME = re.compile(rb"[A-Z][A-Z0-9]*")


def encode_command(name: str, args: str = "", *, with_crc: bool = True) -> bytes:
    """Frame a command: ``NAME:args`` + CRC + CR, or ``NAME args`` + CR without CRC."""
    if not re.fullmatch(r"[A-Z][A-Z0-9]*", name):
        raise ValueError(f"invalid NDI command name {name!r}")
    if any(ch in args for ch in "\r\n"):
        raise ValueError("NDI command arguments may not contain CR or LF")
    if with_crc:
        body = f"{name}:{args}".encode("ascii")
        return body + b"%04X" % crc16(body) + CR
    return f"{name} {args}".encode("ascii") + CR


def parse_command(line: bytes) -> Command:
    """Parse one command line (without its CR).

    Raises
    ------
    NdiDeviceError
        With the code the device would reply: 0x01 for an unknown shape,
        0x04 for a bad CRC.
    """
    match = _COMMAND_NAME.match(line)
    if not match or match.end() >= len(line):
        raise NdiDeviceError(0x01)
    name = match.group().decode("ascii")
    separator = line[match.end():match.end() + 1]
    rest = line[match.end() + 1:]
    if separator == b" ":
        return Command(name, rest.decode("ascii", "replace"), False)
    if separator != b":":
        raise NdiDeviceError(0x01)
    if len(rest) < 4:
        raise NdiDeviceError(0x04)
    body, crc_text = line[:-4], rest[-4:]
    # Exact upper-case digits: a flipped case bit is a corruption too.
    if crc_text != b"%04X" % crc16(body):
        raise NdiDeviceError(0x04)
    return Command(name, rest[:-4].decode("ascii", "replace"), True)


# --------------------------------------------------------------------------- text replies

def encode_reply(text: str) -> bytes:
    """A text reply: ``text`` + its CRC + CR."""
    body = text.encode("ascii")
    return body + b"%04X" % crc16(body) + CR


OKAY = encode_reply("OKAY")
RESET = encode_reply("RESET")


def encode_error(code: int) -> bytes:
    """``ERRORxx`` reply."""
    return encode_reply(f"ERROR{code:02X}")


def decode_reply(raw: bytes, command: str = "") -> str:
    """Check a text reply's CR and CRC and return its text.

    Raises
    ------
    NdiProtocolError
        Missing CR or CRC mismatch (a corrupted reply).
    NdiDeviceError
        The reply is ``ERRORxx``.
    """
    if not raw.endswith(CR) or len(raw) < 5:
        raise NdiProtocolError(f"reply {raw[:40]!r} is not terminated by CR or too short")
    body, crc_text = raw[:-5], raw[-5:-1]
    # Exact upper-case digits: a flipped case bit is a corruption too.
    if crc_text != b"%04X" % crc16(body):
        raise NdiProtocolError(f"reply {raw[:40]!r} has a bad CRC ({crc_text.decode('ascii', 'replace')} "
                               f"received, {crc16(body):04X} computed)")
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        raise NdiProtocolError(f"reply {raw[:40]!r} is not ASCII") from None
    if text.startswith("ERROR") and len(text) == 7:
        raise NdiDeviceError(int(text[5:], 16), command)
    return text


def split_reply(buffer: bytes) -> Tuple[Optional[bytes], bytes]:
    """Split the first complete reply (text up to CR, or a whole BX frame) from ``buffer``.

    Returns ``(reply, rest)``, or ``(None, buffer)`` while the reply is incomplete.

    Raises
    ------
    NdiProtocolError
        A BX header with a bad CRC (its length cannot be trusted).
    """
    if buffer.startswith(BX_START):
        if len(buffer) < BX_HEADER_SIZE:
            return None, buffer
        length, header_crc = struct.unpack_from("<HH", buffer, 2)
        if header_crc != crc16(buffer[:4]):
            raise NdiProtocolError("BX reply: bad header CRC")
        total = BX_HEADER_SIZE + length + 2
        if len(buffer) < total:
            return None, buffer
        return buffer[:total], buffer[total:]
    end = buffer.find(CR)
    if end < 0:
        return None, buffer
    return buffer[:end + 1], buffer[end + 1:]


# --------------------------------------------------------------------------- COMM

def comm_args(baud: int) -> str:
    """Arguments of ``COMM`` for ``baud``, 8 data bits, no parity, 1 stop bit, no handshake."""
    if baud not in CODE_FOR_BAUD:
        raise ValueError(f"the NDI COMM command cannot set {baud} baud; use one of {sorted(CODE_FOR_BAUD)}")
    return f"{CODE_FOR_BAUD[baud]}0000"


def parse_comm_args(args: str) -> int:
    """Baud rate of ``COMM`` arguments; only 8N1 without handshake is accepted."""
    if len(args) != 5 or not args.isdigit():
        raise NdiDeviceError(0x07)
    code = int(args[0])
    if code not in BAUD_CODES or args[1:] != "0000":
        raise NdiDeviceError(0x06)
    return BAUD_CODES[code]


# --------------------------------------------------------------------------- port handles

class HandleState(NamedTuple):
    """One entry of a PHSR reply."""

    handle: int
    status: int
    """Three hex digits of port-handle status (bit 0 occupied, 4 initialized, 5 enabled)."""


def encode_phsr(entries: Sequence[HandleState]) -> str:
    """Text of a PHSR reply: count, then handle (2 hex) and status (3 hex) per entry."""
    return f"{len(entries):02X}" + "".join(f"{e.handle:02X}{e.status:03X}" for e in entries)


def decode_phsr(text: str) -> List[HandleState]:
    """Parse the text of a PHSR reply."""
    try:
        count = int(text[:2], 16)
        entries = [HandleState(int(text[2 + 5 * i:4 + 5 * i], 16), int(text[4 + 5 * i:7 + 5 * i], 16))
                   for i in range(count)]
    except ValueError:
        raise NdiProtocolError(f"malformed PHSR reply {text!r}") from None
    if len(text) != 2 + 5 * count:
        raise NdiProtocolError(f"PHSR reply {text!r} does not hold {count} entries")
    return entries


def parse_handle(args: str, command: str, extra: int = 0) -> int:
    """Two-hex-digit port handle at the start of ``args`` (``extra`` more characters allowed)."""
    if len(args) != 2 + extra:
        raise NdiDeviceError(0x07, command)
    try:
        return int(args[:2], 16)
    except ValueError:
        raise NdiDeviceError(0x08, command) from None


# --------------------------------------------------------------------------- transforms

class ToolTransform(NamedTuple):
    """One handle's entry in a TX or BX reply."""

    handle: int
    status: int
    """``HANDLE_VALID``, ``HANDLE_MISSING`` or ``HANDLE_DISABLED``."""
    quaternion: Tuple[float, float, float, float]
    """Rotation ``(w, x, y, z)``; NaN when missing or disabled."""
    position: Tuple[float, float, float]
    """Position [mm]; NaN when missing or disabled."""
    error: float
    """RMS error indicator; NaN when missing or disabled."""
    port_status: int
    frame: int
    """Tracker frame number."""


_NAN4 = (float("nan"),) * 4
_NAN3 = (float("nan"),) * 3


def missing_transform(handle: int, port_status: int, frame: int, disabled: bool = False) -> ToolTransform:
    """A transform entry for a handle that reports no pose."""
    status = HANDLE_DISABLED if disabled else HANDLE_MISSING
    return ToolTransform(handle, status, _NAN4, _NAN3, float("nan"), port_status, frame)


def _signed(value: float, scale: float, digits: int) -> str:
    scaled = int(round(value * scale))
    limit = 10 ** digits - 1
    scaled = max(-limit, min(limit, scaled))
    return f"{'+' if scaled >= 0 else '-'}{abs(scaled):0{digits}d}"


def encode_tx(transforms: Iterable[ToolTransform], system_status: int = 0) -> bytes:
    """A whole TX reply (reply option 0x0001, text, with CRC and CR)."""
    transforms = list(transforms)
    parts = [f"{len(transforms):02X}"]
    for t in transforms:
        parts.append(f"{t.handle:02X}")
        if t.status == HANDLE_MISSING:
            parts.append("MISSING")
        elif t.status == HANDLE_DISABLED:
            parts.append("DISABLED")
        else:
            parts.append("".join(_signed(c, 1e4, 5) for c in t.quaternion))
            parts.append("".join(_signed(c, 1e2, 6) for c in t.position))
            parts.append(_signed(t.error, 1e4, 5))
        parts.append(f"{t.port_status:08X}{t.frame & 0xFFFFFFFF:08X}\n")
    parts.append(f"{system_status:04X}")
    return encode_reply("".join(parts))


def _parse_signed(text: str, scale: float) -> float:
    if len(text) < 2 or text[0] not in "+-" or not text[1:].isdigit():
        raise NdiProtocolError(f"bad signed field {text!r} in TX reply")
    return int(text) / scale


def decode_tx(text: str) -> Tuple[List[ToolTransform], int]:
    """Parse the text (CRC removed) of a TX reply with option 0x0001."""
    try:
        count = int(text[:2], 16)
    except ValueError:
        raise NdiProtocolError(f"TX reply {text[:20]!r} does not start with a handle count") from None
    pos = 2
    transforms = []
    for _ in range(count):
        handle = _hex(text[pos:pos + 2])
        pos += 2
        if text.startswith("UNOCCUPIED", pos):
            pos += 10
            continue
        if text.startswith("MISSING", pos) or text.startswith("DISABLED", pos):
            disabled = text.startswith("DISABLED", pos)
            pos += 8 if disabled else 7
            status_text, frame_text = text[pos:pos + 8], text[pos + 8:pos + 16]
            pos += 16
            transforms.append(missing_transform(handle, _hex(status_text), _hex(frame_text), disabled))
        else:
            field = text[pos:pos + 51]
            if len(field) < 51:
                raise NdiProtocolError("TX reply ends inside a transform")
            quaternion = tuple(_parse_signed(field[6 * i:6 * i + 6], 1e4) for i in range(4))
            position = tuple(_parse_signed(field[24 + 7 * i:31 + 7 * i], 1e2) for i in range(3))
            error = _parse_signed(field[45:51], 1e4)
            pos += 51
            status_text, frame_text = text[pos:pos + 8], text[pos + 8:pos + 16]
            pos += 16
            transforms.append(ToolTransform(handle, HANDLE_VALID, quaternion, position, error,
                                            _hex(status_text), _hex(frame_text)))
        if text[pos:pos + 1] != "\n":
            raise NdiProtocolError(f"TX reply: no line feed after handle {handle:02X}")
        pos += 1
    system = text[pos:]
    if len(system) != 4:
        raise NdiProtocolError(f"TX reply: system status {system!r} is not four hex digits")
    return transforms, _hex(system)


def _hex(text: str) -> int:
    try:
        if not text:
            raise ValueError
        return int(text, 16)
    except ValueError:
        raise NdiProtocolError(f"bad hex field {text!r}") from None


def encode_bx(transforms: Iterable[ToolTransform], system_status: int = 0) -> bytes:
    """A whole BX reply (reply option 0x0001, binary, both CRCs)."""
    transforms = list(transforms)
    body = bytearray([len(transforms)])
    for t in transforms:
        body += bytes([t.handle, t.status])
        if t.status == HANDLE_DISABLED:
            continue
        if t.status != HANDLE_MISSING:
            body += struct.pack("<8f", *t.quaternion, *t.position, t.error)
        body += struct.pack("<II", t.port_status, t.frame & 0xFFFFFFFF)
    body += struct.pack("<H", system_status)
    header = BX_START + struct.pack("<H", len(body))
    header += struct.pack("<H", crc16(header))
    return bytes(header) + bytes(body) + struct.pack("<H", crc16(bytes(body)))


def decode_bx(raw: bytes) -> Tuple[List[ToolTransform], int]:
    """Parse a whole BX reply (option 0x0001), checking both CRCs."""
    if len(raw) < BX_HEADER_SIZE or not raw.startswith(BX_START):
        raise NdiProtocolError(f"BX reply {raw[:8]!r} does not start with C4 A5")
    length, header_crc = struct.unpack_from("<HH", raw, 2)
    if header_crc != crc16(raw[:4]):
        raise NdiProtocolError("BX reply: bad header CRC")
    if len(raw) != BX_HEADER_SIZE + length + 2:
        raise NdiProtocolError(f"BX reply: {len(raw)} bytes for a body of {length}")
    body = raw[BX_HEADER_SIZE:BX_HEADER_SIZE + length]
    (body_crc,) = struct.unpack_from("<H", raw, BX_HEADER_SIZE + length)
    if body_crc != crc16(body):
        raise NdiProtocolError("BX reply: bad body CRC")
    try:
        count = body[0]
        pos = 1
        transforms = []
        for _ in range(count):
            handle, status = body[pos], body[pos + 1]
            pos += 2
            if status == HANDLE_DISABLED:
                transforms.append(missing_transform(handle, 0, 0, disabled=True))
                continue
            if status == HANDLE_VALID:
                values = struct.unpack_from("<8f", body, pos)
                pos += 32
            elif status == HANDLE_MISSING:
                values = None
            else:
                raise NdiProtocolError(f"BX reply: unknown handle status 0x{status:02X}")
            port_status, frame = struct.unpack_from("<II", body, pos)
            pos += 8
            if values is None:
                transforms.append(missing_transform(handle, port_status, frame))
            else:
                transforms.append(ToolTransform(handle, status, tuple(values[:4]), tuple(values[4:7]),
                                                values[7], port_status, frame))
        (system,) = struct.unpack_from("<H", body, pos)
        pos += 2
    except (IndexError, struct.error):
        raise NdiProtocolError("BX reply: body shorter than its handle count says") from None
    if pos != len(body):
        raise NdiProtocolError(f"BX reply: {len(body) - pos} unexpected trailing bytes")
    return transforms, system
