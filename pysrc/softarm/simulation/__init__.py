"""The one closed loop shared by co-simulation and hardware-in-the-loop.

- :mod:`~softarm.simulation.loop` runs a :class:`~softarm.plants.base.Plant`
  against a :class:`~softarm.control.base.Controller` and a reference;
- :mod:`~softarm.simulation.recorder` collects the rows (in memory and,
  optionally, streamed to a CSV file as the run goes);
- :mod:`~softarm.simulation.metrics` computes RMSE, IAE, maximum error and
  settling time;
- :mod:`~softarm.simulation.results` and :mod:`~softarm.simulation.plots`
  write the result folder (CSV, JSON metadata, PNG/PDF plots).
"""

from softarm.simulation.loop import RunResult, run_loop
from softarm.simulation.metrics import Metrics, compute_metrics
from softarm.simulation.recorder import BASE_COLUMNS, Recorder

__all__ = ["BASE_COLUMNS", "Metrics", "Recorder", "RunResult", "compute_metrics", "run_loop"]
