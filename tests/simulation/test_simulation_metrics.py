"""Metrics on series whose values are known in closed form."""

import math

import numpy as np
import pytest

from softarm.simulation.metrics import compute_metrics


def test_sine_error_has_textbook_rmse_and_iae():
    # e = A sin(t) over whole periods: RMSE = A / sqrt(2), IAE = 4A per period.
    t = np.linspace(0.0, 4 * math.pi, 40001)
    e = 0.01 * np.sin(t)
    m = compute_metrics(t, e, 0.5 * np.sin(t))
    assert m.rmse == pytest.approx(0.01 / math.sqrt(2), rel=1e-4)
    assert m.iae == pytest.approx(2 * 4 * 0.01, rel=1e-6)
    assert m.max_abs_error == pytest.approx(0.01, rel=1e-6)
    assert m.samples == 40001
    # 0.01 rad is within 2 % of the 0.5 rad reference everywhere: settled from the start.
    assert m.settling_time == 0.0


def test_settling_time_is_first_time_inside_the_band_for_good():
    # e = exp(-t) against a unit step: the 2 % band is entered at t = ln(50).
    t = np.linspace(0.0, 10.0, 100001)
    m = compute_metrics(t, np.exp(-t), np.ones_like(t))
    assert m.settling_time == pytest.approx(math.log(50.0), abs=2e-4)


def test_settling_time_nan_when_never_settled_or_zero_reference():
    t = np.linspace(0.0, 1.0, 11)
    assert math.isnan(compute_metrics(t, np.full(11, 0.5), np.ones(11)).settling_time)
    assert math.isnan(compute_metrics(t, np.zeros(11), np.zeros(11)).settling_time)
    # Leaving the band at the very end also means not settled.
    e = np.zeros(11)
    e[-1] = 1.0
    assert math.isnan(compute_metrics(t, e, np.ones(11)).settling_time)


def test_empty_and_mismatched_series():
    m = compute_metrics([], [], [])
    assert m.samples == 0 and math.isnan(m.rmse) and math.isnan(m.iae)
    with pytest.raises(ValueError, match="equally long"):
        compute_metrics([0.0, 1.0], [0.0], [0.0, 1.0])
