"""The two ways the host talks to the NDI Aurora: the project's pyserial subset, or ndicapi.

Both backends offer the same small interface to
:class:`softarm.rig.tracker.AuroraTracker`:
``open()``, ``handshake() -> (firmware text, handle list)``, ``start()``,
``poll() -> [ToolTransform]``, ``stop()``, ``close()``; each raises
:class:`BackendError` with a ``kind`` (``"vanished"``, ``"timeout"``,
``"protocol"``, ``"device"``, ``"crashed"``: ndicapi died in its worker) that the adapter turns into a
:class:`~softarm.rig.tracker.TrackerError` saying what to check.

Only the one configured port is ever opened: neither backend enumerates or
probes other serial ports (ndicapi's ``ndiProbe`` is not used either: it
holds the Python GIL for up to 7 s and sends a break on failure).
"""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Callable, List, Optional, Tuple

from softarm.rig.protocols import ndi
from softarm.rig.tracker_common import TOOL_REQUEST, BackendError, rom_chunks

__all__ = ["BackendError", "NdicapiBackend", "QUIET_LINE", "rom_chunks", "SerialBackend", "TOOL_REQUEST"]

QUIET_LINE = 0.02
"""Silence [s] after which a partial reply is taken as corrupted (a 100-byte reply
takes 9 ms at 115200 baud)."""

@contextlib.contextmanager
def _decoding(what: str):
    """Turn a malformed reply into a protocol BackendError."""
    try:
        yield
    except (ndi.NdiProtocolError, ValueError) as exc:
        raise BackendError("protocol", f"{what}: malformed reply: {exc}") from exc


class SerialBackend:
    """The NDI subset of :mod:`softarm.rig.protocols.ndi` over a pyserial URL.

    Parameters
    ----------
    settings
        A :class:`softarm.rig.tracker.TrackerSettings`.
    serial_for_url
        Factory of the port (``serial.serial_for_url``; replaceable in tests).
    """

    def __init__(self, settings, serial_for_url: Optional[Callable] = None):
        self.settings = settings
        self._factory = serial_for_url
        self._port = None
        self._buffer = b""

    # -- life cycle ---------------------------------------------------
    def open(self) -> None:
        """Open the configured port at 9600 baud (the Aurora's rate after power-on)."""
        factory = self._factory
        if factory is None:
            import serial
            factory = serial.serial_for_url
        try:
            self._port = factory(self.settings.port, baudrate=9600, timeout=0.02, write_timeout=1.0)
        except Exception as exc:  # noqa: BLE001 -- pyserial raises several types
            raise BackendError("vanished", f"cannot open {self.settings.port!r}: {exc}") from exc
        self._buffer = b""
        self._port.reset_input_buffer()

    def handshake(self) -> Tuple[str, List[int]]:
        """INIT (with a break and RESET if needed), COMM, VER, tool set-up; return firmware and handles."""
        self._init_with_reset()
        if self.settings.baud != 9600:
            self.okay("COMM", ndi.comm_args(self.settings.baud))
            # The device switches after its reply; give it time before talking faster.
            time.sleep(0.05)
            self._port.baudrate = self.settings.baud
        firmware = self.command("VER", "0")
        with _decoding("port handle set-up"):
            if self.settings.rom_path:
                self._load_rom(Path(self.settings.rom_path))
            for _ in range(4):  # newly initialised tools may expose more handles (NDI API guide)
                pending = ndi.decode_phsr(self.command("PHSR", "02"))
                if not pending:
                    break
                for entry in pending:
                    self.okay("PINIT", f"{entry.handle:02X}")
            for entry in ndi.decode_phsr(self.command("PHSR", "03")):
                self.okay("PENA", f"{entry.handle:02X}D")
            handles = [e.handle for e in ndi.decode_phsr(self.command("PHSR", "04"))]
        return firmware, handles

    def start(self) -> None:
        """TSTART."""
        self.okay("TSTART")

    def poll(self) -> List[ndi.ToolTransform]:
        """One BX (or TX) round trip: the transforms of the latest frame."""
        option = f"{ndi.REPLY_TRANSFORMS | ndi.REPLY_ALL_TRANSFORMS:04X}"
        if self.settings.reply == "tx":
            reply = self.command("TX", option)
            with _decoding("TX"):
                return ndi.decode_tx(reply)[0]
        raw = self.exchange("BX", option, binary=True)
        with _decoding("BX"):
            return ndi.decode_bx(raw)[0]

    def stop(self) -> None:
        """TSTOP."""
        self.okay("TSTOP")

    def close(self, polite: bool = True) -> None:
        """Return the device to 9600 baud (if ``polite``, best effort) and close the port. Safe twice."""
        port, self._port = self._port, None
        if port is None:
            return
        try:
            if polite and self.settings.baud != 9600 and port.is_open:
                # So that the next session's INIT works without a break.
                self._port = port
                self.command("COMM", ndi.comm_args(9600))
        except Exception:  # noqa: BLE001 -- closing must not fail because the device is gone
            pass
        finally:
            self._port = None
            try:
                port.close()
            except Exception:  # noqa: BLE001
                pass

    def discard_input(self) -> None:
        """Drop input until the line is quiet (after a corrupted reply, to resynchronise)."""
        self._buffer = b""
        give_up = time.monotonic() + 10 * QUIET_LINE
        try:
            quiet_since = time.monotonic()
            while time.monotonic() - quiet_since < QUIET_LINE and time.monotonic() < give_up:
                if self._port.read(max(1, self._port.in_waiting)):
                    quiet_since = time.monotonic()
        except Exception as exc:  # noqa: BLE001
            raise BackendError("vanished", f"port {self.settings.port!r}: {exc}") from exc

    # -- exchanges ----------------------------------------------------
    def command(self, name: str, args: str = "") -> str:
        """Send a command and return its text reply (CRC checked, ERRORxx raised)."""
        raw = self.exchange(name, args)
        try:
            return ndi.decode_reply(raw, name)
        except ndi.NdiDeviceError as exc:
            raise BackendError("device", str(exc)) from exc
        except ndi.NdiProtocolError as exc:
            raise BackendError("protocol", f"{name}: {exc}") from exc

    def okay(self, name: str, args: str = "") -> None:
        """Send a command whose only good reply is OKAY."""
        reply = self.command(name, args)
        if reply != "OKAY":
            raise BackendError("protocol", f"{name}: expected OKAY, got {reply[:40]!r}")

    def exchange(self, name: str, args: str = "", *, binary: bool = False,
                 timeout: Optional[float] = None) -> bytes:
        """Send a command, return the raw reply; a text reply to a binary command is decoded as an error."""
        try:
            self._port.write(ndi.encode_command(name, args))
        except Exception as exc:  # noqa: BLE001
            raise BackendError("vanished", f"writing {name} to {self.settings.port!r} failed: {exc}") from exc
        raw = self._read_reply(name, self.settings.reply_timeout if timeout is None else timeout, binary)
        if binary and not raw.startswith(ndi.BX_START):
            # The device refused: ERRORxx comes as text.
            self.command_error(name, raw)
        return raw

    def command_error(self, name: str, raw: bytes) -> None:
        """Raise the error a text reply to a binary command carries."""
        try:
            text = ndi.decode_reply(raw, name)
        except ndi.NdiDeviceError as exc:
            raise BackendError("device", str(exc)) from exc
        except ndi.NdiProtocolError as exc:
            raise BackendError("protocol", f"{name}: {exc}") from exc
        raise BackendError("protocol", f"{name}: expected a binary reply, got {text[:40]!r}")

    def _read_reply(self, name: str, timeout: float, binary: bool = False) -> bytes:
        deadline = time.monotonic() + timeout
        last_data = time.monotonic()
        while True:
            try:
                if binary and len(self._buffer) >= 2 and not self._buffer.startswith(ndi.BX_START) \
                        and not self._buffer.startswith(b"ER"):
                    raise ndi.NdiProtocolError(f"BX reply starts with {self._buffer[:2]!r}, not C4 A5")
                reply, self._buffer = ndi.split_reply(self._buffer)
            except ndi.NdiProtocolError as exc:
                self._buffer = b""
                raise BackendError("protocol", f"{name}: {exc}") from exc
            if reply is not None:
                return reply
            now = time.monotonic()
            if self._buffer and now - last_data > QUIET_LINE:
                # Part of a reply, then silence: its end (CR or length) was corrupted.
                partial, self._buffer = self._buffer, b""
                raise BackendError("protocol", f"{name}: incomplete reply {partial[:40]!r}")
            if now > deadline:
                self._buffer = b""
                raise BackendError("timeout", f"no reply to {name} within {timeout:g} s")
            try:
                chunk = self._port.read(max(1, self._port.in_waiting))
            except Exception as exc:  # noqa: BLE001 -- SerialException, OSError
                raise BackendError("vanished", f"reading the reply to {name} failed: {exc}") from exc
            if chunk:
                self._buffer += chunk
                last_data = time.monotonic()

    def _init_with_reset(self) -> None:
        try:
            self.okay("INIT")
            return
        except BackendError as exc:
            if exc.kind == "vanished":
                raise
            if exc.kind == "device":
                # ERROR0C: still tracking for a host that died without TSTOP.
                self.okay("TSTOP")
                self.okay("INIT")
                return
        # No sensible answer at 9600 baud: the device may still run at another rate
        # from a previous session. A break resets it to 9600 (NDI API guide, RESET).
        self._buffer = b""
        self._port.reset_input_buffer()
        try:
            self._port.send_break(0.25)
        except Exception:  # noqa: BLE001 -- not every URL handler can send a break
            pass
        raw = self._read_reply("BREAK", self.settings.reset_timeout)
        try:
            text = ndi.decode_reply(raw, "BREAK")
        except (ndi.NdiProtocolError, ndi.NdiDeviceError) as exc:
            raise BackendError("protocol", f"after a serial break: {exc}") from exc
        if text != "RESET":
            raise BackendError("protocol", f"after a serial break the device sent {text!r}, not RESET")
        self.okay("INIT")

    def _load_rom(self, path: Path) -> None:
        handle = int(self.command("PHRQ", TOOL_REQUEST), 16)
        for address, chunk in rom_chunks(path):
            self.okay("PVWR", f"{handle:02X}{address:04X}{chunk}")


class NdicapiBackend:
    """The same exchanges through ndicapi (module ``ndicapy``), in a child process.

    ndicapi parses the device's replies in C and cannot be made safe against
    arbitrary bytes from the port (``docs/tracker.md``, "ndicapi and stray
    bytes"): a BX reply with a bad CRC whose bytes are not valid UTF-8 makes
    its Python wrapper release a NULL object (segmentation fault; reproduced
    with ``XYZ`` written into the tracker line), and its Unix serial read
    keeps reading 2047 bytes at a growing offset into a 2048-byte buffer
    until a reply ends. So ndicapi never runs in the host process: the
    calls go to :mod:`softarm.rig.ndicapi_worker`, a child process that owns
    the port; if ndicapi crashes there, the host sees a ``"crashed"``
    :class:`BackendError` (the rig faults and vents) instead of dying.
    ``auto`` does not pick this backend.
    """

    def __init__(self, settings):
        self.settings = settings
        self._worker = None

    def open(self) -> None:
        """Start the worker process and ``ndiOpen`` the configured device path in it."""
        from .ndicapi_worker import WorkerClient

        self._worker = WorkerClient()
        self._worker.call("open", self.settings)

    def handshake(self) -> Tuple[str, List[int]]:
        """Same sequence as :meth:`SerialBackend.handshake`, through ndicapi."""
        firmware, handles = self._worker.call("handshake")
        return firmware, list(handles)

    def select(self, handle: int) -> None:
        """The handle :meth:`poll` reports (ndicapi is asked per handle)."""
        self._worker.call("select", handle)

    def start(self) -> None:
        """TSTART."""
        self._worker.call("start")

    def poll(self) -> List[ndi.ToolTransform]:
        """One BX (or TX) round trip in the worker; the selected handle's transform."""
        return [ndi.ToolTransform(*entry) for entry in self._worker.call("poll")]

    def discard_input(self) -> None:
        """Nothing to do: ndicapi flushes on its own."""

    def stop(self) -> None:
        """TSTOP."""
        self._worker.call("stop")

    def close(self, polite: bool = True) -> None:
        """Return to 9600 baud (if ``polite``, best effort), ``ndiClose``, end the worker. Safe twice."""
        worker, self._worker = self._worker, None
        if worker is not None:
            worker.close(polite)
