"""The fit on a Dask cluster (softarm-identify --workers/--scheduler): the same numbers as in-process.

Real Dask: a LocalCluster of 2 worker processes started in the test.
"""

import pytest

from softarm.identification.fit import FitProblem, fit
from softarm.identification.synthetic import excitation_log

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def cluster():
    from softarm.experiments.cluster import ClusterMap, local_client

    own, client = local_client(2)
    try:
        yield ClusterMap(client)
    finally:
        client.close()
        own.close()


def test_cluster_map_is_map(cluster):
    items = list(range(13))
    assert cluster(lambda x: x * x + 1, items) == [x * x + 1 for x in items]
    assert cluster(lambda x: x, []) == []
    assert cluster.submit_each(str, [1, 2]) == ["1", "2"]


def test_the_fit_on_a_cluster_equals_the_fit_in_process(cluster, nominal, truth):
    log = excitation_log(truth, nominal, 30.0, 0.005, phases=3, seed=2)
    free = ["k1", "k2", "D", "alpha", "beta"]
    fixed = {"A": 0.15, "n": truth.n}

    def run(where):
        problem = FitProblem([log], nominal, free, fixed, global_stage=True)
        return fit(problem, seed=5, maxiter=10, max_nfev=30, cluster=where)

    here, there = run(None), run(cluster)
    # Bitwise: every candidate's error is computed by the same code on the same data.
    assert here.values == there.values
    assert here.stderr == there.stderr
    assert here.evaluations == there.evaluations
    assert [s.get("rmse") for s in here.stages] == [s.get("rmse") for s in there.stages]
