"""Run the plant FMUs (FMI 2 or 3, Co-Simulation) from Python, with log capture.

A missing committed FMU is a test failure, never a skip: ``require_fmu``
asserts that the file exists.
"""

import atexit
import functools
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from softarm.paths import plant_fmu
from softarm.plants import fmi2_logging

__all__ = ["FMICallException", "CoSim", "require_fmu", "unzipped", "model_description",
           "simulate", "binary", "OUTPUTS"]

OUTPUTS = ("q", "qd", "z")
STATUS = ["OK", "Warning", "Discard", "Error", "Fatal", "Pending"]


def require_fmu(version):
    """Path of the committed FMU for FMI ``version``; fails the test if it is missing."""
    path = plant_fmu(version)
    assert path.is_file(), f"committed FMU missing: {path} (build it with scripts/build_fmus.py)"
    return path


# Binary folders: FMI 2 platform names, FMI 3 platform tuples.
PLATFORM_DIRS = {(2, "linux"): "linux64", (2, "windows"): "win64",
                 (3, "linux"): "x86_64-linux", (3, "windows"): "x86_64-windows"}


def binary(version, system, root=None):
    """Relative path (or path under ``root``) of the FMU's binary for ``system``."""
    identifier = model_description(version).coSimulation.modelIdentifier
    suffix = ".so" if system == "linux" else ".dll"
    rel = f"binaries/{PLATFORM_DIRS[version, system]}/{identifier}{suffix}"
    return rel if root is None else Path(root, rel)


_TEMP_DIRS = []


@atexit.register
def _remove_temp_dirs():
    for folder in _TEMP_DIRS:
        shutil.rmtree(folder, ignore_errors=True)


@functools.lru_cache(maxsize=None)
def unzipped(version):
    """Folder holding the extracted committed FMU (extracted once per session)."""
    folder = tempfile.mkdtemp(prefix=f"softarm_fmi{version}_")
    _TEMP_DIRS.append(folder)
    return extract(str(require_fmu(version)), unzipdir=folder)


@functools.lru_cache(maxsize=None)
def model_description(version):
    return read_model_description(str(require_fmu(version)))


class CoSim:
    """One Co-Simulation instance of a plant FMU, addressed by variable names.

    Parameters
    ----------
    version : int
        FMI version, 2 or 3.
    unzipdir : str, optional
        Extracted FMU folder (default: the committed FMU, extracted).
    name : str
        Instance name.
    logging_on : bool
        Passed to instantiate (debug logging); error messages arrive anyway.

    Attributes
    ----------
    messages : list of (str, str)
        (status, message) of every log callback, in order.
    """

    def __init__(self, version, unzipdir=None, name="plant", logging_on=False):
        self.version = version
        self.md = model_description(version)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.messages = []
        unzipdir = unzipdir or unzipped(version)
        common = dict(unzipDirectory=unzipdir, instanceName=name,
                      modelIdentifier=self.md.coSimulation.modelIdentifier)
        if version == 2:
            self.fmu = FMU2Slave(guid=self.md.guid, **common)
            # One process-wide logger behind FMPy's global proxy, routed to this
            # instance's messages (see softarm.plants.fmi2_logging for why).
            self._callbacks, self._log_key = fmi2_logging.callbacks_for(self._log2)
            self.fmu.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        else:
            self.fmu = FMU3Slave(guid=self.md.guid, **common)
            self.fmu.instantiate(loggingOn=logging_on, logMessage=self._log3)
        self.time = 0.0

    def _log2(self, status, message):
        self.messages.append((STATUS[status], message.decode("utf-8", "replace")))

    def _log3(self, env, status, category, message):
        self.messages.append((STATUS[status], message.decode("utf-8", "replace")))

    def errors(self):
        """Text of every Error or Fatal message so far."""
        return [m for s, m in self.messages if s in ("Error", "Fatal")]

    # -- values by name --

    def vr(self, name):
        return self.vars[name].valueReference

    def set(self, values):
        """Set variables from a {name: value} dict (Real, Integer or Boolean)."""
        for name, value in values.items():
            kind = self.vars[name].type
            vr = [self.vr(name)]
            if kind in ("Real", "Float64"):
                (self.fmu.setReal if self.version == 2 else self.fmu.setFloat64)(vr, [float(value)])
            elif kind in ("Integer", "Int32"):
                (self.fmu.setInteger if self.version == 2 else self.fmu.setInt32)(vr, [int(value)])
            elif kind == "Boolean":
                self.fmu.setBoolean(vr, [bool(value)])
            else:
                raise TypeError(f"{name}: unsupported type {kind}")

    def get(self, names):
        vrs = [self.vr(n) for n in names]
        return (self.fmu.getReal if self.version == 2 else self.fmu.getFloat64)(vrs)

    # -- life cycle --

    def initialize(self, start=0.0, stop=None, params=None):
        """Set parameters, then run the initialization of the FMU at ``start``."""
        self.set(params or {})
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start, stopTime=stop)
            self.fmu.enterInitializationMode()
            self.fmu.exitInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start, stopTime=stop)
            self.fmu.exitInitializationMode()
        self.time = start

    def step(self, h):
        self.fmu.doStep(self.time, h)
        self.time += h

    def free(self):
        if self.fmu is not None:
            self.fmu.freeInstance()
            self.fmu = None
            fmi2_logging.release(getattr(self, "_log_key", None))


def simulate(version, t_end, dt, inputs=None, params=None, unzipdir=None):
    """Co-simulate from rest to ``t_end`` with communication step ``dt``.

    ``inputs`` maps input names to constants or callables of t, sampled at each
    communication point (zero-order hold). Returns {"time", "q", "qd", "z"}.
    """
    inputs = inputs or {}
    sim = CoSim(version, unzipdir=unzipdir)
    try:
        sim.initialize(params=params)
        n = int(round(t_end / dt))
        out = np.empty((n + 1, len(OUTPUTS)))
        time = np.arange(n + 1) * dt
        out[0] = sim.get(OUTPUTS)
        for i in range(n):
            t = time[i]
            sim.set({k: (v(t) if callable(v) else v) for k, v in inputs.items()})
            sim.fmu.doStep(t, dt)
            out[i + 1] = sim.get(OUTPUTS)
    finally:
        sim.free()
    return {"time": time, **{name: out[:, j] for j, name in enumerate(OUTPUTS)}}


def sine(amplitude, frequency):
    """u(t) = amplitude*sin(2*pi*frequency*t)."""
    return lambda t: amplitude * math.sin(2.0 * math.pi * frequency * t)
