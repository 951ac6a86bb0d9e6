"""Plants behind one protocol (:mod:`softarm.plants.base`): the FMU, or the rig."""

from softarm.plants.base import Plant, PlantError, PlantSample

__all__ = ["FmuPlant", "Plant", "PlantError", "PlantSample"]


def __getattr__(name):
    # FmuPlant imports FMPy; load it only when asked for, so the rig side
    # can import the protocol without it.
    if name in ("FmuPlant", "FmuError", "PlantConfigError"):
        from softarm.plants import fmu
        return getattr(fmu, name)
    raise AttributeError(f"module 'softarm.plants' has no attribute {name!r}")
