"""Rig faults and the one vent-first policy every rig component follows.

Whatever goes wrong on the rig, the chambers are vented *before* anything
else happens (logging, closing ports, unwinding the stack). Each fault type
names what happened and what to check, carries the time it was detected, and
records whether venting succeeded, so the message the operator finally reads
says plainly whether the arm is safe.

The policy is one function, :func:`vent_first`: it tries the vent actions it
is given in order (the pressure link's acknowledged VENT, then fallbacks)
until one succeeds, never lets a failing vent action hide the fault, and then
raises the fault. Signals (SIGINT,
SIGTERM) are turned into an :class:`Interrupted` fault by
:class:`SignalGuard`, which only sets a flag in the handler; the rig plant
checks it every tick, so a signal never interrupts a half-written serial frame.
"""

from __future__ import annotations

import signal
import time
from typing import Callable, List, NoReturn, Optional, Sequence

from softarm.errors import EXIT_INTERRUPTED, EXIT_OK, EXIT_RIG_FAULT, EXIT_USAGE, FaultKind
from softarm.plants.base import PlantError

__all__ = [
    "EXIT_OK", "EXIT_USAGE", "EXIT_RIG_FAULT", "EXIT_INTERRUPTED",
    "RigFault", "StaleFrame", "MissingFrame", "OutOfVolume", "AngleLimit",
    "NonFinite", "SerialError", "PortVanished", "HeartbeatAck", "Interrupted", "RestPose", "PressureMismatch",
    "FAULT_BY_KIND", "FAULT_TYPES", "fault_for", "VentUnconfirmed", "NothingToVent", "vent_first", "SignalGuard",
]



class RigFault(PlantError):
    """A fault of the rig; the chambers are vented before it is raised.

    Parameters
    ----------
    detail
        What exactly was observed (values, limits, port names).
    t
        Run time [s] at which the fault was detected.

    Attributes
    ----------
    kind : str
        Stable machine-readable name (``"stale_frame"``...), used in logs.
    check : str
        What the operator should check.
    exit_code : int
        Process exit code for this fault.
    detected_monotonic : float
        ``time.monotonic()`` at detection (comparable across processes).
    vent_status : str
        ``"vented"`` (a vent was acknowledged), ``"not_needed"`` (the run never
        armed the pressure controller), ``"unconfirmed"`` (VENT was sent but
        could not be acknowledged: the device's own watchdog is the back-up),
        ``"failed"`` or ``"not_attempted"`` (before :func:`vent_first` ran).
    vent_errors : list of str
        Why vent actions failed or are unconfirmed, if any.
    """

    kind = "rig_fault"
    summary = "rig fault"
    check = "the rig"
    exit_code = EXIT_RIG_FAULT

    def __init__(self, detail: str, t: float):
        self.detail = detail
        self.detected_monotonic = time.monotonic()
        self.vent_status = "not_attempted"
        self.vent_monotonic: Optional[float] = None
        self.vent_errors: List[str] = []
        super().__init__(f"{self.summary}: {detail}", t)

    @property
    def vented(self) -> bool:
        """True when venting was acknowledged (or nothing was ever pressurised)."""
        return self.vent_status in ("vented", "not_needed")

    def report(self) -> str:
        """One operator-facing message: the fault, whether vented, what to check."""
        notes = "; ".join(self.vent_errors)
        if self.vent_status == "vented":
            safety = "all chambers were vented"
        elif self.vent_status == "unconfirmed":
            safety = f"venting not confirmed ({notes})"
        elif self.vent_status == "not_needed":
            safety = f"no chamber was pressurised ({notes})"
        elif self.vent_status == "not_attempted":
            safety = "venting was not attempted"
        else:
            safety = f"VENTING FAILED ({notes}): vent the chambers by hand"
        return (f"{self.kind} at t = {self.t:.3f} s: {self.summary}: {self.detail}; "
                f"{safety}. Check {self.check}.")

    def as_dict(self) -> dict:
        """JSON-ready description for the run's metadata."""
        return {
            "kind": self.kind, "t": self.t, "detail": self.detail,
            "message": self.report(), "vented": self.vented, "vent_status": self.vent_status,
            "vent_errors": list(self.vent_errors), "exit_code": self.exit_code,
            "detected_monotonic": self.detected_monotonic,
            "vent_monotonic": self.vent_monotonic,
        }


class StaleFrame(RigFault):
    """The tracker's latest frame is older than the configured limit."""

    kind = FaultKind.STALE_FRAME
    summary = "tracker frame stale"
    check = ("the tracker cable and port, that the field generator is on and "
             "tracking (TSTART), and the stale-frame limit in the config")


class MissingFrame(RigFault):
    """The tracker reports the sensor missing (not plugged in or not seen)."""

    kind = FaultKind.MISSING_FRAME
    summary = "tracker sensor missing"
    check = "that the sensor is plugged in and its tool port enabled, and the sensor cable"


class OutOfVolume(RigFault):
    """The tracker reports the sensor (partially) out of the measurement volume."""

    kind = FaultKind.OUT_OF_VOLUME
    summary = "tracker sensor out of volume"
    check = "the position of the field generator relative to the arm"


class AngleLimit(RigFault):
    """The measured bending angle left the configured limits."""

    kind = FaultKind.ANGLE_LIMIT
    summary = "bending angle outside limits"
    check = ("the controller gains and reference, the calibration (moment gain, "
             "plane angle) and the angle limits in the config")


class NonFinite(RigFault):
    """A NaN or infinity appeared in a measurement, estimate or command."""

    kind = FaultKind.NON_FINITE
    summary = "non-finite value"
    check = "the controller and its gains, and the tracker data"


class SerialError(RigFault):
    """A protocol error on a serial link: bad CRC, NAK, garbled reply."""

    kind = FaultKind.SERIAL_ERROR
    summary = "serial protocol error"
    check = "the cable, the port name, the baud rate and the firmware version"


class PortVanished(RigFault):
    """A serial port disappeared (unplugged, device reset, port closed)."""

    kind = FaultKind.PORT_VANISHED
    summary = "serial port vanished"
    check = "the USB cable and that the device is powered; the port name may have changed"


class HeartbeatAck(RigFault):
    """The pressure controller did not acknowledge a command or heartbeat in time."""

    kind = FaultKind.HEARTBEAT_ACK
    summary = "pressure controller did not acknowledge in time"
    check = ("that the micro-controller is running the right firmware, the cable, "
             "and the acknowledgement timeout in the config")


class Interrupted(RigFault):
    """The run was stopped by SIGINT (Ctrl-C) or SIGTERM."""

    kind = FaultKind.INTERRUPTED
    summary = "interrupted"
    check = "nothing: the run was stopped on request"
    exit_code = EXIT_INTERRUPTED


class RestPose(RigFault):
    """The arm did not hold still while the rest pose was captured at start-up."""

    kind = FaultKind.REST_POSE
    summary = "rest pose not captured"
    check = ("that the arm hangs still and unpressurised at start-up, the tracker "
             "noise, and calibration.rest_pose_max_spread in the config")


class PressureMismatch(RigFault):
    """A chamber's measured pressure stayed away from the commanded one (devices with sensors)."""

    kind = FaultKind.PRESSURE_MISMATCH
    summary = "measured pressure differs from the commanded one"
    check = ("that chamber's regulator (stuck?), its tubing and the chamber (leak?), the pressure "
             "sensor, and limits.pressure_band / limits.pressure_band_time in the config")


FAULT_TYPES = (StaleFrame, MissingFrame, OutOfVolume, AngleLimit, NonFinite,
               SerialError, PortVanished, HeartbeatAck, Interrupted, RestPose, PressureMismatch)
"""Every concrete fault type, for documentation and tests."""

FAULT_BY_KIND = {cls.kind: cls for cls in FAULT_TYPES}
"""The fault type of each :class:`softarm.errors.FaultKind`."""

_ADAPTER_FAULTS = {
    ("pressure", "open"): FaultKind.PORT_VANISHED, ("pressure", "vanished"): FaultKind.PORT_VANISHED,
    ("pressure", "timeout"): FaultKind.HEARTBEAT_ACK, ("pressure", "device_vented"): FaultKind.HEARTBEAT_ACK,
    ("pressure", "setpoint"): FaultKind.NON_FINITE,
    ("tracker", "vanished"): FaultKind.PORT_VANISHED, ("tracker", "timeout"): FaultKind.STALE_FRAME,
    ("tracker", "sensor_missing"): FaultKind.MISSING_FRAME,
}
"""The one mapping of an adapter's error kind to a fault kind; every other kind is a serial error."""


def fault_for(device: str, exc: BaseException, t: float) -> "RigFault":
    """The rig fault for a failure of the ``"pressure"`` link or the ``"tracker"``.

    The error's ``kind`` (``PressureLinkError``/``TrackerError``) picks the
    fault through one table; an ``OSError`` means the port vanished.
    """
    kind = "vanished" if isinstance(exc, OSError) else getattr(exc, "kind", "protocol")
    fault_kind = _ADAPTER_FAULTS.get((device, kind), FaultKind.SERIAL_ERROR)
    name = "pressure controller" if device == "pressure" else device
    return FAULT_BY_KIND[fault_kind](f"{name}: {exc}", t)


class VentUnconfirmed(Exception):
    """Raised by a vent action that sent VENT but could not get it acknowledged."""


class NothingToVent(Exception):
    """Raised by a vent action when this run never pressurised the chambers."""


def vent_first(fault: RigFault, vent_actions: Sequence[Callable[[], None]]) -> NoReturn:
    """Vent the chambers by every means given, then raise ``fault``.

    The actions are tried in order until one succeeds (returns): the first
    is normally the pressure link's acknowledged VENT; later ones are
    fallbacks (writing VENT without waiting, closing the port so that the
    firmware watchdog vents). An action raising :class:`VentUnconfirmed`
    sent VENT without an acknowledgement; one raising :class:`NothingToVent`
    found nothing pressurised (the search stops); any other exception is a
    failure.
    Either is recorded on the fault, never raised instead of it.

    Parameters
    ----------
    fault
        The fault to raise; its ``vented``, ``vent_monotonic`` and
        ``vent_errors`` are filled in.
    vent_actions
        Callables that each try to make the chambers safe.

    Raises
    ------
    RigFault
        Always ``fault``.
    """
    fault.vent_status = "failed"
    for action in vent_actions:
        try:
            action()
        except VentUnconfirmed as exc:
            fault.vent_status = "unconfirmed"
            fault.vent_errors.append(str(exc))
        except NothingToVent as exc:
            fault.vent_status = "not_needed"
            fault.vent_errors.append(str(exc))
            break
        except Exception as exc:  # noqa: BLE001 -- a vent failure must not mask the fault
            fault.vent_errors.append(f"{getattr(action, '__name__', 'vent')}: {exc}")
        else:
            fault.vent_status = "vented"
            break
    if not vent_actions:
        fault.vent_errors.append("no vent action available")
    fault.vent_monotonic = time.monotonic()
    raise fault


class SignalGuard:
    """Turns SIGINT/SIGTERM into a flag the rig checks every tick.

    The handler only records the signal; :meth:`raise_if_signalled` raises
    :class:`Interrupted` at a safe point (between serial transactions). A
    second signal while the first is still pending raises ``KeyboardInterrupt``
    at once, so a hung run can always be stopped. Use as a context manager; the
    previous handlers are restored on exit. Only the main thread can install
    handlers; elsewhere the guard is inert (the flag can still be set with
    :meth:`request_stop`).
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.signal_name: Optional[str] = None
        self._previous: dict = {}

    def __enter__(self) -> "SignalGuard":
        import threading

        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc_info) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _handle(self, signum, frame) -> None:
        if self.signal_name is not None:
            raise KeyboardInterrupt(f"second {signal.Signals(signum).name}")
        self.signal_name = signal.Signals(signum).name

    def request_stop(self, reason: str = "stop requested") -> None:
        """Set the flag as a signal would (for other threads and tests)."""
        self.signal_name = reason

    @property
    def signalled(self) -> bool:
        """True once a signal (or :meth:`request_stop`) arrived."""
        return self.signal_name is not None

    def raise_if_signalled(self, t: float, vent_actions: Sequence[Callable[[], None]]) -> None:
        """Vent and raise :class:`Interrupted` if a signal arrived; else return."""
        if self.signal_name is not None:
            vent_first(Interrupted(f"{self.signal_name} received", t), vent_actions)
