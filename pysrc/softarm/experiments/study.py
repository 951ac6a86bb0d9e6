"""Studies: a base scenario, what varies, how often; expanded into plain run specifications.

A study is a small TOML file (docs/sweeps.md has the full format)::

    seed = 1                 # master seed
    repeats = 2              # runs per combination
    combine = "product"      # or "zip"
    samples = 0              # random draws when [vary] holds distributions
    [scenario]               # every cosimulate.py option, same names with underscores
    controller = "observer"
    [scenario.plant]         # plant FMU parameters (the controller keeps its nominal model)
    n = 3.0
    [scenario.gains]         # controller gains
    Kc = 80.0
    [scenario.rig_chain]     # optional: the rig's actuation, tracker frames, noise, estimator
    tracker_hz = 40.0
    [vary]                   # dotted names into [scenario]
    "plant.A" = [0.075, 0.15, 0.225]                                   # a grid
    "gains.Kc" = {start = 40.0, stop = 160.0, num = 3, scale = "log"}  # a grid
    "plant.beta" = {dist = "uniform", low = 0.5, high = 1.5}           # a distribution
    Delta = {scales = ["plant.A", "plant.beta", "plant.gamma"], values = [0.5, 1.0, 1.5]}

:func:`softarm.experiments.study_file.load_study` reads and checks such a
file completely before anything runs, and raises :class:`StudyError` (a
:class:`~softarm.errors.ProblemsError`) listing every problem with its
location. A loaded :class:`Study` expands into :class:`RunSpec` objects:
plain data a worker turns into one run.

Seeds: every run's seed is derived from the master seed and the run's index
(or its repeat index, ``seeds = "repeat"``, for common random numbers across
combinations) with :class:`numpy.random.SeedSequence`; random draws come from
generators keyed by the master seed, the varied name and the sample index.
So a study is reproducible and one run can be re-run alone from its row.
"""

from __future__ import annotations

import copy
import hashlib
import inspect
import itertools
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any, Dict, List, Mapping, Optional, Tuple

import numpy as np

from softarm.errors import Problem, ProblemsError


__all__ = ["CHAIN_KEYS", "Axis", "RunSpec", "Study", "StudyError", "chain_problems", "comm_step", "rig_config",
           "run_seed", "scenario_of"]

TOP_KEYS = ("name", "description", "seed", "repeats", "combine", "samples", "seeds", "angle_limit",
            "steady_state_window", "scenario", "vary")
SCALAR_KEYS = {
    # name: (types, default)
    "controller": (str, "observer"),
    "reference": (str, "sine"),
    "amplitude": (float, 0.5),
    "frequency": (float, None),
    "step_time": (float, 0.0),
    "duration": (float, 20.0),
    "dt": (float, 1e-3),
    "comm_step": (float, None),
    "tip_load_g": (float, 0.0),
    "tip_load_direction": (str, "lateral"),
    "fmu": (str, None),
    "record_every": (int, 1),
}
"""The scalar ``[scenario]`` keys (the Scenario fields), their types and defaults."""
TABLE_KEYS = ("plant", "gains", "model", "rig_chain")
FILE_KEYS = {"plant_file": "plant", "model_file": "model"}
"""``[scenario]`` keys naming a parameter file (``softarm-identify``'s
``identified.toml``) and the table its values go under; the table's own
entries win over the file's (as ``--plant`` over ``--plant-file``)."""

CHAIN_KEYS = {
    "tracker_hz": ("rates.tracker_hz", 40.0),
    "estimator": ("filter.kind", "alpha_beta"),
    "alpha": ("filter.alpha", 0.5),
    "beta": ("filter.beta", 0.1),
    "accel_noise": ("filter.accel_noise", 50.0),
    "measurement_noise": ("filter.measurement_noise", 0.035),
    "p_max": ("limits.p_max", 2.0),
    "slew_rate": ("limits.slew_rate", 20.0),
    "noise_rad": (None, 0.0),
}
"""``[scenario.rig_chain]`` keys: the rig configuration key each sets, and its default.

``noise_rad`` is the tracker angle noise (standard deviation [rad]); the
control rate is ``1/dt`` and the physics step ``comm_step`` (default 1 ms).
"""

GRID_KEYS = ("start", "stop", "num", "scale")
DIST_KEYS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "lognormal": ("mean", "sigma")}
SPEC_KEYS = {"values", "start", "stop", "num", "scale", "dist", "low", "high", "mean", "std", "sigma",
             "scales"}
METRIC_NAMES = ("rmse", "iae", "max_abs_error", "settling_time", "ss_error")
"""Metrics of every row (angles in rad): ``ss_error`` is the mean signed error
over the final ``steady_state_window`` seconds (the steady-state error)."""
_DRAW_STREAM = 0x5EED


class StudyError(ProblemsError):
    """A study file that cannot run; ``problems`` lists every one, each with its location."""


def run_seed(master: int, index: int) -> int:
    """Seed of run (or repeat) ``index`` of a study with master seed ``master`` (a uint32)."""
    return int(np.random.SeedSequence([int(master), int(index)]).generate_state(1)[0])


@dataclass(frozen=True)
class Axis:
    """One varied input: a grid of values or a distribution."""

    name: str
    """Its name in the table: a dotted name into [scenario], or a scale factor's own name."""
    targets: Tuple[str, ...]
    """Dotted names it sets (for a scale factor: the ones it multiplies)."""
    scaled: bool
    """True when the value multiplies the targets' base values."""
    values: Optional[Tuple[Any, ...]] = None
    """Grid values (None for a distribution)."""
    dist: Optional[Dict[str, Any]] = None
    """``{"dist": ..., parameters, low/high bounds}`` for a distribution."""

    def draw(self, master: int, sample: int) -> float:
        """The ``sample``-th draw: its own generator, keyed by seed, name and index."""
        key = zlib.crc32(self.name.encode("utf-8"))
        u = float(np.random.default_rng([int(master), _DRAW_STREAM, key, int(sample)]).random())
        d = self.dist
        kind = d["dist"]
        if kind == "uniform":
            return d["low"] + u * (d["high"] - d["low"])
        # Normal and lognormal with optional bounds: inverse CDF of the
        # truncated distribution (exact, no rejection loop).
        if kind == "normal":
            normal, to_x, from_x = NormalDist(d["mean"], d["std"]), float, float
        else:
            normal, to_x, from_x = NormalDist(d["mean"], d["sigma"]), math.exp, _log_or_minus_inf
        lo = normal.cdf(from_x(d["low"])) if d.get("low") is not None else 0.0
        hi = normal.cdf(from_x(d["high"])) if d.get("high") is not None else 1.0
        p = min(max(lo + u * (hi - lo), 1e-300), 1.0 - 1e-16)
        return to_x(normal.inv_cdf(p))


def _log_or_minus_inf(x: float) -> float:
    return math.log(x) if x > 0 else -math.inf


@dataclass(frozen=True)
class RunSpec:
    """Everything one run needs, as plain data (picklable, JSON-ready)."""

    run: int
    """Index in the study (the row's ``run``)."""
    repeat: int
    """Repeat index within its combination."""
    seed: int
    """The run's seed (rig chain noise and poll phase)."""
    inputs: Dict[str, Any]
    """The varied inputs under their names (the row's input columns)."""
    settings: Dict[str, Any]
    """Full ``[scenario]`` of the run: scalar keys, ``plant``, ``gains``, ``rig_chain``."""
    angle_limit: Optional[float]
    """|q| beyond which the run is failed as ``angle_limit`` [rad], or None."""
    steady_state_window: float
    """Final window of the ``ss_error`` metric [s]."""

    def to_dict(self) -> dict:
        """JSON-ready copy."""
        return {"run": self.run, "repeat": self.repeat, "seed": self.seed, "inputs": dict(self.inputs),
                "settings": copy.deepcopy(self.settings), "angle_limit": self.angle_limit,
                "steady_state_window": self.steady_state_window}


@dataclass
class Study:
    """A checked study: expand with :meth:`runs`."""

    source: str
    """Where it came from (file name) for messages."""
    text: str
    """The TOML text (copied into the output folder)."""
    seed: int
    repeats: int
    combine: str
    samples: int
    seeds: str
    base: Dict[str, Any]
    """The ``[scenario]`` table with defaults filled in."""
    axes: List[Axis]
    angle_limit: Optional[float]
    steady_state_window: float
    name: str = ""
    description: str = ""
    fmu_path: Optional[Path] = None
    parameter_files: Dict[str, str] = field(default_factory=dict)
    """``plant_file`` / ``model_file`` -> the parameter file read (absolute path)."""
    """The plant FMU (resolved; the committed FMI 2.0 plant by default)."""
    _runs: Optional[List[RunSpec]] = field(default=None, repr=False)

    @property
    def input_names(self) -> List[str]:
        """Names of the varied inputs, in file order (the table's input columns)."""
        return [a.name for a in self.axes]

    def combinations(self) -> List[Dict[str, Any]]:
        """Each combination of the varied inputs, in run order."""
        grids = [a for a in self.axes if a.dist is None]
        dists = [a for a in self.axes if a.dist is not None]
        draws = [{a.name: a.draw(self.seed, k) for a in dists} for k in range(self.samples)] if dists else []
        grid_values = [[(a.name, v) for v in a.values] for a in grids]
        if self.combine == "zip":
            rows = [dict(items) for items in zip(*grid_values)] if grids else [{} for _ in draws]
            if draws:
                rows = [{**r, **d} for r, d in zip(rows, draws)]
        else:
            rows = [dict(items) for items in itertools.product(*grid_values)]
            if draws:
                rows = [{**r, **d} for r in rows for d in draws]
        return rows or [{}]

    def runs(self) -> List[RunSpec]:
        """Every run, in index order (``run = combination * repeats + repeat``)."""
        if self._runs is None:
            specs = []
            for c, inputs in enumerate(self.combinations()):
                settings = self.settings_for(inputs)
                for r in range(self.repeats):
                    run = c * self.repeats + r
                    seed = run_seed(self.seed, r if self.seeds == "repeat" else run)
                    specs.append(RunSpec(run, r, seed, dict(inputs), copy.deepcopy(settings),
                                         self.angle_limit_for(settings), self.steady_state_window))
            self._runs = specs
        return self._runs

    def run(self, index: int) -> RunSpec:
        """Run ``index`` alone (re-run one row)."""
        runs = self.runs()
        if not 0 <= index < len(runs):
            raise StudyError([Problem("run", f"{index} is not a run of {self.source}: 0 to {len(runs) - 1}")])
        return runs[index]

    def angle_limit_for(self, settings) -> Optional[float]:
        if self.angle_limit is not None:
            return self.angle_limit
        return 1.2 if settings.get("rig_chain") is not None else None

    def settings_for(self, inputs: Mapping[str, Any]) -> Dict[str, Any]:
        """The ``[scenario]`` of one combination: the base with the inputs applied."""
        settings = copy.deepcopy(self.base)
        for axis in self.axes:
            value = inputs[axis.name]
            for target in axis.targets:
                if axis.scaled:
                    value_at = float(value) * float(self.base_value(target, settings))
                else:
                    value_at = value
                _set(settings, target, value_at)
        return settings

    def base_value(self, target: str, settings: Mapping[str, Any]):
        """The value a scale factor multiplies: the base scenario's, else the default."""
        head, _, tail = target.partition(".")
        base = self.base
        if tail:
            table = base.get(head) or {}
            if tail in table:
                return table[tail]
            if head in ("plant", "model"):
                return fmu_start_values(self.fmu_path)[tail]
            if head == "gains":
                return gain_defaults(settings.get("controller", base["controller"]))[tail]
            return CHAIN_KEYS[tail][1]
        value = base.get(head)
        if value is None and head in ("frequency", "comm_step"):
            return 1.0 if head == "frequency" else base["dt"]
        return value

    def fingerprint(self) -> str:
        """SHA-256 of the expanded runs: equal for two files that run the same study."""
        text = json.dumps([spec.to_dict() for spec in self.runs()], sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    def scenario(self, spec: RunSpec, fmu=None):
        """The :class:`~softarm.experiments.scenario.Scenario` of a run (``fmu`` replaces the path)."""
        return scenario_of(spec.settings, fmu if fmu is not None else self.fmu_path)


def scenario_of(settings: Mapping[str, Any], fmu=None):
    """A :class:`~softarm.experiments.scenario.Scenario` from a run's settings."""
    from softarm.experiments.scenario import Scenario

    kwargs = {k: settings[k] for k in SCALAR_KEYS if k in settings and k != "fmu"}
    return Scenario(plant=dict(settings.get("plant") or {}), gains=dict(settings.get("gains") or {}),
                    model=dict(settings.get("model") or {}),
                    fmu=fmu if fmu is not None else settings.get("fmu"), **kwargs)


def _set(settings: Dict[str, Any], target: str, value) -> None:
    head, _, tail = target.partition(".")
    if tail:
        table = settings.get(head)
        if table is None:
            table = settings[head] = {}
        table[tail] = value
    else:
        settings[head] = value


def chain_problems(chain: Mapping[str, Any], settings: Mapping[str, Any]) -> List[str]:
    """What is wrong with a rig chain table (rig configuration checks, relocated)."""
    from softarm.rig.config import ConfigError

    problems = []
    noise = chain.get("noise_rad", 0.0)
    if isinstance(noise, bool) or not isinstance(noise, (int, float)) or not math.isfinite(noise) or noise < 0:
        problems.append(f"noise_rad must be a number >= 0, not {noise!r}")
    try:
        rig_config(chain, settings)
    except ConfigError as exc:
        names = {v[0]: k for k, v in CHAIN_KEYS.items() if v[0]}
        for p in exc.problems:
            problems.append(f"{names.get(p.location, p.location)}: {p.message}")
    dt = settings.get("dt")
    physics = settings.get("comm_step") or 1e-3
    if isinstance(dt, float) and dt > 0 and isinstance(physics, float) and physics > 0:
        ratio = dt / physics
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio) or round(ratio) < 1:
            problems.append(f"dt = {dt:g} s (the control period) must be a whole multiple of the physics "
                            f"step comm_step = {physics:g} s")
    return problems


def comm_step(settings: Mapping[str, Any]) -> float:
    """The plant FMU's communication step of a run [s]: ``comm_step``, else the
    control period ``dt``; with a rig chain the physics step, 1 ms by default."""
    if settings.get("rig_chain") is not None:
        return float(settings.get("comm_step") or 1e-3)
    return float(settings.get("comm_step") or settings["dt"])


def rig_config(chain: Mapping[str, Any], settings: Mapping[str, Any]):
    """The :class:`~softarm.rig.config.RigConfig` of a rig chain (control rate ``1/dt``)."""
    from softarm.rig.config import load_config

    overrides = {"ports.pressure_port": "simulated", "ports.tracker_port": "simulated"}
    dt = settings.get("dt") or 1e-3
    overrides["rates.control_hz"] = 1.0 / dt
    for key, (target, _) in CHAIN_KEYS.items():
        if target and key in chain:
            overrides[target] = chain[key]
    return load_config(None, overrides)


_FMU_CACHE: Dict[str, Any] = {}
"""FMU path -> its model variables by name (each file read once per process)."""


def fmu_problem(path: Path) -> Optional[str]:
    """Why ``path`` cannot be the study's FMU, or None."""
    if not path.is_file():
        return f"FMU not found: {path}"
    try:
        fmu_parameters(path)
    except Exception as exc:  # noqa: BLE001 - a bad FMU file is a located problem
        return f"{path.name} is not a readable FMU: {exc}"
    return None


def fmu_variables(path: Path):
    """The FMU's model variables by name (cached)."""
    key = str(path)
    if key not in _FMU_CACHE:
        import fmpy

        md = fmpy.read_model_description(str(path), validate=False)
        _FMU_CACHE[key] = {v.name: v for v in md.modelVariables}
    return _FMU_CACHE[key]


def fmu_parameters(path: Path) -> Dict[str, Any]:
    """The FMU's parameters by name."""
    return {n: v for n, v in fmu_variables(path).items()
            if v.causality == "parameter" and v.variability != "constant"}


def fmu_start_values(path: Path) -> Dict[str, float]:
    """The FMU's numeric parameter start values by name (the base of relative variations)."""
    values = {}
    for name, v in fmu_parameters(path).items():
        if v.start is not None:
            try:
                values[name] = float(v.start)
            except ValueError:
                values[name] = v.start
    return values


_NOMINAL: Dict[str, Any] = {}


def fmu_nominal(path: Path):
    """The controllers' nominal model: the FMU's start values as PlantParameters."""
    from softarm.model import PlantParameters

    key = str(path)
    if key not in _NOMINAL:
        _NOMINAL[key] = PlantParameters.from_fmu(path)
    return _NOMINAL[key]


def gain_defaults(controller: str) -> Dict[str, Any]:
    """The gains a scale factor multiplies when the study sets none: the controller class's defaults."""
    from softarm.control.registry import gain_names, get

    cls = get(controller).cls
    params = inspect.signature(cls.__init__).parameters
    return {name: params[name].default for name in gain_names(cls)}
