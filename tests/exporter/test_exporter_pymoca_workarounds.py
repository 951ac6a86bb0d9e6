"""One regression test per workaround in softarm.exporter.pymoca_workarounds.

Each test first shows the pinned pymoca 0.12.0 behaviour (so it fails, and
tells us the workaround may go, when pymoca changes), then that the
workaround gives the right result.
"""

import casadi as ca
import pytest
from pymoca import ast, parser
from pymoca.backends.casadi import api
from pymoca.tree import flatten

from support.exporter_models import pymoca_cache  # noqa: F401  (autouse fixture)
from softarm.exporter import load, pymoca_workarounds as W


def _flat_class(tree, name):
    return flatten(tree, ast.ComponentRef.from_string(name)).classes[name]


def _library(tmp_path, body, name="P"):
    folder = tmp_path / name
    folder.mkdir()
    (folder / "package.mo").write_text(f"package {name}\n{body}\nend {name};\n")
    return folder


CONNECTORS = """
  connector RealInput = input Real;
  connector RealOutput = output Real;
  block Decay
    RealInput v;
    RealOutput z(start = 1, fixed = true);
  equation
    der(z) = v - z;
  end Decay;
  model Top
    RealInput u;
    RealOutput y;
    Decay d;
  equation
    connect(u, d.v);
    connect(d.z, y);
  end Top;
"""


def test_parse_cache_is_bypassed(tmp_path, monkeypatch):
    # Pinned: parse() writes an SQLite cache under $XDG_CACHE_HOME/pymoca.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cached"))
    parser.parse("model M Real x; equation x = 1; end M;")
    assert any((tmp_path / "cached").rglob("*")), "pymoca no longer writes a parse cache"
    # Workaround: parse_text never touches the cache.
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "bypassed"))
    W.parse_text("model M Real x; equation x = 1; end M;")
    assert not (tmp_path / "bypassed").exists()


def test_short_connectors_break_flattening_and_are_demoted(tmp_path):
    text = f"package P\n{CONNECTORS}\nend P;\n"
    with pytest.raises(KeyError, match="d.z"):  # pinned: the connector stub breaks it
        api.generate_model(parser.parse(text, bypass_cache=True), "P.Top")
    tree = W.parse_text(text)
    demoted = W.demote_short_connectors(tree, W.short_connector_prefixes([text]))
    assert sorted(demoted.values()) == ["input", "output"]
    model = api.generate_model(tree, "P.Top")
    names = sorted(v.symbol.name() for v in model.alg_states + model.inputs)
    assert {"d.v", "u", "y"} <= set(names)


def test_short_connector_prefix_recovered_from_text():
    # Pinned: the parsed short class keeps no trace of `input`.
    tree = W.parse_text("package P connector RI = input Real; end P;")
    ri = tree.classes["P"].classes["RI"]
    assert "input" not in str(ri.__dict__.get("prefixes", "")) and ri.type == "connector"
    prefixes = W.short_connector_prefixes(["package P connector RI = input Real; "
                                           "/* connector X = output Real; */ end P;"])
    assert prefixes == {"RI": "input"}  # the commented-out one is ignored


def test_derived_type_loses_top_level_causality():
    text = ("package P type Torque = Real(unit=\"N.m\"); model M input Torque u; "
            "output Real y; equation y = 2*u; end M; end P;")
    flat = _flat_class(W.parse_text(text), "P.M")
    assert "input" not in flat.symbols["u"].prefixes  # pinned: stripped for derived types
    assert "output" in flat.symbols["y"].prefixes
    tree = W.parse_text(text)
    causality = W.top_level_causality(W.find_class(tree, "P.M"), {})
    assert causality == {"u": "input", "y": "output"}


ASSERTED = """
  model M
    parameter Real alpha = 0.5;
    Real x(start = 1, fixed = true);
  equation
    assert(alpha > 0 and alpha < 1, "alpha must be in (0, 1)");
    der(x) = -alpha*x;
  end M;
"""


def test_assert_crashes_backend_and_becomes_a_check(tmp_path):
    text = f"package P\n{ASSERTED}\nend P;\n"
    with pytest.raises(Exception, match="before it was reached by the tree walker"):
        api.generate_model(parser.parse(text, bypass_cache=True), "P.M")
    flat = load(_library(tmp_path, ASSERTED), "P.M")
    (condition, message), = flat.checks
    assert message == "alpha must be in (0, 1)"
    alpha = next(v.symbol for v in flat.variables if v.name == "alpha")
    check = ca.Function("check", [alpha], [condition])
    # Expected: the assert's own condition, 0 < alpha < 1.
    assert [float(check(a)) for a in (-0.1, 0.0, 0.3, 1.0, 1.5)] == [0, 0, 1, 0, 0]


NO_EVENT = """
  model M
    input Real u;
    Real x(start = 1, fixed = true);
  equation
    der(x) = noEvent(if x > 0 then -x else 0) + smooth(1, u);
  end M;
"""


def test_noevent_and_smooth_unknown_to_backend_and_stripped(tmp_path):
    text = f"package P\n{NO_EVENT}\nend P;\n"
    with pytest.raises(Exception, match="Unknown function noEvent"):
        api.generate_model(parser.parse(text, bypass_cache=True), "P.M")
    from softarm.exporter import to_ode
    ode = to_ode(load(_library(tmp_path, NO_EVENT), "P.M"))
    f = ca.Function("f", [ode.x, ode.u], [ode.xdot])
    # Expected from the equation: der(x) = -x + u for x > 0, u otherwise.
    assert float(f(2.0, 0.5)) == pytest.approx(-1.5, abs=1e-15)
    assert float(f(-2.0, 0.5)) == pytest.approx(0.5, abs=1e-15)


SAME_NAME = """
  model B
    parameter Real k = 1;
    input Real v;
    Real x(start = 0, fixed = true);
  equation
    der(x) = k*v - x;
  end B;
  model T
    parameter Real k = 3;
    input Real v;
    B b(k = k, v = v);
  end T;
"""


def test_same_name_modifier_resolves_in_wrong_scope(tmp_path):
    text = f"package P\n{SAME_NAME}\nend P;\n"
    flat = _flat_class(W.parse_text(text), "P.T")
    assert str(flat.symbols["b.k"].value) == "b.k"  # pinned: bound to itself
    tree = W.parse_text(text)
    rewritten = W.alias_modifier_references(tree)
    assert len(rewritten) == 2
    flat = _flat_class(tree, "P.T")
    assert str(flat.symbols["b.k"].value) == W.ALIAS_PREFIX + "k"
    from softarm.exporter import to_ode
    ode = to_ode(load(_library(tmp_path, SAME_NAME), "P.T"))
    f = ca.Function("f", [ode.x, ode.u, ode.p], [ode.xdot])
    # Expected: b.k takes T's k (3), so der(x) = 3*v - x.
    assert [v.name for v in ode.parameters] == ["k"]
    assert float(f(1.0, 2.0, 3.0)) == pytest.approx(5.0, abs=1e-15)


DERIVED_ARRAY = """
  type Stiffness = Real(unit = "N.m/rad");
  model M
    parameter Stiffness k[3] = {1, 2, 3};
    Real x(start = 0, fixed = true);
  equation
    der(x) = k[1] + k[3];
  end M;
"""


def test_derived_type_arrays_lose_dimensions_and_are_inlined(tmp_path):
    text = f"package P\n{DERIVED_ARRAY}\nend P;\n"
    with pytest.raises(ValueError, match="not an array"):
        api.generate_model(parser.parse(text, bypass_cache=True), "P.M")
    flat = load(_library(tmp_path, DERIVED_ARRAY), "P.M")
    k = {v.name: (v.value, v.unit) for v in flat.variables if v.name.startswith("k[")}
    assert k == {"k[1]": (1.0, "N.m/rad"), "k[2]": (2.0, "N.m/rad"), "k[3]": (3.0, "N.m/rad")}


def test_parameter_order_is_not_declaration_order():
    text = ("package P model B parameter Real e = 1; Real y(start = 0, fixed = true); "
            "equation der(y) = e; end B; model M parameter Real b1 = 1; "
            "parameter Real a2 = 2; B bb; Real x(start = 0, fixed = true); "
            "equation der(x) = a2 + b1; end M; end P;")
    names = [p.symbol.name() for p in api.generate_model(W.parse_text(text), "P.M").parameters]
    # Pinned: the component's parameter comes first although declared last
    # (declaration order: b1, a2, bb.e). The exporter therefore numbers
    # variables by name (see test_exporter_model_description).
    assert names == ["bb.e", "b1", "a2"]


def test_casadi_pin_keeps_what_the_backend_uses():
    # pymoca's CasADi backend maps Modelica '/' to MX.__div__, which CasADi
    # 3.8 removed: the exporter needs the pinned CasADi 3.7.x.
    assert ca.__version__.startswith("3.7.")
    assert hasattr(ca.MX, "__div__")
    text = ("package P model M Real x(start = 1, fixed = true); "
            "equation der(x) = -x/2; end M; end P;")
    model = api.generate_model(W.parse_text(text), "P.M")
    assert "/2" in str(model.equations[0]) or "0.5" in str(model.equations[0])
