"""Study files: the minimal form, every variation kind, seeds, and every bad-file case.

Expected values come from the file itself (grid values, counts), from the
definitions in softarm.experiments.study (seeds from numpy's SeedSequence,
draws by inverse CDF) and from the FMU's start values (scale factors).
"""

import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from support import REPO_ROOT
from support.sweeps import subprocess_env
from softarm.experiments.study import StudyError, run_seed
from softarm.experiments.study_file import load_study, parse_study
from softarm.model import nominal_parameters

MINIMAL = """\
seed = 1                 # master seed
repeats = 2              # runs per combination (seeds derived from seed and run index)
combine = "product"      # or "zip"
samples = 0              # number of random draws when [vary] holds distributions
[scenario]               # every cosimulate.py option, same names with underscores
controller = "observer"
reference = "sine"
duration = 2.0
dt = 0.001
tip_load_g = 0.0
[scenario.plant]         # plant FMU parameters (the controller keeps its nominal model)
n = 3.0
[scenario.gains]         # controller gains
Kc = 80.0
[vary]                   # dotted names into [scenario]
"plant.A" = [0.075, 0.15, 0.225]                               # a list is a grid
"gains.Kc" = {start = 40.0, stop = 160.0, num = 3, scale = "log"}
"plant.beta" = {dist = "uniform", low = 0.5, high = 1.5}       # a distribution (needs samples > 0)
"""


def problems_of(text):
    with pytest.raises(StudyError) as info:
        parse_study(textwrap.dedent(text), source="bad.toml")
    return [str(p) for p in info.value.problems]


def test_the_minimal_form_expands_as_documented():
    study = parse_study(MINIMAL.replace("samples = 0", "samples = 4"), source="minimal.toml")
    runs = study.runs()
    # 3 A values x 3 Kc values x 4 beta draws x 2 repeats.
    assert len(runs) == 72
    assert study.input_names == ["plant.A", "gains.Kc", "plant.beta"]
    kc = sorted({r.inputs["gains.Kc"] for r in runs})
    assert kc == [40.0, 80.0, 160.0]  # log spacing: ratio 2 (12 significant digits)
    assert sorted({r.inputs["plant.A"] for r in runs}) == [0.075, 0.15, 0.225]
    betas = {r.inputs["plant.beta"] for r in runs}
    assert len(betas) == 4 and all(0.5 <= b <= 1.5 for b in betas)
    first = runs[0]
    assert first.settings["plant"] == {"n": 3.0, "A": 0.075, "beta": first.inputs["plant.beta"]}
    assert first.settings["gains"] == {"Kc": 40.0}
    # run = combination * repeats + repeat; each run's seed from the master seed and its index.
    assert [r.run for r in runs] == list(range(72))
    assert [r.repeat for r in runs[:4]] == [0, 1, 0, 1]
    assert runs[5].seed == int(np.random.SeedSequence([1, 5]).generate_state(1)[0])
    assert len({r.seed for r in runs}) == 72
    # Reproducible: parsing again gives the same runs (fingerprint) ...
    again = parse_study(MINIMAL.replace("samples = 0", "samples = 4"), source="minimal.toml")
    assert again.fingerprint() == study.fingerprint()
    # ... and a draw depends only on the seed, the name and the sample index:
    # more samples keep the first ones.
    more = parse_study(MINIMAL.replace("samples = 0", "samples = 6"), source="minimal.toml")
    assert [c["plant.beta"] for c in more.combinations()[:4]] == [c["plant.beta"] for c in study.combinations()[:4]]
    other_seed = parse_study(MINIMAL.replace("samples = 0", "samples = 4").replace("seed = 1", "seed = 2"))
    assert other_seed.fingerprint() != study.fingerprint()


def test_zip_scale_groups_seeds_per_repeat_and_truncated_draws():
    study = parse_study(textwrap.dedent("""\
        seed = 7
        repeats = 3
        combine = "zip"
        samples = 2
        seeds = "repeat"
        [scenario]
        reference = "step"
        duration = 1.0
        [scenario.plant]
        beta = 2.0
        [vary]
        Delta = {scales = ["plant.A", "plant.beta", "plant.gamma"], values = [0.5, 1.5]}
        "tip_load_g" = [10.0, 20.0]
        "gains.Lobs" = {dist = "normal", mean = 3000.0, std = 2000.0, low = 1000.0, high = 4000.0}
    """))
    runs = study.runs()
    assert len(runs) == 6  # zip of two 2-value grids and 2 draws, 3 repeats
    nominal = nominal_parameters()
    half, more = runs[0].settings, runs[3].settings
    assert half["plant"]["A"] == pytest.approx(0.5 * nominal.A) and more["plant"]["A"] == pytest.approx(1.5 * nominal.A)
    assert half["plant"]["gamma"] == pytest.approx(0.5 * nominal.gamma)
    assert half["plant"]["beta"] == 1.0  # the base scenario's beta = 2.0, scaled
    assert half["tip_load_g"] == 10.0 and more["tip_load_g"] == 20.0
    assert all(1000.0 <= r.settings["gains"]["Lobs"] <= 4000.0 for r in runs)
    # seeds = "repeat": the r-th repeat of every combination shares its seed.
    assert runs[0].seed == runs[3].seed == run_seed(7, 0) and runs[1].seed == runs[4].seed == run_seed(7, 1)


def test_draws_follow_their_distribution():
    """10 000 truncated lognormal draws: inside the bounds, median near exp(mean) (inverse-CDF draws)."""
    study = parse_study(textwrap.dedent("""\
        samples = 4000
        [scenario]
        duration = 0.1
        [vary]
        "plant.A" = {dist = "lognormal", mean = -1.9, sigma = 0.2, high = 0.2}
    """))
    values = np.array([c["plant.A"] for c in study.combinations()])
    assert values.max() <= 0.2 and values.min() > 0
    # Truncation at 0.2 ~ +1.55 sigma removes ~6 % of the upper tail: the
    # median moves down to the 47th percentile of the full distribution.
    expected_median = math.exp(-1.9 + 0.2 * -0.0753)
    assert np.median(values) == pytest.approx(expected_median, rel=0.01)


@pytest.mark.parametrize("text, needles", [
    ("""seed = 1\nrepeat = 2\n""", ["bad.toml: repeat: unknown key (did you mean 'repeats'?)"]),
    ("""[scenario]\ncontroler = "observer"\n""", ["bad.toml: scenario.controler: unknown key (did you mean 'controller'?)"]),
    ("""repeats = "two"\nseed = -1\n[scenario]\nduration = "long"\n""",
     ["bad.toml: repeats: must be an integer, not 'two' (str)", "bad.toml: seed: must be >= 0, not -1",
      "bad.toml: scenario.duration: must be a number, not 'long' (str)"]),
    ("""[scenario.plant]\nQ = 1.0\n[vary]\n"plant.nope" = [1.0]\n""",
     ["bad.toml: scenario.plant.Q: not a parameter of the FMU", "bad.toml: vary.plant.nope: plant.nope: not a parameter"]),
    ("""[vary]\n"plant.A" = []\n"gains.Kc" = {start = 1.0, stop = 2.0, num = 0}\n""",
     ["bad.toml: vary.plant.A: is an empty grid", "bad.toml: vary.gains.Kc.num: is an empty grid"]),
    ("""samples = 3\n[vary]\n"plant.beta" = {dist = "uniform", low = 1.5, high = 0.5}\n"plant.A" = {dist = "normal", mean = 0.1, std = 0.0}\n""",
     ["bad.toml: vary.plant.beta: bounds reversed or empty: low = 1.5 must be below high = 0.5",
      "bad.toml: vary.plant.A.std: must be > 0"]),
    ("""[vary]\n"plant.beta" = {dist = "uniform", low = 0.5, high = 1.5}\n""",
     ["bad.toml: vary.plant.beta: is a distribution, but samples = 0"]),
    ("""samples = 2\n[vary]\n"plant.A" = [0.1, 0.2]\n""", ["bad.toml: samples: is 2 but [vary] holds no distribution"]),
    ("""combine = "zip"\n[vary]\n"plant.A" = [0.1, 0.2]\n"plant.n" = [1.0, 2.0, 3.0]\n""",
     ["bad.toml: combine: zip needs grids of one length"]),
    ("""[vary]\n"gains.Kc" = [-5.0, 80.0]\n"gains.F" = [1e-4]\n""",
     ["bad.toml: vary (gains.Kc = -5, gains.F = 0.0001): gains: controller 'observer' takes gains"]),
    ("""[vary]\n"gains.Kc" = [-5.0, 80.0]\n""", ["bad.toml: vary (gains.Kc = -5): gains: Kc must be"]),
    ("""[vary]\ndt = [0.001, 0.0015]\n[scenario]\ncomm_step = 0.001\n""",
     ["bad.toml: vary (dt = 0.0015): dt: 0.0015 s must be a whole multiple of comm_step = 0.001 s"]),
    ("""[vary]\nwind = [1.0]\n"plant.A" = {start = 1.0}\nDelta = {scales = ["plant.A"], values = [1.0]}\n""",
     ["bad.toml: vary.wind: 'wind' is not a [scenario] setting", "bad.toml: vary.plant.A: a range needs start, stop and num",
      "bad.toml: vary.Delta.scales: plant.A is varied twice"]),
    ("""[vary]\n"rig_chain.noise_rad" = [0.01]\n""", ["rig_chain.noise_rad varies, but [scenario.rig_chain] is missing"]),
    ("""[scenario]\ndt = 0.01\n[scenario.rig_chain]\ntracker_hz = 5000.0\nestimator = "magic"\n""",
     ["bad.toml: scenario: rig_chain: tracker_hz: ", "bad.toml: scenario: rig_chain: estimator: "]),
    ("""[scenario]\nfmu = "missing.fmu"\n""", ["bad.toml: scenario.fmu: FMU not found"]),
    ("""[vary]\n"plant.A" = {start = -1.0, stop = 1.0, num = 3, scale = "log"}\n""",
     ["bad.toml: vary.plant.A: a log range needs start and stop > 0"]),
    ("""seed = 1\n[scenario\n""", ["bad.toml: is not valid TOML"]),
])
def test_a_bad_study_lists_every_problem_with_its_location(text, needles):
    found = problems_of(text)
    for needle in needles:
        assert any(needle in p for p in found), (needle, found)


def test_every_problem_at_once():
    found = problems_of("""\
        seeds = "often"
        [scenario]
        reference = "square"
        [vary]
        "plant.A" = []
        "plant.beta" = {dist = "uniform", low = 2.0, high = 1.0}
    """)
    assert len(found) >= 3
    assert any(p.startswith("bad.toml: seeds:") for p in found)
    assert any(p.startswith("bad.toml: scenario.reference:") for p in found)
    assert any("vary.plant.A: is an empty grid" in p for p in found)


def test_the_command_line_exits_2_and_starts_nothing(tmp_path):
    study = tmp_path / "bad.toml"
    study.write_text('[vary]\n"plant.nope" = [1.0]\n"gains.Kc" = []\n')
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / "sweep.py"), str(study), "--out", str(out)],
                          capture_output=True, text=True, env=subprocess_env(), timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "bad.toml has 2 problem(s)" in proc.stderr
    assert "bad.toml: vary.plant.nope" in proc.stderr and "bad.toml: vary.gains.Kc: is an empty grid" in proc.stderr
    assert not out.exists()  # nothing started, nothing written
    assert proc.stdout == ""


def test_the_shipped_studies_load():
    names = sorted(p.name for p in (REPO_ROOT / "examples" / "studies").glob("*.toml"))
    assert "figure5_mismatch.toml" in names
    for name in names:
        study = load_study(REPO_ROOT / "examples" / "studies" / name)
        assert study.runs(), name


def test_a_study_on_the_fmi3_plant_runs_as_cosimulate_would():
    """fmu = the committed FMI 3.0 plant: the study's row equals a direct run_scenario (bitwise RMSE)."""
    from softarm.experiments.runner import run_scenario
    from softarm.experiments.scenario import Scenario
    from softarm.experiments.sweep import run_study
    from softarm.paths import plant_fmu

    fmu = plant_fmu(3)
    study = parse_study(f'[scenario]\nfmu = "{fmu}"\nduration = 0.5\ncontroller = "adaptive"\n'
                        '[scenario.plant]\nA = 0.2\n')
    assert study.fmu_path == fmu
    row = run_study(study, serial=True).rows[0]
    direct, _, _ = run_scenario(Scenario(controller="adaptive", duration=0.5, plant={"A": 0.2}, fmu=fmu),
                                out_dir=None, plots=False)
    assert row["status"] == "completed" and row["rmse"] == direct.metrics.rmse
    assert row["steps"] == 500


def test_the_controllers_model_can_be_set_and_varied():
    """[scenario.model]: the controller's model (cosimulate --model-file); here matching a mismatched plant."""
    from softarm.experiments.sweep import run_study

    study = parse_study('[scenario]\nduration = 2.0\n[scenario.plant]\nA = 0.075\n'
                        '[vary]\n"model.A" = [0.15, 0.075]\n')
    rows = run_study(study, serial=True).rows
    assert [r["model.A"] for r in rows] == [0.15, 0.075]
    # A model that matches the plant tracks better than the nominal (mismatched) one.
    assert rows[1]["rmse"] < rows[0]["rmse"]
    assert problems_of('[scenario.model]\nQ = 1.0\n')[0].startswith("bad.toml: scenario.model.Q: not a parameter")
