"""documentation/index.html of an FMU: the model, its equations, its variables.

The equations are the Modelica class's ``Documentation(info=...)`` HTML,
included as written; the variables table is the FMU's own. The page records
the SHA-256 of the Modelica sources and the tools that built the FMU.
"""

from __future__ import annotations

import html
import re

from .ode import ExplicitOde
from .variables import FmuVariable

__all__ = ["IMPORTERS", "index_html", "SOLVER_BOUNDS"]


def _row(cells) -> str:
    return "<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in cells) + "</tr>"


def _value(v: FmuVariable) -> str:
    if v.start is None:
        return ""
    if v.type == "Boolean":
        return "true" if v.start else "false"
    if v.type == "Integer":
        return str(int(v.start))
    return repr(v.start)


def _body(info: str) -> str:
    """The Modelica Documentation(info) HTML without its own <html> wrapper."""
    match = re.fullmatch(r"\s*<html>(.*)</html>\s*", info, re.S | re.I)
    return (match.group(1) if match else info).strip()


def _limit(value) -> str:
    return "" if value is None else repr(float(value))


IMPORTERS = """<h2>Importers tested</h2>
<p>Co-Simulation on the reference inputs (<code>SoftArm_Plant_in.csv</code>
beside the FMU in the SoftArm repository), compared with the reference
results (<code>SoftArm_Plant_ref.csv</code>) to 1e-9 in every output:</p>
<ul>
<li>FMPy 0.3.32, FMI 2 and FMI 3 (<code>fmpy.simulate_fmu</code>);</li>
<li>libcosim through libcosimpy 0.0.6, FMI 2;</li>
<li>fmu-manipulation-toolbox 2.0's FMU container wrapping the FMI 2 FMU, run with FMPy.</li>
</ul>
<p>The Linux binary needs glibc 2.17 or later (the manylinux2014 baseline);
the Windows DLL imports only KERNEL32 and msvcrt.</p>
<h2>Known importer pitfalls</h2>
<ul>
<li>FMPy 0.3.32 and the Reference-FMUs' fmusim do not restart their Model
Exchange integrator when an input changes, so Model Exchange runs with
changing inputs are wrong there: use Co-Simulation, whose embedded
integrator holds each input over the step exactly.</li>
<li>Their explicit Euler solver takes the output interval as its step; at
0.01 s it diverges on this model. Use CVode or Co-Simulation.</li>
<li>The tolerance an importer passes at setup is not used: set
<code>solver.relTol</code> and <code>solver.absTol</code>.</li>
</ul>
"""
"""Which importers the FMUs were tested with, and what to avoid in them
(docs/runtime.md has the figures and the details)."""

SOLVER_BOUNDS = """<h2>Solver settings</h2>
<p>The <code>solver.*</code> parameters are checked at initialization
against their min and max: relative tolerance in [1e-14, 0.1] (Hairer's
Dormand&ndash;Prince refuses 10 &times; the unit roundoff and below),
absolute tolerance in [1e-16, 1], at most 1e6 internal steps per
communication step (so one step always ends), RK4 step at least 1e-9 s. A
communication step that rounds to zero at the current time (for example
1e-17 at t = 10) is a warning and does nothing. Unknown log categories are
ignored with a warning. A deserialized FMU state is checked like the
parameters at initialization.</p>
"""


def _components(flat) -> list[str]:
    parts = []
    for name, class_name, description, info in flat.components:
        parts.append(f"<h3>{html.escape(name)}: <code>{html.escape(class_name)}</code></h3>\n"
                     f"<p>{html.escape(description)}</p>\n")
        if info:
            parts.append(_body(info) + "\n")
    return (["<h2>Components</h2>\n"] + parts) if parts else []


def index_html(ode: ExplicitOde, variables: list[FmuVariable], fmi_version: int,
               tools: list[str]) -> bytes:
    """The documentation page (UTF-8).

    Parameters
    ----------
    ode : ExplicitOde
    variables : list of FmuVariable
    fmi_version : int
    tools : list of str
        Versions of the tools used (front end, code generator, compilers).
    """
    flat = ode.flat
    title = html.escape(flat.name)
    parts = [
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n",
        f"<title>{title}</title>\n</head>\n<body>\n",
        f"<h1>{title}</h1>\n<p>{html.escape(flat.description)}</p>\n",
        f"<p>FMI {fmi_version}.0 FMU for Model Exchange and Co-Simulation, generated "
        "from the Modelica source by softarm.exporter. Co-Simulation integrates with an "
        "embedded Dormand&ndash;Prince 5(4) method (default) or fixed-step RK4; see the "
        "<code>solver.*</code> parameters.</p>\n",
        "<h2>Model</h2>\n",
        _body(flat.documentation) or "<p>(The Modelica class has no documentation.)</p>",
        "\n",
        *_components(flat),
        "<h2>Variables</h2>\n<table border=\"1\">\n",
        _row(["name", "value reference", "causality", "variability", "type", "start",
              "min", "max", "unit", "display unit", "description"]).replace("td>", "th>")
        + "\n",
    ]
    for v in variables:
        parts.append(_row([v.name, v.vr, v.causality, v.variability, v.type, _value(v),
                           _limit(v.min), _limit(v.max), v.unit, v.display_unit,
                           v.description]) + "\n")
    parts.append("</table>\n")
    if ode.check_messages:
        parts.append("<h2>Parameter checks (initialization fails if violated)</h2>\n<ul>\n")
        parts += [f"<li>{html.escape(m)}</li>\n" for m in ode.check_messages]
        parts.append("</ul>\n")
    parts.append(SOLVER_BOUNDS)
    parts.append(IMPORTERS)
    parts.append("<h2>Provenance</h2>\n<ul>\n")
    parts.append(f"<li>Modelica class: <code>{title}</code></li>\n")
    parts.append(f"<li>Modelica sources (SHA-256 over the library files): "
                 f"<code>{flat.source_hash}</code></li>\n")
    parts += [f"<li>{html.escape(t)}</li>\n" for t in tools]
    parts.append("</ul>\n</body>\n</html>\n")
    return "".join(parts).encode("utf-8")
