"""Serialized FMU states of the committed FMUs, taken apart and mutated.

The layout is the one documented in ``runtime/snapshot.h``; :class:`State`
finds every field's offset so that a test can change one value and
recompute the FNV-1a checksum (a crafted buffer that passes the checksum).
:func:`outcome` restores a buffer into a fresh Co-Simulation instance and,
when it is accepted, takes one 1 ms step from the restored time.
"""

from __future__ import annotations

import json
import math
import os
import struct
from dataclasses import dataclass

from softarm.exporter.solver_settings import solver_settings
from support.fmu_harness.cosim import CoSim, FMICallException

FNV_OFFSET, FNV_PRIME = 14695981039346656037, 1099511628211
MODES = {"instantiated": 1, "initialization": 2, "event": 4, "continuous-time": 8, "step": 16,
         "terminated": 32, "error": 64, "fatal": 128}


def fnv1a(data: bytes) -> int:
    h = FNV_OFFSET
    for byte in data:
        h = ((h ^ byte) * FNV_PRIME) & 0xFFFFFFFFFFFFFFFF
    return h


@dataclass
class State:
    """A serialized state and the offsets of its fields."""

    data: bytes
    offsets: dict  # field name -> (offset, struct format)

    @classmethod
    def parse(cls, data: bytes, sim: CoSim) -> "State":
        at = 16 + 4 + 4
        token_length, = struct.unpack_from("<I", data, at)
        at += 4 + token_length
        nx, nu, np_, ns = struct.unpack_from("<4I", data, at)
        at += 16
        offsets = {}
        for name in ("interface", "mode", "x_from_parameters", "stop_time_defined"):
            offsets[name] = (at, "<i")
            at += 4
        for name in ("time", "start_time", "stop_time", "h", "err_old"):
            offsets[name] = (at, "<d")
            at += 8
        names = value_names(sim)
        assert len(names) == nx + nu + np_ + ns
        for name in names:
            offsets[name] = (at, "<d")
            at += 8
        assert at + 8 == len(data), "layout of snapshot.h not matched"
        return cls(data, offsets)

    def get(self, field):
        offset, fmt = self.offsets[field]
        return struct.unpack_from(fmt, self.data, offset)[0]

    def with_value(self, field, value, checksum=True) -> bytes:
        """The bytes with one field replaced (and the checksum recomputed)."""
        offset, fmt = self.offsets[field]
        data = bytearray(self.data)
        struct.pack_into(fmt, data, offset, value)
        if checksum:
            struct.pack_into("<Q", data, len(data) - 8, fnv1a(bytes(data[:-8])))
        return bytes(data)


def value_names(sim: CoSim) -> list[str]:
    """Names of x, u, p, settings in the order the runtime stores them
    (each group in name order, as the exporter numbers them; settings in
    SolverSetting enum order)."""
    md = sim.md
    states = sorted(v.name for v in md.modelVariables
                    if v.causality == "local" and v.name.startswith(("segment.", "hysteresis.")))
    inputs = sorted(v.name for v in md.modelVariables if v.causality == "input")
    params = sorted(v.name for v in md.modelVariables
                    if v.causality == "parameter" and not v.name.startswith("solver."))
    return states + inputs + params + [s.name for s in solver_settings()]


def reference_state(version, steps=50, h=0.01):
    """A serialized state after ``steps`` Co-Simulation steps with u = 1e-3."""
    sim = CoSim(version)
    try:
        sim.initialize()
        sim.set({"u": 1e-3})
        for _ in range(steps):
            sim.step(h)
        fmu = sim.fmu
        state = fmu.getFMUstate() if version == 2 else fmu.getFMUState()
        data = bytes(fmu.serializeFMUstate(state) if version == 2 else fmu.serializeFMUState(state))
        (fmu.freeFMUstate if version == 2 else fmu.freeFMUState)(state)
        return State.parse(data, sim), sim.time
    finally:
        sim.free()


def outcome(version, data: bytes) -> tuple[str, list[str]]:
    """``("rejected", errors)``, or ``("stepped", [])`` / ``("step-error", errors)``
    after restoring and stepping 1 ms, or ``("restore-error", errors)``.

    With ``SOFTARM_FUZZ_LOG`` set, each outcome is appended to that file (one
    JSON line), for the figures of a long run."""
    result = _outcome(version, data)
    log = os.environ.get("SOFTARM_FUZZ_LOG")
    if log:
        with open(log, "a", encoding="utf-8") as handle:
            handle.write(json.dumps({"version": version, "size": len(data),
                                     "result": result[0]}) + "\n")
    return result


def _outcome(version, data: bytes) -> tuple[str, list[str]]:
    sim = CoSim(version)
    try:
        sim.initialize()
        fmu = sim.fmu
        try:
            state = fmu.deSerializeFMUstate(data) if version == 2 else fmu.deserializeFMUState(data)
        except FMICallException:
            return "rejected", sim.errors()
        try:
            (fmu.setFMUstate if version == 2 else fmu.setFMUState)(state)
        except FMICallException:
            return "restore-error", sim.errors()
        finally:
            (fmu.freeFMUstate if version == 2 else fmu.freeFMUState)(state)
        t = fmu.getReal([0])[0] if version == 2 else fmu.getFloat64([0])[0]
        try:
            fmu.doStep(t, 1e-3)
        except FMICallException:
            return "step-error", sim.errors()
        after = fmu.getReal([0])[0] if version == 2 else fmu.getFloat64([0])[0]
        values = sim.get(["q", "qd", "z"])
        assert after == t + 1e-3, (t, after)  # the step integrated: time moved
        assert all(math.isfinite(v) for v in values), values
        return "stepped", []
    finally:
        sim.free()
