"""Reject, with a clear message, every Modelica feature the exporter cannot export.

The exporter produces a pure ODE FMU without event handling. Rather than
export such models wrongly, it refuses: ``when`` equations, event operators
(``pre``, ``sample``, ``reinit``...), discrete variables, algorithm sections
and event-generating relations on time-varying variables (a relation is
event-free inside ``noEvent(...)``; ``abs`` never generates events, MLS 3.7.1).
All problems are collected, then reported in one :class:`ExportError`.
"""

from __future__ import annotations

from pymoca import ast

from .errors import ExportError
from .pymoca_workarounds import operator_name

__all__ = ["check_supported", "STATE_EVENT_POLICIES"]

_EVENT_OPERATORS = {"pre", "edge", "change", "sample", "reinit", "initial",
                    "terminal", "delay", "spatialDistribution", "cardinality",
                    "homotopy", "semiLinear"}
_EVENT_FUNCTIONS = {"sign", "floor", "ceil", "integer", "div", "mod", "rem"}
_RELATIONS = {"<", ">", "<=", ">=", "==", "<>"}
_FIXED_PREFIXES = {"parameter", "constant"}


def _time_varying_names(flat_class: ast.Class) -> set[str]:
    names = {"time"}
    for name, symbol in flat_class.symbols.items():
        if not _FIXED_PREFIXES & set(symbol.prefixes):
            names.add(name)
    return names


def _refs(node, found):
    if isinstance(node, ast.ComponentRef):
        found.add(node.name)
    if isinstance(node, list):
        for item in node:
            _refs(item, found)
    elif isinstance(node, ast.Node):
        for key, value in node.__dict__.items():
            if key not in ("parent", "scope", "parent_instance"):
                _refs(value, found)
    return found


class _Scanner:
    def __init__(self, flat_class: ast.Class, state_events: str):
        self.varying = _time_varying_names(flat_class)
        self.problems: list[tuple[str, str]] = []
        self.warnings: list[tuple[str, str]] = []
        self.state_events = state_events

    def _is_varying(self, node) -> bool:
        return bool(_refs(node, set()) & self.varying)

    def expression(self, node, where: str, protected: bool = False):
        if isinstance(node, list):
            for item in node:
                self.expression(item, where, protected)
            return
        if isinstance(node, ast.Expression):
            op = operator_name(node)
            if op == "noEvent" or (op == "smooth" and _smooth_order(node) >= 0):
                protected = True
            elif op in _EVENT_OPERATORS:
                self.problems.append((f"event operator {op}() is not supported", where))
            elif not protected and (op in _RELATIONS or op in _EVENT_FUNCTIONS) \
                    and self._is_varying(node.operands):
                if self.state_events == "error":
                    self.problems.append((
                        f"'{op}' on a time-varying expression generates events, which are "
                        "not supported (wrap it in noEvent() or smooth(0, ...) if the "
                        "result is continuous)", where))
                else:
                    self.warnings.append((f"'{op}' evaluated without event detection", where))
            self.expression(node.operands, where, protected)
        elif isinstance(node, ast.IfExpression):
            self.expression(node.conditions, where, protected)
            self.expression(node.expressions, where, protected)
        elif isinstance(node, ast.Array):
            self.expression(node.values, where, protected)

    def equation(self, equation, where_prefix: str):
        where = f"{where_prefix}{_describe(equation)}"
        if isinstance(equation, ast.WhenEquation):
            self.problems.append(("when equations (events) are not supported", where))
        elif isinstance(equation, ast.Equation):
            self.expression([equation.left, equation.right], where)
        elif isinstance(equation, ast.IfEquation):
            self.expression(equation.conditions, where)
            for block in equation.blocks:
                for inner in block:
                    self.equation(inner, where_prefix)
        elif isinstance(equation, ast.ForEquation):
            for inner in equation.equations:
                self.equation(inner, where_prefix)
        elif isinstance(equation, ast.Function):
            if equation.name in _EVENT_OPERATORS:
                self.problems.append((f"{equation.name}() is not supported", where))
            elif equation.name != "assert":
                self.problems.append((f"equation-level call {equation.name}() is not supported", where))


def _smooth_order(node: ast.Expression) -> int:
    order = node.operands[0] if node.operands else None
    return int(order.value) if isinstance(order, ast.Primary) and \
        isinstance(order.value, (int, float)) else -1


def _describe(equation) -> str:
    if isinstance(equation, ast.Equation):
        return f"{_text(equation.left)} = {_text(equation.right)}"
    if isinstance(equation, ast.Function):
        return f"{equation.name}(...)"
    return type(equation).__name__


def _text(node) -> str:
    """A compact, readable rendering of an expression for error messages."""
    if isinstance(node, ast.ComponentRef):
        return node.name
    if isinstance(node, ast.Primary):
        return repr(node.value)
    if isinstance(node, ast.Expression):
        args = [_text(o) for o in node.operands]
        op = operator_name(node)
        if len(args) == 2 and not op.isidentifier():
            return f"({args[0]} {op} {args[1]})"
        if len(args) == 1 and op == "-":
            return f"-{args[0]}"
        return f"{op}({', '.join(args)})"
    if isinstance(node, ast.IfExpression):
        return (f"if {_text(node.conditions[0])} then {_text(node.expressions[0])} "
                f"else {_text(node.expressions[-1])}")
    if isinstance(node, ast.Array):
        return "{" + ", ".join(_text(v) for v in node.values) + "}"
    return str(node)


STATE_EVENT_POLICIES = ("error", "continuous")


def check_supported(model_name: str, flat_class: ast.Class,
                    state_events: str = "error") -> list[str]:
    """Raise one ExportError listing every unsupported feature of the flat class.

    Parameters
    ----------
    model_name : str
        Name of the exported class, for the message.
    flat_class : pymoca.ast.Class
        The flattened class, before ``noEvent`` is stripped.
    state_events : {"error", "continuous"}
        What to do with relations and ``sign`` etc. on time-varying
        expressions outside ``noEvent``/``smooth``: refuse them (default), or
        evaluate them without event detection, which is exact only when the
        expression is continuous where the relation switches (the caller
        asserts that; each such place is returned as a warning).

    Returns
    -------
    list of str
        Warnings, one per relation evaluated without events.
    """
    if state_events not in STATE_EVENT_POLICIES:
        raise ValueError(f"state_events must be one of {STATE_EVENT_POLICIES}, "
                         f"not {state_events!r}")
    scanner = _Scanner(flat_class, state_events)
    for name, symbol in flat_class.symbols.items():
        type_name = getattr(symbol.type, "name", str(symbol.type))
        if "discrete" in symbol.prefixes:
            scanner.problems.append(("discrete variables are not supported", name))
        elif type_name in ("Integer", "Boolean", "String") and \
                not _FIXED_PREFIXES & set(symbol.prefixes):
            scanner.problems.append((f"time-varying {type_name} variables are not supported "
                                     "(only as parameters)", name))
    for equation in flat_class.equations:
        scanner.equation(equation, "")
    for equation in flat_class.initial_equations:
        scanner.equation(equation, "initial equation ")
    if getattr(flat_class, "statements", None) or getattr(flat_class, "initial_statements", None):
        scanner.problems.append(("algorithm sections are not supported", "algorithm"))
    if scanner.problems:
        if len(scanner.problems) == 1:
            reason, where = scanner.problems[0]
            raise ExportError(model_name, reason, where)
        lines = "\n".join(f"  - {reason} [{where}]" for reason, where in scanner.problems)
        raise ExportError(model_name, f"{len(scanner.problems)} unsupported features:\n{lines}")
    return [f"{reason} [{where}]" for reason, where in scanner.warnings]
