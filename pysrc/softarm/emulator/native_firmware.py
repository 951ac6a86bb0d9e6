"""The reference firmware's C core (``firmware/``), built with the host's C compiler and driven from Python.

:class:`NativePressureDevice` has the interface of
:class:`softarm.emulator.pressure_device.PressureDevice` (``receive``,
``tick``, ``pressures``, ``vented``, ``vent_events``, ``faults``), but every
byte is handled by the firmware's own C code (``firmware/core``) through the
native board port (``firmware/native/sa_native.c``, loaded with ctypes). So
the conformance tests run unchanged against both, and the rig emulator can
serve the firmware (``rig_emulator.py --pressure-firmware native``): its
regulator outputs drive the FMU physics.

:func:`build` compiles the shared library (and :func:`build_executable` the
stand-alone pty firmware, ``softarm_fw_native``) with ``$CC`` (default
``gcc``) into a cache folder keyed by the sources' hash. It needs a checkout
of the repository (the ``firmware/`` folder next to ``pysrc/``).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import threading
from pathlib import Path
from typing import List, Optional, Tuple

from softarm import paths
from softarm.emulator.pressure_device import DeviceFaults, VentEvent
from softarm.rig.protocols import pressure as wire
from softarm.rig.protocols.pressure import DeviceState, VentReason

__all__ = ["FIRMWARE_DIR", "FirmwareBuildError", "NativePressureDevice", "build", "build_executable"]

FIRMWARE_DIR = paths.FIRMWARE_DIR
"""The firmware sources (package data: the checkout's ``firmware/``, or the installed copy)."""
_CORE = ("core/softarm_protocol.c", "native/sa_native.c")
_HEADERS = ("core/softarm_protocol.h", "native/sa_native.h")
_CFLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror")
_lock = threading.Lock()


class FirmwareBuildError(RuntimeError):
    """The firmware could not be compiled (no compiler, no sources, a compile error)."""


def _cache_dir(sources) -> Path:
    digest = hashlib.sha256()
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + (FIRMWARE_DIR / name).read_bytes())
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "softarm" / "firmware"
    return root / digest.hexdigest()[:16]


def _compile(target: str, sources, extra=()) -> Path:
    if not FIRMWARE_DIR.is_dir():
        raise FirmwareBuildError(f"no firmware sources at {FIRMWARE_DIR}: reinstall the package")
    compiler = os.environ.get("CC", "gcc")
    if shutil.which(compiler) is None:
        raise FirmwareBuildError(f"no C compiler {compiler!r} (set CC or install gcc)")
    with _lock:
        out = _cache_dir(tuple(sources) + _HEADERS) / target
        if out.exists():
            return out
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_suffix(out.suffix + f".{os.getpid()}.tmp")
        command = [compiler, *_CFLAGS, *extra, "-o", str(partial), *[str(FIRMWARE_DIR / s) for s in sources]]
        proc = subprocess.run(command, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FirmwareBuildError(f"compiling the firmware failed: {' '.join(command)}\n{proc.stderr}")
        os.replace(partial, out)
        return out


def build() -> Path:
    """The shared library of the core and the native port (built once per source version)."""
    return _compile("libsoftarm_fw.so", _CORE, ("-shared", "-fPIC"))


def build_executable() -> Path:
    """The stand-alone firmware on a pseudo-terminal (``firmware/native/main.c``)."""
    return _compile("softarm_fw_native", _CORE + ("native/main.c",))


_library: Optional[ctypes.CDLL] = None


def _lib() -> ctypes.CDLL:
    global _library
    if _library is None:
        lib = ctypes.CDLL(str(build()))
        p, u8p, size = ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint8), ctypes.c_size_t
        lib.sa_lib_new.restype = p
        lib.sa_lib_new.argtypes = [ctypes.c_uint16, ctypes.c_uint16, ctypes.c_uint8, ctypes.c_int]
        lib.sa_lib_set_measured.argtypes = [p, ctypes.c_int, ctypes.c_int32]
        lib.sa_lib_free.argtypes = [p]
        lib.sa_lib_receive.restype = size
        lib.sa_lib_receive.argtypes = [p, ctypes.c_char_p, size, ctypes.c_uint32, ctypes.c_int, u8p, size]
        lib.sa_lib_poll.restype = size
        lib.sa_lib_poll.argtypes = [p, ctypes.c_uint32, u8p, size]
        lib.sa_lib_power_off.argtypes = [p]
        for name, restype in (("sa_lib_output", ctypes.c_uint16), ("sa_lib_setpoint", ctypes.c_uint16)):
            getattr(lib, name).restype = restype
            getattr(lib, name).argtypes = [p, ctypes.c_int]
        for name, restype in (("sa_lib_state", ctypes.c_int), ("sa_lib_vent_reason", ctypes.c_int),
                              ("sa_lib_vents", ctypes.c_uint32), ("sa_lib_frames_received", ctypes.c_uint32),
                              ("sa_lib_corrupt_frames", ctypes.c_uint32)):
            getattr(lib, name).restype = restype
            getattr(lib, name).argtypes = [p]
        lib.sa_lib_crc16.restype = ctypes.c_uint16
        lib.sa_lib_crc16.argtypes = [ctypes.c_char_p, size]
        for name in ("sa_lib_cobs_encode", "sa_lib_cobs_decode"):
            getattr(lib, name).restype = ctypes.c_int
            getattr(lib, name).argtypes = [ctypes.c_char_p, size, u8p, size]
        _library = lib
    return _library


def crc16(data: bytes) -> int:
    """The firmware's CRC-16/CCITT-FALSE."""
    return _lib().sa_lib_crc16(data, len(data))


def cobs(data: bytes, decode: bool = False) -> Optional[bytes]:
    """The firmware's COBS encoder (or decoder); ``None`` where it refuses the input."""
    out = (ctypes.c_uint8 * 600)()
    fn = _lib().sa_lib_cobs_decode if decode else _lib().sa_lib_cobs_encode
    n = fn(data, len(data), out, len(out))
    return None if n < 0 else bytes(out[:n])


class NativePressureDevice:
    """The firmware core as a device state machine (times in seconds, as :class:`PressureDevice`).

    Parameters are those of ``PressureDevice`` (``channels`` and
    ``protocol_version`` are fixed by the firmware: 3 and 1). With
    ``sensors`` (measured pressures [mbar] at a time [s]) the native port has
    a ``read_pressure`` that returns them.
    """

    def __init__(self, p_max: float = 2.5, watchdog_timeout: float = 0.1, corrupt_limit: int = 3,
                 sensors=None):
        if not (0 < p_max <= 65.535):
            raise ValueError(f"p_max must be in (0, 65.535] bar, not {p_max!r}")
        if not (0.001 <= watchdog_timeout <= 65.535):
            raise ValueError(f"watchdog_timeout must be in [0.001, 65.535] s, not {watchdog_timeout!r}")
        self._lib = _lib()
        self.p_max_mbar = wire.bar_to_mbar([p_max])[0]
        self.watchdog_timeout = round(watchdog_timeout * 1000) / 1000.0
        self.sensors = sensors
        self._board = self._lib.sa_lib_new(self.p_max_mbar, int(round(watchdog_timeout * 1000)), corrupt_limit,
                                           int(sensors is not None))
        if not self._board:
            raise MemoryError("sa_lib_new")
        self._out = (ctypes.c_uint8 * 512)()
        self._vents = self._lib.sa_lib_vents(self._board)  # the power-up vent
        self._last_poll: Optional[float] = None
        self.faults = DeviceFaults()
        self.vent_events: List[VentEvent] = []

    def __del__(self):
        board, self._board = getattr(self, "_board", None), None
        if board:
            self._lib.sa_lib_free(board)

    @staticmethod
    def _ms(now: float) -> int:
        return int(round(now * 1000.0)) & 0xFFFFFFFF

    def receive(self, data: bytes, now: float) -> bytes:
        """Bytes that arrived at ``now`` [s]; the bytes the firmware sends back."""
        caller_late = self._last_poll is not None and now - self._last_poll > self.watchdog_timeout
        self._last_poll = now
        if self.faults.stalled:
            return b""
        if self.sensors is not None:
            for ch, mbar in enumerate(self.sensors(now)):
                self._lib.sa_lib_set_measured(self._board, ch, min(max(int(mbar), 0), 0xFFFF))
        n = self._lib.sa_lib_receive(self._board, bytes(data), len(data), self._ms(now), int(not caller_late),
                                     self._out, len(self._out))
        return self._after(now, bytes(self._out[:n]))

    def tick(self, now: float) -> bytes:
        """Run the firmware's watchdog at ``now`` [s]."""
        self._last_poll = now
        if self.faults.stalled:
            return b""
        n = self._lib.sa_lib_poll(self._board, self._ms(now), self._out, len(self._out))
        return self._after(now, bytes(self._out[:n]))

    def _after(self, now: float, out: bytes) -> bytes:
        vents = self._lib.sa_lib_vents(self._board)
        if vents != self._vents:
            self._vents = vents
            self.vent_events.append(VentEvent(now, VentReason(self._lib.sa_lib_vent_reason(self._board))))
        if out and self.faults.corrupt_replies:
            frames = out.split(b"\x00")[:-1]
            damaged = []
            for frame in frames:
                if self.faults.corrupt_replies:
                    if self.faults.corrupt_replies > 0:
                        self.faults.corrupt_replies -= 1
                    frame = frame[:-1] + bytes((frame[-1] ^ 0x01 or 0x02,))
                damaged.append(frame + b"\x00")
            out = b"".join(damaged)
        return out

    @property
    def setpoints_mbar(self) -> Tuple[int, int, int]:
        """Setpoints the firmware holds [mbar]."""
        return tuple(self._lib.sa_lib_setpoint(self._board, ch) for ch in range(3))

    @setpoints_mbar.setter
    def setpoints_mbar(self, value) -> None:
        if any(value):
            raise ValueError("only venting (0, 0, 0) can be forced on the firmware")
        self._lib.sa_lib_power_off(self._board)
        self._vents = self._lib.sa_lib_vents(self._board)

    @property
    def outputs_mbar(self) -> Tuple[int, int, int]:
        """What the firmware drives the regulators with [mbar] (its hardware interface)."""
        return tuple(self._lib.sa_lib_output(self._board, ch) for ch in range(3))

    @property
    def pressures(self) -> Tuple[float, float, float]:
        """Regulator outputs [bar] (what the chambers get)."""
        return wire.mbar_to_bar(self.outputs_mbar)

    @property
    def vented(self) -> bool:
        """True when every regulator output is 0."""
        return not any(self.outputs_mbar)

    @property
    def state(self) -> DeviceState:
        return DeviceState(self._lib.sa_lib_state(self._board))

    @property
    def vent_reason(self) -> VentReason:
        return VentReason(self._lib.sa_lib_vent_reason(self._board))

    @property
    def frames_received(self) -> int:
        return self._lib.sa_lib_frames_received(self._board)

    @property
    def corrupt_frames(self) -> int:
        return self._lib.sa_lib_corrupt_frames(self._board)
