"""Back end: flat model -> explicit ODE ``x' = f(t, x, u, p)``, ``y = g(t, x, u, p)``.

The residual equations are sorted block-triangularly (CasADi's
Dulmage-Mendelsohn ``btf`` on the incidence of the unknowns: derivatives and
algebraic variables); every block must be linear in its own unknowns and is
solved symbolically. What cannot be turned into an explicit ODE this way is
refused with an :class:`ExportError` naming the equations: unbalanced models,
identically zero or redundant residuals, structurally singular systems and
nonlinear algebraic loops.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import ExportError
from .frontend import FlatModel, Variable

__all__ = ["bound_checks", "ExplicitOde", "to_ode"]


@dataclass
class ExplicitOde:
    """The exported model: symbols, expressions and their metadata.

    All expressions are CasADi SX in the symbols ``t``, ``x``, ``u``, ``p``.
    Lists of variables are sorted by name.
    """

    flat: FlatModel
    t: ca.SX
    states: list[Variable]
    inputs: list[Variable]
    parameters: list[Variable]
    """Free parameters (numeric bindings); dependent ones are substituted."""
    outputs: list[Variable]
    xdot: ca.SX
    y: ca.SX
    x0: ca.SX
    """Initial states as expressions of ``p``."""
    checks: ca.SX
    """One entry per assert: 1 when it holds (expression of ``p``)."""
    check_messages: list[str]

    @property
    def x(self) -> ca.SX:
        return _column(v.symbol for v in self.states)

    @property
    def u(self) -> ca.SX:
        return _column(v.symbol for v in self.inputs)

    @property
    def p(self) -> ca.SX:
        return _column(v.symbol for v in self.parameters)

    def jacobians(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """Dense ``A = df/dx, B = df/du, C = dg/dx, D = dg/du``."""
        return tuple(ca.densify(ca.jacobian(e, v)) for e, v in
                     ((self.xdot, self.x), (self.xdot, self.u),
                      (self.y, self.x), (self.y, self.u)))


def _column(symbols) -> ca.SX:
    symbols = list(symbols)
    return ca.vertcat(*symbols) if symbols else ca.SX(0, 1)


def _depends(expr: ca.SX, symbols: list[ca.SX]) -> bool:
    return bool(symbols) and ca.depends_on(expr, ca.vertcat(*symbols))


def _free_parameters(flat: FlatModel):
    """Split parameters into free ones and dependent ones (substituted away)."""
    free, dependent = [], []
    for var in flat.of_role("parameter"):
        if var.value is None or (isinstance(var.value, float) and math.isnan(var.value)):
            if isinstance(var.start, (int, float)) and math.isfinite(var.start):
                var.value = float(var.start)  # MLS 4.4.4: start is then the value
            else:
                raise ExportError(flat.name, f"parameter {var.name} has no value")
        if isinstance(var.value, (int, float)):
            free.append(var)
        else:
            dependent.append(var)
    syms = [v.symbol for v in dependent]
    exprs = [v.value for v in dependent]
    for _ in range(len(dependent) + 1):  # resolve chains a = b, b = c, ...
        if not any(_depends(e, syms) for e in exprs):
            break
        exprs = ca.substitute(exprs, syms, exprs)
    else:
        names = ", ".join(v.name for v in dependent)
        raise ExportError(flat.name, f"cyclic parameter bindings among: {names}")
    return free, syms, exprs


def _check_regular(flat, jac, defaults, block_names, what):
    """Refuse a linear block that is singular at the default parameter values.

    Only blocks whose matrix depends on parameters alone can be checked
    before run time; the others are checked by the runtime's NaN guards.
    """
    symbols = ca.symvar(jac)
    if any(s.name() not in defaults for s in symbols):
        return
    values = ca.evalf(ca.substitute(jac, ca.vertcat(*symbols),
                                    ca.DM([defaults[s.name()] for s in symbols]))) \
        if symbols else ca.evalf(jac)
    matrix = np.array(values, dtype=float)
    if not np.all(np.isfinite(matrix)) or np.linalg.matrix_rank(matrix) < matrix.shape[0]:
        raise ExportError(flat.name, f"singular linear system in the {what} for "
                          f"{', '.join(block_names)} at the default parameter values")


def _blocks(sparsity: ca.Sparsity):
    """Diagonal blocks (rows, columns) of the block-triangular form and, for
    each block, the other blocks whose unknowns it uses."""
    _, rowperm, colperm, rowblock, colblock, _, _ = sparsity.btf()
    blocks = [(list(rowperm[rowblock[b]:rowblock[b + 1]]),
               list(colperm[colblock[b]:colblock[b + 1]])) for b in range(len(rowblock) - 1)]
    column_block = {col: b for b, (_, cols) in enumerate(blocks) for col in cols}
    row_block = {row: b for b, (rows, _) in enumerate(blocks) for row in rows}
    needs = [set() for _ in blocks]
    for row, col in zip(*sparsity.get_triplet()):
        if column_block[col] != row_block[row]:
            needs[row_block[row]].add(column_block[col])
    return blocks, needs


def _check_equations(flat, residuals, unknowns, names, what):
    n = len(unknowns)
    if len(residuals) != n:
        raise ExportError(flat.name, f"unbalanced {what}: {len(residuals)} equations for "
                          f"{n} unknowns ({', '.join(names)})")
    for e, text in residuals:
        if not _depends(e, unknowns):
            kind = "identically zero residual" if ca.is_equal(ca.simplify(e), 0) else \
                "equation determines no unknown (redundant or inconsistent)"
            raise ExportError(flat.name, f"{kind} in the {what} (for example a modifier "
                              "binding a name to itself, such as seg(u = u))", text)


def _solve_system(flat, residuals, unknowns, names, what, defaults=None):
    """Sort ``residuals(unknowns) = 0`` block-triangularly and solve each linear block.

    Returns
    -------
    dict
        Unknown's symbol name -> its solution (an expression of the knowns).
    """
    _check_equations(flat, residuals, unknowns, names, what)
    if not unknowns:
        return {}
    sparsity = ca.jacobian_sparsity(ca.vertcat(*[e for e, _ in residuals]),
                                    ca.vertcat(*unknowns))
    if ca.sprank(sparsity) < len(unknowns):
        raise ExportError(flat.name, f"structurally singular {what}: the equations do not "
                          f"determine all of {', '.join(names)}")
    blocks, needs = _blocks(sparsity)
    solved_syms, solved_exprs, done = [], [], set()
    while len(done) < len(blocks):
        ready = [b for b in range(len(blocks)) if b not in done and needs[b] <= done]
        if not ready:  # cannot happen for a block-triangular form; never loop forever
            raise ExportError(flat.name, f"cannot order the blocks of the {what}")
        for b in ready:
            rows, cols = blocks[b]
            block_res = ca.vertcat(*[residuals[i][0] for i in rows])
            if solved_syms:
                block_res = ca.substitute(block_res, ca.vertcat(*solved_syms),
                                          ca.vertcat(*solved_exprs))
            block_vars = [unknowns[c] for c in cols]
            block_names = [names[c] for c in cols]
            bv = ca.vertcat(*block_vars)
            jac = ca.jacobian(block_res, bv)
            if ca.depends_on(jac, bv):
                raise ExportError(flat.name, f"nonlinear algebraic loop in the {what} for "
                                  f"{', '.join(block_names)} is not supported",
                                  "\n  ".join(residuals[i][1] for i in rows))
            _check_regular(flat, jac, defaults or {}, block_names, what)
            # Linear: r(v) = J v + r(0) = 0.
            rest = ca.substitute(block_res, bv, ca.SX.zeros(bv.shape))
            solution = -rest / jac if len(cols) == 1 else ca.solve(jac, -rest)
            solved_syms += block_vars
            solved_exprs += [solution[i] for i in range(len(cols))]
            done.add(b)
    return {s.name(): e for s, e in zip(solved_syms, solved_exprs)}


def _initial_states(flat, states, free_names, resolved):
    """x0 as expressions of the free parameters.

    Without initial equations x0 is the states' start values. With them, the
    initial equations plus ``x = start`` for every state that is ``fixed`` or
    not mentioned must form a linear system in the states.
    """
    xs = [v.symbol for v in states]
    state_names = {v.name for v in states}
    starts = [resolved(ca.SX(v.start if v.start is not None else 0.0)) for v in states]
    equations = [(resolved(e), t) for e, t in flat.initial_equations]
    for e, text in equations:
        extra = sorted(s.name() for s in ca.symvar(e)
                       if s.name() not in state_names | free_names)
        if extra:
            raise ExportError(flat.name, "initial equations may involve only states and "
                              f"parameters, not {', '.join(extra)}", text)
    if equations:
        for v, start in zip(states, starts):
            mentioned = any(ca.depends_on(e, v.symbol) for e, _ in equations)
            if v.fixed or not mentioned:
                equations.append((v.symbol - start, f"{v.name} = start"))
        solution = _solve_system(flat, equations, xs, [v.name for v in states],
                                 "initialization problem")
        x0 = [solution[v.symbol.name()] for v in states]
    else:
        x0 = starts
    for v, e in zip(states, x0):
        if any(s.name() not in free_names for s in ca.symvar(e)):
            raise ExportError(flat.name, f"start value of state {v.name} depends on "
                              "something other than parameters")
    return _column(x0)


def to_ode(flat: FlatModel) -> ExplicitOde:
    """Turn a flat model into an explicit ODE with outputs.

    Raises
    ------
    ExportError
        When the model is not an index-0 ODE with linear algebraic blocks.
    """
    free, dep_syms, dep_exprs = _free_parameters(flat)
    states, inputs = flat.of_role("state"), flat.of_role("input")
    algebraics = flat.of_role("algebraic")
    outputs = sorted((v for v in flat.variables if v.output), key=lambda v: v.name)
    if not states:
        raise ExportError(flat.name, "the model has no continuous states")

    def resolved(expr):
        return ca.substitute(expr, ca.vertcat(*dep_syms), ca.vertcat(*dep_exprs)) \
            if dep_syms else expr
    residuals = [(resolved(e), text) for e, text in flat.equations]
    ders = [flat.derivatives[v.name] for v in states]
    unknowns = ders + [v.symbol for v in algebraics]
    names = [f"der({v.name})" for v in states] + [v.name for v in algebraics]
    allowed = {s.name() for s in ders + [flat.time]} | {v.name for v in free} | \
        {v.name for v in flat.variables if v.role != "parameter"}
    for e, text in residuals:
        stray = sorted(s.name() for s in ca.symvar(e) if s.name() not in allowed)
        if stray:
            raise ExportError(flat.name, f"equation refers to unknown symbols {stray}", text)
    defaults = {v.name: float(v.value) for v in free}
    solution = _solve_system(flat, residuals, unknowns, names, "model equations", defaults)
    xdot = _column(solution[d.name()] for d in ders)
    y = _column(solution[v.symbol.name()] if v.role == "algebraic" else v.symbol
                for v in outputs)
    x0 = _initial_states(flat, states, {v.name for v in free}, resolved)
    bounds = bound_checks(flat, free)
    checks = _column([c for c, _ in bounds] + [resolved(c) for c, _ in flat.checks])
    return ExplicitOde(flat=flat, t=flat.time, states=states, inputs=inputs,
                       parameters=free, outputs=outputs, xdot=xdot, y=y, x0=x0,
                       checks=checks,
                       check_messages=[m for _, m in bounds] + [m for _, m in flat.checks])


def _number_text(value: float) -> str:
    return repr(int(value)) if float(value).is_integer() else repr(float(value))


def bound_checks(flat: FlatModel, free: list[Variable]) -> list[tuple[ca.SX, str]]:
    """The ``min``/``max`` of the free parameters' declarations as checks.

    They are checked with the asserts at initialization (and on a restored
    state), so a value outside the declared range fails the same way as a
    violated assert. ``min <= value <= max`` (the bounds are inclusive, MLS 4.9).
    """
    checks = []
    for v in free:
        if v.type == "Boolean":
            continue
        if v.min is not None and v.max is not None and v.min > v.max:
            raise ExportError(flat.name, f"{v.name}: min {v.min!r} is above max {v.max!r}")
        low, high = _number_text(v.min) if v.min is not None else None, \
            _number_text(v.max) if v.max is not None else None
        if low is not None and high is not None:
            text = f"{v.name} must be in [{low}, {high}] (its declared min and max)"
        elif low is not None:
            text = f"{v.name} must be >= {low} (its declared min)"
        elif high is not None:
            text = f"{v.name} must be <= {high} (its declared max)"
        else:
            continue
        if v.min is not None and v.max is not None:
            condition = ca.logic_and(v.symbol >= v.min, v.symbol <= v.max)
        elif v.min is not None:
            condition = v.symbol >= v.min
        else:
            condition = v.symbol <= v.max
        default = float(v.value)
        if (v.min is not None and default < v.min) or (v.max is not None and default > v.max):
            raise ExportError(flat.name, f"{v.name}: the default {default!r} violates {text}")
        checks.append((condition, text))
    return checks
