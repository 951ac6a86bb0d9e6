"""How a study is handed to Dask: runs grouped into tasks (guided self-scheduling), pooled plants, cluster configuration."""

from softarm.experiments import cluster, sweep
from softarm.experiments.study_file import parse_study

STUDY = """\
seed = 1
samples = {runs}
[scenario]
duration = {duration}
[vary]
"plant.A" = {{dist = "uniform", low = 0.1, high = 0.2}}
"""


def specs(runs, duration=5.0):
    return parse_study(STUDY.format(runs=runs, duration=duration), source="t.toml").runs()


def test_every_run_once_in_order_large_batches_first_single_runs_last():
    runs = specs(200)
    groups = sweep.batches(runs, workers=2)
    assert [s.run for g in groups for s in g] == [s.run for s in runs]
    sizes = [len(g) for g in groups]
    # First batch: 1/(4 x 2 workers) of 200 runs (BATCH_SHARE = 4).
    assert sizes[0] == 25
    assert sizes == sorted(sizes, reverse=True)
    assert sizes[-3:] == [1, 1, 1]
    # Far fewer tasks than runs (the point), yet the tail is one run per task.
    assert len(groups) < 60


def test_a_batch_holds_at_most_the_step_budget():
    # 100 s at 1 kHz: 100 000 steps a run; BATCH_MAX_STEPS = 1e6 allows 10.
    groups = sweep.batches(specs(400, duration=100.0), workers=1)
    assert max(len(g) for g in groups) == sweep.BATCH_MAX_STEPS // 100_000 == 10


def test_a_pooled_plant_is_lent_once_and_comes_back(tmp_path):
    from softarm.paths import plant_fmu

    key = (str(plant_fmu()), 1e-3)
    first = sweep._borrow(*key)
    second = sweep._borrow(*key)
    assert first is not second  # two threads never share an instance
    sweep._give_back(key, first)
    assert sweep._borrow(*key) is first
    for plant in (first, second):
        plant.close()


def test_the_documented_cluster_configuration_is_the_embedded_clusters():
    import dask
    import yaml

    from softarm.paths import checkout_root

    text = cluster.worker_config_yaml()
    with dask.config.set(yaml.safe_load(text)):
        for key, value in cluster.CLUSTER_CONFIG.items():
            got = dask.config.get(key)
            assert got == value, key
    # docs/sweeps.md shows the same file (a user's cluster gets what the embedded one has).
    docs = (checkout_root() / "docs" / "sweeps.md").read_text()
    assert "```yaml\n" + text + "```" in docs
