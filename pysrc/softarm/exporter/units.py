"""Modelica unit strings -> SI base-unit exponents for FMI UnitDefinitions.

FMPy refuses to load an FMU that uses a unit without a UnitDefinition, so
every unit a variable carries is declared with its ``BaseUnit`` exponents.
The grammar is the one of Modelica unit strings (MLS 19.1): factors joined
by ``.``, at most one ``/``, integer exponents written after the symbol
(``m2``, ``s-1``), ``1`` for dimensionless, optional parentheses after ``/``.
"""

from __future__ import annotations

import math
import re

__all__ = ["BASE_UNITS", "base_units", "UnitError"]

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
"""The FMI BaseUnit attributes, in the order FMI lists them."""

# symbol -> (factor, exponents of BASE_UNITS)
_KNOWN = {
    "kg": (1.0, {"kg": 1}), "g": (1e-3, {"kg": 1}),
    "m": (1.0, {"m": 1}), "mm": (1e-3, {"m": 1}), "cm": (1e-2, {"m": 1}),
    "s": (1.0, {"s": 1}), "ms": (1e-3, {"s": 1}), "min": (60.0, {"s": 1}),
    "h": (3600.0, {"s": 1}),
    "A": (1.0, {"A": 1}), "K": (1.0, {"K": 1}), "mol": (1.0, {"mol": 1}),
    "cd": (1.0, {"cd": 1}), "rad": (1.0, {"rad": 1}),
    "deg": (math.pi / 180.0, {"rad": 1}),
    "N": (1.0, {"kg": 1, "m": 1, "s": -2}),
    "J": (1.0, {"kg": 1, "m": 2, "s": -2}),
    "W": (1.0, {"kg": 1, "m": 2, "s": -3}),
    "Pa": (1.0, {"kg": 1, "m": -1, "s": -2}),
    "bar": (1e5, {"kg": 1, "m": -1, "s": -2}),
    "Hz": (1.0, {"s": -1}),
    "V": (1.0, {"kg": 1, "m": 2, "s": -3, "A": -1}),
    "1": (1.0, {}),
}

_FACTOR_RE = re.compile(r"^([A-Za-z]+|1)(-?\d+)?$")


class UnitError(ValueError):
    """A unit string that cannot be translated."""


def _product(text: str, unit: str):
    factor, exponents = 1.0, {}
    text = text.strip()
    if text.startswith("(") and text.endswith(")"):
        text = text[1:-1]
    for part in text.split("."):
        match = _FACTOR_RE.match(part.strip())
        if not match or match.group(1) not in _KNOWN:
            raise UnitError(f"unit {unit!r}: unknown factor {part!r}")
        power = int(match.group(2) or 1)
        scale, base = _KNOWN[match.group(1)]
        factor *= scale ** power
        for name, exp in base.items():
            exponents[name] = exponents.get(name, 0) + exp * power
    return factor, exponents


def base_units(unit: str) -> tuple[float, dict[str, int]]:
    """Factor and non-zero base-unit exponents of a Modelica unit string.

    Examples
    --------
    >>> base_units("N.m/rad")
    (1.0, {'kg': 1, 'm': 2, 's': -2, 'rad': -1})
    """
    if unit.count("/") > 1:
        raise UnitError(f"unit {unit!r}: more than one '/'")
    numerator, _, denominator = unit.partition("/")
    factor, exponents = _product(numerator, unit)
    if denominator:
        div_factor, div_exponents = _product(denominator, unit)
        factor /= div_factor
        for name, exp in div_exponents.items():
            exponents[name] = exponents.get(name, 0) - exp
    ordered = {name: exponents[name] for name in BASE_UNITS if exponents.get(name)}
    return factor, ordered
