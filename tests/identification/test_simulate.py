"""The compiled re-implementation of eq. (1) against the committed FMU, and its sensitivities."""

import numpy as np

from softarm.control.open_loop import OpenLoopController
from softarm.excitation import identification_excitation
from softarm.identification.simulate import Simulator, parameter_vector
from softarm.identification.synthetic import fmu_log, fmu_overrides

ZERO_REF = lambda t: (0.0, 0.0, 0.0)  # noqa: E731


def test_matches_the_fmu_on_a_perturbed_plant(nominal, truth):
    # The FMU integrates with Dormand-Prince at relTol 1e-8; RK4 at 5 ms should agree far below
    # a tracker's noise (1e-5 rad is 500 times below the 0.005 rad noise floor).
    ctl = OpenLoopController(nominal, dt=0.025, excitation=identification_excitation())
    log = fmu_log(fmu_overrides(truth), ctl, ZERO_REF, 30.0)
    sim = Simulator(log["t"], log["u"][:-1], {"L": truth.L, "m": truth.m, "g": truth.g})
    q, z = sim.simulate(parameter_vector(truth))
    assert np.ptp(log["q"]) > 0.5
    assert np.max(np.abs(q - log["q"])) < 1e-5
    assert np.max(np.abs(z - log["z"])) < 1e-5


def test_jacobian_matches_central_differences(nominal):
    t = np.arange(0.0, 10.0001, 0.025)
    u = 8e-4 * np.sin(1.3 * t[:-1]) + 3e-4 * np.sin(4.1 * t[:-1])
    sim = Simulator(t, u, {"L": nominal.L, "m": nominal.m, "g": nominal.g})
    p = parameter_vector(nominal)
    q, J = sim.angle_and_jacobian(p)
    assert np.allclose(q, sim.simulate(p)[0], rtol=0, atol=1e-14)
    for i in range(len(p)):
        h = 1e-5 * abs(p[i])
        up, down = p.copy(), p.copy()
        up[i] += h
        down[i] -= h
        fd = (sim.simulate(up)[0] - sim.simulate(down)[0]) / (2 * h)
        scale = np.max(np.abs(fd)) + 1e-12
        assert np.max(np.abs(J[:, i] - fd)) < 1e-4 * scale, i
