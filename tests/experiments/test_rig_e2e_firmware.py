"""A full HIL experiment against the reference firmware's C core.

The emulator (``--pressure-firmware native``) answers on the pressure port
with the firmware core (``firmware/core``, compiled with gcc); the firmware's
regulator outputs are the pressures that drive the FMU physics, and the
emulated Aurora reports the FMU's angle. The host is unchanged.
"""

import shutil

import pytest

from support.rig_hil_runs import read_run, run_hil, write_config

pytestmark = [pytest.mark.slow, pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")]


def test_sine_with_the_observer_against_the_native_firmware(tmp_path):
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine", "--duration", "6",
                            "--emulator-arg=--pressure-firmware=native", "--emulator-arg=--noise-rad=0",
                            config=write_config(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert summary["stop_reason"] == "completed" and summary["steps"] == 600
    # Without tracker noise the Python reference device gives 0.006-0.010 rad over 10 s
    # (docs/hil.md); the firmware holds the same setpoints, so the same band (+30 %).
    assert summary["rmse"] < 0.013
    data, meta, events = read_run(tmp_path)
    assert "--pressure-firmware=native" in meta["emulator"]["args"]
    vents = [e for e in events if e.kind == "vent"]
    assert vents and vents[-1].detail == "command"  # the host's VENT on the way out, handled by the firmware
    assert data["p1"].max() > 0.05  # the chambers were really driven


def test_a_stalled_link_to_the_native_firmware_vents_by_its_watchdog_or_the_hosts_vent(tmp_path):
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine", "--duration", "3",
                            "--emulator-arg=--pressure-firmware=native", "--emulator-arg=--stall-after=1.0",
                            config=write_config(tmp_path))
    assert proc.returncode == 3 and summary["fault"] == "heartbeat_ack", proc.stderr
    _, meta, events = read_run(tmp_path)
    vents = [e for e in events if e.kind == "vent" and e.monotonic >= meta["fault"]["detected_monotonic"] - 0.01]
    assert vents and vents[0].monotonic - meta["fault"]["detected_monotonic"] <= 0.1
