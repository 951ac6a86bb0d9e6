"""scripts/compare_controllers.py and scripts/reproduce_paper.py (importable mains)."""

import json

import pytest

from softarm.experiments import compare, paper


@pytest.fixture(autouse=True)
def headless(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")


def test_compare_controllers_prints_table_against_table_1(tmp_path, capsys):
    code = compare.main(["--out", str(tmp_path), "--no-plots"])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # Issue 3 section 3 bands, around the paper's Table 1 sine column (0.0002, 0.0098).
    assert 0.0001 <= summary["rmse"]["observer"] <= 0.0008
    assert 0.008 <= summary["rmse"]["adaptive"] <= 0.012
    assert summary["ratio_adaptive_to_observer"] >= 15
    assert summary["published"] == {"observer": 0.0002, "adaptive": 0.0098}
    assert "| adaptive baseline (33) | " in out and "0.0098" in out and "0.0002" in out
    assert (tmp_path / "observer" / "timeseries.csv").is_file()


def test_compare_controllers_writes_the_plot(tmp_path):
    summary = compare.compare_controllers(tmp_path, duration=1.0)
    assert (tmp_path / "comparison.png").read_bytes()[:4] == b"\x89PNG"
    assert (tmp_path / "comparison.pdf").read_bytes()[:5] == b"%PDF-"
    assert set(summary["stop_reason"].values()) == {"completed"}


def test_reproduce_paper_quick(tmp_path, capsys):
    code = paper.main(["--quick", "--out", str(tmp_path), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["duration_s"] == 5.0
    t1 = summary["table_1"]
    assert 0.0001 <= t1["observer"]["sim_sine"]["rmse"] <= 0.0008
    # Fig. 5: zero steady-state error under mismatch. In a 5 s quick run the
    # observer's error is still decaying (time constant ~1.3 s at Delta = 0.5
    # or 1.5): below 5e-3 rad over the last second; the 20 s test asserts 1e-5.
    for delta, row in summary["mismatch_delta"]["observer"].items():
        assert row["steady_state_error"] < 5e-3, delta
    for direction in ("lateral", "axial"):
        assert set(summary["tip_load"][direction]["observer"]["step"]) == {"0", "10"}
    for name in ("summary.md", "fig3_step.png", "fig4_sine.pdf", "fig5_mismatch.png", "tip_load_sine.png",
                 "tip_load_sine_axial.png"):
        assert (tmp_path / name).is_file(), name
    assert "## Table 1" in out and "Unknowns" in (tmp_path / "summary.md").read_text()


def test_reproduce_paper_rejects_bad_duration(capsys):
    assert paper.main(["--duration", "-3", "--out", "unused"]) == 2
    assert "--duration must be > 0" in capsys.readouterr().err
