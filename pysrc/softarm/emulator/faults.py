"""Fault injection plan of the rig emulator, and its event log.

Each fault starts at a given emulator time (seconds since the emulator started
serving) and lasts until the emulator stops. The emulator writes every event
(start, fault injected, chambers vented and why, port closed) to an
:class:`EventLog`, with ``time.monotonic()`` stamps: on Linux that clock is
system-wide, so a test can compare the emulator's vent time with the host's
fault-detection time even across processes.
"""

from __future__ import annotations

import json
import math
import threading
import time
from dataclasses import asdict, dataclass, fields
from typing import IO, List, Optional

__all__ = ["EmulatorEvent", "EventLog", "FaultPlan", "PORT_NAMES", "read_event_log"]

PORT_NAMES = ("pressure", "tracker")


@dataclass(frozen=True)
class FaultPlan:
    """When each injected fault starts [s of emulator time]; None = never.

    Attributes
    ----------
    drop_tracker_frames_after
        The tracker stops producing new frames (replies repeat the last one,
        as a tracker whose field generator stopped would: the frame number no
        longer advances).
    corrupt_tracker_after
        Every tracker reply has one byte flipped (CRC no longer matches).
    corrupt_pressure_after
        Every pressure-controller reply has one byte flipped.
    stall_after
        Both devices stop answering (their transmit path is dead); commands
        they receive are still applied, so a VENT still vents.
    close_port_after, close_port
        Close the ``close_port`` pseudo-terminal (``"pressure"`` or
        ``"tracker"``): the device vanishes, as when a USB cable is pulled.
    sensor_missing_after
        The tracker reports the sensor missing in every frame.
    stuck_regulator_after
        Chamber 1's regulator holds the pressure it has then, whatever is
        commanded (seen by the host only with ``--pressure-sensors``).
    """

    drop_tracker_frames_after: Optional[float] = None
    corrupt_tracker_after: Optional[float] = None
    corrupt_pressure_after: Optional[float] = None
    stall_after: Optional[float] = None
    close_port_after: Optional[float] = None
    close_port: str = "tracker"
    sensor_missing_after: Optional[float] = None
    stuck_regulator_after: Optional[float] = None

    def problems(self) -> List[str]:
        """Every invalid field, one message each (empty when valid)."""
        found = []
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "close_port":
                if value not in PORT_NAMES:
                    found.append(f"close_port must be one of {PORT_NAMES}, not {value!r}")
            elif value is not None and not (isinstance(value, (int, float))
                                            and math.isfinite(value) and value >= 0):
                found.append(f"{f.name} must be a time >= 0 s, not {value!r}")
        return found

    def active(self) -> dict:
        """The faults that are planned, as ``{name: start time}``."""
        return {f.name: getattr(self, f.name) for f in fields(self)
                if f.name != "close_port" and getattr(self, f.name) is not None}


@dataclass(frozen=True)
class EmulatorEvent:
    """One thing that happened in the emulator.

    Attributes
    ----------
    kind
        ``"serving"``, ``"fault"``, ``"vent"``, ``"port_closed"``, ``"stopped"``,
        ``"descheduled"`` (the emulator process itself did not run for a while).
    t
        Emulator time [s].
    monotonic
        ``time.monotonic()`` when it happened.
    detail
        Fault name, vent cause (``"command"``, ``"watchdog"``...) or port name.
    """

    kind: str
    t: float
    monotonic: float
    detail: str = ""


class EventLog:
    """Thread-safe list of :class:`EmulatorEvent`, optionally mirrored to JSON lines.

    Parameters
    ----------
    stream
        Text file to append one JSON object per event to (flushed at once),
        so another process can follow the emulator.
    """

    def __init__(self, stream: Optional[IO[str]] = None):
        self._events: List[EmulatorEvent] = []
        self._lock = threading.Lock()
        self._stream = stream

    def add(self, kind: str, t: float, detail: str = "",
            monotonic: Optional[float] = None) -> EmulatorEvent:
        """Record an event (at ``monotonic``, default now)."""
        stamp = time.monotonic() if monotonic is None else monotonic
        event = EmulatorEvent(kind, t, stamp, detail)
        with self._lock:
            self._events.append(event)
            if self._stream is not None:
                self._stream.write(json.dumps(asdict(event)) + "\n")
                self._stream.flush()
        return event

    def events(self, kind: Optional[str] = None) -> List[EmulatorEvent]:
        """A copy of the events so far, optionally only those of one kind."""
        with self._lock:
            return [e for e in self._events if kind is None or e.kind == kind]


def read_event_log(path) -> List[EmulatorEvent]:
    """The events an emulator process wrote with ``--events PATH``."""
    events = []
    with open(path, encoding="utf-8") as stream:
        for line in stream:
            if line.strip():
                events.append(EmulatorEvent(**json.loads(line)))
    return events
