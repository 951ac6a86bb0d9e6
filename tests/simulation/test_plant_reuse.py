"""An FMU instance reused across runs (reset, not re-instantiated) gives bitwise
the trajectories of a fresh instance, whatever ran on it before.

The sweep workers rely on this: each keeps one extracted FMU and one instance
and changes parameters and loads between runs with ``FmuPlant.configure``.
"""

import numpy as np
import pytest

from softarm.control import make_controller
from softarm.model import PlantParameters
from softarm.paths import plant_fmu
from softarm.plants.fmu import FmuPlant, PlantConfigError
from softarm.references import make_reference
from softarm.simulation.loop import run_loop

RUNS = [
    dict(parameters={"A": 0.075, "n": 2.0}, tip_load_g=30.0),
    dict(parameters={}, tip_load_g=0.0),
    dict(parameters={"beta": 1.4}, tip_load_g=15.0, tip_load_direction="axial"),
]


def run(plant, controller_name="observer"):
    nominal = PlantParameters.from_fmu(plant.fmu_path)
    result = run_loop(plant, make_controller(controller_name, nominal, dt=1e-3),
                      make_reference("sine"), 1.0)
    assert result.completed, result.message
    return result.data


@pytest.mark.parametrize("version", [2, 3])
def test_run_reset_rerun_is_bitwise_a_fresh_instance(version):
    fresh = []
    for settings in RUNS:
        with FmuPlant(plant_fmu(version), **settings) as plant:
            fresh.append(run(plant))
    with FmuPlant(plant_fmu(version), reuse_instance=True) as reused:
        # Every run twice, in an order where each follows a different one.
        for index in (0, 1, 2, 0, 2, 1):
            reused.configure(**RUNS[index])
            data = run(reused)
            assert reused._kept is not None  # the instance was kept, not freed
            assert data.tobytes() == fresh[index].tobytes(), f"run {index} differs after reuse"
    assert reused._kept is None and reused._fmu is None  # close() freed it
    # The runs differ from each other: the comparison above can fail.
    assert not np.array_equal(fresh[0]["q"], fresh[1]["q"])


def test_configure_checks_everything_and_changes_nothing_on_a_problem():
    with FmuPlant(plant_fmu(2), parameters={"A": 0.1}, reuse_instance=True) as plant:
        with pytest.raises(PlantConfigError) as info:
            plant.configure({"nope": 1.0, "n": "x"}, tip_load_g=-1.0)
        text = str(info.value)
        assert "'nope': unknown parameter" in text and "'n' (Real)" in text and "tip_load_g" in text
        assert plant.overrides == {"A": 0.1}
