"""Study files: a base scenario, what varies, how often; checked completely before anything runs.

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

:func:`load_study` reads and checks everything (keys, types, every varied
name against the FMU's parameters and the controllers' gains, grids, bounds,
and every expanded run as a :class:`~softarm.experiments.scenario.Scenario`)
and raises :class:`StudyError` (a :class:`~softarm.errors.ProblemsError`)
listing every problem with its location. A loaded :class:`Study` expands into
:class:`RunSpec` objects: plain data a worker turns into one run.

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
import os
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from statistics import NormalDist
from typing import Any, Dict, List, Mapping, Optional, Tuple, Union

import numpy as np

from softarm.errors import Problem, ProblemsError

from softarm.tomlcompat import tomllib

__all__ = ["CHAIN_KEYS", "RunSpec", "Study", "StudyError", "load_study", "parse_study", "run_seed"]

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
                return _fmu_start_values(self.fmu_path)[tail]
            if head == "gains":
                return _gain_defaults(settings.get("controller", base["controller"]))[tail]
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


# -- loading and checking --------------------------------------------------


def load_study(path: Union[str, os.PathLike], files: Optional[Mapping[str, Any]] = None) -> Study:
    """Read and check a study file.

    ``files`` (``{"plant_file": path, "model_file": path}``, paths as given on
    a command line) replaces those ``[scenario]`` keys of the file.

    Raises
    ------
    StudyError
        Every problem found (TOML syntax, unknown keys, wrong types, a
        parameter the FMU does not have, a gain the controller does not
        take, an empty grid, reversed bounds, a run the scenario checks
        reject), each with its location.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError([Problem(str(path), "file not found")], f"study {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError([Problem(str(path), f"cannot be read: {exc}")], f"study {path}") from None
    return parse_study(text, source=path.name, base_dir=path.parent, files=files)


def parse_study(text: str, source: str = "study.toml", base_dir: Union[str, os.PathLike] = ".",
                files: Optional[Mapping[str, Any]] = None) -> Study:
    """Check a study given as TOML text; relative FMU and parameter-file paths are taken from ``base_dir``.

    ``files``: as in :func:`load_study` (absolute paths, or relative to the
    working directory).
    """
    problems: List[Problem] = []
    here = f"study {source}"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise StudyError([Problem(source, f"is not valid TOML: {exc}")], here) from None
    checker = _Checker(source, problems)
    for key, value in (files or {}).items():
        if key not in FILE_KEYS:
            raise ValueError(f"files: {key!r} is not one of {', '.join(FILE_KEYS)}")
        if value is not None:
            scenario = data.setdefault("scenario", {})
            if isinstance(scenario, dict):
                scenario[key] = str(Path(value).resolve())
    study = checker.study(data, Path(base_dir), text)
    if problems:
        raise StudyError(problems, here, shown=40)
    return study


class _Checker:
    def __init__(self, source: str, problems: List[Problem]):
        self.source = source
        self.files: Dict[str, str] = {}
        self.problems = problems

    def add(self, location: str, message: str) -> None:
        problem = Problem(f"{self.source}: {location}" if location else self.source, message)
        if problem not in self.problems:
            self.problems.append(problem)

    # typed values -----------------------------------------------------

    def number(self, location, value, low=None, high=None, low_open=False, integer=False):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            kind = "an integer" if integer else "a number"
            self.add(location, f"must be {kind}, not {_show(value)}")
            return None
        if integer and not isinstance(value, int):
            self.add(location, f"must be an integer, not {_show(value)}")
            return None
        if not math.isfinite(value):
            self.add(location, f"must be finite, not {value!r}")
            return None
        if low is not None and (value < low or (low_open and value == low)):
            self.add(location, f"must be {'>' if low_open else '>='} {low:g}, not {value!r}")
            return None
        if high is not None and value > high:
            self.add(location, f"must be <= {high:g}, not {value!r}")
            return None
        return value if integer else float(value)

    def choice(self, location, value, choices):
        if not isinstance(value, str) or value not in choices:
            self.add(location, f"must be one of {', '.join(repr(c) for c in choices)}, not {_show(value)}")
            return None
        return value

    def unknown(self, location_prefix, table, known):
        import difflib

        for key in table:
            if key not in known:
                close = difflib.get_close_matches(str(key), list(known), n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else f"; valid: {', '.join(known)}"
                self.add(f"{location_prefix}{key}", f"unknown key{hint}")

    # the whole file -----------------------------------------------------

    def study(self, data: dict, base_dir: Path, text: str) -> Optional[Study]:
        self.unknown("", data, TOP_KEYS)
        seed = self.number("seed", data.get("seed", 0), 0, integer=True)
        repeats = self.number("repeats", data.get("repeats", 1), 1, integer=True)
        samples = self.number("samples", data.get("samples", 0), 0, integer=True)
        combine = self.choice("combine", data.get("combine", "product"), ("product", "zip"))
        seeds = self.choice("seeds", data.get("seeds", "run"), ("run", "repeat"))
        angle_limit = data.get("angle_limit")
        if angle_limit is not None:
            angle_limit = self.number("angle_limit", angle_limit, 0.0, low_open=True)
        window = self.number("steady_state_window", data.get("steady_state_window", 1.0), 0.0, low_open=True)
        for key in ("name", "description"):
            if key in data and not isinstance(data[key], str):
                self.add(key, f"must be a string, not {_show(data[key])}")
        scenario = data.get("scenario", {})
        if not isinstance(scenario, dict):
            self.add("scenario", f"must be a table, not {_show(scenario)}")
            scenario = {}
        base, fmu_path = self.scenario(scenario, base_dir)
        vary = data.get("vary", {})
        if not isinstance(vary, dict):
            self.add("vary", f"must be a table, not {_show(vary)}")
            vary = {}
        axes = self.axes(vary, base, fmu_path)
        if samples is not None:
            has_dist = any(a.dist is not None for a in axes)
            if samples > 0 and not has_dist:
                self.add("samples", f"is {samples} but [vary] holds no distribution to draw from")
        if combine == "zip" and axes:
            lengths = {a.name: len(a.values) for a in axes if a.values is not None}
            if any(a.dist is not None for a in axes) and samples:
                lengths["samples"] = samples
            if len(set(lengths.values())) > 1:
                self.add("combine", "zip needs grids of one length (and samples equal to it): "
                         + ", ".join(f"{k} has {v}" for k, v in lengths.items()))
        if self.problems:
            return None
        study = Study(source=self.source, text=text, seed=seed, repeats=repeats, combine=combine,
                      samples=samples, seeds=seeds, base=base, axes=axes, angle_limit=angle_limit,
                      steady_state_window=window, name=data.get("name", ""),
                      description=data.get("description", ""), fmu_path=fmu_path,
                      parameter_files=dict(self.files))
        self.every_run(study)
        return study

    def scenario(self, table: dict, base_dir: Path):
        from softarm.paths import plant_fmu

        self.unknown("scenario.", table, tuple(SCALAR_KEYS) + TABLE_KEYS + tuple(FILE_KEYS))
        base: Dict[str, Any] = {}
        for key, (kind, default) in SCALAR_KEYS.items():
            value = table.get(key, default)
            if value is None:
                base[key] = None
            elif kind is float:
                base[key] = self.number(f"scenario.{key}", value)
            elif kind is int:
                base[key] = self.number(f"scenario.{key}", value, 1, integer=True)
            elif not isinstance(value, str):
                self.add(f"scenario.{key}", f"must be a string, not {_show(value)}")
            else:
                base[key] = value
        for key in ("controller", "reference", "tip_load_direction"):
            choices = {"controller": ("observer", "adaptive"), "reference": ("sine", "step"),
                       "tip_load_direction": ("lateral", "axial")}[key]
            if isinstance(base.get(key), str):
                base[key] = self.choice(f"scenario.{key}", base[key], choices)
        fmu_path = None
        if base.get("fmu"):
            fmu_path = Path(base["fmu"])
            if not fmu_path.is_absolute():
                fmu_path = (base_dir / fmu_path).resolve()
            base["fmu"] = str(fmu_path)
        else:
            try:
                fmu_path = plant_fmu(2)
            except FileNotFoundError as exc:
                self.add("scenario.fmu", str(exc))
        if fmu_path is not None:
            problem = _fmu_problem(fmu_path)
            if problem:
                self.add("scenario.fmu", problem)
                fmu_path = None
        for key in ("plant", "gains", "model"):
            value = table.get(key, {})
            if not isinstance(value, dict):
                self.add(f"scenario.{key}", f"must be a table, not {_show(value)}")
                value = {}
            base[key] = dict(value)
        for key, target in FILE_KEYS.items():
            base[target] = {**self.parameter_file(table.get(key), base_dir, f"scenario.{key}"), **base[target]}
        if fmu_path is not None:
            self.plant_names(base["plant"].keys(), fmu_path, "scenario.plant.")
            self.plant_names(base["model"].keys(), fmu_path, "scenario.model.")
        chain = table.get("rig_chain")
        if chain is not None:
            if not isinstance(chain, dict):
                self.add("scenario.rig_chain", f"must be a table, not {_show(chain)}")
                chain = None
            else:
                self.unknown("scenario.rig_chain.", chain, tuple(CHAIN_KEYS))
                chain = {k: chain.get(k, default) for k, (_, default) in CHAIN_KEYS.items()}
        base["rig_chain"] = chain
        return base, fmu_path

    def parameter_file(self, value, base_dir: Path, location: str) -> Dict[str, Any]:
        """FMU overrides from a parameter file (path relative to the study), or {}."""
        if value is None:
            return {}
        if not isinstance(value, str) or not value:
            self.add(location, f"must be a parameter file's path, not {_show(value)}")
            return {}
        from softarm.identification.params_file import load_parameter_file

        path = Path(value)
        path = (path if path.is_absolute() else base_dir / path).resolve()
        try:
            values = load_parameter_file(path)
        except ProblemsError as exc:
            for problem in exc.problems:
                self.add(location, f"{problem.location}: {problem.message}")
            return {}
        self.files[location.rpartition(".")[2]] = str(path)
        return values

    def plant_names(self, names, fmu_path, prefix) -> bool:
        params = _fmu_parameters(fmu_path)
        ok = True
        for name in names:
            if name not in params:
                ok = False
                self.add(f"{prefix}{name}", f"not a parameter of the FMU {fmu_path.name}; "
                         f"valid: {', '.join(sorted(params))}")
        return ok

    def axes(self, vary: dict, base: dict, fmu_path) -> List[Axis]:
        axes: List[Axis] = []
        targets_seen: Dict[str, str] = {}
        for name, spec in _flatten_vary(vary):
            location = f"vary.{name}"
            if isinstance(spec, dict) and "scales" in spec:
                targets = spec["scales"]
                if not (isinstance(targets, list) and targets and all(isinstance(t, str) for t in targets)):
                    self.add(f"{location}.scales", f"must be a non-empty list of dotted names, not {_show(targets)}")
                    continue
                targets = tuple(targets)
                scaled = True
                spec = {k: v for k, v in spec.items() if k != "scales"}
            else:
                targets, scaled = (name,), False
            good = True
            for target in targets:
                where = f"{location}.scales" if scaled else location
                if not self.target(where, target, base, fmu_path, scaled):
                    good = False
                elif target in targets_seen:
                    self.add(where, f"{target} is varied twice (also by vary.{targets_seen[target]})")
                    good = False
                else:
                    targets_seen[target] = name
            axis = self.values(location, name, targets, scaled, spec)
            if axis is not None and good:
                axes.append(axis)
        return axes

    def target(self, location, target, base, fmu_path, scaled) -> bool:
        head, _, tail = target.partition(".")
        if head in SCALAR_KEYS and not tail:
            if head == "fmu":
                self.add(location, "the FMU cannot vary within a study (run one study per FMU)")
                return False
            if scaled and SCALAR_KEYS[head][0] is not float:
                self.add(location, f"{target} is not a number: it cannot be scaled")
                return False
            return True
        if head in ("plant", "model") and tail:
            return fmu_path is None or self.plant_names([tail], fmu_path, f"{location}: {head}.")
        if head == "gains" and tail:
            return True  # checked per run: which gains exist depends on the controller
        if head == "rig_chain" and tail:
            if tail not in CHAIN_KEYS:
                self.add(location, f"rig_chain.{tail}: unknown key; valid: {', '.join(CHAIN_KEYS)}")
                return False
            if base.get("rig_chain") is None:
                self.add(location, f"{target} varies, but [scenario.rig_chain] is missing (add the table "
                         "to run the rig-like chain)")
                return False
            return True
        self.add(location, f"{target!r} is not a [scenario] setting; use a scalar key "
                 f"({', '.join(k for k in SCALAR_KEYS if k != 'fmu')}) or plant.NAME, gains.NAME, "
                 "model.NAME, rig_chain.NAME")
        return False

    def values(self, location, name, targets, scaled, spec) -> Optional[Axis]:
        if isinstance(spec, list):
            spec = {"values": spec}
        if not isinstance(spec, dict):
            self.add(location, f"must be a list (a grid), a range {{start, stop, num}} or a distribution "
                     f"{{dist = ...}}, not {_show(spec)}")
            return None
        self.unknown(f"{location}.", spec, sorted(SPEC_KEYS - {"scales"}))
        if "values" in spec:
            values = spec["values"]
            extra = sorted(set(spec) - {"values"})
            if extra:
                self.add(location, f"values cannot be combined with {', '.join(extra)}")
            if not isinstance(values, list):
                self.add(f"{location}.values", f"must be a list, not {_show(values)}")
                return None
            if not values:
                self.add(location, "is an empty grid: give at least one value")
                return None
            numeric = scaled or any(_numeric_target(t) for t in targets)
            checked = []
            for i, v in enumerate(values):
                if numeric:
                    v = self.number(f"{location}[{i}]", v)
                elif not isinstance(v, str):
                    self.add(f"{location}[{i}]", f"must be a string, not {_show(v)}")
                    v = None
                checked.append(v)
            if any(v is None for v in checked):
                return None
            return Axis(name, targets, scaled, values=tuple(checked))
        if "dist" in spec:
            return self.distribution(location, name, targets, scaled, spec)
        if "start" in spec or "stop" in spec or "num" in spec:
            missing = [k for k in ("start", "stop", "num") if k not in spec]
            if missing:
                self.add(location, f"a range needs start, stop and num; missing {', '.join(missing)}")
                return None
            extra = sorted(set(spec) - set(GRID_KEYS))
            if extra:
                self.add(location, f"a range takes start, stop, num, scale, not {', '.join(extra)}")
            start = self.number(f"{location}.start", spec["start"])
            stop = self.number(f"{location}.stop", spec["stop"])
            num = self.number(f"{location}.num", spec["num"], integer=True)
            scale = self.choice(f"{location}.scale", spec.get("scale", "linear"), ("linear", "log"))
            if num is not None and num < 1:
                self.add(f"{location}.num", f"is an empty grid: num must be >= 1, not {num}")
                return None
            if None in (start, stop, num, scale):
                return None
            if scale == "log":
                if start <= 0 or stop <= 0:
                    self.add(location, f"a log range needs start and stop > 0, not {start:g} and {stop:g}")
                    return None
                grid = np.geomspace(start, stop, num)
            else:
                grid = np.linspace(start, stop, num)
            # 12 significant digits: 40, 80, 160 rather than 79.99999999999996
            # (the table's values are the ones run, whatever their digits).
            return Axis(name, targets, scaled, values=tuple(float(f"{v:.12g}") for v in grid))
        self.add(location, "needs values (a list), a range (start, stop, num) or a distribution (dist)")
        return None

    def distribution(self, location, name, targets, scaled, spec) -> Optional[Axis]:
        kind = self.choice(f"{location}.dist", spec["dist"], tuple(DIST_KEYS))
        if kind is None:
            return None
        needed = DIST_KEYS[kind]
        allowed = {"dist", *needed} | ({"low", "high"} if kind != "uniform" else set())
        extra = sorted(set(spec) - allowed)
        if extra:
            self.add(location, f"a {kind} distribution takes {', '.join(sorted(allowed - {'dist'}))}, "
                     f"not {', '.join(extra)}")
        missing = [k for k in needed if k not in spec]
        if missing:
            self.add(location, f"a {kind} distribution needs {', '.join(needed)}; missing {', '.join(missing)}")
            return None
        if not (scaled or all(_numeric_target(t) for t in targets)):
            self.add(location, "a distribution needs a numeric setting")
            return None
        d = {"dist": kind}
        for key in sorted(set(spec) & {"low", "high", "mean", "std", "sigma"}):
            low_open = key in ("std", "sigma")
            d[key] = self.number(f"{location}.{key}", spec[key], 0.0 if low_open else None, low_open=low_open)
        if any(v is None for v in d.values()):
            return None
        low, high = d.get("low"), d.get("high")
        if low is not None and high is not None and not low < high:
            self.add(location, f"bounds reversed or empty: low = {low:g} must be below high = {high:g}")
            return None
        if kind == "lognormal" and high is not None and high <= 0:
            self.add(f"{location}.high", f"a lognormal is > 0: high = {high:g} leaves nothing to draw")
            return None
        return Axis(name, targets, scaled, dist=d)

    def every_run(self, study: Study) -> None:
        """Check each expanded run as the runner will build it (controller, scenario, FMU settings, chain)."""
        from softarm.plants.fmu import FmuPlant

        if not study.axes and study.samples:
            return
        dists = any(a.dist is not None for a in study.axes)
        if dists and study.samples == 0:
            for a in study.axes:
                if a.dist is not None:
                    self.add(f"vary.{a.name}", "is a distribution, but samples = 0: set samples > 0")
            return
        plant = None
        if study.fmu_path is not None:
            try:
                plant = FmuPlant(study.fmu_path)
            except Exception as exc:  # noqa: BLE001 - any FMU trouble is a located problem
                self.add("scenario.fmu", str(exc))
        seen = set()
        for inputs in study.combinations():
            settings = study.settings_for(inputs)
            key = json.dumps(settings, sort_keys=True, default=str)
            if key in seen:
                continue
            seen.add(key)
            where = _where(inputs)
            for message in _run_problems(settings, plant):
                self.add(where, message)
            if len(self.problems) > 200:
                break
        if plant is not None:
            plant.close()


def _where(inputs: Mapping[str, Any]) -> str:
    if not inputs:
        return "scenario"
    return "vary (" + ", ".join(f"{k} = {_fmt(v)}" for k, v in inputs.items()) + ")"


def _fmt(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else repr(v) if isinstance(v, str) else str(v)


def _run_problems(settings: Mapping[str, Any], plant) -> List[str]:
    from softarm.control import make_controller
    from softarm.plants.fmu import PlantConfigError

    problems = []
    scenario = scenario_of(settings)
    problems.extend(str(p) for p in scenario.problems())
    if plant is not None:
        try:
            load = scenario.tip_load_g if isinstance(scenario.tip_load_g, float) else 0.0
            plant.configure(scenario.plant, tip_load_g=load, tip_load_direction=scenario.tip_load_direction)
        except PlantConfigError as exc:
            problems.extend(f"plant: {p}" for p in exc.problems)
    if scenario.controller in ("observer", "adaptive") and plant is not None:
        try:
            make_controller(scenario.controller, _nominal(plant.fmu_path), dt=scenario.dt
                            if isinstance(scenario.dt, float) and scenario.dt > 0 else 1e-3, **scenario.gains)
        except (TypeError, ValueError) as exc:
            problems.append(f"gains: {exc}")
    chain = settings.get("rig_chain")
    if chain is not None:
        problems.extend(f"rig_chain: {p}" for p in chain_problems(chain, settings))
    return problems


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


def _numeric_target(target: str) -> bool:
    head, _, tail = target.partition(".")
    if tail:
        return head in ("plant", "model", "gains") or (head == "rig_chain" and tail != "estimator")
    return SCALAR_KEYS.get(head, (str,))[0] in (float, int)


def _flatten_vary(vary: dict, prefix: str = ""):
    """``{"plant": {"A": [...]}}`` (unquoted dotted keys) and ``{"plant.A": [...]}`` alike."""
    for key, value in vary.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value and not (set(value) & SPEC_KEYS):
            yield from _flatten_vary(value, name + ".")
        else:
            yield name, value


def _show(value) -> str:
    text = repr(value)
    kind = type(value).__name__
    return f"{text[:60]} ({kind})"


_FMU_CACHE: Dict[str, Any] = {}


def _fmu_problem(path: Path) -> Optional[str]:
    if not path.is_file():
        return f"FMU not found: {path}"
    try:
        _fmu_parameters(path)
    except Exception as exc:  # noqa: BLE001 - a bad FMU file is a located problem
        return f"{path.name} is not a readable FMU: {exc}"
    return None


def _fmu_variables(path: Path):
    key = str(path)
    if key not in _FMU_CACHE:
        import fmpy

        md = fmpy.read_model_description(str(path), validate=False)
        _FMU_CACHE[key] = {v.name: v for v in md.modelVariables}
    return _FMU_CACHE[key]


def _fmu_parameters(path: Path) -> Dict[str, Any]:
    return {n: v for n, v in _fmu_variables(path).items()
            if v.causality == "parameter" and v.variability != "constant"}


def _fmu_start_values(path: Path) -> Dict[str, float]:
    values = {}
    for name, v in _fmu_parameters(path).items():
        if v.start is not None:
            try:
                values[name] = float(v.start)
            except ValueError:
                values[name] = v.start
    return values


_NOMINAL: Dict[str, Any] = {}


def _nominal(path: Path):
    from softarm.model import PlantParameters

    key = str(path)
    if key not in _NOMINAL:
        _NOMINAL[key] = PlantParameters.from_fmu(path)
    return _NOMINAL[key]


def _gain_defaults(controller: str) -> Dict[str, Any]:
    """The gains a scale factor multiplies when the study sets none: the controller class's defaults."""
    from softarm.control.registry import gain_names, get

    cls = get(controller).cls
    params = inspect.signature(cls.__init__).parameters
    return {name: params[name].default for name in gain_names(cls)}
