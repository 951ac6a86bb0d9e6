"""Reading a study file: TOML in, every problem listed with its location, or a :class:`~softarm.experiments.study.Study`.

:func:`load_study` (and :func:`parse_study` for text) checks everything
before anything runs: keys, types, every varied name against the FMU's
parameters and the controllers' gains, grids and bounds, parameter files,
and every expanded run as a :class:`~softarm.experiments.scenario.Scenario`.
docs/sweeps.md has the format.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Union

import numpy as np

from softarm.errors import Problem, ProblemsError
from softarm.experiments.study import (CHAIN_KEYS, DIST_KEYS, FILE_KEYS, GRID_KEYS, SCALAR_KEYS, SPEC_KEYS,
                                       TABLE_KEYS, TOP_KEYS, Axis, Study, StudyError, chain_problems,
                                       fmu_nominal, fmu_parameters, fmu_problem, scenario_of)
from softarm.tomlcompat import tomllib

__all__ = ["StudyChecker", "load_study", "parse_study"]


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
    checker = StudyChecker(source, problems)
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


class StudyChecker:
    """Checks a parsed study file section by section; every problem goes to ``problems``."""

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
            problem = fmu_problem(fmu_path)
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
        params = fmu_parameters(fmu_path)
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
            make_controller(scenario.controller, fmu_nominal(plant.fmu_path), dt=scenario.dt
                            if isinstance(scenario.dt, float) and scenario.dt > 0 else 1e-3, **scenario.gains)
        except (TypeError, ValueError) as exc:
            problems.append(f"gains: {exc}")
    chain = settings.get("rig_chain")
    if chain is not None:
        problems.extend(f"rig_chain: {p}" for p in chain_problems(chain, settings))
    return problems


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
