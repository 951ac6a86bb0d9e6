"""The controller contract shared by co-simulation and the rig.

A controller is a plain object: parameters in the constructor, ``reset()``,
``step(t, measurement, reference) -> u`` called every ``dt`` seconds. It does
no I/O, never sleeps and never touches an FMU or a serial port, so the very
same object runs in ``softarm.simulation`` and on the rig.
"""

from typing import NamedTuple, Protocol, runtime_checkable

__all__ = ["Controller", "Measurement", "ReferenceSample"]


class Measurement(NamedTuple):
    """What the plant lets the controller see."""

    q: float
    """Tip bending angle [rad]."""
    qd: float
    """Tip angular velocity [rad/s] (estimated from q on the rig)."""


class ReferenceSample(NamedTuple):
    """Reference trajectory and its first two time derivatives at one instant."""

    q: float
    """Reference angle [rad]."""
    dq: float
    """Reference angular velocity [rad/s]."""
    ddq: float
    """Reference angular acceleration [rad/s^2]."""


@runtime_checkable
class Controller(Protocol):
    """Discrete-time controller: one call of ``step`` per sample time ``dt``."""

    dt: float
    """Sample time [s]."""

    def reset(self) -> None:
        """Return every internal state to its initial value."""

    def step(self, t: float, measurement: Measurement, reference: ReferenceSample) -> float:
        """Advance the controller's own states by ``dt`` and return the moment ``u`` [N m]."""
