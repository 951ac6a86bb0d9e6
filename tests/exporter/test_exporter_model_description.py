"""modelDescription.xml, model.c and the archive layout of exported FMUs.

The FMUs are exported from tests/support/exporter_models/MiniLib (Oscillator: short
connectors, derived types, an array and a Boolean parameter, asserts and
same-name modifiers), linux64 only to keep the tests fast.
"""

import re
import xml.etree.ElementTree as ET

import pytest
from fmpy.validation import validate_fmu

from support.exporter_models import MINILIB, pymoca_cache  # noqa: F401  (autouse fixture)
from softarm import paths
from softarm.exporter import export_fmu
from softarm.exporter.frontend import source_hash
from softarm.exporter.packaging import read_fmu
from softarm.exporter.solver_settings import ENUM_NAMES, solver_settings
from softarm.exporter.units import UnitError, base_units


@pytest.fixture(scope="module", params=[2, 3])
def oscillator(request, tmp_path_factory):
    path = tmp_path_factory.mktemp(f"fmi{request.param}") / "MiniLib_Oscillator.fmu"
    export_fmu(MINILIB, "MiniLib.Oscillator", path, request.param, platforms=("linux64",))
    files = read_fmu(path)
    return request.param, path, files, ET.fromstring(files["modelDescription.xml"])


def _variables(version, root):
    if version == 2:
        return [(sv.get("name"), sv, sv[0]) for sv in root.find("ModelVariables")]
    return [(v.get("name"), v, v) for v in root.find("ModelVariables")]


def test_validates(oscillator):
    _, path, _, _ = oscillator
    assert validate_fmu(str(path)) == []


def test_value_references_are_time_then_sorted_names(oscillator):
    version, _, _, root = oscillator
    rows = [(name, int(v.get("valueReference"))) for name, v, _ in _variables(version, root)]
    assert rows[0] == ("time", 0)
    names = [name for name, _ in rows[1:]]
    assert names == sorted(names)
    assert [vr for _, vr in rows] == list(range(len(rows)))
    # Expected interface: the Oscillator's parameters, states, derivatives,
    # input and outputs, plus the eight solver settings.
    assert set(names) == {
        "J", "d", "k[1]", "k[2]", "q0", "useAbs", "inertia.q", "inertia.w",
        "der(inertia.q)", "der(inertia.w)", "u", "q", "w",
        *(s.name for s in solver_settings())}


def test_model_c_table_matches_model_description(oscillator):
    version, _, files, root = oscillator
    model_c = files["sources/model.c"].decode()
    table = re.findall(r'\{"([^"]+)", (\d+)u, (MODEL_\w+), (MODEL_\w+), (\d+)\}', model_c)
    assert [(n, int(vr)) for n, vr, *_ in table] == \
        [(name, int(v.get("valueReference"))) for name, v, _ in _variables(version, root)]
    kinds = {n: k for n, _, k, _, _ in table}
    assert kinds["inertia.q"] == "MODEL_STATE" and kinds["der(inertia.q)"] == "MODEL_DERIVATIVE"
    assert kinds["u"] == "MODEL_INPUT" and kinds["q"] == "MODEL_OUTPUT"
    assert kinds["useAbs"] == "MODEL_PARAMETER" and kinds["solver.relTol"] == "MODEL_SOLVER"
    token = root.get("guid" if version == 2 else "instantiationToken")
    assert re.fullmatch(r"\{[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}\}", token)
    assert f'"{token}"' in model_c


def test_types_starts_and_descriptions(oscillator):
    version, _, _, root = oscillator
    by_name = {name: (v, typed) for name, v, typed in _variables(version, root)}
    boolean = by_name["useAbs"]
    assert boolean[1].tag == "Boolean" and boolean[1].get("start") == "true"
    # Start values from the Modelica bindings: J = 1, k = {4, 0}, q0 = 0.1.
    assert [by_name[n][1].get("start") for n in ("J", "k[1]", "k[2]", "q0")] == \
        ["1.0", "4.0", "0.0", "0.1"]
    assert by_name["J"][0].get("description") == "Inertia"
    assert by_name["u"][0].get("causality") == "input" and by_name["u"][1].get("start") == "0.0"
    assert by_name["q"][0].get("causality") == "output"
    method = by_name["solver.method"][1]
    assert method.tag == ("Integer" if version == 2 else "Int32") and method.get("start") == "1"
    # Default relTol is the experiment annotation's Tolerance (1e-9).
    assert by_name["solver.relTol"][1].get("start") == "1e-09"
    # q0 enters x0, so the state's start is calculated; der() points to its state.
    assert by_name["inertia.q"][0].get("initial") == "calculated"
    derivative = by_name["der(inertia.q)"][1].get("derivative")
    if version == 2:
        assert _variables(version, root)[int(derivative) - 1][0] == "inertia.q"
    else:
        assert by_name["inertia.q"][1].get("valueReference") == derivative


def test_units_have_definitions(oscillator):
    version, _, _, root = oscillator
    units = {u.get("name"): dict(u.find("BaseUnit").attrib)
             for u in root.find("UnitDefinitions")}
    used = {typed.get("unit") for _, _, typed in _variables(version, root) if typed.get("unit")}
    assert used <= set(units)
    # SI: N = kg m s-2, so N.m/rad = kg m2 s-2 rad-1; N.m.s/rad = kg m2 s-1 rad-1.
    assert units["N.m/rad"] == {"kg": "1", "m": "2", "s": "-2", "rad": "-1"}
    assert units["N.m.s/rad"] == {"kg": "1", "m": "2", "s": "-1", "rad": "-1"}
    assert units["rad/s2"] == {"s": "-2", "rad": "1"}  # der of the rad/s output


def test_default_experiment_and_provenance(oscillator):
    version, _, files, root = oscillator
    # From experiment(StartTime=0, StopTime=10, Tolerance=1e-9, Interval=0.01).
    assert root.find("DefaultExperiment").attrib == {
        "startTime": "0.0", "stopTime": "10.0", "tolerance": "1e-09", "stepSize": "0.01"}
    tag = "VendorAnnotations/Tool" if version == 2 else "Annotations/Annotation"
    recorded = root.find(tag).find("ModelicaSources").get("sha256")
    assert recorded == source_hash(MINILIB)
    page = files["documentation/index.html"].decode()
    assert recorded in page and "J*der(w) = u - k*q - d*w" in page
    assert "<h3>inertia: <code>MiniLib.Inertia</code></h3>" in page  # its components


def test_log_categories_are_the_runtimes(oscillator):
    from softarm import runtime
    _, _, _, root = oscillator
    categories = [(c.get("name"), c.get("description")) for c in root.find("LogCategories")]
    assert categories == list(runtime.LOG_CATEGORIES)


def test_model_structure_from_jacobian_sparsity(oscillator):
    version, _, _, root = oscillator
    variables = _variables(version, root)
    if version == 2:
        name_of = {str(i + 1): name for i, (name, _, _) in enumerate(variables)}
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        derivatives = structure.find("Derivatives")
        key = "index"
    else:
        name_of = {v.get("valueReference"): name for name, v, _ in variables}
        outputs = [e for e in root.find("ModelStructure") if e.tag == "Output"]
        derivatives = [e for e in root.find("ModelStructure")
                       if e.tag == "ContinuousStateDerivative"]
        key = "valueReference"

    def deps(elements):
        return {name_of[e.get(key)]: sorted(name_of[d] for d in e.get("dependencies").split())
                for e in elements}
    # Expected from the equations: q = inertia.q, w = inertia.w,
    # der(q) = w, J*der(w) = u - K(q)*q - d*w.
    assert deps(outputs) == {"q": ["inertia.q"], "w": ["inertia.w"]}
    assert deps(derivatives) == {"der(inertia.q)": ["inertia.w"],
                                 "der(inertia.w)": ["inertia.q", "inertia.w", "u"]}
    if version == 2:
        initial = structure.find("InitialUnknowns")
    else:
        initial = [e for e in root.find("ModelStructure") if e.tag == "InitialUnknown"]
    # In initialization the knowns are parameters, inputs and exact states:
    # inertia.q = q0 is calculated, inertia.w (start 0) is exact, so
    # q = q0, w = inertia.w, der(q) = inertia.w and
    # der(w) = (u - (k[1] + k[2]*s(q0))*q0 - d*inertia.w)/J.
    assert deps(initial) == {
        "inertia.q": ["q0"], "q": ["q0"], "w": ["inertia.w"],
        "der(inertia.q)": ["inertia.w"],
        "der(inertia.w)": ["J", "d", "inertia.w", "k[1]", "k[2]", "q0", "u", "useAbs"]}


def test_sources_and_build_description(oscillator):
    version, _, files, root = oscillator
    if version == 2:
        listed = [f.get("name") for f in root.find("CoSimulation/SourceFiles")]
    else:
        build = ET.fromstring(files["sources/buildDescription.xml"])
        listed = [f.get("name") for f in build.iter("SourceFile")]
    assert "model.c" in listed and "model_casadi.c" in listed
    assert all(f"sources/{name}" in files for name in listed)
    folder = "linux64" if version == 2 else "x86_64-linux"
    assert f"binaries/{folder}/MiniLib_Oscillator.so" in files
    for kind in ("ModelExchange", "CoSimulation"):
        element = root.find(kind)
        assert element.get("modelIdentifier") == "MiniLib_Oscillator"
        assert element.get("canGetAndSetFMU" + ("state" if version == 2 else "State")) == "true"


def test_solver_settings_match_model_h():
    header = (paths.RUNTIME_DIR / "model.h").read_text()
    enum = re.search(r"typedef enum \{(.*?)\} SolverSetting;", header, re.S).group(1)
    entries = re.findall(r"(SOLVER_\w+)\s*=\s*(\d+)", enum)
    assert [name for name, _ in entries] == [*ENUM_NAMES, "SOLVER_NUM_SETTINGS"]
    assert [int(v) for _, v in entries] == list(range(len(ENUM_NAMES) + 1))
    assert len(solver_settings()) == len(ENUM_NAMES)
    methods = dict(re.findall(r"#define SOLVER_METHOD_(\w+) (\d+)", header))
    assert methods == {"DOPRI5": "1", "RK4": "2"} and solver_settings()[0].default == 1


@pytest.mark.parametrize("unit, expected", [
    ("N.m", (1.0, {"kg": 1, "m": 2, "s": -2})),
    ("kg.m2", (1.0, {"kg": 1, "m": 2})),
    ("m/s2", (1.0, {"m": 1, "s": -2})),
    ("1/s", (1.0, {"s": -1})),
    ("rad/(s.s)", (1.0, {"s": -2, "rad": 1})),
    ("bar", (1e5, {"kg": 1, "m": -1, "s": -2})),
    ("1", (1.0, {})),
])
def test_unit_strings(unit, expected):
    assert base_units(unit) == expected  # SI definitions (BIPM), Modelica unit syntax


@pytest.mark.parametrize("unit", ["furlong", "m//s", "N.m/s/rad"])
def test_bad_unit_strings(unit):
    with pytest.raises(UnitError):
        base_units(unit)


LIMITED = """model Limited "min, max and displayUnit of the declarations"
  parameter Real a(unit = "1", min = 0, max = 2) = 1 "bounded";
  parameter Real b(unit = "m", min = -1) = 0 "bounded below";
  parameter Real c(unit = "m") = 5 "not bounded";
  parameter Real phi0(unit = "rad", displayUnit = "deg") = 0.1 "an angle";
  Real phi(unit = "rad", displayUnit = "deg", start = phi0, fixed = true);
equation
  der(phi) = -a*phi + b + c;
end Limited;
"""


@pytest.mark.parametrize("version", [2, 3])
def test_min_max_and_display_units_from_the_declarations(version, tmp_path):
    from support.exporter_models import write_library
    from softarm.exporter import load, to_ode
    library = write_library(tmp_path, "L", LIMITED)
    path = export_fmu(library, "L.Limited", tmp_path / "l.fmu", version, platforms=("linux64",))
    assert validate_fmu(str(path)) == []
    root = ET.fromstring(read_fmu(path)["modelDescription.xml"])
    typed = {name: t for name, _, t in _variables(version, root)}
    assert (typed["a"].get("min"), typed["a"].get("max")) == ("0.0", "2.0")
    assert (typed["b"].get("min"), typed["b"].get("max")) == ("-1.0", None)
    assert (typed["c"].get("min"), typed["c"].get("max")) == (None, None)
    assert typed["phi0"].get("displayUnit") == "deg" and typed["phi"].get("displayUnit") == "deg"
    rad = next(u for u in root.iter("Unit") if u.get("name") == "rad")
    display = rad.find("DisplayUnit")
    assert display.get("name") == "deg"
    assert float(display.get("factor")) == pytest.approx(180 / 3.141592653589793, rel=1e-15)
    ode = to_ode(load(library, "L.Limited"))
    assert ode.check_messages == ["a must be in [0, 2] (its declared min and max)",
                                  "b must be >= -1 (its declared min)"]


def test_default_outside_its_min_max_is_refused(tmp_path):
    from support.exporter_models import write_library
    from softarm.exporter import ExportError, load, to_ode
    library = write_library(tmp_path, "L", LIMITED.replace("max = 2) = 1", "max = 2) = 3"))
    with pytest.raises(ExportError, match=r"a: the default 3.0 violates a must be in \[0, 2\]"):
        to_ode(load(library, "L.Limited"))


def test_display_unit_of_another_dimension_is_refused():
    from softarm.exporter.model_description import display_factor
    assert display_factor("rad", "deg") == pytest.approx(57.29577951308232, rel=1e-15)
    assert display_factor("m", "mm") == pytest.approx(1000.0)
    with pytest.raises(ValueError, match="not a unit of the same kind"):
        display_factor("rad", "m")
