"""The one-parameter family of equivalent sets (z scaled by lambda), checked by simulation."""

import numpy as np
import pytest

from softarm.identification.normalisation import DEFAULT_NORMALISATION, Normalisation, scale_z, to_normalisation
from softarm.identification.simulate import MODEL_PARAMETERS, Simulator, parameter_vector


@pytest.mark.parametrize("lam", [0.5, 0.77, 1.6])
def test_scaled_sets_give_the_same_angle(truth, lam):
    t = np.arange(0.0, 20.0001, 0.025)
    u = 9e-4 * np.sin(0.9 * t[:-1]) + 4e-4 * np.sin(3.3 * t[:-1])
    sim = Simulator(t, u, {"L": truth.L, "m": truth.m, "g": truth.g})
    values = dict(zip(MODEL_PARAMETERS, parameter_vector(truth)))
    scaled = scale_z(values, lam)
    q, z = sim.simulate([values[n] for n in MODEL_PARAMETERS])
    q2, z2 = sim.simulate([scaled[n] for n in MODEL_PARAMETERS])
    assert np.ptp(q) > 0.3
    # Exact equivalence: only round-off and RK4 differences (the maps are exact for the ODE).
    assert np.max(np.abs(q2 - q)) < 1e-9
    assert np.max(np.abs(z2 - lam * z)) < 1e-9
    # Not a trivial map: the parameters changed.
    assert abs(scaled["alpha"] - values["alpha"]) > 0.01


def test_normalisations(truth):
    values = dict(zip(MODEL_PARAMETERS, parameter_vector(truth)))
    mapped = to_normalisation(values)
    assert mapped["A"] == pytest.approx(DEFAULT_NORMALISATION.value, rel=1e-12)
    bound = Normalisation("bound", 0.4)
    m2 = to_normalisation(values, bound)
    assert (m2["A"] / (m2["beta"] + m2["gamma"])) ** (1 / m2["n"]) == pytest.approx(0.4, rel=1e-12)
    with pytest.raises(ValueError):
        Normalisation("beta", 1.0)
