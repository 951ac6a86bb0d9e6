"""The HIL run's streaming recorder: formatted in the loop, written and synced off it.

:class:`softarm.simulation.recorder.Recorder` streams rows to a CSV file and
writes and ``fsync``-s them in the thread that appends. On the rig that
thread is the real-time loop, and file I/O has no upper bound on its time: one
``fsync`` took 2-6 ms on this kind of machine (ext4), and a plain ``write``
can block for tens of milliseconds while the kernel throttles a disk busy
with other work. :class:`LiveRecorder` therefore splits the job:

- the loop thread formats the pending rows (a fraction of a millisecond,
  every ``flush_interval_s``) and hands the text to a writer thread;
- the writer thread writes and flushes it at once (after that a crash of the
  process loses nothing handed over), and ``fsync``-s every
  ``sync_interval_s`` (which bounds what a power cut can lose).

File I/O releases the GIL, so a blocked write never holds up the loop.
"""

from __future__ import annotations

import collections
import os
import threading
import time

from softarm.simulation.recorder import Recorder, format_row

__all__ = ["LiveRecorder"]


class LiveRecorder(Recorder):
    """A :class:`~softarm.simulation.recorder.Recorder` whose file I/O runs in a writer thread.

    Parameters
    ----------
    columns, stream_path, flush_rows, flush_interval_s
        As for :class:`~softarm.simulation.recorder.Recorder`: pending rows
        are handed over every ``flush_rows`` rows or ``flush_interval_s``
        seconds (0.1 s by default), whichever comes first.
    sync_interval_s : float
        Period of the writer's ``fsync`` [s].
    """

    def __init__(self, columns, stream_path=None, flush_rows: int = 1000, flush_interval_s: float = 0.1,
                 sync_interval_s: float = 0.5):
        super().__init__(columns, stream_path=stream_path, flush_rows=flush_rows,
                         flush_interval_s=flush_interval_s)
        self._texts: collections.deque = collections.deque()
        self._wake = threading.Event()
        self._closing = False
        self._writer = None
        self.write_error = None
        """Why the writer thread stopped writing, if it did (the rows stay in memory)."""
        if self._file is not None:
            self._sync_interval = float(sync_interval_s)
            self._writer = threading.Thread(target=self._write_loop, name="hil-csv-writer", daemon=True)
            self._writer.start()

    def flush(self) -> None:
        """Format the rows not yet streamed and hand them to the writer thread."""
        if self._file is None:
            return
        pending = self.rows[self._written:]
        if pending:
            self._texts.append("".join([format_row(r) for r in pending]))
            self._written += len(pending)
            self._wake.set()
        self._last_flush = time.monotonic()

    def _drain(self, stream) -> None:
        while self._texts:
            stream.write(self._texts.popleft())
        stream.flush()

    def _write_loop(self) -> None:
        stream = self._file
        last_sync = time.monotonic()
        try:
            while True:
                self._wake.wait(self._sync_interval)
                self._wake.clear()
                self._drain(stream)
                if time.monotonic() - last_sync >= self._sync_interval:
                    os.fsync(stream.fileno())
                    last_sync = time.monotonic()
                if self._closing:
                    return
        except (OSError, ValueError) as exc:  # disk full, file closed: keep the run going
            self.write_error = f"{type(exc).__name__}: {exc}"

    def close(self) -> None:
        """Hand over the last rows, let the writer finish, ``fsync`` and close. Safe twice."""
        if self._file is None:
            return
        self.flush()
        self._closing = True
        self._wake.set()
        if self._writer is not None:
            self._writer.join(timeout=10.0)
            self._writer = None
        try:
            self._drain(self._file)
            os.fsync(self._file.fileno())
        finally:
            self._file.close()
            self._file = None
