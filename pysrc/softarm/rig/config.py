"""Rig configuration: one TOML file, checked completely before any port opens.

``load_config(path, overrides)`` reads the file (``configs/rig.example.toml``
documents every key), applies command-line overrides, validates everything
and returns a frozen :class:`RigConfig`; on any problem it raises
:class:`ConfigError` listing all of them, each with its location
(``"limits.p_max"``) and what to fix. Nothing here touches a port.

Every key's default, unit, bounds and choices are declared once, on its
dataclass field (:func:`softarm.schema.setting`), and checked by
:mod:`softarm.schema`; the relations between keys are checked in
:func:`_check_consistency`. The adapters take the validated sections as
they are. Controller gains default to the registry's ``"rig"`` tuning
(:mod:`softarm.control.registry`).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

from softarm.control.registry import CONTROLLERS
from softarm.errors import Problem, ProblemsError
from softarm.rig.protocols.ndi import BAUD_CODES
from softarm.schema import check_section, check_value, setting, setting_of
from softarm.tomlcompat import tomllib

__all__ = ["apply_overrides", "balance_problems", "CalibrationConfig", "check_values", "ConfigError",
           "ControllerConfig", "EmulatorConfig", "FilterConfig", "LimitsConfig", "load_config",
           "offset_problems", "P_MAX_HARDWARE", "PortsConfig", "RatesConfig", "RigConfig", "TrackerConfig",
           "validate_config"]

P_MAX_HARDWARE = 2.5
"""Rating of the regulators and chambers [bar]; no configuration may exceed it."""

ConfigProblem = Problem
"""One thing wrong with the configuration (a :class:`softarm.errors.Problem`)."""

_PORT_HINT = "a pyserial URL such as /dev/ttyACM0 or socket://host:port"
_RIG_OBSERVER = CONTROLLERS["observer"].gains("rig")
_RIG_ADAPTIVE = CONTROLLERS["adaptive"].gains("rig")


class ConfigError(ProblemsError):
    """The configuration has problems; ``problems`` lists every one of them."""

    def __init__(self, problems: List[Problem], source: str = "rig configuration"):
        super().__init__(problems, source)


@dataclass(frozen=True)
class PortsConfig:
    """Serial ports, as pyserial URLs (``/dev/ttyACM0``, ``socket://h:p``, ``loop://``)."""

    pressure_port: str = setting(nonempty=True, hint=_PORT_HINT)
    """The pressure controller's port (required)."""
    tracker_port: str = setting(nonempty=True, hint=_PORT_HINT)
    """The NDI Aurora's port (required)."""
    pressure_baud: int = setting(115200, ge=1200, le=4_000_000)
    """Baud rate of the pressure controller's serial link."""
    tracker_baud: int = setting(115200, choices=tuple(sorted(BAUD_CODES.values())),
                                hint="the rates the NDI COMM command can set")
    """Baud rate the tracker is switched to after the 9600-baud reset (NDI COMM)."""
    pressure_ack_mode: str = setting("pipelined", choices=("sync", "pipelined"))
    """``"sync"``: each setpoint waits for its ACK; ``"pipelined"``: the ACK of
    one setpoint is checked when the next is sent (no waiting in the loop)."""


@dataclass(frozen=True)
class CalibrationConfig:
    """Moment-to-pressure calibration and the bending plane."""

    moment_gain: float = setting(2.0e-3, unit="N m/bar", gt=0.0, le=1.0)
    """Bending moment per bar of effective chamber pressure [N m/bar]."""
    offsets: Tuple[float, float, float] = setting((0.0, 0.0, 0.0), unit="bar", ge=0.0, lt=P_MAX_HARDWARE,
                                                  length=3)
    """Per-chamber pressure that produces no moment yet (dead band) [bar]."""
    plane_angle_deg: float = setting(0.0, unit="deg", ge=-360.0, le=360.0)
    """Bending plane angle phi, from chamber 1 towards chamber 2 [deg]."""
    chamber_angles_deg: Tuple[float, float, float] = setting((0.0, 120.0, 240.0), unit="deg", ge=-360.0,
                                                             lt=360.0, length=3)
    """Directions in which each chamber bends the arm [deg]."""
    rest_pose_samples: int = setting(40, ge=1, le=10_000)
    """Tracker frames averaged to capture the rest pose at start-up."""
    rest_pose_max_spread: float = setting(0.02, unit="rad", gt=0.0, le=0.5)
    """Largest deviation of a frame from their mean accepted as 'at rest', beyond six
    times the tracker noise measured from those frames [rad]."""
    rest_pose_max_drift: float = setting(0.005, unit="rad", ge=0.0, le=0.5)
    """Largest change of the mean orientation between the first and the second half of
    those frames, beyond six times what the measured noise alone gives [rad]."""


@dataclass(frozen=True)
class LimitsConfig:
    """Safety limits; exceeding any of them is a fault that vents the chambers."""

    p_max: float = setting(2.0, unit="bar", gt=0.0, le=P_MAX_HARDWARE,
                           hint=f"the regulators and chambers are rated {P_MAX_HARDWARE:g} bar")
    """Highest pressure ever commanded [bar], at most 2.5."""
    slew_rate: float = setting(20.0, unit="bar/s", gt=0.0, le=1000.0)
    """Largest pressure change per chamber [bar/s]."""
    angle_min: float = setting(-1.2, unit="rad", ge=-math.pi, le=math.pi)
    """Lowest acceptable tip angle [rad]."""
    angle_max: float = setting(1.2, unit="rad", ge=-math.pi, le=math.pi)
    """Highest acceptable tip angle [rad]."""
    max_stale_frames: int = setting(3, ge=0, le=1000)
    """Tracker frames in a row that may be missing or repeated before a fault."""
    heartbeat_period: float = setting(0.02, unit="s", gt=0.0, le=1.0)
    """Host heartbeat period when no setpoint is sent [s]."""
    watchdog_timeout: float = setting(0.1, unit="s", gt=0.0, le=5.0)
    """Device vents when it hears nothing valid for this long [s]."""
    ack_timeout: float = setting(0.02, unit="s", gt=0.0, le=1.0)
    """How long the host waits for the device's acknowledgement [s]; with
    ``ports.pressure_ack_mode = "sync"`` it must be below the control period."""
    pressure_band: float = setting(0.2, unit="bar", gt=0.0, le=P_MAX_HARDWARE)
    """Devices with pressure sensors: largest accepted difference between a chamber's
    measured and commanded pressure [bar] ..."""
    pressure_band_time: float = setting(0.25, unit="s", ge=0.0, le=10.0)
    """... for longer than this [s] it is a fault (a stuck regulator, a leak)."""


@dataclass(frozen=True)
class RatesConfig:
    """Loop rates."""

    control_hz: float = setting(100.0, unit="Hz", ge=1.0, le=2000.0)
    """Control loop rate [Hz]."""
    tracker_hz: float = setting(40.0, unit="Hz", ge=1.0, le=1000.0)
    """Tracker frame rate [Hz] (the Aurora runs at 40 Hz)."""


@dataclass(frozen=True)
class FilterConfig:
    """Velocity estimator from the tracker angle (see ``softarm.rig.velocity``)."""

    kind: str = setting("alpha_beta", choices=("alpha_beta", "kalman"))
    """``"alpha_beta"`` or ``"kalman"``."""
    alpha: float = setting(0.5, gt=0.0, le=1.0)
    """Alpha-beta position gain per tracker frame (0 < alpha <= 1)."""
    beta: float = setting(0.1, gt=0.0, le=2.0)
    """Alpha-beta velocity gain per tracker frame (0 < beta <= 2)."""
    accel_noise: float = setting(50.0, unit="rad^2/s^3", gt=0.0)
    """Kalman: white-acceleration spectral density [rad^2/s^3]."""
    measurement_noise: float = setting(0.035, unit="rad", gt=0.0)
    """Kalman: standard deviation of one angle frame [rad]."""


@dataclass(frozen=True)
class TrackerConfig:
    """NDI Aurora options."""

    backend: str = setting("auto", choices=("auto", "ndicapi", "pyserial"))
    """``"ndicapi"`` (NDI's own C library, for device paths), ``"pyserial"``
    (the project's NDI subset, any pyserial URL) or ``"auto"``: ndicapi for a
    device path when it is installed, pyserial otherwise."""
    port_handle: int = setting(0, ge=0, le=255)
    """Port handle to use; 0 takes the first enabled one."""
    rom_path: str = setting("")
    """SROM file for a passive tool; empty for wired Aurora sensors."""


@dataclass(frozen=True)
class ControllerConfig:
    """Gains of the controllers on the rig (the co-simulation classes, unchanged).

    The defaults are the registry's ``"rig"`` tuning
    (:mod:`softarm.control.registry`, which says why the adaptive ``F`` is
    lower than in simulation).
    """

    observer_Kc: float = setting(_RIG_OBSERVER["Kc"], unit="1/s", gt=0.0)
    """Observer-based controller (eq. 11): tracking gain Kc [1/s] (paper: 80)."""
    observer_lambda: float = setting(_RIG_OBSERVER["lam"], unit="1/s", gt=0.0)
    """Observer-based controller: sliding-surface slope lambda [1/s] (paper: 12)."""
    observer_Lobs: float = setting(_RIG_OBSERVER["Lobs"], gt=0.0)
    """I&I observer gain Lobs (paper: 3000)."""
    adaptive_F: float = setting(_RIG_ADAPTIVE["F"], unit="N m s/rad", gt=0.0)
    """Adaptive controller (eq. 33): feedback gain F [N m s/rad]."""
    adaptive_lambda: float = setting(_RIG_ADAPTIVE["lam_a"], unit="1/s", gt=0.0)
    """Adaptive controller: lambda_a [1/s] (paper: 7)."""
    adaptive_gamma: str = setting(_RIG_ADAPTIVE["Gamma"], choices=("experiment", "simulation"))
    """Adaptation gain preset: ``"experiment"`` = diag(10000, 1000, 100, 10, 10, 10)
    (the paper's rig tuning) or ``"simulation"`` = 200 I."""

    model_file: str = setting("")
    """The controllers' model: a parameter file (an identified.toml, docs/identification.md);
    empty designs them on the committed FMU's nominal values."""

    def gains(self, name: str) -> Dict[str, Any]:
        """Keyword gains of controller ``name`` (``"observer"`` or ``"adaptive"``)."""
        if name == "observer":
            return dict(Kc=self.observer_Kc, lam=self.observer_lambda, Lobs=self.observer_Lobs)
        if name == "adaptive":
            return dict(F=self.adaptive_F, lam_a=self.adaptive_lambda, Gamma=self.adaptive_gamma)
        return CONTROLLERS[name].gains("rig") if name in CONTROLLERS else {}


@dataclass(frozen=True)
class EmulatorConfig:
    """Rig emulator options (ignored on the real rig)."""

    noise_rad: float = setting(0.005, unit="rad", ge=0.0, le=1.0)
    """Standard deviation of the emulated tracker orientation noise per axis [rad]: the
    Aurora's specified orientation accuracy (a fraction of a degree RMS, about 0.005 rad;
    its frame-to-frame jitter is lower still). The paper's 0.035 rad is the pessimistic
    case (``rig_emulator.py --paper-noise``)."""
    seed: int = setting(0, ge=0)
    """Random seed of that noise."""
    fmi_version: int = setting(2, ge=2, le=3)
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


def _check_sections(data: Mapping[str, Any]) -> Tuple[Dict[str, Dict[str, Any]], List[Problem]]:
    """Typed values per section (None where a value is bad) and every problem of single keys."""
    problems: List[Problem] = []
    if not isinstance(data, Mapping):
        problems.append(Problem("<root>", f"must be a table of sections, not {type(data).__name__}"))
        data = {}
    for section in data:
        if section not in _SECTIONS:
            close = difflib.get_close_matches(str(section), _SECTIONS, n=1)
            hint = f"did you mean [{close[0]}]? " if close else ""
            problems.append(Problem(str(section), f"unknown section; {hint}known sections: {', '.join(_SECTIONS)}"))
    values = {}
    for name, cls in _SECTIONS.items():
        raw = data.get(name, {})
        if not isinstance(raw, Mapping):
            problems.append(Problem(name, f"must be a table ([{name}]), not {raw!r}"))
            raw = {}
        values[name], found = check_section(cls, raw, prefix=name)
        problems += found
    return values, problems


def _fmt(value: float) -> str:
    return f"{value:g}"


def _check_consistency(v: Dict[str, Dict[str, Any]]) -> List[Problem]:
    """Relations between fields (only where both values are individually good)."""
    found: List[Problem] = []

    def add(location: str, message: str) -> None:
        found.append(Problem(location, message))

    lim, cal, rates = v["limits"], v["calibration"], v["rates"]
    if lim["angle_min"] is not None and lim["angle_max"] is not None and lim["angle_min"] >= lim["angle_max"]:
        add("limits.angle_max", f"must be above limits.angle_min ({_fmt(lim['angle_min'])} rad), "
                                  f"not {_fmt(lim['angle_max'])}")
    found += offset_problems(cal["offsets"], lim["p_max"])
    if lim["heartbeat_period"] is not None and lim["watchdog_timeout"] is not None \
            and lim["heartbeat_period"] > 0.5 * lim["watchdog_timeout"]:
        add("limits.heartbeat_period", f"{_fmt(lim['heartbeat_period'])} s is more than half of "
                                         f"limits.watchdog_timeout ({_fmt(lim['watchdog_timeout'])} s): "
                                         "one lost heartbeat would trip the device")
    if lim["ack_timeout"] is not None and lim["watchdog_timeout"] is not None \
            and lim["ack_timeout"] >= lim["watchdog_timeout"]:
        add("limits.ack_timeout", f"{_fmt(lim['ack_timeout'])} s must be shorter than "
                                    f"limits.watchdog_timeout ({_fmt(lim['watchdog_timeout'])} s)")
    if rates["control_hz"] is not None:
        period = 1.0 / rates["control_hz"]
        if v["ports"]["pressure_ack_mode"] == "sync" and lim["ack_timeout"] is not None \
                and lim["ack_timeout"] >= period:
            add("limits.ack_timeout", f"{_fmt(lim['ack_timeout'])} s must be shorter than the control "
                                        f"period 1/rates.control_hz = {_fmt(period)} s with "
                                        "ports.pressure_ack_mode = 'sync' (or use 'pipelined')")
        if lim["watchdog_timeout"] is not None and lim["watchdog_timeout"] < 2.0 * period:
            add("limits.watchdog_timeout", f"{_fmt(lim['watchdog_timeout'])} s is shorter than two "
                                             f"control periods ({_fmt(2 * period)} s)")
        if rates["tracker_hz"] is not None and rates["tracker_hz"] > rates["control_hz"]:
            add("rates.tracker_hz", f"{_fmt(rates['tracker_hz'])} Hz is faster than rates.control_hz "
                                      f"({_fmt(rates['control_hz'])} Hz); frames would be dropped")
    found += balance_problems(cal["chamber_angles_deg"])
    return found


def _model_file_problems(path: Optional[str]) -> List[Problem]:
    """A model file must load (checked with the rest, before any port opens)."""
    if not path:
        return []
    from softarm.identification.params_file import plant_parameters

    try:
        plant_parameters(path)
    except ProblemsError as exc:
        return [Problem("controller.model_file", f"{path}: {p}") for p in exc.problems]
    return []


def offset_problems(offsets, p_max) -> List[Problem]:
    """Each chamber's dead-band offset must leave a pressure range below ``p_max``."""
    if offsets is None or p_max is None:
        return []
    return [Problem(f"calibration.offsets[{i}]", f"{_fmt(offset)} bar leaves no pressure range below "
                                                 f"limits.p_max = {_fmt(p_max)} bar")
            for i, offset in enumerate(offsets) if offset >= p_max]


def balance_problems(angles) -> List[Problem]:
    """The chambers' unit vectors must sum to zero, so equal pressures bend nothing."""
    if angles is None:
        return []
    ux = sum(math.cos(math.radians(a)) for a in angles)
    uy = sum(math.sin(math.radians(a)) for a in angles)
    if math.hypot(ux, uy) <= 1e-6:
        return []
    return [Problem("calibration.chamber_angles_deg", f"{list(angles)} do not balance (their unit vectors "
                                                      "must sum to zero, e.g. [0, 120, 240]): equal pressure "
                                                      "on all chambers would bend the arm")]


def check_values(values: Mapping[str, Any]) -> List[Problem]:
    """``{"limits.p_max": 2.0, ...}`` checked against the declared keys, one problem per bad value.

    For adapters built without a whole configuration (library use, tests):
    they accept exactly what the configuration would.
    """
    problems: List[Problem] = []
    for dotted, value in values.items():
        section, _, key = dotted.partition(".")
        cls = _SECTIONS[section]
        f = next(f for f in dataclasses.fields(cls) if f.name == key)
        check_value(dotted, value, typing.get_type_hints(cls)[key], setting_of(f), problems)
    return problems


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


def _validate(data: Mapping[str, Any]) -> Tuple[List[Problem], Optional[RigConfig]]:
    values, problems = _check_sections(data)
    problems += _check_consistency(values)
    problems += _model_file_problems(values["controller"].get("model_file"))
    if problems:
        return problems, None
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
