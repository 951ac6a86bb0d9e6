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

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .errors import ExportError
from .frontend import FlatModel, Variable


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
        if var.value is None:
            if isinstance(var.start, (int, float)):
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


def _solve_system(flat, residuals, unknowns, names, what, defaults=None):
    """Sort ``residuals(unknowns) = 0`` block-triangularly and solve each linear block."""
    n = len(unknowns)
    if len(residuals) != n:
        raise ExportError(flat.name, f"unbalanced {what}: {len(residuals)} equations for "
                          f"{n} unknowns ({', '.join(names)})")
    if n == 0:
        return {}
    r = ca.vertcat(*[e for e, _ in residuals])
    v = ca.vertcat(*unknowns)
    for e, text in residuals:
        if not _depends(e, unknowns):
            kind = "identically zero residual" if ca.is_equal(ca.simplify(e), 0) else \
                "equation determines no unknown (redundant or inconsistent)"
            raise ExportError(flat.name, f"{kind} in the {what} (for example a modifier "
                              "binding a name to itself, such as seg(u = u))", text)
    sparsity = ca.jacobian_sparsity(r, v)
    if ca.sprank(sparsity) < n:
        raise ExportError(flat.name, f"structurally singular {what}: the equations do not "
                          f"determine all of {', '.join(names)}")
    _, rowperm, colperm, rowblock, colblock, _, _ = sparsity.btf()
    blocks = [(list(rowperm[rowblock[b]:rowblock[b + 1]]),
               list(colperm[colblock[b]:colblock[b + 1]])) for b in range(len(rowblock) - 1)]
    owner = {col: b for b, (_, cols) in enumerate(blocks) for col in cols}
    incidence = sparsity.get_triplet()
    needs = [set() for _ in blocks]
    row_block = {row: b for b, (rows, _) in enumerate(blocks) for row in rows}
    for row, col in zip(*incidence):
        if owner[col] != row_block[row]:
            needs[row_block[row]].add(owner[col])
    solved_syms, solved_exprs, done = [], [], set()
    while len(done) < len(blocks):
        ready = [b for b in range(len(blocks)) if b not in done and needs[b] <= done]
        for b in ready:
            rows, cols = blocks[b]
            block_vars = [unknowns[c] for c in cols]
            block_res = ca.vertcat(*[residuals[i][0] for i in rows])
            if solved_syms:
                block_res = ca.substitute(block_res, ca.vertcat(*solved_syms),
                                          ca.vertcat(*solved_exprs))
            bv = ca.vertcat(*block_vars)
            jac = ca.jacobian(block_res, bv)
            if ca.depends_on(jac, bv):
                eqs = "\n  ".join(residuals[i][1] for i in rows)
                raise ExportError(flat.name, "nonlinear algebraic loop in the "
                                  f"{what} for {', '.join(names[c] for c in cols)} "
                                  "is not supported", eqs)
            _check_regular(flat, jac, defaults or {}, [names[c] for c in cols], what)
            rest = ca.substitute(block_res, bv, ca.SX.zeros(bv.shape))
            solution = -rest / jac if len(cols) == 1 else ca.solve(jac, -rest)
            solved_syms += block_vars
            solved_exprs += [solution[i] for i in range(len(cols))]
            done.add(b)
    return {unknowns[i].name(): e for i, e in zip(range(n), _in_order(unknowns, solved_syms, solved_exprs))}


def _in_order(unknowns, syms, exprs):
    by_name = {s.name(): e for s, e in zip(syms, exprs)}
    return [by_name[u.name()] for u in unknowns]


def _initial_states(flat, states, free_syms, dep_syms, dep_exprs):
    def resolved(expr):
        return ca.substitute(ca.SX(expr), ca.vertcat(*dep_syms), ca.vertcat(*dep_exprs)) \
            if dep_syms else ca.SX(expr)
    xs = [v.symbol for v in states]
    starts = [resolved(v.start if v.start is not None else 0.0) for v in states]
    equations = [(resolved(e), t) for e, t in flat.initial_equations]
    for e, text in equations:
        extra = [s.name() for s in ca.symvar(e)
                 if not any(ca.is_equal(s, k) for k in xs + free_syms)]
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
        if any(not any(ca.is_equal(s, k) for k in free_syms) for s in ca.symvar(e)):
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
    allowed = ders + [v.symbol for v in flat.variables if v.role != "parameter"] \
        + [v.symbol for v in free] + [flat.time]
    for e, text in residuals:
        stray = [s.name() for s in ca.symvar(e) if not any(ca.is_equal(s, a) for a in allowed)]
        if stray:
            raise ExportError(flat.name, f"equation refers to unknown symbols {stray}", text)
    defaults = {v.name: float(v.value) for v in free}
    solution = _solve_system(flat, residuals, unknowns, names, "model equations", defaults)
    xdot = _column(solution[d.name()] for d in ders)
    y = _column(solution[v.symbol.name()] if v.role == "algebraic" else v.symbol
                for v in outputs)
    x0 = _initial_states(flat, states, [v.symbol for v in free], dep_syms, dep_exprs)
    checks = _column(resolved(c) for c, _ in flat.checks)
    return ExplicitOde(flat=flat, t=flat.time, states=states, inputs=inputs,
                       parameters=free, outputs=outputs, xdot=xdot, y=y, x0=x0,
                       checks=checks, check_messages=[m for _, m in flat.checks])
