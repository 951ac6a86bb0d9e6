"""modelDescription.xml for FMI 2.0 and FMI 3.0 from the variable table.

Everything comes from the flattened model: names, causality, variability,
initial, start values, descriptions, units (each with a UnitDefinition),
the DefaultExperiment from the experiment annotation and the ModelStructure,
whose dependencies are the sparsity pattern of the Jacobians. The text is
deterministic (no generation date) so that rebuilt FMUs are byte-identical.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import casadi as ca
import pymoca

from .. import runtime
from .ode import ExplicitOde
from .units import BASE_UNITS, base_units
from .variables import FmuVariable

__all__ = ["display_factor", "GENERATION_TOOL", "model_description", "VENDOR"]

GENERATION_TOOL = f"softarm.exporter (pymoca {pymoca.__version__}, CasADi {ca.__version__})"
VENDOR = "softarm.exporter"


def _format(value: float, type_: str) -> str:
    if type_ == "Boolean":
        return "true" if value else "false"
    if type_ == "Integer":
        return str(int(value))
    return repr(float(value))


def _pattern(expr: ca.SX, wrt: ca.SX) -> list[list[int]]:
    """For each entry of ``expr``, the positions in ``wrt`` it depends on."""
    deps = [[] for _ in range(expr.numel())]
    if expr.numel() and wrt.numel():
        rows, cols = ca.jacobian_sparsity(expr, wrt).get_triplet()
        for r, c in zip(rows, cols):
            deps[r].append(c)
    return deps


def _dependencies(ode: ExplicitOde, exact_states: list[int]):
    """Jacobian sparsity for ModelStructure.

    In continuous time the knowns are the states and inputs; in
    initialization they are the parameters, the inputs and the states whose
    start is exact (the others are replaced by x0(p)).

    Returns
    -------
    tuple
        Dependencies of xdot and y on (x, u), and of xdot, y and x0 at the
        start on (p, u, exact states).
    """
    xu = ca.vertcat(ode.x, ode.u)
    calculated = [i for i in range(ode.x.numel()) if i not in exact_states]
    x_calc = ca.vertcat(*[ode.x[i] for i in calculated]) if calculated else ca.SX(0, 1)
    x0_calc = ca.vertcat(*[ode.x0[i] for i in calculated]) if calculated else ca.SX(0, 1)

    def at_start(e):
        return ca.substitute(e, x_calc, x0_calc) if calculated else e
    knowns = ca.vertcat(ode.p, ode.u, *[ode.x[i] for i in exact_states])
    return (_pattern(ode.xdot, xu), _pattern(ode.y, xu), _pattern(at_start(ode.xdot), knowns),
            _pattern(at_start(ode.y), knowns), _pattern(ode.x0, knowns))


def _units(variables: list[FmuVariable]) -> ET.Element | None:
    names = sorted({v.unit for v in variables if v.unit})
    if not names:
        return None
    displays = {}
    for v in variables:
        if v.display_unit and v.display_unit != v.unit:
            displays.setdefault(v.unit, set()).add(v.display_unit)
    root = ET.Element("UnitDefinitions")
    for name in names:
        factor, exponents = base_units(name)
        unit = ET.SubElement(root, "Unit", name=name)
        base = ET.SubElement(unit, "BaseUnit")
        for key in BASE_UNITS:
            if key in exponents:
                base.set(key, str(exponents[key]))
        if factor != 1.0:
            base.set("factor", repr(factor))
        for display in sorted(displays.get(name, ())):
            ET.SubElement(unit, "DisplayUnit", name=display,
                          factor=repr(display_factor(name, display)))
    return root


def display_factor(unit: str, display_unit: str) -> float:
    """FMI DisplayUnit factor: value in ``display_unit`` = factor * value in ``unit``.

    Raises
    ------
    ValueError
        When the two units are not of the same dimension.
    """
    unit_factor, unit_exponents = base_units(unit)
    display_factor_, display_exponents = base_units(display_unit)
    if unit_exponents != display_exponents:
        raise ValueError(f"displayUnit {display_unit!r} is not a unit of the same kind as "
                         f"{unit!r}")
    return unit_factor / display_factor_


def _experiment(ode: ExplicitOde) -> ET.Element | None:
    keys = {"StartTime": "startTime", "StopTime": "stopTime",
            "Tolerance": "tolerance", "Interval": "stepSize"}
    given = {keys[k]: repr(v) for k, v in ode.flat.experiment.items() if k in keys}
    return ET.Element("DefaultExperiment", dict(sorted(given.items()))) if given else None


def _vendor_annotation(parent: ET.Element, ode: ExplicitOde, fmi_version: int) -> None:
    if fmi_version == 2:
        tool = ET.SubElement(ET.SubElement(parent, "VendorAnnotations"), "Tool", name=VENDOR)
    else:
        tool = ET.SubElement(ET.SubElement(parent, "Annotations"), "Annotation", type=VENDOR)
    ET.SubElement(tool, "ModelicaSources", sha256=ode.flat.source_hash, modelName=ode.flat.name)


def _interface_flags(fmi_version: int, kind: str) -> dict[str, str]:
    state = "FMUState" if fmi_version == 3 else "FMUstate"
    flags = {f"canGetAndSet{state}": "true", f"canSerialize{state}": "true",
             ("providesDirectionalDerivatives" if fmi_version == 3
              else "providesDirectionalDerivative"): "true"}
    if kind == "CoSimulation":
        flags["canHandleVariableCommunicationStepSize"] = "true"
    elif fmi_version == 2:
        flags["completedIntegratorStepNotNeeded"] = "true"
    else:
        flags["needsCompletedIntegratorStep"] = "false"
    return flags


def model_description(ode: ExplicitOde, variables: list[FmuVariable], model_identifier: str,
                      token: str, fmi_version: int, source_files: list[str]) -> bytes:
    """The modelDescription.xml document.

    Parameters
    ----------
    ode : ExplicitOde
    variables : list of FmuVariable
        Sorted by value reference.
    model_identifier : str
    token : str
        GUID (FMI 2) / instantiationToken (FMI 3).
    fmi_version : int
        2 or 3.
    source_files : list of str
        C files in ``sources/`` (listed as SourceFiles in FMI 2).

    Returns
    -------
    bytes
        UTF-8 XML with declaration.
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    flat = ode.flat
    attributes = {"fmiVersion": "2.0" if fmi_version == 2 else "3.0",
                  "modelName": flat.name,
                  "guid" if fmi_version == 2 else "instantiationToken": token,
                  "description": flat.description,
                  "generationTool": GENERATION_TOOL,
                  "variableNamingConvention": "structured"}
    if fmi_version == 2:
        attributes["numberOfEventIndicators"] = "0"
    root = ET.Element("fmiModelDescription", attributes)
    for kind in ("ModelExchange", "CoSimulation"):
        element = ET.SubElement(root, kind, modelIdentifier=model_identifier,
                                **_interface_flags(fmi_version, kind))
        if fmi_version == 2:
            files = ET.SubElement(element, "SourceFiles")
            for name in source_files:
                ET.SubElement(files, "File", name=name)
    units = _units(variables)
    if units is not None:
        root.append(units)
    categories = ET.SubElement(root, "LogCategories")
    for name, text in runtime.LOG_CATEGORIES:  # the ones the C runtime logs with
        ET.SubElement(categories, "Category", name=name, description=text)
    experiment = _experiment(ode)
    if experiment is not None:
        root.append(experiment)
    # Element order is fixed by the schemas: FMI 2 puts VendorAnnotations
    # before ModelVariables, FMI 3 puts Annotations last.
    if fmi_version == 2:
        _vendor_annotation(root, ode, fmi_version)
        _variables_fmi2(root, variables)
    else:
        _variables_fmi3(root, variables)
    _structure(root, ode, variables, fmi_version)
    if fmi_version == 3:
        _vendor_annotation(root, ode, fmi_version)
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def _common(v: FmuVariable) -> dict[str, str]:
    attrs = {"name": v.name, "valueReference": str(v.vr)}
    if v.description:
        attrs["description"] = v.description
    attrs["causality"] = v.causality
    attrs["variability"] = v.variability
    if v.initial and not (v.causality == "parameter" and v.initial == "exact"):
        attrs["initial"] = v.initial
    return attrs


def _by_name(variables):
    return {v.name: v for v in variables}


def _variables_fmi2(root: ET.Element, variables: list[FmuVariable]) -> None:
    container = ET.SubElement(root, "ModelVariables")
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    for v in variables:
        var = ET.SubElement(container, "ScalarVariable", _common(v))
        typed = ET.SubElement(var, v.type)
        if v.start is not None:
            typed.set("start", _format(v.start, v.type))
        if v.derivative_of:
            typed.set("derivative", str(index[v.derivative_of]))
        if v.unit:
            typed.set("unit", v.unit)
        _limits(typed.set, v)


def _limits(set_attribute, v: FmuVariable) -> None:
    """displayUnit, min and max (in the schemas' attribute order)."""
    if v.display_unit and v.display_unit != v.unit:
        set_attribute("displayUnit", v.display_unit)
    if v.type == "Boolean":
        return
    for name in ("min", "max"):
        value = getattr(v, name)
        if value is not None:
            set_attribute(name, _format(value, v.type))


_FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def _variables_fmi3(root: ET.Element, variables: list[FmuVariable]) -> None:
    container = ET.SubElement(root, "ModelVariables")
    by_name = _by_name(variables)
    for v in variables:
        attrs = _common(v)
        if v.start is not None:
            attrs["start"] = _format(v.start, v.type)
        if v.derivative_of:
            attrs["derivative"] = str(by_name[v.derivative_of].vr)
        if v.unit:
            attrs["unit"] = v.unit
        _limits(attrs.__setitem__, v)
        ET.SubElement(container, _FMI3_TYPES[v.type], attrs)


def _structure(root, ode, variables, fmi_version):
    state_var = {v.state_index: v for v in variables if v.state_index is not None}
    exact = sorted(i for i, v in state_var.items() if v.initial == "exact")
    f_deps, g_deps, f0_deps, g0_deps, x0_deps = _dependencies(ode, exact)
    # columns of (x, u) and (p, u, exact states) -> variables
    input_var = {v.index: v for v in variables if v.kind == "MODEL_INPUT"}
    param_var = {v.index: v for v in variables if v.kind == "MODEL_PARAMETER"}
    nx, np_ = len(ode.states), len(ode.parameters)
    xu = [state_var[i] for i in range(nx)] + [input_var[i] for i in range(len(ode.inputs))]
    pu = [param_var[i] for i in range(np_)] + [input_var[i] for i in range(len(ode.inputs))] \
        + [state_var[i] for i in exact]
    position = {v.name: i + 1 for i, v in enumerate(variables)}
    ref = (lambda v: position[v.name]) if fmi_version == 2 else (lambda v: v.vr)
    outputs = sorted((v for v in variables if v.causality == "output"), key=ref)
    derivatives = sorted((v for v in variables if v.kind == "MODEL_DERIVATIVE"), key=ref)

    def deps_text(columns, table):
        return " ".join(str(r) for r in sorted(ref(table[c]) for c in columns))

    structure = ET.SubElement(root, "ModelStructure")
    unknown = "Unknown" if fmi_version == 2 else None

    def add(parent_tag, tag, var, deps):
        parent = parent_tag if parent_tag is not None else structure
        attrs = {"index": str(ref(var))} if fmi_version == 2 else {"valueReference": str(ref(var))}
        attrs["dependencies"] = deps
        ET.SubElement(parent, tag, attrs)

    lists = {}
    if fmi_version == 2:
        lists = {name: ET.SubElement(structure, name)
                 for name in ("Outputs", "Derivatives", "InitialUnknowns")}
    for v in outputs:
        add(lists.get("Outputs"), unknown or "Output", v, deps_text(g_deps[v.index], xu))
    for v in derivatives:
        add(lists.get("Derivatives"), unknown or "ContinuousStateDerivative", v,
            deps_text(f_deps[v.index], xu))
    initial = [v for v in variables if v.initial in ("approx", "calculated")
               and v.causality in ("output", "local")]
    for v in sorted(initial, key=ref):
        if v.kind == "MODEL_DERIVATIVE":
            columns = f0_deps[v.index]
        elif v.kind == "MODEL_OUTPUT":
            columns = g0_deps[v.index]
        else:
            columns = x0_deps[v.state_index]
        add(lists.get("InitialUnknowns"), unknown or "InitialUnknown", v, deps_text(columns, pu))
    for element in lists.values():  # the FMI 2 schema wants no empty list (a model without outputs)
        if len(element) == 0:
            structure.remove(element)
