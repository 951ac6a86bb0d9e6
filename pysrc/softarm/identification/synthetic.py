"""Logs made from the committed plant FMU: round-trip tests, benchmarks and examples.

:func:`fmu_log` runs the FMU (through :class:`softarm.plants.fmu.FmuPlant`
and the co-simulation loop) under a controller, samples the result at a
tracker rate and adds Gaussian angle noise: the data a rig with that
tracker would log, with the true Bouc-Wen state kept for checking.
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

__all__ = ["excitation_log", "fmu_log", "fmu_overrides", "log_data", "tracking_log"]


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


def log_data(raw: np.ndarray, name: str = "synthetic"):
    """A :func:`fmu_log` array as the identification's :class:`~softarm.identification.logs.LogData`."""
    from softarm.identification.logs import LogData

    return LogData(name, "", "timeseries", raw["t"], raw["u"][:-1], raw["t"], raw["q"], rows=len(raw))


def excitation_log(truth, model, duration: float = 60.0, noise_rad: float = 0.0, phases: int = 0,
                   seed: int = 0, name: str = "excitation", amplitude: float = 0.45):
    """The default identification experiment on the FMU with ``truth``, logged at 40 Hz.

    Open loop (``OpenLoopController`` on ``model``, 40 Hz):
    :func:`~softarm.excitation.identification_excitation` with multisine
    phases ``phases`` and peak ``amplitude`` [rad], its multisine lasting the
    log's last ``duration - 20`` s.
    ``truth`` and ``model`` are :class:`~softarm.model.PlantParameters`.
    """
    from softarm.control.open_loop import OpenLoopController
    from softarm.excitation import identification_excitation

    excitation = identification_excitation(amplitude=amplitude, seed=phases, multisine_duration=duration - 20.0)
    controller = OpenLoopController(model, dt=0.025, excitation=excitation)
    raw = fmu_log(fmu_overrides(truth), controller, lambda t: (0.0, 0.0, 0.0), duration,
                  noise_rad=noise_rad, seed=seed)
    return log_data(raw, name)


def tracking_log(truth, model, duration: float = 60.0, noise_rad: float = 0.0, seed: int = 0,
                 name: str = "tracking"):
    """A closed-loop log: the observer-based controller on ``model`` tracking the paper's sine at 40 Hz."""
    from softarm.control.observer_based import ObserverBasedController
    from softarm.references import SineReference

    raw = fmu_log(fmu_overrides(truth), ObserverBasedController(model, dt=0.025), SineReference(), duration,
                  noise_rad=noise_rad, seed=seed)
    return log_data(raw, name)
