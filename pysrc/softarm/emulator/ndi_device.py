"""Device side of the NDI Aurora protocol subset: a state machine, bytes in -> bytes out.

The rig emulator feeds :class:`AuroraDevice` with whatever the host wrote to
the tracker pseudo-terminal, together with its own clock, and writes the
returned bytes back. The emulator sets the sensor orientation from the
plant's angle (:func:`softarm.rig.orientation.sensor_quaternion`); the
device latches it once per tracker frame (40 Hz on the emulator's clock),
adds the orientation noise of the Aurora if asked, and answers TX/BX with
the latched frame, as the real system reports the latest completed frame.

One wired sensor (5-DOF or 6-DOF) sits in port 1 with handle ``0x0A``; a
tool definition written with PHRQ/PVWR gets its own handle, which reports
the same sensor. Fault modes (:class:`DeviceFaults`) can be switched at any
time: sensor missing, (partially) out of volume, dropped frames (the frame
number stops advancing), corrupted replies (one byte flipped, so the host's
CRC check fails) and a stall (no replies at all).

A serial break cannot travel through a pseudo-terminal, so the emulator
calls :meth:`AuroraDevice.serial_break` itself when it wants to test the
reset path; ``feed`` never sees one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from collections import deque
from typing import Callable, Deque, Dict, List, Optional, Sequence, Tuple

import numpy as np

from softarm.rig.protocols import ndi
from softarm.rig.orientation import from_axis_angle, multiply, normalized

__all__ = ["AuroraDevice", "DEFAULT_FREEZE_TAG", "DeviceFaults", "FRAME_RATE_HZ", "MAX_LINE", "WIRED_HANDLE"]

WIRED_HANDLE = 0x0A
FRAME_RATE_HZ = 40.0
"""The Aurora's tracking rate [Hz]."""

DEFAULT_FREEZE_TAG = "AURORA Rev 010"
"""Firmware tag in the VER reply (scikit-surgerynditracker uses TX for Rev 007/008, BX otherwise)."""

MAX_LINE = 1024
"""Longest command line accepted before answering 'command too long'."""


@dataclass
class DeviceFaults:
    """Fault modes of the emulated tracker (switch them at any time)."""

    missing: bool = False
    """The sensor is not seen: transforms are reported MISSING."""
    out_of_volume: str = "none"
    """``"none"``, ``"partial"`` or ``"full"``: the matching port status bit is set."""
    drop_probability: float = 0.0
    """Chance that a tracker frame is dropped (the previous one is reported again)."""
    corrupt_probability: float = 0.0
    """Chance that a reply gets one byte flipped."""
    stall: bool = False
    """The device stops answering (commands are swallowed)."""


@dataclass
class _Handle:
    occupied: bool = True
    initialized: bool = False
    enabled: bool = False
    rom_bytes: int = 0

    @property
    def status(self) -> int:
        return ((ndi.PORT_OCCUPIED if self.occupied else 0)
                | (ndi.PORT_INITIALIZED if self.initialized else 0)
                | (ndi.PORT_ENABLED if self.enabled else 0))


class AuroraDevice:
    """Emulated NDI Aurora with one sensor.

    Parameters
    ----------
    dof
        5 or 6: a 5-DOF sensor reports no roll (the quaternion is the
        smallest rotation taking ``z`` to the sensor axis).
    noise_rad
        Standard deviation of the orientation noise per frame [rad], drawn
        independently about each axis (the in-plane bending angle then has
        this standard deviation). 0 disables it.
    seed
        Seed of the noise and fault random numbers.
    frame_rate
        Tracker frame rate [Hz].
    freeze_tag
        Firmware tag reported by ``VER``.
    """

    def __init__(self, *, dof: int = 6, noise_rad: float = 0.0, seed: int = 0,
                 frame_rate: float = FRAME_RATE_HZ, freeze_tag: str = DEFAULT_FREEZE_TAG):
        if dof not in (5, 6):
            raise ValueError(f"dof must be 5 or 6, not {dof!r}")
        if not (noise_rad >= 0.0 and math.isfinite(noise_rad)):
            raise ValueError(f"noise_rad must be >= 0, not {noise_rad!r}")
        if not (frame_rate > 0.0 and math.isfinite(frame_rate)):
            raise ValueError(f"frame_rate must be > 0, not {frame_rate!r}")
        self.dof = dof
        self.noise_rad = float(noise_rad)
        self.frame_rate = float(frame_rate)
        self.freeze_tag = freeze_tag
        self.faults = DeviceFaults()
        self._rng = np.random.default_rng(seed)
        self._buffer = b""
        self._pose = (np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3))
        self._frame_index: Optional[int] = None
        self._frame_number = 0
        self._frame_pose = self._pose
        self.commands: Deque[str] = deque(maxlen=4096)
        """Names of the latest commands received (for tests and logs)."""
        self._power_on()

    # ------------------------------------------------------------------ state

    def _power_on(self) -> None:
        self.baud = 9600
        """Baud rate the device listens at (9600 after power-on and break)."""
        self.initialized = False
        self.tracking = False
        self._handles: Dict[int, _Handle] = {WIRED_HANDLE: _Handle()}
        self._buffer = b""

    def serial_break(self) -> bytes:
        """A serial break: reset to 9600 baud and answer ``RESET``."""
        self._power_on()
        return ndi.RESET

    def set_pose(self, quaternion: Sequence[float], position_mm: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        """Set the true sensor pose (latched at the next frame boundary)."""
        q = normalized(quaternion)
        self._pose = (q if q[0] >= 0 else -q, np.asarray(position_mm, dtype=float).copy())

    def frame_number(self, now: float) -> int:
        """Frame number reported at time ``now`` [s, emulator clock]."""
        self._latch(now)
        return self._frame_number

    # ------------------------------------------------------------------ bytes

    def feed(self, data: bytes, now: float) -> bytes:
        """Consume bytes from the host at time ``now``; return the bytes to send back."""
        if self.faults.stall:
            self._buffer = b""
            return b""
        self._buffer += data
        out = []
        while True:
            end = self._buffer.find(ndi.CR)
            if end < 0:
                if len(self._buffer) > MAX_LINE:
                    self._buffer = b""
                    out.append(ndi.encode_error(0x02))
                break
            line, self._buffer = self._buffer[:end], self._buffer[end + 1:]
            reply = self._answer(line.lstrip(b"\n\x00"), now)
            out.append(self._maybe_corrupt(reply))
        return b"".join(out)

    def _maybe_corrupt(self, reply: bytes) -> bytes:
        if self.faults.corrupt_probability <= 0.0 or self._rng.random() >= self.faults.corrupt_probability:
            return reply
        # Flip a byte that is not the final CR, so the host's CRC check must catch it.
        index = int(self._rng.integers(0, max(1, len(reply) - 1)))
        corrupted = bytearray(reply)
        corrupted[index] ^= 0x01 if corrupted[index] ^ 0x01 != 0x0D else 0x02
        return bytes(corrupted)

    def _answer(self, line: bytes, now: float) -> bytes:
        try:
            command = ndi.parse_command(line)
        except ndi.NdiDeviceError as exc:
            return ndi.encode_error(exc.code)
        self.commands.append(command.name)
        handler = self._HANDLERS.get(command.name)
        if handler is None:
            return ndi.encode_error(0x01)
        try:
            return handler(self, command.args, now)
        except ndi.NdiDeviceError as exc:
            return ndi.encode_error(exc.code)

    # ------------------------------------------------------------------ commands

    def _init(self, args: str, now: float) -> bytes:
        if self.tracking:
            raise ndi.NdiDeviceError(0x0C)
        self.initialized = True
        return ndi.OKAY

    def _comm(self, args: str, now: float) -> bytes:
        baud = ndi.parse_comm_args(args)
        # The reply goes out at the old rate; the device switches after it.
        self.baud = baud
        return ndi.OKAY

    def _ver(self, args: str, now: float) -> bytes:
        if args not in ("", "0", "4", "5"):
            raise ndi.NdiDeviceError(0x23)
        return ndi.encode_reply(
            "Aurora Control Unit\n"
            f"Freeze Tag: {self.freeze_tag}\n"
            "Freeze Date: 01 Jan 2020\n"
            "(C) Northern Digital Inc.\n"
            "Emulated by softarm.emulator.ndi_device\n")

    def _getinfo(self, args: str, now: float) -> bytes:
        # ndicapi's probe asks; an Aurora without the newer API refuses it.
        return ndi.encode_error(0x01)

    def _beep(self, args: str, now: float) -> bytes:
        if not (len(args) == 1 and args in "123456789"):
            raise ndi.NdiDeviceError(0x23)
        return ndi.encode_reply("1")

    def _require_initialized(self) -> None:
        if not self.initialized:
            raise ndi.NdiDeviceError(0x10)

    def _handle(self, args: str, command: str, extra: int = 0) -> Tuple[int, _Handle]:
        handle = ndi.parse_handle(args, command, extra)
        if handle not in self._handles:
            raise ndi.NdiDeviceError(0x2B, command)
        return handle, self._handles[handle]

    def _phsr(self, args: str, now: float) -> bytes:
        self._require_initialized()
        option = int(args or "0", 16) if all(c in "0123456789ABCDEFabcdef" for c in args) else -1
        selectors: Dict[int, Callable[[_Handle], bool]] = {
            ndi.PHSR_ALL: lambda h: True,
            ndi.PHSR_TO_FREE: lambda h: not h.occupied,
            ndi.PHSR_TO_INITIALIZE: lambda h: h.occupied and not h.initialized,
            ndi.PHSR_TO_ENABLE: lambda h: h.initialized and not h.enabled,
            ndi.PHSR_ENABLED: lambda h: h.enabled,
        }
        if option not in selectors:
            raise ndi.NdiDeviceError(0x23)
        entries = [ndi.HandleState(n, h.status) for n, h in sorted(self._handles.items()) if selectors[option](h)]
        return ndi.encode_reply(ndi.encode_phsr(entries))

    def _phf(self, args: str, now: float) -> bytes:
        self._require_initialized()
        handle, _ = self._handle(args, "PHF")
        del self._handles[handle]
        if handle == WIRED_HANDLE:
            # The sensor is still plugged in: the port gets its handle back, uninitialised.
            self._handles[WIRED_HANDLE] = _Handle()
        return ndi.OKAY

    def _phrq(self, args: str, now: float) -> bytes:
        self._require_initialized()
        if len(args) not in (0, 14):
            raise ndi.NdiDeviceError(0x07)
        free = next((h for h in range(1, 0x0A) if h not in self._handles), None)
        if free is None:
            raise ndi.NdiDeviceError(0x2D)
        self._handles[free] = _Handle(occupied=False)
        return ndi.encode_reply(f"{free:02X}")

    def _pvwr(self, args: str, now: float) -> bytes:
        self._require_initialized()
        handle, state = self._handle(args[:2], "PVWR")
        address, data = args[2:6], args[6:]
        if len(address) != 4 or len(data) != 128:
            raise ndi.NdiDeviceError(0x07)
        try:
            offset = int(address, 16)
            bytes.fromhex(data)
        except ValueError:
            raise ndi.NdiDeviceError(0x23) from None
        if offset % 64 or offset >= 1024:
            raise ndi.NdiDeviceError(0x23)
        state.rom_bytes = max(state.rom_bytes, offset + 64)
        state.occupied = True
        return ndi.OKAY

    def _pinit(self, args: str, now: float) -> bytes:
        self._require_initialized()
        _, state = self._handle(args, "PINIT")
        if not state.occupied:
            raise ndi.NdiDeviceError(0x0D)
        state.initialized = True
        return ndi.OKAY

    def _pena(self, args: str, now: float) -> bytes:
        self._require_initialized()
        _, state = self._handle(args, "PENA", extra=1)
        if args[2:] not in ("S", "D", "B"):
            raise ndi.NdiDeviceError(0x09)
        if not state.initialized:
            raise ndi.NdiDeviceError(0x0E)
        state.enabled = True
        return ndi.OKAY

    def _pdis(self, args: str, now: float) -> bytes:
        self._require_initialized()
        _, state = self._handle(args, "PDIS")
        state.enabled = False
        return ndi.OKAY

    def _tstart(self, args: str, now: float) -> bytes:
        self._require_initialized()
        if not any(h.enabled for h in self._handles.values()):
            raise ndi.NdiDeviceError(0x12)
        self.tracking = True
        return ndi.OKAY

    def _tstop(self, args: str, now: float) -> bytes:
        self.tracking = False
        return ndi.OKAY

    def _tx(self, args: str, now: float) -> bytes:
        return ndi.encode_tx(self._transforms(args, now))

    def _bx(self, args: str, now: float) -> bytes:
        return ndi.encode_bx(self._transforms(args, now))

    _HANDLERS = {
        "INIT": _init, "COMM": _comm, "VER": _ver, "GETINFO": _getinfo, "BEEP": _beep,
        "PHSR": _phsr, "PHF": _phf, "PHRQ": _phrq, "PVWR": _pvwr, "PINIT": _pinit,
        "PENA": _pena, "PDIS": _pdis, "TSTART": _tstart, "TSTOP": _tstop, "TX": _tx, "BX": _bx,
    }

    # ------------------------------------------------------------------ frames

    def _transforms(self, args: str, now: float) -> List[ndi.ToolTransform]:
        if not self.tracking:
            raise ndi.NdiDeviceError(0x0C)
        try:
            option = int(args, 16) if args else ndi.REPLY_TRANSFORMS
        except ValueError:
            raise ndi.NdiDeviceError(0x23) from None
        if not option & ndi.REPLY_TRANSFORMS:
            raise ndi.NdiDeviceError(0x23)
        self._latch(now)
        quaternion, position = self._frame_pose
        volume_bits = {"none": 0, "partial": ndi.PORT_PARTIALLY_OUT_OF_VOLUME,
                       "full": ndi.PORT_OUT_OF_VOLUME}.get(self.faults.out_of_volume, 0)
        result = []
        for handle, state in sorted(self._handles.items()):
            if not state.enabled:
                continue
            port_status = state.status | volume_bits
            hidden = volume_bits and not option & ndi.REPLY_ALL_TRANSFORMS
            if self.faults.missing or hidden:
                result.append(ndi.missing_transform(handle, port_status, self._frame_number))
            else:
                result.append(ndi.ToolTransform(handle, ndi.HANDLE_VALID, tuple(quaternion), tuple(position),
                                                0.1, port_status, self._frame_number))
        return result

    def _latch(self, now: float) -> None:
        index = math.floor(now * self.frame_rate)
        if self._frame_index is not None and index <= self._frame_index:
            return
        if self._frame_index is not None and self.faults.drop_probability > 0.0 \
                and self._rng.random() < self.faults.drop_probability:
            # Dropped: the host keeps seeing the previous frame and its number.
            self._frame_index = index
            return
        self._frame_index = index
        # The counter runs with the clock whether or not anyone polls (first frame: 1).
        self._frame_number = index + 1
        self._frame_pose = (self._measured_orientation(), self._pose[1].copy())

    def _measured_orientation(self) -> np.ndarray:
        q = self._pose[0]
        if self.noise_rad > 0.0:
            rotation = self._rng.normal(0.0, self.noise_rad, 3)
            angle = float(np.linalg.norm(rotation))
            if angle > 0.0:
                q = multiply(q, from_axis_angle(rotation, angle))
        if self.dof == 5:
            q = _without_roll(q)
        return q if q[0] >= 0.0 else -q


def _without_roll(q: np.ndarray) -> np.ndarray:
    """Smallest rotation taking ``z`` to the direction ``q`` gives it (what a 5-DOF sensor reports)."""
    w, x, y, z = q
    axis = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    cos_angle = max(-1.0, min(1.0, float(axis[2])))
    rotation_axis = np.cross([0.0, 0.0, 1.0], axis)
    if np.linalg.norm(rotation_axis) < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if cos_angle > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    return from_axis_angle(rotation_axis, math.acos(cos_angle))
