"""Result files: CSV (FMPy-readable), JSON metadata, plots, atomic writes."""

import json
import os

import numpy as np
import pytest
from fmpy.util import read_csv

from softarm.simulation import run_loop
from softarm.simulation.plots import elastic_moment
from softarm.simulation.files import atomic_write, write_csv
from softarm.simulation.results import run_metadata, write_results
from test_simulation_loop import PD, ExactIntegrator, step_reference


@pytest.fixture(scope="module")
def pd_run():
    return run_loop(ExactIntegrator(fail_at=0.3), PD(), step_reference, duration=1.0)


PARAMS = {"alpha": 0.62, **{f"k[{i + 1}]": c for i, c in
                            enumerate((0.91e-4, 21e-4, 21e-4, 18e-4, 7.3e-4, 1.2e-4))},
          "symmetricStiffness": True}


def test_csv_round_trips_exactly_through_fmpy(tmp_path, pd_run):
    path = write_csv(tmp_path / "ts.csv", pd_run.data)
    back = read_csv(path)
    assert back.dtype.names[0] == "time" and back.dtype.names[1:] == pd_run.data.dtype.names[1:]
    np.testing.assert_array_equal(back["time"], pd_run.data["t"])
    np.testing.assert_array_equal(back["q"], pd_run.data["q"])  # repr() floats: exact
    assert np.all(np.isnan(back["z"]) == np.isnan(pd_run.data["z"]))


def test_write_results_files_parse(tmp_path, pd_run):
    meta = run_metadata(pd_run, controller=PD(), duration=1.0, extra={"scenario": "unit"})
    files = write_results(tmp_path / "out", pd_run, meta, plant_parameters=PARAMS, title="PD")
    assert set(files) == {"csv", "json", "png", "pdf"}
    loaded = json.loads(files["json"].read_text())
    assert loaded["stop_reason"] == "plant_error" and loaded["scenario"] == "unit"
    assert loaded["metrics"]["rmse"] == pytest.approx(pd_run.metrics.rmse, rel=1e-15)
    assert loaded["controller"]["kp"] == 400.0 and loaded["versions"]["fmpy"]
    assert files["png"].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert files["pdf"].read_bytes()[:5] == b"%PDF-"
    # No temporary files are left behind.
    assert not [p for p in (tmp_path / "out").rglob("*.tmp")]


def test_atomic_write_keeps_old_file_when_writer_fails(tmp_path):
    target = tmp_path / "data.csv"
    target.write_text("old complete content\n")

    def half_then_crash(f):
        f.write("new partial")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_crash)
    assert target.read_text() == "old complete content\n"
    assert os.listdir(tmp_path) == ["data.csv"]


def test_elastic_moment_matches_spec_formula():
    # docs/model.md section 1: alpha K(|q|) q + (1 - alpha) K(|q|) z, evaluated by hand at q = -0.3, z = 0.1.
    q, z = -0.3, 0.1
    k = (0.91e-4, 21e-4, 21e-4, 18e-4, 7.3e-4, 1.2e-4)
    K = sum(c * 0.3**i for i, c in enumerate(k))
    expected = 0.62 * K * q + 0.38 * K * z
    assert float(elastic_moment(q, z, PARAMS)) == pytest.approx(expected, rel=1e-14)


def test_json_has_no_nan(tmp_path):
    result = run_loop(ExactIntegrator(), PD(), step_reference, duration=0.0)
    meta = run_metadata(result)
    files = write_results(tmp_path, result, meta, plots=False)
    text = files["json"].read_text()
    assert "NaN" not in text and json.loads(text)["steps"] == 0


@pytest.mark.parametrize("with_zhat", [True, False])
def test_plots_of_a_run_without_measured_z(tmp_path, pd_run, with_zhat, monkeypatch):
    # The rig cannot measure z (NaN column); with an observer the panels use
    # zhat, without one (adaptive controller) the moment against the angle.
    from softarm.simulation import plots

    data = pd_run.data.copy()
    data["z"] = np.nan
    data["zhat"] = 0.01 * data["q"] if with_zhat else np.nan
    drawn = []
    real_save = plots.save_figure
    monkeypatch.setattr(plots, "save_figure", lambda fig, stem: drawn.append(fig) or real_save(fig, stem))
    files = plots.plot_run(data, tmp_path, PARAMS)
    assert files["png"].is_file()
    loop_panel = drawn[0].axes[4]
    assert loop_panel.get_title() == ("hysteresis loop (estimated)" if with_zhat else "moment against angle")
    (line,) = loop_panel.get_lines()
    expected = elastic_moment(data["q"], data["zhat"], PARAMS) if with_zhat else data["u"]
    np.testing.assert_array_equal(line.get_ydata(), expected)
