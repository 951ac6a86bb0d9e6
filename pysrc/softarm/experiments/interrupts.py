"""SIGINT and SIGTERM during a co-simulated run: stop the loop at once, never cut the saving."""

from __future__ import annotations

import contextlib
import signal
import threading

__all__ = ["DeferringRecorder", "InterruptGuard"]


class InterruptGuard:
    """SIGINT and SIGTERM as the runner wants them, in the main thread.

    While the loop runs (and before), a signal raises ``KeyboardInterrupt``
    at once, so the loop stops and keeps its rows. While the essential files
    are saved (the time series moved into place, the metadata), signals are
    only counted: those steps are short and must not be cut. While the plots
    are drawn, a signal raises again, and the plots are given up. Elsewhere
    than in the main thread the guard does nothing.
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.signals = 0
        self.raising = True
        self._previous = {}

    def __enter__(self):
        if self.enabled:
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc_info):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum, frame):
        self.signals += 1
        if self.raising:
            raise KeyboardInterrupt(signal.Signals(signum).name)

    @contextlib.contextmanager
    def deferred(self):
        """Count signals instead of raising while the block runs."""
        previous, self.raising = self.raising, False
        try:
            yield
        finally:
            self.raising = previous


class DeferringRecorder:
    """The recorder, closed with signals deferred (an interrupt must not cut the last rows)."""

    def __init__(self, recorder, guard: InterruptGuard):
        self._recorder = recorder
        self._guard = guard
        self.columns = recorder.columns
        self.append = recorder.append

    def last_time(self):
        return self._recorder.last_time()

    def close(self) -> None:
        with self._guard.deferred():
            self._recorder.close()

    def to_array(self):
        return self._recorder.to_array()
