"""Exported FMUs compute what the Modelica source says.

MiniLib models are exported (linux64 only) and simulated with FMPy; the
expected values are closed-form solutions of the models' equations.
"""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp

from support.exporter_models import MINILIB, pymoca_cache  # noqa: F401  (autouse fixture)
from softarm.exporter import export_fmu


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fmus")
    built = {}
    for model in ("Oscillator", "LinearLoop", "InitialEquation", "StateOutput"):
        for version in (2, 3):
            built[model, version] = export_fmu(MINILIB, f"MiniLib.{model}",
                                               folder / f"{model}{version}.fmu", version,
                                               platforms=("linux64",))
    return built


def _oscillator(t, q0=0.1, J=1.0, d=0.5, k=4.0):
    """Closed form of J q'' + d q' + k q = 0, q(0) = q0, q'(0) = 0 (underdamped)."""
    sigma, omega = d / (2 * J), math.sqrt(k / J - (d / (2 * J)) ** 2)
    return q0 * np.exp(-sigma * t) * (np.cos(omega * t) + sigma / omega * np.sin(omega * t))


@pytest.mark.parametrize("version", [2, 3])
@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_oscillator_matches_closed_form(fmus, version, fmi_type):
    result = simulate_fmu(str(fmus["Oscillator", version]), fmi_type=fmi_type, stop_time=10.0,
                          output_interval=0.01, output=["q", "w"])
    # CS: embedded DOPRI5 at relTol 1e-9 (the experiment Tolerance); ME: FMPy's CVode.
    tolerance = 1e-7 if fmi_type == "CoSimulation" else 1e-4
    assert np.max(np.abs(result["q"] - _oscillator(result["time"]))) < tolerance


@pytest.mark.parametrize("use_abs", [True, False])
def test_oscillator_parameters_and_boolean(fmus, use_abs):
    # With k[2] != 0 the Boolean matters: J q'' = -(k1 + k2 s) q - d q', s = |q| or q.
    J, d, k1, k2, q0 = 2.0, 0.5, 4.0, 3.0, -0.2
    result = simulate_fmu(str(fmus["Oscillator", 2]), stop_time=5.0, output_interval=0.01,
                          output=["q"], start_values={"q0": q0, "J": J, "k[2]": k2,
                                                      "useAbs": use_abs})

    def rhs(t, x):
        s = abs(x[0]) if use_abs else x[0]
        return [x[1], (-(k1 + k2 * s) * x[0] - d * x[1]) / J]
    expected = solve_ivp(rhs, (0, 5), [q0, 0.0], method="DOP853", rtol=1e-12, atol=1e-14,
                         t_eval=result["time"]).y[0]
    assert np.max(np.abs(result["q"] - expected)) < 1e-7


def test_linear_loop_solved_symbolically(fmus):
    # v1 + a v2 = x, a v1 - v2 = u  =>  x' = -(x + a u)/(1 + a^2), y = (a x - u)/(1 + a^2).
    a, u = 2.0, 1.0
    signal = np.array([(0.0, u), (3.0, u)], dtype=[("time", float), ("u", float)])
    result = simulate_fmu(str(fmus["LinearLoop", 3]), stop_time=3.0, output_interval=0.01,
                          input=signal, output=["y", "x"])
    rate = 1.0 / (1.0 + a * a)
    x = -a * u + (1.0 + a * u) * np.exp(-rate * result["time"])
    assert np.max(np.abs(result["x"] - x)) < 1e-7
    assert np.max(np.abs(result["y"] - (a * x - u) * rate)) < 1e-7


def test_initial_equation(fmus):
    # initial equation x = 2*c; der(x) = -x  =>  y = 2 c exp(-t).
    result = simulate_fmu(str(fmus["InitialEquation", 2]), stop_time=2.0, output_interval=0.01,
                          output=["y"], start_values={"c": 1.5})
    assert np.max(np.abs(result["y"] - 3.0 * np.exp(-result["time"]))) < 1e-7


def test_assert_fails_initialization(fmus):
    # The Modelica assert J > 0 is compiled into MODEL_INFO.checks.
    with pytest.raises(Exception):
        simulate_fmu(str(fmus["Oscillator", 2]), stop_time=1.0, start_values={"J": -1.0})


@pytest.mark.parametrize("version", [2, 3])
def test_states_that_are_outputs(fmus, version):
    from fmpy.validation import validate_fmu
    path = str(fmus["StateOutput", version])
    assert validate_fmu(path) == []
    result = simulate_fmu(path, stop_time=2.0, output_interval=0.1, start_values={"x0": 3.0})
    # der(x) = -r x, x(0) = x0 = 3, r = 0.5; der(z) = -z, z(0) = 1.
    assert np.max(np.abs(result["x"] - 3.0 * np.exp(-0.5 * result["time"]))) < 1e-9
    assert np.max(np.abs(result["z"] - np.exp(-result["time"]))) < 1e-9
