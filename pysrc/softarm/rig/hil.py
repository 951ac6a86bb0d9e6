"""The hardware-in-the-loop experiment: rig configuration -> RigPlant -> the one loop.

``python scripts/hil_experiment.py --pressure-port P --tracker-port T
--controller {observer,adaptive} --reference {sine,step} [--config rig.toml]
[--duration S] [--rate HZ] [--out DIR] [--json]``, or ``--emulator`` to start
the rig emulator (``softarm.rig.emulator``) as a subprocess and run against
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
from pathlib import Path
from typing import List, Optional, Sequence

from softarm.rig.safety import EXIT_INTERRUPTED, EXIT_OK, EXIT_RIG_FAULT, EXIT_USAGE

CONTROLLERS = ("observer", "adaptive")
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
        epilog="Exit codes: 0 completed, 2 bad usage or configuration (no port opened), "
               "3 rig fault (chambers vented), 130 interrupted by SIGINT/SIGTERM (chambers vented).")
    parser.add_argument("--pressure-port", metavar="P",
                        help="pyserial URL of the pressure controller (overrides ports.pressure_port)")
    parser.add_argument("--tracker-port", metavar="T",
                        help="pyserial URL of the NDI Aurora (overrides ports.tracker_port)")
    parser.add_argument("--controller", required=True, choices=CONTROLLERS,
                        help="observer: observer-based controller, eq. (11); adaptive: eqs. (33)-(36)")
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
    except ConfigError as exc:
        print(f"hil_experiment: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"hil_experiment: error: {exc}", file=sys.stderr)
        return EXIT_USAGE

    from softarm.rig.experiment import run_experiment

    outcome = run_experiment(config, controller, reference, duration=args.duration,
                             out_dir=Path(args.out), emulator=args.emulator,
                             emulator_args=args.emulator_arg, plots=not args.no_plots,
                             reference_name=args.reference)
    summary = outcome.summary()
    if args.json:
        print(json.dumps(summary), flush=True)
    else:
        print(outcome.text_report(), flush=True)
    if outcome.exit_code != EXIT_OK:
        print(f"hil_experiment: {outcome.fault_message}", file=sys.stderr, flush=True)
    return outcome.exit_code


def build_controller(name: str, config):
    """The co-simulation controller class ``name`` with ``dt`` = the control period.

    Both use the nominal plant parameters (from the committed FMU) and the
    paper's gains; the adaptive controller uses the paper's experiment tuning
    of ``Gamma`` (SPEC section 4).
    """
    dt = config.control_period
    if name == "observer":
        from softarm.control.observer_based import ObserverBasedController

        return ObserverBasedController(dt=dt)
    if name == "adaptive":
        from softarm.control import adaptive

        preset = getattr(adaptive, "EXPERIMENT_GAMMA", None)
        kwargs = {} if preset is None else {"Gamma": preset}
        return adaptive.AdaptiveController(dt=dt, **kwargs)
    raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")


def build_reference(name: str):
    """The co-simulation reference ``name`` with its documented defaults."""
    from softarm.references import make_reference

    return make_reference(name)
