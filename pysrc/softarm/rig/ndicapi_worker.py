"""ndicapi in a child process: a native crash there cannot take the host down.

The host's :class:`softarm.rig.tracker_backends.NdicapiBackend` starts
``python -m softarm.rig.ndicapi_worker`` and sends it calls over its
stdin/stdout pipes (length-prefixed pickles of ``(method, args)``; replies
``("ok", value)`` or ``("error", kind, message)``). Only the host writes
requests and only this worker writes replies, so both ends trust the pickles.
If the worker dies (ndicapi segfaulted on a reply, see
``docs/tracker.md``), the host's next read gets end-of-file and the call
raises a ``"crashed"`` :class:`~softarm.rig.tracker_common.BackendError`
naming the signal.
"""

from __future__ import annotations

import os
import pickle
import signal
import struct
import subprocess
import sys
import threading
from pathlib import Path
from typing import List, Tuple

__all__ = ["WorkerClient", "NdicapiSession"]

_LENGTH = struct.Struct("<I")


def _write_message(stream, message) -> None:
    data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_LENGTH.pack(len(data)) + data)
    stream.flush()


def _read_exactly(stream, count: int) -> bytes:
    chunks = []
    while count:
        chunk = stream.read(count)
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        count -= len(chunk)
    return b"".join(chunks)


def _read_message(stream):
    (length,) = _LENGTH.unpack(_read_exactly(stream, _LENGTH.size))
    return pickle.loads(_read_exactly(stream, length))


class WorkerClient:
    """The host's end: one worker process, one call at a time (calls are serialised by a lock)."""

    def __init__(self):
        package_root = str(Path(__file__).resolve().parents[2])
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([package_root, env.get("PYTHONPATH", "")])
        self._process = subprocess.Popen(
            [sys.executable, "-m", "softarm.rig.ndicapi_worker"], stdin=subprocess.PIPE,
            stdout=subprocess.PIPE, env=env, start_new_session=True)
        self._lock = threading.Lock()
        self._dead = ""

    def call(self, method: str, *args):
        """Run ``method`` in the worker and return its value; raise its BackendError."""
        from .tracker_common import BackendError

        with self._lock:
            if self._dead:
                raise BackendError("crashed", self._dead)
            try:
                _write_message(self._process.stdin, (method, args))
                reply = _read_message(self._process.stdout)
            except (EOFError, OSError, struct.error, pickle.UnpicklingError):
                self._dead = self._death_message(method)
                raise BackendError("crashed", self._dead) from None
        if reply[0] == "ok":
            return reply[1]
        raise BackendError(reply[1], reply[2])

    def _death_message(self, method: str) -> str:
        try:
            code = self._process.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            self._process.kill()
            code = self._process.wait()
        how = (f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}")
        return (f"the ndicapi library crashed during {method} ({how}) on bytes from the tracker line; "
                "tracker.backend = 'pyserial' checks every reply in Python")

    def close(self, polite: bool = True) -> None:
        """Close the device in the worker (best effort) and end the worker. Safe twice."""
        process, self._process = self._process, None
        if process is None:
            return
        try:
            if not self._dead:
                with self._lock:
                    _write_message(process.stdin, ("close", (polite,)))
                    _read_message(process.stdout)
        except Exception:  # noqa: BLE001 -- a dead worker closes nothing
            pass
        for stream in (process.stdin, process.stdout):
            try:
                stream.close()
            except OSError:
                pass
        try:
            process.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


class NdicapiSession:
    """The ndicapy calls themselves (run in the worker process only)."""

    # ndicapi's own error codes (ndicapy.NDI_BAD_CRC ... NDI_PROBE_FAIL).
    _KINDS = {0x100: "protocol", 0x101: "vanished", 0x102: "device", 0x103: "timeout",
              0x104: "vanished", 0x105: "vanished", 0x106: "timeout", 0x107: "timeout"}

    def __init__(self):
        self.settings = None
        self._device = None
        self._handle_byte = b""
        self._ndicapy = None

    def open(self, settings) -> None:
        """``ndiOpen`` the configured device path."""
        from .tracker_common import BackendError

        self.settings = settings
        try:
            import ndicapy
        except ImportError as exc:
            raise BackendError("device", "backend 'ndicapi' needs the ndicapi package "
                                         "(pip install scikit-surgerynditracker)") from exc
        self._ndicapy = ndicapy
        self._device = ndicapy.ndiOpen(settings.port)
        if not self._device:
            raise BackendError("vanished", f"ndicapi cannot open {settings.port!r}")

    def _command(self, text: str):
        from .tracker_common import BackendError

        try:
            reply = self._ndicapy.ndiCommand(self._device, text)
            failure = ""
        except OSError as exc:  # ndicapy raises on any error; the code stays in the device
            failure = str(exc)
            reply = None
        error = self._ndicapy.ndiGetError(self._device)
        if error or failure:
            kind = self._KINDS.get(error, "device")
            raise BackendError(kind, f"{text}: {failure or self._ndicapy.ndiErrorString(error)} (0x{error:X})")
        return reply

    def handshake(self) -> Tuple[str, List[int]]:
        """Same sequence as the pyserial backend's handshake, through ndicapi."""
        from softarm.rig.protocols import ndi
        from .tracker_common import BackendError, TOOL_REQUEST, rom_chunks

        api = self._ndicapy
        try:
            self._command("INIT:")
        except BackendError as exc:
            if exc.kind == "device":  # still tracking for a host that died without TSTOP
                self._command("TSTOP:")
                self._command("INIT:")
            else:
                self._reset_and_init()
        if self.settings.baud != 9600:
            self._command(f"COMM:{ndi.comm_args(self.settings.baud)}")
        firmware = api.ndiVER(self._device, 0)
        if self.settings.rom_path:
            self._command(f"PHRQ:{TOOL_REQUEST}")
            handle = int(api.ndiGetPHRQHandle(self._device))
            # Not ndiPVWRFromFile: it holds the GIL for the whole transfer.
            for address, chunk in rom_chunks(Path(self.settings.rom_path)):
                self._command(f"PVWR:{handle:02X}{address:04X}{chunk}")
        for _ in range(4):
            self._command("PHSR:02")
            count = api.ndiGetPHSRNumberOfHandles(self._device)
            if not count:
                break
            for handle in [api.ndiGetPHSRHandle(self._device, i) for i in range(count)]:
                self._command(f"PINIT:{handle:02X}")
        self._command("PHSR:03")
        for handle in [api.ndiGetPHSRHandle(self._device, i)
                       for i in range(api.ndiGetPHSRNumberOfHandles(self._device))]:
            self._command(f"PENA:{handle:02X}D")
        self._command("PHSR:04")
        handles = [api.ndiGetPHSRHandle(self._device, i) for i in range(api.ndiGetPHSRNumberOfHandles(self._device))]
        return firmware, handles

    def _reset_and_init(self) -> None:
        """Serial break, RESET, INIT (ndicapi's ndiRESET waits up to 5 s for RESET)."""
        from .tracker_common import BackendError

        try:
            self._ndicapy.ndiRESET(self._device)
        except OSError as exc:
            raise BackendError("timeout", f"no reply to INIT and no RESET after a serial break: {exc}") from exc
        self._command("INIT:")

    def select(self, handle: int) -> None:
        """The handle :meth:`poll` reports."""
        self._handle_byte = bytes([handle])

    def start(self) -> None:
        """TSTART."""
        self._command("TSTART:")

    def poll(self):
        """One BX (or TX) round trip; the selected handle's transform as a plain tuple."""
        from softarm.rig.protocols import ndi

        api, dev, h = self._ndicapy, self._device, self._handle_byte
        option = f"{ndi.REPLY_TRANSFORMS | ndi.REPLY_ALL_TRANSFORMS:04X}"
        if self.settings.reply == "tx":
            self._command(f"TX:{option}")
            values, port_status, frame = api.ndiGetTXTransform(dev, h), api.ndiGetTXPortStatus(dev, h), \
                api.ndiGetTXFrame(dev, h)
        else:
            self._command(f"BX:{option}")
            values, port_status, frame = api.ndiGetBXTransform(dev, h), api.ndiGetBXPortStatus(dev, h), \
                api.ndiGetBXFrame(dev, h)
        handle = h[0]
        if isinstance(values, str):  # "MISSING" or "DISABLED"
            entry = ndi.missing_transform(handle, int(port_status), int(frame), values == "DISABLED")
        else:
            entry = ndi.ToolTransform(handle, ndi.HANDLE_VALID, tuple(map(float, values[:4])),
                                      tuple(map(float, values[4:7])), float(values[7]),
                                      int(port_status), int(frame))
        return [tuple(entry)]

    def stop(self) -> None:
        """TSTOP."""
        self._command("TSTOP:")

    def close(self, polite: bool = True) -> None:
        """Return to 9600 baud (if ``polite``, best effort) and ``ndiClose``."""
        from softarm.rig.protocols import ndi

        device, self._device = self._device, None
        if device is None:
            return
        try:
            if polite and self.settings.baud != 9600:
                self._ndicapy.ndiCommand(device, f"COMM:{ndi.comm_args(9600)}")
        except Exception:  # noqa: BLE001
            pass
        finally:
            self._ndicapy.ndiClose(device)


def serve(stdin=None, stdout=None) -> None:
    """Answer calls until the host closes the pipe."""
    from .tracker_common import BackendError

    stdin = stdin or sys.stdin.buffer
    stdout = stdout or sys.stdout.buffer
    # A terminal Ctrl-C goes to the host, which closes the worker itself.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    session = NdicapiSession()
    while True:
        try:
            method, args = _read_message(stdin)
        except EOFError:
            session.close(polite=False)
            return
        try:
            reply = ("ok", getattr(session, method)(*args))
        except BackendError as exc:
            reply = ("error", exc.kind, str(exc))
        except Exception as exc:  # noqa: BLE001 -- reported to the host as a protocol error
            reply = ("error", "protocol", f"{type(exc).__name__}: {exc}")
        _write_message(stdout, reply)
        if method == "close":
            return


if __name__ == "__main__":
    serve()
