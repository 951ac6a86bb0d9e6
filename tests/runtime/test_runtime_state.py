"""FMU state of the FMI runtime: get/set/free, serialize/deserialize.

A restored state must continue the trajectory bit for bit (including the
integrator's step size), and foreign or damaged bytes must be rejected with a
message, never read.
"""

import struct

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from support.runtime_fixture.fixture_fmu import (TOKEN, LogCollector, do_step, fmu2, fmu3,  # noqa: F401
                                         get_real, initialize, instantiate, set_values)


@pytest.fixture(params=["fmu2", "fmu3"])
def fmu(request):
    return request.getfixturevalue(request.param)


def get_state(inst):
    return inst.getFMUstate() if inst.fmi_version == 2 else inst.getFMUState()


def set_state(inst, state):
    (inst.setFMUstate if inst.fmi_version == 2 else inst.setFMUState)(state)


def free_state(inst, state):
    (inst.freeFMUstate if inst.fmi_version == 2 else inst.freeFMUState)(state)


def serialize(inst, state) -> bytes:
    return bytes(inst.serializeFMUstate(state) if inst.fmi_version == 2
                 else inst.serializeFMUState(state))


def deserialize(inst, data: bytes):
    return (inst.deSerializeFMUstate(data) if inst.fmi_version == 2
            else inst.deserializeFMUState(data))


def trajectory(inst, t0, n, h=0.05, inputs=None):
    """Outputs after each of n steps; inputs[i] is F during step i."""
    rows = []
    for i in range(n):
        if inputs is not None:
            set_values(inst, {"F": inputs[i]})
        do_step(inst, t0 + i * h, h)
        rows.append(get_real(inst, "time", "s", "v", "w", "y_v"))
    return np.array(rows)


INPUTS = np.sin(np.arange(40) * 0.7)  # a rough input so that the step size varies


def started(fmu, log=None, steps=20):
    inst = instantiate(fmu, log=log)
    initialize(inst, {"F": 0.3, "solver.relTol": 1e-7})
    trajectory(inst, 0.0, steps, inputs=INPUTS[:steps])
    return inst


def test_set_state_repeats_the_trajectory_bit_for_bit(fmu):
    inst = started(fmu)
    state = get_state(inst)
    first = trajectory(inst, 1.0, 20, inputs=INPUTS[20:])
    set_state(inst, state)
    again = trajectory(inst, 1.0, 20, inputs=INPUTS[20:])
    assert np.array_equal(first, again)
    free_state(inst, state)
    inst.freeInstance()


def test_serialized_state_continues_bit_for_bit_in_another_instance(fmu):
    inst = started(fmu)
    data = serialize(inst, get_state(inst))
    first = trajectory(inst, 1.0, 20, inputs=INPUTS[20:])

    other = instantiate(fmu, instance_name="other")
    initialize(other, {"F": -1.0, "k": 2.0})  # different parameters: all are restored
    state = deserialize(other, data)
    set_state(other, state)
    again = trajectory(other, 1.0, 20, inputs=INPUTS[20:])
    assert np.array_equal(first, again)
    free_state(other, state)
    other.freeInstance()
    inst.freeInstance()


def test_restored_state_keeps_the_integrator_step_size(fmu):
    # The step size carried between doSteps is part of the state: a fresh
    # instance that reaches the same x by other means but starts with the
    # automatic initial step takes different steps, so its results differ in
    # the last bits, while the restored one does not.
    inst = started(fmu)
    state = get_state(inst)
    x = get_real(inst, "s", "v")
    reference = trajectory(inst, 1.0, 5, inputs=INPUTS[20:])

    cold = instantiate(fmu, instance_name="cold")
    initialize(cold, {"F": 0.3, "solver.relTol": 1e-7, "s0": x[0], "v0": x[1]}, start_time=1.0)
    cold_rows = trajectory(cold, 1.0, 5, inputs=INPUTS[20:])
    assert not np.array_equal(reference[:, 1:3], cold_rows[:, 1:3])
    assert np.allclose(reference[:, 1:3], cold_rows[:, 1:3], atol=1e-5)

    set_state(inst, state)
    assert np.array_equal(reference, trajectory(inst, 1.0, 5, inputs=INPUTS[20:]))
    free_state(inst, state)
    cold.freeInstance()
    inst.freeInstance()


def test_state_restores_parameters_inputs_and_mode(fmu):
    inst = instantiate(fmu)
    set_values(inst, {"k": 9.0, "F": 0.5})
    state = get_state(inst)  # taken in instantiated mode
    initialize(inst, {"k": 1.0, "F": 0.0})
    do_step(inst, 0.0, 1.0)
    set_state(inst, state)
    # Back in instantiated mode with k = 9, F = 0.5: initialization works again.
    initialize(inst)
    assert get_real(inst, "k", "F", "time") == [9.0, 0.5, 0.0]
    free_state(inst, state)
    inst.freeInstance()


def test_get_state_overwrites_an_existing_state(fmu):
    inst = started(fmu)
    state = get_state(inst)
    do_step(inst, 1.0, 0.5)
    s_later = get_real(inst, "s")
    fn = inst.fmi2GetFMUstate if inst.fmi_version == 2 else inst.fmi3GetFMUState
    from ctypes import byref
    fn(inst.component, byref(state))  # reuse the same object
    do_step(inst, 1.5, 0.5)
    set_state(inst, state)
    assert get_real(inst, "s") == s_later and get_real(inst, "time") == [1.5]
    free_state(inst, state)
    inst.freeInstance()


def test_serialized_size_is_constant_and_layout_is_versioned(fmu):
    inst = started(fmu)
    a = serialize(inst, get_state(inst))
    do_step(inst, 1.0, 0.1)
    b = serialize(inst, get_state(inst))
    assert len(a) == len(b)
    # Header written by snapshot.c: 16-byte magic, format version 1, byte
    # order mark, token length and the model token.
    assert a[:16] == b"SoftArmFMUState\0"
    version, mark, length = struct.unpack_from("=III", a, 16)
    assert (version, mark, length) == (1, 0x01020304, len(TOKEN))
    assert a[28:28 + length].decode() == TOKEN
    inst.freeInstance()


def rejected(fmu, data: bytes) -> str:
    """Deserialize bad bytes; return the log text of the (required) error."""
    log = LogCollector()
    inst = started(fmu, log=log, steps=1)
    with pytest.raises(FMICallException):
        deserialize(inst, data)
    inst.freeInstance()
    return log.text()


def good_bytes(fmu) -> bytes:
    inst = started(fmu, steps=3)
    data = serialize(inst, get_state(inst))
    inst.freeInstance()
    return data


def test_garbage_is_rejected(fmu):
    rng = np.random.default_rng(1)
    text = rejected(fmu, rng.bytes(len(good_bytes(fmu))))
    assert "not a serialized SoftArm FMU state" in text


def test_truncated_or_empty_bytes_are_rejected(fmu):
    data = good_bytes(fmu)
    assert "too few" in rejected(fmu, data[:10])
    assert "bytes given, a state of this model has" in rejected(fmu, data[:-1])


def test_corrupted_byte_fails_the_checksum(fmu):
    data = bytearray(good_bytes(fmu))
    data[-20] ^= 0x01  # inside the values
    assert "checksum does not match" in rejected(fmu, bytes(data))


def test_state_of_another_model_is_rejected(fmu):
    data = bytearray(good_bytes(fmu))
    data[29] = ord("0") if data[29] != ord("0") else ord("1")  # change the token
    assert "belongs to another model" in rejected(fmu, bytes(data))


def test_other_format_version_is_rejected(fmu):
    data = bytearray(good_bytes(fmu))
    struct.pack_into("=I", data, 16, 99)
    assert "format version 99" in rejected(fmu, bytes(data))


def test_model_exchange_state_is_rejected_by_co_simulation(fmu):
    me = instantiate(fmu, kind="me")
    initialize(me)
    data = serialize(me, get_state(me))
    me.freeInstance()
    assert "the state is from a Model Exchange instance" in rejected(fmu, data)


def test_set_state_from_the_error_mode_recovers(fmu):
    log = LogCollector()
    inst = started(fmu, log=log)
    state = get_state(inst)
    expected = trajectory(inst, 1.0, 3)
    set_state(inst, state)
    with pytest.raises(FMICallException):
        do_step(inst, 1.0, -1.0)  # error mode
    set_state(inst, state)
    assert np.array_equal(trajectory(inst, 1.0, 3), expected)
    free_state(inst, state)
    inst.freeInstance()
