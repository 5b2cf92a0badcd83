"""A DEM's posts (trajopt.terrains.posts, docs/model.md "Clear on a DEM"): the envelope E (the highest
of the 4 posts around a point), the planning surface above it, the check proving against E,
voids, the antimeridian; and the refiner's rules for real DEMs (repair, growing back-offs,
the fallback when nothing is a verified optimum).

E is recomputed here from the posts with numpy (np.searchsorted on the grid's axes), never
read from trajopt, and compared against what trajopt says."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import Environment, Heightmap, Path, Workspace, check
from trajopt.terrains.geo import lon_centre
from trajopt.terrains.posts import PostEnvelope, fill_voids, transform_grid, upper_spline


def _posts(seed, nx=23, ny=19, cell=10.0, rough=40.0):
    rng = np.random.default_rng(seed)
    x = cell * np.arange(nx)
    y = cell * np.arange(ny) + 3.0
    z = rng.normal(0, rough, (ny, nx)).cumsum(axis=0).cumsum(axis=1) * 0.1
    z += rng.choice([0.0, 200.0], (ny, nx), p=[0.97, 0.03])  # needles one post wide
    return x, y, z


def _max4(x, y, z, px, py):
    """E from the posts, the numpy way: the 4 posts of the cell under each point."""
    i = np.clip(np.searchsorted(x, px, side="right") - 1, 0, len(x) - 2)
    j = np.clip(np.searchsorted(y, py, side="right") - 1, 0, len(y) - 2)
    return np.maximum(np.maximum(z[j, i], z[j, i + 1]), np.maximum(z[j + 1, i], z[j + 1, i + 1]))


def _same_off_the_edges(got, want, x, y, px, py, near=1e-3):
    """trajopt's E is the numpy 4-post max, except within ``near`` of a cell edge, where it
    may take the neighbouring cell's too (never less)."""
    assert np.all(got >= want)
    dx = np.min(np.abs(px[:, None] - np.asarray(x)[None, :]), axis=1)
    dy = np.min(np.abs(py[:, None] - np.asarray(y)[None, :]), axis=1)
    off = (dx > near) & (dy > near)
    np.testing.assert_array_equal(got[off], want[off])


@settings(max_examples=15, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 4))
def test_upper_spline_is_above_every_post_around(seed, k):
    x, y, z = _posts(seed)
    hm = Heightmap.of_posts(x, y, z, knots=k)
    rng = np.random.default_rng(seed + 1)
    px, py = rng.uniform(x[0], x[-1], 20_000), rng.uniform(y[0], y[-1], 20_000)
    e = _max4(x, y, z, px, py)
    _same_off_the_edges(hm.envelope.height(px, py), e, x, y, px, py)
    assert np.all(hm.height(px, py) >= e - 1e-6)
    # and at the posts themselves (on cell edges E is the highest of the cells there)
    X, Y = np.meshgrid(x, y)
    assert np.all(hm.height(X, Y) >= z - 1e-6)


def test_upper_spline_through_a_turned_transform_is_above_the_posts():
    """Posts of a grid turned by 30 degrees, read through that map (as a DEM in another CRS
    is): every local point is under the surface's envelope of the posts around it."""
    x, y, z = _posts(7, 30, 30)
    ang = np.radians(30.0)
    c, s = np.cos(ang), np.sin(ang)

    def to_index(px, py):  # local -> post index of the turned grid
        return (c * px + s * py) / 10.0, (-s * px + c * py) / 10.0

    grid = transform_grid(to_index, (40.0, 40.0, 160.0, 160.0), 30.0)
    env = PostEnvelope.through(z, grid)
    assert env.eps < 1e-5  # a linear map: no curvature, round-off only
    xs = np.linspace(40.0, 160.0, 25)
    tck = upper_spline(env, xs, xs, 2)
    from trajopt.terrains._bicubic import bicubic_eval

    rng = np.random.default_rng(3)
    px, py = rng.uniform(40, 160, 20_000), rng.uniform(40, 160, 20_000)
    u, v = to_index(px, py)
    e = _max4(np.arange(30.0), np.arange(30.0), z, u, v)
    _same_off_the_edges(env.height(px, py), e, np.arange(30.0), np.arange(30.0), u, v)
    assert np.all(bicubic_eval(tck, px, py) >= e - 1e-6)


def test_box_max_bounds_every_point_of_the_box():
    x, y, z = _posts(11)
    env = PostEnvelope.on_grid(x, y, z)
    rng = np.random.default_rng(12)
    lo = np.column_stack([rng.uniform(x[0], x[-1] - 30, 300), rng.uniform(y[0], y[-1] - 30,
                                                                          300)])
    hi = lo + rng.uniform(0, 30, (300, 2))
    top = env.box_max(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    for k in range(300):
        px = rng.uniform(lo[k, 0], hi[k, 0], 400)
        py = rng.uniform(lo[k, 1], hi[k, 1], 400)
        assert _max4(x, y, z, px, py).max() <= top[k]


def test_bilinear_and_nearest_readings_are_under_the_envelope():
    x, y, z = _posts(5)
    env = PostEnvelope.on_grid(x, y, z)
    rng = np.random.default_rng(6)
    px, py = rng.uniform(x[0], x[-1], 5000), rng.uniform(y[0], y[-1], 5000)
    bil, near = env.readings(px, py)
    e = env.height(px, py)
    assert np.all(bil <= e + 1e-9) and np.all(near <= e + 1e-9)
    assert np.all(env.lowest(px, py) <= bil + 1e-9)
    # at a post the bilinear reading is the post
    np.testing.assert_allclose(env.ground(x[3], y[4]), z[4, 3])


def test_a_path_over_a_needle_post_is_not_clear_and_one_beside_it_is():
    """One post 300 m above a flat plain: E is 300 over the four cells around it (a
    square two cells wide), nowhere else; a straight leg at 100 m that crosses the square
    between the check's samples is refused, one that passes beside it is proven clear."""
    x = y = 100.0 * np.arange(11)
    z = np.zeros((11, 11))
    z[5, 5] = 300.0
    hm = Heightmap.of_posts(x, y, z)
    env = Environment(hm, Workspace((0, 0, 0), (1000, 1000, 1000)), clearance=40.0)
    over = Path.straight([50, 450, 100], [950, 450, 100], 3, "bspline")
    rep = check(env, over)
    assert not rep.feasible and 400 <= rep.where[0] <= 600
    beside = Path.straight([50, 350, 100], [950, 350, 100], 3, "bspline")  # cells 3..4
    assert check(env, beside).feasible


@settings(max_examples=10, deadline=None)
@given(st.integers(0, 10_000))
def test_clear_means_clear_of_every_post_around(seed):
    """Random paths, each lowered until it grazes the margin (the lowest the check still
    calls clear, by bisection): sampled 40x finer than the check, each keeps the margin above
    the numpy 4-post maximum."""
    x, y, z = _posts(seed, 30, 30, 20.0, 60.0)
    hm = Heightmap.of_posts(x, y, z)
    env = Environment(hm, Workspace((0, 3, -4000), (580, 583, 3000)), clearance=20.0)
    rng = np.random.default_rng(seed)
    top = float(z.max())
    for _ in range(3):
        a = np.array([rng.uniform(20, 560), rng.uniform(23, 563), top + 30])
        b = np.array([rng.uniform(20, 560), rng.uniform(23, 563), top + 30])
        w = a + (b - a) * np.linspace(0.2, 0.8, 4)[:, None]
        w[:, 2] = top + rng.uniform(30, 90, 4)  # every control point 30 m over the top

        def lowered(d, a=a, b=b, w=w):
            return Path(a, b, w - [0.0, 0.0, d], "bspline")

        lo, hi = 0.0, float(top - z.min()) + 100.0  # clear at lo, not at hi
        assert check(env, lowered(lo)).feasible and not check(env, lowered(hi)).feasible
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if check(env, lowered(mid)).feasible else (lo, mid)
        p = lowered(lo)
        assert check(env, p).min_slack < 0.05  # it grazes (by the check's own samples)
        q = p.dense(hm.check_spacing / 40)
        m = env.margin(q, a, b)
        assert np.all(q[:, 2] - _max4(x, y, z, q[:, 0], q[:, 1]) - m >= -1e-6)


def test_voids_take_the_highest_post_around_them_plus_the_margin():
    z = np.full((8, 8), 100.0)
    z[2:4, 2:4] = np.nan
    z[1, 1], z[4, 4] = 150.0, 170.0  # on the first void's border
    z[6, 6] = np.nan  # a second void, on flat ground
    bad = ~np.isfinite(z)
    out = fill_voids(np.where(bad, 0.0, z), bad, 50.0)
    assert np.all(out[2:4, 2:4] == 220.0) and out[6, 6] == 150.0
    with pytest.raises(ValueError, match="no valid post"):
        fill_voids(np.zeros((3, 3)), np.ones((3, 3), bool))


def test_longitudes_are_centred_on_the_shortest_arc():
    assert lon_centre([179.99, -179.99]) == pytest.approx(-180.0)
    assert lon_centre([10.0, 20.0]) == pytest.approx(15.0)
    assert lon_centre([170.0, -175.0, 178.0]) == pytest.approx(177.5)
    assert lon_centre([-84.2]) == pytest.approx(-84.2)
