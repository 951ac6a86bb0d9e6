"""Host adapter for the NDI Aurora: pinned serial port, explicit life cycle, latest frame.

Life cycle: ``AuroraTracker(settings)`` only checks the settings (every
problem listed, nothing opened); :meth:`AuroraTracker.connect` opens the one
configured port and runs the handshake (INIT at 9600 baud, a serial break
and RESET if the device does not answer, COMM to the working baud rate, VER,
port handles: PHRQ/PVWR for an optional tool definition file, PINIT, PENA);
:meth:`~AuroraTracker.start` sends TSTART and starts a reader thread;
:meth:`~AuroraTracker.read` returns the latest frame without waiting;
:meth:`~AuroraTracker.stop` and :meth:`~AuroraTracker.close` undo it (both
safe twice).

Why a reader thread: a BX round trip costs the serial transfer plus the
USB adapter's latency (several milliseconds on the rig); polling from the
control loop would put that into every control period. The thread polls at
twice the tracker's frame rate on a fixed grid and keeps the newest frame,
stamped with the host's monotonic clock when it first arrived, so the loop
pays only a lock. ``docs/tracker.md`` gives the measured latencies.

Backends (``settings.backend``): ``"pyserial"`` is the project's NDI subset
(:mod:`softarm.rig.protocols.ndi`) over any pyserial URL; ``"ndicapi"`` goes
through ndicapi, the library scikit-surgerynditracker is built on, and
needs a device path, and runs in a child process
(:mod:`softarm.rig.ndicapi_worker`) because its C parser crashes on some
byte sequences; ``"auto"`` is pyserial, which checks every reply in Python.
"""

from __future__ import annotations

import dataclasses
import enum
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, List, NamedTuple, Optional, Tuple

import numpy as np

from softarm.errors import Problem
from softarm.rig.config import PortsConfig, RatesConfig, TrackerConfig
from softarm.rig.protocols import ndi
from softarm.schema import check_fields, same_as, setting
from .tracker_backends import BackendError, NdicapiBackend, SerialBackend

__all__ = ["AuroraTracker", "CHECK_LINK", "CHECK_SENSOR", "CLOCK_DRIFT", "FrameClock", "FrameStatus",
           "PollStats", "TrackerError", "TrackerFrame", "TrackerSettings"]

CHECK_LINK = ("check that the Aurora System Control Unit is switched on, that the serial/USB cable "
              "is plugged in, and that the configured port is the tracker's")
CHECK_SENSOR = ("check that the sensor is plugged into the System Control Unit, that the field "
                "generator is connected and on, and that the tip is inside the measurement volume")


CLOCK_DRIFT = 2e-4
"""Largest rate difference assumed between the tracker's frame clock and the host's [s/s]."""


class FrameStatus(str, enum.Enum):
    """What the tracker says about the sensor in a frame."""

    OK = "ok"
    MISSING = "missing"
    """Not seen (unplugged, outside the field, or disabled); the pose is NaN."""
    OUT_OF_VOLUME = "out_of_volume"
    """Seen, but (partially) outside the characterised volume: not trustworthy."""


class TrackerFrame(NamedTuple):
    """One tracker frame as the host received it."""

    t_host: float
    """Host monotonic time when this frame first arrived [s]."""
    frame_number: int
    """The tracker's frame counter."""
    quaternion: Tuple[float, float, float, float]
    """Sensor orientation ``(w, x, y, z)``; NaN when missing."""
    position: Tuple[float, float, float]
    """Sensor position [mm]; NaN when missing."""
    error: float
    """RMS error indicator reported by the tracker; NaN when missing."""
    status: FrameStatus
    port_status: int
    """Raw port status bits (0x40 out of volume, 0x80 partially out of volume)."""
    t_frame: float = math.nan
    """When the frame was measured, on the host clock [s]: from the frame number
    (the tracker's own 40 Hz clock, as the NDI API guide recommends) and the
    smallest delay seen so far. Evenly spaced, unlike ``t_host``, which carries
    the polling phase; use it to time the measurement (velocity estimate)."""


class TrackerError(RuntimeError):
    """The tracker failed; the message says what to check.

    ``kind`` is ``"vanished"`` (port gone), ``"timeout"`` (no reply),
    ``"protocol"`` (corrupted or unexpected replies), ``"crashed"`` (the
    ndicapi library died on a reply, in its worker process), ``"device"`` (the
    Aurora refused a command or there is no sensor), ``"sensor_missing"``
    (the sensor stopped reporting during a run) or ``"state"`` (wrong
    life-cycle order). :func:`softarm.rig.safety.fault_for` maps each to a fault.
    """

    def __init__(self, message: str, kind: str = "device"):
        super().__init__(message)
        self.kind = kind


@dataclass(frozen=True)
class TrackerSettings:
    """What :class:`AuroraTracker` needs; :meth:`problems` checks it without any I/O.

    The fields that are configuration keys take their rules from there
    (:mod:`softarm.rig.config`), so the tracker accepts exactly what the
    configuration does.
    """

    port: str = same_as(PortsConfig, "tracker_port")
    """pyserial URL or device path of the tracker (the only port ever opened)."""
    baud: int = same_as(PortsConfig, "tracker_baud")
    """Baud rate set with COMM after the 9600-baud handshake."""
    backend: str = same_as(TrackerConfig, "backend")
    """``"auto"``, ``"pyserial"`` or ``"ndicapi"``."""
    port_handle: int = same_as(TrackerConfig, "port_handle")
    """Port handle to report; 0 takes the first enabled one."""
    rom_path: str = same_as(TrackerConfig, "rom_path")
    """Tool definition (SROM) file to load with PHRQ/PVWR; empty for wired sensors."""
    reply: str = setting("bx", choices=("bx", "tx"))
    """``"bx"`` (binary replies) or ``"tx"`` (text replies)."""
    frame_rate: float = same_as(RatesConfig, "tracker_hz")
    """Tracker frame rate [Hz]."""
    poll_period: float = setting(0.0, unit="s", ge=0.0, le=1.0, hint="0 means half a frame period")
    """Reader poll period [s]; 0 means half a frame period."""
    reply_timeout: float = setting(0.5, unit="s", ge=0.01, le=60.0)
    """Longest wait for one reply [s]."""
    reset_timeout: float = setting(7.0, unit="s", ge=0.1, le=60.0)
    """Longest wait for RESET after a serial break [s]."""
    max_bad_replies: int = setting(3, ge=0, le=100)
    """Corrupted replies in a row tolerated by the reader before it fails."""

    def problems(self) -> List[str]:
        """Every problem with these settings, each prefixed by the field name."""
        found = check_fields(self)
        if self.backend == "ndicapi" and isinstance(self.port, str) and "://" in self.port:
            found.append(Problem("backend", f"ndicapi opens device paths only, not the URL {self.port!r}; "
                                            "use 'pyserial'"))
        if isinstance(self.rom_path, str) and self.rom_path and not Path(self.rom_path).is_file():
            found.append(Problem("rom_path", f"no tool definition file at {self.rom_path!r}"))
        order = [f.name for f in dataclasses.fields(self)]
        return [str(p) for p in sorted(found, key=lambda p: order.index(p.location.split("[")[0]))]

    def resolved_backend(self) -> str:
        """The backend ``"auto"`` stands for on this machine."""
        # Not ndicapi: its C parser crashes on some byte sequences (docs/tracker.md), and
        # although it runs in a child process here, a crash still ends the run.
        return "pyserial" if self.backend == "auto" else self.backend


class FrameClock:
    """Host time of tracker frames from their numbers (``TrackerFrame.t_frame``).

    ``time(n, received) = offset + n / frame_rate`` where ``offset`` is the
    smallest ``received - n / frame_rate`` seen so far: the frame clock plus
    the shortest delay observed. The offset may rise by at most ``drift``
    seconds per second (the two clocks' rate difference), so it follows a
    slowly drifting tracker clock without taking up the jitter of each arrival.
    """

    def __init__(self, frame_rate: float, drift: float = CLOCK_DRIFT):
        self.frame_rate = float(frame_rate)
        self.drift = float(drift)
        self._offset: Optional[float] = None
        self._at = 0.0

    def time(self, frame_number: int, received: float) -> float:
        """Host time [s] at which frame ``frame_number``, received at ``received``, was measured."""
        sample = received - frame_number / self.frame_rate
        if self._offset is None:
            self._offset = sample
        else:
            self._offset = min(self._offset + self.drift * (received - self._at), sample)
        self._at = received
        return self._offset + frame_number / self.frame_rate


class PollStats(NamedTuple):
    """What the reader thread measured (round trips in milliseconds)."""

    polls: int
    frames: int
    """Distinct frame numbers seen."""
    bad_replies: int
    round_trip_p50_ms: float
    round_trip_p99_ms: float
    round_trip_max_ms: float


class AuroraTracker:
    """The NDI Aurora behind one pinned serial port.

    Parameters
    ----------
    settings
        :class:`TrackerSettings`; checked here (``ValueError`` listing every
        problem), nothing is opened before :meth:`connect`.
    clock
        Monotonic clock for the frame stamps (share it with the pacer).
    backend
        A ready backend object (tests); default from ``settings.backend``.
    """

    def __init__(self, settings: TrackerSettings, *, clock: Callable[[], float] = time.monotonic,
                 backend=None):
        problems = settings.problems()
        if problems:
            raise ValueError("tracker settings: " + "; ".join(problems))
        self.settings = settings
        self._clock = clock
        if backend is None:
            backend = NdicapiBackend(settings) if settings.resolved_backend() == "ndicapi" \
                else SerialBackend(settings)
        self._backend = backend
        self.backend_name = type(backend).__name__
        """Which backend talks to the device (``NdicapiBackend``, ``SerialBackend``)."""
        self.firmware = ""
        """``VER 0`` text of the connected device."""
        self.handle: Optional[int] = None
        """The port handle being reported."""
        self._state = "closed"
        self._lock = threading.Lock()
        self._latest: Optional[TrackerFrame] = None
        self._new_frame = threading.Condition(self._lock)
        self._failure: Optional[TrackerError] = None
        self._stop_event = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._round_trips: List[float] = []
        self._frame_clock = FrameClock(settings.frame_rate)
        self._polls = self._frames = self._bad = 0

    @classmethod
    def from_config(cls, config, **kwargs) -> "AuroraTracker":
        """Build from a :class:`softarm.rig.config.RigConfig`."""
        settings = TrackerSettings(
            port=config.ports.tracker_port,
            baud=config.ports.tracker_baud,
            backend=config.tracker.backend,
            port_handle=config.tracker.port_handle,
            rom_path=config.tracker.rom_path,
            frame_rate=config.rates.tracker_hz,
        )
        return cls(settings, **kwargs)

    @property
    def state(self) -> str:
        """``"closed"``, ``"connected"`` or ``"tracking"``."""
        return self._state

    # -- life cycle ---------------------------------------------------
    def connect(self) -> None:
        """Open the port and run the handshake.

        Raises
        ------
        TrackerError
            With what to check; the port is closed again.
        """
        if self._state != "closed":
            raise TrackerError(f"connect() called while {self._state}", "state")
        port = self.settings.port
        try:
            self._backend.open()
            self.firmware, handles = self._backend.handshake()
        except BackendError as exc:
            self._backend.close(polite=False)
            raise self._error(exc, f"connecting to the tracker on {port!r}") from exc
        except Exception:
            self._backend.close(polite=False)
            raise
        wanted = self.settings.port_handle
        if not handles:
            self._backend.close()
            raise TrackerError(f"the tracker on {port!r} has no enabled sensor; {CHECK_SENSOR}", "device")
        if wanted and wanted not in handles:
            self._backend.close()
            raise TrackerError(f"port handle 0x{wanted:02X} is not enabled on {port!r} (enabled: "
                               + ", ".join(f"0x{h:02X}" for h in handles) + f"); {CHECK_SENSOR}", "device")
        self.handle = wanted or handles[0]
        if hasattr(self._backend, "select"):
            self._backend.select(self.handle)
        self._state = "connected"

    def start(self) -> TrackerFrame:
        """TSTART, start the reader, wait for the first frame and return it."""
        if self._state != "connected":
            raise TrackerError(f"start() called while {self._state}; call connect() first", "state")
        try:
            self._backend.start()
        except BackendError as exc:
            self.close()
            raise self._error(exc, "starting tracking (TSTART)") from exc
        self._state = "tracking"
        self._failure = None
        self._latest = None
        self._frame_clock = FrameClock(self.settings.frame_rate)
        self._stop_event.clear()
        self._thread = threading.Thread(target=self._read_loop, name="aurora-reader", daemon=True)
        self._thread.start()
        deadline = self._clock() + self.settings.reply_timeout + 4.0 / self.settings.frame_rate
        with self._new_frame:
            while self._latest is None and self._failure is None:
                remaining = deadline - self._clock()
                if remaining <= 0:
                    break
                self._new_frame.wait(remaining)
        if self._latest is None:
            failure = self._failure
            self.close()
            raise failure or TrackerError(f"no tracker frame arrived after TSTART; {CHECK_LINK}", "timeout")
        return self._latest

    def read(self) -> TrackerFrame:
        """The newest frame (never blocks for I/O).

        Raises
        ------
        TrackerError
            If not tracking, or the reader thread failed (its error).
        """
        with self._lock:
            if self._failure is not None:
                raise self._failure
            if self._state != "tracking" or self._latest is None:
                raise TrackerError(f"read() called while {self._state}; call start() first", "state")
            return self._latest

    def wait_for_frame(self, newer_than: int, timeout: float) -> Optional[TrackerFrame]:
        """Block until a frame numbered above ``newer_than`` arrives (``None`` on timeout)."""
        deadline = self._clock() + timeout
        with self._new_frame:
            while True:
                if self._failure is not None:
                    raise self._failure
                if self._latest is not None and self._latest.frame_number > newer_than:
                    return self._latest
                remaining = deadline - self._clock()
                if remaining <= 0:
                    return None
                self._new_frame.wait(remaining)

    def stop(self) -> None:
        """Stop the reader and send TSTOP. Safe when not tracking."""
        if self._state != "tracking":
            return
        self._stop_reader()
        self._state = "connected"
        if self._failure is None:
            try:
                # A reply the reader left on the line (sent twice, or after its last
                # poll) must not be read as the answer to TSTOP.
                self._backend.discard_input()
                self._backend.stop()
            except BackendError as exc:
                raise self._error(exc, "stopping tracking (TSTOP)") from exc

    def close(self) -> None:
        """Stop (errors ignored) and close the port. Safe twice."""
        failed = self._failure is not None
        try:
            self.stop()
        except TrackerError:
            failed = True
        self._stop_reader()
        # After a failure the device may not answer: do not wait for it again.
        self._backend.close(polite=not failed)
        self._state = "closed"

    def poll_stats(self) -> PollStats:
        """Round-trip statistics of the reader's polls so far."""
        with self._lock:
            trips = np.asarray(self._round_trips) * 1e3
            polls, frames, bad = self._polls, self._frames, self._bad

        def pct(q: float) -> float:
            return float(np.percentile(trips, q)) if len(trips) else math.nan

        return PollStats(polls, frames, bad, pct(50), pct(99), pct(100))

    # -- reader -------------------------------------------------------
    def _stop_reader(self) -> None:
        self._stop_event.set()
        thread, self._thread = self._thread, None
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=self.settings.reply_timeout + 6.0)

    def _read_loop(self) -> None:
        period = self.settings.poll_period or 0.5 / self.settings.frame_rate
        t0 = self._clock()
        tick = 0
        bad_in_a_row = 0
        while not self._stop_event.is_set():
            sent = self._clock()
            try:
                transforms = self._backend.poll()
            except BackendError as exc:
                if exc.kind == "protocol" and bad_in_a_row < self.settings.max_bad_replies:
                    bad_in_a_row += 1
                    with self._lock:
                        self._bad += 1
                    try:
                        self._backend.discard_input()
                    except BackendError as exc2:
                        self._fail(exc2)
                        return
                    continue
                self._fail(exc)
                return
            except Exception as exc:  # noqa: BLE001 -- anything else ends the reader too
                self._fail(BackendError("protocol", f"{type(exc).__name__}: {exc}"))
                return
            bad_in_a_row = 0
            received = self._clock()
            self._store(transforms, received, received - sent)
            tick = max(tick + 1, math.floor((self._clock() - t0) / period) + 1)
            self._stop_event.wait(max(0.0, t0 + tick * period - self._clock()))

    def _store(self, transforms, received: float, round_trip: float) -> None:
        entry = next((t for t in transforms if t.handle == self.handle), None)
        with self._new_frame:
            self._polls += 1
            self._round_trips.append(round_trip)
            if entry is None:
                self._failure = TrackerError(
                    f"the tracker stopped reporting port handle 0x{self.handle:02X}; {CHECK_SENSOR}", "sensor_missing")
                self._new_frame.notify_all()
                return
            latest = self._latest
            status = _frame_status(entry)
            if latest is not None and latest.frame_number == entry.frame and latest.status == status:
                return  # the same frame again: keep its first arrival time
            self._frames += 1
            self._latest = TrackerFrame(received, entry.frame, tuple(map(float, entry.quaternion)),
                                        tuple(map(float, entry.position)), float(entry.error), status,
                                        entry.port_status, self._frame_clock.time(entry.frame, received))
            self._new_frame.notify_all()

    def _fail(self, exc: BackendError) -> None:
        error = self._error(exc, "reading frames")
        with self._new_frame:
            self._failure = error
            self._new_frame.notify_all()

    def _error(self, exc: BackendError, doing: str) -> TrackerError:
        port = self.settings.port
        advice = {
            "vanished": f"the tracker port {port!r} vanished or cannot be used; {CHECK_LINK}",
            "timeout": f"no reply from the tracker on {port!r} (timed out); {CHECK_LINK}",
            "protocol": f"garbled replies from the tracker on {port!r}; check the cable, the baud rate "
                        f"({self.settings.baud}) and that no other program uses the port",
            "device": f"the tracker refused a command; {CHECK_SENSOR}",
            "crashed": f"garbled replies from the tracker on {port!r}; check the cable, the baud rate "
                       f"({self.settings.baud}) and that no other program uses the port",
        }[exc.kind]
        return TrackerError(f"{doing}: {exc}. {advice}", exc.kind)


def _frame_status(entry: ndi.ToolTransform) -> FrameStatus:
    if entry.status != ndi.HANDLE_VALID:
        return FrameStatus.MISSING
    if entry.port_status & (ndi.PORT_OUT_OF_VOLUME | ndi.PORT_PARTIALLY_OUT_OF_VOLUME):
        return FrameStatus.OUT_OF_VOLUME
    return FrameStatus.OK
