"""The HIL and emulator command lines: bad input exits 2 before any port opens; the emulator's first line.

These run in-process (``softarm.experiments.hil.main``) where no subprocess is
needed, with ``serial.serial_for_url`` and ``os.openpty`` replaced by traps
that fail the test if anything tries to open a port.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import serial

from support.rig_hil_runs import env
from support import REPO_ROOT
from softarm.experiments import hil
from softarm.emulator.faults import read_event_log
from softarm.rig.pressure_link import PressureLink

BASE = ["--controller", "observer", "--reference", "sine"]


@pytest.fixture
def no_ports(monkeypatch):
    def trap(*args, **kwargs):
        raise AssertionError(f"a port was opened: {args}")

    monkeypatch.setattr(serial, "serial_for_url", trap)
    monkeypatch.setattr(os, "openpty", trap)


@pytest.mark.parametrize("argv, expected", [
    (["--pressure-port", "loop://", "--tracker-port", "loop://", "--duration", "-1"],
     "--duration must be a positive number"),
    (["--pressure-port", "loop://", "--tracker-port", "loop://", "--rate", "0"],
     "--rate must be a positive number"),
    (["--emulator", "--pressure-port", "loop://"], "--emulator starts its own ports"),
    (["--pressure-port", "loop://"], "ports.tracker_port: is required"),
    (["--pressure-port", "loop://", "--tracker-port", "loop://", "--rate", "5000"],
     "rates.control_hz"),
])
def test_bad_usage_exits_2_with_a_message_and_opens_no_port(no_ports, capsys, argv, expected):
    assert hil.main(BASE + argv) == 2
    assert expected in capsys.readouterr().err


def test_a_bad_config_file_lists_every_problem_and_opens_no_port(no_ports, capsys, tmp_path):
    bad = tmp_path / "rig.toml"
    bad.write_text('[ports]\npressure_port = "loop://"\ntracker_port = "loop://"\n'
                   "[limits]\np_max = 3.0\nslew_rate = -1\n[calibration]\nmoment_gainn = 1\n")
    assert hil.main(BASE + ["--config", str(bad)]) == 2
    err = capsys.readouterr().err
    # One message per bad field (softarm.rig.config reports all of them at once).
    for location in ("limits.p_max", "limits.slew_rate", "calibration.moment_gainn"):
        assert location in err
    assert "2.5" in err  # says what to write instead


def test_unknown_choices_are_rejected_by_argparse(no_ports, capsys):
    with pytest.raises(SystemExit) as raised:
        hil.main(["--controller", "pid", "--reference", "sine", "--emulator"])
    assert raised.value.code == 2
    assert "invalid choice: 'pid'" in capsys.readouterr().err


def test_controllers_run_at_the_loop_rate_with_the_papers_gains():
    from softarm.control.adaptive import EXPERIMENT_GAMMA
    from softarm.rig.config import load_config

    config = load_config(None, {"ports.pressure_port": "x", "ports.tracker_port": "x",
                                "rates.control_hz": 250.0, "limits.ack_timeout": 0.002})
    observer = hil.build_controller("observer", config)
    assert observer.dt == pytest.approx(0.004)
    assert (observer.Kc, observer.lam, observer.Lobs) == (80.0, 12.0, 3000.0)  # docs/model.md section 3
    adaptive = hil.build_controller("adaptive", config)
    assert adaptive.dt == pytest.approx(0.004)
    # docs/model.md section 4: the experiment tuning of Gamma on the rig.
    assert tuple(adaptive.Gamma) == EXPERIMENT_GAMMA


def test_emulator_prints_its_ports_first_serves_and_stops_on_sigterm(tmp_path):
    events_path = tmp_path / "events.jsonl"
    proc = subprocess.Popen([sys.executable, str(REPO_ROOT / "scripts" / "rig_emulator.py"), "--json",
                             "--events", str(events_path), "--noise-rad", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
    try:
        ports = json.loads(proc.stdout.readline())
        assert set(ports) == {"pressure_port", "tracker_port"}
        link = PressureLink(ports["pressure_port"], ack_mode="sync", ack_timeout=0.05)
        info = link.connect()
        assert info.protocol_version == 1 and info.watchdog_timeout == pytest.approx(0.1)
        link.start()
        link.set_pressures((1.0, 0.0, 0.0))
        time.sleep(0.3)  # no more commands: the device's own watchdog must vent
        armed_until = time.monotonic()
        link.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=10)
    assert proc.returncode == 0
    vents = [e for e in read_event_log(events_path) if e.kind == "vent"]
    assert vents[0].detail == "watchdog"
    # Watchdog timeout 0.1 s after the last command (sent ~0.3 s before armed_until).
    assert armed_until - 0.3 + 0.1 - 0.02 <= vents[0].monotonic <= armed_until


def test_a_killed_host_loses_at_most_a_fraction_of_a_second_and_leaves_no_emulator(tmp_path):
    from support.rig_hil_runs import hil_command, write_config

    proc = subprocess.Popen(hil_command(tmp_path, *BASE, "--duration", "20", config=write_config(tmp_path)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
    live = tmp_path / "live.csv"
    deadline = time.monotonic() + 30
    while not (live.exists() and live.read_text().count("\n") > 20) and time.monotonic() < deadline:
        time.sleep(0.02)
    rows_then = live.read_text().count("\n") - 1
    time.sleep(1.0)
    proc.kill()  # SIGKILL: no handler, no clean-up at all
    proc.communicate(timeout=10)
    rows = [line for line in live.read_text().splitlines()[1:] if line]
    # 1 s at 100 Hz is 100 rows; rows are flushed at least every 0.1 s (10 rows),
    # and the tail row may be cut: at most 0.1 s + a row lost, with 0.05 s of slack.
    assert len(rows) - rows_then >= 100 - 10 - 1 - 5
    # The emulator notices that its parent is gone, vents and exits.
    events_path = tmp_path / "emulator_events.jsonl"
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        kinds = [e.kind for e in read_event_log(events_path)]
        if "stopped" in kinds:
            break
        time.sleep(0.05)
    assert "parent_gone" in kinds and "stopped" in kinds
    assert "vent" in kinds  # device watchdog or the emulator's exit vent


@pytest.mark.parametrize("kind", ["missing", "regular_file", "directory", "unknown_scheme", "same_port",
                                  "loopback"])
def test_a_port_that_cannot_be_the_device_is_a_usage_error_and_nothing_is_opened(no_ports, capsys, tmp_path,
                                                                                kind):
    # A port that does not exist, a regular file, a folder, foo://, loop:// or the same port for
    # both devices is a mistake in the command line (exit 2, nothing opened), not a rig fault
    # ("serial port vanished", exit 3: a port that worked and went away).
    regular = tmp_path / "notes.txt"
    regular.write_text("not a tty")
    tracker = "/dev/null"  # a character device the user can open
    pressure, expected = {
        "missing": (str(tmp_path / "no-such-port"), "no such port"),
        "regular_file": (str(regular), "is a regular file or other non-device, not a serial port"),
        "directory": (str(tmp_path), "is a directory, not a serial port"),
        "unknown_scheme": ("foo://board", "pyserial has no foo:// handler"),
        "same_port": ("/dev/null", "is also the pressure port"),
        "loopback": ("loop://", "is a loopback"),
    }[kind]
    code = hil.main(BASE + ["--pressure-port", pressure, "--tracker-port", tracker, "--out", str(tmp_path),
                            "--no-plots"])
    assert code == 2
    err = capsys.readouterr().err
    assert expected in err and "ports." in err
    assert "Traceback" not in err and not (tmp_path / "metadata.json").exists()


def test_config_pointing_at_a_directory_is_a_clean_usage_error(no_ports, capsys, tmp_path):
    code = hil.main(BASE + ["--config", str(tmp_path)])
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("hil_experiment: error: cannot read --config") and "directory" in err.lower()


@pytest.mark.parametrize("arg, expected", [("--emulator-arg=--noise-rad=5", "noise_rad must be in [0, 1)"),
                                           ("--emulator-arg=--stall-after=-1", "stall_after must be a time")])
def test_a_bad_emulator_argument_exits_2_at_once(no_ports, capsys, arg, expected):
    # It used to start the emulator, which refused the value, and exit 3 with "did not
    # announce its ports within 20 s".
    started = time.monotonic()
    assert hil.main(["--controller", "observer", "--reference", "sine", "--emulator", arg]) == 2
    assert time.monotonic() - started < 2.0
    assert expected in capsys.readouterr().err


def test_an_emulator_refusing_to_start_is_a_usage_error_when_it_exits_2():
    from softarm.emulator.process import EmulatorError, EmulatorProcess

    process = EmulatorProcess(["--config", "/no/such/rig.toml"])
    with pytest.raises(EmulatorError) as raised:
        process.start()
    assert raised.value.usage and "exited with code 2 before announcing its ports" in str(raised.value)
