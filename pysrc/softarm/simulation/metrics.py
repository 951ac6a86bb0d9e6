"""Tracking metrics of one run: RMSE, IAE, maximum error, settling time.

All metrics are over the whole recorded run, initial transient included, as
the paper's Table 1 RMSE is (it integrates from t = 0).
"""

import math
from typing import NamedTuple

import numpy as np

__all__ = ["compute_metrics", "Metrics", "SETTLING_BAND", "settling_time"]

SETTLING_BAND = 0.02
"""Settling band: 2 % of the reference's largest magnitude over the run."""


class Metrics(NamedTuple):
    """Tracking metrics of a run (angles in rad, times in s)."""

    rmse: float
    """Root mean square of ``error`` over all recorded samples [rad]."""
    iae: float
    """Integral of ``|error|`` over time, trapezoidal rule [rad s]."""
    max_abs_error: float
    """Largest ``|error|`` [rad]."""
    settling_time: float
    """First time after which ``|error|`` stays within the settling band to
    the end of the run [s]; NaN if it never does or the reference is zero."""
    samples: int
    """Number of samples the metrics cover."""

    def as_dict(self) -> dict:
        """Plain ``dict`` (for JSON)."""
        return self._asdict()


def compute_metrics(t, error, q_ref, band: float = SETTLING_BAND) -> Metrics:
    """Metrics of a tracking error time series.

    Parameters
    ----------
    t, error, q_ref : array_like
        Sample times [s], tracking error ``q_ref - q`` [rad] and reference
        [rad], all the same length.
    band : float
        Settling band as a fraction of ``max |q_ref|``; 0.02 (2 %) by default.

    Returns
    -------
    Metrics
        NaN everywhere (and ``samples = 0``) for an empty series.
    """
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    q_ref = np.asarray(q_ref, dtype=float)
    if not (t.shape == error.shape == q_ref.shape) or t.ndim != 1:
        raise ValueError(f"t, error and q_ref must be 1-D and equally long, got shapes "
                         f"{t.shape}, {error.shape}, {q_ref.shape}")
    if t.size == 0:
        return Metrics(math.nan, math.nan, math.nan, math.nan, 0)
    abs_error = np.abs(error)
    rmse = float(np.sqrt(np.mean(error**2)))
    iae = float(np.trapezoid(abs_error, t)) if t.size > 1 else 0.0
    return Metrics(rmse, iae, float(abs_error.max()), settling_time(t, abs_error, q_ref, band),
                   int(t.size))


def settling_time(t, abs_error, q_ref, band: float = SETTLING_BAND) -> float:
    """First time after which ``abs_error`` stays within ``band * max|q_ref|``.

    NaN if the last sample is outside the band or the reference is zero.
    """
    limit = band * float(np.max(np.abs(q_ref)))
    if not limit > 0:
        return math.nan
    outside = np.flatnonzero(~(abs_error <= limit))
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    return float(t[last + 1]) if last + 1 < t.size else math.nan
