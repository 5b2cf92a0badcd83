"""trajopt.cost.objective and trajopt.cost.objective_kernel: the fused leg kernel (numba) equals the
numpy form on populations far from, near and on top of hills; its terrain ceiling is an
upper bound; its compiled fitness equals the objective's value bit for bit."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import Environment, GaussianHills, Hill, LegObjective, Workspace


def _env(rng, negative=False, base=0.0, clearance=None):
    hills = tuple(Hill(tuple(rng.uniform(0, 100, 2)),
                       float(rng.uniform(10, 80) * (-1 if negative and k % 2 else 1)),
                       tuple(rng.uniform(1, 12, 2))) for k in range(5))
    c = rng.uniform(0, 2) if clearance is None else clearance
    return Environment(GaussianHills(hills, base), Workspace((0, 0, 0), (100, 100, 100)), c)


def _populations(rng, env, n=40):
    """Waypoints spread over and beyond the box; on the hill tops (z at the peak +- 2, so
    samples fall just above, on and just below the terrain); far above everything."""
    t = env.terrain
    spread = rng.uniform(-20, 120, (n, 9))
    tops = []
    for _ in range(n):
        k = rng.integers(0, len(t.hills), 3)
        xy = t._c[k] + rng.normal(0, 0.5, (3, 2)) * t._s[k]
        z = t.height(xy[:, 0], xy[:, 1]) + rng.uniform(-2, 2, 3)
        tops.append(np.c_[xy, z].ravel())
    high = np.c_[rng.uniform(0, 100, (n, 2)), rng.uniform(95, 100, (n, 1))]
    high = np.tile(high, 3)
    return [spread, np.asarray(tops), high]


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), negative=st.booleans(),
       base=st.sampled_from([0.0, -5.0, 7.5]), c0=st.booleans())
def test_pruned_kernel_equals_the_numpy_form(seed, negative, base, c0):
    rng = np.random.default_rng(seed)
    env = _env(rng, negative, base, 0.0 if c0 else None)
    a, b = rng.uniform(0, 100, 3), rng.uniform(0, 100, 3)
    fast = LegObjective(env, a, b, engine="numba")
    ref = LegObjective(env, a, b, engine="numpy")
    for w in _populations(rng, env):
        for u, v in zip(fast.parts(w), ref.parts(w)):
            np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(fast(w), ref(w), rtol=1e-12, atol=1e-12)


def test_the_cases_are_exercised():
    """The populations above reach both branches: samples skipped by the ceiling and
    samples evaluated exactly, violating and clear ones."""
    rng = np.random.default_rng(1)
    env = _env(rng)
    obj = LegObjective(env, [0, 0, 0], [100, 100, 50])
    spread, tops, high = _populations(rng, env)
    pts = obj.samples(tops).reshape(-1, 3)
    ground = env.terrain.height(pts[:, 0], pts[:, 1])
    below = pts[:, 2] < ground + env.clearance
    assert 0.1 < below.mean() < 0.9  # on the hill tops: both sides of the margin
    low = Environment(GaussianHills(tuple(Hill(h.center, 15.0, h.spread)
                                          for h in env.terrain.hills)), env.workspace, 1.0)
    w = np.tile(np.c_[rng.uniform(5, 95, (40, 2)), rng.uniform(88, 92, (40, 1))], 3)
    far = LegObjective(low, [0, 0, 90], [100, 100, 90])
    assert np.all(far.parts(w)[1] == 0)  # far above every hill: no penalty at all


def test_ceiling_bounds_the_terrain_everywhere_in_its_cells():
    from trajopt.cost.objective_kernel import GRID, _ceiling

    rng = np.random.default_rng(3)
    for _ in range(5):
        env = _env(rng, negative=True, base=rng.uniform(-5, 5))
        top, x0, y0, sx, sy = _ceiling(env.terrain, env.workspace)
        x, y = rng.uniform(0, 100, 20000), rng.uniform(0, 100, 20000)
        x[:200] = np.round(x[:200] * sx) / sx  # on the cell edges
        ix = np.clip(((x - x0) * sx).astype(int), 0, GRID - 1)
        iy = np.clip(((y - y0) * sy).astype(int), 0, GRID - 1)
        assert np.all(top[ix * GRID + iy] >= env.terrain.height(x, y))


def test_compiled_fitness_equals_the_objective_bit_for_bit():
    rng = np.random.default_rng(2)
    env = _env(rng)
    obj = LegObjective(env, [0, 0, 0], [90, 80, 40])
    assert obj.kernel is not None and LegObjective(env, [0, 0, 0], [1, 1, 1],
                                                   engine="numpy").kernel is None
    for w in _populations(rng, env, 50):
        out = np.empty(len(w))
        obj.kernel(np.ascontiguousarray(w), out)
        np.testing.assert_array_equal(out, obj(w))
