"""Rig configuration: one TOML file, checked completely before any port opens.

``load_config(path, overrides)`` reads the file (``configs/rig.example.toml``
documents every key), applies command-line overrides, validates everything
and returns a frozen :class:`RigConfig`; on any problem it raises
:class:`ConfigError` listing all of them, each with its location
(``"limits.p_max"``) and what to fix. Nothing here touches a port.
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, NamedTuple, Optional, Tuple, Union

P_MAX_HARDWARE = 2.5
"""Rating of the regulators and chambers [bar]; no configuration may exceed it."""


class ConfigProblem(NamedTuple):
    """One thing wrong with the configuration."""

    location: str
    """Dotted key, e.g. ``"limits.p_max"`` (a section name for a whole section)."""
    message: str
    """What is wrong and what to write instead."""

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"


class ConfigError(ValueError):
    """The configuration has problems; ``problems`` lists every one of them."""

    def __init__(self, problems: List[ConfigProblem], source: str = "rig configuration"):
        self.problems = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{source} has {len(self.problems)} problem(s):\n{lines}")


@dataclass(frozen=True)
class PortsConfig:
    """Serial ports, as pyserial URLs (``/dev/ttyACM0``, ``socket://h:p``, ``loop://``)."""

    pressure_port: str
    tracker_port: str
    pressure_baud: int = 115200
    tracker_baud: int = 115200
    """Baud rate the tracker is switched to after the 9600-baud reset (NDI COMM)."""
    pressure_ack_mode: str = "pipelined"
    """``"sync"``: each setpoint waits for its ACK; ``"pipelined"``: the ACK of
    one setpoint is checked when the next is sent (no waiting in the loop)."""


@dataclass(frozen=True)
class CalibrationConfig:
    """Moment-to-pressure calibration and the bending plane."""

    moment_gain: float = 2.0e-3
    """Bending moment per bar of effective chamber pressure [N m/bar]."""
    offsets: Tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Per-chamber pressure that produces no moment yet (dead band) [bar]."""
    plane_angle_deg: float = 0.0
    """Bending plane angle phi, from chamber 1 towards chamber 2 [deg]."""
    chamber_angles_deg: Tuple[float, float, float] = (0.0, 120.0, 240.0)
    """Directions in which each chamber bends the arm [deg]."""
    rest_pose_samples: int = 40
    """Tracker frames averaged to capture the rest pose at start-up."""
    rest_pose_max_spread: float = 0.02
    """Largest deviation of a frame from their mean accepted as 'at rest', beyond six
    times the tracker noise measured from those frames [rad]."""
    rest_pose_max_drift: float = 0.005
    """Largest change of the mean orientation between the first and the second half of
    those frames, beyond six times what the measured noise alone gives [rad]."""


@dataclass(frozen=True)
class LimitsConfig:
    """Safety limits; exceeding any of them is a fault that vents the chambers."""

    p_max: float = 2.0
    """Highest pressure ever commanded [bar], at most 2.5."""
    slew_rate: float = 20.0
    """Largest pressure change per chamber [bar/s]."""
    angle_min: float = -1.2
    """Lowest acceptable tip angle [rad]."""
    angle_max: float = 1.2
    """Highest acceptable tip angle [rad]."""
    max_stale_frames: int = 3
    """Tracker frames in a row that may be missing or repeated before a fault."""
    heartbeat_period: float = 0.02
    """Host heartbeat period when no setpoint is sent [s]."""
    watchdog_timeout: float = 0.1
    """Device vents when it hears nothing valid for this long [s]."""
    ack_timeout: float = 0.02
    """How long the host waits for the device's acknowledgement [s]; with
    ``ports.pressure_ack_mode = "sync"`` it must be below the control period."""
    pressure_band: float = 0.2
    """Devices with pressure sensors: largest accepted difference between a chamber's
    measured and commanded pressure [bar] ..."""
    pressure_band_time: float = 0.25
    """... for longer than this [s] it is a fault (a stuck regulator, a leak)."""


@dataclass(frozen=True)
class RatesConfig:
    """Loop rates."""

    control_hz: float = 100.0
    """Control loop rate [Hz]."""
    tracker_hz: float = 40.0
    """Tracker frame rate [Hz] (the Aurora runs at 40 Hz)."""


@dataclass(frozen=True)
class FilterConfig:
    """Velocity estimator from the tracker angle (see ``softarm.rig.velocity``)."""

    kind: str = "alpha_beta"
    """``"alpha_beta"`` or ``"kalman"``."""
    alpha: float = 0.5
    """Alpha-beta position gain per tracker frame (0 < alpha <= 1)."""
    beta: float = 0.1
    """Alpha-beta velocity gain per tracker frame (0 < beta <= 2)."""
    accel_noise: float = 50.0
    """Kalman: white-acceleration spectral density [rad^2/s^3]."""
    measurement_noise: float = 0.035
    """Kalman: standard deviation of one angle frame [rad]."""


@dataclass(frozen=True)
class TrackerConfig:
    """NDI Aurora options."""

    backend: str = "auto"
    """``"ndicapi"`` (NDI's own C library, for device paths), ``"pyserial"``
    (the project's NDI subset, any pyserial URL) or ``"auto"``: ndicapi for a
    device path when it is installed, pyserial otherwise."""
    port_handle: int = 0
    """Port handle to use; 0 takes the first enabled one."""
    rom_path: str = ""
    """SROM file for a passive tool; empty for wired Aurora sensors."""


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of the controllers on the rig (the co-simulation classes, unchanged)."""

    observer_Kc: float = 80.0
    """Observer-based controller (eq. 11): tracking gain Kc [1/s] (paper: 80)."""
    observer_lambda: float = 12.0
    """Observer-based controller: sliding-surface slope lambda [1/s] (paper: 12)."""
    observer_Lobs: float = 3000.0
    """I&I observer gain Lobs (paper: 3000)."""
    adaptive_F: float = 5e-5
    """Adaptive controller (eq. 33): feedback gain F [N m s/rad]. The paper's
    simulation value 1.5e-4 gives F/M ~ 160 1/s, too fast for 40 Hz tracker
    frames and the velocity estimator's lag: the loop goes unstable on the
    emulated rig chain, while 5e-5 tracks (see docs/hil.md)."""
    adaptive_lambda: float = 7.0
    """Adaptive controller: lambda_a [1/s] (paper: 7)."""
    adaptive_gamma: str = "experiment"
    """Adaptation gain preset: ``"experiment"`` = diag(10000, 1000, 100, 10, 10, 10)
    (the paper's rig tuning) or ``"simulation"`` = 200 I."""


@dataclass(frozen=True)
class EmulatorConfig:
    """Rig emulator options (ignored on the real rig)."""

    noise_rad: float = 0.005
    """Standard deviation of the emulated tracker orientation noise per axis [rad]: the
    Aurora's specified orientation accuracy (a fraction of a degree RMS, about 0.005 rad;
    its frame-to-frame jitter is lower still). The paper's 0.035 rad is the pessimistic
    case (``rig_emulator.py --paper-noise``)."""
    seed: int = 0
    """Random seed of that noise."""
    fmi_version: int = 2
    """Which committed plant FMU to run (2 or 3)."""


@dataclass(frozen=True)
class RigConfig:
    """The whole rig configuration (every section frozen)."""

    ports: PortsConfig
    calibration: CalibrationConfig = CalibrationConfig()
    limits: LimitsConfig = LimitsConfig()
    rates: RatesConfig = RatesConfig()
    filter: FilterConfig = FilterConfig()
    tracker: TrackerConfig = TrackerConfig()
    controller: ControllerConfig = ControllerConfig()
    emulator: EmulatorConfig = EmulatorConfig()

    @property
    def control_period(self) -> float:
        """Control period [s]."""
        return 1.0 / self.rates.control_hz

    def to_dict(self) -> Dict[str, Dict[str, Any]]:
        """Plain nested dict (for JSON metadata and for re-validation)."""
        return dataclasses.asdict(self)


_SECTIONS = {
    "ports": PortsConfig,
    "calibration": CalibrationConfig,
    "limits": LimitsConfig,
    "rates": RatesConfig,
    "filter": FilterConfig,
    "tracker": TrackerConfig,
    "controller": ControllerConfig,
    "emulator": EmulatorConfig,
}
_REQUIRED = {("ports", "pressure_port"), ("ports", "tracker_port")}


class _Checker:
    """Collects problems while reading typed values out of the raw data."""

    def __init__(self) -> None:
        self.problems: List[ConfigProblem] = []

    def add(self, location: str, message: str) -> None:
        self.problems.append(ConfigProblem(location, message))

    def number(self, loc: str, value: Any, lo: float = -math.inf, hi: float = math.inf,
               lo_open: bool = False, hi_open: bool = False, unit: str = "") -> Optional[float]:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.add(loc, f"must be a number{_unit(unit)}, not {value!r}")
            return None
        value = float(value)
        if not math.isfinite(value):
            self.add(loc, f"must be finite, not {value!r}")
            return None
        below = value <= lo if lo_open else value < lo
        above = value >= hi if hi_open else value > hi
        if (below or above) and math.isinf(hi):
            self.add(loc, f"must be {'>' if lo_open else '>='} {_fmt(lo)}{_unit(unit)}, not {_fmt(value)}")
            return None
        if below or above:
            left = "(" if lo_open else "["
            right = ")" if hi_open else "]"
            self.add(loc, f"must be in {left}{_fmt(lo)}, {_fmt(hi)}{right}{_unit(unit)}, not {_fmt(value)}")
            return None
        return value

    def integer(self, loc: str, value: Any, lo: int, hi: Optional[int] = None) -> Optional[int]:
        if isinstance(value, bool) or not isinstance(value, int):
            self.add(loc, f"must be an integer, not {value!r}")
            return None
        if value < lo or (hi is not None and value > hi):
            span = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            self.add(loc, f"must be {span}, not {value}")
            return None
        return value

    def text(self, loc: str, value: Any, choices: Optional[Tuple[str, ...]] = None,
             allow_empty: bool = True) -> Optional[str]:
        if not isinstance(value, str):
            self.add(loc, f"must be a string, not {value!r}")
            return None
        if not allow_empty and not value.strip():
            self.add(loc, "must not be empty (a pyserial URL such as /dev/ttyACM0 or socket://host:port)")
            return None
        if choices is not None and value not in choices:
            self.add(loc, f"must be one of {', '.join(repr(c) for c in choices)}, not {value!r}")
            return None
        return value

    def triple(self, loc: str, value: Any, lo: float, hi: float, unit: str) -> Optional[Tuple[float, ...]]:
        if not isinstance(value, (list, tuple)) or len(value) != 3:
            self.add(loc, f"must be a list of 3 numbers (one per chamber){_unit(unit)}, not {value!r}")
            return None
        items = [self.number(f"{loc}[{i}]", v, lo, hi, hi_open=True, unit=unit) for i, v in enumerate(value)]
        return None if any(v is None for v in items) else tuple(items)


def _fmt(value: float) -> str:
    return f"{value:g}"


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


def _merge_defaults(data: Mapping[str, Any], check: _Checker) -> Dict[str, Dict[str, Any]]:
    """Defaults overlaid with ``data``; unknown sections and keys are reported."""
    merged: Dict[str, Dict[str, Any]] = {}
    for name, cls in _SECTIONS.items():
        merged[name] = {f.name: f.default for f in dataclasses.fields(cls)
                        if f.default is not dataclasses.MISSING}
    if not isinstance(data, Mapping):
        check.add("<root>", f"must be a table of sections, not {type(data).__name__}")
        return merged
    for section, table in data.items():
        if section not in _SECTIONS:
            close = difflib.get_close_matches(str(section), _SECTIONS, n=1)
            hint = f"did you mean [{close[0]}]? " if close else ""
            check.add(section, f"unknown section; {hint}known sections: {', '.join(_SECTIONS)}")
            continue
        if not isinstance(table, Mapping):
            check.add(section, f"must be a table ([{section}]), not {table!r}")
            continue
        known = {f.name for f in dataclasses.fields(_SECTIONS[section])}
        for key, value in table.items():
            if key not in known:
                close = difflib.get_close_matches(str(key), known, n=1)
                hint = f"did you mean {close[0]!r}? " if close else ""
                check.add(f"{section}.{key}", f"unknown key; {hint}known keys of [{section}]: "
                                              f"{', '.join(sorted(known))}")
            else:
                merged[section][key] = value
    for section, key in sorted(_REQUIRED):
        if key not in merged[section]:
            check.add(f"{section}.{key}", "is required (a pyserial URL such as /dev/ttyACM0 or socket://host:port)")
    return merged


def _check_sections(raw: Dict[str, Dict[str, Any]], c: _Checker) -> Dict[str, Dict[str, Any]]:
    """Typed values per section (None where a value is bad)."""
    ports, cal, lim, rates, filt, trk, ctl, emu = (raw[s] for s in _SECTIONS)
    out = {
        "ports": dict(
            pressure_port=c.text("ports.pressure_port", ports.get("pressure_port", ""), allow_empty=False)
            if "pressure_port" in ports else None,
            tracker_port=c.text("ports.tracker_port", ports.get("tracker_port", ""), allow_empty=False)
            if "tracker_port" in ports else None,
            pressure_baud=c.integer("ports.pressure_baud", ports["pressure_baud"], 1200, 4_000_000),
            tracker_baud=c.integer("ports.tracker_baud", ports["tracker_baud"], 1200, 4_000_000),
            pressure_ack_mode=c.text("ports.pressure_ack_mode", ports["pressure_ack_mode"],
                                     ("sync", "pipelined")),
        ),
        "calibration": dict(
            moment_gain=c.number("calibration.moment_gain", cal["moment_gain"], 0.0, 1.0, lo_open=True,
                                 unit="N m/bar"),
            offsets=c.triple("calibration.offsets", cal["offsets"], 0.0, P_MAX_HARDWARE, "bar"),
            plane_angle_deg=c.number("calibration.plane_angle_deg", cal["plane_angle_deg"], -360.0, 360.0,
                                     unit="deg"),
            chamber_angles_deg=c.triple("calibration.chamber_angles_deg", cal["chamber_angles_deg"],
                                        -360.0, 360.0, "deg"),
            rest_pose_samples=c.integer("calibration.rest_pose_samples", cal["rest_pose_samples"], 1, 10_000),
            rest_pose_max_spread=c.number("calibration.rest_pose_max_spread", cal["rest_pose_max_spread"],
                                          0.0, 0.5, lo_open=True, unit="rad"),
            rest_pose_max_drift=c.number("calibration.rest_pose_max_drift", cal["rest_pose_max_drift"],
                                         0.0, 0.5, unit="rad"),
        ),
        "limits": dict(
            p_max=_check_p_max(c, lim["p_max"]),
            slew_rate=c.number("limits.slew_rate", lim["slew_rate"], 0.0, 1000.0, lo_open=True, unit="bar/s"),
            angle_min=c.number("limits.angle_min", lim["angle_min"], -math.pi, math.pi, unit="rad"),
            angle_max=c.number("limits.angle_max", lim["angle_max"], -math.pi, math.pi, unit="rad"),
            max_stale_frames=c.integer("limits.max_stale_frames", lim["max_stale_frames"], 0, 1000),
            heartbeat_period=c.number("limits.heartbeat_period", lim["heartbeat_period"], 0.0, 1.0,
                                      lo_open=True, unit="s"),
            watchdog_timeout=c.number("limits.watchdog_timeout", lim["watchdog_timeout"], 0.0, 5.0,
                                      lo_open=True, unit="s"),
            ack_timeout=c.number("limits.ack_timeout", lim["ack_timeout"], 0.0, 1.0, lo_open=True, unit="s"),
            pressure_band=c.number("limits.pressure_band", lim["pressure_band"], 0.0, P_MAX_HARDWARE,
                                   lo_open=True, unit="bar"),
            pressure_band_time=c.number("limits.pressure_band_time", lim["pressure_band_time"], 0.0, 10.0,
                                        unit="s"),
        ),
        "rates": dict(
            control_hz=c.number("rates.control_hz", rates["control_hz"], 1.0, 2000.0, unit="Hz"),
            tracker_hz=c.number("rates.tracker_hz", rates["tracker_hz"], 1.0, 1000.0, unit="Hz"),
        ),
        "filter": dict(
            kind=c.text("filter.kind", filt["kind"], ("alpha_beta", "kalman")),
            alpha=c.number("filter.alpha", filt["alpha"], 0.0, 1.0, lo_open=True),
            beta=c.number("filter.beta", filt["beta"], 0.0, 2.0, lo_open=True),
            accel_noise=c.number("filter.accel_noise", filt["accel_noise"], 0.0, lo_open=True, unit="rad^2/s^3"),
            measurement_noise=c.number("filter.measurement_noise", filt["measurement_noise"], 0.0,
                                       lo_open=True, unit="rad"),
        ),
        "tracker": dict(
            backend=c.text("tracker.backend", trk["backend"], ("auto", "ndicapi", "pyserial")),
            port_handle=c.integer("tracker.port_handle", trk["port_handle"], 0, 255),
            rom_path=c.text("tracker.rom_path", trk["rom_path"]),
        ),
        "controller": dict(
            observer_Kc=c.number("controller.observer_Kc", ctl["observer_Kc"], 0.0, lo_open=True, unit="1/s"),
            observer_lambda=c.number("controller.observer_lambda", ctl["observer_lambda"], 0.0, lo_open=True,
                                     unit="1/s"),
            observer_Lobs=c.number("controller.observer_Lobs", ctl["observer_Lobs"], 0.0, lo_open=True),
            adaptive_F=c.number("controller.adaptive_F", ctl["adaptive_F"], 0.0, lo_open=True,
                                unit="N m s/rad"),
            adaptive_lambda=c.number("controller.adaptive_lambda", ctl["adaptive_lambda"], 0.0, lo_open=True,
                                     unit="1/s"),
            adaptive_gamma=c.text("controller.adaptive_gamma", ctl["adaptive_gamma"],
                                  ("experiment", "simulation")),
        ),
        "emulator": dict(
            noise_rad=c.number("emulator.noise_rad", emu["noise_rad"], 0.0, 1.0, unit="rad"),
            seed=c.integer("emulator.seed", emu["seed"], 0),
            fmi_version=c.integer("emulator.fmi_version", emu["fmi_version"], 2, 3),
        ),
    }
    return out


def _check_p_max(c: _Checker, value: Any) -> Optional[float]:
    p_max = c.number("limits.p_max", value, unit="bar")
    if p_max is None:
        return None
    if p_max > P_MAX_HARDWARE:
        c.add("limits.p_max", f"{_fmt(p_max)} bar is above the regulators' and chambers' rating of "
                              f"{_fmt(P_MAX_HARDWARE)} bar; set at most {_fmt(P_MAX_HARDWARE)}")
        return None
    if p_max <= 0.0:
        c.add("limits.p_max", f"must be positive, not {_fmt(p_max)} bar")
        return None
    return p_max


def _check_consistency(v: Dict[str, Dict[str, Any]], c: _Checker) -> None:
    """Relations between fields (only where both values are individually good)."""
    lim, cal, rates = v["limits"], v["calibration"], v["rates"]
    if lim["angle_min"] is not None and lim["angle_max"] is not None and lim["angle_min"] >= lim["angle_max"]:
        c.add("limits.angle_max", f"must be above limits.angle_min ({_fmt(lim['angle_min'])} rad), "
                                  f"not {_fmt(lim['angle_max'])}")
    if lim["p_max"] is not None and cal["offsets"] is not None:
        for i, offset in enumerate(cal["offsets"]):
            if offset >= lim["p_max"]:
                c.add(f"calibration.offsets[{i}]", f"{_fmt(offset)} bar leaves no pressure range below "
                                                   f"limits.p_max = {_fmt(lim['p_max'])} bar")
    if lim["heartbeat_period"] is not None and lim["watchdog_timeout"] is not None \
            and lim["heartbeat_period"] > 0.5 * lim["watchdog_timeout"]:
        c.add("limits.heartbeat_period", f"{_fmt(lim['heartbeat_period'])} s is more than half of "
                                         f"limits.watchdog_timeout ({_fmt(lim['watchdog_timeout'])} s): "
                                         "one lost heartbeat would trip the device")
    if lim["ack_timeout"] is not None and lim["watchdog_timeout"] is not None \
            and lim["ack_timeout"] >= lim["watchdog_timeout"]:
        c.add("limits.ack_timeout", f"{_fmt(lim['ack_timeout'])} s must be shorter than "
                                    f"limits.watchdog_timeout ({_fmt(lim['watchdog_timeout'])} s)")
    if rates["control_hz"] is not None:
        period = 1.0 / rates["control_hz"]
        if v["ports"]["pressure_ack_mode"] == "sync" and lim["ack_timeout"] is not None \
                and lim["ack_timeout"] >= period:
            c.add("limits.ack_timeout", f"{_fmt(lim['ack_timeout'])} s must be shorter than the control "
                                        f"period 1/rates.control_hz = {_fmt(period)} s with "
                                        "ports.pressure_ack_mode = 'sync' (or use 'pipelined')")
        if lim["watchdog_timeout"] is not None and lim["watchdog_timeout"] < 2.0 * period:
            c.add("limits.watchdog_timeout", f"{_fmt(lim['watchdog_timeout'])} s is shorter than two "
                                             f"control periods ({_fmt(2 * period)} s)")
        if rates["tracker_hz"] is not None and rates["tracker_hz"] > rates["control_hz"]:
            c.add("rates.tracker_hz", f"{_fmt(rates['tracker_hz'])} Hz is faster than rates.control_hz "
                                      f"({_fmt(rates['control_hz'])} Hz); frames would be dropped")
    angles = cal["chamber_angles_deg"]
    if angles is not None:
        ux = sum(math.cos(math.radians(a)) for a in angles)
        uy = sum(math.sin(math.radians(a)) for a in angles)
        if math.hypot(ux, uy) > 1e-6:
            c.add("calibration.chamber_angles_deg", f"{list(angles)} do not balance (their unit vectors "
                                                    "must sum to zero, e.g. [0, 120, 240]): equal pressure "
                                                    "on all chambers would bend the arm")


def validate_config(data: Mapping[str, Any]) -> List[ConfigProblem]:
    """Every problem of a raw configuration (parsed TOML, overrides applied).

    Parameters
    ----------
    data
        Nested mapping ``{section: {key: value}}``; missing keys take their
        defaults except the required ports.

    Returns
    -------
    list of ConfigProblem
        Empty when the configuration is good; otherwise all problems found,
        each with its dotted location.
    """
    problems, _ = _validate(data)
    return problems


def _validate(data: Mapping[str, Any]) -> Tuple[List[ConfigProblem], Optional[RigConfig]]:
    check = _Checker()
    raw = _merge_defaults(data, check)
    values = _check_sections(raw, check)
    _check_consistency(values, check)
    if check.problems:
        return check.problems, None
    sections = {name: _SECTIONS[name](**fields) for name, fields in values.items()}
    return [], RigConfig(**sections)


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any]) -> Dict[str, Any]:
    """A copy of ``data`` with ``overrides`` applied.

    Parameters
    ----------
    data
        Nested ``{section: {key: value}}``.
    overrides
        Flat ``{"section.key": value}`` (as from command-line flags), or
        ``{"section": {key: value}}`` merged into that section; a value of
        ``None`` means "not given" and is skipped.

    Returns
    -------
    dict
        The merged data; keys without a dot become top-level entries, so
        validation reports them as unknown sections.
    """
    merged = copy.deepcopy(dict(data))
    for dotted, value in overrides.items():
        if value is None:
            continue
        section, _, key = str(dotted).partition(".")
        if not key:
            if isinstance(value, Mapping) and isinstance(merged.get(section), dict):
                merged[section].update(value)  # a whole table: merge, keep the file's other keys
            else:
                merged[section] = copy.deepcopy(value)
            continue
        table = merged.setdefault(section, {})
        if isinstance(table, dict):
            table[key] = value
    return merged


def load_config(path: Union[str, Path, None] = None,
                overrides: Optional[Mapping[str, Any]] = None) -> RigConfig:
    """Read, override and validate a rig configuration; never opens a port.

    Parameters
    ----------
    path
        TOML file, or ``None`` to start from the defaults (the required ports
        must then come from ``overrides``).
    overrides
        Flat ``{"section.key": value}`` applied before validation, e.g.
        ``{"ports.pressure_port": "/dev/pts/3", "rates.control_hz": 200}``.

    Raises
    ------
    ConfigError
        Listing every problem found (TOML syntax, unknown keys, bad values).
    """
    source = "rig configuration" if path is None else f"rig configuration {path}"
    data: Dict[str, Any] = {}
    if path is not None:
        try:
            with open(path, "rb") as handle:
                data = tomllib.load(handle)
        except FileNotFoundError:
            raise ConfigError([ConfigProblem(str(path), "file not found")], source) from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError([ConfigProblem(str(path), f"is not valid TOML: {exc}")], source) from None
    problems, config = _validate(apply_overrides(data, overrides or {}))
    if problems:
        raise ConfigError(problems, source)
    assert config is not None
    return config
