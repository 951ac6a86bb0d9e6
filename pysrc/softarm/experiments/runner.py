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
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional

from softarm.errors import Problem, ProblemsError
from softarm.experiments.cost import PROGRESS_AFTER_S, Cost, LineStream, Progress, estimate_cost, free_disk, free_memory
from softarm.experiments.interrupts import DeferringRecorder, InterruptGuard
from softarm.experiments.output import full_title, prepare_output, save_data, save_plots
from softarm.experiments.scenario import Scenario, ScenarioError
from softarm.experiments.validity import sample_rate_warnings, valid_range_warnings
from softarm.simulation.loop import INTERRUPTED, RunResult, run_loop
from softarm.simulation.recorder import BASE_COLUMNS, DecimatingRecorder, Recorder, StreamedRecorder

__all__ = ["RunOutcome", "build_scenario", "run_experiment", "run_scenario", "run_scenario_outcome",
           "scenario_title"]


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
        ``report(line)`` for the cost line and progress (runs estimated longer
        than :data:`~softarm.experiments.cost.PROGRESS_AFTER_S` only), the
        warnings known before the run (``"warning: ..."``) and the interrupt
        notice. By default stderr, for long runs only; pass ``lambda line:
        None`` for silence.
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
    if report is None:  # stderr, for long runs only
        report = (lambda line: print(line, file=sys.stderr, flush=True)) if long_run else (lambda line: None)

    def say(line: str) -> None:  # the cost and progress lines: only a long run has them
        if long_run:
            report(line)

    say(f"running {cost.describe()}" + (f"; results in {out}" if out is not None else ""))
    for note in notes:
        report(f"warning: {note}")
    announced = len(notes)
    progress = Progress(duration, stream=LineStream(say)) if long_run else None

    if recorder is None:
        if out is not None and stream:
            recorder = StreamedRecorder(columns, out / "live.csv", on_block=progress)
        else:
            recorder = Recorder(columns)
        if record_every > 1:
            recorder = DecimatingRecorder(recorder, record_every)
    live = getattr(recorder, "stream_path", None)
    base_meta = {"status": "running", "cost": cost.__dict__, **(metadata or {})}
    if out is not None:
        write_json(out / "metadata.json", {**base_meta, "time_series": live.name if live else None})

    with InterruptGuard(enabled=sigterm_as_interrupt) as guard:
        with contextlib.ExitStack() as stack:
            if loop_context is not None:
                stack.enter_context(loop_context())
            result = run_loop(plant, controller, reference, duration, recorder=DeferringRecorder(recorder, guard))
        with guard.deferred():
            if result.stop_reason == INTERRUPTED and out is not None:
                series = live.name if live is not None else "timeseries.csv"
                report(f"interrupted at t = {result.fault_time or 0:.6g} s: saving the results in {out} "
                    f"(the streamed {series} is complete; another Ctrl-C skips the plots)")
            notes += valid_range_warnings(result.data, moment_limit)
            extra = dict(base_meta, status=result.stop_reason, warnings=notes, record_every=record_every)
            if metadata_after is not None:
                extra.update(metadata_after(result))
            meta = run_metadata(result, plant=plant, controller=controller, reference=reference,
                                duration=duration, extra=extra)
            if out is None:
                return RunOutcome(result, meta, {}, notes, cost=cost, announced=announced)
            files = save_data(out, result, meta, live)
        skipped = guard.signals > (1 if result.stop_reason == INTERRUPTED else 0)
        if plots and len(result.data) > 1 and not skipped:
            try:
                files.update(save_plots(out, result, meta, plant_parameters, full_title(title, result, notes)))
            except KeyboardInterrupt:
                skipped = True
    return RunOutcome(result, meta, files, notes, save_interrupted=skipped, cost=cost, announced=announced)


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
            # A factory's plant may carry the controller's nominal model (the
            # study runner's plants: that of their FMU, read once per worker).
            nominal = getattr(plant, "nominal_parameters", None)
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
    if scenario.model and nominal is not None:
        from softarm.identification.params_file import plant_parameters

        try:
            nominal = plant_parameters(scenario.model, base=nominal)
        except ProblemsError as exc:
            problems.extend(Problem("model", p.message) for p in exc.problems)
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
