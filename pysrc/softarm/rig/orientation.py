"""Tip bending angle from the tracker's sensor orientation, and its inverse.

Conventions
-----------
Quaternions are ``(w, x, y, z)`` (the NDI order), unit norm, and rotate
vectors from the sensor frame to the tracker frame.

The sensor sits at the tip with its axis ``z`` along the arm. At start-up the
arm hangs at rest and the host captures the rest orientation ``q_rest``.
Bending is a rotation of the tip about an axis fixed to the base; expressed in
the rest frame of the sensor it is the relative rotation

    q_rel = conj(q_rest) * q_now.

The bending plane at angle ``phi`` contains the rest axis ``e_z`` and the
direction ``d = (cos phi, sin phi, 0)`` of the rest frame (``phi`` is measured
about the sensor axis from the sensor's ``x`` axis). A bend by ``q`` rotates
about ``n = e_z x d = (-sin phi, cos phi, 0)``, which tilts the tip axis
towards ``d`` for ``q > 0``. The measured angle is the angle of the tip axis
``a = R(q_rel) e_z`` projected onto that plane:

    q = atan2(a . d, a . e_z),

which only uses the direction of the sensor axis, so 5-DOF sensors (roll
undefined) work as well as 6-DOF ones. The angle of ``a`` out of the plane is
returned too, as a diagnostic of a misaligned plane or a twisted mount.
"""

from __future__ import annotations

import math
from typing import NamedTuple, Sequence, Tuple

import numpy as np

__all__ = ["bending_angle", "bending_angles", "bending_plane", "BendingAngles", "conjugate",
           "from_axis_angle", "mean_orientation", "multiply", "normalized", "rest_pose_stats",
           "RestPoseStats", "rotate", "sensor_quaternion"]

Quaternion = Tuple[float, float, float, float]


class BendingAngles(NamedTuple):
    """Tip axis direction relative to the rest pose."""

    in_plane: float
    """Signed bending angle in the bending plane [rad] (the plant's ``q``)."""
    out_of_plane: float
    """Angle of the tip axis out of the bending plane [rad] (0 for pure bending)."""


def normalized(quaternion: Sequence[float]) -> np.ndarray:
    """Return ``quaternion`` scaled to unit norm.

    Raises
    ------
    ValueError
        If it does not have four finite components or its norm is (almost) zero.
    """
    q = np.asarray(quaternion, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"a quaternion needs four finite components (w, x, y, z), got {quaternion!r}")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ValueError(f"quaternion {quaternion!r} has zero norm")
    return q / norm


def multiply(a: Sequence[float], b: Sequence[float]) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def conjugate(q: Sequence[float]) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=float)


def from_axis_angle(axis: Sequence[float], angle: float) -> np.ndarray:
    """Unit quaternion of a rotation by ``angle`` [rad] about ``axis`` (any length > 0)."""
    axis = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(axis))
    if norm < 1e-12:
        raise ValueError("rotation axis has zero length")
    half = 0.5 * angle
    return np.concatenate(([math.cos(half)], math.sin(half) * axis / norm))


def rotate(q: Sequence[float], vector: Sequence[float]) -> np.ndarray:
    """Rotate ``vector`` by the unit quaternion ``q``."""
    w = q[0]
    u = np.asarray(q[1:], dtype=float)
    v = np.asarray(vector, dtype=float)
    # v' = v + 2 w (u x v) + 2 u x (u x v), the expanded q v q*.
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def bending_plane(phi: float) -> Tuple[np.ndarray, np.ndarray]:
    """Direction ``d`` of positive bending and bending axis ``n``, in the sensor's rest frame."""
    direction = np.array([math.cos(phi), math.sin(phi), 0.0])
    axis = np.array([-math.sin(phi), math.cos(phi), 0.0])
    return direction, axis


def bending_angles(q_sensor: Sequence[float], q_rest: Sequence[float], phi: float) -> BendingAngles:
    """Bending angle of the tip relative to the rest pose, in the plane at angle ``phi``.

    Parameters
    ----------
    q_sensor
        Current sensor orientation ``(w, x, y, z)`` from the tracker.
    q_rest
        Sensor orientation captured at rest at start-up.
    phi
        Bending plane angle [rad], about the sensor axis from its ``x`` axis.

    Returns
    -------
    BendingAngles
        ``in_plane`` (the plant's ``q``, in (-pi, pi]) and ``out_of_plane``.
    """
    q_rel = multiply(conjugate(normalized(q_rest)), normalized(q_sensor))
    tip_axis = rotate(q_rel, (0.0, 0.0, 1.0))
    direction, axis = bending_plane(phi)
    in_plane = math.atan2(float(tip_axis @ direction), float(tip_axis[2]))
    # Positive when the tip leans towards +n, out of the plane.
    out_of_plane = math.asin(max(-1.0, min(1.0, float(tip_axis @ axis))))
    return BendingAngles(in_plane, out_of_plane)


def bending_angle(q_sensor: Sequence[float], q_rest: Sequence[float], phi: float) -> float:
    """The in-plane bending angle [rad] only (see :func:`bending_angles`)."""
    return bending_angles(q_sensor, q_rest, phi).in_plane


def sensor_quaternion(q: float, phi: float, q_rest: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> np.ndarray:
    """Sensor orientation after a pure bend by ``q`` [rad] in the plane at ``phi`` (the inverse).

    ``bending_angle(sensor_quaternion(q, phi, r), r, phi) == q`` for ``|q| < pi``.
    The result has a non-negative ``w`` (the NDI convention for the same rotation).
    """
    _, axis = bending_plane(phi)
    result = multiply(normalized(q_rest), from_axis_angle(axis, q))
    return result if result[0] >= 0.0 else -result


def mean_orientation(quaternions: Sequence[Sequence[float]]) -> Tuple[np.ndarray, float]:
    """Average orientation of a set of frames and their largest deviation from it.

    Used to capture the rest pose from several frames. The mean is the
    principal eigenvector of the sum of outer products (Markley et al., 2007),
    which does not care about the sign ambiguity of quaternions.

    Returns
    -------
    (mean, spread)
        Unit mean quaternion (``w >= 0``) and the largest rotation angle [rad]
        between any frame and the mean.
    """
    qs = np.array([normalized(q) for q in quaternions])
    if len(qs) == 0:
        raise ValueError("need at least one quaternion to average")
    _, vectors = np.linalg.eigh(qs.T @ qs)
    mean = vectors[:, -1]
    mean = mean if mean[0] >= 0.0 else -mean
    cosines = np.clip(np.abs(qs @ mean), 0.0, 1.0)
    spread = float(np.max(2.0 * np.arccos(cosines)))
    return mean, spread


class RestPoseStats(NamedTuple):
    """How still the arm held while the rest pose was captured (:func:`rest_pose_stats`)."""

    mean: np.ndarray
    """Unit mean quaternion (``w >= 0``)."""
    spread: float
    """Largest rotation angle between a frame and the mean [rad]."""
    drift: float
    """Rotation between the means of the first and the second half of the frames [rad]."""
    noise: float
    """Frame-to-frame noise per rotation axis, from second differences [rad]."""
    drift_noise: float
    """Standard deviation per axis that noise alone gives ``drift``: ``2 noise / sqrt(n)`` [rad]."""


def rest_pose_stats(quaternions: Sequence[Sequence[float]]) -> RestPoseStats:
    """Mean orientation of the frames and whether the mean was stable while they came.

    Each frame's deviation from the mean is taken as a rotation vector (small
    angles). The noise is estimated from second differences of successive
    frames (their mean square is six times the noise variance for independent
    frames; a steady drift adds nothing and a slow motion of the arm little,
    unlike to the spread), and the drift
    is the distance between the mean deviations of the two halves: a still
    arm gives a drift of a few ``2 noise / sqrt(n)``, a moving or settling
    arm more. So the check works at whatever noise the tracker has, where a
    limit on the raw spread must either be loose enough for the noise (and
    then misses a moving arm) or fail a still arm.
    """
    mean, spread = mean_orientation(quaternions)
    qs = np.array([normalized(q) for q in quaternions])
    qs *= np.where(qs @ mean < 0.0, -1.0, 1.0)[:, None]
    # Rotation vector of conj(mean) * q: 2 * vector part for small angles.
    w, v = mean[0], mean[1:]
    rel_w = qs @ mean
    rel_v = w * qs[:, 1:] - qs[:, :1] * v - np.cross(v, qs[:, 1:])
    angles = 2.0 * np.arctan2(np.linalg.norm(rel_v, axis=1), rel_w)
    norms = np.linalg.norm(rel_v, axis=1)
    vectors = np.where(norms[:, None] > 0, rel_v * (angles / np.where(norms > 0, norms, 1.0))[:, None], 0.0)
    n = len(vectors)
    if n < 4:
        return RestPoseStats(mean, spread, 0.0, math.nan, math.nan)
    half = n // 2
    drift = float(np.linalg.norm(vectors[half:].mean(axis=0) - vectors[:half].mean(axis=0)))
    # Second differences: 6 sigma^2 per axis for independent frames, and blind to a steady
    # drift (first differences would take a drift for noise and widen the limit with it).
    curvature = np.diff(vectors, n=2, axis=0)
    noise = float(math.sqrt(np.sum(curvature ** 2) / (6.0 * 3 * (n - 2))))
    drift_noise = noise * math.sqrt(1.0 / half + 1.0 / (n - half))
    return RestPoseStats(mean, spread, drift, noise, drift_noise)
