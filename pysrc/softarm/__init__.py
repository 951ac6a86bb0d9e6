"""SoftArm: modelling, co-simulation and control of soft continuum manipulators
with hysteretic elasticity.

The package follows the path of the data:

- ``softarm.exporter`` turns the Modelica library (``modelica/SoftArm``) into FMUs,
  with the generic C runtime in ``softarm/runtime``;
- ``softarm.plants`` wraps a plant behind one protocol (an FMU, or the rig);
- ``softarm.control`` holds the observer and controllers (plain objects);
- ``softarm.simulation`` runs the one loop and writes results and plots;
- ``softarm.rig`` is the hardware side (serial protocols, safety, emulator).
"""

__version__ = "0.1.0"
