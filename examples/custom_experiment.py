"""Use SoftArm's classes in your own code: a mismatch experiment in a few lines.

The plant FMU gets a Bouc-Wen ``A`` scaled by 1.5 and a 5 g lateral tip load,
while the observer-based controller keeps the nominal model read from the
committed FMU; the loop, metrics and result files are the package's own.

Run it as a script (``python examples/custom_experiment.py``) or call
:func:`run` from your code (the tests do, with ``plots=False``).
"""

from pathlib import Path
from typing import Optional

from softarm import (FmuPlant, ObserverBasedController, StepReference, check_gains, nominal_parameters, plant_fmu,
                     run_loop, write_results)


def run(out_dir: Optional[Path] = None, duration: float = 5.0, plots: bool = True) -> dict:
    """Step of 0.4 rad under a 1.5x Bouc-Wen ``A`` and a 5 g lateral tip load.

    Parameters
    ----------
    out_dir
        Where to write ``timeseries.csv``, ``metadata.json`` and the plots;
        nothing is written when it is None.
    duration
        Run length [s].
    plots
        Write the PNG/PDF plots (only with ``out_dir``).

    Returns
    -------
    dict
        ``rmse`` and ``max_abs_error`` [rad], ``steps``, and whether the
        paper's gains satisfy Proposition 2 (they do not: ``gains_hold``).
    """
    nominal = nominal_parameters()
    controller = ObserverBasedController(nominal, dt=1e-3)
    plant = FmuPlant(plant_fmu(2), step_size=1e-3,
                     parameters={"A": 1.5 * nominal.A}, tip_load_g=5.0)
    try:
        result = run_loop(plant, controller, StepReference(amplitude=0.4), duration)
    finally:
        plant.close()
    if out_dir is not None:
        meta = {"example": "custom_experiment", "plant_overrides": {"A": 1.5 * nominal.A},
                "tip_load_g": 5.0}
        write_results(Path(out_dir), result, meta, plots=plots, title="Example: mismatch and tip load")
    verdict = check_gains(nominal, Kc=80.0, Lobs=3000.0, sigma=1.0, q_range=(-0.5, 0.5))
    return {"rmse": result.metrics.rmse, "max_abs_error": result.metrics.max_abs_error,
            "steps": result.steps, "completed": result.completed, "gains_hold": verdict.holds}


if __name__ == "__main__":
    print(run(Path("results") / "example"))
