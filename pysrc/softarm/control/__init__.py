"""Observer and controllers (plain objects, no I/O): the same objects run in
co-simulation and on the rig.

- :class:`IIObserver` — Immersion-and-Invariance observer of the Bouc-Wen state;
- :class:`ObserverBasedController` — eq. (11) with the observer composed;
- :class:`AdaptiveController` — the adaptive baseline, eqs. (33)-(36);
- :class:`OpenLoopController` — open-loop excitation through the model (identification);
- :func:`design_gains` / :func:`check_gains` — Proposition 2;
- :func:`make_controller` — build one by name (``observer``, ``adaptive``, ``open-loop``).
"""

from softarm.control.adaptive import EXPERIMENT_GAMMA, GAMMA_PRESETS, SIMULATION_GAMMA, AdaptiveController
from softarm.control.base import Controller, Measurement, ReferenceSample
from softarm.control.gains import GainCheck, check_gains, design_gains
from softarm.control.observer import IIObserver
from softarm.control.observer_based import PAPER_GAINS, ObserverBasedController
from softarm.control.open_loop import OpenLoopController

#: Controller classes by name, for :func:`make_controller`.
CONTROLLERS = {cls.name: cls for cls in (ObserverBasedController, AdaptiveController, OpenLoopController)}


def make_controller(name: str, params=None, dt: float = 1e-3, **gains):
    """Build a controller by name (``observer``, ``adaptive`` or ``open-loop``) with optional gains.

    Raises ValueError for an unknown name or gain, listing the valid ones.
    """
    import inspect

    if name not in CONTROLLERS:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(sorted(CONTROLLERS))}")
    cls = CONTROLLERS[name]
    accepted = [p for p in inspect.signature(cls.__init__).parameters
                if p not in ("self", "params", "dt")]
    unknown = sorted(set(gains) - set(accepted))
    if unknown:
        raise ValueError(f"controller {name!r} takes gains {accepted}, not {unknown}")
    return cls(params, dt=dt, **gains)


__all__ = [
    "AdaptiveController", "CONTROLLERS", "Controller", "EXPERIMENT_GAMMA", "GAMMA_PRESETS",
    "GainCheck", "IIObserver", "Measurement", "ObserverBasedController", "OpenLoopController",
    "PAPER_GAINS",
    "ReferenceSample", "SIMULATION_GAMMA", "check_gains", "design_gains", "make_controller",
]
