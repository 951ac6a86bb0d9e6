"""The one controller registry: names, labels, gains and their tunings.

Every command line, the rig configuration, the experiments and the sweeps
take their controller names, help texts, labels and gain defaults from here,
so a new controller is registered once (:func:`register`).

Tunings (gain sets by the situation they are for):

- ``"simulation"`` — the paper's simulation gains (docs/model.md sections 3-4):
  Kc = 80, lambda = 12, Lobs = 3000; F = 0.00015, lambda_a = 7, Gamma = 200 I.
- ``"rig"`` — what runs on the rig: the observer-based controller keeps the
  paper's gains (the paper uses them on its rig too); the adaptive baseline
  takes the paper's experiment Gamma = diag(10000, 1000, 100, 10, 10, 10) and
  F = 5e-5. The paper gives no rig F; its simulation F = 1.5e-4 (F/M about
  160 1/s) is too fast for 40 Hz tracker frames and the velocity
  estimator's lag: the loop goes unstable on the emulated rig chain, and
  over 8 noise and poll-phase seeds of the co-simulated chain 1e-4 is
  unstable, 7.5e-5 unstable for 2 of 8, 5e-5 stable on all (docs/hil.md).
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field
from typing import Any, Dict, Mapping, Optional, Tuple

from softarm.control.adaptive import AdaptiveController
from softarm.control.observer_based import PAPER_GAINS, ObserverBasedController

__all__ = ["CONTROLLERS", "ControllerEntry", "TUNINGS", "gain_names", "get", "make_controller", "names",
           "register"]

TUNINGS = ("simulation", "rig")
"""Names of the gain sets every entry has."""


@dataclass(frozen=True)
class ControllerEntry:
    """One registered controller.

    Attributes
    ----------
    name : str
        Name on command lines and in files (``"observer"``).
    cls : type
        The controller class; built as ``cls(params, dt=dt, **gains)``.
    label : str
        Label in tables and plots.
    help : str
        One line for ``--help``.
    tunings : dict
        ``{tuning: {gain: value}}`` for every name in :data:`TUNINGS`.
    units : dict
        ``{gain: unit}`` for messages and the configuration schema.
    tracking : bool
        False for the open-loop excitation of identification experiments.
    """

    name: str
    cls: type
    label: str
    help: str
    tunings: Mapping[str, Mapping[str, Any]]
    units: Mapping[str, str] = field(default_factory=dict)
    tracking: bool = True
    """A tracking controller (the comparisons and studies of tracking take these)."""

    def gains(self, tuning: str = "simulation") -> Dict[str, Any]:
        """A copy of the gains of ``tuning``."""
        if tuning not in self.tunings:
            raise ValueError(f"unknown tuning {tuning!r}; valid: {', '.join(self.tunings)}")
        return dict(self.tunings[tuning])


CONTROLLERS: Dict[str, ControllerEntry] = {}
"""Registered controllers by name, in registration order."""


def register(entry: ControllerEntry) -> ControllerEntry:
    """Add a controller to the registry; every tuning must name only gains its class takes."""
    accepted = set(gain_names(entry.cls))
    for tuning in TUNINGS:
        unknown = set(entry.tunings.get(tuning, {})) - accepted
        if tuning not in entry.tunings or unknown:
            raise ValueError(f"controller {entry.name!r}: tuning {tuning!r} missing or with unknown gains "
                             f"{sorted(unknown)}")
    CONTROLLERS[entry.name] = entry
    return entry


def gain_names(cls) -> Tuple[str, ...]:
    """Keyword gains a controller class takes (everything but ``params`` and ``dt``)."""
    return tuple(p for p in inspect.signature(cls.__init__).parameters if p not in ("self", "params", "dt"))


def names(tracking_only: bool = False) -> Tuple[str, ...]:
    """Names of the registered controllers, in registration order (tracking ones only if asked)."""
    return tuple(name for name, entry in CONTROLLERS.items() if entry.tracking or not tracking_only)


def get(name: str) -> ControllerEntry:
    """The entry of ``name``; ValueError listing the valid names otherwise."""
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}") from None


def make_controller(name: str, params=None, dt: float = 1e-3, tuning: Optional[str] = None, **gains):
    """Build a registered controller.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    params : PlantParameters, optional
        The controller's model (the nominal parameters when None).
    dt : float
        Sample time [s].
    tuning : str, optional
        Start from this gain set (:data:`TUNINGS`); the class defaults (the
        paper's simulation gains) when None.
    **gains
        Gain overrides.

    Raises
    ------
    ValueError
        Unknown name, tuning or gain (listing the valid ones), or a bad value.
    """
    entry = get(name)
    accepted = gain_names(entry.cls)
    unknown = sorted(set(gains) - set(accepted))
    if unknown:
        raise ValueError(f"controller {name!r} takes gains {list(accepted)}, not {unknown}")
    chosen = entry.gains(tuning) if tuning is not None else {}
    chosen.update(gains)
    return entry.cls(params, dt=dt, **chosen)


register(ControllerEntry(
    name="observer", cls=ObserverBasedController, label="proposed (11), observer-based",
    help="observer-based controller with the I&I observer, eq. (11)",
    tunings={"simulation": dict(PAPER_GAINS), "rig": dict(PAPER_GAINS)},
    units={"Kc": "1/s", "lam": "1/s", "Lobs": ""}))
register(ControllerEntry(
    name="adaptive", cls=AdaptiveController, label="adaptive baseline (33)",
    help="adaptive baseline, eqs. (33)-(36)",
    tunings={"simulation": dict(F=0.00015, lam_a=7.0, Gamma="simulation"),
             "rig": dict(F=5e-5, lam_a=7.0, Gamma="experiment")},
    units={"F": "N m s/rad", "lam_a": "1/s", "Gamma": ""}))


def _register_open_loop() -> None:
    from softarm.control.open_loop import OpenLoopController

    register(ControllerEntry(
        name="open-loop", cls=OpenLoopController, label="open-loop excitation",
        help="no feedback: the model's moment for an excitation signal, for identification "
             "(on the rig: the identification experiment; in co-simulation: the reference)",
        tunings={"simulation": {}, "rig": {"excitation": "identification"}},
        units={"gain": "", "bias": "N m", "u_max": "N m"}, tracking=False))


_register_open_loop()
