"""One co-simulation scenario: build the plant, controller and reference, run, write.

A :class:`Scenario` is the data behind ``scripts/cosimulate.py``: which
controller and reference, the plant FMU and its overrides (the controller
keeps the FMU's nominal start values: that is what makes a mismatch
experiment), the tip load, durations and steps. :func:`run_scenario` runs it
through :func:`~softarm.simulation.loop.run_loop` and optionally writes the
result folder.
"""

import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Dict, Optional, Tuple, Union

from softarm.paths import plant_fmu
from softarm.simulation.loop import RunResult, hold_steps, run_loop
from softarm.simulation.recorder import BASE_COLUMNS, Recorder
from softarm.simulation.results import run_metadata, write_results

CONTROLLER_NAMES = ("observer", "adaptive")
REFERENCE_NAMES = ("sine", "step")


class ScenarioError(ValueError):
    """A scenario that cannot run; ``problems`` lists every reason."""

    def __init__(self, problems):
        self.problems = list(problems)
        super().__init__("; ".join(self.problems))


@dataclass
class Scenario:
    """Everything that defines one run.

    Attributes
    ----------
    controller : str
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
        Run length [s].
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
        ``lam_a``, ``Gamma``); the paper's gains otherwise.
    """

    controller: str = "observer"
    reference: str = "sine"
    amplitude: float = 0.5
    frequency: Optional[float] = None
    step_time: float = 0.0
    duration: float = 20.0
    dt: float = 1e-3
    comm_step: Optional[float] = None
    plant: Dict[str, object] = field(default_factory=dict)
    tip_load_g: float = 0.0
    tip_load_direction: str = "lateral"
    fmu: Optional[Union[str, os.PathLike]] = None
    gains: Dict[str, object] = field(default_factory=dict)

    def fmu_path(self) -> Path:
        """The FMU this scenario runs."""
        return Path(self.fmu) if self.fmu is not None else plant_fmu(2)

    def problems(self) -> list:
        """Everything wrong with the scalar settings (not the FMU), as messages."""
        found = []
        if self.controller not in CONTROLLER_NAMES:
            found.append(f"unknown controller {self.controller!r}; choose from {', '.join(CONTROLLER_NAMES)}")
        if self.reference not in REFERENCE_NAMES:
            found.append(f"unknown reference {self.reference!r}; choose from {', '.join(REFERENCE_NAMES)}")
        for name, value, low in (("duration", self.duration, "ge"), ("dt", self.dt, "gt"),
                                 ("comm_step", self.comm_step, "gt"), ("tip_load_g", self.tip_load_g, "ge"),
                                 ("frequency", self.frequency, "gt"), ("amplitude", self.amplitude, None),
                                 ("step_time", self.step_time, "ge")):
            if value is None:
                continue
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                found.append(f"{name} must be a finite number, not {value!r}")
            elif low == "gt" and value <= 0:
                found.append(f"{name} must be > 0, not {value!r}")
            elif low == "ge" and value < 0:
                found.append(f"{name} must be >= 0, not {value!r}")
        if not found or all("dt" not in f and "comm_step" not in f for f in found):
            try:
                hold_steps(self.dt, self.comm_step or self.dt)
            except ValueError as exc:
                found.append(str(exc).replace("plant step_size", "comm_step"))
        if self.frequency is not None and self.reference == "step":
            found.append("frequency applies to the sine reference only")
        return found

    def describe(self) -> dict:
        """JSON-ready copy of the settings."""
        data = asdict(self)
        data["fmu"] = str(self.fmu_path())
        return data


def build(scenario: Scenario, plant_factory=None) -> Tuple[object, object, object]:
    """Plant, controller and reference of a scenario.

    Parameters
    ----------
    scenario : Scenario
    plant_factory : callable, optional
        ``plant_factory(scenario) -> Plant`` replaces the FMU plant (tests,
        or another plant implementation).

    Raises
    ------
    ScenarioError
        Listing every bad setting, gain, parameter override, and a missing
        or unreadable FMU.
    """
    from softarm.control import make_controller
    from softarm.model import PlantParameters
    from softarm.plants.fmu import FmuError, FmuPlant, PlantConfigError
    from softarm.references import make_reference

    problems = scenario.problems()
    comm_step = scenario.comm_step or scenario.dt
    plant = nominal = None
    if plant_factory is not None:
        if not problems:
            plant = plant_factory(scenario)
            if scenario.fmu is not None:  # the controller's nominal model is that FMU's
                nominal = PlantParameters.from_fmu(scenario.fmu_path())
    else:
        try:
            plant = FmuPlant(scenario.fmu_path(), step_size=comm_step if comm_step > 0 else 1e-3,
                             parameters=scenario.plant, tip_load_g=max(scenario.tip_load_g, 0.0),
                             tip_load_direction=scenario.tip_load_direction)
            nominal = PlantParameters.from_fmu(plant.fmu_path)
        except PlantConfigError as exc:
            problems.extend(exc.problems)
        except (FmuError, FileNotFoundError, ValueError) as exc:
            problems.append(str(exc))
    controller = reference = None
    if scenario.controller in CONTROLLER_NAMES and (nominal is not None or plant_factory is not None):
        try:
            controller = make_controller(scenario.controller, nominal, dt=scenario.dt, **scenario.gains)
        except (TypeError, ValueError) as exc:
            problems.append(f"controller: {exc}")
    ref_args = {"amplitude": scenario.amplitude}
    if scenario.reference == "sine":
        ref_args["frequency"] = 1.0 if scenario.frequency is None else scenario.frequency
    else:
        ref_args["start_time"] = scenario.step_time
    if scenario.reference in REFERENCE_NAMES:
        try:
            reference = make_reference(scenario.reference, **ref_args)
        except ValueError as exc:
            problems.append(f"reference: {exc}")
    if problems:
        if hasattr(plant, "close"):
            plant.close()
        raise ScenarioError(sorted(set(problems), key=problems.index))
    return plant, controller, reference


def run_scenario(scenario: Scenario, out_dir=None, plots: bool = True, stream: bool = True,
                 plant_factory=None, extra_metadata: Optional[dict] = None):
    """Run a scenario; write its result folder if ``out_dir`` is given.

    Parameters
    ----------
    scenario : Scenario
    out_dir : path-like, optional
        Result folder (``timeseries.csv``, ``metadata.json``, ``plots/``).
        While the run goes, rows are streamed to ``out_dir/live.csv`` if
        ``stream`` (removed once the final CSV is written).
    plots : bool
        Write the PNG/PDF plots too.
    plant_factory : callable, optional
        See :func:`build`.
    extra_metadata : dict, optional
        Added to ``metadata.json``.

    Returns
    -------
    (RunResult, dict, dict)
        The result, the metadata, and the files written (empty without ``out_dir``).

    Raises
    ------
    ScenarioError
        Bad settings (see :func:`build`), or the FMU refused to initialise
        (nothing is written then).
    """
    from softarm.plants.fmu import FmuStartError

    plant, controller, reference = build(scenario, plant_factory)
    try:
        recorder = None
        live = None
        if out_dir is not None:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            if stream:
                live = Path(out_dir) / "live.csv"
                recorder = Recorder(BASE_COLUMNS + tuple(plant.extra_columns), stream_path=live,
                                    flush_rows=1000, flush_interval_s=0.1)
        result: RunResult = run_loop(plant, controller, reference, scenario.duration, recorder=recorder)
        if isinstance(result.fault, FmuStartError):
            # Nothing was simulated: the FMU rejected the set-up (bad input).
            if live is not None:
                live.unlink(missing_ok=True)
            raise ScenarioError([str(result.fault)])
        meta = run_metadata(result, plant=plant, controller=controller, reference=reference,
                            duration=scenario.duration,
                            extra={"scenario": scenario.describe(), **(extra_metadata or {})})
        files = {}
        if out_dir is not None:
            files = write_results(out_dir, result, meta, plots=plots,
                                  plant_parameters=getattr(plant, "parameters", None),
                                  title=title_of(scenario, result))
            if live is not None:
                live.unlink(missing_ok=True)
        return result, meta, files
    finally:
        if hasattr(plant, "close"):
            plant.close()


def title_of(scenario: Scenario, result: RunResult) -> str:
    """Short plot title: controller, reference, overrides and RMSE."""
    parts = [f"{scenario.controller} controller, {scenario.reference} reference"]
    if scenario.plant:
        parts.append(", ".join(f"{k}={v}" for k, v in scenario.plant.items()))
    if scenario.tip_load_g:
        parts.append(f"{scenario.tip_load_direction} tip load {scenario.tip_load_g:g} g")
    parts.append(f"RMSE {result.metrics.rmse:.3g} rad")
    return "; ".join(parts)
