"""End to end over real pseudo-terminals: the HIL script against the rig emulator.

Each test runs ``scripts/hil_experiment.py --emulator`` as a subprocess (which
starts ``softarm.emulator.rig`` as its own subprocess with the committed
FMU as the physics) and compares with a co-simulation of the same rig chain
(tests/support/rig_cosim.py: same actuation, 40 Hz frames, noise and velocity
estimator) run in the test.
"""

import numpy as np
import pytest

from support.rig_cosim import CosimRig
from support.rig_hil_runs import assert_on_the_tick_grid, read_run, run_hil
from softarm.paths import plant_fmu
from softarm.plants.fmu import FmuPlant
from softarm.rig.config import load_config
from softarm.experiments.hil import build_controller, build_reference
from softarm.simulation.loop import run_loop

DURATION = 10.0
PERIOD = 0.01  # the default control rate, 100 Hz
SEEDS = range(8)


def cosim_rmse_band(noise_rad):
    """RMSE of the co-simulated rig chain over 8 seeds (noise and tracker poll phase)."""
    config = load_config(None, {"ports.pressure_port": "x", "ports.tracker_port": "x"})
    rmses = []
    for seed in SEEDS:
        plant = CosimRig(FmuPlant(plant_fmu(2), step_size=1e-3), config, noise_rad, seed)
        result = run_loop(plant, build_controller("observer", config), build_reference("sine"), DURATION)
        assert result.completed, result.message
        rmses.append(result.metrics.rmse)
    return min(rmses), max(rmses)


@pytest.mark.slow
@pytest.mark.parametrize("noise_rad", [0.035, 0.0])
def test_sine_with_the_observer_tracks_like_the_cosimulated_rig(tmp_path, noise_rad):
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine",
                            "--duration", str(DURATION), f"--emulator-arg=--noise-rad={noise_rad}")
    assert proc.returncode == 0, proc.stderr
    assert summary["stop_reason"] == "completed" and summary["steps"] == 1000
    low, high = cosim_rmse_band(noise_rad)
    # Tolerance: the HIL RMSE must fall in the co-simulated band widened by 30 %
    # on each side. The band (8 seeds) covers the noise realisation and the
    # tracker poll phase, which set most of the spread (measured: 0.026-0.044
    # rad with 0.035 rad noise, 0.006-0.012 rad without); the 30 % covers
    # what the co-simulation does not model (scheduling jitter, pty latency).
    assert 0.7 * low <= summary["rmse"] <= 1.3 * high, (summary["rmse"], low, high)
    # The paper's experimental RMSE of this controller on the real rig is 0.102 rad
    # (Table 1); the emulated rig with the Aurora's noise must not be worse.
    assert summary["rmse"] < 0.102
    data, meta, events = read_run(tmp_path)
    assert len(data) == 1001
    assert_on_the_tick_grid(data["time"], PERIOD, meta["pacing"]["missed_deadlines"])
    assert np.all(np.isnan(data["z"]))  # the rig cannot measure z
    assert meta["controller"]["class"].endswith("ObserverBasedController")
    assert meta["dt_controller_s"] == pytest.approx(PERIOD)
    assert meta["fault"] is None and meta["pacing"]["ticks"] == 1000
    # Venting on a normal exit: the emulator saw the VENT command.
    assert [e.detail for e in events if e.kind == "vent"][:1] == ["command"]
    for key in ("rmse", "iae", "max_abs_error", "steps", "wall_time_s", "period_jitter_p99_ms",
                "missed_deadlines"):
        assert key in summary
    assert not (tmp_path / "live.csv").exists()  # replaced by the final timeseries.csv


@pytest.mark.slow
def test_a_faster_loop_rate_runs_the_controller_at_that_rate(tmp_path):
    proc, summary = run_hil(tmp_path, "--controller", "observer", "--reference", "sine",
                            "--duration", "3", "--rate", "250")
    assert proc.returncode == 0, proc.stderr
    assert summary["steps"] == 750
    data, meta, _ = read_run(tmp_path)
    assert meta["dt_controller_s"] == pytest.approx(1 / 250)  # controller dt = 1/rate
    assert_on_the_tick_grid(data["time"], 1 / 250, meta["pacing"]["missed_deadlines"])
    # Same bound as above: the paper's experimental RMSE of this controller (Table 1).
    assert summary["rmse"] < 0.102


@pytest.mark.slow
def test_adaptive_controller_tracks_on_the_emulated_rig(tmp_path):
    """The adaptive baseline with the rig tuning ([controller] defaults: the
    paper's experiment Gamma, F = 5e-5) completes the sine on the emulator.
    With the simulation's F = 1.5e-4 the 40 Hz frames and the estimator's lag
    make the loop unstable (angle limit tripped near 3 s: the co-simulated
    chain shows the same), which is why the rig default is lower."""
    proc, summary = run_hil(tmp_path, "--controller", "adaptive", "--reference", "sine",
                            "--duration", "8", "--emulator-arg=--paper-noise")
    assert proc.returncode == 0, proc.stderr
    assert summary["stop_reason"] == "completed"
    # Paper, Table 1: the adaptive controller's experimental sine RMSE is
    # 0.2030 rad; the emulated rig (0.035 rad noise) must do no worse
    # (measured 0.076-0.080 rad over 10 s; the co-simulated chain gives
    # 0.069-0.083 rad over 8 seeds).
    assert summary["rmse"] < 0.203
    config = load_config(None, {"ports.pressure_port": "x", "ports.tracker_port": "x",
                                "controller.adaptive_F": 1.5e-4})
    plant = CosimRig(FmuPlant(plant_fmu(2), step_size=1e-3), config, 0.035, 0)
    unstable = run_loop(plant, build_controller("adaptive", config), build_reference("sine"), 8.0)
    # The simulation's F on the same chain: the error grows past 0.3 rad RMS
    # (measured 0.57 rad), against < 0.01 rad with the true velocity at 100 Hz.
    assert unstable.metrics.rmse > 0.3
