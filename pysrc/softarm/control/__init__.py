"""Observer and controllers (plain objects, no I/O): the same objects run in
co-simulation and on the rig.

- :class:`IIObserver` — Immersion-and-Invariance observer of the Bouc-Wen state;
- :class:`ObserverBasedController` — eq. (11) with the observer composed;
- :class:`AdaptiveController` — the adaptive baseline, eqs. (33)-(36);
- :class:`OpenLoopController` — open-loop excitation through the model, for
  identification (registered, marked as not tracking);
- :func:`design_gains` / :func:`check_gains` — Proposition 2;
- :mod:`~softarm.control.registry` — the one registry of controller names,
  labels and gain tunings; :func:`make_controller` builds one by name.
"""

from softarm.control.adaptive import EXPERIMENT_GAMMA, GAMMA_PRESETS, SIMULATION_GAMMA, AdaptiveController
from softarm.control.base import Controller, Measurement, ReferenceSample
from softarm.control.gains import GainCheck, check_gains, design_gains
from softarm.control.observer import IIObserver
from softarm.control.observer_based import PAPER_GAINS, ObserverBasedController
from softarm.control.open_loop import OpenLoopController
from softarm.control.registry import CONTROLLERS, make_controller

__all__ = [
    "AdaptiveController", "CONTROLLERS", "Controller", "EXPERIMENT_GAMMA", "GAMMA_PRESETS",
    "GainCheck", "IIObserver", "Measurement", "ObserverBasedController", "OpenLoopController",
    "PAPER_GAINS",
    "ReferenceSample", "SIMULATION_GAMMA", "check_gains", "design_gains", "make_controller",
]
