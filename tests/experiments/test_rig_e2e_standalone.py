"""The standalone two-command path and what a lab engineer meets on it (real ptys, separate processes).

The emulator runs as ``scripts/rig_emulator.py --json`` on its own; the host
is ``scripts/hil_experiment.py`` given the two ports, as on the rig.
"""

import importlib.util
import json
import os
import subprocess
import time

import pytest

from softarm.emulator.faults import read_event_log
from support.rig_hil_runs import env, write_config
from support.rig_standalone import froze, hil_on_ports, standalone_emulator, wait_for_rows

PERIOD = 0.01


def first_vent_after(events, monotonic):
    vents = [e for e in events if e.kind == "vent" and e.monotonic >= monotonic - PERIOD]
    assert vents, f"the emulator saw no vent after the fault: {events}"
    return vents[0]


@pytest.mark.slow
@pytest.mark.parametrize("backend", ["pyserial", pytest.param("ndicapi", marks=pytest.mark.skipif(
    importlib.util.find_spec("ndicapy") is None, reason="ndicapi not installed"))])
def test_stray_bytes_on_the_tracker_line_fault_cleanly_with_venting(tmp_path, backend):
    # Bytes written into the tracker pty reach the emulated Aurora in front of the next
    # poll ("XYZBX:0801..."): it answers ERROR04 (bad CRC) to a BX. ndicapi's Python
    # wrapper crashed the host on that reply (rc 139, no VENT): ndicapi now runs in a
    # worker process, so the host sees a tracker fault, vents and exits 3.
    config = write_config(tmp_path, f'\n[tracker]\nbackend = "{backend}"\n')
    for attempt in range(2):
        events = tmp_path / f"standalone_events_{attempt}.jsonl"  # outside the run folder
        run_dir = tmp_path / f"run_{attempt}"
        proc, out, err, started = _stray_bytes_run(events, run_dir, config)
        # Once more only if the run stopped before the bytes were written while this
        # shared machine froze the host or the emulator (docs/hil.md, "Measured").
        if started or not froze(run_dir, events):
            break
    assert started, f"the HIL loop did not stream rows: {err}"
    assert proc.returncode == 3, (proc.returncode, err)
    summary = json.loads(out.splitlines()[-1])
    assert summary["fault"] == "serial_error", summary
    assert "all chambers were vented" in err
    meta = json.loads((run_dir / "metadata.json").read_text())
    log = read_event_log(events)
    assert meta["plant"]["tracker_backend"] == ("NdicapiBackend" if backend == "ndicapi" else "SerialBackend")
    vent = first_vent_after(log, meta["fault"]["detected_monotonic"])
    assert vent.detail == "command" and vent.monotonic - meta["fault"]["detected_monotonic"] <= PERIOD


def _stray_bytes_run(events, run_dir, config):
    with standalone_emulator(events, "--noise-rad=0.002") as ports:
        proc = subprocess.Popen(hil_on_ports(ports, run_dir, "--duration", "10", "--no-plots",
                                             "--config", str(config)),
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env())
        try:
            started = wait_for_rows(run_dir)
            if started:
                fd = os.open(ports["tracker_port"], os.O_WRONLY | os.O_NOCTTY)
                try:
                    os.write(fd, b"XYZ")
                finally:
                    os.close(fd)
            out, err = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        time.sleep(0.2)
    return proc, out, err, started


@pytest.mark.slow
def test_the_documented_two_command_path_works_with_defaults(tmp_path):
    # Exactly docs/hil.md: scripts/rig_emulator.py --json, then hil_experiment.py with its two
    # ports, no configuration file, default noise (0.005 rad) and default rest-pose capture
    # (40 frames). It used to fault at start-up (rest_pose) with the emulator's defaults.
    for attempt in range(2):
        events = tmp_path / "standalone_events.jsonl"
        events.unlink(missing_ok=True)
        with standalone_emulator(events) as ports:
            proc = subprocess.run(hil_on_ports(ports, tmp_path / "run", "--duration", "4", "--no-plots"),
                                  capture_output=True, text=True, env=env(), timeout=120)
        summary = json.loads(proc.stdout.splitlines()[-1])
        # Run once more only when this shared machine froze the host or the emulator.
        if summary["stop_reason"] == "completed" or not froze(tmp_path / "run", events):
            break
    assert proc.returncode == 0, (summary, proc.stderr)
    meta = json.loads((tmp_path / "run" / "metadata.json").read_text())
    assert summary["stop_reason"] == "completed" and summary["steps"] == 400
    stats = meta["rest_pose_stats"]
    # The noise the check measured is the emulator's default (0.005 rad per axis, 40 frames:
    # the estimate's standard error is about 10 %).
    assert stats["noise"] == pytest.approx(0.005, rel=0.35)
    # The sine of eq. (37) is tracked: the RMSE with 0.005 rad noise lies between the
    # noiseless (0.006-0.010 rad) and the 0.035 rad (0.032-0.033 rad) runs of docs/hil.md.
    assert 0.004 < summary["rmse"] < 0.033
