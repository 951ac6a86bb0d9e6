"""The exporter refuses what it cannot export, with the model, equation and reason.

One test per unsupported case; each message must name the model and say
why, so that a user can fix the Modelica source.
"""

import pytest

from support.exporter_models import pymoca_cache, write_library  # noqa: F401  (autouse fixture)
from softarm.exporter import ExportError, export_fmu, load, to_ode


def _export_error(tmp_path, body, model="M", **options):
    library = write_library(tmp_path, "P", body)
    with pytest.raises(ExportError) as info:
        to_ode(load(library, f"P.{model}", **options))
    assert info.value.model_name == f"P.{model}"
    assert str(info.value).startswith(f"P.{model}: ")
    return info.value


def test_when_equation(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 0, fixed = true);
        equation der(x) = 1; when x > 1 then reinit(x, 0); end when; end M;""")
    assert "when equations" in error.reason


def test_event_generating_relation(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true);
        equation der(x) = if x > 0 then -1 else 1; end M;""")
    assert "generates events" in error.reason and "der(x)" in error.equation


def test_event_relation_accepted_in_noevent_or_when_declared_continuous(tmp_path):
    library = write_library(tmp_path, "P", """model M Real x(start = 1, fixed = true);
        equation der(x) = if x > 0 then -x else x; end M;
        model N Real x(start = 1, fixed = true);
        equation der(x) = noEvent(if x > 0 then -x else x); end N;""")
    assert not load(library, "P.N").warnings
    flat = load(library, "P.M", state_events="continuous")
    assert len(flat.warnings) == 1 and "without event detection" in flat.warnings[0]


def test_sign_generates_events(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true);
        equation der(x) = -sign(x); end M;""")
    assert "'sign'" in error.reason


def test_pre_operator(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true);
        equation der(x) = -pre(x); end M;""")
    assert "pre()" in error.reason


def test_discrete_variable(tmp_path):
    error = _export_error(tmp_path, """model M discrete Real d; Real x(start = 1, fixed = true);
        equation d = 1; der(x) = -d*x; end M;""")
    assert "discrete variables" in error.reason


def test_time_varying_integer(tmp_path):
    error = _export_error(tmp_path, """model M Integer i; Real x(start = 1, fixed = true);
        equation i = 2; der(x) = -i*x; end M;""")
    assert "time-varying Integer" in error.reason


def test_several_problems_reported_together(tmp_path):
    error = _export_error(tmp_path, """model M discrete Real d; Integer i;
        Real x(start = 1, fixed = true);
        equation d = 1; i = 2; der(x) = -pre(x); end M;""")
    assert error.reason.startswith("3 unsupported features")


def test_nonlinear_algebraic_loop(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true); Real v;
        equation v + sin(v) = x; der(x) = -v; end M;""")
    assert "nonlinear algebraic loop" in error.reason and "v" in error.reason
    assert "sin" in error.equation


def test_identically_zero_residual(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true); Real y;
        equation der(x) = -x; y = y; end M;""")
    assert "identically zero residual" in error.reason


def test_redundant_equation(tmp_path):
    error = _export_error(tmp_path, """model M parameter Real a = 1;
        Real x(start = 1, fixed = true); Real y;
        equation der(x) = -x; a = 2; end M;""")
    assert "determines no unknown" in error.reason


def test_unbalanced_model(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true); Real y;
        equation der(x) = -x; end M;""")
    assert "unbalanced" in error.reason and "1 equations for 2 unknowns" in error.reason


def test_structurally_singular_system(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true); Real y; Real w;
        equation der(x) = -x + y + w; y = 2*x; y = 3*x + 1; end M;""")
    assert "structurally singular" in error.reason


def test_numerically_singular_linear_block(tmp_path):
    error = _export_error(tmp_path, """model M parameter Real a = 2;
        Real x(start = 1, fixed = true); Real y; Real w;
        equation der(x) = -x + y; y + w = x; a*y + 2*w = 3*x; end M;""")
    # det [[1, 1], [a, 2]] = 2 - a = 0 at the default a = 2.
    assert "singular linear system" in error.reason


def test_assert_on_time_varying_variable(tmp_path):
    error = _export_error(tmp_path, """model M Real x(start = 1, fixed = true);
        equation assert(x > 0, "x must stay positive"); der(x) = -x; end M;""",
                          state_events="continuous")
    assert "parameters only" in error.reason


def test_no_states(tmp_path):
    error = _export_error(tmp_path, """model M input Real u; output Real y;
        equation y = 2*u; end M;""")
    assert "no continuous states" in error.reason


def test_unknown_class(tmp_path):
    library = write_library(tmp_path, "P", "model M Real x(start = 0, fixed = true); "
                            "equation der(x) = 1; end M;")
    with pytest.raises(ExportError, match="class not found"):
        load(library, "P.Missing")


def test_failed_export_writes_nothing(tmp_path):
    library = write_library(tmp_path, "P", """model M Real x(start = 1, fixed = true);
        equation der(x) = -pre(x); end M;""")
    target = tmp_path / "out" / "M.fmu"
    with pytest.raises(ExportError):
        export_fmu(library, "P.M", target, platforms=("linux64",))
    assert not target.exists()


def test_folder_without_modelica_files(tmp_path):
    with pytest.raises(ExportError, match="no .mo files"):
        load(tmp_path, "P.M")


def test_pymoca_failures_become_export_errors(tmp_path):
    # pymoca 0.12.0's backend cannot name CasADi functions after dotted
    # Modelica function names; the exporter reports pymoca's reason.
    library = write_library(tmp_path, "P", """function sq input Real v; output Real w;
        algorithm w := v*v; end sq;
        model M Real x(start = 1, fixed = true); equation der(x) = -sq(x); end M;""")
    with pytest.raises(ExportError, match="pymoca could not translate the model"):
        load(library, "P.M")


def test_modifier_binding_an_array_element_is_refused(tmp_path):
    """pymoca 0.12.0 flattens b(c = k[2]) to c = k[1] (the subscript is lost):
    refused instead of exported with the wrong value."""
    error = _export_error(tmp_path, """block B parameter Real c = 0; Real x(start = 0, fixed = true);
        equation der(x) = c; end B;
        model M parameter Real k[3] = {1, 2, 3}; B b(final c = k[2]); end M;""")
    assert "bind an array element" in error.reason and "M.b(c = k[...])" in error.reason


def test_own_binding_of_an_array_element_keeps_its_subscript(tmp_path):
    library = write_library(tmp_path, "P", """model M parameter Real k[3] = {1, 2, 3};
        parameter Real c = k[2] + 10*k[3]; Real x(start = 0, fixed = true);
        equation der(x) = c; end M;""")
    ode = to_ode(load(library, "P.M"))
    import casadi as ca
    p = {v.name: float(v.value) for v in ode.parameters}
    value = float(ca.evalf(ca.substitute(ode.xdot[0], ode.p, ca.DM([p[v.name] for v in ode.parameters]))))
    assert value == 32.0  # k[2] + 10*k[3] with k = (1, 2, 3)
