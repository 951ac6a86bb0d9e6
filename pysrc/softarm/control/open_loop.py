"""Open-loop excitation: the moment from a signal through the model, no feedback.

For identification the input must be rich and must not depend on the
measurement noise through a feedback loop. :class:`OpenLoopController` turns
an angle signal ``(qr, dqr, ddqr)`` into the moment that would hold the
*non-hysteretic* model on it (the whole stiffness taken as elastic)::

    u = gain * ( M(qr)*ddqr + D*dqr + G(qr) + K(qr)*qr ) + bias

and never looks at the measurement. The angle the arm then reaches differs
from ``qr`` by the hysteresis and any model error: that difference is what
identification measures. On the rig the angle limits and the vent on fault
act as for any controller (:mod:`softarm.rig.safety`); ``u_max`` bounds the
moment here as well.

The signal is the loop's reference by default; with ``excitation`` set the
controller follows its own signal (then the loop's reference is only
recorded), e.g. ``excitation="identification"`` for
:func:`softarm.excitation.identification_excitation`, which is what
``hil_experiment.py --controller open-loop`` runs.
"""

from __future__ import annotations

import math
from typing import Optional

from softarm.control._checks import check_positive
from softarm.control.base import Measurement, ReferenceSample
from softarm.model import PlantParameters, nominal_parameters

__all__ = ["OpenLoopController"]


class OpenLoopController:
    """Feed-forward of an excitation signal through the model (no feedback).

    Parameters
    ----------
    params : PlantParameters, optional
        Model used to shape the moment; nominal when omitted.
    dt : float
        Sample time [s].
    gain : float
        Scale of the model moment (> 0).
    bias : float
        Constant moment added [N m].
    u_max : float
        Bound on ``|u|`` [N m] (default: infinite).
    excitation : str or reference, optional
        Follow this signal instead of the loop's reference: a reference
        object, ``"identification"`` (the default experiment of
        :func:`softarm.excitation.identification_excitation`) or a name of
        :data:`softarm.excitation.EXCITATIONS` with its defaults.
    """

    name = "open-loop"

    def __init__(self, params: Optional[PlantParameters] = None, dt: float = 1e-3,
                 gain: float = 1.0, bias: float = 0.0, u_max: float = math.inf,
                 excitation=None):
        self.params = nominal_parameters() if params is None else params
        self.dt = check_positive("dt", dt)
        self.gain = check_positive("gain", gain)
        self.bias = float(bias)
        if not math.isfinite(self.bias):
            raise ValueError(f"bias must be finite, not {bias!r}")
        self.u_max = check_positive("u_max", u_max) if u_max != math.inf else math.inf
        self.excitation = _signal(excitation)
        self.zhat = math.nan

    @property
    def gains(self) -> dict:
        """Settings as a plain dict (for result metadata)."""
        return dict(gain=self.gain, bias=self.bias, u_max=self.u_max,
                    excitation=getattr(self.excitation, "name", None))

    def reset(self) -> None:
        """No internal state (the signal is a function of time)."""

    def step(self, t: float, measurement: Measurement, reference: ReferenceSample) -> float:
        """Return ``u`` [N m] for time ``t``; ``measurement`` is not used."""
        qr, dqr, ddqr = self.excitation.sample(t) if self.excitation is not None else reference
        p = self.params
        u = self.gain * (p.mass(qr) * ddqr + p.D * dqr + p.gravity(qr) + p.stiffness(qr) * qr) + self.bias
        return max(-self.u_max, min(self.u_max, u))


def _signal(excitation):
    if excitation is None or hasattr(excitation, "sample"):
        return excitation
    from softarm.excitation import EXCITATIONS, identification_excitation

    if excitation == "identification":
        return identification_excitation()
    if excitation in EXCITATIONS:
        return EXCITATIONS[excitation]()
    raise ValueError(f"unknown excitation {excitation!r}; valid: identification, "
                     f"{', '.join(sorted(EXCITATIONS))}")
