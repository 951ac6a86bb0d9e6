"""SoftArm: modelling, co-simulation and control of soft continuum manipulators
with hysteretic elasticity.

The common names are here, so one import line is enough::

    from softarm import (FmuPlant, ObserverBasedController, SineReference,
                         nominal_parameters, plant_fmu, run_loop)

    controller = ObserverBasedController(nominal_parameters(), dt=1e-3)
    with FmuPlant(plant_fmu(2), step_size=1e-3) as plant:
        result = run_loop(plant, controller, SineReference(), duration=20.0)

The package follows the path of the data:

- :mod:`softarm.exporter` turns the Modelica library into FMUs, with the one
  generic C runtime in ``softarm/runtime``;
- :mod:`softarm.plants` puts a plant behind one protocol (the FMU; the rig
  plant is in :mod:`softarm.rig`);
- :mod:`softarm.control` holds the observer and the controllers (plain objects);
- :mod:`softarm.simulation` is the engine: the one loop, recorders, metrics,
  result files and plots;
- :mod:`softarm.rig` is the host side of the hardware, :mod:`softarm.emulator`
  the emulated device side;
- :mod:`softarm.experiments` holds the applications (co-simulation, the
  paper's runs, hardware in the loop) and the one runner they share.

Names are imported on first use, so ``import softarm`` stays cheap.
"""

import importlib

__version__ = "0.1.0"

_NAMES = {
    "PlantParameters": "softarm.model",
    "nominal_parameters": "softarm.model",
    "plant_fmu": "softarm.paths",
    "Plant": "softarm.plants.base",
    "PlantError": "softarm.plants.base",
    "FmuPlant": "softarm.plants.fmu",
    "IIObserver": "softarm.control",
    "ObserverBasedController": "softarm.control",
    "AdaptiveController": "softarm.control",
    "make_controller": "softarm.control",
    "check_gains": "softarm.control",
    "design_gains": "softarm.control",
    "SineReference": "softarm.references",
    "StepReference": "softarm.references",
    "CsvReference": "softarm.references",
    "make_reference": "softarm.references",
    "run_loop": "softarm.simulation",
    "RunResult": "softarm.simulation",
    "write_results": "softarm.simulation.results",
    "Scenario": "softarm.experiments.scenario",
    "run_scenario": "softarm.experiments.runner",
    "Problem": "softarm.errors",
    "ProblemsError": "softarm.errors",
}

__all__ = sorted(_NAMES) + ["__version__"]


def __getattr__(name):
    module = _NAMES.get(name)
    if module is None:
        raise AttributeError(f"module 'softarm' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return __all__
