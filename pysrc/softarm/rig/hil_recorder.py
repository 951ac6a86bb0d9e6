"""The HIL run's streaming recorder: written as it goes, synced to disk off the loop.

:class:`softarm.simulation.recorder.Recorder` streams rows to a CSV file and
``fsync``-s at every flush. On this kind of machine one ``fsync`` takes 2-6 ms
(measured on ext4), which would eat most of a 2 ms control period. The rig's
recorder therefore splits the two: the loop thread writes the pending rows and
flushes them to the operating system (after that a crash of the process
loses nothing written), and a background thread calls ``fsync`` every
``sync_interval_s`` (which bounds what a power cut can lose). ``fsync``
releases the GIL, so the loop is not held up by it.
"""

from __future__ import annotations

import os
import threading
import time

from softarm.simulation.recorder import Recorder, format_row


class LiveRecorder(Recorder):
    """A :class:`~softarm.simulation.recorder.Recorder` that never ``fsync``-s in the loop.

    Parameters
    ----------
    columns, stream_path, flush_rows, flush_interval_s
        As for :class:`~softarm.simulation.recorder.Recorder` (rows are
        written and flushed every ``flush_rows`` rows or ``flush_interval_s``
        seconds, 0.1 s by default).
    sync_interval_s : float
        Period of the background ``fsync`` [s].
    """

    def __init__(self, columns, stream_path=None, flush_rows: int = 1000, flush_interval_s: float = 0.1,
                 sync_interval_s: float = 0.5):
        super().__init__(columns, stream_path=stream_path, flush_rows=flush_rows,
                         flush_interval_s=flush_interval_s)
        self._sync_stop = threading.Event()
        self._sync_thread = None
        if self._file is not None:
            self._sync_interval = float(sync_interval_s)
            self._sync_thread = threading.Thread(target=self._sync_loop, name="hil-csv-sync", daemon=True)
            self._sync_thread.start()

    def flush(self) -> None:
        """Write the rows not yet streamed and hand them to the OS (no ``fsync``)."""
        if self._file is None:
            return
        pending = self.rows[self._written:]
        if pending:
            self._file.write("".join([format_row(r) for r in pending]))
            self._written += len(pending)
        self._file.flush()
        self._last_flush = time.monotonic()

    def _sync_loop(self) -> None:
        while not self._sync_stop.wait(self._sync_interval):
            stream = self._file
            if stream is None:
                return
            try:
                os.fsync(stream.fileno())
            except (OSError, ValueError):  # closed under our feet at the end of the run
                return

    def close(self) -> None:
        """Stop the sync thread, write, ``fsync`` and close. Safe to call twice."""
        self._sync_stop.set()
        if self._sync_thread is not None:
            self._sync_thread.join(timeout=5.0)
            self._sync_thread = None
        if self._file is not None:
            self.flush()
            os.fsync(self._file.fileno())
        super().close()
