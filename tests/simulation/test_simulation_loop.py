"""The closed loop with plant and controller doubles (no FMU needed)."""

import math

import numpy as np
import pytest

from softarm.control.base import ReferenceSample
from softarm.plants.base import PlantError, PlantSample
from softarm.simulation import BASE_COLUMNS, Recorder, run_loop
from softarm.simulation.loop import hold_steps


class ExactIntegrator:
    """Plant double: q'' = u (unit inertia), integrated exactly for constant u."""

    def __init__(self, step_size=0.001, fail_at=None, extra=False, nan_at=None):
        self.step_size = step_size
        self.extra_columns = ("u_applied",) if extra else ()
        self.fail_at, self.nan_at = fail_at, nan_at
        self.calls = []

    def start(self, start_time=0.0):
        self.calls.append("start")
        self.t, self.q, self.qd, self.u = start_time, 0.0, 0.0, 0.0
        return PlantSample(self.t, self.q, self.qd, math.nan)

    def apply(self, u):
        self.u = u

    def advance(self):
        h = self.step_size
        self.q += self.qd * h + 0.5 * self.u * h * h
        self.qd += self.u * h
        self.t += h
        if self.fail_at is not None and self.t >= self.fail_at - 1e-12:
            raise PlantError("solver failed", self.t)
        if self.nan_at is not None and self.t >= self.nan_at - 1e-12:
            raise KeyboardInterrupt
        return PlantSample(self.t, self.q, self.qd, 0.1 * self.q)

    def extra_values(self):
        return (self.u,)

    def stop(self):
        self.calls.append("stop")


class ConstantController:
    """Controller double returning a fixed moment and counting its calls."""

    def __init__(self, dt=0.001, u=1.0):
        self.dt, self.u, self.calls, self.resets = dt, u, 0, 0

    def reset(self):
        self.resets += 1
        self.calls = 0

    def step(self, t, measurement, reference):
        self.calls += 1
        return self.u


class PD:
    """Controller double with a zhat attribute (set to the call count)."""

    def __init__(self, dt=0.001, kp=400.0, kd=40.0):
        self.dt, self.kp, self.kd, self.zhat = dt, kp, kd, 0.0

    def reset(self):
        self.zhat = 0.0

    def step(self, t, m, r):
        self.zhat += 1.0
        return r.ddq + self.kd * (r.dq - m.qd) + self.kp * (r.q - m.q)


def step_reference(t):
    return ReferenceSample(0.5, 0.0, 0.0)


def test_open_loop_matches_exact_solution_and_rows():
    plant, ctrl = ExactIntegrator(), ConstantController(u=2.0)
    result = run_loop(plant, ctrl, step_reference, duration=1.0)
    assert result.completed and result.steps == 1000
    assert result.data.dtype.names == BASE_COLUMNS
    assert len(result.data) == 1001
    # q = u t^2 / 2 for constant u from rest (exact for the double's integrator).
    assert result.data["q"][-1] == pytest.approx(1.0, abs=1e-12)
    assert result.data["t"][-1] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(result.data["error"], 0.5 - result.data["q"], atol=0)
    assert np.all(np.isnan(result.data["zhat"]))  # this controller has no zhat
    assert plant.calls == ["start", "stop"]
    assert ctrl.resets == 1 and ctrl.calls == 1001


def test_zero_order_hold_calls_controller_every_hold_steps():
    plant, ctrl = ExactIntegrator(step_size=0.001), ConstantController(dt=0.005)
    result = run_loop(plant, ctrl, step_reference, duration=0.1)
    # 100 steps, calls at k = 0, 5, ..., 100 -> 21 calls.
    assert ctrl.calls == 21 and result.info["hold_steps"] == 5


@pytest.mark.parametrize("dt", [0.0015, 0.0005, -0.001, 0.0])
def test_controller_dt_must_be_multiple_of_step(dt):
    with pytest.raises(ValueError, match="dt"):
        hold_steps(dt, 0.001)


def test_pd_tracks_step_and_metrics_are_consistent():
    result = run_loop(ExactIntegrator(), PD(), step_reference, duration=2.0)
    e = result.data["error"]
    # Reference values recomputed here from the recorded error.
    assert result.metrics.rmse == pytest.approx(math.sqrt(np.mean(e**2)), rel=1e-12)
    assert result.metrics.max_abs_error == pytest.approx(0.5, abs=1e-12)  # at t = 0
    # Critically damped PD (kp = 400, kd = 40): e(t) = 0.5 (1 + 20 t) exp(-20 t);
    # the 2 % band (0.01 rad) is entered near t = 0.29 s.
    assert 0.25 < result.metrics.settling_time < 0.33
    # IAE of 0.5 (1 + 20 t) exp(-20 t) over [0, inf) is 0.5 * 2/20 = 0.05 rad s.
    assert result.metrics.iae == pytest.approx(0.05, rel=0.02)
    assert result.data["zhat"][-1] == 2001.0


def test_plant_error_stops_first_and_keeps_rows():
    plant = ExactIntegrator(fail_at=0.25, extra=True)
    result = run_loop(plant, ConstantController(), step_reference, duration=1.0)
    assert result.stop_reason == "plant_error"
    assert result.fault_time == pytest.approx(0.25)
    assert "t = 0.25 s" in result.message
    assert plant.calls == ["start", "stop"]
    assert len(result.data) == 250 and result.data["t"][-1] == pytest.approx(0.249)
    assert result.data.dtype.names == BASE_COLUMNS + ("u_applied",)


def test_keyboard_interrupt_is_reported_not_raised():
    plant = ExactIntegrator(nan_at=0.1)
    result = run_loop(plant, ConstantController(), step_reference, duration=1.0)
    assert result.stop_reason == "interrupted" and plant.calls[-1] == "stop"
    assert len(result.data) == 100


def test_non_finite_control_stops_the_plant():
    plant = ExactIntegrator()
    result = run_loop(plant, ConstantController(u=math.nan), step_reference, duration=1.0)
    assert result.stop_reason == "controller_error" and plant.calls == ["start", "stop"]
    assert len(result.data) == 0 and math.isnan(result.metrics.rmse)


def test_streaming_recorder_writes_rows_during_run(tmp_path):
    path = tmp_path / "live.csv"
    plant = ExactIntegrator(fail_at=0.5)
    recorder = Recorder(BASE_COLUMNS, stream_path=path, flush_rows=7)
    result = run_loop(plant, ConstantController(), step_reference, 1.0, recorder=recorder)
    lines = path.read_text().splitlines()
    assert lines[0] == ",".join(("time",) + BASE_COLUMNS[1:])
    assert len(lines) - 1 == len(result.data) == 500
    np.testing.assert_array_equal(np.loadtxt(path, delimiter=",", skiprows=1)[:, 2], result.data["q"])


def test_recorder_flushes_by_row_count(tmp_path):
    path = tmp_path / "live.csv"
    rec = Recorder(("t", "x"), stream_path=path, flush_rows=3, flush_interval_s=1e6)
    for i in range(5):
        rec.append((float(i), 2.0 * i))
    # 3 rows are flushed, 2 are pending (the interval is huge).
    assert len(path.read_text().splitlines()) == 1 + 3
    rec.close()
    rec.close()
    assert len(path.read_text().splitlines()) == 1 + 5


def test_recorder_rejects_bad_columns_listing_all_problems():
    with pytest.raises(ValueError) as info:
        Recorder(("x", "x"), flush_rows=0)
    text = str(info.value)
    assert "first column" in text and "duplicate" in text and "flush_rows" in text
