"""The one experiment runner: co-simulation, the paper's runs, HIL, sweeps and identification use it.

:func:`run_experiment` takes a plant, a controller and a reference that are
built (a co-simulated :class:`~softarm.experiments.scenario.Scenario` is
built by :func:`build_scenario`, the rig by :mod:`softarm.experiments.hil`)
and does the rest, the same way for all of them:

1. check and prepare the result folder: an existing file is refused; outputs
   of an earlier run in it are removed, so no stale plot sits beside a new
   time series;
2. estimate the cost (steps, time, memory, file size), refuse a run that
   would not fit in free memory or disk, and write ``metadata.json`` first
   (status ``running``), so an interrupted run is always described;
3. run :func:`~softarm.simulation.loop.run_loop`, streaming the time series
   to ``live.csv`` from another process (the loop hands it raw bytes), with
   progress reports for long runs; SIGTERM is treated as Ctrl-C;
4. move the streamed file into place as ``timeseries.csv`` (no second
   write), then write the final metadata (warnings, e.g. a run that left
   the model's valid range), then the plots, whose title says when a run was
   interrupted or failed. A second Ctrl-C while saving leaves the complete
   time series and the metadata; :class:`RunOutcome` says which files exist.
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional

import numpy as np

from softarm.errors import Problem, ProblemsError
from softarm.experiments.scenario import Scenario, ScenarioError
from softarm.simulation.loop import COMPLETED, INTERRUPTED, RunResult, run_loop
from softarm.simulation.recorder import BASE_COLUMNS, StreamedRecorder

__all__ = ["OUTPUT_NAMES", "Cost", "RunOutcome", "build_scenario", "estimate_cost", "prepare_output",
           "run_experiment", "run_scenario", "valid_range_warnings"]

OUTPUT_NAMES = ("timeseries.csv", "live.csv", "metadata.json", "plots", "emulator_events.jsonl")
"""What a run writes into its folder; an earlier run's copies are removed first (nothing else is)."""

STEPS_PER_SECOND = 60_000.0
"""Communication steps per wall-clock second assumed by the cost estimate before a run
(the observer-based loop with streaming does about 100,000 on a 2-core machine)."""
BYTES_PER_VALUE_IN_MEMORY = 16
"""A recorded float64 held in a block, plus its copy when the run's array is assembled."""
BYTES_PER_VALUE_IN_CSV = 21
"""A float's shortest round-trip text with its separator, on average."""
PROGRESS_AFTER_S = 5.0
"""Runs estimated longer than this report their cost first and their progress as they go."""
SAMPLED_LOOP_LIMIT = 1.5
"""Largest ``controller.bandwidth * dt`` run without a warning; both controllers were
measured to lose stability between 1.7 and 3.3 (see their ``bandwidth``)."""
PROGRESS_EVERY_S = 2.0
"""Wall-clock seconds between two progress lines."""
PLOT_POINTS = 200_000
"""Most points drawn per curve (longer runs are drawn decimated; the files keep every row)."""


@dataclass
class Cost:
    """What a run will cost, estimated before it starts."""

    steps: int
    rows: int
    seconds: float
    memory_bytes: int
    csv_bytes: int

    def describe(self) -> str:
        """One line: ``"20000 steps, about 0.3 s, 20001 rows (3.4 MB in memory, 3.4 MB of CSV)"``."""
        return (f"{self.steps} steps, about {_duration(self.seconds)}, {self.rows} rows "
                f"({_size(self.memory_bytes)} in memory, {_size(self.csv_bytes)} of CSV)")

    def problems(self, free_memory: Optional[int], free_disk: Optional[int], record_every: int) -> List[Problem]:
        """Why the run cannot fit on this machine (empty when it can)."""
        found = []
        fits = []
        if free_memory is not None and self.memory_bytes > 0.8 * free_memory:
            fits.append(self.memory_bytes / (0.8 * free_memory))
            found.append(Problem("record_every", f"recording {self.rows} rows needs about "
                                                 f"{_size(self.memory_bytes)}, more than the "
                                                 f"{_size(free_memory)} of free memory"))
        if free_disk is not None and self.csv_bytes > 0.9 * free_disk:
            fits.append(self.csv_bytes / (0.9 * free_disk))
            found.append(Problem("record_every", f"the time series would take about {_size(self.csv_bytes)}, "
                                                 f"more than the {_size(free_disk)} free on the result disk"))
        if found:
            needed = int(math.ceil(record_every * max(fits) * 1.1))
            found.append(Problem("record_every", f"record every {needed}th step or more "
                                                 f"(--record-every {needed}), or shorten the run"))
        return found


def estimate_cost(steps: int, columns: int, record_every: int = 1) -> Cost:
    """The :class:`Cost` of ``steps`` communication steps recording ``columns`` values per row."""
    rows = steps // record_every + 2
    return Cost(steps=steps, rows=rows, seconds=steps / STEPS_PER_SECOND,
                memory_bytes=rows * columns * BYTES_PER_VALUE_IN_MEMORY,
                csv_bytes=rows * columns * BYTES_PER_VALUE_IN_CSV)


def _size(n: float) -> str:
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.1f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def free_memory() -> Optional[int]:
    """Available memory [bytes] (``MemAvailable``), or None where it cannot be read."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return None


def free_disk(folder) -> Optional[int]:
    """Free bytes on the disk that holds (or will hold) ``folder``."""
    path = Path(folder).absolute()
    while not path.exists() and path != path.parent:
        path = path.parent
    try:
        return shutil.disk_usage(path).free
    except OSError:
        return None


def prepare_output(out_dir) -> Path:
    """The result folder, created; outputs of an earlier run in it removed.

    Raises
    ------
    ProblemsError
        When ``out_dir`` exists and is not a folder (a file, ``/dev/null``),
        or cannot be created.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ProblemsError([Problem("--out", f"{out} exists and is not a folder; give a folder for the results")])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ProblemsError([Problem("--out", f"cannot create the result folder {out}: {exc.strerror}")]) from None
    for name in OUTPUT_NAMES:
        stale = out / name
        if stale.is_dir() and not stale.is_symlink():
            shutil.rmtree(stale)
        elif stale.exists() or stale.is_symlink():
            stale.unlink()
    return out


def sample_rate_warnings(controller) -> List[str]:
    """A warning when the controller runs too slowly for its own closed loop."""
    bandwidth = getattr(controller, "bandwidth", None)
    dt = getattr(controller, "dt", None)
    if bandwidth is None or dt is None or bandwidth * dt <= SAMPLED_LOOP_LIMIT:
        return []
    return [f"the controller samples at {1 / dt:g} Hz but its closed loop asks for {bandwidth:.4g} 1/s "
            f"(bandwidth * dt = {bandwidth * dt:.2g} > {SAMPLED_LOOP_LIMIT:g}): the sampled loop is near or "
            f"past its stability limit; use dt <= {SAMPLED_LOOP_LIMIT / bandwidth:.2g} s or lower the gains"]


def valid_range_warnings(data: np.ndarray, moment_limit: Optional[float] = None) -> List[str]:
    """Where a run left the range the model (and the actuators) are valid for."""
    from softarm.model import VALID_Q_RANGE

    notes = []
    if len(data) == 0:
        return notes
    q = data["q"][np.isfinite(data["q"])]
    if len(q) and (q.min() < VALID_Q_RANGE[0] or q.max() > VALID_Q_RANGE[1]):
        notes.append(f"q reached [{q.min():.3g}, {q.max():.3g}] rad, outside [{VALID_Q_RANGE[0]:g}, "
                     f"{VALID_Q_RANGE[1]:g}] rad where the model's M, G and K are valid (docs/model.md "
                     "section 1)")
    u = data["u"][np.isfinite(data["u"])]
    if moment_limit is not None and len(u) and np.abs(u).max() > moment_limit:
        notes.append(f"|u| reached {np.abs(u).max():.3g} N m, beyond the {moment_limit:.3g} N m the rig's "
                     "actuators give (calibration.moment_gain times the 2.5 bar rating)")
    return notes


@dataclass
class RunOutcome:
    """What :func:`run_experiment` produced.

    Attributes
    ----------
    result : RunResult
    metadata : dict
        What ``metadata.json`` holds.
    files : dict
        ``{"csv": path, "json": path, "png": ..., "pdf": ...}``: the files that exist.
    warnings : list of str
        Settings that ran not quite as written, and ranges the run left.
    save_interrupted : bool
        A second interrupt stopped the saving; ``files`` says what exists.
    cost : Cost or None
    """

    result: RunResult
    metadata: dict
    files: Dict[str, Path]
    warnings: List[str] = field(default_factory=list)
    save_interrupted: bool = False
    cost: Optional[Cost] = None
    announced: int = 0
    """How many of ``warnings`` were reported before the run started."""

    @property
    def message(self) -> str:
        """How the run ended, and where its files are."""
        text = self.result.message
        if self.save_interrupted:
            kept = ", ".join(str(p) for p in self.files.values()) or "nothing"
            text += f"; saving was interrupted, kept: {kept}"
        return text


class _InterruptGuard:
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


class Progress:
    """Reports ``t = 12/20 s (60 %), 3 s so far, about 2 s left`` at most every ``interval_s``."""

    def __init__(self, duration: float, stream=None, interval_s: Optional[float] = None):
        self.duration = duration
        self.stream = stream if stream is not None else sys.stderr
        self.interval_s = PROGRESS_EVERY_S if interval_s is None else interval_s
        self._start = time.monotonic()
        self._last = self._start

    def __call__(self, t: float) -> None:
        now = time.monotonic()
        if now - self._last < self.interval_s or self.duration <= 0:
            return
        self._last = now
        done = min(max(t / self.duration, 0.0), 1.0)
        elapsed = now - self._start
        left = elapsed * (1 - done) / done if done > 0 else math.inf
        print(f"  t = {t:.6g}/{self.duration:g} s ({100 * done:.0f} %), {_duration(elapsed)} so far, "
              f"about {_duration(left)} left", file=self.stream, flush=True)


def run_experiment(plant, controller, reference, duration: float, *, out_dir=None, plots: bool = True,
                   stream: bool = True, record_every: int = 1, recorder=None, metadata: Optional[dict] = None,
                   metadata_after: Optional[Callable[[RunResult], dict]] = None, title: str = "",
                   plant_parameters: Optional[dict] = None, moment_limit: Optional[float] = None,
                   warnings: Optional[List[str]] = None, report=None, loop_context=None,
                   sigterm_as_interrupt: bool = True, clean_output: bool = True) -> RunOutcome:
    """Run one experiment and write its result folder (see the module docstring).

    Parameters
    ----------
    plant, controller, reference
        Built, not started (:func:`~softarm.simulation.loop.run_loop`'s contract).
    duration : float
        Plant time to run [s].
    out_dir : path-like, optional
        Result folder; nothing is written without it.
    plots : bool
        Write the PNG/PDF plots.
    stream : bool
        Stream the time series to disk while the run goes (with ``out_dir``).
    record_every : int
        Record one communication step in ``record_every``.
    recorder : optional
        A recorder to use instead (the rig's live recorder); its
        ``stream_path``, if any, becomes ``timeseries.csv``.
    metadata : dict, optional
        Added to ``metadata.json`` (settings, configuration).
    metadata_after : callable, optional
        ``metadata_after(result) -> dict`` added once the loop ended (the rig's
        pacing figures).
    title : str
        Plot title; how the run ended and its RMSE are added.
    plant_parameters : dict, optional
        For the hysteresis-loop plot.
    moment_limit : float, optional
        Largest moment the actuators give [N m]; a warning when exceeded.
    warnings : list of str, optional
        Warnings found while building the run (recorded with the others).
    report : callable, optional
        ``report(line)`` for the cost line and progress (stderr by default for
        long runs; pass ``lambda line: None`` for silence).
    loop_context : callable, optional
        Context manager factory wrapped around the loop (the rig's frozen heap).
    sigterm_as_interrupt : bool
        Treat SIGTERM like Ctrl-C while the loop runs (the rig has its own guard).
    clean_output : bool
        Prepare ``out_dir`` (:func:`prepare_output`); False when the caller
        already did and has started writing into it (the emulator's event log).

    Returns
    -------
    RunOutcome

    Raises
    ------
    ProblemsError
        A result folder that cannot be used, or a run that would not fit in
        free memory or disk: nothing was run.
    """
    from softarm.simulation.loop import step_count
    from softarm.simulation.results import run_metadata, write_json

    notes = list(warnings or []) + sample_rate_warnings(controller)
    columns = BASE_COLUMNS + tuple(plant.extra_columns)
    steps = step_count(duration, plant.step_size)
    cost = estimate_cost(steps, len(columns), record_every)
    disk = free_disk(out_dir) if (out_dir is not None and stream) else None
    problems = cost.problems(free_memory(), disk, record_every)
    if problems:
        raise ProblemsError([Problem("", f"the run would not fit: {cost.describe()}")] + problems)
    out = None if out_dir is None else (prepare_output(out_dir) if clean_output else Path(out_dir))
    long_run = cost.seconds > PROGRESS_AFTER_S
    say = report if report is not None else ((lambda line: print(line, file=sys.stderr, flush=True))
                                             if long_run else (lambda line: None))
    say(f"running {cost.describe()}" + (f"; results in {out}" if out is not None else ""))
    for note in notes:
        say(f"warning: {note}")
    announced = len(notes)
    progress = Progress(duration, stream=_LineStream(say)) if long_run or report is not None else None

    live = None
    if recorder is None and out is not None and stream:
        live = out / "live.csv"
        recorder = StreamedRecorder(columns, live, record_every=record_every, on_block=progress)
    elif recorder is not None:
        live = getattr(recorder, "stream_path", None)
    elif record_every > 1:
        recorder = _DecimatingRecorder(columns, record_every)
    else:
        from softarm.simulation.recorder import Recorder

        recorder = Recorder(columns)
    base_meta = {"status": "running", "cost": cost.__dict__, **(metadata or {})}
    if out is not None:
        write_json(out / "metadata.json", {**base_meta, "time_series": live.name if live else None})

    with _InterruptGuard(enabled=sigterm_as_interrupt) as guard:
        with contextlib.ExitStack() as stack:
            if loop_context is not None:
                stack.enter_context(loop_context())
            result = run_loop(plant, controller, reference, duration, recorder=_Deferring(recorder, guard))
        with guard.deferred():
            if result.stop_reason == INTERRUPTED and out is not None:
                series = live.name if live is not None else "timeseries.csv"
                say(f"interrupted at t = {result.fault_time or 0:.6g} s: saving the results in {out} "
                    f"(the streamed {series} is complete; another Ctrl-C skips the plots)")
            notes += valid_range_warnings(result.data, moment_limit)
            extra = dict(base_meta, status=result.stop_reason, warnings=notes, record_every=record_every)
            if metadata_after is not None:
                extra.update(metadata_after(result))
            meta = run_metadata(result, plant=plant, controller=controller, reference=reference,
                                duration=duration, extra=extra)
            if out is None:
                return RunOutcome(result, meta, {}, notes, cost=cost, announced=announced)
            files = _save_data(out, result, meta, live)
        skipped = guard.signals > (1 if result.stop_reason == INTERRUPTED else 0)
        if plots and len(result.data) > 1 and not skipped:
            try:
                files.update(_save_plots(out, result, meta, plant_parameters, _full_title(title, result, notes)))
            except KeyboardInterrupt:
                skipped = True
    return RunOutcome(result, meta, files, notes, save_interrupted=skipped, cost=cost, announced=announced)


class _Deferring:
    """The recorder, closed with signals deferred (an interrupt must not cut the last rows)."""

    def __init__(self, recorder, guard: _InterruptGuard):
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


def _save_data(out: Path, result: RunResult, meta: dict, live) -> Dict[str, Path]:
    """Move the streamed time series into place (or write it), then the final metadata."""
    from softarm.simulation.files import write_csv, write_json

    csv = out / "timeseries.csv"
    if live is not None and Path(live).is_file():
        os.replace(live, csv)  # the streamed file is complete once the recorder closed
    else:
        write_csv(csv, result.data)
    meta["files"] = {"csv": csv.name, "json": "metadata.json"}
    meta["time_series"] = csv.name
    return {"csv": csv, "json": write_json(out / "metadata.json", meta)}


def _save_plots(out: Path, result: RunResult, meta: dict, plant_parameters, title: str) -> Dict[str, Path]:
    """The plots (long runs drawn decimated), then the metadata naming them."""
    from softarm.simulation.files import write_json
    from softarm.simulation.plots import plot_run

    data = result.data
    if len(data) > PLOT_POINTS:
        data = data[:: int(math.ceil(len(data) / PLOT_POINTS))]
    drawn = plot_run(data, out / "plots", parameters=plant_parameters, title=title)
    meta["files"].update({k: str(Path(v).relative_to(out)) for k, v in drawn.items()})
    write_json(out / "metadata.json", meta)
    return dict(drawn)


def _full_title(title: str, result: RunResult, notes: List[str]) -> str:
    parts = [title] if title else []
    if result.stop_reason == INTERRUPTED:
        parts.insert(0, f"INTERRUPTED at t = {result.fault_time or 0:.4g} s")
    elif result.stop_reason != COMPLETED:
        parts.insert(0, f"STOPPED ({result.stop_reason}) at t = {result.fault_time or 0:.4g} s")
    if any("valid" in n for n in notes):
        parts.append("left the model's valid range")
    parts.append(f"RMSE {result.metrics.rmse:.3g} rad")
    return "; ".join(parts)


class _LineStream:
    """A file-like ``write`` that forwards whole lines to ``say``."""

    def __init__(self, say):
        self._say = say

    def write(self, text: str) -> None:
        text = text.rstrip("\n")
        if text:
            self._say(text)

    def flush(self) -> None:
        pass


class _DecimatingRecorder:
    """In-memory recorder keeping one row in ``every`` (and the last)."""

    def __init__(self, columns, every: int):
        from softarm.simulation.recorder import Recorder

        self._inner = Recorder(columns)
        self.columns = self._inner.columns
        self._every = every
        self._count = 0
        self._skipped = None

    def append(self, row) -> None:
        if self._count % self._every == 0:
            self._inner.append(row)
            self._skipped = None
        else:
            self._skipped = row
        self._count += 1

    def last_time(self):
        return self._skipped[0] if self._skipped is not None else self._inner.last_time()

    def close(self) -> None:
        if self._skipped is not None:
            self._inner.append(self._skipped)
            self._skipped = None
        self._inner.close()

    def to_array(self):
        return self._inner.to_array()


# -- co-simulated scenarios -------------------------------------------------
def build_scenario(scenario: Scenario, plant_factory=None):
    """Plant, controller and reference of a scenario.

    Parameters
    ----------
    scenario : Scenario
    plant_factory : callable, optional
        ``plant_factory(scenario) -> Plant`` replaces the FMU plant (tests,
        the co-simulated rig chain, another plant implementation).

    Raises
    ------
    ScenarioError
        Listing every bad setting, gain, parameter override, and a missing
        or unreadable FMU.
    """
    from softarm.control import make_controller
    from softarm.model import PlantParameters
    from softarm.plants.fmu import FmuError, FmuPlant, PlantConfigError
    from softarm.references import make_reference

    problems: List[Problem] = list(scenario.problems())
    comm_step = scenario.comm_step or scenario.dt
    plant = nominal = None
    if plant_factory is not None:
        if not problems:
            plant = plant_factory(scenario)
    elif not any(p.location in ("dt", "comm_step") for p in problems):
        try:
            plant = FmuPlant(scenario.fmu_path(), step_size=comm_step, parameters=scenario.plant,
                             tip_load_g=max(scenario.tip_load_g, 0.0),
                             tip_load_direction=scenario.tip_load_direction)
            nominal = PlantParameters.from_fmu(plant.fmu_path)
        except PlantConfigError as exc:
            problems.extend(Problem("plant", p) for p in exc.problems)
        except (FmuError, FileNotFoundError, ValueError) as exc:
            problems.append(Problem("fmu", str(exc)))
    controller = reference = None
    if not problems or (nominal is not None and not any(p.location == "controller" for p in problems)):
        try:
            controller = make_controller(scenario.controller, nominal, dt=scenario.dt, **scenario.gains)
        except (TypeError, ValueError) as exc:
            problems.append(Problem("gains", str(exc)))
    ref_args = {"amplitude": scenario.amplitude}
    if scenario.reference == "sine":
        ref_args["frequency"] = 1.0 if scenario.frequency is None else scenario.frequency
    else:
        ref_args["start_time"] = scenario.step_time
    if scenario.reference in ("sine", "step") and not any(p.location in ("amplitude", "frequency", "step_time")
                                                          for p in problems):
        try:
            reference = make_reference(scenario.reference, **ref_args)
        except ValueError as exc:
            problems.append(Problem("reference", str(exc)))
    if problems:
        if hasattr(plant, "close"):
            plant.close()
        unique = list(dict.fromkeys(problems))
        raise ScenarioError(unique)
    return plant, controller, reference


def scenario_title(scenario: Scenario) -> str:
    """Short plot title: controller, reference, overrides."""
    parts = [f"{scenario.controller} controller, {scenario.reference} reference"]
    if scenario.plant:
        parts.append(", ".join(f"{k}={v}" for k, v in scenario.plant.items()))
    if scenario.tip_load_g:
        parts.append(f"{scenario.tip_load_direction} tip load {scenario.tip_load_g:g} g")
    return "; ".join(parts)


def run_scenario(scenario: Scenario, out_dir=None, plots: bool = True, stream: bool = True,
                 plant_factory=None, extra_metadata: Optional[dict] = None, report=None):
    """Run a scenario through :func:`run_experiment`; write its result folder if ``out_dir`` is given.

    Returns
    -------
    (RunResult, dict, dict)
        The result, the metadata, and the files written (empty without
        ``out_dir``). :func:`run_scenario_outcome` gives the whole
        :class:`RunOutcome`.

    Raises
    ------
    ScenarioError
        Bad settings (see :func:`build_scenario`), or the FMU refused to
        initialise (nothing is written then).
    ProblemsError
        A result folder that cannot be used, or a run too large for the machine.
    """
    outcome = run_scenario_outcome(scenario, out_dir=out_dir, plots=plots, stream=stream,
                                   plant_factory=plant_factory, extra_metadata=extra_metadata, report=report)
    return outcome.result, outcome.metadata, outcome.files


def run_scenario_outcome(scenario: Scenario, out_dir=None, plots: bool = True, stream: bool = True,
                         plant_factory=None, extra_metadata: Optional[dict] = None, report=None) -> RunOutcome:
    """As :func:`run_scenario`, returning the :class:`RunOutcome`."""
    from softarm.plants.fmu import FmuStartError
    from softarm.rig.config import P_MAX_HARDWARE, CalibrationConfig

    plant, controller, reference = build_scenario(scenario, plant_factory)
    try:
        outcome = run_experiment(
            plant, controller, reference, scenario.duration, out_dir=out_dir, plots=plots, stream=stream,
            record_every=scenario.record_every, metadata={"scenario": scenario.describe(), **(extra_metadata or {})},
            title=scenario_title(scenario), plant_parameters=getattr(plant, "parameters", None),
            moment_limit=CalibrationConfig().moment_gain * P_MAX_HARDWARE, warnings=scenario.warnings(),
            report=report)
    finally:
        if hasattr(plant, "close"):
            plant.close()
    if isinstance(outcome.result.fault, FmuStartError):
        # Nothing was simulated: the FMU rejected the set-up (bad input).
        for path in outcome.files.values():
            Path(path).unlink(missing_ok=True)
        if out_dir is not None:
            prepare_output(out_dir)
        raise ScenarioError([Problem("plant", str(outcome.result.fault))])
    return outcome
