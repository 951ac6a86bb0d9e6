"""Modelica -> FMU exporter (FMI 2.0 and 3.0, Model Exchange and Co-Simulation).

pymoca flattens the Modelica class (:mod:`.frontend`, with
:mod:`.pymoca_workarounds`); :mod:`.ode` sorts and solves the equations into
an explicit ODE; :mod:`.codegen_c` writes the model's C code with CasADi;
:mod:`.fmu` compiles it with the generic runtime (:mod:`softarm.runtime`),
writes ``modelDescription.xml`` and the documentation and zips everything
deterministically. ``scripts/build_fmus.py`` (:mod:`.cli`) rebuilds ``fmus/``.
"""

from .errors import ExportError
from .assemble import export_fmu, fmu_files, model_identifier
from .frontend import load
from .ode import to_ode

__all__ = ["ExportError", "export_fmu", "fmu_files", "load", "model_identifier", "to_ode"]
