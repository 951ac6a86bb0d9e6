"""Logs made from the committed plant FMU: round-trip tests, benchmarks and examples.

:func:`fmu_log` runs the FMU (through :class:`softarm.plants.fmu.FmuPlant`
and the co-simulation loop) under a controller, samples the result at a
tracker rate and adds Gaussian angle noise: the data a rig with that
tracker would log, with the true Bouc-Wen state kept for checking.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

__all__ = ["fmu_log", "fmu_overrides"]


def fmu_overrides(params) -> dict:
    """FMU parameter overrides ``{"k[1]": ..., "D": ..., ...}`` of a :class:`~softarm.model.PlantParameters`."""
    values = {f"k[{i + 1}]": float(c) for i, c in enumerate(params.k)}
    values.update(L=params.L, m=params.m, g=params.g, D=params.D, alpha=params.alpha, A=params.A,
                  beta=params.beta, gamma=params.gamma, n=params.n,
                  symmetricStiffness=bool(params.symmetric_stiffness))
    return values


def fmu_log(plant: Mapping[str, object], controller, reference, duration: float,
            rate: float = 40.0, noise_rad: float = 0.0, seed: int = 0,
            plant_step: float = 1e-3, fmu=None) -> np.ndarray:
    """Run the FMU under ``controller`` and return a log sampled at ``rate``.

    Parameters
    ----------
    plant : mapping
        FMU parameter overrides (the truth).
    controller
        A controller object; its ``dt`` must be a whole multiple of ``1/rate``
        or equal to it, so that ``u`` is constant between log rows.
    reference
        The loop's reference.
    duration : float
        [s].
    rate : float
        Log rate [Hz] (40: the Aurora's frame rate).
    noise_rad : float
        Standard deviation of the Gaussian noise added to the logged angle [rad].
    seed : int
        Noise seed.

    Returns
    -------
    numpy structured array
        Fields ``t, q, u, q_true, z`` (``q`` noisy; ``u`` held over the next row).
    """
    from softarm.paths import plant_fmu
    from softarm.plants.fmu import FmuPlant
    from softarm.simulation.loop import run_loop

    fmu_plant = FmuPlant(fmu or plant_fmu(2), step_size=plant_step, parameters=dict(plant))
    try:
        result = run_loop(fmu_plant, controller, reference, duration)
    finally:
        fmu_plant.close()
    if not result.completed:
        raise RuntimeError(f"the FMU run stopped early: {result.message}")
    data = result.data
    every = int(round(1.0 / (rate * plant_step)))
    rows = data[::every]
    rng = np.random.default_rng(seed)
    out = np.zeros(len(rows), dtype=[(n, float) for n in ("t", "q", "u", "q_true", "z")])
    out["t"] = rows["t"]
    out["q_true"] = rows["q"]
    out["q"] = rows["q"] + rng.normal(0.0, noise_rad, len(rows)) if noise_rad > 0 else rows["q"]
    out["u"] = rows["u"]
    out["z"] = rows["z"]
    return out
