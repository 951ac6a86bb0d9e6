"""The Co-Simulation integrator settings every FMU exposes as parameters.

The order is the ``SolverSetting`` enum of ``runtime/model.h`` (a test parses
the header and compares); the names are the modelDescription names.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = ["ABS_TOL_MAX", "ABS_TOL_MIN", "DEFAULT_REL_TOL", "ENUM_NAMES", "FIXED_STEP_MIN", "MAX_STEPS_MAX",
           "REL_TOL_MAX", "REL_TOL_MIN", "solver_settings", "SolverSetting"]


class SolverSetting(NamedTuple):
    """One setting of the embedded integrator."""

    name: str
    type: str
    """``"Real"`` or ``"Integer"``."""
    default: float
    unit: str
    description: str
    min: float | None = None
    max: float | None = None


DEFAULT_REL_TOL = 1e-8
"""Used when the model's experiment annotation gives no Tolerance."""

# Bounds of the settings (the SOLVER_*_MIN/MAX macros of runtime/model.h; a
# test compares them). Why these values: docs/runtime.md, "Solver settings".
REL_TOL_MIN = 1e-14
"""Hairer's DOPRI5 refuses rtol <= 10 * unit roundoff (2.2e-16 in double
precision); 1e-14 keeps a margin of 4.5 above that."""
REL_TOL_MAX = 0.1
"""The step-size controller assumes small local errors."""
ABS_TOL_MIN = 1e-16
"""DBL_EPSILON-scale: below it an absolute error on a state of order one
cannot be represented."""
ABS_TOL_MAX = 1.0
FIXED_STEP_MIN = 1e-9
"""With MAX_STEPS_MAX this lets one RK4 call cover a 1 ms communication step."""
MAX_STEPS_MAX = 1000000
"""Bounds the time of one doStep (1e6 DOPRI5 steps took 2.1-2.4 s on the
development machine; an internal step costs 6 right-hand-side evaluations)."""


def solver_settings(rel_tol: float = DEFAULT_REL_TOL) -> list[SolverSetting]:
    """The settings in ``SolverSetting`` enum order, with their defaults.

    Parameters
    ----------
    rel_tol : float
        Default relative tolerance (the experiment annotation's Tolerance).
    """
    if not 0.0 < rel_tol < 1.0:
        raise ValueError(f"relative tolerance must be in (0, 1), not {rel_tol!r}")
    return [
        SolverSetting("solver.method", "Integer", 1, "",
                      "Co-Simulation integrator: 1 = Dormand-Prince 5(4) adaptive, 2 = RK4 fixed step",
                      1, 2),
        SolverSetting("solver.relTol", "Real", rel_tol, "1", "Relative tolerance (Dormand-Prince)",
                      REL_TOL_MIN, REL_TOL_MAX),
        SolverSetting("solver.absTol", "Real", rel_tol * 1e-2, "1",
                      "Absolute tolerance (Dormand-Prince), in the unit of each state",
                      ABS_TOL_MIN, ABS_TOL_MAX),
        SolverSetting("solver.hInit", "Real", 0.0, "s", "Initial step size, 0 = automatic", 0.0),
        SolverSetting("solver.hMin", "Real", 1e-12, "s",
                      "Step size below which Dormand-Prince fails", 0.0),
        SolverSetting("solver.hMax", "Real", 0.0, "s", "Largest internal step, 0 = no limit", 0.0),
        SolverSetting("solver.fixedStep", "Real", 1e-3, "s",
                      "RK4 internal step (at most the communication step)", FIXED_STEP_MIN),
        SolverSetting("solver.maxSteps", "Integer", 100000, "",
                      "Internal steps allowed per communication step", 1, MAX_STEPS_MAX),
    ]


ENUM_NAMES = ("SOLVER_METHOD", "SOLVER_REL_TOL", "SOLVER_ABS_TOL", "SOLVER_H_INIT",
              "SOLVER_H_MIN", "SOLVER_H_MAX", "SOLVER_FIXED_STEP", "SOLVER_MAX_STEPS")
"""The C enum constants, in the same order as :func:`solver_settings`."""
