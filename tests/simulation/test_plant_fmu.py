"""FmuPlant on the committed plant FMUs (FMI 2.0 and 3.0)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import support.spec_reference as spec
from softarm.paths import plant_fmu
from softarm.plants.base import Plant, PlantError
from softarm.plants.fmu import FmuError, FmuPlant, PlantConfigError


DIVERGING = {"beta": 0.0, "gamma": 100.0, "z0": -0.5}
"""Overrides that make the plant blow up in finite time (FMU error mid-run):
with gamma > beta and z0 outside (A/(beta+gamma))^(1/n) the Bouc-Wen state
grows like |z|^3 (docs/model.md section 1); every value is inside its
declared limits, so initialization succeeds."""


def committed_fmu(version):
    path = plant_fmu(version)
    if not path.is_file():
        pytest.fail(f"the committed plant FMU is missing: fmus/fmi{version}/SoftArm_Plant.fmu")
    return path


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def fmu_path(request):
    return committed_fmu(request.param)


def open_loop(plant, u, seconds):
    """Run the plant with constant u; rows (t, q, qd, z)."""
    rows = [plant.start()]
    steps = int(round(seconds / plant.step_size))
    for _ in range(steps):
        plant.apply(u)
        rows.append(plant.advance())
    plant.stop()
    return np.array(rows)


def spec_solution(t_end, u, f_tip=(0.0, 0.0), tau_ext=0.0, **overrides):
    """Independent docs/model.md section 1 solution (tests/support/spec_reference.py, tight DOP853)."""
    p = {**spec.PAPER, **overrides}
    sol = solve_ivp(lambda t, x: spec.rhs(t, x, p, u=u, tau_ext=tau_ext, f_tip=f_tip),
                    (0.0, t_end), [0.0, 0.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-13,
                    dense_output=True)
    return sol.sol


def test_is_a_plant_and_reads_the_paper_parameters(fmu_path):
    with FmuPlant(fmu_path) as plant:
        assert isinstance(plant, Plant)
        starts = plant.start_values()
    # docs/model.md section 1, identified values (paper section 4).
    for name in ("L", "m", "g", "D", "alpha", "A", "beta", "gamma", "n"):
        assert starts[name] == pytest.approx(spec.PAPER[name], rel=1e-12), name
    assert [starts[f"k[{i}]"] for i in range(1, 7)] == pytest.approx(spec.PAPER["k"], rel=1e-12)
    assert starts["symmetricStiffness"] is True


def test_open_loop_matches_independent_solution(fmu_path):
    # u = 1e-3 N m from rest for 2 s (the overshoot and settling of TOOLCHAIN's check).
    with FmuPlant(fmu_path) as plant:
        rows = open_loop(plant, 1e-3, 2.0)
    ref = spec_solution(2.0, 1e-3)(rows[:, 0])
    # Tolerance: the FMU's embedded solver against DOP853 at rtol 1e-11; 1e-6 rad
    # is 2e-6 of the 0.55 rad response.
    np.testing.assert_allclose(rows[:, 1], ref[0], atol=1e-6)
    np.testing.assert_allclose(rows[:, 3], ref[2], atol=1e-6)
    assert rows[-1, 0] == pytest.approx(2.0, abs=1e-12)


def test_tip_load_is_lateral_weight(fmu_path):
    # 10 g lateral: F_tip_x = 0.010 kg * 9.81 m/s^2 (docs/model.md section 1), no moment applied.
    with FmuPlant(fmu_path, tip_load_g=10.0) as plant:
        assert plant.inputs["F_tip_x"] == pytest.approx(0.0981, rel=1e-12)
        rows = open_loop(plant, 0.0, 1.0)
    ref = spec_solution(1.0, 0.0, f_tip=(0.0981, 0.0))(rows[:, 0])
    np.testing.assert_allclose(rows[:, 1], ref[0], atol=1e-6)
    assert rows[-1, 1] > 0.3  # a hard disturbance: it bends the arm a lot


def test_axial_tip_load_hangs_along_the_undeformed_axis(fmu_path):
    # 10 g hanging from the tip: F_tip_y = 0.0981 N (docs/model.md section 1); with a
    # moment bending the arm, Jy(q) < 0 for q > 0 pulls it back toward the axis.
    with FmuPlant(fmu_path, tip_load_g=10.0, tip_load_direction="axial") as plant:
        assert plant.inputs["F_tip_x"] == 0.0
        assert plant.inputs["F_tip_y"] == pytest.approx(0.0981, rel=1e-12)
        rows = open_loop(plant, 1e-3, 1.0)
    ref = spec_solution(1.0, 1e-3, f_tip=(0.0, 0.0981))(rows[:, 0])
    np.testing.assert_allclose(rows[:, 1], ref[0], atol=1e-6)
    with pytest.raises(PlantConfigError, match="tip_load_direction"):
        FmuPlant(fmu_path, tip_load_g=1.0, tip_load_direction="up")


def test_tau_ext_and_overrides_reach_the_fmu(fmu_path):
    overrides = {"A": "0.075", "beta": 0.49, "n": "2"}
    with FmuPlant(fmu_path, parameters=overrides, tau_ext=2e-4) as plant:
        assert plant.overrides == {"A": 0.075, "beta": 0.49, "n": 2.0}
        rows = open_loop(plant, 1e-3, 1.0)
    ref = spec_solution(1.0, 1e-3, tau_ext=2e-4, A=0.075, beta=0.49, n=2.0)(rows[:, 0])
    np.testing.assert_allclose(rows[:, 1], ref[0], atol=2e-6)


def test_boolean_override_is_typed_and_used(fmu_path):
    # A small negative moment keeps q near -0.0125 rad, where the literal stiffness
    # polynomial (s = q) is about 2*k2*|q| = 2.5e-5 N m/rad below the symmetric one.
    # The paper's k is negative at q < -0.046 and refused with s = q, so this k
    # is positive over the whole angle range |q| <= pi/2.
    k = (3e-4, 10e-4, 21e-4, 1e-4, 7.3e-4, 0.2e-4)
    stiffness = {f"k[{i + 1}]": c for i, c in enumerate(k)}
    with FmuPlant(fmu_path, parameters={"symmetricStiffness": "false", **stiffness}) as plant:
        assert plant.overrides == {"symmetricStiffness": False, **stiffness}
        rows = open_loop(plant, -6e-6, 1.0)
    literal = spec_solution(1.0, -6e-6, symmetricStiffness=False, k=k)(rows[:, 0])
    symmetric = spec_solution(1.0, -6e-6, symmetricStiffness=True, k=k)(rows[:, 0])
    np.testing.assert_allclose(rows[:, 1], literal[0], atol=1e-7)
    assert abs(rows[-1, 1] - symmetric[0][-1]) > 3e-4  # measured 4.5e-4 rad apart


def test_bad_overrides_list_every_problem_and_the_valid_names():
    with pytest.raises(PlantConfigError) as info:
        FmuPlant(committed_fmu(2), parameters={"Q": 1, "q": 0.1, "symmetricStiffness": "maybe",
                                               "A": "x"}, step_size=-1)
    text = str(info.value)
    for needle in ("'Q': unknown parameter", "'q': output", "'symmetricStiffness' (Boolean)",
                   "'A' (Real)", "step_size", "valid parameters: A, D, L, alpha"):
        assert needle in text


def test_parameter_rejected_by_the_fmu_is_a_start_error():
    from softarm.plants.fmu import FmuStartError

    with FmuPlant(committed_fmu(2), parameters={"D": -1.0}) as plant:
        with pytest.raises(FmuStartError, match="D must be > 0"):
            plant.start()


def test_missing_and_corrupt_fmu(tmp_path):
    with pytest.raises(FmuError, match="not found"):
        FmuPlant(tmp_path / "none.fmu")
    bad = tmp_path / "bad.fmu"
    bad.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(FmuError, match="cannot read FMU"):
        FmuPlant(bad)


def test_failure_names_time_and_frees_instance(fmu_path, capsys):
    # k0 = -10 N m/rad with the literal (non-symmetric) polynomial: the elastic
    # moment pushes q away ever faster (finite-time blow-up, K ~ q^5 for q < 0),
    # so the FMU's solver fails well within 1 s.
    with FmuPlant(fmu_path, parameters=DIVERGING) as plant:
        plant.start()
        with pytest.raises(PlantError) as info:
            for _ in range(10000):
                plant.apply(1e-4)
                plant.advance()
        assert 0 < info.value.t < 1.0
        assert f"t = {info.value.t:.6g} s" in str(info.value)
        assert plant._fmu is None  # freed
        assert "[ERROR]" in str(info.value)  # the FMU's own message is included
        assert not capsys.readouterr().out  # FMU messages are collected, not printed
        plant.stop()
        plant.stop()  # safe twice
        with pytest.raises(PlantError, match="before start"):
            plant.advance()


def test_restart_reproduces_and_close_removes_extraction(fmu_path):
    plant = FmuPlant(fmu_path)
    first = open_loop(plant, 1e-3, 0.2)
    second = open_loop(plant, 1e-3, 0.2)
    np.testing.assert_array_equal(first, second)
    folder = plant.unzip_dir
    plant.close()
    import os
    assert not os.path.exists(folder)


def test_fmi2_and_fmi3_give_the_same_closed_loop():
    from softarm.experiments.runner import run_scenario
    from softarm.experiments.scenario import Scenario

    results = [run_scenario(Scenario(controller="observer", reference="sine", duration=5.0,
                                     fmu=committed_fmu(v)))[0] for v in (2, 3)]
    assert all(r.completed for r in results)
    # Same model, same runtime solver: the closed loops agree to solver tolerance.
    np.testing.assert_allclose(results[0].data["q"], results[1].data["q"], atol=1e-9)
    np.testing.assert_allclose(results[0].data["u"], results[1].data["u"], atol=1e-9)
    assert math.isclose(results[0].metrics.rmse, results[1].metrics.rmse, rel_tol=1e-6)


def test_integer_parameters_are_typed(fmu_path):
    # solver.method = 2 selects the FMU's fixed-step RK4 (modelDescription);
    # TOOLCHAIN measured RK4 at 1 ms within 2.3e-7 rad of the tight solution.
    with FmuPlant(fmu_path, parameters={"solver.method": "2", "solver.fixedStep": 1e-3}) as plant:
        assert plant.overrides["solver.method"] == 2 and isinstance(plant.overrides["solver.method"], int)
        rows = open_loop(plant, 1e-3, 1.0)
    ref = spec_solution(1.0, 1e-3)(rows[:, 0])
    np.testing.assert_allclose(rows[:, 1], ref[0], atol=1e-6)
    with pytest.raises(PlantConfigError, match=r"'solver.maxSteps' \((Integer|Int32)\): '1.5' is not an integer"):
        FmuPlant(fmu_path, parameters={"solver.maxSteps": "1.5"})


def test_log_messages_reach_their_own_plant_after_another_is_collected():
    """FMPy's native logger proxy is process-wide: each plant must still get
    only its own messages, and a collected plant must leave no dangling
    logger behind (the next FMI 2 message would crash the process)."""
    import gc

    good = FmuPlant(plant_fmu(2))
    good.start()
    bad = FmuPlant(plant_fmu(2), parameters={"D": -1.0})
    with pytest.raises(PlantError):
        bad.start()
    assert any("D must be > 0" in m for m in bad.messages)
    assert not any("D must be > 0" in m for m in good.messages)
    bad.close()
    del bad
    gc.collect()
    worse = FmuPlant(plant_fmu(2), parameters={"alpha": 2.0})
    with pytest.raises(PlantError, match="alpha"):
        worse.start()
    assert good.advance().t == pytest.approx(good.step_size)
    good.close()
    worse.close()
