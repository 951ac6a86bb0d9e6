"""The one closed loop: plant, controller, reference, recorder.

The same function drives the FMU plant (co-simulation) and the rig
(hardware-in-the-loop). It never looks at the wall clock to pace itself and
never assumes simulated time: every row's time is the ``t`` the plant reports,
and for the rig ``plant.advance()`` is what waits for the next tick.

Timing, per communication step ``k`` (``h = plant.step_size``)::

    sample_k = plant sample at t_k
    if k % hold == 0:  u = controller.step(t_k, (q, qd), reference(t_k))
    record (t_k, q_ref(t_k), q, qd, z, zhat, u, q_ref - q, *extras)
    plant.apply(u); sample_{k+1} = plant.advance()      (until t_k = duration)

(a plant may offer ``apply_advance(u)``, both in one call, as the FMU
plant does; the loop then uses it), where ``hold = controller.dt / h`` must
be a whole number: the moment is a
zero-order hold over ``hold`` communication steps. ``u`` in a row is the
moment applied from that row's time to the next. The last row (at
``duration``) also gets a controller call, so every row has its own ``u``.

Whatever ends the run (the end, a :class:`~softarm.plants.base.PlantError`,
a non-finite control moment, ``KeyboardInterrupt``, any other exception),
``plant.stop()`` is called first (on the rig that vents the chambers), then
the recorder is closed, and the rows recorded so far are returned with the
reason; the loop does not re-raise.
"""

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Union

import numpy as np

from softarm.errors import FaultKind
from softarm.control.base import Controller, Measurement, ReferenceSample
from softarm.plants.base import Plant, PlantError
from softarm.simulation.metrics import Metrics, compute_metrics
from softarm.simulation.recorder import BASE_COLUMNS, Recorder

__all__ = ["COMPLETED", "CONTROLLER_ERROR", "ERROR", "hold_steps", "INTERRUPTED", "PLANT_ERROR",
           "reference_function", "run_loop", "RunResult", "step_count", "STOP_REASONS"]

COMPLETED = "completed"
PLANT_ERROR = "plant_error"
CONTROLLER_ERROR = "controller_error"
INTERRUPTED = "interrupted"
ERROR = "error"
STOP_REASONS = (COMPLETED, PLANT_ERROR, CONTROLLER_ERROR, INTERRUPTED, ERROR)
"""Values of :attr:`RunResult.stop_reason`."""

ReferenceLike = Union[Callable[[float], ReferenceSample], Any]


@dataclass
class RunResult:
    """What a run produced, however it ended.

    Attributes
    ----------
    data : numpy.ndarray
        Structured array, one float64 field per column
        (:data:`~softarm.simulation.recorder.BASE_COLUMNS` then the plant's
        ``extra_columns``), one row per communication step recorded.
    metrics : Metrics
        Tracking metrics over the recorded rows.
    stop_reason : str
        One of :data:`STOP_REASONS`.
    fault : BaseException or None
        The exception that stopped the run (None when completed).
    fault_time : float or None
        Plant time of the fault [s] (``PlantError.t``, else the last
        recorded time).
    wall_time_s : float
        Wall-clock duration of the loop, ``plant.start`` to ``plant.stop`` [s].
    steps : int
        Communication steps completed (``len(data) - 1`` for a full run).
    stop_error : str or None
        Why ``plant.stop()`` itself failed, if it did.
    """

    data: np.ndarray
    metrics: Metrics
    stop_reason: str
    fault: Optional[BaseException] = None
    fault_time: Optional[float] = None
    wall_time_s: float = 0.0
    steps: int = 0
    stop_error: Optional[str] = None
    info: dict = field(default_factory=dict)

    @property
    def completed(self) -> bool:
        """True when the run reached its duration."""
        return self.stop_reason == COMPLETED

    @property
    def message(self) -> str:
        """One line saying how the run ended."""
        if self.completed:
            return f"completed {self.steps} steps in {self.wall_time_s:.3f} s"
        text = str(self.fault) if self.fault is not None and str(self.fault) else type(self.fault).__name__
        where = ""
        if self.fault_time is not None and not text.startswith("t = "):
            where = f" at t = {self.fault_time:.6g} s"
        return f"{self.stop_reason}{where}: {text}"


def reference_function(reference: ReferenceLike) -> Callable[[float], ReferenceSample]:
    """The callable ``t -> ReferenceSample`` behind a reference object.

    Accepts a callable, or an object with a ``sample(t)`` method.
    """
    if hasattr(reference, "sample") and callable(reference.sample):
        return reference.sample
    if callable(reference):
        return reference
    raise TypeError(f"reference must be callable or have a sample(t) method, not {type(reference).__name__}")


def hold_steps(controller_dt: float, step_size: float) -> int:
    """Communication steps per controller sample; raises if not a whole number."""
    if not (step_size > 0 and math.isfinite(step_size)):
        raise ValueError(f"plant step_size must be a positive number, not {step_size!r}")
    if not (controller_dt > 0 and math.isfinite(controller_dt)):
        raise ValueError(f"controller dt must be a positive number, not {controller_dt!r}")
    ratio = controller_dt / step_size
    hold = int(round(ratio))
    if hold < 1 or abs(ratio - hold) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"controller dt = {controller_dt:g} s must be a whole multiple of the "
                         f"plant step_size = {step_size:g} s")
    return hold


def step_count(duration: float, step_size: float) -> int:
    """Number of communication steps covering ``duration`` (rounded to the nearest)."""
    if not (duration >= 0 and math.isfinite(duration)):
        raise ValueError(f"duration must be a non-negative number of seconds, not {duration!r}")
    return int(round(duration / step_size))


def run_loop(plant: Plant, controller: Controller, reference: ReferenceLike, duration: float,
             recorder: Optional[Recorder] = None, start_time: float = 0.0,
             reset_controller: bool = True) -> RunResult:
    """Run the closed loop for ``duration`` seconds of plant time.

    Parameters
    ----------
    plant : Plant
        Not yet started; ``run_loop`` calls ``start`` and always ``stop``.
    controller : Controller
        Its ``dt`` must be a whole multiple of ``plant.step_size``. If it has
        an attribute ``zhat`` (observer estimate), it is recorded after each
        controller call; otherwise ``zhat`` is NaN.
    reference : callable or object with ``sample(t)``
        Returns a :class:`~softarm.control.base.ReferenceSample` at time t.
    duration : float
        Plant time to run [s]; ``round(duration / step_size)`` steps.
    recorder : Recorder, optional
        Created with ``BASE_COLUMNS + plant.extra_columns`` if omitted. Pass
        one with ``stream_path`` to log rows to disk while the run goes.
    start_time : float
        Passed to ``plant.start``.
    reset_controller : bool
        Call ``controller.reset()`` before the first sample.

    Returns
    -------
    RunResult
        With ``stop_reason`` saying how the run ended; never raises for a
        plant, controller or interrupt failure after the arguments were
        checked.
    """
    hold = hold_steps(controller.dt, plant.step_size)
    n_steps = step_count(duration, plant.step_size)
    ref_at = reference_function(reference)
    extra_columns = tuple(plant.extra_columns)
    if recorder is None:
        recorder = Recorder(BASE_COLUMNS + extra_columns)
    elif tuple(recorder.columns) != BASE_COLUMNS + extra_columns:
        raise ValueError(f"recorder columns {recorder.columns} differ from "
                         f"{BASE_COLUMNS + extra_columns}")
    if reset_controller:
        controller.reset()

    has_zhat = hasattr(controller, "zhat")
    has_extras = bool(extra_columns)
    stop_reason, fault, fault_time, stop_error = COMPLETED, None, None, None
    k = 0
    wall_start = time.perf_counter()
    try:
        sample = plant.start(start_time)
        # Local names: attribute and global lookups are a measurable share of
        # a 1 kHz step in Python (see benchmarks/sweep_scaling.py).
        record = recorder.append
        step = controller.step
        apply = plant.apply
        advance = plant.advance
        extra_values = plant.extra_values
        new_measurement = tuple.__new__  # a NamedTuple's own __new__ costs a Python call
        measurement_type = Measurement
        inf = math.inf
        u = math.nan
        zhat = math.nan
        apply_advance = getattr(plant, "apply_advance", None)
        if hold == 1 and not has_extras and apply_advance is not None:
            # The common case (controller at the communication step, no extra
            # columns, a plant with apply_advance) without the per-step
            # branches and with one plant call per step; same rows as below.
            for k in range(n_steps + 1):
                t, q, qd, z = sample
                ref = ref_at(t)
                u = step(t, new_measurement(measurement_type, (q, qd)), ref)
                if has_zhat:
                    zhat = controller.zhat
                if not (-inf < u < inf):
                    raise _NonFiniteControl(u, t)
                q_ref = ref[0]
                record((t, q_ref, q, qd, z, zhat, u, q_ref - q))
                if k == n_steps:
                    break
                sample = apply_advance(u)
        else:
            for k in range(n_steps + 1):
                t, q, qd, z = sample
                ref = ref_at(t)
                if k % hold == 0:
                    u = step(t, new_measurement(measurement_type, (q, qd)), ref)
                    if has_zhat:
                        zhat = controller.zhat
                    if not (-inf < u < inf):
                        raise _NonFiniteControl(u, t)
                q_ref = ref[0]
                if has_extras:
                    record((t, q_ref, q, qd, z, zhat, u, q_ref - q) + tuple(extra_values()))
                else:
                    record((t, q_ref, q, qd, z, zhat, u, q_ref - q))
                if k == n_steps:
                    break
                apply(u)
                sample = advance()
    except BaseException as exc:  # noqa: B036 - the loop must make the plant safe on anything
        stop_error = _safe_stop(plant)
        stop_reason, fault = _classify(exc), exc
        fault_time = getattr(exc, "t", None)
        if fault_time is None:
            fault_time = recorder.last_time()
    else:
        stop_error = _safe_stop(plant)
    finally:
        wall_time = time.perf_counter() - wall_start
        recorder.close()
    steps = k  # communication steps completed: k advances before row k

    data = recorder.to_array()
    metrics = compute_metrics(data["t"], data["error"], data["q_ref"])
    return RunResult(data=data, metrics=metrics, stop_reason=stop_reason, fault=fault,
                     fault_time=fault_time, wall_time_s=wall_time, steps=steps,
                     stop_error=stop_error, info={"hold_steps": hold, "planned_steps": n_steps})


class _NonFiniteControl(ArithmeticError):
    def __init__(self, u: float, t: float):
        super().__init__(f"t = {t:.6g} s: controller returned a non-finite moment u = {u!r}")
        self.t = t


def _classify(exc: BaseException) -> str:
    if isinstance(exc, KeyboardInterrupt) or getattr(exc, "kind", None) == FaultKind.INTERRUPTED:
        # A signal is an interruption, however the plant reports it (the rig vents first).
        return INTERRUPTED
    if isinstance(exc, PlantError):
        return PLANT_ERROR
    if isinstance(exc, _NonFiniteControl):
        return CONTROLLER_ERROR
    if isinstance(exc, KeyboardInterrupt):
        return INTERRUPTED
    return ERROR


def _safe_stop(plant: Plant) -> Optional[str]:
    """``plant.stop()``, returning (not raising) why it failed."""
    try:
        plant.stop()
    except BaseException as exc:  # noqa: B036 - a failing stop must not hide the run's data
        return f"{type(exc).__name__}: {exc}"
    return None
