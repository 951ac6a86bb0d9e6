"""Run a study: in-process, on an embedded Dask ``LocalCluster``, or on an existing Dask cluster.

:func:`run_study` is the one entry point (``scripts/sweep.py`` and notebooks
call it). Every run is :func:`execute`: one
:func:`~softarm.experiments.scenario.run_scenario` call with a plant from a
per-worker cache, so a worker extracts the FMU once and reuses its instance
(``FmuPlant(reuse_instance=True)``: reset, not re-instantiate; bitwise the
same results). The executor never changes a result: rows are bitwise equal
between ``serial``, the local cluster and a remote scheduler.

Dask's own facilities do the distribution: the FMU's bytes reach every
worker once through a worker plugin (:class:`FmuShipment`, also for workers
that join later), runs are futures collected with ``as_completed``. A run
that fails (plant error, controller NaN, angle limit) returns a row with its
status and message, so Dask only ever re-runs a task when its worker was
lost (the scheduler's own rescheduling); each row is written once, by the
client, as its future completes.

Output folder (see :mod:`softarm.experiments.results_table`): ``runs.csv``
appended and ``fsync``-ed row by row while the study runs, so an interrupt
or a dead client loses no finished run and ``resume=True`` runs only the
rest.
"""

from __future__ import annotations

import gc
import hashlib
import math
import os
import threading
import time
import uuid
from pathlib import Path
from typing import Any, Dict, Iterable, List, Optional, Tuple, Union

import numpy as np

from softarm.experiments.cluster import dashboard_link, local_client
from softarm.experiments.results_table import ResultsFolder, StudyTable
from softarm.experiments.study import RunSpec, Study, comm_step, rig_config, scenario_of
from softarm.experiments.study_file import load_study

from softarm.experiments.runner import run_scenario
from softarm.experiments.study_rerun import rerun

__all__ = ["FmuShipment", "batches", "execute", "execute_batch", "rerun", "run_study"]

COMPLETED = "completed"
ANGLE_LIMIT = "angle_limit"
INVALID = "invalid"

# -- worker side ---------------------------------------------------------------

_FMU_FILES: Dict[str, str] = {}
"""FMU content hash -> a local file with those bytes (per process)."""
_POOL: Dict[Tuple[str, float], List[Any]] = {}
"""Idle FmuPlant objects per (file, step), shared by the process's threads
(FMU instance reuse: a run borrows one, or builds one when none is idle)."""
_POOL_LOCK = threading.Lock()

try:
    from distributed.diagnostics.plugin import WorkerPlugin as _WorkerPluginBase
except ImportError:  # pragma: no cover - dask is a core dependency
    _WorkerPluginBase = object


class FmuShipment(_WorkerPluginBase):
    """Worker plugin carrying the plant FMU's bytes: written once per worker, at set-up.

    Set-up also prepares the worker for its first run (the run machinery
    imported, one FMU instance per communication step built and started), so
    that cost is paid once per worker before any run, not inside one.

    Parameters
    ----------
    data : bytes
        The FMU file.
    filename : str
        Its name (kept, for messages).
    steps : iterable of float, optional
        Communication steps the study's runs use (an instance is prepared for each).
    """

    def __init__(self, data: bytes, filename: str, steps: Iterable[float] = ()):
        self.data = data
        self.filename = filename
        self.steps = tuple(sorted(set(float(s) for s in steps)))
        self.sha = hashlib.sha256(data).hexdigest()
        self.name = f"softarm-fmu-{self.sha[:16]}"

    def setup(self, worker=None):
        """Write the FMU into the worker's local directory (once), register it, prepare instances."""
        folder = Path(getattr(worker, "local_directory", None) or os.environ.get("TMPDIR", "/tmp"))
        path = folder / f"softarm-{self.sha[:16]}" / self.filename
        if not path.is_file():
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_suffix(".part")
            tmp.write_bytes(self.data)
            os.replace(tmp, path)
        _FMU_FILES[self.sha] = str(path)
        for step in self.steps:
            key = (str(path), step)
            with _POOL_LOCK:
                if _POOL.get(key):
                    continue
            plant = _new_plant(str(path), step)
            plant.start()
            plant.stop()  # kept: the first run resets this instance
            _give_back(key, plant)
        # The worker's own long-lived objects (Dask, tornado: some 70 000) out
        # of the cyclic collector's way: the loop's per-step allocations
        # trigger collections that would walk them (runs about 3 % faster).
        gc.collect()
        gc.freeze()


def _new_plant(fmu_file: str, step: float):
    from softarm.model import PlantParameters
    from softarm.plants.fmu import FmuPlant

    plant = FmuPlant(fmu_file, step_size=step, reuse_instance=True)
    # The controller's nominal model: that FMU's start values, read once.
    plant.nominal_parameters = PlantParameters.from_fmu(fmu_file)
    return plant


def _borrow(fmu_file: str, step: float):
    with _POOL_LOCK:
        idle = _POOL.get((fmu_file, step))
        if idle:
            return idle.pop()
    return _new_plant(fmu_file, step)


def _give_back(key: Tuple[str, float], plant) -> None:
    with _POOL_LOCK:
        _POOL.setdefault(key, []).append(plant)


class _Borrowed:
    """A pooled plant lent to one run: ``close()`` stops it and returns it to the pool."""

    def __init__(self, plant, key: Tuple[str, float]):
        self._plant = plant
        self._key = key
        self.nominal_parameters = plant.nominal_parameters

    def __getattr__(self, name):
        # apply/advance are read after start(): the FMU's bound fast path.
        return getattr(self._plant, name)

    def close(self) -> None:
        plant, self._plant = self._plant, None
        if plant is not None:
            plant.stop()
            _give_back(self._key, plant)


def execute(payload: dict, fmu_sha: str, keep_timeseries: bool = False) -> dict:
    """Run one study run; never raises for a failed simulation.

    Parameters
    ----------
    payload : dict
        :meth:`RunSpec.to_dict` of the run.
    fmu_sha : str
        Content hash of the plant FMU, shipped to this process before.
    keep_timeseries : bool
        Return the recorded time series too.

    Returns
    -------
    dict
        ``{"row": {...}, "data": structured array or None}``; the row has
        every column of the results table.
    """
    from softarm.experiments.scenario import ScenarioError
    from softarm.plants.fmu import PlantConfigError
    from softarm.simulation.loop import INTERRUPTED

    spec = RunSpec(**payload)
    settings = spec.settings
    fmu_file = _FMU_FILES.get(fmu_sha)
    if fmu_file is None:
        raise RuntimeError(f"FMU {fmu_sha[:16]} was not shipped to this worker")
    chain = settings.get("rig_chain")
    step = comm_step(settings)
    scenario = scenario_of(settings, fmu=fmu_file)
    started = time.perf_counter()

    def factory(scn):
        key = (fmu_file, step)
        plant = _borrow(*key)
        try:
            plant.configure(scn.plant, tip_load_g=scn.tip_load_g, tip_load_direction=scn.tip_load_direction)
        except BaseException:
            _give_back(key, plant)
            raise
        if chain is None:
            return _Borrowed(plant, key)
        from softarm.plants.rig_chain import RigChain

        rig = RigChain(_Borrowed(plant, key), rig_config(chain, settings), float(chain["noise_rad"]),
                       seed=spec.seed, record_truth=True)
        rig.nominal_parameters = plant.nominal_parameters
        return rig

    try:
        # report: silent (the study's own progress is the client's).
        result, _, _ = run_scenario(scenario, out_dir=None, plots=False, plant_factory=factory,
                                    report=_silent)
    except (ScenarioError, PlantConfigError, ValueError) as exc:
        row = _row(spec, INVALID, str(exc), None, time.perf_counter() - started, 0)
        return {"row": row, "data": None}
    except Exception as exc:  # noqa: BLE001 - any other failure of one run is its row, the study goes on
        row = _row(spec, "error", f"{type(exc).__name__}: {exc}", None, time.perf_counter() - started, 0)
        return {"row": row, "data": None}
    if result.stop_reason == INTERRUPTED:
        raise KeyboardInterrupt
    status, message, metrics = _assess(result, spec)
    row = _row(spec, status, message, metrics, time.perf_counter() - started, result.steps)
    return {"row": row, "data": result.data if keep_timeseries else None}


def _silent(line: str) -> None:
    """Drop the runner's cost and progress lines."""


def _assess(result, spec: RunSpec):
    """Status, message and metrics of a run (on the true angle when the rig chain hides it)."""
    from softarm.simulation.metrics import compute_metrics

    data = result.data
    q = data["q_true"] if "q_true" in data.dtype.names else data["q"]
    status = result.stop_reason
    message = "" if result.completed else result.message
    if spec.angle_limit is not None and len(q):
        beyond = np.flatnonzero(~(np.abs(q) <= spec.angle_limit))
        if beyond.size:
            first = int(beyond[0])
            status = ANGLE_LIMIT
            message = (f"|q| = {abs(q[first]):.4g} rad beyond the angle limit {spec.angle_limit:g} rad "
                       f"at t = {data['t'][first]:.6g} s")
            data, q = data[:first + 1], q[:first + 1]
    error = data["q_ref"] - q
    if "q_true" in data.dtype.names or status == ANGLE_LIMIT:
        metrics = compute_metrics(data["t"], error, data["q_ref"])
    else:
        metrics = result.metrics
    values = metrics._asdict()
    values["ss_error"] = _steady_state_error(data["t"], error, spec.steady_state_window,
                                             spec.settings.get("duration"))
    return status, message, values


def _steady_state_error(t, error, window: float, duration) -> float:
    """Mean signed error over the final ``window`` seconds (NaN if the run ended before it)."""
    if not len(t) or duration is None or t[-1] < duration - 1e-9:
        return math.nan
    mask = t >= duration - window - 1e-12
    return float(np.mean(error[mask]))


def _row(spec: RunSpec, status, message, metrics, wall_time, steps) -> dict:
    row: Dict[str, Any] = {"run": spec.run, **spec.inputs, "repeat": spec.repeat, "seed": spec.seed,
                           "status": status}
    for name in ("rmse", "iae", "max_abs_error", "settling_time", "ss_error"):
        row[name] = float(metrics[name]) if metrics is not None else math.nan
    row["steps"] = int(steps)
    row["wall_time_s"] = float(wall_time)
    row["message"] = message
    return row


# -- client side ---------------------------------------------------------------


def run_study(study: Union[Study, str, os.PathLike], client=None, out_dir=None, workers: Optional[int] = None,
              serial: bool = False, resume: bool = False, keep_timeseries: bool = False,
              progress=None, plots: bool = True, only: Optional[Iterable[int]] = None) -> StudyTable:
    """Run every run of a study (or the rest of it) and return the table.

    Parameters
    ----------
    study : Study or path
        A loaded study or its TOML file (checked completely first).
    client : distributed.Client, optional
        Run on this Dask cluster (a notebook's own client). Without one, an
        embedded ``LocalCluster`` (processes, one thread each, ``workers``
        of them, the core count by default) is started and closed again;
        ``serial=True`` runs in this process instead.
    out_dir : path-like, optional
        Output folder (``runs.csv`` appended as runs finish, ``summary.json``,
        plots). Without it nothing is written.
    resume : bool
        Keep the rows already in ``out_dir/runs.csv`` and run the rest.
    keep_timeseries : bool
        Also write each run's time series (``timeseries/run_NNNNNN.csv``).
    progress : callable, optional
        ``progress(done, total, failed, rate, eta, final)`` after each run; the
        command line prints it on stderr.
    plots : bool
        Write the plots (needs ``out_dir``).
    only : iterable of int, optional
        Run only these run indices.

    Returns
    -------
    StudyTable
        One row per run, in run order.

    Raises
    ------
    StudyError
        A bad study file, or ``out_dir`` holding another study's results.
    KeyboardInterrupt
        After cancelling what is still running; every finished row is on disk.
    """
    if not isinstance(study, Study):
        study = load_study(study)
    specs = study.runs()
    if only is not None:
        wanted = set(only)
        specs = [s for s in specs if s.run in wanted]
    folder = ResultsFolder(out_dir, study, resume=resume) if out_dir is not None else None
    done = folder.done_runs() if folder is not None else {}
    pending = [s for s in specs if s.run not in done]
    rows: Dict[int, dict] = {r: row for r, row in done.items() if only is None or r in set(only)}
    data = Path(study.fmu_path).read_bytes()
    shipment = FmuShipment(data, Path(study.fmu_path).name, steps={comm_step(s.settings) for s in pending})
    started = time.perf_counter()
    failed = sum(1 for r in rows.values() if r["status"] != COMPLETED)
    total = len(specs)
    counter = {"n": 0}
    clock = {"runs": started}

    def finished(result):
        row = result["row"]
        if row["run"] in rows:  # a run reported twice (cannot happen with futures; never write it twice)
            return
        rows[row["run"]] = row
        if folder is not None:
            folder.append(row)
            if keep_timeseries and result.get("data") is not None:
                folder.write_timeseries(row["run"], result["data"])
        nonlocal failed
        failed += row["status"] != COMPLETED
        counter["n"] += 1
        if progress is not None:
            elapsed = time.perf_counter() - clock["runs"]
            rate = counter["n"] / elapsed if elapsed > 0 else math.nan
            left = len(pending) - counter["n"]
            progress(len(rows), total, failed, rate, left / rate if rate > 0 else math.nan, False)

    executor, n_workers, lost = "serial", 1, []
    own_cluster = None
    try:
        if (serial and client is None) or not pending:
            _FMU_FILES[shipment.sha] = str(study.fmu_path)
            for spec in pending:
                finished(execute(spec.to_dict(), shipment.sha, keep_timeseries))
        else:
            if client is None:
                own_cluster, client = local_client(workers)
                executor = "local"
            else:
                executor = str(getattr(client.scheduler, "address", "remote"))
            n_workers = len(client.scheduler_info().get("workers", {}))
            # Returns once every worker has the FMU and its instances ready:
            # the rate counts runs, not worker set-up.
            client.register_plugin(shipment, name=shipment.name)
            clock["runs"] = time.perf_counter()
            if progress is not None and getattr(progress, "dashboard", None) is not None:
                progress.dashboard(dashboard_link(client))
            lost = _run_on_dask(client, shipment, pending, keep_timeseries, finished)
    finally:
        if own_cluster is not None:
            client.close()
            own_cluster.close()
    wall = time.perf_counter() - started
    running = time.perf_counter() - clock["runs"]
    table = StudyTable(study, [rows[r] for r in sorted(rows)], executor=executor, workers=n_workers,
                       wall_time_s=wall, executed=counter["n"], lost=lost, running_time_s=running)
    if progress is not None:
        rate = counter["n"] / running if running > 0 else math.nan
        progress(len(rows), total, failed, rate, 0.0, True)
    if folder is not None:
        folder.finish(table, plots=plots)
    return table


def execute_batch(payloads: List[dict], fmu_sha: str, keep_timeseries: bool = False) -> List[dict]:
    """:func:`execute` for several runs in turn, in one task (see :func:`batches`)."""
    return [execute(payload, fmu_sha, keep_timeseries) for payload in payloads]


BATCH_SHARE = 4
"""Guided batching: a batch takes 1/(BATCH_SHARE x workers) of the runs still unsubmitted."""
BATCH_MAX_STEPS = 1_000_000
"""At most this many loop steps in one batch (about 6 s of work at 1 kHz): bounds
what a dead worker or an interrupt costs, and keeps the progress line moving."""


def batches(specs: List[RunSpec], workers: int) -> List[List[RunSpec]]:
    """Split runs into tasks: large batches first, single runs at the end (guided self-scheduling).

    A task costs the scheduler and the client a few milliseconds of CPU, which
    on a small machine is taken from the workers: one task per 5 s run cost
    about 12 % of a 2-core machine (measured in the client's process with
    psutil). Batches shrink towards the end, so the last tasks are single runs
    and no worker idles long while another finishes.

    Parameters
    ----------
    specs : list of RunSpec
        The runs, in submission order.
    workers : int
        Workers of the cluster now.

    Returns
    -------
    list of list of RunSpec
        The same runs, in the same order, grouped.
    """
    out: List[List[RunSpec]] = []
    share = BATCH_SHARE * max(1, workers)
    i = 0
    while i < len(specs):
        settings = specs[i].settings
        steps = max(1, round((settings.get("duration") or 20.0) / (settings.get("dt") or 1e-3)))
        size = max(1, min(math.ceil((len(specs) - i) / share), BATCH_MAX_STEPS // steps))
        out.append(specs[i:i + size])
        i += size
    return out


def _run_on_dask(client, shipment: FmuShipment, pending: List[RunSpec], keep_timeseries: bool, finished):
    from distributed import as_completed

    token = uuid.uuid4().hex[:8]
    workers = len(client.scheduler_info().get("workers", {}))
    groups = {}
    futures = []
    for group in batches(pending, workers):
        key = f"softarm-runs-{group[0].run}-{group[-1].run}-{token}"
        futures.append(client.submit(execute_batch, [spec.to_dict() for spec in group], shipment.sha,
                                     keep_timeseries, key=key, pure=False, retries=0))
        groups[key] = [spec.run for spec in group]
    lost = []
    try:
        for future in as_completed(futures):
            try:
                results = future.result()
            except Exception as exc:  # noqa: BLE001 - a lost task (KilledWorker) is reported, not written
                lost.extend({"run": run, "key": future.key, "error": f"{type(exc).__name__}: {exc}"}
                            for run in groups[future.key])
                continue
            finally:
                future.release()
            for result in results:
                finished(result)
    except BaseException:
        client.cancel(futures)
        raise
    return lost
