"""DeserializeFMUState checks every restored value as initialization does.

Three kinds of bad buffers, starting from a real state (50 steps of 10 ms
with u = 1e-3): every truncation, single bit flips (the FNV-1a checksum
detects any change of one byte: each step of it is a bijection of the hash
state), and crafted buffers with one field changed and the checksum
recomputed. For the crafted ones the expected outcome comes from an oracle
written here from the rules (finite times, states and inputs; integrator
memory that the solver can leave; the mode and flags of a Co-Simulation
instance; parameters and settings that a fresh instance accepts at
initialization). Accepted buffers must then take a 1 ms step that moves the
time and leaves finite outputs, or fail it with an error; never hang.

The corpus ``data/deserialize_corpus.json`` keeps the cases found while
writing this (recipes, not bytes: the token changes with every build).
Longer run: ``SOFTARM_FUZZ_EXAMPLES=20000 pytest tests/fmu/test_fmu_deserialize_fuzz.py``.
"""

import functools
import json
import math
import os
import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from deserialize_fuzz import MODES, outcome, reference_state
from support.fmu_harness.cosim import CoSim, FMICallException

VERSIONS = [2, 3]
CORPUS = Path(__file__).parent / "data" / "deserialize_corpus.json"
EXAMPLES = int(os.environ.get("SOFTARM_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize="SOFTARM_FUZZ_EXAMPLES" not in
                os.environ, suppress_health_check=[HealthCheck.too_slow])
CS_MODES = {MODES[m] for m in ("instantiated", "initialization", "event", "step", "terminated")}
INT_FIELDS = ("interface", "mode", "x_from_parameters", "stop_time_defined")


@functools.lru_cache(maxsize=None)
def state(version):
    return reference_state(version)[0]


@functools.lru_cache(maxsize=None)
def initializes(version, name, value):
    """Whether a fresh instance accepts ``name = value`` at initialization."""
    sim = CoSim(version)
    try:
        kind = sim.vars[name].type
        if kind in ("Integer", "Int32") and value != math.floor(value):
            return False
        if kind == "Boolean" and value not in (0.0, 1.0):
            return False
        if kind in ("Integer", "Int32") and not -2**31 <= value < 2**31:
            return False
        sim.initialize(params={name: value})
        return True
    except FMICallException:
        return False
    finally:
        sim.free()


def expected_valid(version, field, value):
    """The oracle: is a state with ``field = value`` one the FMU may restore?"""
    s = state(version)
    if field == "interface":
        return value == 1  # the instances here are Co-Simulation
    if field == "mode":
        return value in CS_MODES and (value in (1, 2)) == bool(s.get("x_from_parameters"))
    if field == "x_from_parameters":
        return value == int(s.get("mode") in (1, 2))
    if field == "stop_time_defined":
        return value in (0, 1) and (value == 0 or s.get("stop_time") >= s.get("start_time"))
    if field in ("time", "start_time", "stop_time"):
        return math.isfinite(value)
    if field == "h":
        return value == 0.0 or (math.isfinite(value) and value > 0.0)
    if field == "err_old":
        return 1e-4 <= value <= 1.0
    if field.startswith(("segment.", "hysteresis.")) or field in ("u", "tau_ext", "F_tip_x",
                                                                    "F_tip_y"):
        return math.isfinite(value)
    return math.isfinite(value) and initializes(version, field, value)


def check(version, field, value):
    data = state(version).with_value(field, value)
    result, errors = outcome(version, data)
    if expected_valid(version, field, value):
        assert result in ("stepped", "step-error"), (field, value, result, errors)
        if result == "step-error":  # a clean failure names the time it happened at
            assert any("DoStep" in e for e in errors), errors
    else:
        assert result == "rejected", (field, value, result)
        assert errors[-1].startswith("DeserializeFMUState: ") and "state rejected" in errors[-1]
    return result


@pytest.mark.parametrize("version", VERSIONS)
def test_the_unchanged_state_restores_and_steps(version):
    assert outcome(version, state(version).data) == ("stepped", [])


@pytest.mark.parametrize("version", VERSIONS)
def test_every_truncation_is_rejected(version):
    data = state(version).data
    results = {n: outcome(version, data[:n])[0] for n in range(len(data))}
    assert set(results.values()) == {"rejected"}


@pytest.mark.parametrize("version", VERSIONS)
@FUZZ
@given(data=st.data())
def test_bit_flips_are_rejected(version, data):
    buffer = state(version).data
    bit = data.draw(st.integers(0, 8 * len(buffer) - 1))
    flipped = bytearray(buffer)
    flipped[bit // 8] ^= 1 << (bit % 8)
    assert outcome(version, bytes(flipped))[0] == "rejected", bit


SPECIAL = [math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-300, -1e-300, 5e-324, 1e300, -1e300,
           1.5, -1.0, 1e-17, 2.0**31 - 1, 1e7]


def _value(field):
    if field in INT_FIELDS:
        return st.sampled_from([-1, 0, 1, 2, 3, 4, 8, 16, 32, 64, 128, 2**31 - 1, -2**31]) | \
            st.integers(-2**31, 2**31 - 1)
    return st.sampled_from(SPECIAL) | st.floats(allow_nan=True, allow_infinity=True) | \
        st.floats(-10.0, 10.0)


@pytest.mark.parametrize("version", VERSIONS)
@FUZZ
@given(data=st.data())
def test_crafted_buffers_with_valid_checksums(version, data):
    field = data.draw(st.sampled_from(sorted(state(version).offsets)))
    value = data.draw(_value(field))
    check(version, field, value)


def corpus():
    return json.loads(CORPUS.read_text())["cases"]


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("case", corpus(), ids=lambda c: c["id"])
def test_corpus(version, case):
    s = state(version)
    if case["kind"] == "truncate":
        data = s.data[:case["length"]]
    elif case["kind"] == "append":
        data = s.data + bytes(case["bytes"])
    elif case["kind"] == "flip":
        flipped = bytearray(s.data)
        bit = case["bit"] % (8 * len(s.data))
        flipped[bit // 8] ^= 1 << (bit % 8)
        data = bytes(flipped)
    else:
        value = case["value"]
        value = float(value) if isinstance(value, str) else value
        data = s.with_value(case["field"], value, checksum=case.get("checksum", True))
    result, errors = outcome(version, data)
    assert result in case["expect"], (result, errors)
    if "message" in case:
        assert any(case["message"] in e for e in errors), errors
    if case["kind"] == "set" and case.get("checksum", True):
        check(version, case["field"], value)  # the oracle agrees


@pytest.mark.slow
def test_c_mutation_fuzzer_under_sanitizers(tmp_path):
    """deserialize_fuzz.c linked with the runtime and the committed FMI 2
    FMU's own sources, built with AddressSanitizer and UBSan: 20 000 random
    truncations, bit flips and crafted buffers (checksum recomputed); every
    one rejected, or restored and stepped, or failed cleanly; no sanitizer
    report. (The deserializer is the same C code for FMI 3.)"""
    import shutil
    import subprocess
    from support.fmu_harness.cosim import model_description, unzipped
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    sources = Path(unzipped(2)) / "sources"
    c_files = [str(sources / n) for n in ("instance.c", "variables.c", "solver.c", "snapshot.c",
                                           "fmi2Functions.c", "model.c", "model_casadi.c")]
    program = tmp_path / "deserialize_fuzz"
    build = subprocess.run(["gcc", "-std=c99", "-g", "-O1", "-fsanitize=address,undefined",
                            "-fno-sanitize-recover=all", "-fno-omit-frame-pointer",
                            f"-I{sources}", *c_files, str(Path(__file__).parent / "deserialize_fuzz.c"),
                            "-o", str(program), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr[-3000:]
    md = model_description(2)
    vr_u = next(v.valueReference for v in md.modelVariables if v.name == "u")
    done = subprocess.run([str(program), md.guid, str(vr_u), "20000", "1"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    assert "ERROR: AddressSanitizer" not in done.stderr and "runtime error" not in done.stderr
    counts = dict(zip(done.stdout.split()[0::2], map(int, done.stdout.split()[1::2])))
    assert counts["iterations"] == 20000 and counts["restore_error"] == 0
    assert counts["rejected"] + counts["stepped"] + counts["step_error"] == 20000
    assert counts["rejected"] > 10000 and counts["stepped"] > 0
