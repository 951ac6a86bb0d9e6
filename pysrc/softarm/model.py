"""The controllers' model of the soft segment (docs/model.md section 1), from one parameter set.

:class:`PlantParameters` holds the identified parameters; its methods give
the coefficients of eq. (1): inertia ``M(q)``, its derivative, the
Coriolis/centrifugal coefficient ``C(q, qd) = 0.5*M'(q)*qd``, gravity
``G(q)``, stiffness ``K(q)`` and the tip Jacobian. The nominal values are
read from the committed plant FMU's start values (:func:`nominal_parameters`),
so the Modelica source stays the single source of truth for them.

The polynomial methods accept a float or a NumPy array. The controllers do
not call them in their hot loop: they take the polynomial coefficients
(:attr:`PlantParameters.mass_coefficients` and friends) once and evaluate
them with plain floats.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import Mapping, NamedTuple, Tuple

import numpy as np

__all__ = ["FMU_PARAMETER_NAMES", "nominal_parameters", "OperatingBounds", "PlantParameters", "VALID_Q_RANGE"]

VALID_Q_RANGE = (-1.2, 1.2)
"""Angles [rad] where the model holds: the truncated series of ``M`` and ``G`` are within
1e-4 of their closed forms up to about 1.2 rad (docs/model.md section 1), and the rig's
default angle limits are the same. Runs that leave it are flagged."""

#: Names of the plant FMU's parameters that make up a :class:`PlantParameters`,
#: spelled as in the Modelica source (``k`` is the 6-vector ``k[1]..k[6]``).
FMU_PARAMETER_NAMES = ("L", "m", "g", "D", "alpha", "A", "beta", "gamma", "n", "k",
                       "symmetricStiffness")


class OperatingBounds(NamedTuple):
    """Bounds of inertia and stiffness over an operating range of ``q`` (docs/model.md section 1)."""

    q_range: Tuple[float, float]
    """The range ``(q_low, q_high)`` [rad] the bounds hold on."""
    m_min: float
    """Smallest ``M(q)`` on the range [kg m^2]."""
    m_max: float
    """Largest ``M(q)`` on the range [kg m^2]."""
    k_min: float
    """Smallest ``K(q)`` on the range [N m/rad] (negative if the stiffness is unphysical there)."""
    k_max: float
    """Largest ``K(q)`` on the range [N m/rad]."""


@dataclass(frozen=True)
class PlantParameters:
    """Parameters of the one-segment soft manipulator, eq. (1) of the paper.

    Use :func:`nominal_parameters` for the identified values, and
    :meth:`with_overrides` to vary some of them.
    """

    L: float
    """Segment length [m]."""
    m: float
    """Segment mass [kg]."""
    g: float
    """Gravitational acceleration [m/s^2]."""
    D: float
    """Viscous damping [N m s/rad]."""
    alpha: float
    """Ratio of elastic (non-hysteretic) to total stiffness [-], in (0, 1)."""
    A: float
    """Bouc-Wen amplitude parameter [-]."""
    beta: float
    """Bouc-Wen shape parameter [rad^-n]."""
    gamma: float
    """Bouc-Wen shape parameter [rad^-n]."""
    n: float
    """Bouc-Wen exponent [-], any real n > 0."""
    k: Tuple[float, float, float, float, float, float]
    """Stiffness polynomial coefficients ``k0..k5`` of ``K = sum k_i s^i`` [N m/rad]."""
    symmetric_stiffness: bool = True
    """Evaluate ``K`` at ``s = |q|`` (True) or at ``s = q`` (the literal, identified-for-q>=0 form)."""

    def __post_init__(self):
        object.__setattr__(self, "k", tuple(float(c) for c in self.k))
        problems = self.problems()
        if problems:
            raise ValueError("invalid plant parameters: " + "; ".join(problems))

    def problems(self) -> list:
        """List what is wrong with these values (empty when they are usable)."""
        found = []
        for name in ("L", "m", "g", "D", "alpha", "A", "beta", "gamma", "n"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                found.append(f"{name} = {value!r} is not a finite number")
        if len(self.k) != 6:
            found.append(f"k has {len(self.k)} coefficients, expected 6 (k0..k5)")
        elif not all(math.isfinite(c) for c in self.k):
            found.append(f"k = {self.k!r} has non-finite coefficients")
        if found:
            return found
        for name in ("L", "m", "n"):
            if getattr(self, name) <= 0.0:
                found.append(f"{name} = {getattr(self, name)!r} must be > 0")
        if self.D < 0.0:
            found.append(f"D = {self.D!r} must be >= 0")
        if not 0.0 < self.alpha < 1.0:
            found.append(f"alpha = {self.alpha!r} must lie in (0, 1)")
        return found

    # ----------------------------------------------------------- construction
    @classmethod
    def from_mapping(cls, values: Mapping) -> "PlantParameters":
        """Build from a mapping with the FMU's names (``k`` a 6-sequence, ``symmetricStiffness``).

        ``symmetric_stiffness`` is accepted as an alias of ``symmetricStiffness``.
        """
        values = dict(values)
        if "symmetric_stiffness" in values:
            values["symmetricStiffness"] = values.pop("symmetric_stiffness")
        missing = [name for name in FMU_PARAMETER_NAMES if name not in values]
        unknown = sorted(set(values) - set(FMU_PARAMETER_NAMES))
        if missing or unknown:
            raise ValueError(f"plant parameters: missing {missing}, unknown {unknown}; "
                             f"expected exactly {list(FMU_PARAMETER_NAMES)}")
        return cls(L=float(values["L"]), m=float(values["m"]), g=float(values["g"]),
                   D=float(values["D"]), alpha=float(values["alpha"]), A=float(values["A"]),
                   beta=float(values["beta"]), gamma=float(values["gamma"]),
                   n=float(values["n"]), k=tuple(values["k"]),
                   symmetric_stiffness=bool(values["symmetricStiffness"]))

    @classmethod
    def from_fmu(cls, path: "str | os.PathLike") -> "PlantParameters":
        """Read the start values of the plant FMU's parameters from its modelDescription.

        Works for FMI 2.0 (``k[1]``..``k[6]`` scalars) and FMI 3.0 (``k`` as
        an array variable or as scalars).

        Raises
        ------
        FileNotFoundError
            If there is no file at ``path``.
        ValueError
            If the file is not a readable FMU, or parameters are missing or
            have no usable start value (all of them are listed).
        """
        from fmpy import read_model_description  # only needed here, keep import cheap

        if not os.path.isfile(path):
            raise FileNotFoundError(f"plant FMU not found: {os.fspath(path)}")
        try:
            description = read_model_description(os.fspath(path))
        except Exception as exc:  # fmpy raises zip, XML and schema errors of many types
            raise ValueError(f"{os.fspath(path)}: not a readable FMU ({exc})") from exc
        starts = {v.name: v.start for v in description.modelVariables}
        problems, values = [], {}
        for name in FMU_PARAMETER_NAMES:
            if name == "k":
                values["k"] = _read_k(starts, problems)
            elif starts.get(name) is None:
                problems.append(f"{name}: no such variable with a start value")
            elif name == "symmetricStiffness":
                values[name] = str(starts[name]).strip().lower() in ("true", "1")
            else:
                try:
                    values[name] = float(starts[name])
                except ValueError:
                    problems.append(f"{name}: start value {starts[name]!r} is not a number")
        if problems:
            raise ValueError(f"{os.fspath(path)}: " + "; ".join(problems))
        return cls.from_mapping(values)

    def with_overrides(self, **overrides) -> "PlantParameters":
        """Copy with some fields replaced (``k`` as a 6-sequence); unknown names are an error."""
        fields = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(overrides) - fields)
        if unknown:
            raise ValueError(f"unknown plant parameter(s) {unknown}; valid: {sorted(fields)}")
        return dataclasses.replace(self, **overrides)

    # ------------------------------------------------- polynomial coefficients
    @property
    def mass_coefficients(self) -> Tuple[float, float, float]:
        """``(a0, a2, a4)`` with ``M(q) = a0 + a2*q^2 + a4*q^4`` [kg m^2]."""
        c = self.L**2 * self.m
        return (c / 20.0, -c / 504.0, c / 25920.0)

    @property
    def gravity_coefficients(self) -> Tuple[float, float, float]:
        """``(b1, b3, b5)`` with ``G(q) = b1*q + b3*q^3 + b5*q^5`` [N m]."""
        c = self.L * self.g * self.m
        return (c / 12.0, -c / 180.0, c / 6720.0)

    # ------------------------------------------------------ model functions
    def mass(self, q):
        """Inertia ``M(q)`` [kg m^2]."""
        a0, a2, a4 = self.mass_coefficients
        q2 = q * q
        return a0 + q2 * (a2 + q2 * a4)

    def mass_dq(self, q):
        """``dM/dq`` [kg m^2/rad]."""
        _, a2, a4 = self.mass_coefficients
        return q * (2.0 * a2 + 4.0 * a4 * q * q)

    def coriolis(self, q, qd):
        """``C(q, qd) = 0.5*dM/dq*qd`` [N m s/rad], so that ``C*qd`` is the centrifugal moment."""
        return 0.5 * self.mass_dq(q) * qd

    def gravity(self, q):
        """Gravity moment ``G(q)`` [N m]."""
        b1, b3, b5 = self.gravity_coefficients
        q2 = q * q
        return q * (b1 + q2 * (b3 + q2 * b5))

    def stiffness(self, q):
        """Stiffness ``K(q)`` [N m/rad], evaluated at ``|q|`` when :attr:`symmetric_stiffness`."""
        s = abs(q) if self.symmetric_stiffness else q
        k0, k1, k2, k3, k4, k5 = self.k
        return k0 + s * (k1 + s * (k2 + s * (k3 + s * (k4 + s * k5))))

    def tip_jacobian(self, q):
        """``(Jx, Jy)`` [m/rad] of the tip position ``L*((1-cos q)/q, sin q/q)``.

        ``x`` is lateral (in the bending plane), ``y`` along the undeformed,
        hanging axis. Near ``q = 0`` the closed form cancels catastrophically,
        so a series is used for ``|q| < 1e-3`` (its truncation error there is
        below 1e-13 relative).
        """
        q = np.asarray(q, dtype=float)
        small = np.abs(q) < 1e-3
        qs = np.where(small, 1.0, q)  # keeps the closed form finite where it is not used
        q2 = q * q
        jx = np.where(small, self.L * (0.5 - q2 / 8.0 + q2 * q2 / 144.0),
                      self.L * (qs * np.sin(qs) - (1.0 - np.cos(qs))) / (qs * qs))
        jy = np.where(small, self.L * (-q / 3.0 + q * q2 / 30.0),
                      self.L * (qs * np.cos(qs) - np.sin(qs)) / (qs * qs))
        if jx.ndim == 0:
            return float(jx), float(jy)
        return jx, jy

    def bouc_wen_bound(self) -> float:
        """``(A/(beta+gamma))^(1/n)`` [rad]: for beta > gamma, ``|z|`` stays below it if it starts there.

        Infinite when ``beta + gamma <= 0`` or ``A <= 0`` (no such bound).
        """
        if self.beta + self.gamma <= 0.0 or self.A <= 0.0:
            return math.inf
        return (self.A / (self.beta + self.gamma)) ** (1.0 / self.n)

    def operating_bounds(self, q_range: Tuple[float, float]) -> OperatingBounds:
        """Exact ``m_min, m_max, k_min, k_max`` over ``q_range`` (endpoints and stationary points)."""
        q_low, q_high = _check_range(q_range)
        m_values = self.mass(_candidates(np.polynomial.Polynomial(
            [self.mass_coefficients[0], 0.0, self.mass_coefficients[1], 0.0,
             self.mass_coefficients[2]]), q_low, q_high))
        if self.symmetric_stiffness:
            if q_low <= 0.0 <= q_high:
                s_low, s_high = 0.0, max(-q_low, q_high)
            else:
                s_low, s_high = sorted((abs(q_low), abs(q_high)))
        else:
            s_low, s_high = q_low, q_high
        stiffness_poly = np.polynomial.Polynomial(self.k)
        k_values = stiffness_poly(_candidates(stiffness_poly, s_low, s_high))
        return OperatingBounds((q_low, q_high), float(m_values.min()), float(m_values.max()),
                               float(k_values.min()), float(k_values.max()))


def nominal_parameters(fmi_version: int = 2) -> PlantParameters:
    """The identified parameters, as start values of the committed plant FMU.

    Raises :class:`FileNotFoundError` when the FMU is not there (see
    :func:`softarm.paths.plant_fmu`; ``SOFTARM_FMU_DIR`` moves it).
    """
    from softarm.paths import plant_fmu

    return PlantParameters.from_fmu(plant_fmu(fmi_version))


def _read_k(starts: Mapping, problems: list):
    scalars = [starts.get(f"k[{i}]") for i in range(1, 7)]
    if all(s is not None for s in scalars):
        raw = scalars
    elif starts.get("k") is not None:
        raw = str(starts["k"]).split()
    else:
        problems.append("k: neither k[1]..k[6] nor an array k with start values")
        return None
    try:
        values = tuple(float(s) for s in raw)
    except ValueError:
        problems.append(f"k: start values {raw!r} are not numbers")
        return None
    if len(values) != 6:
        problems.append(f"k: {len(values)} start values, expected 6")
    return values


def _check_range(q_range) -> Tuple[float, float]:
    try:
        q_low, q_high = (float(v) for v in q_range)
    except (TypeError, ValueError):
        raise ValueError(f"q_range must be a pair (q_low, q_high), not {q_range!r}") from None
    if not (math.isfinite(q_low) and math.isfinite(q_high)) or q_low > q_high:
        raise ValueError(f"q_range = {q_range!r} must be finite with q_low <= q_high")
    return q_low, q_high


def _candidates(poly: np.polynomial.Polynomial, low: float, high: float) -> np.ndarray:
    """Points where a polynomial can reach its extremes on [low, high]."""
    roots = poly.deriv().roots() if poly.degree() > 1 else np.array([])
    real = roots[np.abs(roots.imag) < 1e-12].real
    inside = real[(real > low) & (real < high)]
    return np.concatenate(([low, high], inside))
