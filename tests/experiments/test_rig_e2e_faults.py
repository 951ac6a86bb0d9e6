"""Every injected fault, end to end: vented within one control period, log complete, clear message.

Each run is ``scripts/hil_experiment.py --emulator`` (3 s planned) with one
emulator fault flag starting 1 s after the emulator starts serving, or a
signal sent to the HIL process. Times come from both processes' monotonic
clocks (system-wide on Linux): the host records when it detected the fault
(``metadata.json``), the emulator when its regulators vented and why
(``emulator_events.jsonl``).
"""

import json
import signal
import subprocess
import time

import numpy as np
import pytest

from support.rig_hil_runs import assert_on_the_tick_grid, env, hil_command, read_run, run_hil, write_config

PERIOD = 0.01  # 100 Hz, the default control rate
WATCHDOG = 0.1  # limits.watchdog_timeout default
FAULT_AT = 1.0

# (emulator flags, fault kind, how the emulated regulators vent)
FAULTS = {
    "drop_tracker_frames": ([f"--drop-tracker-frames-after={FAULT_AT}"], "stale_frame", "command"),
    "corrupt_tracker": ([f"--corrupt-tracker-after={FAULT_AT}"], "serial_error", "command"),
    "corrupt_pressure": ([f"--corrupt-pressure-after={FAULT_AT}"], "serial_error", "command"),
    "stall": ([f"--stall-after={FAULT_AT}"], "heartbeat_ack", "command"),
    "close_tracker_port": ([f"--close-port-after={FAULT_AT}", "--close-port=tracker"],
                           "port_vanished", "command"),
    # With its port gone the host cannot send VENT: the device's watchdog vents.
    "close_pressure_port": ([f"--close-port-after={FAULT_AT}", "--close-port=pressure"],
                            "port_vanished", "watchdog"),
    "sensor_missing": ([f"--sensor-missing-after={FAULT_AT}"], "missing_frame", "command"),
}


def check_log_complete(data, meta):
    """Rows every period from t = 0 up to the last tick before the fault."""
    t = data["time"]
    fault_time = meta["fault"]["t"]
    assert_on_the_tick_grid(t, PERIOD, meta["pacing"]["missed_deadlines"])
    # The fault is detected at tick fault_time; the last recorded row is the one before it
    # (or a skipped tick before, if that deadline was missed).
    assert fault_time - 2 * PERIOD - 1e-9 <= t[-1] <= fault_time + 1e-9
    assert np.all(np.isfinite(data["q"]))


def first_vent_after(events, monotonic):
    vents = [e for e in events if e.kind == "vent" and e.monotonic >= monotonic - PERIOD]
    assert vents, f"the emulator saw no vent after the fault: {events}"
    return vents[0]


@pytest.mark.slow
@pytest.mark.parametrize("name", list(FAULTS))
def test_injected_fault_vents_first_and_exits_3(tmp_path, name):
    flags, kind, vent_cause = FAULTS[name]
    config = write_config(tmp_path)
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine", "--duration", "3",
                            *[f"--emulator-arg={flag}" for flag in flags], config=config)
    assert proc.returncode == 3, (proc.returncode, proc.stderr)
    assert summary["fault"] == kind and summary["exit_code"] == 3
    # A clear message on stderr: the fault, the venting, what to check.
    assert kind in proc.stderr and "Check " in proc.stderr
    assert ("all chambers were vented" in proc.stderr) or ("watchdog vents" in proc.stderr)
    data, meta, events = read_run(tmp_path)
    fault = meta["fault"]
    assert fault["kind"] == kind
    check_log_complete(data, meta)
    injected = next(e for e in events if e.kind == "fault")
    vent = first_vent_after(events, injected.monotonic)
    assert vent.detail == vent_cause
    detected = fault["detected_monotonic"]
    assert detected >= injected.monotonic  # detected after it was injected
    if vent_cause == "command":
        # Vented within one control period of the detection.
        assert vent.monotonic - detected <= PERIOD, vent.monotonic - detected
    else:
        # Nothing reaches the device any more: its watchdog vents within its timeout
        # of the last command, which came at most one period before the detection.
        assert vent.monotonic - detected <= WATCHDOG, vent.monotonic - detected


@pytest.mark.slow
def test_angle_outside_limits_vents_and_exits_3(tmp_path):
    # The sine of eq. (37) reaches 0.5 rad; a 0.3 rad limit must trip on the way up.
    config = write_config(tmp_path, "\n[limits]\nangle_max = 0.3\n")
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine",
                            "--duration", "3", "--emulator-arg=--noise-rad=0", config=config)
    assert proc.returncode == 3, proc.stderr
    assert summary["fault"] == "angle_limit" and "all chambers were vented" in proc.stderr
    data, meta, events = read_run(tmp_path)
    fault = meta["fault"]
    check_log_complete(data, meta)
    # 0.5 sin(t) = 0.3 at t = 0.64 s; tracking lag and the 40 Hz frames delay it a little.
    assert 0.6 <= fault["t"] <= 1.0
    vent = first_vent_after(events, fault["detected_monotonic"])
    assert vent.detail == "command" and vent.monotonic - fault["detected_monotonic"] <= PERIOD


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_vents_first_then_stops_with_exit_130(tmp_path, sig):
    config = write_config(tmp_path)
    proc = subprocess.Popen(hil_command(tmp_path, "--controller", "observer", "--reference", "sine",
                                        "--duration", "20", config=config),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
    live = tmp_path / "live.csv"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:  # wait until the loop runs (rows streamed)
        if live.exists() and live.read_text().count("\n") > 30:
            break
        time.sleep(0.05)
    else:
        proc.kill()
        pytest.fail("the HIL loop did not start streaming rows")
    sent = time.monotonic()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "interrupted" in err and sig.name in err and "all chambers were vented" in err
    data, meta, events = read_run(tmp_path)
    fault = meta["fault"]
    assert fault["kind"] == "interrupted"
    assert meta["stop_reason"] == "interrupted"  # was recorded as plant_error
    check_log_complete(data, meta)
    # The flag is checked every tick: detected within a period of the signal ...
    assert fault["detected_monotonic"] - sent <= PERIOD + 0.005
    # ... and vented within a period of the detection.
    vent = first_vent_after(events, fault["detected_monotonic"])
    assert vent.detail == "command" and vent.monotonic - fault["detected_monotonic"] <= PERIOD


@pytest.mark.slow
def test_the_fault_line_comes_before_the_results_are_saved(tmp_path):
    # The operator reads the fault and whether the chambers were vented first; saving
    # and plotting take seconds.
    from softarm.experiments import hil
    from softarm.rig.config import load_config

    config = load_config(write_config(tmp_path), hil.config_overrides(
        hil.build_parser().parse_args(["--emulator", "--controller", "observer", "--reference", "sine"])))
    announced = []

    def announce(message):
        # metadata.json is written first (status "running"), so that an interrupted save is still
        # described: "saved" means the final time series and metadata.
        meta = tmp_path / "metadata.json"
        running = json.loads(meta.read_text())["status"] == "running" if meta.exists() else True
        saved = (tmp_path / "timeseries.csv").exists() or not running
        announced.append((message, saved, (tmp_path / "plots").exists()))

    outcome = hil.run_experiment(config, hil.build_controller("observer", config), hil.build_reference("sine"),
                                 duration=3.0, out_dir=tmp_path, emulator=True,
                                 emulator_args=[f"--stall-after={FAULT_AT}"], plots=True,
                                 reference_name="sine", config_path=str(write_config(tmp_path)),
                                 announce=announce)
    assert outcome.exit_code == 3
    assert len(announced) == 1
    message, saved, plotted = announced[0]
    assert message.startswith(outcome.result.fault.kind) and "vent" in message
    assert not saved and not plotted
    assert (tmp_path / "timeseries.csv").exists() and (tmp_path / "plots").exists()
    assert json.loads((tmp_path / "metadata.json").read_text())["status"] == "plant_error"
