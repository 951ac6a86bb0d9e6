"""Synthetic round trips (issue acceptance): FMU logs of a perturbed arm, identified back.

The logs: the committed FMU with the parameters of ``conftest.truth`` (20-40 % away
from nominal), open-loop identification excitation (60 s, 40 Hz), Gaussian
angle noise; validation on another multisine phase and noise seed. The
moments compared do not depend on the normalisation
(``softarm.identification.evaluate``). ``benchmarks/identify.py`` prints the
same figures and the controller comparison.
"""

import numpy as np
import pytest

from softarm.identification.cli import DEFAULT_FREE, identify
from softarm.identification.evaluate import (elastic_moment_error, hysteretic_moment_error,
                                             sigma_distances, values_of)
from softarm.identification.normalisation import DEFAULT_NORMALISATION
from softarm.identification.synthetic import excitation_log

pytestmark = pytest.mark.slow


def _logs(nominal, truth, noise):
    return [excitation_log(truth, nominal, 60.0, noise, phases=phases, seed=k + 1, name=f"synthetic-{k}")
            for k, phases in enumerate((0, 7))]


def _identify(nominal, truth, noise):
    est, val = _logs(nominal, truth, noise)
    fixed = {"A": DEFAULT_NORMALISATION.value, "n": truth.n}
    free = [n for n in DEFAULT_FREE if n != "n"]
    return est, val, identify([est], [val], nominal, free, fixed, DEFAULT_NORMALISATION)


@pytest.mark.parametrize("noise, elastic_goal", [(0.005, 0.05), (0.035, 0.10)])
def test_round_trip(nominal, truth, noise, elastic_goal):
    est, val, outcome = _identify(nominal, truth, noise)
    result = outcome["result"]
    tv = values_of(truth)
    # Validation RMSE within 1.2x the noise floor, and far below the nominal model's.
    assert outcome["validation_rmse_rad"] <= 1.2 * noise
    if noise == 0.005:
        assert outcome["nominal_validation_rmse_rad"] > 3 * noise  # the test discriminates
    q_range = (float(np.min(est.meas_q)), float(np.max(est.meas_q)))
    assert elastic_moment_error(result.values, tv, q_range) <= elastic_goal
    if noise == 0.005:
        geometry = {"L": truth.L, "m": truth.m, "g": truth.g}
        assert hysteretic_moment_error(result.values, tv, val, geometry) <= 0.10
    # Each estimate within 3 standard errors of the truth mapped into the normalisation (A = 0.15).
    assert max(abs(v) for v in sigma_distances(result, tv, DEFAULT_NORMALISATION).values()) <= 3.0
    # The data do not determine the split of the stiffness into elastic and hysteretic parts
    # (docs/identification.md section 3): the report must say so.
    undetermined = [w for w in outcome["warnings"] if w.startswith("not determined")]
    assert undetermined and "alpha" in undetermined[0]
    assert "D" not in undetermined[0].split(":")[1]
