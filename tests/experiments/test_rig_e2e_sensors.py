"""Measured-pressure feedback, end to end: a board with sensors (emulated), a stuck regulator.

With ``--pressure-sensors`` the emulated board announces its sensors
(HELLO_REPLY_SENSED) and answers every request with ACK_MEASURED; its
regulators follow the setpoints with a 30 ms first-order lag and the physics
gets their outputs. The host logs the measured pressures (columns
``m1, m2, m3``) and faults when one stays off the commanded pressure by more
than ``limits.pressure_band`` for longer than ``limits.pressure_band_time``.
"""

import shutil

import numpy as np
import pytest

from support.rig_hil_runs import read_run, run_hil, write_config

pytestmark = pytest.mark.slow
BAND = "\n[limits]\npressure_band = 0.1\npressure_band_time = 0.2\n"


def test_measured_pressures_are_logged_and_follow_the_commanded_ones(tmp_path):
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine", "--duration", "4",
                            "--emulator-arg=--pressure-sensors", config=write_config(tmp_path, BAND))
    assert proc.returncode == 0 and summary["stop_reason"] == "completed", proc.stderr
    data, meta, _ = read_run(tmp_path)
    p, m = data["p1"], data["m1"]
    assert np.all(np.isfinite(m[1:]))
    # The measured pressure is the commanded one through a 30 ms lag: the largest
    # difference is the slew over 30 ms plus one period (rows carry the previous ACK).
    slew = np.max(np.abs(np.diff(p))) / 0.01
    assert np.max(np.abs(m[1:] - p[:-1])) <= slew * (0.03 + 0.01) + 0.002
    assert np.max(p) > 0.1


@pytest.mark.parametrize("board", ["python", pytest.param("native", marks=pytest.mark.skipif(
    shutil.which("gcc") is None, reason="no C compiler"))])
def test_a_stuck_regulator_is_a_pressure_mismatch_fault_and_vents(tmp_path, board):
    # board: the Python reference device, or the reference firmware's C core with its
    # read_pressure hook (the emulated sensors behind it).
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine", "--duration", "4",
                            "--emulator-arg=--pressure-sensors", "--emulator-arg=--stuck-regulator-after=1.0",
                            f"--emulator-arg=--pressure-firmware={board}", config=write_config(tmp_path, BAND))
    assert proc.returncode == 3 and summary["fault"] == "pressure_mismatch", proc.stderr
    assert "all chambers were vented" in proc.stderr and "chamber 1 measured" in proc.stderr
    data, meta, events = read_run(tmp_path)
    off = np.abs(data["m1"][1:] - data["p1"][:-1]) > 0.1
    first_off = data["time"][1:][np.argmax(off)]
    # Detected once the difference has lasted pressure_band_time (0.2 s); a row shows the ACK of
    # the setpoint before, hence one period either way.
    assert 0.2 - 0.01 - 1e-9 <= meta["fault"]["t"] - first_off <= 0.2 + 0.03
    vents = [e for e in events if e.kind == "vent" and e.monotonic >= meta["fault"]["detected_monotonic"] - 0.01]
    assert vents and vents[0].detail == "command"
