"""The one-parameter family of equivalent parameter sets, and the normalisation that fixes it.

Scaling the Bouc-Wen state, ``z' = lambda*z``, leaves the input-output
behaviour of eq. (1) unchanged when

    k'     = k * c,            c = alpha + (1 - alpha)/lambda
    alpha' = alpha / c
    A'     = lambda * A
    beta'  = beta * lambda^(1-n),   gamma' = gamma * lambda^(1-n)

(``alpha' K' = alpha K`` and ``(1-alpha') K' z' = (1-alpha) K z``; the
Bouc-Wen equation multiplied by ``lambda`` gives the new ``A, beta, gamma``;
``tests/identification/test_normalisation.py`` checks it by simulation). Data
cannot tell these sets apart, so the identification fixes one member:
by default ``A`` at its nominal value 0.15 (:data:`DEFAULT_NORMALISATION`);
the Bouc-Wen bound ``(A/(beta+gamma))^(1/n)`` scales by ``lambda`` too and can
be fixed instead.
"""

from __future__ import annotations

from typing import Dict, Mapping

__all__ = ["DEFAULT_NORMALISATION", "Normalisation", "scale_z", "to_normalisation"]


class Normalisation:
    """Which member of the family is reported: ``A`` fixed, or the Bouc-Wen bound fixed.

    Parameters
    ----------
    kind : {"A", "bound"}
    value : float
        The fixed ``A`` [-] or bound [rad].
    """

    def __init__(self, kind: str = "A", value: float = 0.15):
        if kind not in ("A", "bound"):
            raise ValueError(f"normalisation must fix 'A' or 'bound', not {kind!r}")
        if not value > 0:
            raise ValueError(f"the normalisation value must be > 0, not {value!r}")
        self.kind, self.value = kind, float(value)

    def describe(self) -> str:
        """One line for reports."""
        if self.kind == "A":
            return (f"A fixed at {self.value:g} (z scaled so that A = {self.value:g}; "
                    "every set with z*lambda is equivalent)")
        return f"Bouc-Wen bound (A/(beta+gamma))^(1/n) fixed at {self.value:g} rad"

    def as_dict(self) -> dict:
        """``{"fixed": "A", "value": 0.15, "description": ...}``."""
        return {"fixed": self.kind, "value": self.value, "description": self.describe()}

    def lam(self, values: Mapping[str, float]) -> float:
        """The ``lambda`` that maps ``values`` into this normalisation."""
        if self.kind == "A":
            return self.value / values["A"]
        bound = (values["A"] / (values["beta"] + values["gamma"])) ** (1.0 / values["n"])
        return self.value / bound


DEFAULT_NORMALISATION = Normalisation("A", 0.15)


def scale_z(values: Mapping[str, float], lam: float) -> Dict[str, float]:
    """The equivalent parameter set for ``z' = lam*z`` (names of :data:`~softarm.identification.simulate.MODEL_PARAMETERS`)."""
    out = dict(values)
    alpha, n = values["alpha"], values["n"]
    c = alpha + (1.0 - alpha) / lam
    for i in range(1, 7):
        out[f"k{i}"] = values[f"k{i}"] * c
    out["alpha"] = alpha / c
    out["A"] = lam * values["A"]
    out["beta"] = values["beta"] * lam ** (1.0 - n)
    out["gamma"] = values["gamma"] * lam ** (1.0 - n)
    return out


def to_normalisation(values: Mapping[str, float], normalisation: Normalisation = DEFAULT_NORMALISATION):
    """``values`` mapped into ``normalisation`` (the same input-output behaviour)."""
    return scale_z(values, normalisation.lam(values))
