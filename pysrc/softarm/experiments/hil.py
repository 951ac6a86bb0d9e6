"""The hardware-in-the-loop experiment: rig configuration -> RigPlant -> the one loop.

``python scripts/hil_experiment.py --pressure-port P --tracker-port T
--controller {observer,adaptive} --reference {sine,step} [--config rig.toml]
[--duration S] [--rate HZ] [--out DIR] [--json]``, or ``--emulator`` to start
the rig emulator (``softarm.emulator.rig``) as a subprocess and run against
its pseudo-terminals.

The experiment uses the same controller classes (``softarm.control``), the
same reference objects (``softarm.references``) and the same loop and
recorder (``softarm.simulation``) as co-simulation; only the plant differs
(:class:`softarm.rig.plant.RigPlant`). The controller runs at the loop rate
(its ``dt`` is the control period).

Order of events, each step making the next safe:

1. parse the command line, load and check the whole configuration (with the
   command-line overrides) and build controller and reference: any problem
   here exits with code 2 and no port is opened;
2. start the emulator if asked; install the SIGINT/SIGTERM guard;
3. run the loop; the time series is streamed to ``timeseries.csv`` in the
   output folder as the run goes;
4. whatever happened, the chambers are vented (by the plant, first) and the
   metadata (configuration, calibration, controller and gains, versions,
   pacing statistics, fault) and plots are written;
5. exit 0 when the run completed, 3 on a rig fault, 130 when interrupted,
   2 for bad usage (see :mod:`softarm.rig.safety`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Callable, List, Optional, Sequence

from softarm.control.registry import CONTROLLERS
from softarm.errors import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RIG_FAULT,
    EXIT_RUN_FAILED,
    EXIT_USAGE,
    exit_codes_epilog,
)
from softarm.simulation.files import finite_or_none

__all__ = ["build_controller", "build_parser", "build_reference", "config_overrides", "emulated_config",
           "EMULATOR_ACK_TIMEOUT", "EMULATOR_PORT_PLACEHOLDER", "exit_code_of", "HilOutcome", "main",
           "REFERENCES", "run_experiment", "setup_problems", "usage_problems"]

REFERENCES = ("sine", "step")
EMULATOR_PORT_PLACEHOLDER = "emulator://pending"
"""Stands in for the ports while the configuration is checked in ``--emulator`` mode."""


def build_parser() -> argparse.ArgumentParser:
    """Command-line interface of ``scripts/hil_experiment.py`` (kept stable)."""
    parser = argparse.ArgumentParser(
        prog="hil_experiment.py",
        description="Run the tracking experiment on the rig (or its emulator) with the same "
                    "controllers, loop, metrics and plots as co-simulation. The chambers are "
                    "vented on every exit and on any fault.",
        epilog=exit_codes_epilog((EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, EXIT_RIG_FAULT, EXIT_INTERRUPTED)))
    parser.add_argument("--pressure-port", metavar="P",
                        help="pyserial URL of the pressure controller (overrides ports.pressure_port)")
    parser.add_argument("--tracker-port", metavar="T",
                        help="pyserial URL of the NDI Aurora (overrides ports.tracker_port)")
    parser.add_argument("--controller", required=True, choices=tuple(CONTROLLERS),
                        help="; ".join(f"{name}: {entry.help}" for name, entry in CONTROLLERS.items()))
    parser.add_argument("--reference", required=True, choices=REFERENCES,
                        help="sine: 0.5 sin(t), eq. (37); step: 0.5 rad at t = 0")
    parser.add_argument("--config", metavar="RIG_TOML", help="rig configuration (TOML)")
    parser.add_argument("--duration", type=float, default=20.0, metavar="S",
                        help="run length [s] (default 20)")
    parser.add_argument("--rate", type=float, metavar="HZ",
                        help="control loop rate [Hz] (overrides rates.control_hz; default 100)")
    parser.add_argument("--out", metavar="DIR", default="results/hil",
                        help="output folder (default results/hil)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object with the metrics and timing on stdout")
    parser.add_argument("--emulator", action="store_true",
                        help="start the rig emulator and run against it (no hardware needed)")
    parser.add_argument("--emulator-arg", action="append", default=[], metavar="ARG",
                        help="extra argument passed to the emulator (repeatable), "
                             "e.g. --emulator-arg=--noise-rad=0")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG/PDF plots")
    parser.add_argument("--realtime", action="store_true",
                        help="run the loop (and the emulator) under SCHED_FIFO; needs root or "
                             "CAP_SYS_NICE, otherwise a warning is printed and the run goes on")
    return parser


def config_overrides(args: argparse.Namespace) -> dict:
    """Flat ``{"section.key": value}`` overrides from the command line."""
    overrides = {
        "ports.pressure_port": args.pressure_port,
        "ports.tracker_port": args.tracker_port,
        "rates.control_hz": args.rate,
    }
    if args.emulator:
        overrides["ports.pressure_port"] = EMULATOR_PORT_PLACEHOLDER
        overrides["ports.tracker_port"] = EMULATOR_PORT_PLACEHOLDER
    return overrides


def usage_problems(args: argparse.Namespace) -> List[str]:
    """Problems with the command line that argparse does not catch."""
    problems = []
    if not (math.isfinite(args.duration) and args.duration > 0):
        problems.append(f"--duration must be a positive number of seconds, not {args.duration!r}")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        problems.append(f"--rate must be a positive number of Hz, not {args.rate!r}")
    if args.emulator and (args.pressure_port or args.tracker_port):
        problems.append("--emulator starts its own ports: drop --pressure-port/--tracker-port")
    if args.emulator_arg and not args.emulator:
        problems.append("--emulator-arg needs --emulator")
    return problems


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the experiment from command-line arguments; return the exit code."""
    from softarm.rig.config import ConfigError, load_config

    parser = build_parser()
    args = parser.parse_args(argv)
    problems = usage_problems(args)
    if problems:
        for problem in problems:
            print(f"hil_experiment: error: {problem}", file=sys.stderr)
        return EXIT_USAGE
    try:
        config = load_config(args.config, config_overrides(args))
        controller, reference = build_controller(args.controller, config), build_reference(args.reference)
        problems = setup_problems(args, config)
    except ConfigError as exc:
        print(f"hil_experiment: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"hil_experiment: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as exc:  # --config names a directory, an unreadable file...
        print(f"hil_experiment: error: cannot read --config {args.config!r}: "
              f"{exc.strerror or exc}", file=sys.stderr)
        return EXIT_USAGE
    if problems:
        for problem in problems:
            print(f"hil_experiment: error: {problem}", file=sys.stderr)
        return EXIT_USAGE

    if args.realtime:
        from softarm.rig.realtime import enable_realtime

        why_not = enable_realtime()
        if why_not:
            print(f"hil_experiment: warning: --realtime: {why_not}; running without it",
                  file=sys.stderr)
    from softarm.emulator.process import EmulatorError

    def announce(message: str) -> None:
        # The fault and whether the chambers were vented, before the results are saved
        # and plotted (which takes seconds): the operator reads it first.
        print(f"hil_experiment: {message}", file=sys.stderr, flush=True)

    try:
        outcome = run_experiment(config, controller, reference, duration=args.duration,
                                 out_dir=Path(args.out), emulator=args.emulator,
                                 emulator_args=args.emulator_arg, plots=not args.no_plots,
                                 reference_name=args.reference, config_path=args.config,
                                 announce=announce)
    except EmulatorError as exc:
        print(f"hil_experiment: error: {exc}; no chamber was pressurised", file=sys.stderr)
        return EXIT_USAGE if exc.usage else EXIT_RIG_FAULT
    except ValueError as exc:  # adapter settings refused before any port was opened
        print(f"hil_experiment: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    summary = outcome.summary()
    if args.json:
        # Strict JSON for other tools: NaN/inf (e.g. no settling time) become null.
        print(json.dumps(finite_or_none(summary), allow_nan=False), flush=True)
    else:
        print(outcome.text_report(), flush=True)
    return outcome.exit_code


def setup_problems(args: argparse.Namespace, config) -> List[str]:
    """Problems with the ports or the emulator arguments, found without opening anything."""
    if args.emulator:
        from softarm.emulator.process import emulator_arg_problems

        return emulator_arg_problems(args.emulator_arg, config)
    from softarm.rig.ports import port_problems

    return [str(p) for p in port_problems(config.ports.pressure_port, config.ports.tracker_port)]


def build_controller(name: str, config):
    """The registered controller ``name`` with ``dt`` = the control period.

    It uses the nominal plant parameters (from the committed FMU), or the
    parameter file ``controller.model_file``, and the gains of the
    configuration's ``[controller]`` section, whose defaults
    are the registry's ``"rig"`` tuning (:mod:`softarm.control.registry`).
    """
    from softarm.control.registry import make_controller

    params = None
    if config.controller.model_file:
        from softarm.identification.params_file import plant_parameters

        params = plant_parameters(config.controller.model_file)
    return make_controller(name, params, dt=config.control_period, **config.controller.gains(name))


def build_reference(name: str):
    """The co-simulation reference ``name`` with its documented defaults."""
    from softarm.references import make_reference

    return make_reference(name)


# -- the experiment ---------------------------------------------------
@dataclasses.dataclass
class HilOutcome:
    """What one HIL run produced.

    Attributes
    ----------
    result : softarm.simulation.loop.RunResult
        The loop's result (data, metrics, stop reason, fault).
    pacing : dict
        :class:`softarm.rig.pacing.PacingStats` of the run, as a dict.
    metadata : dict
        What was written to ``metadata.json``.
    files : dict
        Files written, by kind.
    exit_code : int
        0, 3 (rig fault) or 130 (interrupted); 1 for an unexpected error.
    """

    result: object
    pacing: dict
    metadata: dict
    files: dict
    exit_code: int

    @property
    def fault_message(self) -> str:
        """Operator message for a run that did not complete ('' if it did)."""
        fault = self.result.fault
        if fault is None:
            if self.result.stop_error is not None:
                return (f"the run completed but stopping the rig failed ({self.result.stop_error}): "
                        "check that the chambers are vented")
            return ""
        if hasattr(fault, "report"):
            return fault.report()
        vented = ("the chambers were vented" if self.result.stop_error is None else
                  f"VENTING FAILED ({self.result.stop_error}): vent the chambers by hand")
        return f"{self.result.message}; {vented}"

    def summary(self) -> dict:
        """The one JSON object ``--json`` prints."""
        metrics = self.result.metrics
        fault = self.result.fault
        return {
            "rmse": metrics.rmse, "iae": metrics.iae, "max_abs_error": metrics.max_abs_error,
            "settling_time": metrics.settling_time,
            "steps": self.result.steps, "wall_time_s": self.result.wall_time_s,
            "period_jitter_p50_ms": self.pacing.get("period_error_p50_ms"),
            "period_jitter_p99_ms": self.pacing.get("period_error_p99_ms"),
            "period_jitter_max_ms": self.pacing.get("period_error_max_ms"),
            "missed_deadlines": self.pacing.get("missed_deadlines"),
            "compute_mean_ms": self.pacing.get("compute_mean_ms"),
            "compute_fraction": self.pacing.get("compute_fraction"),
            "stop_reason": self.result.stop_reason,
            "fault": getattr(fault, "kind", None if fault is None else type(fault).__name__),
            "fault_time": self.result.fault_time,
            "message": self.fault_message or self.result.message,
            "exit_code": self.exit_code,
            "out_dir": self.metadata.get("out_dir"),
        }

    def text_report(self) -> str:
        """A few human-readable lines."""
        m = self.result.metrics
        p = self.pacing
        lines = [f"{self.result.message}"]
        if self.result.steps == 0:
            return "\n".join(lines)
        lines += [f"RMSE {m.rmse:.4g} rad, IAE {m.iae:.4g} rad s, max |error| {m.max_abs_error:.4g} rad",
                 f"period error p99 {p.get('period_error_p99_ms', math.nan):.3f} ms, "
                 f"missed deadlines {p.get('missed_deadlines')}, "
                 f"compute {100 * p.get('compute_fraction', math.nan):.1f} % of the period"]
        if self.metadata.get("out_dir"):
            lines.append(f"results in {self.metadata['out_dir']}")
        return "\n".join(lines)


def exit_code_of(result) -> int:
    """Process exit code for a run result (see the module docstring)."""
    from softarm.simulation import loop

    if result.stop_reason == loop.COMPLETED:
        # A run whose final vent could not be confirmed did not end safely.
        return EXIT_OK if result.stop_error is None else EXIT_RIG_FAULT
    code = getattr(result.fault, "exit_code", None)
    if code is not None:
        return code
    if result.stop_reason == loop.INTERRUPTED:
        return EXIT_INTERRUPTED
    if result.stop_reason == loop.CONTROLLER_ERROR:
        return EXIT_RIG_FAULT
    return 1


EMULATOR_ACK_TIMEOUT = 0.05
"""Least ``limits.ack_timeout`` used against the emulator [s] (see :func:`emulated_config`)."""


def emulated_config(config, ports):
    """``config`` with the emulator's ports and a tolerance that fits an emulated rig.

    The emulator is a Python process on a general-purpose kernel: on the
    development machine (a shared virtual machine, kernel not preemptible)
    it was seen to stop answering for up to 35 ms even under ``SCHED_FIFO``,
    where the rig's micro-controller answers within a millisecond.
    ``limits.ack_timeout`` is raised to :data:`EMULATOR_ACK_TIMEOUT` (still
    below the 0.1 s watchdog) so that such a pause is not reported as a
    missing acknowledgement. (The rest-pose check needs no relaxing: it
    measures the tracker noise from the frames themselves.)
    """
    lim = config.limits
    ack_timeout = max(lim.ack_timeout, min(EMULATOR_ACK_TIMEOUT, 0.5 * lim.watchdog_timeout))
    return dataclasses.replace(
        config,
        ports=dataclasses.replace(config.ports, pressure_port=ports.pressure_port,
                                  tracker_port=ports.tracker_port),
        limits=dataclasses.replace(lim, ack_timeout=ack_timeout))


def run_experiment(config, controller, reference, *, duration: float, out_dir: Path,
                   emulator: bool = False, emulator_args: Sequence[str] = (), plots: bool = True,
                   reference_name: str = "", config_path: Optional[str] = None,
                   announce: Optional[Callable[[str], None]] = None) -> HilOutcome:
    """Run one HIL experiment and write its result folder.

    Parameters
    ----------
    config : softarm.rig.config.RigConfig
        Validated configuration (with the command-line overrides applied).
    controller, reference
        The same objects co-simulation uses; ``controller.dt`` must equal the
        control period.
    duration : float
        Run length [s].
    out_dir : Path
        Result folder (outputs of an earlier run removed): ``live.csv``
        streamed during the run (flushed at least every 0.1 s), moved into
        place as ``timeseries.csv`` when the run ends; ``metadata.json``
        (written first, then completed), ``plots/``, and with the emulator its
        event log ``emulator_events.jsonl``.
    emulator : bool
        Start the rig emulator as a subprocess and use its ports.
    emulator_args : sequence of str
        Extra command-line arguments for the emulator (noise, faults).
    plots : bool
        Write the plots.
    announce : callable, optional
        Called with the fault message (fault, venting, what to check) as soon
        as a run that did not complete has stopped and vented, before
        anything is saved.

    Returns
    -------
    HilOutcome
    """
    from softarm.emulator.process import EmulatorProcess
    from softarm.experiments import runner
    from softarm.experiments.output import prepare_output
    from softarm.rig.plant import RigPlant
    from softarm.rig.realtime import current_policy, frozen_heap
    from softarm.rig.safety import SignalGuard
    from softarm.simulation.live_recorder import LiveRecorder
    from softarm.simulation.recorder import BASE_COLUMNS

    # An emulator started separately may already be writing its event log here: only a run
    # that starts its own emulator replaces that log.
    out_dir = prepare_output(out_dir, also=("emulator_events.jsonl",) if emulator else ())
    extra = {"out_dir": str(out_dir), "rig_config": config.to_dict(), "reference_name": reference_name,
             "mode": "emulator" if emulator else "rig", "scheduling_policy": current_policy()}
    with SignalGuard() as guard:
        process = None
        try:
            if emulator:
                events = out_dir / "emulator_events.jsonl"
                args = list(emulator_args) + ["--events", str(events)]
                if config_path:
                    args += ["--config", str(config_path)]
                process = EmulatorProcess(args)
                ports = process.start()
                config = emulated_config(config, ports)
                extra.update(emulator={"ports": ports.as_dict(), "args": args,
                                       "events": events.name},
                             rig_config=config.to_dict())
            plant = RigPlant(config, guard=guard)
            recorder = LiveRecorder(BASE_COLUMNS + plant.extra_columns, stream_path=out_dir / "live.csv")

            def after(result) -> dict:
                if announce is not None and exit_code_of(result) != EXIT_OK:
                    # The operator reads the fault and whether the arm is safe first, then we save.
                    announce(HilOutcome(result, {}, {}, {}, exit_code_of(result)).fault_message)
                if process is not None and not result.completed:
                    # The emulated rig outlives the host, as the real one does: give its
                    # watchdog the time to act (and log it) when the host could not vent.
                    time.sleep(config.limits.watchdog_timeout + 2 * config.control_period)
                return {"pacing": plant.pacing_stats().as_dict() if plant.pacer.started else {},
                        "rest_pose": plant.rest_pose, "rest_pose_stats": plant.rest_pose_stats,
                        "pressure_ack_waits": plant.link.wait_stats(), "exit_code": exit_code_of(result),
                        "plant": {"class": "softarm.rig.plant.RigPlant", "step_size": plant.step_size,
                                  "extra_columns": list(plant.extra_columns),
                                  "tracker_backend": getattr(plant.tracker, "backend_name", ""),
                                  "tracker_firmware": getattr(plant.tracker, "firmware", "")}}

            title = f"HIL ({extra['mode']}): {getattr(controller, 'name', type(controller).__name__)} " \
                    f"controller, {reference_name} reference"
            outcome = runner.run_experiment(
                plant, controller, reference, duration, out_dir=out_dir, plots=plots, recorder=recorder,
                metadata=extra, metadata_after=after, title=title, loop_context=frozen_heap,
                sigterm_as_interrupt=False, report=lambda line: None, clean_output=False)
        finally:
            if process is not None:
                process.stop()
    result = outcome.result
    files = {k: str(v) for k, v in outcome.files.items()}
    return HilOutcome(result, outcome.metadata.get("pacing", {}), outcome.metadata, files, exit_code_of(result))
