"""The Co-Simulation integrator settings every FMU exposes as parameters.

The order is the ``SolverSetting`` enum of ``runtime/model.h`` (a test parses
the header and compares); the names are the modelDescription names.
"""

from __future__ import annotations

from typing import NamedTuple


class SolverSetting(NamedTuple):
    """One setting of the embedded integrator."""

    name: str
    type: str
    """``"Real"`` or ``"Integer"``."""
    default: float
    unit: str
    description: str


DEFAULT_REL_TOL = 1e-8
"""Used when the model's experiment annotation gives no Tolerance."""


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
                      "Co-Simulation integrator: 1 = Dormand-Prince 5(4) adaptive, 2 = RK4 fixed step"),
        SolverSetting("solver.relTol", "Real", rel_tol, "", "Relative tolerance (Dormand-Prince)"),
        SolverSetting("solver.absTol", "Real", rel_tol * 1e-2, "",
                      "Absolute tolerance (Dormand-Prince)"),
        SolverSetting("solver.hInit", "Real", 0.0, "s", "Initial step size, 0 = automatic"),
        SolverSetting("solver.hMin", "Real", 1e-12, "s",
                      "Step size below which Dormand-Prince fails"),
        SolverSetting("solver.hMax", "Real", 0.0, "s", "Largest internal step, 0 = no limit"),
        SolverSetting("solver.fixedStep", "Real", 1e-3, "s",
                      "RK4 internal step (at most the communication step)"),
        SolverSetting("solver.maxSteps", "Integer", 100000, "",
                      "Internal steps allowed per communication step"),
    ]


ENUM_NAMES = ("SOLVER_METHOD", "SOLVER_REL_TOL", "SOLVER_ABS_TOL", "SOLVER_H_INIT",
              "SOLVER_H_MIN", "SOLVER_H_MAX", "SOLVER_FIXED_STEP", "SOLVER_MAX_STEPS")
"""The C enum constants, in the same order as :func:`solver_settings`."""
