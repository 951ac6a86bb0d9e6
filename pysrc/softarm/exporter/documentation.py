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
              "unit", "description"]).replace("td>", "th>") + "\n",
    ]
    for v in variables:
        parts.append(_row([v.name, v.vr, v.causality, v.variability, v.type, _value(v),
                           v.unit, v.description]) + "\n")
    parts.append("</table>\n")
    if ode.check_messages:
        parts.append("<h2>Parameter checks (initialization fails if violated)</h2>\n<ul>\n")
        parts += [f"<li>{html.escape(m)}</li>\n" for m in ode.check_messages]
        parts.append("</ul>\n")
    parts.append("<h2>Provenance</h2>\n<ul>\n")
    parts.append(f"<li>Modelica class: <code>{title}</code></li>\n")
    parts.append(f"<li>Modelica sources (SHA-256 over the library files): "
                 f"<code>{flat.source_hash}</code></li>\n")
    parts += [f"<li>{html.escape(t)}</li>\n" for t in tools]
    parts.append("</ul>\n</body>\n</html>\n")
    return "".join(parts).encode("utf-8")
