"""Reference results beside an FMU, in the style of the FMI cross-check.

``<id>_in.csv`` holds the inputs (a step of the bending moment from rest,
then a sinusoid on top of it), ``<id>_ref.csv`` the outputs of a
Co-Simulation run of the FMU with FMPy (time first, modelDescription names),
``<id>_ref.opt`` the run's StartTime, StopTime, StepSize and RelTol.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

__all__ = ["input_signal", "read_csv", "reference_files", "SINE_AMPLITUDE", "SINE_FREQUENCY", "SINE_START",
           "START_TIME", "STEP_MOMENT", "STEP_SIZE", "STOP_TIME"]

START_TIME = 0.0
STOP_TIME = 20.0
STEP_SIZE = 0.01
STEP_MOMENT = 1e-3
"""Bending moment applied from t = 0 [N m] (the open-loop test of the issue)."""
SINE_AMPLITUDE = 5e-4
SINE_FREQUENCY = 0.5
SINE_START = 10.0


def input_signal(time: np.ndarray, input_names: list[str]) -> np.ndarray:
    """The inputs at ``time`` as a structured array (``time`` + every input).

    ``u`` is a step of :data:`STEP_MOMENT` at t = 0 plus, from
    :data:`SINE_START`, a sinusoid; every other input is 0.
    """
    columns = [("time", float)] + [(name, float) for name in input_names]
    table = np.zeros(len(time), dtype=columns)
    table["time"] = time
    if "u" in input_names:
        phase = 2.0 * math.pi * SINE_FREQUENCY * np.clip(time - SINE_START, 0.0, None)
        table["u"] = STEP_MOMENT + SINE_AMPLITUDE * np.sin(phase)
    return table


def _grid() -> np.ndarray:
    count = int(round((STOP_TIME - START_TIME) / STEP_SIZE))
    return START_TIME + STEP_SIZE * np.arange(count + 1)


def _csv(table: np.ndarray) -> bytes:
    names = table.dtype.names
    lines = [",".join(f'"{n}"' for n in names)]
    for row in table:
        lines.append(",".join(repr(float(row[n])) for n in names))
    return ("\n".join(lines) + "\n").encode()


def reference_files(fmu_path: Path, rel_tol: float) -> dict[str, bytes]:
    """Simulate the FMU (Co-Simulation, FMPy) and return the three files.

    Parameters
    ----------
    fmu_path : path-like
        The FMU; its model identifier names the files.
    rel_tol : float
        The FMU's default ``solver.relTol``, recorded as RelTol.

    Returns
    -------
    dict
        ``{"<id>_in.csv": ..., "<id>_ref.csv": ..., "<id>_ref.opt": ...}``.
    """
    from fmpy import read_model_description, simulate_fmu

    description = read_model_description(str(fmu_path))
    identifier = description.coSimulation.modelIdentifier
    inputs = sorted(v.name for v in description.modelVariables if v.causality == "input")
    outputs = sorted(v.name for v in description.modelVariables if v.causality == "output")
    signal = input_signal(_grid(), inputs)
    result = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", start_time=START_TIME,
                          stop_time=STOP_TIME, output_interval=STEP_SIZE, input=signal,
                          output=outputs)
    options = (f"StartTime, {START_TIME!r}\nStopTime, {STOP_TIME!r}\n"
               f"StepSize, {STEP_SIZE!r}\nRelTol, {rel_tol!r}\n")
    return {f"{identifier}_in.csv": _csv(signal),
            f"{identifier}_ref.csv": _csv(result),
            f"{identifier}_ref.opt": options.encode()}


def read_csv(content: bytes) -> tuple[list[str], np.ndarray]:
    """Column names and values of a reference CSV."""
    lines = content.decode().splitlines()
    names = [n.strip('"') for n in lines[0].split(",")]
    values = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    return names, values
