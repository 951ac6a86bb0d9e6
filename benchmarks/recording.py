#!/usr/bin/env python3
"""What recording costs the closed loop, in simulated seconds per wall-clock second.

The observer-based controller at 1 kHz on the sine of eq. (37), against the
committed FMI 2.0 plant, recorded three ways:

- ``memory``: rows kept in memory only (library use, sweeps);
- ``streamed``: :class:`~softarm.simulation.recorder.StreamedRecorder`, what
  ``softarm-cosimulate`` uses: the CSV is written by another process;
- ``in_loop_csv``: :class:`~softarm.simulation.recorder.Recorder` with
  ``stream_path``, formatting and writing the CSV in the loop's own thread
  (how the command line streamed before).

Prints each rate (best of ``--repeat`` runs of ``--duration`` simulated
seconds, to filter out other processes) and ``streamed / memory``
(``--json``: one JSON object).
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "pysrc"))

from softarm import FmuPlant, ObserverBasedController, SineReference, nominal_parameters, plant_fmu, run_loop  # noqa: E402
from softarm.simulation.recorder import BASE_COLUMNS, Recorder, StreamedRecorder  # noqa: E402


def rate(kind: str, duration: float, folder: Path) -> float:
    """Simulated seconds per wall second of one run recorded as ``kind``."""
    controller = ObserverBasedController(nominal_parameters(), dt=1e-3)
    with FmuPlant(plant_fmu(2), step_size=1e-3) as plant:
        columns = BASE_COLUMNS + tuple(plant.extra_columns)
        recorder = {"memory": lambda: Recorder(columns),
                    "streamed": lambda: StreamedRecorder(columns, folder / "streamed.csv"),
                    "in_loop_csv": lambda: Recorder(columns, stream_path=folder / "in_loop.csv",
                                                    flush_rows=1000)}[kind]()
        started = time.perf_counter()
        result = run_loop(plant, controller, SineReference(), duration, recorder=recorder)
        wall = time.perf_counter() - started
    assert result.completed, result.message
    return duration / wall


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    parser.add_argument("--repeat", type=int, default=5, help="runs per figure; the best is kept (default 5)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    figures = {}
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("memory", "streamed", "in_loop_csv"):
            figures[f"{kind}_sim_s_per_s"] = max(rate(kind, args.duration, Path(tmp)) for _ in range(args.repeat))
    figures["streamed_over_memory"] = figures["streamed_sim_s_per_s"] / figures["memory_sim_s_per_s"]
    figures["in_loop_csv_over_memory"] = figures["in_loop_csv_sim_s_per_s"] / figures["memory_sim_s_per_s"]
    if args.json:
        print(json.dumps(figures))
    else:
        for name, value in figures.items():
            print(f"{name:28s} {value:8.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
