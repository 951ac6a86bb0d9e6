"""SSP 1.0 parameter set (``.ssv``) of identified parameters for the committed plant FMU.

:func:`write_ssv` writes the parameters as an SSP 1.0
``SystemStructureParameterValues`` file, which FMPy (``fmpy.ssp.ssd.read_ssv``)
and libcosim read. :func:`write_ssd` writes a minimal ``SystemStructure.ssd``
next to it: one component, the plant FMU, with the parameter set bound to it,
for tools that load a system rather than a bare parameter set.
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping
from xml.sax.saxutils import quoteattr

from softarm.simulation.files import atomic_write

__all__ = ["write_ssd", "write_ssv"]

_SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
_SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
_SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"


def write_ssv(path, parameters: Mapping[str, object], name: str = "identified") -> Path:
    """Write ``parameters`` (FMU names) as an SSP 1.0 parameter set; Booleans as ``Boolean``."""
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<ssv:ParameterSet xmlns:ssv="{_SSV}" xmlns:ssc="{_SSC}" version="1.0" name={quoteattr(name)}>',
             "  <ssv:Parameters>"]
    for key, value in parameters.items():
        if isinstance(value, bool):
            element = f'<ssv:Boolean value="{"true" if value else "false"}"/>'
        else:
            element = f'<ssv:Real value="{float(value)!r}"/>'
        lines.append(f"    <ssv:Parameter name={quoteattr(key)}>{element}</ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return atomic_write(path, lambda f: f.write("\n".join(lines)))


def write_ssd(folder, fmu_path, ssv_name: str = "identified.ssv", component: str = "plant") -> Path:
    """Write ``folder/SystemStructure.ssd``: the FMU (copied into ``folder``) with the parameter set bound."""
    import shutil

    folder = Path(folder)
    target = folder / Path(fmu_path).name
    if Path(fmu_path).resolve() != target.resolve():
        shutil.copyfile(fmu_path, target)
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{_SSD}" xmlns:ssc="{_SSC}" version="1.0" name="identified_plant">
  <ssd:System name="system">
    <ssd:Elements>
      <ssd:Component name={quoteattr(component)} source={quoteattr(target.name)} type="application/x-fmu-sharedlibrary">
        <ssd:ParameterBindings>
          <ssd:ParameterBinding source={quoteattr(ssv_name)}/>
        </ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""
    return atomic_write(folder / "SystemStructure.ssd", lambda f: f.write(text))
