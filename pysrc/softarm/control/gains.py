"""Gain design and check for Proposition 2 of the paper (docs/model.md section 3).

With ``V = (r^2 + e^2)/2`` the closed loop of eq. (11) decays at rate
``sigma`` when, over the operating range,

    Omega = [[Kc, -(1-alpha)*K/(2M)], [-(1-alpha)*K/(2M), Lobs*(1-alpha)^2*K]] >= (sigma/2)*I

A sufficient test with the range's bounds (Sylvester's criterion) is

    T1 = Kc - sigma/2 > 0
    T2 = Lobs*(1-alpha)^2*k_min - sigma/2 > 0
    T1*T2 >= c^2,   c = (1-alpha)*k_max/(2*m_min)

The paper prints the condition as (18), ``Lobs*Kc > K/(4*M^2)``; both are
reported. For the identified model the paper's own gains (Kc = 80,
Lobs = 3000) meet neither: the stiffness is small where ``q`` is small, so
``Lobs*(1-alpha)^2*k_min`` is tiny next to the coupling ``c``. The closed
loop still performs (it is a sufficient condition, and ``e`` enters ``r``
only through the small factor ``(1-alpha)*K/M``), but the proposition does
not certify it, and :func:`check_gains` says so.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Tuple

import numpy as np

from softarm.control._checks import check_positive
from softarm.model import OperatingBounds, PlantParameters

__all__ = ["check_gains", "design_gains", "GainCheck"]


#: Relative tolerance for equality in ``T1*T2 >= c^2`` (floating-point rounding only).
_ROUNDING = 1e-12


class GainCheck(NamedTuple):
    """Outcome of :func:`check_gains`."""

    holds: bool
    """True when the sufficient condition of Proposition 2 holds at rate ``sigma``."""
    margin: float
    """``T1*T2/c^2`` when T1, T2 > 0 (holds iff >= 1), else ``min(T1, T2)`` (negative)."""
    t1: float
    """``Kc - sigma/2`` [1/s]."""
    t2: float
    """``Lobs*(1-alpha)^2*k_min - sigma/2`` [1/s]."""
    coupling: float
    """``c = (1-alpha)*k_max/(2*m_min)`` [1/s]; the condition is ``T1*T2 >= c^2``."""
    printed_lhs: float
    """``Lobs*Kc``, left side of the paper's printed condition (18)."""
    printed_rhs: float
    """``max K/(4*M^2)`` over the range, right side of (18)."""
    printed_rhs_at_zero: float
    """``K(0)/(4*M(0)^2)`` (when 0 is in the range, else NaN)."""
    bounds: OperatingBounds
    """The bounds of ``M`` and ``K`` the check used."""
    explanation: str
    """Plain-language verdict with the numbers."""


def design_gains(params: PlantParameters, sigma: float,
                 q_range: Tuple[float, float]) -> Tuple[float, float]:
    """Sufficient gains ``(Kc, Lobs)`` for decay rate ``sigma`` [1/s] over ``q_range`` [rad].

    ``Kc = c + sigma/2`` and ``Lobs = (c + sigma/2)/((1-alpha)^2*k_min)`` with
    ``c = (1-alpha)*k_max/(2*m_min)``; then ``T1*T2 = c^2`` exactly.

    Raises
    ------
    ValueError
        If ``sigma`` is not positive, or ``K`` is not positive over the range
        (no observer gain can then make ``T2`` positive).
    """
    sigma = check_positive("sigma", sigma)
    bounds = params.operating_bounds(q_range)
    if bounds.k_min <= 0.0:
        raise ValueError(f"K(q) reaches {bounds.k_min:.3g} N m/rad <= 0 on q in {bounds.q_range}: "
                         "no gains satisfy Proposition 2 (symmetric_stiffness=False is unphysical "
                         "for q < 0)")
    coupling = _coupling(params, bounds)
    kc = coupling + 0.5 * sigma
    lobs = kc / ((1.0 - params.alpha) ** 2 * bounds.k_min)
    return kc, lobs


def check_gains(params: PlantParameters, Kc: float, Lobs: float, sigma: float,
                q_range: Tuple[float, float]) -> GainCheck:
    """Check the sufficient condition of Proposition 2 for given gains; see :class:`GainCheck`."""
    Kc = check_positive("Kc", Kc)
    Lobs = check_positive("Lobs", Lobs)
    sigma = check_positive("sigma", sigma)
    bounds = params.operating_bounds(q_range)
    one_minus_alpha = 1.0 - params.alpha
    t1 = Kc - 0.5 * sigma
    t2 = Lobs * one_minus_alpha**2 * bounds.k_min - 0.5 * sigma
    coupling = _coupling(params, bounds)
    if t1 > 0.0 and t2 > 0.0:
        margin = t1 * t2 / coupling**2 if coupling > 0.0 else math.inf
        holds = margin >= 1.0 - _ROUNDING  # design_gains lands exactly on the boundary
    else:
        margin, holds = min(t1, t2), False
    printed_rhs, printed_rhs_at_zero = _printed_condition(params, bounds)
    printed_lhs = Lobs * Kc
    verdict = "HOLDS" if holds else "DOES NOT HOLD"
    lines = [
        f"Proposition 2 (sufficient, sigma = {sigma:g} 1/s, q in [{bounds.q_range[0]:g}, "
        f"{bounds.q_range[1]:g}] rad) {verdict} for Kc = {Kc:g}, Lobs = {Lobs:g}.",
        f"  T1 = Kc - sigma/2 = {t1:.4g} ({'> 0' if t1 > 0 else '<= 0: fails'})",
        f"  T2 = Lobs*(1-alpha)^2*k_min - sigma/2 = {t2:.4g} ({'> 0' if t2 > 0 else '<= 0: fails'}),"
        f" k_min = {bounds.k_min:.4g} N m/rad",
        f"  T1*T2 = {t1 * t2:.4g} vs c^2 = {coupling**2:.4g}, c = (1-alpha)*k_max/(2*m_min) = "
        f"{coupling:.4g} 1/s (k_max = {bounds.k_max:.4g}, m_min = {bounds.m_min:.4g})",
        f"  paper's printed condition (18): Lobs*Kc = {printed_lhs:.4g} vs max K/(4M^2) = "
        f"{printed_rhs:.4g}" + (f" (K/(4M^2) = {printed_rhs_at_zero:.4g} at q = 0)"
                                if math.isfinite(printed_rhs_at_zero) else "")
        + (": holds" if printed_lhs > printed_rhs else ": does NOT hold"),
    ]
    if not holds:
        lines.append("  The gains are not certified by Proposition 2 for this model and range; "
                     "any convergence seen in simulation is not guaranteed by it.")
    return GainCheck(holds, margin, t1, t2, coupling, printed_lhs, printed_rhs,
                     printed_rhs_at_zero, bounds, "\n".join(lines))


def _coupling(params: PlantParameters, bounds: OperatingBounds) -> float:
    return (1.0 - params.alpha) * bounds.k_max / (2.0 * bounds.m_min)


def _printed_condition(params: PlantParameters, bounds: OperatingBounds):
    """``max K/(4M^2)`` on a fine grid of the range, and its value at q = 0."""
    q_low, q_high = bounds.q_range
    grid = np.linspace(q_low, q_high, 2001)
    ratio = params.stiffness(grid) / (4.0 * params.mass(grid) ** 2)
    at_zero = (params.stiffness(0.0) / (4.0 * params.mass(0.0) ** 2)
               if q_low <= 0.0 <= q_high else math.nan)
    return float(ratio.max()), float(at_zero)
