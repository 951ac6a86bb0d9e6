"""One co-simulation scenario: the data behind ``softarm-cosimulate``, a study row, a test.

A :class:`Scenario` says which controller and reference, the plant FMU and
its overrides (the controller keeps the FMU's nominal start values: that is
what makes a mismatch experiment), the tip load, durations and steps. Its
settings are declared once, with their units and bounds, on the fields
(:mod:`softarm.schema`); :meth:`Scenario.problems` checks them all and the
relations between them. :func:`softarm.experiments.runner.run_scenario` runs
one.
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Dict, List, Optional, Union

from softarm.control.registry import CONTROLLERS
from softarm.errors import Problem, ProblemsError
from softarm.paths import plant_fmu
from softarm.plants.fmu import TIP_LOAD_DIRECTIONS
from softarm.schema import check_fields, setting

__all__ = ["REFERENCE_NAMES", "Scenario", "ScenarioError", "controller_names"]

REFERENCE_NAMES = ("sine", "step")
"""References a scenario can name (a CSV reference is for library use)."""


def controller_names():
    """Names a scenario's ``controller`` accepts (the registry's)."""
    return tuple(CONTROLLERS)


class ScenarioError(ProblemsError):
    """A scenario that cannot run; ``problems`` lists every reason."""


@dataclass
class Scenario:
    """Everything that defines one co-simulated run.

    Attributes
    ----------
    controller : str
        A registered controller (:mod:`softarm.control.registry`):
        ``observer`` (eq. 11) or ``adaptive`` (eqs. 33-36).
    reference : str
        ``sine`` (eq. 37 by default) or ``step``.
    amplitude : float
        Reference amplitude [rad]; 0.5 (eq. 37; the step's documented default).
    frequency : float or None
        Sine angular frequency [rad/s]; 1 (eq. 37) when None. Sine only.
    step_time : float
        Time of the step [s] (step only).
    duration : float
        Run length [s]; a whole number of ``dt`` (it is rounded to one, with
        a warning, otherwise).
    dt : float
        Controller sample time [s].
    comm_step : float or None
        Plant communication step [s]; ``dt`` when None. ``dt`` must be a whole
        multiple of it (zero-order hold).
    plant : dict
        Plant FMU parameter overrides (the controller keeps nominal values).
    tip_load_g : float
        Tip weight [g] (docs/model.md section 1).
    tip_load_direction : {"lateral", "axial"}
        Lateral (``F_tip_x = m g``, the default) or hanging from the tip
        (``F_tip_y = m g``).
    fmu : path or None
        Plant FMU; the committed FMI 2.0 plant when None.
    gains : dict
        Controller gain overrides (``Kc``, ``lam``, ``Lobs`` or ``F``,
        ``lam_a``, ``Gamma``); the paper's simulation gains otherwise.
    record_every : int
        Record one communication step in ``record_every`` (long runs).
    model : dict
        The controller's model: overrides (FMU names) of the nominal
        parameters it is designed on, e.g. an identified parameter file's;
        empty keeps the nominal model.
    """

    controller: str = setting("observer", nonempty=True)
    reference: str = setting("sine", choices=REFERENCE_NAMES)
    amplitude: float = setting(0.5, unit="rad")
    frequency: Optional[float] = setting(None, unit="rad/s", gt=0.0)
    step_time: float = setting(0.0, unit="s", ge=0.0)
    duration: float = setting(20.0, unit="s", gt=0.0)
    dt: float = setting(1e-3, unit="s", gt=0.0)
    comm_step: Optional[float] = setting(None, unit="s", gt=0.0)
    plant: Dict[str, object] = setting(default_factory=dict)
    tip_load_g: float = setting(0.0, unit="g", ge=0.0)
    tip_load_direction: str = setting("lateral", choices=TIP_LOAD_DIRECTIONS)
    fmu: Optional[Union[str, os.PathLike]] = setting(None)
    gains: Dict[str, object] = setting(default_factory=dict)
    record_every: int = setting(1, ge=1)
    model: Dict[str, object] = setting(default_factory=dict)

    def fmu_path(self) -> Path:
        """The FMU this scenario runs."""
        return Path(self.fmu) if self.fmu is not None else plant_fmu(2)

    @property
    def steps(self) -> int:
        """Communication steps the run takes (``duration / comm_step``, rounded)."""
        step = self.comm_step or self.dt
        try:
            steps = self.duration / step
        except (TypeError, ZeroDivisionError):
            return 0
        return int(round(steps)) if math.isfinite(steps) and steps > 0 else 0

    def problems(self) -> List[Problem]:
        """Everything wrong with the settings (not the FMU), each located by its field name."""
        found: List[Problem] = check_fields(self, skip=("fmu",))
        if self.controller not in CONTROLLERS and isinstance(self.controller, str) and self.controller.strip():
            found.append(Problem("controller", f"unknown controller {self.controller!r}; choose from "
                                               f"{', '.join(CONTROLLERS)}"))
        if found:
            return found
        comm = self.comm_step or self.dt
        ratio = self.dt / comm
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            found.append(Problem("dt", f"{self.dt:g} s must be a whole multiple of comm_step = {comm:g} s"))
        if self.dt > self.duration:
            found.append(Problem("dt", f"{self.dt:g} s is longer than duration = {self.duration:g} s: "
                                       "not one controller step would run"))
        if self.frequency is not None and self.reference == "step":
            found.append(Problem("frequency", "applies to the sine reference only"))
        return found

    def warnings(self) -> List[str]:
        """Settings that run, but not quite as written."""
        notes = []
        comm = self.comm_step or self.dt
        if self.duration > 0 and comm > 0 and not math.isclose(self.steps * comm, self.duration,
                                                               rel_tol=1e-9, abs_tol=1e-12):
            notes.append(f"duration = {self.duration:g} s is not a whole number of {comm:g} s steps: "
                         f"running {self.steps} steps ({self.steps * comm:g} s)")
        return notes

    def check(self) -> None:
        """Raise :class:`ScenarioError` listing every problem, if any."""
        problems = self.problems()
        if problems:
            raise ScenarioError(problems)

    def describe(self) -> dict:
        """JSON-ready copy of the settings."""
        data = asdict(self)
        data["fmu"] = str(self.fmu_path())
        return data
