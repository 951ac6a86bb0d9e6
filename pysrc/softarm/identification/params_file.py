"""The parameter file ``identified.toml``: write it, read it as FMU overrides or a model.

Layout (TOML)::

    [parameters]          # FMU parameter names and values (SI units)
    "k[1]" = 9.1e-05
    ...
    D = 1.91e-05
    [units]               # unit of each parameter
    [stderr]              # standard errors of the estimated ones
    [normalisation]       # which member of the equivalent family (fixed, value, description)
    [fit]                 # rmse_rad, validation_rmse_rad, converged, ...
    [[sources]]           # every log used: path, sha256, role

:func:`load_parameter_file` returns the ``[parameters]`` table as FMU
parameter overrides (``Scenario(plant=...)``, :class:`~softarm.plants.fmu.FmuPlant`);
:func:`plant_parameters` builds the controller's
:class:`~softarm.model.PlantParameters` from it.
"""

from __future__ import annotations

import math
import os
from typing import Dict, Mapping, Optional

from softarm.errors import Problem, ProblemsError
from softarm.tomlcompat import tomllib

__all__ = ["FMU_UNITS", "ParameterFileError", "load_parameter_file", "plant_parameters",
           "to_fmu_names", "write_parameter_file"]

FMU_UNITS = {"L": "m", "m": "kg", "g": "m/s2", "D": "N.m.s/rad", "alpha": "1", "A": "1",
             "beta": "1", "gamma": "1", "n": "1", **{f"k[{i}]": "N.m/rad" for i in range(1, 7)},
             "symmetricStiffness": ""}
"""Units of the parameters, as in the FMU's modelDescription (``beta``, ``gamma``: rad^-n, written 1 there)."""


class ParameterFileError(ProblemsError):
    """An unreadable or invalid parameter file (every problem listed)."""


def to_fmu_names(values: Mapping[str, float]) -> Dict[str, object]:
    """``k1..k6`` -> ``k[1]..k[6]``; other names unchanged."""
    return {(f"k[{name[1:]}]" if name[:1] == "k" and name[1:].isdigit() else name): v
            for name, v in values.items()}


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        value = float(value)
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    text = str(value).replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ")
    return f'"{text}"'


def _key(name: str) -> str:
    return name if name.replace("_", "").isalnum() else f'"{name}"'


def write_parameter_file(path, parameters: Mapping[str, object], *, stderr: Mapping[str, float] = None,
                         normalisation: Optional[dict] = None, fit: Optional[dict] = None,
                         sources=(), header: str = "") -> None:
    """Write ``identified.toml`` (atomically).

    Parameters
    ----------
    parameters : mapping
        FMU names and values (``k[1]``...; :func:`to_fmu_names` converts).
    stderr : mapping, optional
        Standard errors by FMU name.
    normalisation, fit : dict, optional
        Flat tables of numbers, strings and Booleans.
    sources : iterable of dict
        ``path``, ``sha256``, ``role`` of each log.
    """
    from softarm.simulation.files import atomic_write

    lines = [f"# {line}" for line in header.splitlines()] + ["", "[parameters]"]
    lines += [f"{_key(k)} = {_toml_value(v)}" for k, v in parameters.items()]
    lines += ["", "[units]"] + [f'{_key(k)} = "{FMU_UNITS.get(k, "")}"' for k in parameters]
    for title, table in (("stderr", stderr), ("normalisation", normalisation), ("fit", fit)):
        if table:
            lines += ["", f"[{title}]"]
            lines += [f"{_key(k)} = {_toml_value(v)}" for k, v in table.items() if v is not None]
    for source in sources:
        lines += ["", "[[sources]]"] + [f"{_key(k)} = {_toml_value(v)}" for k, v in source.items()]
    atomic_write(path, lambda f: f.write("\n".join(lines) + "\n"))


def load_parameter_file(path) -> Dict[str, object]:
    """FMU parameter overrides from a parameter file's ``[parameters]`` table.

    Raises
    ------
    ParameterFileError
        Missing or unreadable file, no ``[parameters]`` table, a value that is
        not a finite number (``symmetricStiffness``: a Boolean), or an
        unknown name (all listed).
    """
    path = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
    except FileNotFoundError:
        raise ParameterFileError([Problem(path, "no such file")]) from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
        raise ParameterFileError([Problem(path, f"not a readable TOML file ({exc})")]) from None
    table = data.get("parameters")
    if not isinstance(table, dict) or not table:
        raise ParameterFileError([Problem(path, "no [parameters] table (expected FMU names = values)")])
    problems, values = [], {}
    for name, value in to_fmu_names(table).items():
        where = f"{path}: parameters.{name}"
        if name not in FMU_UNITS:
            problems.append(Problem(where, f"unknown parameter; valid: {', '.join(FMU_UNITS)}"))
        elif name == "symmetricStiffness":
            if not isinstance(value, bool):
                problems.append(Problem(where, f"{value!r} is not a Boolean"))
            values[name] = value
        elif isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            problems.append(Problem(where, f"{value!r} is not a finite number"))
        else:
            values[name] = float(value)
    if problems:
        raise ParameterFileError(problems)
    return values


def plant_parameters(path_or_overrides, base=None):
    """The :class:`~softarm.model.PlantParameters` of a parameter file (or an overrides dict).

    Parameters not in the file keep the values of ``base`` (nominal when omitted).

    Raises
    ------
    ParameterFileError
        As :func:`load_parameter_file`, or values outside the model's domain.
    """
    from softarm.model import nominal_parameters

    overrides = (load_parameter_file(path_or_overrides) if not isinstance(path_or_overrides, Mapping)
                 else to_fmu_names(path_or_overrides))
    base = nominal_parameters() if base is None else base
    fields = {}
    k = list(base.k)
    for name, value in overrides.items():
        if name.startswith("k["):
            k[int(name[2:-1]) - 1] = value
        elif name == "symmetricStiffness":
            fields["symmetric_stiffness"] = bool(value)
        else:
            fields[name] = value
    try:
        return base.with_overrides(k=tuple(k), **fields)
    except ValueError as exc:
        raise ParameterFileError([Problem(str(path_or_overrides) if not isinstance(path_or_overrides, Mapping)
                                          else "", str(exc))]) from None
