"""The Dask cluster a study or an identification runs on: embedded or existing, and how it is configured.

:func:`local_cluster` starts the embedded ``LocalCluster`` (processes, one
thread each, :data:`CLUSTER_CONFIG`); :func:`connect` reaches an existing
scheduler; :class:`ClusterMap` evaluates a function over many inputs on a
cluster in one task per worker (SciPy's ``workers=`` for the identification's
global stage).
"""

from __future__ import annotations

import os
from typing import Any, Callable, Iterable, List, Optional

__all__ = ["CLUSTER_CONFIG", "ClusterMap", "connect", "dashboard_link", "local_client", "local_cluster",
           "worker_config_yaml"]

CLUSTER_CONFIG = {
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": 64 * 1024 * 1024,
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.scheduler.work-stealing-interval": "1s",
}
"""Dask configuration of the embedded cluster (scheduler and workers; for
remote workers: :func:`worker_config_yaml`, docs/sweeps.md).

- ``MALLOC_TRIM_THRESHOLD_``: Dask's nanny sets 65536 (memory back to the OS
  early); the loop allocates a tuple per recorded step, and with that setting a
  run took about 16 % longer (5 s runs: 75 ms against 65 ms in one process,
  measured twice). 64 MiB is glibc's own dynamic upper bound.
- ``profile.enabled``: the worker's statistical profiler takes the GIL every
  10 ms to walk the running task's stack; without it 2 workers went from 1.75x
  to 1.85x one serial process (200 runs of 5 s). The dashboard's profile page
  stays empty.
- The intervals: Dask's housekeeping (the 20 ms event-loop tick, monitors,
  work stealing) cost an idle 2-worker cluster 8 % of one core, taken from
  the runs on a 2-core machine; at these intervals 2 % (psutil, 5 s idle)."""


def worker_config_yaml() -> str:
    """:data:`CLUSTER_CONFIG` as a Dask YAML file (``DASK_CONFIG``, ``~/.config/dask/``)."""
    tree: dict = {}
    for dotted, value in CLUSTER_CONFIG.items():
        head, _, leaf = dotted.rpartition(".")
        node = tree
        for part in head.split("."):
            node = node.setdefault(part, {})
        node[leaf] = value
    import yaml  # a dependency of dask

    return yaml.safe_dump(tree, sort_keys=False, default_flow_style=False)


def local_cluster(workers: Optional[int] = None):
    """The embedded ``LocalCluster``: processes, one thread each, :data:`CLUSTER_CONFIG`.

    Parameters
    ----------
    workers : int, optional
        Worker processes (default: one per core).
    """
    import logging

    import dask
    from distributed import LocalCluster

    n = workers or os.cpu_count() or 1
    # A free port for the scheduler's HTTP server (the dashboard when bokeh
    # is installed): the default 8787 may be taken by another cluster.
    with dask.config.set(CLUSTER_CONFIG):
        return LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                            dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)


def local_client(workers: Optional[int]):
    from distributed import Client

    cluster = local_cluster(workers)
    return cluster, Client(cluster)


def dashboard_link(client) -> Optional[str]:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return None
    return client.dashboard_link


def connect(address: str, timeout: float = 10.0):
    """A Client for ``tcp://HOST:PORT`` or a scheduler file."""
    from distributed import Client

    if os.path.isfile(address):
        return Client(scheduler_file=address, timeout=timeout)
    return Client(address, timeout=timeout)


def _apply(func: Callable, items: List[Any]) -> List[Any]:
    return [func(item) for item in items]


class ClusterMap:
    """A map-like callable on a Dask cluster: ``cmap(func, items) == list(map(func, items))``.

    The items are split into one batch per worker (a task costs milliseconds
    of scheduler time); ``func`` is sent to the workers once per distinct
    function object, not with every batch. Results come back in item order,
    so a caller that only sees the list (SciPy's ``differential_evolution``
    with ``workers=``) gets the same numbers as from a serial ``map``.

    Parameters
    ----------
    client : distributed.Client
        The cluster.
    """

    def __init__(self, client):
        self.client = client
        self._func = None
        self._remote = None

    @property
    def workers(self) -> int:
        """Workers of the cluster now."""
        return max(1, len(self.client.scheduler_info().get("workers", {})))

    def __call__(self, func: Callable, items: Iterable[Any]) -> List[Any]:
        items = list(items)
        if not items:
            return []
        if func is not self._func:
            self._func, self._remote = func, self.client.scatter(func, broadcast=True, hash=False)
        n = min(self.workers, len(items))
        bounds = [round(i * len(items) / n) for i in range(n + 1)]
        futures = [self.client.submit(_apply, self._remote, items[a:b], pure=False)
                   for a, b in zip(bounds, bounds[1:])]
        out: List[Any] = []
        for part in self.client.gather(futures):
            out.extend(part)
        return out

    def submit_each(self, func: Callable, items: Iterable[Any]) -> List[Any]:
        """``[func(item) for item in items]``, one task per item (for a few long calls)."""
        futures = [self.client.submit(func, item, pure=False) for item in items]
        return self.client.gather(futures)
