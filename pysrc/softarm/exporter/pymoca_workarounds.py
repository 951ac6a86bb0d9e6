"""Everything pymoca 0.12.0 gets wrong, corrected in one place.

Each function here works around one measured behaviour of the pinned pymoca;
``tests/exporter/test_exporter_pymoca_workarounds.py`` has a regression test per item
that fails when the pinned behaviour changes (then the workaround can go).

1. Parse cache: pymoca caches parse trees in ``$XDG_CACHE_HOME/pymoca``; the
   exporter edits the trees it gets, so it always parses with
   ``bypass_cache=True`` (:func:`parse_text`).
2. Short connectors (``connector RealInput = input Real;``): the parser drops
   the ``input``/``output`` prefix of a short class definition, and the
   flattener turns a component of such a type into a connector stub, which
   breaks flattening (``KeyError: 'hyst.z'``). :func:`demote_short_connectors`
   recovers the prefix from the source text and makes the class a plain
   derived type, which flattens; ``connect()`` then yields the equality.
3. Causality through derived types: the flattener strips ``input``/``output``
   from every component whose type is not ``Real`` itself, even at the top
   level (``input Types.Torque u`` comes out as a plain variable).
   :func:`top_level_causality` reads causality from the unflattened class.
4. ``assert(...)`` in an equation section crashes the CasADi backend ("Tried
   to look up expression before it was reached by the tree walker").
   :func:`extract_asserts` takes them out of the flat class and turns each
   condition into an auxiliary variable ``cond ? 1 : 0`` the exporter lifts
   out again, so conditions arrive as CasADi expressions.
5. ``noEvent`` and ``smooth`` are unknown to the CasADi backend ("Unknown
   function noEvent"); after flattening they are ComponentRef operators.
   Without event handling both are the identity on their (last) argument:
   :func:`strip_event_operators` removes them (after
   :mod:`softarm.exporter.unsupported` has used them to tell event-free
   relations from event-generating ones).
6. Modifier scope: in ``Segment seg(L = L)`` pymoca resolves the right-hand
   ``L`` inside ``seg`` (giving ``seg.L = seg.L``: a parameter bound to itself,
   or the residual ``seg.u - seg.u`` that still passes pymoca's balance check)
   whenever the component's class has an element of that name. MLS 7.2.4 says
   it is looked up in the enclosing class. :func:`alias_modifier_references`
   redirects such references through an alias declared in the enclosing
   class (``__softarm_alias_L = L``), which pymoca resolves correctly.
   :mod:`softarm.exporter.ode` still rejects identically zero residuals, the
   symptom of this bug, should another form of it slip through.
7. Arrays of derived types (``parameter Types.Stiffness k[6]``) lose their
   dimensions in flattening (``k[6]`` is later "not an array").
   :func:`inline_derived_types` replaces every short ``type X = Real(...)``
   (and demoted connector) by its built-in base type and copies the type's
   modifiers (``unit``, ``quantity``...) onto the component.

Not corrected here: pymoca orders parameters differently from their
declaration (components' first); :mod:`softarm.exporter.variables` numbers
value references by name, so the order never matters.
"""

from __future__ import annotations

import copy
import re
from typing import Iterable

from pymoca import ast, parser

from .errors import ExportError

__all__ = ["alias_modifier_references", "ALIAS_PREFIX", "CHECK_PREFIX", "demote_short_connectors",
           "extract_asserts", "find_class", "indexed_modifier_references", "inline_derived_types",
           "operator_name", "parse_text", "resolve_class", "short_connector_prefixes",
           "strip_event_operators", "top_level_causality"]

CHECK_PREFIX = "__softarm_check_"
"""Name prefix of the auxiliary variables that carry assert conditions."""
ALIAS_PREFIX = "__softarm_alias_"
"""Name prefix of the aliases that carry modifier values (item 6)."""

_COMMENT_RE = re.compile(r"//[^\n]*|/\*.*?\*/", re.S)
_SHORT_CONNECTOR_RE = re.compile(
    r"\bconnector\s+([A-Za-z_]\w*)\s*=\s*(input|output)\b")


def parse_text(text: str) -> ast.Tree:
    """Parse one Modelica file, never through pymoca's parse cache (item 1)."""
    return parser.parse(text, bypass_cache=True)


def short_connector_prefixes(texts: Iterable[str]) -> dict[str, str]:
    """Causality prefix of every short connector, by class name (item 2).

    Raises
    ------
    ExportError
        If two short connectors of the same name have different prefixes
        (the recovery works by name).
    """
    found: dict[str, str] = {}
    for text in texts:
        for name, prefix in _SHORT_CONNECTOR_RE.findall(_COMMENT_RE.sub("", text)):
            if found.get(name, prefix) != prefix:
                raise ExportError("<library>", f"short connectors named {name!r} "
                                  "are declared both input and output")
            found[name] = prefix
    return found


def _all_classes(node: ast.Class):
    for cls in node.classes.values():
        yield cls
        yield from _all_classes(cls)


def demote_short_connectors(tree: ast.Tree, prefixes: dict[str, str]) -> dict[int, str]:
    """Turn short signal connectors into derived types (item 2).

    Returns
    -------
    dict
        ``id(class) -> "input" | "output"`` for every class changed, for
        :func:`top_level_causality`.
    """
    changed = {}
    for cls in _all_classes(tree):
        if (cls.type == "connector" and cls.is_short_class_definition
                and cls.name in prefixes):
            cls.type = "type"
            changed[id(cls)] = prefixes[cls.name]
    return changed


def _cref_names(cref: ast.ComponentRef) -> list[str]:
    names = [cref.name]
    while cref.child:
        cref = cref.child[0]
        names.append(cref.name)
    return names


def resolve_class(scope: ast.Class, cref: ast.ComponentRef) -> ast.Class | None:
    """Look a class name up from ``scope`` outwards (enclosing classes first)."""
    names = _cref_names(cref)
    while scope is not None:
        found = scope
        for name in names:
            found = found.classes.get(name) if found is not None else None
        if found is not None:
            return found
        scope = getattr(scope, "parent", None)
    return None


def find_class(tree: ast.Tree, model_name: str) -> ast.Class:
    """The class ``model_name`` (dotted) in ``tree``, or ExportError."""
    found = resolve_class(tree, ast.ComponentRef.from_string(model_name))
    if found is None:
        raise ExportError(model_name, "class not found in the library")
    return found


def _type_causality(scope: ast.Class, cref, connectors: dict[int, str], depth=0):
    if not isinstance(cref, ast.ComponentRef) or depth > 20:
        return None
    cls = resolve_class(scope, cref)
    if cls is None:
        return None
    if id(cls) in connectors:
        return connectors[id(cls)]
    for ext in cls.extends:  # a derived type of a derived connector
        found = _type_causality(cls, ext.component, connectors, depth + 1)
        if found:
            return found
    return None


def top_level_causality(model: ast.Class, connectors: dict[int, str]) -> dict[str, str]:
    """``name -> "input" | "output"`` for the model's own components (item 3).

    Components inherited through ``extends`` are included.
    """
    causality: dict[str, str] = {}
    for ext in model.extends:
        base = resolve_class(model, ext.component)
        if base is not None:
            causality.update(top_level_causality(base, connectors))
    for name, symbol in model.symbols.items():
        prefix = next((p for p in symbol.prefixes if p in ("input", "output")), None)
        prefix = prefix or _type_causality(model, symbol.type, connectors)
        if prefix:
            causality[name] = prefix
    return causality


def _message(argument) -> str:
    if isinstance(argument, ast.Primary) and isinstance(argument.value, str):
        return argument.value
    return "assertion failed"


def extract_asserts(flat_class: ast.Class) -> list[str]:
    """Replace each equation-section assert by an auxiliary variable (item 4).

    The assert ``assert(c, "msg")`` becomes the variable
    ``__softarm_check_<i>`` with the equation ``v = if c then 1 else 0``.

    Returns
    -------
    list of str
        The assert messages, in the order of the auxiliary variables.
    """
    messages, kept = [], []
    for equation in flat_class.equations:
        if isinstance(equation, ast.Function) and equation.name == "assert":
            name = f"{CHECK_PREFIX}{len(messages)}"
            symbol = ast.Symbol(name=name, type=ast.ComponentRef(name="Real"))
            flat_class.symbols[name] = symbol
            condition = equation.arguments[0]
            kept.append(ast.Equation(
                left=ast.ComponentRef(name=name),
                right=ast.IfExpression(conditions=[condition], expressions=[
                    ast.Primary(value=1.0), ast.Primary(value=0.0)])))
            messages.append(_message(equation.arguments[1])
                            if len(equation.arguments) > 1 else "assertion failed")
        else:
            kept.append(equation)
    flat_class.equations = kept
    return messages


_IDENTITY_OPERATORS = {"noEvent": 0, "smooth": 1}  # operator -> index of the kept argument


def operator_name(node: ast.Expression) -> str:
    """The operator or function name of an expression node.

    pymoca stores built-in operators as strings but function calls such as
    ``noEvent`` as a ComponentRef (after flattening).
    """
    op = node.operator
    if isinstance(op, ast.ComponentRef):
        names = _cref_names(op)
        return ".".join(names)
    return str(op)


def _strip(node):
    if isinstance(node, list):
        return [_strip(item) for item in node]
    if isinstance(node, ast.Expression) and operator_name(node) in _IDENTITY_OPERATORS:
        return _strip(node.operands[_IDENTITY_OPERATORS[operator_name(node)]])
    if isinstance(node, ast.Node):
        for key, value in node.__dict__.items():
            if key not in ("parent", "scope", "parent_instance") and isinstance(value, (ast.Node, list)):
                node.__dict__[key] = _strip(value)
    return node


def strip_event_operators(flat_class: ast.Class) -> None:
    """Replace ``noEvent(e)`` and ``smooth(n, e)`` by ``e`` everywhere (item 5)."""
    flat_class.equations = _strip(flat_class.equations)
    flat_class.initial_equations = _strip(flat_class.initial_equations)


def _element_names(cls: ast.Class, depth: int = 0) -> set[str]:
    names = set(cls.symbols)
    for ext in cls.extends:
        base = resolve_class(cls, ext.component)
        if base is not None and depth < 20:
            names |= _element_names(base, depth + 1)
    return names


def _component_refs(node, found):
    if isinstance(node, ast.ComponentRef):
        found.append(node)
    elif isinstance(node, list):
        for item in node:
            _component_refs(item, found)
    elif isinstance(node, ast.Node) and not isinstance(node, ast.Class):
        for key, value in node.__dict__.items():
            if key not in ("parent", "scope", "parent_instance"):
                _component_refs(value, found)
    return found


def _alias(owner: ast.Class, name: str) -> str:
    alias = ALIAS_PREFIX + name
    if alias not in owner.symbols:
        symbol = copy.copy(owner.symbols[name])
        symbol.name = alias
        symbol.prefixes = [p for p in symbol.prefixes if p not in ("input", "output")]
        symbol.class_modification = ast.ClassModification()
        symbol.value = ast.ComponentRef(name=name)
        symbol.comment = f"alias of {name} (pymoca workaround)"
        owner.symbols[alias] = symbol
    return alias


def alias_modifier_references(tree: ast.Tree) -> list[str]:
    """Route modifier values that pymoca would resolve in the wrong scope (item 6).

    Returns
    -------
    list of str
        ``"Class.component(element = name)"`` for every rewritten reference.
    """
    rewritten = []
    for owner in list(_all_classes(tree)):
        for symbol in list(owner.symbols.values()):
            arguments = getattr(symbol.class_modification, "arguments", None) or []
            if not arguments or not isinstance(symbol.type, ast.ComponentRef):
                continue
            component_class = resolve_class(owner, symbol.type)
            if component_class is None:
                continue
            inner = _element_names(component_class)
            for argument in arguments:
                mod = argument.value
                if not isinstance(mod, ast.ElementModification) or not mod.modifications:
                    continue
                for ref in _component_refs(mod.modifications, []):
                    if ref.name in inner and ref.name in owner.symbols and not ref.child:
                        ref.name = _alias(owner, ref.name)
                        rewritten.append(f"{owner.name}.{symbol.name}"
                                         f"({mod.component.name} = {ref.name})")
    return rewritten


def indexed_modifier_references(tree: ast.Tree) -> list[str]:
    """Modifier values that refer to an array element, e.g. ``b(c = k[2])``.

    pymoca 0.12.0's flattening drops the subscript of such a reference, so the
    binding silently becomes the first element (``k[1]``); the front end
    refuses them. Returns ``"Class.component(element = name[...])"`` for each.
    """
    found = []
    for owner in list(_all_classes(tree)):
        for symbol in list(owner.symbols.values()):
            for argument in getattr(symbol.class_modification, "arguments", None) or []:
                mod = argument.value
                # A declaration's own binding (`parameter Real d = k[2]`) keeps
                # its subscript; the modifiers of a component's elements do not.
                if not isinstance(mod, ast.ElementModification) or not mod.modifications \
                        or mod.component.name == "value":
                    continue
                for ref in _component_refs(mod.modifications, []):
                    node = ref
                    while node is not None:
                        if any(i is not None for group in (node.indices or []) for i in group):
                            found.append(f"{owner.name}.{symbol.name}"
                                         f"({mod.component.name} = {ref.name}[...])")
                            break
                        node = node.child[0] if node.child else None
    return found


_BUILTIN = ("Real", "Integer", "Boolean", "String")


def _base_type(scope: ast.Class, cref, depth=0):
    """(builtin name, [type modification arguments, outermost type last]) or None."""
    if not isinstance(cref, ast.ComponentRef) or depth > 20:
        return None
    if cref.name in _BUILTIN and not cref.child:
        return cref.name, []
    cls = resolve_class(scope, cref)
    if cls is None or not cls.is_short_class_definition or len(cls.extends) != 1 \
            or cls.type not in ("type", "connector"):
        return None
    ext = cls.extends[0]
    found = _base_type(cls, ext.component, depth + 1)
    if found is None:
        return None
    base, arguments = found
    return base, arguments + list(getattr(ext.class_modification, "arguments", []) or [])


def inline_derived_types(tree: ast.Tree) -> int:
    """Give every component of a short derived type its built-in base type (item 7).

    Modifiers of the type come first, the component's own ones after them,
    and a type modifier is dropped when the component modifies the same
    attribute (the component's wins, MLS 7.2.5). Returns the number of
    components changed.
    """
    changed = 0
    for owner in list(_all_classes(tree)):
        for symbol in owner.symbols.values():
            if not isinstance(symbol.type, ast.ComponentRef) or symbol.type.name in _BUILTIN:
                continue
            found = _base_type(owner, symbol.type)
            if found is None:
                continue
            base, type_arguments = found
            own = symbol.class_modification.arguments if symbol.class_modification else []
            own_names = {a.value.component.name for a in own
                         if isinstance(a.value, ast.ElementModification)}
            kept = [copy.copy(a) for a in type_arguments
                    if isinstance(a.value, ast.ElementModification)
                    and a.value.component.name not in own_names]
            symbol.class_modification = ast.ClassModification(arguments=kept + list(own))
            symbol.type = ast.ComponentRef(name=base)
            changed += 1
    return changed
