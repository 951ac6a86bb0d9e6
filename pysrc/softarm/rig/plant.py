"""The rig behind the Plant protocol: the loop in ``softarm.simulation`` drives it.

:class:`RigPlant` joins the pressure side (:class:`~softarm.rig.pressure_link.PressureLink`
and :class:`~softarm.rig.actuation.Actuation`) and the tracker side
(:class:`~softarm.rig.tracker.AuroraTracker`, the angle from
:mod:`~softarm.rig.orientation`, a velocity estimator from
:mod:`~softarm.rig.velocity`) under one real-time clock
(:class:`~softarm.rig.pacing.Pacer`).

Per control period (``step_size = 1 / rates.control_hz``):

- ``apply(u)``: moment -> three pressures (allocation, clamp to
  ``[0, p_max]``, slew-rate limit) -> SET_PRESSURES (which also feeds the
  device's watchdog);
- ``advance()``: wait for the next tick, read the latest tracker frame,
  update (new frame) or predict (no new frame) the angle/velocity estimate,
  and check every fault.

The controller sees the estimator's angle and velocity at the tick time; the
raw tracker angle is recorded as the extra column ``q_measured``.

Faults (:mod:`~softarm.rig.safety`): the latest frame older than
``(limits.max_stale_frames + 1)`` tracker periods (stale), more than
``limits.max_stale_frames`` frames in a row reported missing or out of
volume, a measured angle outside ``[limits.angle_min, limits.angle_max]``,
a non-finite value anywhere, a serial error, a vanished port, a missing
acknowledgement, SIGINT/SIGTERM. Whichever it is, the chambers are vented
first (:func:`~softarm.rig.safety.vent_first`), then
:class:`~softarm.rig.safety.RigFault` (a
:class:`~softarm.plants.base.PlantError`) is raised.
"""

from __future__ import annotations

import math
import time
from typing import Callable, List, Optional, Tuple

from softarm.plants.base import PlantSample
from softarm.rig import safety
from softarm.rig.realtime import raise_loop_priority
from softarm.rig.safety import NothingToVent, RigFault, SignalGuard, VentUnconfirmed, vent_first

__all__ = ["RigPlant", "classify_link_error", "classify_tracker_error"]

NAN = math.nan
REST_POSE_SIGMAS = 6.0
"""Standard deviations of tracker noise allowed on top of the rest-pose limits: a still arm
exceeds them once in about 10^7 captures (chi distribution with 3 degrees of freedom)."""


def classify_link_error(exc: BaseException, t: float) -> RigFault:
    """The rig fault for a pressure-link failure (see :func:`softarm.rig.safety.fault_for`)."""
    return safety.fault_for("pressure", exc, t)


def classify_tracker_error(exc: BaseException, t: float) -> RigFault:
    """The rig fault for a tracker failure (see :func:`softarm.rig.safety.fault_for`)."""
    return safety.fault_for("tracker", exc, t)


class RigPlant:
    """The real rig (or its emulator) as a :class:`~softarm.plants.base.Plant`.

    Parameters
    ----------
    config : softarm.rig.config.RigConfig
        A validated configuration; nothing is opened here.
    guard : SignalGuard, optional
        Checked every tick; a pending SIGINT/SIGTERM vents and raises
        :class:`~softarm.rig.safety.Interrupted`.
    link, tracker, pacer : optional
        Replace the adapters built from ``config`` (tests).
    clock : callable
        Monotonic clock [s], shared with the pacer and the tracker's frame stamps.

    Attributes
    ----------
    step_size : float
        The control period [s].
    rest_pose : tuple or None
        Sensor orientation captured at start-up.
    fault : RigFault or None
        The fault that stopped the plant, if any.
    """

    extra_columns: Tuple[str, ...] = ("q_measured", "frame_number", "frame_age",
                                      "p1", "p2", "p3", "lateness", "m1", "m2", "m3")
    """Raw tracker angle [rad], its frame number, its age at the tick [s], the
    three commanded pressures [bar] and how late the tick woke [s]."""

    def __init__(self, config, *, guard: Optional[SignalGuard] = None, link=None, tracker=None,
                 pacer=None, clock: Callable[[], float] = time.monotonic):
        from softarm.rig.actuation import Actuation
        from softarm.rig.pacing import Pacer
        from softarm.rig.pressure_link import PressureLink
        from softarm.rig.tracker import AuroraTracker
        from softarm.rig.velocity import make_estimator

        self.config = config
        self.step_size = config.control_period
        self.guard = guard if guard is not None else SignalGuard()
        self.link = link if link is not None else PressureLink.from_config(config)
        self.tracker = tracker if tracker is not None else AuroraTracker.from_config(config)
        self.pacer = pacer if pacer is not None else Pacer(self.step_size, clock=clock)
        self.actuation = Actuation.from_config(config)
        filt = config.filter
        self.estimator = make_estimator(filt.kind, alpha=filt.alpha, beta=filt.beta,
                                        accel_noise=filt.accel_noise,
                                        measurement_noise=filt.measurement_noise)
        self.phi = math.radians(config.calibration.plane_angle_deg)
        self._clock = clock
        lim = config.limits
        self._frame_period = 1.0 / config.rates.tracker_hz
        self._stale_limit = (lim.max_stale_frames + 1) * self._frame_period
        self._angle_limits = (lim.angle_min, lim.angle_max)
        self.rest_pose = None
        self._last_woke = 0.0
        self._worst_gap = 0.0
        self._measured = (NAN, NAN, NAN)
        self._mismatch_since: Optional[float] = None
        self.rest_pose_stats: dict = {}
        """Spread, drift and noise of the rest-pose capture [rad] (for the metadata)."""
        self.fault: Optional[RigFault] = None
        self._started = False
        self._stopped = False
        self._t_start = 0.0
        self._t = 0.0
        self._mono_start = 0.0
        self._pressures = (0.0, 0.0, 0.0)
        self._last_frame_number = None
        self._frame_seen_at = 0.0
        self._bad_frames = 0
        self._armed = False
        self._link_error_kind: Optional[str] = None
        self._extras = (NAN,) * len(self.extra_columns)

    # -- Plant protocol -----------------------------------------------
    def start(self, start_time: float = 0.0) -> PlantSample:
        """Connect both devices, capture the rest pose, arm, and return the first sample.

        Raises
        ------
        RigFault
            On any failure, after venting.
        """
        if self._started:
            raise RuntimeError("RigPlant.start() called twice; make a new plant for a new run")
        self._started = True
        self._t_start = self._t = float(start_time)
        try:
            self.link.connect()
            self.tracker.connect()
            self.tracker.start()
            self.rest_pose = self._capture_rest_pose()
            self.guard.raise_if_signalled(self._t, self._vent_actions())
            self.link.start()
            self._armed = True
            # Every helper thread exists now: put the loop above them (SCHED_FIFO only).
            raise_loop_priority()
            self.actuation.reset()
            self._mono_start = self.pacer.start()
            self._last_woke = self._mono_start
            self._worst_gap = 0.0
            frame = self._latest_frame()
            if not _is_ok(frame):
                self._fault(safety.MissingFrame(f"the first frame reports {_status(frame)}", self._t))
            q = self._checked_angle(frame, self._t)
            self.estimator.reset(self._frame_time(frame), q)
            self._last_frame_number = frame.frame_number
            self._frame_seen_at = self._mono_start
            sample = self._sample(self._t_start, self._mono_start, frame, q, 0.0)
        except RigFault:
            raise
        except BaseException as exc:
            self._fail(exc)
        return sample

    def apply(self, u: float) -> None:
        """Command the moment ``u`` [N m] as chamber pressures until the next tick."""
        if not (-math.inf < u < math.inf):
            self._fault(safety.NonFinite(f"controller moment u = {u!r}", self._t))
        try:
            self._pressures = self.link.set_pressures(self.actuation.pressures(u))
        except RigFault:
            raise
        except BaseException as exc:
            self._fail(exc)
        self._check_measured()

    def _check_measured(self) -> None:
        """Devices with sensors: each ACK's measured pressures against the setpoints it holds."""
        ack = getattr(self.link, "last_ack", None)
        measured = getattr(ack, "measured", None)
        if measured is None:
            return
        self._measured = measured
        lim = self.config.limits
        worst = max(range(3), key=lambda ch: abs(measured[ch] - ack.pressures[ch]))
        off = abs(measured[worst] - ack.pressures[worst])
        now = self._clock()
        if off <= lim.pressure_band:
            self._mismatch_since = None
            return
        if self._mismatch_since is None:
            self._mismatch_since = now
        elif now - self._mismatch_since > lim.pressure_band_time:
            self._fault(safety.PressureMismatch(
                f"chamber {worst + 1} measured {measured[worst]:.3f} bar while {ack.pressures[worst]:.3f} bar "
                f"was commanded, off by more than limits.pressure_band = {lim.pressure_band:g} bar for "
                f"{(now - self._mismatch_since) * 1e3:.0f} ms (limits.pressure_band_time = "
                f"{lim.pressure_band_time:g} s)", self._t))

    def advance(self) -> PlantSample:
        """Wait for the next tick, read the tracker, estimate, check; return the sample."""
        try:
            self.guard.raise_if_signalled(self._t, self._vent_actions())
            tick = self.pacer.wait()
            # The host loop's own interval since the previous tick: a frozen process shows
            # here, and tells a late host from late frames in the stale-frame message.
            self._worst_gap = max(self._worst_gap, tick.woke - self._last_woke)
            self._last_woke = tick.woke
            t = self._t_start + tick.index * self.step_size
            self._t = t
            self.guard.raise_if_signalled(t, self._vent_actions())
            frame = self._latest_frame()
            q_measured = self._check_frame(frame, tick.woke, t)
            return self._sample(t, tick.woke, frame, q_measured, tick.woke - tick.deadline)
        except RigFault:
            raise
        except BaseException as exc:
            self._fail(exc)

    def extra_values(self) -> Tuple[float, ...]:
        """Values of :attr:`extra_columns` at the latest sample."""
        return self._extras

    def stop(self) -> None:
        """Vent, stop tracking and close both ports. Safe to call twice."""
        if self._stopped:
            return
        self._stopped = True
        errors = []
        for action in (self._vent_acknowledged, self.link.close, self.tracker.stop, self.tracker.close):
            try:
                action()
            except NothingToVent:
                pass
            except Exception as exc:  # noqa: BLE001 -- every step of the shutdown must run
                errors.append(f"{getattr(action, '__name__', 'stop')}: {exc}")
        if errors and self.fault is None:
            raise RuntimeError("rig stop: " + "; ".join(errors))

    # -- helpers ------------------------------------------------------
    def pacing_stats(self):
        """The pacer's :class:`~softarm.rig.pacing.PacingStats` so far."""
        return self.pacer.stats()

    def _latest_frame(self):
        return self.tracker.read()

    def _frame_time(self, frame) -> float:
        """Run time [s] at which the frame arrived on the host."""
        return self._t_start + (frame.t_host - self._mono_start)

    def _angle(self, frame) -> float:
        from softarm.rig.orientation import bending_angle

        return bending_angle(frame.quaternion, self.rest_pose, self.phi)

    def _capture_rest_pose(self):
        from softarm.rig.orientation import rest_pose_stats

        cal = self.config.calibration
        needed = cal.rest_pose_samples
        frames: List = []
        seen = set()
        deadline = self._clock() + 2.0 + 2.0 * needed * self._frame_period
        while len(frames) < needed:
            self.guard.raise_if_signalled(self._t, self._vent_actions())
            if self._clock() > deadline:
                self._fault(safety.StaleFrame(
                    f"only {len(frames)} of {needed} tracker frames arrived while capturing the rest pose",
                    self._t))
            frame = self.tracker.read()
            if frame.frame_number in seen or not _is_ok(frame):
                time.sleep(0.25 * self._frame_period)
                continue
            seen.add(frame.frame_number)
            frames.append(frame.quaternion)
        stats = rest_pose_stats(frames)
        self.rest_pose_stats = {"spread": stats.spread, "drift": stats.drift, "noise": stats.noise,
                                "drift_noise": stats.drift_noise, "samples": needed}
        noise = 0.0 if math.isnan(stats.noise) else stats.noise
        drift_noise = 0.0 if math.isnan(stats.drift_noise) else stats.drift_noise
        spread_limit = cal.rest_pose_max_spread + REST_POSE_SIGMAS * noise
        drift_limit = cal.rest_pose_max_drift + REST_POSE_SIGMAS * drift_noise
        if stats.drift > drift_limit:
            self._fault(safety.RestPose(
                f"the mean orientation moved by {stats.drift:.4f} rad between the first and the second "
                f"half of the {needed} frames, more than calibration.rest_pose_max_drift = "
                f"{cal.rest_pose_max_drift:g} rad + {REST_POSE_SIGMAS:g} x {drift_noise:.4f} rad "
                f"(the tracker noise, {noise:.4f} rad per frame, gives that much): the arm was moving", self._t))
        if stats.spread > spread_limit:
            self._fault(safety.RestPose(
                f"a frame deviated by {stats.spread:.4f} rad from the mean of the {needed} frames, more than "
                f"calibration.rest_pose_max_spread = {cal.rest_pose_max_spread:g} rad + "
                f"{REST_POSE_SIGMAS:g} x the tracker noise ({noise:.4f} rad)", self._t))
        return tuple(float(v) for v in stats.mean)

    def _check_frame(self, frame, now: float, t: float) -> float:
        """The measured angle of a frame, after every tracker check; NaN if unusable."""
        if frame.frame_number == self._last_frame_number:
            # Age from when this host first saw the frame: it does not rely on
            # the tracker adapter's own stamps, which a hung reader would freeze.
            age = now - self._frame_seen_at
            if age > self._stale_limit:
                self._fault(safety.StaleFrame(
                    f"no new frame for {age * 1e3:.1f} ms (last frame {frame.frame_number}), limit "
                    f"{self._stale_limit * 1e3:.1f} ms = (limits.max_stale_frames + 1) tracker periods; "
                    + self._who_was_late(), t))
            return NAN
        self._last_frame_number = frame.frame_number
        self._frame_seen_at = now
        self._worst_gap = 0.0
        if not _is_ok(frame):
            self._bad_frames += 1
            if self._bad_frames > self.config.limits.max_stale_frames:
                fault_type = safety.OutOfVolume if _status(frame) == "out_of_volume" else safety.MissingFrame
                self._fault(fault_type(
                    f"{self._bad_frames} frames in a row reported {_status(frame)} "
                    f"(limits.max_stale_frames = {self.config.limits.max_stale_frames})", t))
            return NAN
        self._bad_frames = 0
        q = self._checked_angle(frame, t)
        self.estimator.update(self._frame_time(frame), q)
        return q

    def _who_was_late(self) -> str:
        """Which side was late while no new frame came: this host's loop, or the frames."""
        gap, period = self._worst_gap, self.step_size
        if gap > max(4.0 * period, 0.5 * self._stale_limit):
            return (f"the host loop was late: one of its periods took {gap * 1e3:.1f} ms (nominal "
                    f"{period * 1e3:.1f} ms), so this process was not running and the frames may well have "
                    "been on time: run with --realtime, or on a less loaded machine")
        return (f"the frames were late: the host loop kept its period (longest {gap * 1e3:.1f} ms, "
                f"nominal {period * 1e3:.1f} ms)")

    def _checked_angle(self, frame, t: float) -> float:
        """The frame's bending angle, after the finiteness and angle-limit checks."""
        q = self._angle(frame)
        if not math.isfinite(q):
            self._fault(safety.NonFinite(f"tracker angle {q!r} from frame {frame.frame_number}", t))
        low, high = self._angle_limits
        if not low <= q <= high:
            self._fault(safety.AngleLimit(
                f"measured angle {q:.4f} rad outside [limits.angle_min, limits.angle_max] = "
                f"[{low:g}, {high:g}] rad", t))
        return q

    def _sample(self, t: float, now: float, frame, q_measured: float, lateness: float) -> PlantSample:
        estimate = self.estimator.predict(t)
        q, qd = estimate.q, estimate.qd
        if not (math.isfinite(q) and math.isfinite(qd)):
            self._fault(safety.NonFinite(f"estimated angle/velocity ({q!r}, {qd!r})", t))
        p1, p2, p3 = self._pressures
        self._extras = (q_measured, float(frame.frame_number), now - frame.t_host, p1, p2, p3, lateness,
                        *self._measured)
        return PlantSample(t, q, qd, NAN)

    # -- the vent-first policy ----------------------------------------
    def _vent_acknowledged(self) -> None:
        """VENT and wait for its ACK; returns only when the device confirmed it."""
        if self.link.is_open:
            self.link.vent()
        elif self._armed:
            raise VentUnconfirmed("the pressure link is closed")
        else:
            raise NothingToVent("the pressure controller was never armed in this run")

    def _vent_unacknowledged(self) -> None:
        """Fallback: write VENT without waiting and close; the device watchdog backs it up."""
        watchdog = (f"the device's own watchdog vents within "
                    f"{self.config.limits.watchdog_timeout:g} s of the last command")
        if self.link.is_open:
            written = self.link.close()
            what = "VENT written without acknowledgement" if written else "VENT could not be written"
        elif self._link_error_kind in ("vanished", "open"):
            what = "the pressure port vanished, VENT could not be sent"
        elif self._link_error_kind is not None:
            what = "the pressure link wrote VENT when it failed, without acknowledgement"
        else:
            what = "the pressure link is closed"
        raise VentUnconfirmed(f"{what}; {watchdog}")

    def _vent_actions(self):
        return [self._vent_acknowledged, self._vent_unacknowledged]

    def _fault(self, fault: RigFault):
        self.fault = fault
        vent_first(fault, self._vent_actions())

    def _fail(self, exc: BaseException):
        """Turn any failure into a rig fault, vent first, raise (chained)."""
        from softarm.rig.pressure_link import PressureLinkError

        if isinstance(exc, KeyboardInterrupt):
            fault = safety.Interrupted("KeyboardInterrupt (second signal)", self._t)
        elif isinstance(exc, PressureLinkError):
            self._link_error_kind = getattr(exc, "kind", "protocol")
            fault = classify_link_error(exc, self._t)
        elif _is_tracker_error(exc):
            fault = classify_tracker_error(exc, self._t)
        elif isinstance(exc, OSError):
            fault = safety.PortVanished(str(exc), self._t)
        elif isinstance(exc, (ValueError, ArithmeticError)):
            fault = safety.NonFinite(f"{type(exc).__name__}: {exc}", self._t)
        else:
            fault = safety.SerialError(f"{type(exc).__name__}: {exc}", self._t)
        self.fault = fault
        try:
            vent_first(fault, self._vent_actions())
        except RigFault as raised:
            raise raised from exc


def _status(frame) -> str:
    status = getattr(frame, "status", "ok")
    return str(getattr(status, "value", status)).lower()


def _is_ok(frame) -> bool:
    return _status(frame) == "ok"


def _is_tracker_error(exc: BaseException) -> bool:
    try:
        from softarm.rig.tracker import TrackerError
    except ImportError:  # pragma: no cover - the tracker module is part of the package
        return False
    return isinstance(exc, TrackerError)
