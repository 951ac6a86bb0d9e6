"""One run of a study, alone: its whole result folder (time series, metadata, plots) from its row."""

from __future__ import annotations

from softarm.experiments.runner import run_scenario
from softarm.experiments.study import Study, comm_step, rig_config

__all__ = ["rerun"]


def rerun(study: Study, run: int, out_dir, plots: bool = True):
    """Re-run one run of a study alone and write its full result folder (time series, plots).

    Returns ``(RunResult, metadata, files)`` of
    :func:`~softarm.experiments.scenario.run_scenario`.
    """
    spec = study.run(run)
    settings = spec.settings
    chain = settings.get("rig_chain")
    scenario = study.scenario(spec)
    factory = None
    if chain is not None:
        from softarm.plants.fmu import FmuPlant
        from softarm.plants.rig_chain import RigChain

        def factory(scn):
            from softarm.model import PlantParameters

            physics = FmuPlant(scn.fmu_path(), step_size=comm_step(settings),
                               parameters=scn.plant, tip_load_g=scn.tip_load_g,
                               tip_load_direction=scn.tip_load_direction)
            rig = RigChain(physics, rig_config(chain, settings), float(chain["noise_rad"]),
                           seed=spec.seed, record_truth=True)
            rig.nominal_parameters = PlantParameters.from_fmu(scn.fmu_path())
            return rig
    return run_scenario(scenario, out_dir=out_dir, plots=plots, stream=False, plant_factory=factory,
                        extra_metadata={"study": study.source, "run": spec.to_dict()})
