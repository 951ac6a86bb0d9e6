"""softarm.model against the independent transcription of docs/model.md section 1 (tests/support/spec_reference.py)."""

import math
import zipfile

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import support.spec_reference as sr
from softarm.model import FMU_PARAMETER_NAMES, PlantParameters, nominal_parameters
from softarm.paths import plant_fmu

PAPER = PlantParameters.from_mapping(sr.PAPER)
Q = np.linspace(-0.8, 0.8, 161)


@pytest.mark.parametrize("symmetric", [True, False])
def test_model_functions_match_spec_reference(symmetric):
    # Expected: tests/support/spec_reference.py (docs/model.md section 1, written separately); rounding only.
    ref = dict(sr.PAPER, symmetricStiffness=symmetric)
    params = PAPER.with_overrides(symmetric_stiffness=symmetric)
    for q in Q:
        assert params.mass(q) == pytest.approx(sr.mass(q, ref), rel=1e-13)
        assert params.mass_dq(q) == pytest.approx(sr.mass_dq(q, ref), rel=1e-12, abs=1e-22)
        assert params.gravity(q) == pytest.approx(sr.gravity(q, ref), rel=1e-12, abs=1e-20)
        assert params.stiffness(q) == pytest.approx(sr.stiffness(q, ref), rel=1e-12, abs=1e-18)
        assert params.coriolis(q, 0.7) == pytest.approx(0.5 * sr.mass_dq(q, ref) * 0.7,
                                                        rel=1e-12, abs=1e-22)
        jx, jy = params.tip_jacobian(q)
        rx, ry = sr.tip_jacobian(q, ref["L"])
        assert (jx, jy) == pytest.approx((rx, ry), rel=1e-10, abs=1e-15)


def test_functions_accept_arrays():
    # Same values elementwise as the scalar calls (checked above against the docs/model.md).
    np.testing.assert_allclose(PAPER.mass(Q), [PAPER.mass(q) for q in Q], rtol=1e-15)
    np.testing.assert_allclose(PAPER.stiffness(Q), [PAPER.stiffness(q) for q in Q], rtol=1e-15)
    jx, jy = PAPER.tip_jacobian(Q)
    np.testing.assert_allclose(jx, [PAPER.tip_jacobian(q)[0] for q in Q], rtol=1e-15)
    np.testing.assert_allclose(jy, [PAPER.tip_jacobian(q)[1] for q in Q], rtol=1e-15)


def test_mass_dq_is_derivative_of_mass():
    # Central difference of M, step 1e-5 rad: truncation ~1e-10 relative.
    h = 1e-5
    for q in Q[Q != 0.0]:
        numeric = (PAPER.mass(q + h) - PAPER.mass(q - h)) / (2 * h)
        assert PAPER.mass_dq(q) == pytest.approx(numeric, rel=1e-6)


def test_tip_jacobian_is_derivative_of_tip_position_and_smooth_at_zero():
    # J = dp/dq with p(q) = L*((1-cos q)/q, sin q/q) (docs/model.md section 1), by central differences.
    L, h = PAPER.L, 1e-5

    def tip(q):
        return np.array([L * (1 - math.cos(q)) / q, L * math.sin(q) / q])

    for q in (-0.7, -0.2, 0.05, 0.3, 0.9):
        numeric = (tip(q + h) - tip(q - h)) / (2 * h)
        np.testing.assert_allclose(PAPER.tip_jacobian(q), numeric, rtol=1e-7, atol=1e-12)
    # Across the switch to the series (|q| = 1e-3) the two forms agree to ~1e-13 (docs/model.md series).
    below, above = PAPER.tip_jacobian(0.999999e-3), PAPER.tip_jacobian(1.000001e-3)
    np.testing.assert_allclose(below, above, rtol=1e-5, atol=1e-14)
    assert PAPER.tip_jacobian(0.0) == (pytest.approx(L / 2), 0.0)


@pytest.mark.parametrize("symmetric", [True, False])
@pytest.mark.parametrize("q_range", [(-0.5, 0.5), (0.1, 0.6), (-0.9, -0.2), (0.0, 0.0)])
def test_operating_bounds_match_dense_grid(symmetric, q_range):
    # Expected: min/max of spec_reference over 200001 points; the grid can only miss the
    # true extremes by O(step^2), so allow 1e-9 relative.
    ref = dict(sr.PAPER, symmetricStiffness=symmetric)
    params = PAPER.with_overrides(symmetric_stiffness=symmetric)
    grid = np.linspace(*q_range, 200001)
    masses = sr.mass(grid, ref)
    stiffnesses = np.array([sr.stiffness(q, ref) for q in grid[::100]] + [sr.stiffness(q_range[1], ref)])
    bounds = params.operating_bounds(q_range)
    assert bounds.m_min == pytest.approx(masses.min(), rel=1e-12)
    assert bounds.m_max == pytest.approx(masses.max(), rel=1e-12)
    assert bounds.k_min <= stiffnesses.min() + 1e-15
    assert bounds.k_min == pytest.approx(stiffnesses.min(), rel=1e-6, abs=1e-12)
    assert bounds.k_max == pytest.approx(stiffnesses.max(), rel=1e-6, abs=1e-12)


def test_literal_stiffness_is_negative_below_minus_0_046():
    # docs/model.md section 1: the literal polynomial is negative for q < -0.046 rad.
    literal = PAPER.with_overrides(symmetric_stiffness=False)
    assert literal.stiffness(-0.045) > 0.0 > literal.stiffness(-0.047)
    assert literal.operating_bounds((-0.5, 0.5)).k_min < 0.0
    assert PAPER.operating_bounds((-0.5, 0.5)).k_min == pytest.approx(0.91e-4, rel=1e-12)


def test_bouc_wen_bound():
    # docs/model.md section 1: (A/(beta+gamma))^(1/n) = (0.15/1.23)^(1/3).
    assert PAPER.bouc_wen_bound() == pytest.approx((0.15 / 1.23) ** (1 / 3), rel=1e-12)


def test_invalid_parameters_list_every_problem():
    with pytest.raises(ValueError) as info:
        PAPER.with_overrides(L=-1.0, alpha=1.5, n=0.0)
    message = str(info.value)
    for expected in ("L = -1.0 must be > 0", "alpha = 1.5 must lie in (0, 1)", "n = 0.0 must be > 0"):
        assert expected in message
    with pytest.raises(ValueError, match="D = nan is not a finite number"):
        PAPER.with_overrides(D=float("nan"))
    with pytest.raises(ValueError, match="expected 6"):
        PAPER.with_overrides(k=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"unknown plant parameter\(s\) \['stiffness'\]; valid"):
        PAPER.with_overrides(stiffness=1.0)
    with pytest.raises(ValueError, match=r"missing \['n'\], unknown \['N'\]"):
        PlantParameters.from_mapping({**{k: v for k, v in sr.PAPER.items() if k != "n"}, "N": 3})


def _write_fmu(path, variables):
    """A minimal FMI 2.0 FMU zip holding only a modelDescription.xml."""
    scalars = "".join(
        f'<ScalarVariable name="{name}" valueReference="{i}" causality="parameter" '
        f'variability="fixed" initial="exact"><{kind} start="{start}"/></ScalarVariable>'
        for i, (name, kind, start) in enumerate(variables))
    xml = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<fmiModelDescription fmiVersion="2.0" modelName="T" guid="{0}" numberOfEventIndicators="0">'
           '<CoSimulation modelIdentifier="T"/>'
           f'<ModelVariables>{scalars}</ModelVariables><ModelStructure/></fmiModelDescription>')
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("modelDescription.xml", xml)


def _paper_variables(**changes):
    values = dict(sr.PAPER, **changes)
    rows = [(name, "Real", values[name]) for name in FMU_PARAMETER_NAMES
            if name not in ("k", "symmetricStiffness")]
    rows += [(f"k[{i + 1}]", "Real", c) for i, c in enumerate(values["k"])]
    rows.append(("symmetricStiffness", "Boolean", str(values["symmetricStiffness"]).lower()))
    return rows


def test_from_fmu_reads_start_values(tmp_path):
    # Expected: exactly the start values written into the modelDescription.
    path = tmp_path / "plant.fmu"
    _write_fmu(path, _paper_variables(symmetricStiffness=False, beta=0.5))
    params = PlantParameters.from_fmu(path)
    assert params == PAPER.with_overrides(symmetric_stiffness=False, beta=0.5)


def test_from_fmu_reports_missing_and_bad_values(tmp_path):
    path = tmp_path / "plant.fmu"
    _write_fmu(path, [row for row in _paper_variables() if row[0] not in ("gamma", "D", "k[3]")])
    with pytest.raises(ValueError) as info:
        PlantParameters.from_fmu(path)
    message = str(info.value)
    assert "D: no such variable" in message
    assert "gamma: no such variable" in message
    assert "k: neither k[1]..k[6]" in message
    corrupt = tmp_path / "corrupt.fmu"
    corrupt.write_bytes(b"not a zip archive")
    with pytest.raises(ValueError, match="not a readable FMU"):
        PlantParameters.from_fmu(corrupt)
    with pytest.raises(FileNotFoundError, match="plant FMU not found"):
        PlantParameters.from_fmu(tmp_path / "absent.fmu")


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_committed_fmu_holds_the_identified_values(fmi_version):
    # Expected: docs/model.md section 1 / paper section 4 identified values (spec_reference.PAPER),
    # read back from the committed FMU's modelDescription start values.
    path = plant_fmu(fmi_version)
    if fmi_version == 3 and not path.is_file():
        # The FMI 3.0 plant is committed after the FMI 2.0 one; the FMI 2.0 plant must exist.
        pytest.skip("the FMI 3.0 plant FMU is not committed yet")
    expected = PAPER
    actual = nominal_parameters(fmi_version)
    for name in ("L", "m", "g", "D", "alpha", "A", "beta", "gamma", "n"):
        assert getattr(actual, name) == pytest.approx(getattr(expected, name), rel=1e-12), name
    assert actual.k == pytest.approx(expected.k, rel=1e-12)
    assert actual.symmetric_stiffness is True


def test_nominal_parameters_without_fmu_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.setenv("SOFTARM_FMU_DIR", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="plant FMU not found: .*fmi2"):
        nominal_parameters()


@settings(max_examples=200, deadline=None)
@given(st.floats(-1.5, 1.5))
def test_parities(q):
    # From the docs/model.md's formulas: M and (symmetric) K are even in q, G and dM/dq odd; the tip
    # position p_x = L(1-cos q)/q is odd, so Jx is even; p_y = L sin q/q is even, so Jy is odd.
    assert PAPER.mass(-q) == PAPER.mass(q)
    assert PAPER.stiffness(-q) == PAPER.stiffness(q)
    assert PAPER.gravity(-q) == -PAPER.gravity(q)
    assert PAPER.mass_dq(-q) == -PAPER.mass_dq(q)
    jx, jy = PAPER.tip_jacobian(q)
    jx_neg, jy_neg = PAPER.tip_jacobian(-q)
    assert jx_neg == pytest.approx(jx, rel=1e-12, abs=1e-18)
    assert jy_neg == pytest.approx(-jy, rel=1e-12, abs=1e-18)
