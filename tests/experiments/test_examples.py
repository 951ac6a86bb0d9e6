"""The examples in examples/ are importable functions; run them with plots off."""

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.util import read_csv

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "examples"))

import custom_experiment  # noqa: E402


def test_custom_experiment_runs_and_writes_what_it_reports(tmp_path):
    summary = custom_experiment.run(tmp_path, duration=2.0, plots=False)
    assert summary["completed"] and summary["steps"] == 2000
    # docs/model.md section 3: the paper's gains do not meet Proposition 2's condition.
    assert summary["gains_hold"] is False
    data = read_csv(str(tmp_path / "timeseries.csv"))
    assert len(data) == 2001
    # Independent recomputation of the reported RMSE from the written series
    # (same samples, so equal to rounding of the CSV's 17 significant digits).
    error = data["q_ref"] - data["q"]
    assert summary["rmse"] == pytest.approx(math.sqrt(np.mean(error**2)), rel=1e-9)
    assert summary["max_abs_error"] == pytest.approx(np.max(np.abs(error)), rel=1e-9)
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert meta["tip_load_g"] == 5.0
    assert not any(tmp_path.rglob("*.png"))  # plots off
