"""Robustness of the committed FMUs: memory, valgrind, independence, FMU state."""

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from support.fmu_harness.cosim import CoSim, binary, model_description, sine, unzipped

VERSIONS = [2, 3]
HARNESS_DIR = Path(__file__).resolve().parents[1] / "support" / "fmu_harness"
FMPY_HEADERS = Path(__import__("fmpy").__file__).parent / "c-code"


def rss_bytes():
    """Resident set size of this process, from /proc/self/statm (Linux)."""
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.slow
@pytest.mark.parametrize("version", VERSIONS)
def test_instantiate_free_cycles_do_not_grow_memory(version):
    md = model_description(version)
    cls = FMU2Slave if version == 2 else FMU3Slave
    fmu = cls(guid=md.guid, unzipDirectory=unzipped(version),
              modelIdentifier=md.coSimulation.modelIdentifier, instanceName="cycle")
    vr_u = next(v.valueReference for v in md.modelVariables if v.name == "u")

    def cycle():
        if version == 2:
            fmu.instantiate()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
            fmu.setReal([vr_u], [1e-3])
        else:
            fmu.instantiate()
            fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            fmu.setFloat64([vr_u], [1e-3])
        fmu.doStep(0.0, 1e-3)
        fmu.terminate()
        # FMPy's freeInstance() also unloads the library: free the instance only.
        (fmu.fmi2FreeInstance if version == 2 else fmu.fmi3FreeInstance)(fmu.component)

    for _ in range(1000):  # warm up allocator pools and ctypes caches
        cycle()
    before = rss_bytes()
    for _ in range(10_000):
        cycle()
    growth = rss_bytes() - before
    fmu.freeLibrary()
    # 1 MiB over 10,000 cycles: a leak of 100 bytes per instance would show.
    assert growth < 1 << 20, f"RSS grew by {growth} bytes"


def harness_args(version, library):
    md = model_description(version)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    folder = Path(unzipped(version), "resources")
    # FMI 2 takes a file URI, FMI 3 a native path ending in a separator.
    resources = folder.as_uri() if version == 2 else str(folder) + os.sep
    return [str(library), md.guid, resources] + [str(vr[n]) for n in ("u", "q", "qd", "z", "alpha")]


def build_harness(tmp_path, compiler, version=2, suffix=""):
    exe = tmp_path / f"fmi{version}_harness{suffix}"
    flags = ["-ldl"] if compiler == "gcc" else []
    subprocess.run([compiler, "-std=c99", "-Wall", "-Werror", "-O1", "-g", f"-I{FMPY_HEADERS}",
                    str(HARNESS_DIR / f"fmi{version}_harness.c"), "-o", str(exe), "-lm"] + flags,
                   check=True, capture_output=True)
    return exe


@pytest.mark.slow
@pytest.mark.parametrize("version", VERSIONS)
def test_valgrind_memcheck_clean(tmp_path, version):
    """CS steps, FMU state round trip, ME derivatives and three error paths,
    three times over: no invalid access, no uninitialised read, no leak."""
    if shutil.which("valgrind") is None:
        pytest.skip("valgrind is not installed")
    exe = build_harness(tmp_path, "gcc", version)
    library = binary(version, "linux", unzipped(version))
    run = subprocess.run(["valgrind", "--error-exitcode=99", "--leak-check=full",
                          "--errors-for-leak-kinds=definite,indirect",
                          "--show-leak-kinds=definite,indirect", str(exe)]
                         + harness_args(version, library) + ["3"],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    assert "harness ok" in run.stdout
    assert "ERROR SUMMARY: 0 errors" in run.stderr


@pytest.mark.parametrize("version", VERSIONS)
def test_harness_trajectory_agrees_with_fmpy(tmp_path, version):
    """The C harness (direct calls) and FMPy see the same numbers."""
    exe = build_harness(tmp_path, "gcc", version)
    library = binary(version, "linux", unzipped(version))
    run = subprocess.run([str(exe)] + harness_args(version, library) + ["1"], capture_output=True,
                         text=True, timeout=60)
    assert run.returncode == 0, run.stdout + run.stderr
    line = next(l for l in run.stdout.splitlines() if l.startswith("final q qd z:"))
    values = [float(v) for v in line.split(":")[1].split()]
    from support.fmu_harness.cosim import simulate
    ref = simulate(version, 0.1, 1e-3, inputs={"u": 1e-3})
    # The harness sums its communication times, FMPy-style masters use i*dt:
    # the same steps up to rounding of the time stamps.
    for value, name in zip(values, ("q", "qd", "z")):
        assert value == pytest.approx(ref[name][-1], rel=1e-12, abs=1e-15), name


def wine64():
    return shutil.which("wine64") or next(
        (p for p in ("/usr/lib/wine/wine64",) if Path(p).exists()), None)


@pytest.mark.slow
def test_win64_dll_runs_under_wine(tmp_path):
    """Bonus: only where wine64 is already installed."""
    wine = wine64()
    if wine is None:
        pytest.skip("wine64 is not installed (bonus check)")
    exe = build_harness(tmp_path, "x86_64-w64-mingw32-gcc", 2, ".exe")
    dll = binary(2, "windows", unzipped(2))
    args = harness_args(2, dll)
    args[2] = "file:///resources"
    run = subprocess.run([wine, str(exe)] + args + ["1"], capture_output=True, text=True,
                         timeout=120, env=dict(os.environ, WINEDEBUG="-all"))
    assert run.returncode == 0 and "harness ok" in run.stdout, run.stdout + run.stderr


# --- two instances, FMU state ----------------------------------------------------

def run(sim, t_end, dt, u):
    out = []
    while sim.time < t_end - 1e-12:
        sim.set({"u": u(sim.time)})
        sim.step(dt)
        out.append(sim.get(["q", "qd", "z"]))
    return np.array(out)


@pytest.mark.parametrize("version", VERSIONS)
def test_two_instances_are_independent(version):
    ua, ub = sine(1.5e-3, 0.5), (lambda t: -5e-4)
    params_b = {"alpha": 0.4, "n": 2.0}
    alone_a, alone_b = CoSim(version, name="a"), CoSim(version, name="b")
    alone_a.initialize()
    ref_a = run(alone_a, 2.0, 1e-2, ua)
    alone_a.free()
    alone_b.initialize(params=params_b)
    ref_b = run(alone_b, 2.0, 1e-2, ub)
    alone_b.free()

    a, b = CoSim(version, name="a"), CoSim(version, name="b")
    a.initialize()
    b.initialize(params=params_b)
    out_a, out_b = [], []
    for _ in range(200):  # interleaved steps
        out_a.append(run(a, a.time + 1e-2, 1e-2, ua)[0])
        out_b.append(run(b, b.time + 1e-2, 1e-2, ub)[0])
    a.free()
    b.free()
    assert np.array_equal(np.array(out_a), ref_a)
    assert np.array_equal(np.array(out_b), ref_b)
    assert not np.allclose(ref_a, ref_b)


def get_state(sim):
    return sim.fmu.getFMUstate() if sim.version == 2 else sim.fmu.getFMUState()


def set_state(sim, state):
    (sim.fmu.setFMUstate if sim.version == 2 else sim.fmu.setFMUState)(state)


def serialize(sim, state):
    return bytes((sim.fmu.serializeFMUstate if sim.version == 2 else sim.fmu.serializeFMUState)(state))


def deserialize(sim, data):
    return (sim.fmu.deSerializeFMUstate if sim.version == 2 else sim.fmu.deserializeFMUState)(data)


@pytest.mark.parametrize("version", VERSIONS)
def test_fmu_state_reproduces_the_trajectory_bitwise(version):
    u = sine(1.5e-3, 0.5)
    params = {"alpha": 0.5, "n": 2.0}  # the state carries parameters too
    sim = CoSim(version)
    sim.initialize(params=params)
    run(sim, 1.0, 1e-2, u)
    state, t_saved = get_state(sim), sim.time
    data = serialize(sim, state)
    first = run(sim, 2.0, 1e-2, u)

    set_state(sim, state)  # rewind the same instance
    sim.time = t_saved
    again = run(sim, 2.0, 1e-2, u)
    assert np.array_equal(first, again)

    fresh = CoSim(version, name="fresh")  # a new instance from the bytes
    fresh.initialize()
    restored = deserialize(fresh, data)
    set_state(fresh, restored)
    fresh.time = t_saved
    continued = run(fresh, 2.0, 1e-2, u)
    assert np.array_equal(first, continued)
    fresh.free()
    sim.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_corrupt_serialized_state_is_rejected(version):
    sim = CoSim(version)
    sim.initialize()
    data = serialize(sim, get_state(sim))
    from support.fmu_harness.cosim import FMICallException
    with pytest.raises(FMICallException):
        deserialize(sim, data[: len(data) // 2])
    assert sim.errors()
    sim.free()
