"""The shipped Figure 5 study reproduces the paper's mismatch claim, read from its table.

The paper (Figure 5, docs/model.md section 3): with the observer-based
controller the step is tracked with zero steady-state error whatever the
mismatch in the Bouc-Wen parameters, Delta (on A, beta, gamma) from 0.5 to
1.5 and the plant's n from 1 to 4. The study runs 20 s; the error decays
exponentially (measured: ~1e-5 rad at 10 s, ~1e-8 rad at 20 s, ~1e-12 rad
at 30 s for Delta = 1.5, n = 3), so "zero" is asserted as a mean error over
the last second below 1e-6 rad (2e-6 of the 0.5 rad step).
"""

import pytest

from support import REPO_ROOT
from softarm.experiments.study_file import load_study
from softarm.experiments.sweep import run_study

STUDY = REPO_ROOT / "examples" / "studies" / "figure5_mismatch.toml"


@pytest.mark.slow
def test_figure5_zero_steady_state_error_over_the_whole_mismatch_range(tmp_path):
    study = load_study(STUDY)
    table = run_study(study, serial=True, out_dir=tmp_path / "out", plots=False)
    rows = table.rows
    deltas = sorted({r["Delta"] for r in rows})
    exponents = sorted({r["plant.n"] for r in rows})
    assert deltas[0] == 0.5 and deltas[-1] == 1.5 and exponents == [1.0, 2.0, 3.0, 4.0]
    assert len(rows) == len(deltas) * len(exponents)
    for r in rows:
        assert r["status"] == "completed", r
        assert abs(r["ss_error"]) < 1e-6, (r["Delta"], r["plant.n"], r["ss_error"])
        # The step is really tracked (it settles within 2 % of 0.5 rad in a few seconds).
        assert r["settling_time"] < 5.0, r
    # The mismatch is real: the transient differs across the grid.
    iae = [r["iae"] for r in rows]
    assert max(iae) > 1.05 * min(iae)
