"""Argument checks shared by the controllers: one clear ValueError per bad value."""

import math


def check_positive(name: str, value) -> float:
    """Return ``value`` as a float if it is finite and > 0, else raise ValueError naming it."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, not {value!r}") from None
    if not math.isfinite(number) or number <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, not {value!r}")
    return number
