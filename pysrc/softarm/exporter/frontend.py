"""Front end: a Modelica library folder -> a flat model in CasADi SX.

pymoca 0.12.0 parses and flattens; :mod:`softarm.exporter.pymoca_workarounds`
corrects what it gets wrong; :mod:`softarm.exporter.unsupported` rejects what
the exporter cannot export. The result, :class:`FlatModel`, holds scalar SX
symbols with clean names (``k[1]`` for element 1 of ``k``), the residual
equations, the parameter checks from the asserts and the metadata
(units, descriptions, experiment, documentation) the FMU needs.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np
from pymoca import ast
from pymoca.backends.casadi import generator
from pymoca.tree import flatten

from . import pymoca_workarounds as workarounds
from .errors import ExportError
from .unsupported import check_supported

__all__ = ["FlatModel", "library_files", "load", "parse_library", "source_hash", "Variable"]


@dataclass
class Variable:
    """One scalar variable of the flat model."""

    name: str
    """Modelica name, array elements as ``k[1]``."""
    symbol: ca.SX
    role: str
    """``"parameter"``, ``"state"``, ``"input"`` or ``"algebraic"``."""
    type: str = "Real"
    """``"Real"``, ``"Integer"`` or ``"Boolean"``."""
    value: float | ca.SX | None = None
    """Binding: a number for a free parameter, an expression for a dependent one."""
    start: float | ca.SX | None = None
    fixed: bool = False
    unit: str = ""
    description: str = ""
    output: bool = False
    """True for the model's outputs (a state or an algebraic variable)."""
    min: float | None = None
    """The declaration's ``min`` (a number), or None."""
    max: float | None = None
    display_unit: str = ""


@dataclass
class FlatModel:
    """A flattened Modelica model, ready for :mod:`softarm.exporter.ode`."""

    name: str
    description: str
    time: ca.SX
    variables: list[Variable]
    derivatives: dict[str, ca.SX]
    """State name -> symbol standing for its derivative."""
    equations: list[tuple[ca.SX, str]]
    """Residuals ``r = 0`` with a readable text of each equation."""
    initial_equations: list[tuple[ca.SX, str]]
    checks: list[tuple[ca.SX, str]]
    """Parameter conditions (1 when they hold) and their messages."""
    experiment: dict[str, float] = field(default_factory=dict)
    documentation: str = ""
    source_hash: str = ""
    warnings: list[str] = field(default_factory=list)
    """Relations evaluated without event detection (``state_events="continuous"``)."""
    components: list[tuple[str, str, str, str]] = field(default_factory=list)
    """``(component, class name, description, Documentation info)`` of the
    model's components, in declaration order, for the FMU's documentation."""

    def of_role(self, role: str) -> list[Variable]:
        """The variables with ``role``, in name order."""
        return sorted((v for v in self.variables if v.role == role), key=lambda v: v.name)


def library_files(library_dir: Path) -> list[Path]:
    """All files of a Modelica library, sorted by their path inside it."""
    library_dir = Path(library_dir)
    files = [p for p in library_dir.rglob("*") if p.is_file()
             and not any(part.startswith(".") or part == "__pycache__"
                         for part in p.relative_to(library_dir).parts)]
    return sorted(files, key=lambda p: p.relative_to(library_dir).as_posix())


def source_hash(library_dir: Path) -> str:
    """SHA-256 over the library's files (relative names and contents)."""
    digest = hashlib.sha256()
    for path in library_files(library_dir):
        digest.update(path.relative_to(library_dir).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def _annotation_value(annotation, path: tuple[str, ...]):
    """Primary values of a nested annotation entry, e.g. ('experiment',)."""
    node = annotation
    for name in path:
        if not isinstance(node, ast.ClassModification):
            return None
        node = next((a.value.modifications[0] for a in node.arguments
                     if isinstance(a.value, ast.ElementModification)
                     and a.value.component.name == name and a.value.modifications), None)
    return node


def _experiment(annotation) -> dict[str, float]:
    node = _annotation_value(annotation, ("experiment",))
    result = {}
    if isinstance(node, ast.ClassModification):
        for argument in node.arguments:
            mod = argument.value
            value = mod.modifications[0] if mod.modifications else None
            if isinstance(value, ast.Primary) and isinstance(value.value, (int, float)):
                result[mod.component.name] = float(value.value)
    return result


def _documentation(annotation) -> str:
    node = _annotation_value(annotation, ("Documentation", "info"))
    return node.value if isinstance(node, ast.Primary) and isinstance(node.value, str) else ""


def _primary(value, default=None):
    value = getattr(value, "value", value)
    return default if value is None else value


def parse_library(library_dir: Path):
    """Parse every ``.mo`` file of the library into one pymoca tree.

    Returns
    -------
    tree : pymoca.ast.Tree
    connectors : dict
        The short connectors demoted to derived types (see
        :func:`softarm.exporter.pymoca_workarounds.demote_short_connectors`).
    """
    texts = [p.read_text(encoding="utf-8") for p in library_files(library_dir)
             if p.suffix == ".mo"]
    if not texts:
        raise ExportError(str(library_dir), "no .mo files in the library folder")
    tree = None
    for text in texts:
        parsed = workarounds.parse_text(text)
        if tree is None:
            tree = parsed
        else:
            tree.extend(parsed)
    connectors = workarounds.demote_short_connectors(
        tree, workarounds.short_connector_prefixes(texts))
    return tree, connectors


def _pymoca_model(tree, model_name, state_events):
    flat = flatten(tree, ast.ComponentRef.from_string(model_name))
    flat_class = flat.classes[model_name]
    warnings = check_supported(model_name, flat_class, state_events)
    messages = workarounds.extract_asserts(flat_class)
    workarounds.strip_event_operators(flat_class)
    gen = generator.Generator(flat, model_name, generator._merge_default_options({}))
    generator.GeneratorWalker().walk(gen, flat)
    return gen.model, flat_class, messages, warnings


def _scalar_names(name: str, shape: tuple[int, int]) -> list[str]:
    size = shape[0] * shape[1]
    if size == 1:
        return [name]
    if shape[1] == 1:
        return [f"{name}[{i + 1}]" for i in range(size)]
    # CasADi is column-major: element (i, j) is at i + j*rows.
    return [f"{name}[{i + 1},{j + 1}]" for j in range(shape[1]) for i in range(shape[0])]


def _as_numbers(value, size):
    """A binding as a list of floats, or None when it is an expression."""
    if isinstance(value, (ca.MX, ca.DM)):
        if isinstance(value, ca.MX) and not value.is_constant():
            return None
        value = np.array(ca.DM(value)).ravel(order="F")
    values = np.atleast_1d(np.asarray(value, dtype=float)).ravel()
    if values.size == 1 and size > 1:  # `each` modifier or scalar default
        values = np.repeat(values, size)
    if values.size != size:
        return None
    return [float(v) for v in values]


def load(library_dir: Path, model_name: str, state_events: str = "error") -> FlatModel:
    """Parse, flatten and translate ``model_name`` of a library folder.

    Parameters
    ----------
    library_dir : path-like
        The top package folder (holding ``package.mo``), e.g. ``modelica/SoftArm``.
    model_name : str
        Dotted class name, e.g. ``"SoftArm.Plant"``.
    state_events : {"error", "continuous"}
        Policy for event-generating relations, see
        :func:`softarm.exporter.unsupported.check_supported`.

    Returns
    -------
    FlatModel

    Raises
    ------
    ExportError
        For unsupported features or a class that is not found.
    """
    library_dir = Path(library_dir)
    tree, connectors = parse_library(library_dir)
    model_class = workarounds.find_class(tree, model_name)
    causality = workarounds.top_level_causality(model_class, connectors)
    components = _components(model_class)
    indexed = workarounds.indexed_modifier_references(tree)
    if indexed:
        raise ExportError(model_name, "modifiers that bind an array element are not supported "
                          "(pymoca 0.12.0 binds k[2] as k[1]); bind the whole array, or use "
                          "a parameter of the class itself: " + ", ".join(indexed))
    workarounds.inline_derived_types(tree)
    workarounds.alias_modifier_references(tree)
    try:
        model, flat_class, messages, warnings = _pymoca_model(tree, model_name, state_events)
    except ExportError:
        raise
    except Exception as error:  # pymoca fails with bare KeyErrors etc.
        raise ExportError(model_name, f"pymoca could not translate the model: "
                          f"{type(error).__name__}: {error}") from error
    flat_model = _translate(model, flat_class, messages, causality, model_name, model_class,
                            source_hash(library_dir))
    flat_model.warnings = warnings
    flat_model.components = components
    return flat_model


def _qualified_name(cls) -> str:
    names = []
    while cls is not None and getattr(cls, "name", None) and not isinstance(cls, ast.Tree):
        names.append(cls.name)
        cls = getattr(cls, "parent", None)
    return ".".join(reversed(names))


def _components(model_class) -> list[tuple[str, str, str, str]]:
    """The documented model/block components of ``model_class``."""
    found = []
    for name, symbol in model_class.symbols.items():
        if not isinstance(symbol.type, ast.ComponentRef):
            continue
        cls = workarounds.resolve_class(model_class, symbol.type)
        if cls is None or cls.is_short_class_definition or cls.type not in ("model", "block"):
            continue
        found.append((name, _qualified_name(cls), cls.comment or "",
                      _documentation(cls.annotation)))
    return found


def _symbol_table(model):
    """MX inputs of the flat model and matching scalar SX symbols, by role."""
    groups = [("state", model.states), ("algebraic", model.alg_states),
              ("parameter", model.parameters), ("constant", model.constants),
              # pymoca finds inputs only for plain `input Real` declarations
              ("algebraic", model.inputs)]
    mx_in, sx_in, entries = [model.time], [ca.SX.sym("time")], []
    for role, group in groups:
        for var in group:
            shape = var.symbol.shape
            names = _scalar_names(var.symbol.name(), shape)
            syms = [ca.SX.sym(n) for n in names]
            mx_in.append(var.symbol)
            sx_in.append(ca.reshape(ca.vertcat(*syms), *shape))
            entries.append((role, var, names, syms))
    derivatives = {}
    for state, der in zip(model.states, model.der_states):
        shape = state.symbol.shape
        names = _scalar_names(state.symbol.name(), shape)
        syms = [ca.SX.sym(f"der({name})") for name in names]
        mx_in.append(der.symbol)
        sx_in.append(ca.reshape(ca.vertcat(*syms), *shape))
        derivatives.update(zip(names, syms))
    return mx_in, sx_in, entries, derivatives


def _to_sx(model, mx_in, sx_in, entries):
    """Residuals, initial residuals and symbolic bindings, all in SX.

    Expanding one MX function to SX simplifies as it goes (``x - x`` becomes
    0), which is what the zero-residual check in :mod:`.ode` relies on.
    """
    bindings = []
    for _, var, _, _ in entries:
        for attr in ("value", "start"):
            raw = getattr(var, attr)
            if isinstance(raw, ca.MX) and not raw.is_constant():
                raw = ca.reshape(raw, -1, 1)
                size = var.symbol.numel()
                bindings.append(ca.repmat(raw, size, 1) if raw.numel() == 1 < size else raw)
            else:
                bindings.append(ca.MX.zeros(var.symbol.numel(), 1))

    def column(expressions):
        parts = [ca.reshape(e, -1, 1) for e in expressions]
        return ca.vertcat(*parts) if parts else ca.MX(0, 1)
    function = ca.Function("flat", mx_in, [column(model.equations),
                                           column(model.initial_equations), *bindings],
                           {"allow_free": False}).expand()
    out = function(*sx_in)
    return out[0], out[1], out[2:]


def _texts(residuals, mx_equations):
    """Pair every scalar residual with the text of the equation it came from."""
    texts = [str(e) for e in mx_equations for _ in range(e.numel())]
    return [(residuals[i], texts[i]) for i in range(residuals.numel())]


def _translate(model, flat_class, messages, causality, model_name, model_class, hash_):
    mx_in, sx_in, entries, derivatives = _symbol_table(model)
    residuals, initial_residuals, bound = _to_sx(model, mx_in, sx_in, entries)
    variables, constant_syms, constant_values = [], [], []
    for number, (role, var, names, syms) in enumerate(entries):
        value_expr, start_expr = bound[2 * number], bound[2 * number + 1]
        numbers = _as_numbers(var.value, len(names))
        starts = _as_numbers(var.start, len(names))
        base = var.symbol.name()
        declared = flat_class.symbols.get(base)
        for i, (name, sym) in enumerate(zip(names, syms)):
            value = numbers[i] if numbers is not None else value_expr[i]
            if role == "constant":
                if numbers is None or not math.isfinite(value):
                    raise ExportError(model_name, f"constant {name} has no numeric value")
                constant_syms.append(sym)
                constant_values.append(value)
                continue
            variables.append(Variable(
                name=name, symbol=sym,
                role="input" if causality.get(base) == "input" else role,
                output=causality.get(base) == "output",
                type={bool: "Boolean", int: "Integer"}.get(var.python_type, "Real"),
                value=value if role == "parameter" else None,
                start=starts[i] if starts is not None else start_expr[i],
                fixed=bool(var.fixed),
                unit=str(_primary(getattr(declared, "unit", None), "") or ""),
                description=str(getattr(declared, "comment", "") or ""),
                min=_bound(model_name, name, declared, "min"),
                max=_bound(model_name, name, declared, "max"),
                display_unit=str(_primary(getattr(declared, "displayUnit", None), "") or "")))
    _check_causality(model_name, variables, causality)
    equations = _texts(residuals, model.equations)
    initial = _texts(initial_residuals, model.initial_equations)
    if constant_syms:
        def substitute(pairs):
            return [(ca.substitute(r, ca.vertcat(*constant_syms), ca.DM(constant_values)), t)
                    for r, t in pairs]
        equations, initial = substitute(equations), substitute(initial)
        for v in variables:  # bindings and starts may use constants too
            for attribute in ("value", "start"):
                expr = getattr(v, attribute)
                if isinstance(expr, ca.SX):
                    setattr(v, attribute, ca.substitute(expr, ca.vertcat(*constant_syms),
                                                        ca.DM(constant_values)))
    return _lift_checks(FlatModel(
        name=model_name, description=model_class.comment or "", time=sx_in[0],
        variables=variables, derivatives=derivatives, equations=equations,
        initial_equations=initial, checks=[],
        experiment=_experiment(model_class.annotation),
        documentation=_documentation(model_class.annotation), source_hash=hash_), messages)


def _bound(model_name, name, declared, attribute) -> float | None:
    """A numeric ``min``/``max`` of a declaration (None when not given)."""
    value = _primary(getattr(declared, attribute, None))
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(float(value)):
        raise ExportError(model_name, f"{name}: {attribute} must be a finite number literal, "
                          f"not {value!r}")
    return float(value)


def _check_causality(model_name, variables, causality):
    found = {v.name.split("[")[0] for v in variables}
    missing = sorted(set(causality) - found)
    if missing:
        raise ExportError(model_name, "inputs/outputs missing after flattening: "
                          + ", ".join(missing))
    bad = [v.name for v in variables if v.role == "input" and v.type != "Real"]
    if bad:
        raise ExportError(model_name, "only Real inputs are supported: " + ", ".join(bad))


def _lift_checks(flat: FlatModel, messages: list[str]) -> FlatModel:
    """Move the assert auxiliaries (pymoca workaround 4) into ``flat.checks``."""
    by_name = {v.name: v for v in flat.variables}
    kept_equations = []
    checks = {}
    for residual, text in flat.equations:
        target = next((n for n in by_name if n.startswith(workarounds.CHECK_PREFIX)
                       and ca.depends_on(residual, by_name[n].symbol)), None)
        if target is None:
            kept_equations.append((residual, text))
            continue
        # residual = v - cond  ->  cond = -residual(v = 0)
        aux = by_name[target].symbol
        condition = -ca.substitute(residual, aux, ca.SX(0))
        if not ca.is_equal(ca.simplify(ca.jacobian(residual, aux)), ca.SX(1)):
            raise ExportError(flat.name, "cannot read the assert condition", text)
        checks[target] = condition
    parameters = {v.name for v in flat.variables if v.role == "parameter"}
    for index, message in enumerate(messages):
        name = f"{workarounds.CHECK_PREFIX}{index}"
        condition = checks[name]
        if any(s.name() not in parameters for s in ca.symvar(condition)):
            raise ExportError(flat.name, "asserts are supported on parameters only", message)
        flat.checks.append((condition, message))
    flat.variables = [v for v in flat.variables if not v.name.startswith(workarounds.CHECK_PREFIX)]
    flat.equations = kept_equations
    return flat
