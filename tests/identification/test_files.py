"""Parameter file round trip, the FMU and cosimulate taking it, SSP parameter set in FMPy and libcosim."""

import subprocess
import sys
import textwrap

import pytest

from support import REPO_ROOT
from softarm.identification.params_file import (ParameterFileError, load_parameter_file, plant_parameters,
                                                write_parameter_file)
from softarm.identification.ssp import write_ssd, write_ssv

VALUES = {"k[1]": 1.2e-4, "k[2]": 2.5e-3, "k[3]": 2.0e-3, "k[4]": 1.9e-3, "k[5]": 7e-4, "k[6]": 1.1e-4,
          "D": 2.4e-5, "alpha": 0.5, "A": 0.15, "beta": 1.1, "gamma": 0.5, "n": 3.0,
          "L": 0.056, "m": 0.006, "g": 9.81}


def test_round_trip_and_model(tmp_path):
    path = tmp_path / "identified.toml"
    write_parameter_file(path, VALUES, stderr={"D": 1e-7}, normalisation={"fixed": "A", "value": 0.15},
                         fit={"rmse_rad": 0.005}, sources=[{"path": "a.csv", "sha256": "00", "role": "estimation"}])
    assert load_parameter_file(path) == VALUES
    params = plant_parameters(path)
    assert params.k == (1.2e-4, 2.5e-3, 2.0e-3, 1.9e-3, 7e-4, 1.1e-4)
    assert (params.alpha, params.D, params.beta) == (0.5, 2.4e-5, 1.1)


def test_bad_files_listed(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[parameters]\nD = "x"\nfoo = 1\n')
    with pytest.raises(ParameterFileError) as info:
        load_parameter_file(bad)
    assert len(info.value.problems) == 2
    with pytest.raises(ParameterFileError):
        load_parameter_file(tmp_path / "missing.toml")


def test_fmu_and_cosimulate_take_the_file(tmp_path):
    from softarm.paths import plant_fmu
    from softarm.plants.fmu import FmuPlant

    path = tmp_path / "identified.toml"
    write_parameter_file(path, VALUES)
    plant = FmuPlant(plant_fmu(2), parameters=load_parameter_file(path))
    assert plant.parameters["alpha"] == 0.5 and plant.parameters["k[1]"] == 1.2e-4
    plant.close()
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "cosimulate.py"), "--controller",
                           "observer", "--reference", "sine", "--duration", "1", "--plant-file", str(path),
                           "--out", str(out), "--no-plots", "--json"], capture_output=True, text=True,
                          env=_env())
    assert done.returncode == 0, done.stderr
    assert '"alpha": 0.5' in done.stdout
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters]\nalpha = true\n")
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "cosimulate.py"), "--controller",
                           "observer", "--reference", "sine", "--plant-file", str(bad)],
                          capture_output=True, text=True, env=_env())
    assert done.returncode == 2 and "parameters.alpha" in done.stderr


def _env():
    import os

    return {**os.environ, "PYTHONPATH": str(REPO_ROOT / "pysrc")}


def test_ssv_read_by_fmpy_and_libcosim(tmp_path):
    from fmpy.ssp.ssd import read_ssv

    from softarm.paths import plant_fmu

    write_ssv(tmp_path / "identified.ssv", VALUES)
    parameters = {p.name: float(p.value) for p in read_ssv(str(tmp_path / "identified.ssv")).parameters}
    assert parameters == VALUES
    pytest.importorskip("libcosimpy")
    write_ssd(tmp_path, plant_fmu(2))
    # In a child process: libcosim is native code, a crash there must not take the test run down.
    script = textwrap.dedent(f"""
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimObserver import CosimObserver
        ex = CosimExecution.from_ssp_file({str(tmp_path / 'SystemStructure.ssd')!r}, step_size=1_000_000)
        i = ex.slave_index_from_instance_name("plant")
        ref = {{v.name.decode(): v.reference for v in ex.slave_variables(i)}}
        obs = CosimObserver.create_last_value()
        ex.add_observer(obs)
        ex.step()
        print("VALUES", obs.last_real_values(i, [ref["D"], ref["k[1]"], ref["alpha"], ref["beta"]]))
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    line = [l for l in done.stdout.splitlines() if l.startswith("VALUES")][0]
    assert line == "VALUES [2.4e-05, 0.00012, 0.5, 1.1]"


def test_cosimulate_designs_the_controller_on_the_model_file(tmp_path):
    # The plant keeps its nominal start values; the controller's model takes the file's alpha
    # (the metadata records the controller's model, softarm.experiments.runner.build_scenario).
    import json

    path = tmp_path / "identified.toml"
    write_parameter_file(path, VALUES)
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "cosimulate.py"), "--controller",
                           "observer", "--reference", "sine", "--duration", "1", "--model-file", str(path),
                           "--out", str(out), "--no-plots"], capture_output=True, text=True, env=_env())
    assert done.returncode == 0, done.stderr
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["controller"]["params"]["alpha"] == 0.5 and meta["plant"]["parameters"]["alpha"] == 0.62
    assert meta["scenario"]["model"]["alpha"] == 0.5
    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters]\nalpha = 1.5\n")
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "cosimulate.py"), "--controller",
                           "observer", "--reference", "sine", "--model-file", str(bad), "--out", str(out)],
                          capture_output=True, text=True, env=_env())
    assert done.returncode == 2 and "model:" in done.stderr and "alpha" in done.stderr


STUDY_WITH_FILES = """\
seed = 1
[scenario]
controller = "observer"
duration = 1.0
plant_file = "identified.toml"
model_file = "identified.toml"
[scenario.plant]
D = 3.0e-5
"""


def test_a_study_takes_parameter_files_from_the_file_and_from_the_command_line(tmp_path):
    import json

    from softarm.experiments.study import StudyError
    from softarm.experiments.study_file import load_study, parse_study

    write_parameter_file(tmp_path / "identified.toml", VALUES)
    (tmp_path / "study.toml").write_text(STUDY_WITH_FILES)
    study = load_study(tmp_path / "study.toml")
    settings = study.runs()[0].settings
    # The file's values, [scenario.plant] winning over it (D), and the model from the file alone.
    assert settings["plant"] == {**VALUES, "D": 3.0e-5}
    assert settings["model"] == VALUES
    assert study.parameter_files["plant_file"] == str((tmp_path / "identified.toml").resolve())

    bad = tmp_path / "bad.toml"
    bad.write_text("[parameters]\nalpha = true\nfoo = 1\n")
    with pytest.raises(StudyError) as info:
        parse_study(STUDY_WITH_FILES.replace('plant_file = "identified.toml"', 'plant_file = "bad.toml"')
                    .replace('model_file = "identified.toml"', 'model_file = "missing.toml"'),
                    base_dir=tmp_path)
    where = [p.location for p in info.value.problems]
    assert where.count("study.toml: scenario.plant_file") == 2 and "study.toml: scenario.model_file" in where

    # The command line: --plant-file/--model-file replace the study's; one run equals cosimulate's, bitwise.
    (tmp_path / "plain.toml").write_text('seed = 1\n[scenario]\ncontroller = "observer"\nduration = 1.0\n')
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "sweep.py"), str(tmp_path / "plain.toml"),
                           "--serial", "--no-plots", "--json", "--out", str(tmp_path / "sweep"),
                           "--plant-file", str(tmp_path / "identified.toml"),
                           "--model-file", str(tmp_path / "identified.toml")],
                          capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    meta = json.loads((tmp_path / "sweep" / "study.json").read_text())
    assert set(meta["parameter_files"]) == {"plant_file", "model_file"}
    rows = (tmp_path / "sweep" / "runs.csv").read_text().splitlines()
    header, row = rows[0].split(","), rows[1].split(",")
    sweep_rmse = float(row[header.index("rmse")])
    done = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "cosimulate.py"), "--controller", "observer", "--reference", "sine",
                           "--duration", "1", "--plant-file", str(tmp_path / "identified.toml"),
                           "--model-file", str(tmp_path / "identified.toml"), "--out", str(tmp_path / "cosim"),
                           "--no-plots", "--json"], capture_output=True, text=True, env=_env(), timeout=300)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["rmse"] == sweep_rmse
