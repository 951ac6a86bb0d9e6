"""Proposition 2 gain design and check (docs/model.md section 3)."""

import numpy as np
import pytest

import support.spec_reference as sr
from softarm.control import check_gains, design_gains
from softarm.model import PlantParameters

NOMINAL = PlantParameters.from_mapping(sr.PAPER)
RANGE = (-0.5, 0.5)
ALPHA = sr.PAPER["alpha"]


def _spec_bounds(q_range, symmetric=True):
    """m_min, k_min, k_max on a dense grid of spec_reference (independent of softarm.model)."""
    p = dict(sr.PAPER, symmetricStiffness=symmetric)
    grid = np.linspace(*q_range, 20001)
    stiffness = np.array([sr.stiffness(q, p) for q in grid])
    return sr.mass(grid, p).min(), stiffness.min(), stiffness.max()


def test_paper_gains_do_not_satisfy_the_sufficient_condition():
    # docs/model.md section 3: K/(4M^2) ~ 2.6e7 at q = 0 against Lobs*Kc = 2.4e5, and the Sylvester
    # terms fail: T2 = 3000*(1-alpha)^2*k_min - sigma/2 with k_min = K(0) = 0.91e-4
    # is 0.039 - 0.5 < 0 for sigma = 1.
    check = check_gains(NOMINAL, Kc=80.0, Lobs=3000.0, sigma=1.0, q_range=RANGE)
    m0 = sr.mass(0.0, sr.PAPER)
    assert check.printed_rhs_at_zero == pytest.approx(0.91e-4 / (4 * m0**2), rel=1e-12)
    assert check.printed_rhs_at_zero == pytest.approx(2.6e7, rel=0.02)
    assert check.printed_lhs == pytest.approx(2.4e5, rel=1e-12)
    assert check.printed_rhs > check.printed_rhs_at_zero  # K grows faster than M shrinks
    assert not check.holds
    assert check.t1 == pytest.approx(80.0 - 0.5, rel=1e-12)
    assert check.t2 == pytest.approx(3000.0 * (1 - ALPHA) ** 2 * 0.91e-4 - 0.5, rel=1e-12)
    assert check.margin == check.t2 < 0.0
    assert "DOES NOT HOLD" in check.explanation
    assert "does NOT hold" in check.explanation  # the printed condition (18) as well
    assert "2.57e+07" in check.explanation and "2.4e+05" in check.explanation


def test_paper_gains_fail_even_for_a_vanishing_rate():
    # With sigma -> 0 the T1, T2 > 0 terms pass, but T1*T2 = 80*0.0394 ~ 3.2 stays far below
    # c^2 = ((1-alpha)*k_max/(2*m_min))^2 ~ 1.6e5 (bounds from support.spec_reference on a grid).
    m_min, k_min, k_max = _spec_bounds(RANGE)
    check = check_gains(NOMINAL, Kc=80.0, Lobs=3000.0, sigma=1e-9, q_range=RANGE)
    coupling = (1 - ALPHA) * k_max / (2 * m_min)
    assert check.coupling == pytest.approx(coupling, rel=1e-6)
    assert check.margin == pytest.approx(80.0 * 3000.0 * (1 - ALPHA) ** 2 * k_min / coupling**2,
                                         rel=1e-5)
    assert check.margin < 1e-4 and not check.holds


@pytest.mark.parametrize("sigma, q_range", [(1.0, RANGE), (20.0, RANGE), (5.0, (0.1, 0.8))])
def test_designed_gains_meet_the_condition_exactly(sigma, q_range):
    # docs/model.md section 3's sufficient choice gives T1*T2 = c^2 exactly: margin 1. And Omega -
    # sigma/2*I, built here from support.spec_reference at every q of the range, is positive
    # semi-definite (an independent check that the Sylvester bound is sufficient).
    Kc, Lobs = design_gains(NOMINAL, sigma, q_range)
    m_min, k_min, k_max = _spec_bounds(q_range)
    coupling = (1 - ALPHA) * k_max / (2 * m_min)
    assert Kc == pytest.approx(coupling + sigma / 2, rel=1e-6)
    assert Lobs == pytest.approx((coupling + sigma / 2) / ((1 - ALPHA) ** 2 * k_min), rel=1e-6)
    check = check_gains(NOMINAL, Kc, Lobs, sigma, q_range)
    assert check.holds and check.margin == pytest.approx(1.0, rel=1e-9)
    assert "HOLDS" in check.explanation
    for q in np.linspace(*q_range, 201):
        K, M = sr.stiffness(q, sr.PAPER), sr.mass(q, sr.PAPER)
        off = -(1 - ALPHA) * K / (2 * M)
        omega = np.array([[Kc, off], [off, Lobs * (1 - ALPHA) ** 2 * K]])
        assert np.linalg.eigvalsh(omega - sigma / 2 * np.eye(2)).min() >= -1e-9 * Kc
    # A slightly smaller observer gain no longer meets it.
    assert not check_gains(NOMINAL, Kc, 0.99 * Lobs, sigma, q_range).holds


def test_literal_stiffness_cannot_be_certified_on_negative_angles():
    # docs/model.md section 1: the literal polynomial is negative below -0.046 rad, so k_min < 0.
    literal = NOMINAL.with_overrides(symmetric_stiffness=False)
    with pytest.raises(ValueError, match="no gains satisfy Proposition 2"):
        design_gains(literal, 1.0, RANGE)
    check = check_gains(literal, 1e3, 1e9, 1.0, RANGE)
    assert not check.holds and check.t2 < 0.0
    # On bending toward the pressurised chamber only (q >= 0.1) it can be.
    Kc, Lobs = design_gains(literal, 1.0, (0.1, 0.5))
    assert check_gains(literal, Kc, Lobs, 1.0, (0.1, 0.5)).holds


@pytest.mark.parametrize("kwargs, message", [
    (dict(sigma=0.0), "sigma must be finite and > 0"),
    (dict(Kc=-1.0), "Kc must be finite and > 0"),
    (dict(Lobs=float("nan")), "Lobs must be finite and > 0"),
    (dict(q_range=(0.5, -0.5)), "q_low <= q_high"),
    (dict(q_range=0.5), "must be a pair"),
])
def test_bad_arguments(kwargs, message):
    arguments = dict(Kc=80.0, Lobs=3000.0, sigma=1.0, q_range=RANGE)
    arguments.update(kwargs)
    with pytest.raises(ValueError, match=message):
        check_gains(NOMINAL, **arguments)
