"""A pseudo-terminal the rig emulator serves and the host opens like a serial port.

The emulator keeps both ends: it reads and writes the master, and it keeps the
slave open as well, so the host can close and reopen the port (as it would a
USB serial device) without the master reporting a hang-up. Closing the port
(:meth:`PtyPort.close`) closes both ends, which the host sees as a vanished
device: pyserial raises ``SerialException`` on the next read or write.
"""

from __future__ import annotations

import errno
import os
import tty

__all__ = ["PtyPort"]


class PtyPort:
    """One pseudo-terminal: the emulator's end of a serial link.

    Parameters
    ----------
    label
        Name used in messages (``"pressure"`` or ``"tracker"``).

    Attributes
    ----------
    name : str
        Device path the host opens (``/dev/pts/N``), a valid pyserial URL.
    dropped_bytes : int
        Bytes the host never read because its input buffer was full.
    """

    def __init__(self, label: str):
        self.label = label
        self.master, self._slave = os.openpty()
        # Raw mode before the host opens the port: no echo, no CR/LF mapping.
        tty.setraw(self._slave)
        os.set_blocking(self.master, False)
        self.name = os.ttyname(self._slave)
        self.dropped_bytes = 0

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran."""
        return self.master < 0

    def fileno(self) -> int:
        """The master file descriptor (for ``select``)."""
        return self.master

    def read(self) -> bytes:
        """Every byte the host has written so far (``b""`` when none or closed)."""
        if self.closed:
            return b""
        chunks = []
        while True:
            try:
                chunk = os.read(self.master, 4096)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno == errno.EIO:  # no host end open: nothing to read
                    break
                raise
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)

    def write(self, data: bytes) -> None:
        """Send ``data`` to the host; bytes that do not fit are dropped (counted)."""
        if self.closed or not data:
            return
        view = memoryview(data)
        while view:
            try:
                written = os.write(self.master, view)
            except (BlockingIOError, OSError):
                # A host that does not read loses data, as with a real UART.
                self.dropped_bytes += len(view)
                return
            view = view[written:]

    def close(self) -> None:
        """Close both ends; the host sees the device vanish. Safe twice."""
        for fd in (self.master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master = self._slave = -1
