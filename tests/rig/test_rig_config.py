"""Rig configuration: complete validation before any port is opened."""

import dataclasses

import pytest
import serial

from support import REPO_ROOT
from softarm.rig.config import ConfigError, RigConfig, apply_overrides, load_config, validate_config
from softarm.rig.pressure_link import PressureLink

EXAMPLE = REPO_ROOT / "configs" / "rig.example.toml"
PORTS = {"ports.pressure_port": "loop://", "ports.tracker_port": "loop://"}


@pytest.fixture(autouse=True)
def no_port_may_open(monkeypatch):
    """Every test here fails if anything tries to open a serial port."""
    def refuse(*args, **kwargs):
        raise AssertionError(f"a port was opened: serial_for_url{args}")
    monkeypatch.setattr(serial, "serial_for_url", refuse)
    monkeypatch.setattr(serial, "Serial", refuse)


def locations(problems):
    return [p.location for p in problems]


def test_example_file_validates_and_matches_the_defaults():
    config = load_config(EXAMPLE)
    assert isinstance(config, RigConfig)
    assert config.ports.pressure_port == "/dev/ttyACM0"
    # The example documents the defaults: only the ports differ from them.
    defaults = load_config(None, {"ports.pressure_port": "/dev/ttyACM0", "ports.tracker_port": "/dev/ttyUSB0"})
    assert config == defaults
    assert config.control_period == pytest.approx(0.01)


# (override key, bad value, fragment of the message[, other overrides needed]).
# Each must give exactly one problem, at that location.
BAD_FIELDS = [
    ("ports.pressure_port", "", "must not be empty"),
    ("ports.tracker_port", 3, "must be a string"),
    ("ports.pressure_baud", 0, "must be in [1200, 4000000]"),
    ("ports.tracker_baud", 9600.5, "must be an integer"),
    # The rates the NDI COMM command can set (docs/tracker.md); 100000 used to pass here and fail later.
    ("ports.tracker_baud", 100000, "must be one of 9600, 14400, 19200, 38400, 57600, 115200, 921600, 1228739"),
    ("ports.pressure_ack_mode", "eager", "'sync', 'pipelined'"),
    ("calibration.moment_gain", 0.0, "must be in (0, 1]"),
    ("calibration.moment_gain", "big", "must be a number [N m/bar]"),
    ("calibration.offsets", [0.1, 0.2], "list of 3 numbers"),
    ("calibration.plane_angle_deg", float("nan"), "must be finite"),
    ("calibration.rest_pose_samples", 0, "must be in [1, 10000]"),
    ("calibration.rest_pose_max_spread", -0.1, "must be in (0, 0.5]"),
    ("limits.p_max", 2.6, "must be in (0, 2.5] [bar], not 2.6; the regulators and chambers are rated 2.5 bar"),
    ("limits.p_max", -1.0, "must be in (0, 2.5] [bar], not -1"),
    ("limits.slew_rate", 0, "must be in (0, 1000]"),
    ("limits.angle_min", -4.0, "must be in [-3.14159"),
    ("limits.max_stale_frames", -1, "must be in [0, 1000]"),
    ("limits.heartbeat_period", 0.08, "more than half of limits.watchdog_timeout"),
    ("limits.watchdog_timeout", 0.015, "shorter than two control periods",
     {"limits.heartbeat_period": 0.005, "limits.ack_timeout": 0.005}),
    ("limits.ack_timeout", 0.5, "shorter than limits.watchdog_timeout"),
    ("rates.control_hz", 0.5, "must be in [1, 2000]"),
    ("rates.tracker_hz", 150.0, "faster than rates.control_hz"),
    ("filter.kind", "median", "'alpha_beta', 'kalman'"),
    ("filter.alpha", 1.5, "must be in (0, 1]"),
    ("filter.beta", True, "must be a number"),
    ("filter.measurement_noise", 0.0, "must be > 0 [rad]"),
    ("tracker.backend", "usb", "'auto', 'ndicapi', 'pyserial'"),
    ("controller.observer_Kc", -80.0, "must be > 0 [1/s]"),
    ("controller.adaptive_F", 0.0, "must be > 0 [N m s/rad]"),
    ("controller.adaptive_gamma", "fast", "'experiment', 'simulation'"),
    ("tracker.port_handle", 300, "must be in [0, 255]"),
    ("emulator.noise_rad", 2.0, "must be in [0, 1]"),
    ("emulator.fmi_version", 1, "must be in [2, 3]"),
]


@pytest.mark.parametrize("case", BAD_FIELDS, ids=[f"{c[0]}={c[1]!r}" for c in BAD_FIELDS])
def test_each_bad_field_gives_its_own_message(case):
    key, value, fragment, *extra = case
    overrides = {**PORTS, **(extra[0] if extra else {}), key: value}
    problems = validate_config(apply_overrides({}, overrides))
    assert len(problems) == 1, problems
    assert problems[0].location == key
    assert fragment in problems[0].message
    with pytest.raises(ConfigError) as info:
        load_config(None, overrides)
    assert fragment in str(info.value) and key in str(info.value)


def test_all_problems_are_reported_at_once():
    # One bad value per field with an independent check (cross-field ones excluded).
    independent = {c[0]: c[1] for c in BAD_FIELDS
                   if c[0] not in ("limits.heartbeat_period", "limits.watchdog_timeout",
                                "limits.ack_timeout", "rates.tracker_hz")}
    problems = validate_config(apply_overrides({}, {**PORTS, **independent}))
    assert sorted(locations(problems)) == sorted(independent)


def test_offsets_report_each_chamber():
    problems = validate_config(apply_overrides({}, {**PORTS, "calibration.offsets": [0.1, -0.2, 3.0]}))
    assert locations(problems) == ["calibration.offsets[1]", "calibration.offsets[2]"]
    problems = validate_config(apply_overrides({}, {**PORTS, "limits.p_max": 1.0,
                                                    "calibration.offsets": [0.1, 1.0, 1.2]}))
    assert locations(problems) == ["calibration.offsets[1]", "calibration.offsets[2]"]
    assert "leaves no pressure range below limits.p_max = 1 bar" in problems[0].message


def test_unknown_sections_and_keys_and_missing_ports_are_reported():
    problems = validate_config({"limits": {"pmax": 2.0}, "misc": {}, "ports": {}})
    assert sorted(locations(problems)) == ["limits.pmax", "misc", "ports.pressure_port", "ports.tracker_port"]
    messages = {p.location: p.message for p in problems}
    assert "did you mean 'p_max'? known keys of [limits]" in messages["limits.pmax"]
    assert "unknown section" in messages["misc"]
    assert "did you mean [limits]?" in validate_config({**{"limit": {}}, "ports": {"pressure_port": "a",
                                                                            "tracker_port": "b"}})[0].message
    assert "is required" in messages["ports.pressure_port"]
    assert locations(validate_config({"ports": 5})) == ["ports", "ports.pressure_port", "ports.tracker_port"]


def test_unbalanced_chambers_and_inverted_angle_limits():
    problems = validate_config(apply_overrides({}, {**PORTS, "calibration.chamber_angles_deg": [0, 90, 180],
                                                    "limits.angle_min": 0.5, "limits.angle_max": 0.2}))
    assert sorted(locations(problems)) == ["calibration.chamber_angles_deg", "limits.angle_max"]


def test_sync_ack_mode_needs_an_ack_timeout_below_the_period():
    base = {**PORTS, "rates.control_hz": 500.0, "limits.ack_timeout": 0.005}
    assert validate_config(apply_overrides({}, base)) == []  # pipelined (default)
    problems = validate_config(apply_overrides({}, {**base, "ports.pressure_ack_mode": "sync"}))
    assert locations(problems) == ["limits.ack_timeout"]
    assert "control period" in problems[0].message


def test_overrides_are_applied_before_validation(tmp_path):
    path = tmp_path / "rig.toml"
    path.write_text('[ports]\npressure_port = "/dev/ttyACM0"\ntracker_port = "/dev/ttyUSB0"\n'
                    '[limits]\np_max = 3.0\n')
    with pytest.raises(ConfigError, match="limits.p_max"):
        load_config(path)
    config = load_config(path, {"limits.p_max": 1.5, "rates.control_hz": 200, "ports.pressure_port": None})
    assert config.limits.p_max == 1.5
    assert config.rates.control_hz == 200.0
    assert config.ports.pressure_port == "/dev/ttyACM0"  # None means "flag not given"
    with pytest.raises(ConfigError, match="unknown section"):
        load_config(path, {"limits.p_max": 1.5, "colour": "red"})
    # A whole table is merged into the file's section, not substituted for it.
    config = load_config(path, {"limits": {"p_max": 1.0}, "ports": {"tracker_port": "loop://"}})
    assert config.limits.p_max == 1.0
    assert config.ports == load_config(path, {"limits.p_max": 1.0, "ports.tracker_port": "loop://"}).ports
    assert config.ports.pressure_port == "/dev/ttyACM0"


def test_file_errors_are_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[ports\npressure_port = 1\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_config(bad)


def test_config_is_frozen_and_round_trips_through_a_dict():
    config = load_config(EXAMPLE)
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.limits.p_max = 2.5
    assert load_config(None, {f"{s}.{k}": v for s, table in config.to_dict().items()
                              for k, v in table.items()}) == config


def test_link_construction_opens_no_port_and_checks_its_settings():
    config = load_config(EXAMPLE)
    link = PressureLink.from_config(config)  # the fixture fails the test if a port opens
    assert link.port_url == "/dev/ttyACM0" and not link.is_open
    with pytest.raises(ValueError) as info:
        PressureLink("", baud=0, p_max=3.0, ack_timeout=-1, ack_mode="later")
    # The configuration's rules and locations (one declaration of each), not a copy of them.
    for fragment in ("ports.pressure_port: must not be empty", "ports.pressure_baud: must be in [1200, 4000000]",
                     "limits.p_max: must be in (0, 2.5] [bar]", "limits.ack_timeout: must be in (0, 1] [s]",
                     "ports.pressure_ack_mode: must be one of 'sync', 'pipelined'"):
        assert fragment in str(info.value)


def test_controller_model_file_is_checked_with_the_rest_and_used_by_the_hil_controllers(tmp_path):
    from softarm.experiments.hil import build_controller
    from softarm.identification.params_file import write_parameter_file

    good = tmp_path / "identified.toml"
    write_parameter_file(good, {"alpha": 0.5, "A": 0.15})
    config = load_config(None, {**PORTS, "controller.model_file": str(good)})
    assert build_controller("observer", config).params.alpha == 0.5  # nominal is 0.62
    assert build_controller("observer", load_config(None, PORTS)).params.alpha == 0.62
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters]\nalpha = 2.0\n")
    problems = validate_config(apply_overrides({}, {**PORTS, "controller.model_file": str(bad)}))
    assert [p.location for p in problems] == ["controller.model_file"] and "alpha" in problems[0].message
