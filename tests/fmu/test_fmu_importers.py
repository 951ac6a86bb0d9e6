"""Other ways to run the committed FMUs: libcosim (a second importer) and a
rebuild of the binary from the FMU's own sources."""

import shutil

import numpy as np
import pytest

from support.fmu_harness.cosim import binary, model_description, require_fmu, simulate, sine, unzipped

NS = 1_000_000_000  # libcosim counts time in nanoseconds


def test_libcosim_runs_the_fmi2_fmu():
    cosim = pytest.importorskip("libcosimpy")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    md = model_description(2)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    step_ns, t_end = 1_000_000, 2.0  # 1 ms steps for 2 s, through the 0.77 rad peak
    execution = CosimExecution.from_step_size(step_size=step_ns)
    slave = CosimLocalSlave(fmu_path=str(require_fmu(2)), instance_name="plant")
    index = execution.add_local_slave(local_slave=slave)
    assert index >= 0
    execution.real_initial_value(slave_index=index, variable_reference=vr["u"], value=1e-3)
    observer = CosimObserver.create_time_series()
    execution.add_observer(observer=observer)
    for name in ("q", "z"):
        observer.start_time_series(index, value_reference=vr[name],
                                   variable_type=CosimVariableType.REAL)
    assert execution.simulate_until(target_time=int(t_end * NS))
    n = int(round(t_end * NS / step_ns))
    ours = simulate(2, t_end, 1e-3, inputs={"u": 1e-3})
    for name in ("q", "z"):
        times, steps, values = observer.time_series_real_samples(
            index, value_reference=vr[name], from_step=1, sample_count=n)
        assert len(values) == n
        t = np.asarray(times) / NS
        expected = np.interp(t, ours["time"], ours[name])
        assert np.allclose(t, ours["time"][1:], atol=1e-12)
        # Same binary; libcosim's communication points come from integer
        # nanoseconds, FMPy-style ones from i*dt, so the adaptive steps differ
        # by rounding (measured 2.8e-11 rad): agreement to 1e-9.
        assert np.max(np.abs(np.asarray(values) - expected)) <= 1e-9, name


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_rebuild_from_the_fmu_sources_gives_the_same_trajectory(version, tmp_path):
    from fmpy.build import build_platform_binary
    assert shutil.which("cmake"), ("fmpy.build.build_platform_binary needs cmake "
                                   "(apt install cmake, or pip install cmake)")
    folder = tmp_path / "fmu"
    shutil.copytree(unzipped(version), folder)
    shutil.rmtree(folder / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(str(folder.resolve()), build_dir=str((tmp_path / "build").resolve()))
    rebuilt = binary(version, "linux", folder)
    assert rebuilt.is_file()
    u = sine(1.5e-3, 0.5)
    committed = simulate(version, 5.0, 1e-2, inputs={"u": u})
    fresh = simulate(version, 5.0, 1e-2, inputs={"u": u}, unzipdir=str(folder))
    # Same C sources, possibly other optimisation flags (FMPy's CMake
    # Release): agreement to 1e-12 rad, far below the 1e-6 accuracy.
    for name in ("q", "qd", "z"):
        assert np.max(np.abs(committed[name] - fresh[name])) <= 1e-12, name
