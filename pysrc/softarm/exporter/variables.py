"""The FMU's variable table: names, value references, FMI attributes.

Value references are stable: ``time`` is 0, every other variable gets
1, 2, ... in the order of its name (Python string order), never in pymoca's
order. The same table feeds ``model.c``, ``modelDescription.xml`` and the
documentation, so they cannot disagree.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import casadi as ca

from .ode import ExplicitOde
from .solver_settings import DEFAULT_REL_TOL, solver_settings

__all__ = ["fmu_variables", "FmuVariable", "KINDS", "solver_start"]

KINDS = ("MODEL_TIME", "MODEL_PARAMETER", "MODEL_STATE", "MODEL_DERIVATIVE",
         "MODEL_INPUT", "MODEL_OUTPUT", "MODEL_SOLVER")
"""``ModelVarKind`` of model.h, by value."""


@dataclass
class FmuVariable:
    """One row of the variable table."""

    name: str
    kind: str
    """One of :data:`KINDS`."""
    type: str
    """``"Real"``, ``"Integer"`` or ``"Boolean"``."""
    index: int
    """Position in p, x, xdot, u, y or solver."""
    causality: str
    variability: str
    initial: str | None = None
    start: float | None = None
    unit: str = ""
    description: str = ""
    derivative_of: str | None = None
    """For a derivative: the name of its state variable."""
    state_index: int | None = None
    """For a state (local or output): its position in x."""
    vr: int = -1
    min: float | None = None
    max: float | None = None
    display_unit: str = ""


def _number(value) -> float:
    return float(ca.evalf(value)) if isinstance(value, ca.SX) else float(value)


def fmu_variables(ode: ExplicitOde) -> list[FmuVariable]:
    """The variable table of ``ode`` sorted by value reference."""
    rows = [FmuVariable("time", "MODEL_TIME", "Real", 0, "independent", "continuous",
                        unit="s", description="Simulation time")]
    for i, v in enumerate(ode.parameters):
        rows.append(FmuVariable(v.name, "MODEL_PARAMETER", v.type, i, "parameter", "fixed",
                                "exact", _number(v.value), v.unit, v.description,
                                min=v.min, max=v.max, display_unit=v.display_unit))
    outputs = {v.name: i for i, v in enumerate(ode.outputs)}
    for i, v in enumerate(ode.states):
        fixed_start = ode.p.numel() == 0 or not ca.depends_on(ode.x0[i], ode.p)
        initial, start = ("exact", _number(ode.x0[i])) if fixed_start else ("calculated", None)
        display = _display_unit(v, ode.outputs)
        if v.name in outputs:  # a state that is also an output: one variable
            rows.append(FmuVariable(v.name, "MODEL_OUTPUT", "Real", outputs[v.name], "output",
                                    "continuous", initial, start, v.unit, v.description,
                                    state_index=i, display_unit=display))
        else:
            rows.append(FmuVariable(v.name, "MODEL_STATE", "Real", i, "local", "continuous",
                                    initial, start, v.unit, v.description, state_index=i,
                                    display_unit=display))
        rows.append(FmuVariable(f"der({v.name})", "MODEL_DERIVATIVE", "Real", i, "local",
                                "continuous", "calculated", None,
                                _derivative_unit(v.unit), f"Time derivative of {v.name}",
                                derivative_of=v.name))
    for i, v in enumerate(ode.inputs):
        start = _number(v.start) if v.start is not None else 0.0
        rows.append(FmuVariable(v.name, "MODEL_INPUT", "Real", i, "input", "continuous",
                                None, start, v.unit, v.description,
                                display_unit=v.display_unit))
    state_names = {v.name for v in ode.states}
    for i, v in enumerate(ode.outputs):
        if v.name not in state_names:
            rows.append(FmuVariable(v.name, "MODEL_OUTPUT", "Real", i, "output", "continuous",
                                    "calculated", None, v.unit, v.description,
                                    display_unit=v.display_unit))
    rel_tol = ode.flat.experiment.get("Tolerance", DEFAULT_REL_TOL)
    for i, s in enumerate(solver_settings(rel_tol)):
        rows.append(FmuVariable(s.name, "MODEL_SOLVER", s.type, i, "parameter", "fixed",
                                "exact", float(s.default), s.unit, s.description,
                                min=s.min, max=s.max))
    names = [r.name for r in rows]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise ValueError(f"duplicate variable names: {', '.join(duplicates)}")
    rows[1:] = sorted(rows[1:], key=lambda r: r.name)
    for vr, row in enumerate(rows):
        row.vr = vr
    return rows


def _display_unit(state, outputs) -> str:
    """displayUnit of a state (an output of the same name may carry it)."""
    if state.display_unit:
        return state.display_unit
    return next((v.display_unit for v in outputs if v.name == state.name), "")


def _derivative_unit(unit: str) -> str:
    """Unit of der(v) for a variable of ``unit`` (divided by seconds)."""
    if not unit:
        return ""
    numerator, slash, denominator = unit.partition("/")
    numerator = "1" if numerator == "1" else numerator
    if not slash:
        return f"{numerator}/s"
    match = re.fullmatch(r"s(\d*)", denominator)
    if match:
        return f"{numerator}/s{int(match.group(1) or 1) + 1}"
    return f"{numerator}/({denominator.strip('()')}.s)"


def solver_start(ode: ExplicitOde) -> list[float]:
    """Defaults of the solver settings, in enum order."""
    rel_tol = ode.flat.experiment.get("Tolerance", DEFAULT_REL_TOL)
    return [float(s.default) for s in solver_settings(rel_tol)]
