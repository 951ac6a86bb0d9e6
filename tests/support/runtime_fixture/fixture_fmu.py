"""Build FMUs of the hand-written fixture model with the SoftArm FMI runtime.

The runtime is compiled exactly as the exporter compiles it (through
``softarm.runtime.build_command``), with warnings as errors, so the tests
exercise the same binary an exported FMU contains.
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from softarm import runtime

FIXTURE_DIR = Path(__file__).resolve().parent
MODEL_C = FIXTURE_DIR / "model.c"
MODEL_IDENTIFIER = "RuntimeFixture"
TOKEN = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
STRICT_FLAGS = ["-Wall", "-Wextra", "-pedantic", "-Werror"]
BINARY_FOLDER = {(2, "linux64"): "linux64", (3, "linux64"): "x86_64-linux",
                 (2, "win64"): "win64", (3, "win64"): "x86_64-windows"}

# Value references of the fixture (see model.c and modelDescription_fmi*.xml).
VR = {
    "time": 0, "m": 1, "k": 2, "c": 3, "s0": 4, "v0": 5, "d": 6, "enableInput": 7, "gain": 8,
    "s": 10, "v": 11, "w": 12, "der(s)": 20, "der(v)": 21, "der(w)": 22, "F": 30,
    "y_s": 40, "y_v": 41,
    "solver.method": 50, "solver.relTol": 51, "solver.absTol": 52, "solver.hInit": 53,
    "solver.hMin": 54, "solver.hMax": 55, "solver.fixedStep": 56, "solver.maxSteps": 57,
}


def include_dirs(fmi_version: int) -> list[Path]:
    """Include path for the runtime, the FMI headers and the fixture."""
    return [runtime.RUNTIME_DIR, runtime.fmi_headers(fmi_version)[0].parent, FIXTURE_DIR]


def compile_binary(fmi_version: int, output: Path, platform: str = "linux64",
                   extra_sources: tuple[Path, ...] = (), shared: bool = True,
                   model_c: Path = MODEL_C) -> Path:
    """Compile runtime + fixture into ``output``; raise with the compiler's output on failure.

    Any compiler message (warnings included) counts as a failure.
    """
    sources = [*runtime.runtime_sources(fmi_version), model_c, *extra_sources]
    command = runtime.build_command(platform, sources, include_dirs(fmi_version), output,
                                    extra_flags=STRICT_FLAGS)
    if not shared:  # a C harness linked with the runtime into an executable
        command = [a for a in command if a not in ("-shared", "-fPIC", "-fvisibility=hidden")]
        command.insert(1, "-g")
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0 or result.stderr.strip():
        raise RuntimeError(f"{' '.join(command)}\n{result.stdout}{result.stderr}")
    return output


def build_fmu(fmi_version: int, folder: Path, model_c: Path = MODEL_C) -> Path:
    """The fixture FMU (ME and CS, linux64 binary) for one FMI version."""
    folder.mkdir(parents=True, exist_ok=True)
    binary = compile_binary(fmi_version, folder / f"{MODEL_IDENTIFIER}.so", model_c=model_c)
    fmu = folder / f"{MODEL_IDENTIFIER}_fmi{fmi_version}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(FIXTURE_DIR / f"modelDescription_fmi{fmi_version}.xml", "modelDescription.xml")
        z.write(binary, f"binaries/{BINARY_FOLDER[(fmi_version, 'linux64')]}/{binary.name}")
    return fmu


def needs_gcc():
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")


# Each test module that imports the fixtures below gets its own copy of
# them, so the FMUs are cached here to build them once per session.
_BUILT: dict[int, Path] = {}


def _session_fmu(fmi_version: int, tmp_path_factory) -> Path:
    needs_gcc()
    if fmi_version not in _BUILT or not _BUILT[fmi_version].exists():
        _BUILT[fmi_version] = build_fmu(fmi_version,
                                        tmp_path_factory.mktemp(f"runtime_fmi{fmi_version}"))
    return _BUILT[fmi_version]


@pytest.fixture(scope="session")
def fmu2(tmp_path_factory) -> Path:
    """Path of the FMI 2.0 fixture FMU (built once per test session)."""
    return _session_fmu(2, tmp_path_factory)


@pytest.fixture(scope="session")
def fmu3(tmp_path_factory) -> Path:
    """Path of the FMI 3.0 fixture FMU (built once per test session)."""
    return _session_fmu(3, tmp_path_factory)


class LogCollector:
    """FMPy logger callback that keeps (status, category, message) triples."""

    def __init__(self):
        self.records: list[tuple[int, str, str]] = []

    def fmi2(self, env, instance_name, status, category, message):
        # The runtime passes FMI 2 messages as a printf format without
        # arguments ('%' escaped as '%%'): undo the escaping.
        self.records.append((status, category.decode(), message.decode().replace("%%", "%")))

    def fmi3(self, env, status, category, message):
        self.records.append((status, category.decode(), message.decode()))

    def messages(self) -> list[str]:
        return [m for _, _, m in self.records]

    def text(self) -> str:
        return "\n".join(self.messages())


def fmi2_callbacks(collector: LogCollector):
    """fmi2CallbackFunctions logging into ``collector``.

    Keep the returned object alive as long as the instance uses it. FMPy's
    ``addLoggerProxy`` is not used: it keeps one process-wide logger, which a
    second set of callbacks would replace.
    """
    from fmpy import calloc, free
    from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                           fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(collector.fmi2)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return callbacks


# ---- driving the fixture through FMPy ----

INTEGER_NAMES = {"gain", "solver.method", "solver.maxSteps"}
BOOLEAN_NAMES = {"enableInput"}
DEFAULTS = {"m": 1.0, "k": 4.0, "c": 0.4, "s0": 1.0, "v0": 0.0, "d": 0.5, "enableInput": True,
            "gain": 2, "F": 0.0}
_UNZIPPED: dict[Path, str] = {}


def unzipped(fmu: Path) -> str:
    """Extract an FMU once per session (FMPy loads the binary from there)."""
    from fmpy import extract

    if fmu not in _UNZIPPED:
        _UNZIPPED[fmu] = extract(str(fmu), str(fmu.with_suffix("")))
    return _UNZIPPED[fmu]


def fmi_version_of(fmu: Path) -> int:
    return 3 if fmu.name.endswith("_fmi3.fmu") else 2


def instantiate(fmu: Path, kind: str = "cs", log: LogCollector | None = None,
                logging_on: bool = False, event_mode_used: bool = False,
                instance_name: str = "fixture", guid: str = TOKEN):
    """An instantiated (not yet initialized) FMPy object for the fixture.

    ``kind`` is ``"cs"`` or ``"me"``; messages go to ``log`` if given.
    """
    from fmpy.fmi2 import FMU2Model, FMU2Slave
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    version = fmi_version_of(fmu)
    classes = {(2, "cs"): FMU2Slave, (2, "me"): FMU2Model,
               (3, "cs"): FMU3Slave, (3, "me"): FMU3Model}
    inst = classes[(version, kind)](guid=guid, unzipDirectory=unzipped(fmu),
                                    modelIdentifier=MODEL_IDENTIFIER,
                                    instanceName=instance_name)
    inst.fmi_version = version
    inst.log = log
    if version == 2:
        inst.kept_callbacks = fmi2_callbacks(log) if log else None
        inst.instantiate(callbacks=inst.kept_callbacks, loggingOn=logging_on)
    elif kind == "cs":
        inst.instantiate(loggingOn=logging_on, eventModeUsed=event_mode_used,
                         logMessage=log.fmi3 if log else None)
    else:
        inst.instantiate(loggingOn=logging_on, logMessage=log.fmi3 if log else None)
    return inst


def set_values(inst, values: dict) -> None:
    """Set fixture variables by name, with the FMI type each one has."""
    for name, value in values.items():
        vr = [VR[name]]
        if name in INTEGER_NAMES:
            (inst.setInteger if inst.fmi_version == 2 else inst.setInt32)(vr, [int(value)])
        elif name in BOOLEAN_NAMES:
            inst.setBoolean(vr, [bool(value)])
        else:
            (inst.setReal if inst.fmi_version == 2 else inst.setFloat64)(vr, [float(value)])


def get_real(inst, *names: str) -> list[float]:
    getter = inst.getReal if inst.fmi_version == 2 else inst.getFloat64
    return getter([VR[n] for n in names])


def initialize(inst, values: dict | None = None, start_time: float = 0.0,
               stop_time: float | None = None) -> None:
    """Set ``values`` (parameters, inputs, solver settings), then initialize."""
    if inst.fmi_version == 2:
        inst.setupExperiment(startTime=start_time, stopTime=stop_time)
        set_values(inst, values or {})
        inst.enterInitializationMode()
    else:
        set_values(inst, values or {})
        inst.enterInitializationMode(startTime=start_time, stopTime=stop_time)
    inst.exitInitializationMode()


def do_step(inst, t: float, h: float) -> None:
    inst.doStep(currentCommunicationPoint=t, communicationStepSize=h)


def run_cs(inst, t_end: float, h: float, t0: float = 0.0, outputs=("s", "v", "w")):
    """Step an initialized CS instance from t0 to t_end; rows of (t, *outputs)."""
    import numpy as np

    n = int(round((t_end - t0) / h))
    rows = [(t0, *get_real(inst, *outputs))]
    for i in range(n):
        t = t0 + i * h
        do_step(inst, t, h)
        rows.append((t0 + (i + 1) * h, *get_real(inst, *outputs)))
    return np.array(rows)


def oscillator_exact(t, m=1.0, k=4.0, c=0.4, s0=1.0, v0=0.0, F=0.0, gain=2, enableInput=True,
                     t0=0.0, **_):
    """Closed-form s(t), v(t), w(t) of the fixture for a constant input F.

    Underdamped case of m s'' + c s' + k s = G F (G = gain if enabled, else 0);
    w' = t gives w = (t^2 - t0^2) / 2.
    """
    import numpy as np

    t = np.asarray(t, dtype=float)
    g = gain if enableInput else 0
    s_eq = g * F / k
    w0 = np.sqrt(k / m)
    zeta = c / (2.0 * np.sqrt(k * m))
    wd = w0 * np.sqrt(1.0 - zeta**2)
    a = s0 - s_eq
    b = (v0 + zeta * w0 * a) / wd
    tau = t - t0
    decay = np.exp(-zeta * w0 * tau)
    cos, sin = np.cos(wd * tau), np.sin(wd * tau)
    s = s_eq + decay * (a * cos + b * sin)
    v = decay * ((-zeta * w0 * a + wd * b) * cos + (-zeta * w0 * b - wd * a) * sin)
    w = 0.5 * (t**2 - t0**2)
    return s, v, w
