"""Pins closed-loop trajectories bit for bit, so speed work on the loop, the
controllers, the references and the FMU fast path cannot change a result.

The digests were taken from the loop before any of that work (the code of
the layout commit); every value of every recorded column enters them
(``numpy.ndarray.tobytes`` of the structured result array).
"""

import dataclasses
import hashlib

import pytest

from softarm.experiments.runner import run_scenario
from softarm.experiments.scenario import Scenario
from softarm.paths import plant_fmu

CASES = {
    "observer-sine-fmi2": (Scenario(controller="observer", reference="sine", duration=2.0),
                           "13e97307a1a1bfcfeac6f73e30faf074df02fad97f11140d406801933ad60426"),
    "adaptive-step-load-mismatch": (Scenario(controller="adaptive", reference="step", duration=2.0,
                                             plant={"A": 0.075, "n": 2.0}, tip_load_g=30.0),
                                    "5284b1ac65b02c27e30119bd1c8d8eb05f10e1ee23153ef9fd74aa86247cb9f7"),
    "observer-sine-fmi3-axial-hold": (Scenario(controller="observer", reference="sine", duration=2.0,
                                               dt=2e-3, comm_step=1e-3, tip_load_g=20.0,
                                               tip_load_direction="axial", gains={"Kc": 40.0},
                                               fmu="FMI3"),
                                      "eaf7c02ffa07a8bf9aec201bee5a1d794229d7091252f8d95d055653bd049cd8"),
}


def digest(scenario):
    if scenario.fmu == "FMI3":
        scenario = dataclasses.replace(scenario, fmu=plant_fmu(3))
    result, _, _ = run_scenario(scenario, out_dir=None, plots=False)
    assert result.completed, result.message
    return hashlib.sha256(result.data.tobytes()).hexdigest()


@pytest.mark.parametrize("name", sorted(CASES))
def test_trajectory_is_bitwise_pinned(name):
    scenario, expected = CASES[name]
    assert digest(scenario) == expected
