"""The plant contract: what the one loop in ``softarm.simulation`` drives.

Two implementations exist: the FMU plant (``softarm.plants.fmu``, FMPy
co-simulation of the committed FMUs) and the rig (``softarm.rig``, pressure
regulators and the NDI Aurora behind serial ports). For the FMU, ``advance``
integrates one communication step; for the rig, it waits for the next tick of
the real-time clock and reads the sensors. Everything else in the loop is the
same, so co-simulation and hardware-in-the-loop share every line of it.
"""

from typing import NamedTuple, Protocol, Tuple, runtime_checkable

__all__ = ["Plant", "PlantError", "PlantSample"]


class PlantSample(NamedTuple):
    """One sample of the plant at time ``t``."""

    t: float
    """Time since the start of the run [s]."""
    q: float
    """Measured tip angle [rad]."""
    qd: float
    """Measured (FMU) or estimated (rig) angular velocity [rad/s]."""
    z: float
    """True Bouc-Wen state [rad]; NaN where it cannot be measured (the rig)."""


class PlantError(RuntimeError):
    """The plant failed (FMU error, NaN output, rig fault); ``t`` is when."""

    def __init__(self, message: str, t: float):
        super().__init__(f"t = {t:.6g} s: {message}")
        self.t = t


@runtime_checkable
class Plant(Protocol):
    """A plant advanced in fixed communication steps of ``step_size`` seconds."""

    step_size: float
    """Communication step [s]."""

    extra_columns: Tuple[str, ...]
    """Names of plant-specific values recorded with every sample (may be empty)."""

    def start(self, start_time: float = 0.0) -> PlantSample:
        """Initialise (FMU) or connect, calibrate and arm (rig); return the first sample."""

    def apply(self, u: float) -> None:
        """Set the bending moment [N m] held constant over the next step."""

    def advance(self) -> PlantSample:
        """Move on by ``step_size`` and return the sample at the new time.

        Raises :class:`PlantError` when the plant fails; the plant is then
        already in its safe state.
        """

    def extra_values(self) -> Tuple[float, ...]:
        """Values for ``extra_columns`` at the latest sample."""

    def stop(self) -> None:
        """Make safe (rig: vent) and release resources. Safe to call twice."""
