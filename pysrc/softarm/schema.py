"""One configuration schema: settings declared on dataclass fields, checked in one place.

A setting's default, unit, bounds and choices are declared once, where the
field is::

    @dataclass(frozen=True)
    class LimitsConfig:
        p_max: float = setting(2.0, unit="bar", gt=0.0, le=2.5)
        \"\"\"Highest pressure ever commanded [bar].\"\"\"

and :func:`check_section` reads raw values (parsed TOML, command-line
overrides) against those declarations, returning the typed values and every
problem found, each located by its dotted key. The rig configuration, the
co-simulation scenario and study files all use it, so a value is accepted or
refused the same way wherever it comes from. Relations between fields
(``angle_min < angle_max``) are checked by the owner of the section, after
each field passed on its own.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import typing
from dataclasses import MISSING, dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

from softarm.errors import Problem

__all__ = ["Setting", "check_fields", "check_section", "check_value", "defaults", "same_as", "setting", "setting_of",
           "unknown_keys"]


@dataclass(frozen=True)
class Setting:
    """What a field accepts.

    Attributes
    ----------
    unit : str
        Unit shown in messages and docs (``"bar"``, ``"rad"``, ``""``).
    ge, gt, le, lt : float or None
        Inclusive or exclusive bounds on a number (each element of a tuple).
    choices : tuple or None
        The accepted values (strings or numbers).
    length : int or None
        Required length of a tuple value.
    nonempty : bool
        A string must not be blank.
    hint : str
        Appended to a message about a bad value (what a good one looks like).
    """

    unit: str = ""
    ge: Optional[float] = None
    gt: Optional[float] = None
    le: Optional[float] = None
    lt: Optional[float] = None
    choices: Optional[Tuple[Any, ...]] = None
    length: Optional[int] = None
    nonempty: bool = False
    hint: str = ""

    def span(self) -> str:
        """The accepted range in words (``"in (0, 2.5] [bar]"``), or ``""``."""
        low = self.gt if self.gt is not None else self.ge
        high = self.lt if self.lt is not None else self.le
        unit = f" [{self.unit}]" if self.unit else ""
        if low is not None and high is not None:
            left = "(" if self.gt is not None else "["
            right = ")" if self.lt is not None else "]"
            return f"in {left}{_fmt(low)}, {_fmt(high)}{right}{unit}"
        if low is not None:
            return f"{'>' if self.gt is not None else '>='} {_fmt(low)}{unit}"
        if high is not None:
            return f"{'<' if self.lt is not None else '<='} {_fmt(high)}{unit}"
        return ""


def setting(default: Any = MISSING, *, default_factory: Any = MISSING, **declared) -> Any:
    """A dataclass field with its :class:`Setting` (keywords as its attributes)."""
    metadata = {"setting": Setting(**declared)}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=metadata)
    return field(default=default, metadata=metadata)


def same_as(cls, name: str, default: Any = MISSING) -> Any:
    """A field declared like ``cls.name`` (its setting and, unless given, its default).

    An adapter's own settings use it to take the rules of the configuration
    key they stand for, so a value is judged the same in both places.
    """
    source = next(f for f in dataclasses.fields(cls) if f.name == name)
    if default is MISSING:
        default = source.default
    return field(default=default, metadata=dict(source.metadata))


def check_fields(obj, skip: Sequence[str] = ()) -> List[Problem]:
    """Every field of dataclass instance ``obj`` checked against its declared setting."""
    problems: List[Problem] = []
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        if f.name not in skip:
            check_value(f.name, getattr(obj, f.name), hints[f.name], setting_of(f), problems)
    return problems


def setting_of(f: dataclasses.Field) -> Setting:
    """The :class:`Setting` of a field (an unconstrained one when none was declared)."""
    return f.metadata.get("setting", Setting())


def defaults(cls) -> Dict[str, Any]:
    """``{name: default}`` of the fields of ``cls`` that have one."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not MISSING:
            out[f.name] = f.default
        elif f.default_factory is not MISSING:
            out[f.name] = f.default_factory()
    return out


def _fmt(value) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _unit(spec: Setting) -> str:
    return f" [{spec.unit}]" if spec.unit else ""


def _number(loc: str, value: Any, spec: Setting, integer: bool, problems: List[Problem]):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
        what = "an integer" if integer else "a number"
        problems.append(Problem(loc, f"must be {what}{_unit(spec)}, not {value!r}"))
        return None
    if not integer:
        value = float(value)
        if not math.isfinite(value):
            problems.append(Problem(loc, f"must be finite, not {value!r}"))
            return None
    bad = ((spec.ge is not None and value < spec.ge) or (spec.gt is not None and value <= spec.gt)
           or (spec.le is not None and value > spec.le) or (spec.lt is not None and value >= spec.lt))
    if bad:
        problems.append(Problem(loc, f"must be {spec.span()}, not {_fmt(value)}"
                                     + (f"; {spec.hint}" if spec.hint else "")))
        return None
    return value


def check_value(loc: str, value: Any, annotation: Any, spec: Setting, problems: List[Problem]):
    """``value`` converted to ``annotation`` if it obeys ``spec``; else None with a problem added.

    Supports ``float``, ``int``, ``str``, ``bool``, ``Optional[...]`` (None
    passes), ``Tuple[float, ...]`` and ``Dict`` (taken as is).
    """
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is typing.Union:
        if value is None:
            return None
        inner = [a for a in args if a is not type(None)]
        return check_value(loc, value, inner[0], spec, problems)
    if annotation is bool:
        if not isinstance(value, bool):
            problems.append(Problem(loc, f"must be true or false, not {value!r}"))
            return None
        return value
    if annotation in (int, float):
        number = _number(loc, value, spec, annotation is int, problems)
        if number is not None and spec.choices is not None and number not in spec.choices:
            problems.append(Problem(loc, f"must be one of {', '.join(_fmt(c) for c in spec.choices)}, "
                                         f"not {_fmt(number)}" + (f"; {spec.hint}" if spec.hint else "")))
            return None
        return number
    if annotation is str:
        if not isinstance(value, str):
            problems.append(Problem(loc, f"must be a string, not {value!r}"))
            return None
        if spec.nonempty and not value.strip():
            problems.append(Problem(loc, "must not be empty" + (f" ({spec.hint})" if spec.hint else "")))
            return None
        if spec.choices is not None and value not in spec.choices:
            close = difflib.get_close_matches(value, [str(c) for c in spec.choices], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            problems.append(Problem(loc, f"must be one of {', '.join(repr(c) for c in spec.choices)}, "
                                         f"not {value!r}{hint}"))
            return None
        return value
    if origin in (tuple, list) or annotation in (tuple, list):
        item_type = args[0] if args else float
        if not isinstance(value, (list, tuple)) or (spec.length is not None and len(value) != spec.length):
            count = f"{spec.length} " if spec.length is not None else ""
            problems.append(Problem(loc, f"must be a list of {count}numbers{_unit(spec)}, not {value!r}"))
            return None
        before = len(problems)
        items = [check_value(f"{loc}[{i}]", v, item_type, spec, problems) for i, v in enumerate(value)]
        return None if len(problems) > before else tuple(items)
    if origin is dict or annotation is dict:
        if not isinstance(value, Mapping):
            problems.append(Problem(loc, f"must be a table, not {value!r}"))
            return None
        return dict(value)
    return value


def unknown_keys(prefix: str, given: Mapping[str, Any], known: Sequence[str], what: str) -> List[Problem]:
    """One problem per key of ``given`` not in ``known``, with a did-you-mean hint."""
    problems = []
    for key in given:
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"did you mean {close[0]!r}? " if close else ""
            loc = f"{prefix}.{key}" if prefix else str(key)
            problems.append(Problem(loc, f"unknown key; {hint}known keys of {what}: {', '.join(sorted(known))}"))
    return problems


def check_section(cls, raw: Mapping[str, Any], prefix: str = "", what: str = "") -> Tuple[Dict[str, Any], List[Problem]]:
    """Check a raw table against the fields of dataclass ``cls``.

    Parameters
    ----------
    cls : dataclass type
        Fields declared with :func:`setting` (others are taken unchecked).
    raw : mapping
        The given values; missing fields take their defaults.
    prefix : str
        Location prefix (``"limits"``); a problem is located ``"limits.p_max"``.
    what : str
        How unknown-key messages name the table (default ``[prefix]``).

    Returns
    -------
    (dict, list of Problem)
        The typed values (None where a value was bad) and every problem.
    """
    problems: List[Problem] = []
    if not isinstance(raw, Mapping):
        return {}, [Problem(prefix or "<root>", f"must be a table, not {type(raw).__name__}")]
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    problems += unknown_keys(prefix, raw, names, what or (f"[{prefix}]" if prefix else cls.__name__))
    base = defaults(cls)
    values: Dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        loc = f"{prefix}.{f.name}" if prefix else f.name
        if f.name in raw:
            values[f.name] = check_value(loc, raw[f.name], hints[f.name], setting_of(f), problems)
        elif f.name in base:
            values[f.name] = base[f.name]
        else:
            spec = setting_of(f)
            problems.append(Problem(loc, "is required" + (f" ({spec.hint})" if spec.hint else "")))
            values[f.name] = None
    return values, problems
