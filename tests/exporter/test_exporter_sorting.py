"""Block-triangular sorting and symbolic solving on random linear systems.

Each example writes a Modelica model whose algebraic variables v[1..n] obey
a random sparse, permuted, well-conditioned linear system A v = b x + c u,
with der(x) = -x + w . v; the exporter's explicit ODE must agree with
numpy's solution of the same system (expected: numpy.linalg.solve).
"""

import casadi as ca
import numpy as np
from hypothesis import given, settings, strategies as st

from support.exporter_models import pymoca_cache, write_library  # noqa: F401  (autouse fixture)
from softarm.exporter import load, to_ode


def _system(seed: int, n: int):
    """A v = b x + c u with A block lower-triangular (random block sizes) under
    random row and column permutations, so that sorting has work to do."""
    rng = np.random.default_rng(seed)
    cuts = sorted(rng.choice(np.arange(1, n), size=rng.integers(0, n), replace=False)) \
        if n > 1 else []
    bounds = [0, *cuts, n]
    a = np.zeros((n, n))
    for lo, hi in zip(bounds[:-1], bounds[1:]):
        a[lo:hi, lo:hi] = rng.uniform(-1, 1, (hi - lo, hi - lo)) + np.eye(hi - lo) * (hi - lo + 1)
        a[hi:, lo:hi] = np.where(rng.random((n - hi, hi - lo)) < 0.5,
                                 rng.uniform(-1, 1, (n - hi, hi - lo)), 0.0)
    a = a[rng.permutation(n)][:, rng.permutation(n)]
    return a, rng.uniform(-1, 1, n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)


def _model(a, b, c, w):
    n = len(b)
    lines = [f"model M input Real u; Real x(start = 1, fixed = true); Real v[{n}];",
             "equation"]
    for i in range(n):
        terms = " + ".join(f"({float(a[i, j])!r})*v[{j + 1}]" for j in range(n) if a[i, j] != 0.0)
        lines.append(f"  {terms} = ({float(b[i])!r})*x + ({float(c[i])!r})*u;")
    lines.append("  der(x) = -x + " + " + ".join(f"({float(w[j])!r})*v[{j + 1}]" for j in range(n))
                 + ";")
    lines.append("end M;")
    return "\n".join(lines)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6))
def test_random_linear_systems(tmp_path_factory, seed, n):
    a, b, c, w = _system(seed, n)
    library = write_library(tmp_path_factory.mktemp("sorting"), "P", _model(a, b, c, w))
    ode = to_ode(load(library, "P.M"))
    f = ca.Function("f", [ode.x, ode.u], [ode.xdot])
    for x, u in ((0.3, -0.7), (-1.1, 0.4)):
        v = np.linalg.solve(a, b * x + c * u)
        assert abs(float(f(x, u)) - (-x + w @ v)) <= 1e-12 * (1 + abs(x) + abs(w @ v))
