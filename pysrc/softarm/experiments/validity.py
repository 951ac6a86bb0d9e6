"""Warnings about a run that ran, but not where its model or its sampling holds."""

from __future__ import annotations

from typing import List, Optional

import numpy as np

__all__ = ["SAMPLED_LOOP_LIMIT", "sample_rate_warnings", "valid_range_warnings"]

SAMPLED_LOOP_LIMIT = 1.5
"""Largest ``controller.bandwidth * dt`` run without a warning; both controllers were
measured to lose stability between 1.7 and 3.3 (see their ``bandwidth``)."""


def sample_rate_warnings(controller) -> List[str]:
    """A warning when the controller runs too slowly for its own closed loop."""
    bandwidth = getattr(controller, "bandwidth", None)
    dt = getattr(controller, "dt", None)
    if bandwidth is None or dt is None or bandwidth * dt <= SAMPLED_LOOP_LIMIT:
        return []
    return [f"the controller samples at {1 / dt:g} Hz but its closed loop asks for {bandwidth:.4g} 1/s "
            f"(bandwidth * dt = {bandwidth * dt:.2g} > {SAMPLED_LOOP_LIMIT:g}): the sampled loop is near or "
            f"past its stability limit; use dt <= {SAMPLED_LOOP_LIMIT / bandwidth:.2g} s or lower the gains"]


def valid_range_warnings(data: np.ndarray, moment_limit: Optional[float] = None) -> List[str]:
    """Where a run left the range the model (and the actuators) are valid for."""
    from softarm.model import VALID_Q_RANGE

    notes = []
    if len(data) == 0:
        return notes
    q = data["q"][np.isfinite(data["q"])]
    if len(q) and (q.min() < VALID_Q_RANGE[0] or q.max() > VALID_Q_RANGE[1]):
        notes.append(f"q reached [{q.min():.3g}, {q.max():.3g}] rad, outside [{VALID_Q_RANGE[0]:g}, "
                     f"{VALID_Q_RANGE[1]:g}] rad where the model's M, G and K are valid (docs/model.md "
                     "section 1)")
    u = data["u"][np.isfinite(data["u"])]
    if moment_limit is not None and len(u) and np.abs(u).max() > moment_limit:
        notes.append(f"|u| reached {np.abs(u).max():.3g} N m, beyond the {moment_limit:.3g} N m the rig's "
                     "actuators give (calibration.moment_gain times the 2.5 bar rating)")
    return notes
