"""The rig emulator: the rig's two serial devices over pseudo-terminals, FMU physics.

:class:`RigEmulator` opens two pseudo-terminals and serves, on one, the
pressure controller (:class:`softarm.emulator.pressure_device.PressureDevice`, the
reference state machine of the pressure protocol, with its own watchdog) and,
on the other, the NDI Aurora (:class:`softarm.emulator.ndi_device.AuroraDevice`,
40 Hz frames in the NDI protocol). Between them runs the committed plant FMU
in real time: the chamber pressures the device holds are turned into a
bending moment through the same calibration model the host uses
(:func:`softarm.rig.actuation` inverse), the FMU is advanced to the wall
clock, and its tip angle (plus Gaussian noise, 0.005 rad per axis by default,
the Aurora's specified orientation accuracy; ``--paper-noise`` for the
paper's 0.035 rad) is what the tracker reports, as a sensor orientation
relative to a fixed, non-trivial rest pose.

One thread does everything, in a loop paced by the physics step (1 ms by
default): read what the host wrote, let the devices answer, run the
watchdog, advance the FMU to the wall clock, and sleep in ``select`` until the
next step or the next byte. Faults are injected on schedule from a
:class:`~softarm.emulator.faults.FaultPlan`; every vent (commanded or by
the watchdog) and every injected fault goes to the
:class:`~softarm.emulator.faults.EventLog`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Callable, List, Optional, Sequence

from softarm.errors import EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE, exit_codes_epilog
from softarm.emulator.faults import PORT_NAMES, EventLog, FaultPlan
from softarm.emulator.pty_port import PtyPort

__all__ = ["EmulatorOptions", "EmulatorPorts", "RigEmulator", "build_parser", "main"]


DESCHEDULED_S = 0.02
"""A gap between two service rounds longer than this [s] is logged as ``descheduled``: a round
takes about a physics step (1 ms), and 20 ms is the host's default ``limits.ack_timeout``, so a
pause this long can by itself make the host report a missing acknowledgement."""


@dataclass(frozen=True)
class EmulatorPorts:
    """Where the host finds the emulated devices (pyserial URLs)."""

    pressure_port: str
    tracker_port: str

    def as_dict(self) -> dict:
        """``{"pressure_port": ..., "tracker_port": ...}``."""
        return {"pressure_port": self.pressure_port, "tracker_port": self.tracker_port}


@dataclass(frozen=True)
class EmulatorOptions:
    """Everything the emulator needs besides the rig configuration.

    Attributes
    ----------
    noise_rad
        Standard deviation of the tracker angle noise [rad].
    seed
        Seed of the noise generator.
    physics_step
        FMU communication step [s]; the emulator advances the FMU to the wall
        clock in steps of this size.
    fmi_version
        Which committed plant FMU to run.
    faults
        When to inject which fault.
    pressure_sensors
        The emulated board has pressure sensors: regulators with a first-order
        response (:data:`REGULATOR_TIME_CONSTANT`) whose outputs it measures
        and reports in every ACK (``ACK_MEASURED``); the physics gets the
        regulators' outputs.
    pressure_firmware
        ``"python"``: the reference device (``PressureDevice``) answers on the
        pressure port; ``"native"``: the reference firmware's C core
        (``firmware/``, built with the host's C compiler) does.
    """

    noise_rad: float = 0.005
    seed: int = 0
    physics_step: float = 1e-3
    fmi_version: int = 2
    faults: FaultPlan = field(default_factory=FaultPlan)
    plant: dict = field(default_factory=dict)
    """FMU parameter overrides of the emulated arm (e.g. from an identified.toml)."""
    pressure_firmware: str = "python"
    pressure_sensors: bool = False

    def problems(self) -> List[str]:
        """Every invalid option (empty when valid)."""
        found = list(self.faults.problems())
        if self.pressure_firmware not in ("python", "native"):
            found.append(f"pressure_firmware must be 'python' or 'native', not {self.pressure_firmware!r}")
        if not (isinstance(self.noise_rad, (int, float)) and 0 <= self.noise_rad < 1):
            found.append(f"noise_rad must be in [0, 1) rad, not {self.noise_rad!r}")
        if not (isinstance(self.physics_step, (int, float)) and 1e-5 <= self.physics_step <= 0.01):
            found.append(f"physics_step must be in [1e-5, 0.01] s, not {self.physics_step!r}")
        if self.fmi_version not in (2, 3):
            found.append(f"fmi_version must be 2 or 3, not {self.fmi_version!r}")
        return found


REGULATOR_TIME_CONSTANT = 0.03
"""Time constant of the emulated regulators' first-order response [s] (with ``pressure_sensors``)."""


class Regulators:
    """Three proportional regulators with a first-order response, as measured by the board's sensors."""

    def __init__(self, time_constant: float = REGULATOR_TIME_CONSTANT):
        self.time_constant = time_constant
        self.actual = [0.0, 0.0, 0.0]
        """Chamber pressures [mbar]."""
        self.stuck = [False, False, False]
        self._at: Optional[float] = None

    def update(self, now: float, setpoints_mbar) -> None:
        """Advance to ``now`` [s] towards the setpoints [mbar] (a vent is immediate)."""
        dt = 0.0 if self._at is None else max(0.0, now - self._at)
        self._at = now
        decay = math.exp(-dt / self.time_constant)
        vented = not any(setpoints_mbar)  # the vent valves open: every chamber empties at once
        for ch, target in enumerate(setpoints_mbar):
            if vented:
                self.actual[ch] = 0.0
            elif not self.stuck[ch]:
                self.actual[ch] = target + (self.actual[ch] - target) * decay

    def measured_mbar(self, now: float):
        """What the sensors read [mbar]."""
        return tuple(int(round(v)) for v in self.actual)

    @property
    def actual_bar(self):
        return tuple(v / 1000.0 for v in self.actual)


REST_POSE = (0.8660254037844387, 0.0, 0.5, 0.0)
"""Sensor orientation of the emulated arm at rest: 60 degrees about the
tracker's y axis, so the host's rest-pose capture is really exercised."""
TRACKER_POSITION_MM = (12.0, -30.0, -180.0)
"""Emulated sensor position in the field generator's frame [mm]."""


class RigEmulator:
    """The rig behind two pseudo-terminals, with the plant FMU as its physics.

    Parameters
    ----------
    config : softarm.rig.config.RigConfig
        The rig configuration: calibration (moment gain, offsets, plane and
        chamber angles), ``limits.p_max`` and ``limits.watchdog_timeout``
        (the device's), and the tracker rate. The host must use the same
        calibration for the emulated moment to match the commanded one.
    options : EmulatorOptions
        Noise, physics step, FMU version and fault plan.
    physics : callable, optional
        Factory returning a :class:`~softarm.plants.base.Plant` with
        ``step_size == options.physics_step`` (default: the committed plant
        FMU through :class:`softarm.plants.fmu.FmuPlant`). Tests pass a
        plant double here.
    event_stream : text file, optional
        Every event is also written there as one JSON line.
    clock : callable
        Monotonic clock [s] (``time.monotonic``).

    Raises
    ------
    ValueError
        Listing every bad option; nothing is opened.
    """

    def __init__(self, config, options: EmulatorOptions = EmulatorOptions(),
                 physics: Optional[Callable[[], object]] = None, event_stream=None,
                 clock: Callable[[], float] = time.monotonic):
        from softarm.rig.actuation import ChamberGeometry

        problems = options.problems()
        if problems:
            raise ValueError("rig emulator: " + "; ".join(problems))
        self.config = config
        self.options = options
        self.geometry = ChamberGeometry.from_config(config)
        self.phi = math.radians(config.calibration.plane_angle_deg)
        self.events = EventLog(event_stream)
        self._physics_factory = physics or self._fmu_physics
        self._clock = clock
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self._ports: dict = {}
        self._pressure = None
        self._regulators: Optional[Regulators] = None
        self._tracker = None
        self._physics = None
        self._t0 = 0.0
        self._steps = 0
        self._fault_pending = dict(options.faults.active())
        self._stalled = False
        self._vents_seen = 0
        self.q = 0.0
        """Latest true tip angle of the physics [rad]."""
        self.moment = 0.0
        """Moment currently applied to the physics [N m]."""
        self.error: Optional[str] = None
        """Why the serving loop stopped early, if it did."""

    # -- life cycle ---------------------------------------------------
    def _fmu_physics(self):
        from softarm.paths import plant_fmu
        from softarm.plants.fmu import FmuPlant

        return FmuPlant(plant_fmu(self.options.fmi_version), step_size=self.options.physics_step,
                        instance_name="rig_emulator", parameters=self.options.plant)

    def open(self) -> EmulatorPorts:
        """Create the devices and pseudo-terminals and start the physics at rest."""
        from softarm.emulator.pressure_device import PressureDevice

        if self._ports:
            raise RuntimeError("rig emulator is already open")
        limits = self.config.limits
        sensors = None
        if self.options.pressure_sensors:
            self._regulators = Regulators()
            sensors = self._regulators.measured_mbar
        if self.options.pressure_firmware == "native":
            from softarm.emulator.native_firmware import NativePressureDevice

            # The reference firmware's C core answers; its regulator outputs drive the physics.
            self._pressure = NativePressureDevice(p_max=limits.p_max, watchdog_timeout=limits.watchdog_timeout,
                                                  sensors=sensors)
        else:
            self._pressure = PressureDevice(p_max=limits.p_max, watchdog_timeout=limits.watchdog_timeout,
                                            sensors=sensors)
        self._tracker = self._make_tracker()
        self._physics = self._physics_factory()
        if abs(self._physics.step_size - self.options.physics_step) > 1e-12:
            raise ValueError(f"physics step_size {self._physics.step_size} differs from "
                             f"options.physics_step {self.options.physics_step}")
        sample = self._physics.start(0.0)
        self.q = sample.q
        self._ports = {name: PtyPort(name) for name in PORT_NAMES}
        self._t0 = self._clock()
        self._steps = 0
        self._update_tracker(0.0)
        self.events.add("serving", 0.0, json.dumps(self.ports.as_dict()), monotonic=self._t0)
        return self.ports

    @property
    def ports(self) -> EmulatorPorts:
        """The pseudo-terminal names (after :meth:`open`)."""
        return EmulatorPorts(self._ports["pressure"].name, self._ports["tracker"].name)

    @property
    def pressures(self):
        """Chamber pressures the emulated regulators hold [bar]."""
        return self._pressure.pressures

    def now(self) -> float:
        """Emulator time [s] since :meth:`open`."""
        return self._clock() - self._t0

    def start(self) -> EmulatorPorts:
        """:meth:`open`, then serve in a background thread until :meth:`stop`."""
        ports = self.open()
        self._thread = threading.Thread(target=self.serve, name="rig-emulator", daemon=True)
        self._thread.start()
        return ports

    def stop(self) -> None:
        """Stop serving, vent, close the ports and the physics. Safe twice."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None
        self.close()

    def close(self) -> None:
        """Vent the emulated chambers and release everything. Safe twice."""
        if self._pressure is not None and not self._pressure.vented:
            self._pressure.setpoints_mbar = (0, 0, 0)
            self.events.add("vent", self.now(), "emulator_exit")
        for port in self._ports.values():
            port.close()
        if self._physics is not None:
            try:
                self._physics.stop()
            finally:
                self._physics = None
                self.events.add("stopped", self.now())

    def __enter__(self) -> "RigEmulator":
        self.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.stop()

    # -- serving ------------------------------------------------------
    def serve(self, stop: Optional[threading.Event] = None, parent_pid: Optional[int] = None) -> None:
        """Serve both devices and run the physics until ``stop`` (or :meth:`stop`) is set.

        With ``parent_pid``, also stop when that process is gone (the emulator
        was re-parented), so a host killed with SIGKILL leaves no emulator behind.
        """
        stop = stop or self._stop
        step = self.options.physics_step
        next_parent_check = 0.0
        last_round = self._clock()
        try:
            while not (stop.is_set() or self._stop.is_set()):
                now = self._clock()
                if now - last_round > DESCHEDULED_S:
                    # The process itself did not run (a round takes about one physics
                    # step): logged, so a fault it causes is not taken for the host's.
                    self.events.add("descheduled", now - self._t0,
                                    f"{(now - last_round) * 1e3:.0f} ms between service rounds")
                last_round = now
                if parent_pid is not None and now >= next_parent_check:
                    next_parent_check = now + 0.2
                    if os.getppid() != parent_pid:
                        self.events.add("parent_gone", now - self._t0, str(parent_pid))
                        break
                t = now - self._t0
                self._inject_due_faults(t)
                self._serve_pressure(now, t)
                self._serve_tracker(now, t)
                self._advance_physics(t)
                open_fds = [p.fileno() for p in self._ports.values() if not p.closed]
                wait = max(0.0, self._t0 + (self._steps + 1) * step - self._clock())
                if open_fds:
                    select.select(open_fds, [], [], wait)
                else:
                    time.sleep(wait)
        except Exception as exc:  # noqa: BLE001 -- recorded, then the emulator vents and closes
            self.error = f"{type(exc).__name__}: {exc}"
            self.events.add("error", self.now(), self.error)
            raise
        finally:
            self.close()

    def _serve_pressure(self, now: float, t: float) -> None:
        port = self._ports["pressure"]
        data = port.read()
        if self._regulators is not None:
            self._regulators.update(now, self._pressure.setpoints_mbar)
        reply = self._pressure.receive(data, now) if data else self._pressure.tick(now)
        if self._regulators is not None:
            self._regulators.update(now, self._pressure.setpoints_mbar)
        if reply and not self._stalled:
            port.write(reply)
        self._log_new_vents()

    def _log_new_vents(self) -> None:
        vents = self._pressure.vent_events
        for event in vents[self._vents_seen:]:
            reason = getattr(event.reason, "name", str(event.reason)).lower()
            self.events.add("vent", event.t - self._t0, reason, monotonic=event.t)
        self._vents_seen = len(vents)

    def _advance_physics(self, t: float) -> None:
        physics = self._physics
        if physics is None:
            return
        due = int(t / self.options.physics_step)
        if due <= self._steps:
            return
        pressures = self._pressure.pressures if self._regulators is None else self._regulators.actual_bar
        self.moment = self.geometry.moment(pressures)
        while self._steps < due:
            physics.apply(self.moment)
            sample = physics.advance()
            self._steps += 1
        self.q = sample.q
        self._update_tracker(t)

    # -- faults -------------------------------------------------------
    def _inject_due_faults(self, t: float) -> None:
        if not self._fault_pending:
            return
        for name, start in list(self._fault_pending.items()):
            if t >= start:
                del self._fault_pending[name]
                self._inject(name)
                self.events.add("fault", t, name)

    def _inject(self, name: str) -> None:
        if name == "stall_after":
            self._stalled = True
        elif name == "corrupt_pressure_after":
            self._pressure.faults.corrupt_replies = -1
        elif name == "stuck_regulator_after":
            if self._regulators is not None:
                self._regulators.stuck[0] = True
        elif name == "close_port_after":
            port = self._ports[self.options.faults.close_port]
            port.close()
            self.events.add("port_closed", self.now(), port.label)
        else:
            self._inject_tracker_fault(name)

    # -- tracker side -------------------------------------------------
    def _make_tracker(self):
        from softarm.emulator.ndi_device import AuroraDevice

        return AuroraDevice(noise_rad=self.options.noise_rad, seed=self.options.seed,
                            frame_rate=self.config.rates.tracker_hz)

    def _update_tracker(self, t: float) -> None:
        from softarm.rig.orientation import sensor_quaternion

        self._tracker.set_pose(sensor_quaternion(self.q, self.phi, REST_POSE), TRACKER_POSITION_MM)
        # Latch frames on their boundaries even when the host polls late.
        self._tracker.frame_number(t)

    def _serve_tracker(self, now: float, t: float) -> None:
        port = self._ports["tracker"]
        data = port.read()
        if not data:
            return
        reply = self._tracker.feed(data, t)
        if reply and not self._stalled:
            port.write(reply)

    def _inject_tracker_fault(self, name: str) -> None:
        faults = self._tracker.faults
        if name == "drop_tracker_frames_after":
            faults.drop_probability = 1.0
        elif name == "corrupt_tracker_after":
            faults.corrupt_probability = 1.0
        elif name == "sensor_missing_after":
            faults.missing = True
        else:  # pragma: no cover - FaultPlan has no other fields
            raise ValueError(f"unknown fault {name!r}")


# -- command line -----------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    """Command-line interface of ``scripts/rig_emulator.py``."""
    from softarm.rig.config import EmulatorConfig

    parser = argparse.ArgumentParser(
        prog="rig_emulator.py",
        description="Emulate the rig on two pseudo-terminals: the pressure controller "
                    "(pressure protocol, with its watchdog) and the NDI Aurora (40 Hz frames), "
                    "with the committed plant FMU as the physics, in real time. Serves until "
                    "SIGINT/SIGTERM.",
        epilog=exit_codes_epilog((EXIT_OK, EXIT_RUN_FAILED, EXIT_USAGE)))
    parser.add_argument("--json", action="store_true",
                        help='first stdout line: {"pressure_port": ..., "tracker_port": ...}')
    parser.add_argument("--config", metavar="RIG_TOML",
                        help="rig configuration: calibration, limits and rates the emulated rig "
                             "follows (the host must use the same file); ports are ignored")
    noise = parser.add_mutually_exclusive_group()
    noise.add_argument("--noise-rad", type=float, metavar="RAD",
                       help="tracker orientation noise, standard deviation per axis (default "
                            f"emulator.noise_rad, {EmulatorConfig().noise_rad:g}: the Aurora's orientation accuracy)")
    noise.add_argument("--paper-noise", action="store_const", dest="noise_rad", const=PAPER_NOISE_RAD,
                       help=f"the pessimistic case: {PAPER_NOISE_RAD:g} rad, the accuracy the paper quotes")
    parser.add_argument("--seed", type=int, help="noise seed (default emulator.seed)")
    parser.add_argument("--pressure-sensors", action="store_true",
                        help="the emulated board measures its chamber pressures (first-order regulators, "
                             "30 ms) and reports them in every ACK (ACK_MEASURED)")
    parser.add_argument("--pressure-firmware", choices=("python", "native"), default="python",
                        help="what answers on the pressure port: the Python reference device (default) "
                             "or the reference firmware's C core (firmware/, compiled with gcc)")
    parser.add_argument("--fmi-version", type=int, choices=(2, 3),
                        help="which committed plant FMU runs the physics (default emulator.fmi_version)")
    parser.add_argument("--plant-file", metavar="PARAMS.toml",
                        help="plant parameters of the emulated arm (a parameter file, "
                             "docs/identification.md); the committed FMU's start values by default")
    parser.add_argument("--physics-step", type=float, default=1e-3, metavar="S",
                        help="FMU communication step [s] (default 0.001)")
    parser.add_argument("--realtime", action="store_true",
                        help="serve under SCHED_FIFO (needs root or CAP_SYS_NICE; warns otherwise)")
    parser.add_argument("--exit-with-parent", action="store_true",
                        help="stop when the process that started the emulator is gone")
    parser.add_argument("--events", metavar="PATH",
                        help="append every event (faults injected, vents and why) to PATH as JSON lines")
    faults = parser.add_argument_group("fault injection (times in s after the emulator starts serving)")
    faults.add_argument("--drop-tracker-frames-after", type=float, metavar="S",
                        help="the tracker stops producing new frames (frame number frozen)")
    faults.add_argument("--corrupt-tracker-after", type=float, metavar="S",
                        help="every tracker reply has one byte flipped")
    faults.add_argument("--corrupt-pressure-after", type=float, metavar="S",
                        help="every pressure-controller reply has one byte flipped")
    faults.add_argument("--stall-after", type=float, metavar="S",
                        help="both devices stop answering (commands received are still applied)")
    faults.add_argument("--close-port-after", type=float, metavar="S",
                        help="close the port named by --close-port (the device vanishes)")
    faults.add_argument("--close-port", choices=PORT_NAMES, default="tracker",
                        help="which port --close-port-after closes (default tracker)")
    faults.add_argument("--sensor-missing-after", type=float, metavar="S",
                        help="the tracker reports the sensor missing")
    faults.add_argument("--stuck-regulator-after", type=float, metavar="S",
                        help="chamber 1's regulator holds its pressure from then on (with --pressure-sensors "
                             "the host sees the measured pressure leave the commanded one)")
    return parser


PAPER_NOISE_RAD = 0.035
"""Orientation accuracy the paper quotes for its tracker set-up [rad]."""

EMULATED_PORTS = {"ports.pressure_port": "emulator", "ports.tracker_port": "emulator"}
"""The emulator ignores the configured ports (it creates its own)."""


def options_from_args(args: argparse.Namespace, config) -> EmulatorOptions:
    """Emulator options from the command line, defaulting to ``config.emulator``."""
    plan = FaultPlan(
        drop_tracker_frames_after=args.drop_tracker_frames_after,
        corrupt_tracker_after=args.corrupt_tracker_after,
        corrupt_pressure_after=args.corrupt_pressure_after,
        stall_after=args.stall_after,
        close_port_after=args.close_port_after,
        close_port=args.close_port,
        sensor_missing_after=args.sensor_missing_after,
        stuck_regulator_after=args.stuck_regulator_after)
    emu = config.emulator
    return EmulatorOptions(
        noise_rad=emu.noise_rad if args.noise_rad is None else args.noise_rad,
        seed=emu.seed if args.seed is None else args.seed,
        physics_step=args.physics_step,
        fmi_version=emu.fmi_version if args.fmi_version is None else args.fmi_version,
        faults=plan, plant=_plant_file(args.plant_file), pressure_firmware=args.pressure_firmware,
        pressure_sensors=args.pressure_sensors)


def _plant_file(path) -> dict:
    if path is None:
        return {}
    from softarm.identification.params_file import load_parameter_file

    return load_parameter_file(path)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Run the emulator until SIGINT/SIGTERM; return the exit code (2 for bad usage)."""
    from softarm.rig.config import ConfigError, load_config

    args = build_parser().parse_args(argv)
    try:
        config = load_config(args.config, EMULATED_PORTS)
        options = options_from_args(args, config)
        event_stream = open(args.events, "a", encoding="utf-8") if args.events else None
        emulator = RigEmulator(config, options, event_stream=event_stream)
    except (ConfigError, ValueError, OSError) as exc:
        print(f"rig_emulator: error: {exc}", file=sys.stderr)
        return 2
    if args.realtime:
        from softarm.rig.realtime import enable_realtime

        why_not = enable_realtime()
        if why_not:
            print(f"rig_emulator: warning: --realtime: {why_not}", file=sys.stderr)
    stop = threading.Event()

    def request_stop(signum, frame):
        stop.set()

    previous = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        ports = emulator.open()
        if args.json:
            print(json.dumps(ports.as_dict()), flush=True)
        else:
            print(f"pressure controller on {ports.pressure_port}\nNDI Aurora on {ports.tracker_port}\n"
                  "serving; Ctrl-C to stop", flush=True)
        from softarm.rig.realtime import frozen_heap

        with frozen_heap():  # its replies and frames are as time-critical as the host's loop
            emulator.serve(stop, parent_pid=os.getppid() if args.exit_with_parent else None)
    except Exception as exc:  # noqa: BLE001 -- reported, exit code says it failed
        print(f"rig_emulator: error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    finally:
        emulator.close()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if event_stream is not None:
            event_stream.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
