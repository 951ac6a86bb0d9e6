"""Comparing an identified parameter set with a known truth (round trips, benchmarks).

The moments compared are the same for every member of the equivalent family
(:mod:`~softarm.identification.normalisation`): the elastic moment
``alpha K(q) q`` and the hysteretic moment ``(1-alpha) K(q) z`` along a run
(``z`` simulated with each set's own parameters), so they need no mapping.
"""

from __future__ import annotations

from typing import Dict, Mapping

import numpy as np

from softarm.identification.normalisation import Normalisation, to_normalisation
from softarm.identification.simulate import MODEL_PARAMETERS, Simulator, parameter_vector

__all__ = ["controller_rmse", "elastic_moment_error", "hysteretic_moment_error", "sigma_distances"]


def _stiffness(values: Mapping[str, float], q):
    s = np.abs(q)
    k = [values[f"k{i}"] for i in range(1, 7)]
    return k[0] + s * (k[1] + s * (k[2] + s * (k[3] + s * (k[4] + s * k[5]))))


def elastic_moment_error(values: Mapping[str, float], truth: Mapping[str, float], q_range) -> float:
    """RMS of ``alpha K(q) q`` minus the truth's over ``q_range``, relative to the truth's range."""
    q = np.linspace(q_range[0], q_range[1], 401)
    est = values["alpha"] * _stiffness(values, q) * q
    ref = truth["alpha"] * _stiffness(truth, q) * q
    return float(np.sqrt(np.mean((est - ref) ** 2)) / np.ptp(ref))


def hysteretic_moment_error(values: Mapping[str, float], truth: Mapping[str, float], log, geometry) -> float:
    """RMS of ``(1-alpha) K(q) z`` minus the truth's along ``log``'s input, relative to the truth's range."""
    sim = Simulator(log.t, log.u, geometry)
    out = []
    for v in (values, truth):
        q, z = sim.simulate([v[n] for n in MODEL_PARAMETERS])
        out.append((1 - v["alpha"]) * _stiffness(v, q) * z)
    return float(np.sqrt(np.mean((out[0] - out[1]) ** 2)) / np.ptp(out[1]))


def sigma_distances(result, truth: Mapping[str, float], normalisation: Normalisation) -> Dict[str, float]:
    """``(estimate - truth mapped into the normalisation) / stderr`` of each estimated parameter."""
    mapped = to_normalisation(truth, normalisation)
    return {n: (result.values[n] - mapped[n]) / result.stderr[n] for n in result.free}


def controller_rmse(model, plant_overrides: Mapping[str, object], duration: float = 20.0) -> float:
    """RMSE of the observer-based controller designed on ``model`` against the FMU with ``plant_overrides``.

    The paper's sine (eq. 37), paper gains, 1 ms control period.
    """
    from softarm.control.observer_based import ObserverBasedController
    from softarm.paths import plant_fmu
    from softarm.plants.fmu import FmuPlant
    from softarm.references import SineReference
    from softarm.simulation.loop import run_loop

    plant = FmuPlant(plant_fmu(2), step_size=1e-3, parameters=dict(plant_overrides))
    try:
        result = run_loop(plant, ObserverBasedController(model, dt=1e-3), SineReference(), duration)
    finally:
        plant.close()
    if not result.completed:
        raise RuntimeError(result.message)
    return float(result.metrics.rmse)


def values_of(params) -> Dict[str, float]:
    """:data:`MODEL_PARAMETERS` of a :class:`~softarm.model.PlantParameters` as a dict."""
    return dict(zip(MODEL_PARAMETERS, parameter_vector(params).tolist()))
