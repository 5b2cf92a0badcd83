"""trajopt.terrains._hills and trajopt.feasibility._certify: the compiled Eq. 1 and the check's bookkeeping.

The kernels must equal the numpy forms they replaced to round-off (Eq. 1 and its gradient),
keep the local slope bound a true bound, and lay out the certificate's intervals exactly as
the numpy bookkeeping did. The numpy forms are written out here as the reference.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import GaussianHills, Hill
from trajopt.feasibility import _certify
from trajopt.terrains._hills import BLOCK, FAR_BOUND, R_FAR, exp_neg_array


def _ref_terms(t: GaussianHills, x, y):
    """Each hill's term, its u and v, by the numpy form of Eq. 1 (the old implementation)."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    x, y = x.ravel()[:, None], y.ravel()[:, None]
    u = x * t._inv[:, 0] - t._off[:, 0]
    v = y * t._inv[:, 1] - t._off[:, 1]
    e = t._h * np.exp(-np.minimum(u * u + v * v, 700.0))
    return e, u, v


def _ref_height(t, x, y):
    e, _, _ = _ref_terms(t, x, y)
    z = np.full(e.shape[0], t.base)
    for k in range(e.shape[1]):  # in hill order, as the sum is accumulated
        z += e[:, k]
    return z


def _ref_gradient(t, x, y):
    e, u, v = _ref_terms(t, x, y)
    return (-(2.0 * t._inv[:, 0] * e * u).sum(axis=1), -(2.0 * t._inv[:, 1] * e * v).sum(axis=1))


def _ref_slope_near(t, x, y, rad):
    _, u, v = _ref_terms(t, x, y)
    smin = t._s.min(axis=1)
    rq = np.sqrt(u * u + v * v)
    a = np.asarray(rad, float).ravel()[:, None] / smin
    lo, hi = np.maximum(rq - a, 0.0), rq + a
    peak = 1.0 / math.sqrt(2.0)
    r = np.where(hi < peak, hi, np.where(lo > peak, lo, peak))
    return (np.abs(t._h) / smin * 2.0 * r * np.exp(-np.minimum(r * r, 700.0))).sum(axis=1)


def _random_hills(rng, n=None, narrow=False):
    n = int(rng.integers(1, 21)) if n is None else n
    lo, hi = (0.01, 1.0) if narrow else (0.5, 15.0)
    hills = tuple(Hill(tuple(rng.uniform(0, 100, 2)), float(rng.uniform(-40, 100)),
                       tuple(rng.uniform(lo, hi, 2))) for _ in range(n))
    return GaussianHills(hills, base=float(rng.uniform(-5, 5)))


def _points(rng, t, n):
    """Uniform points, a path-like random walk (blocks that drop far hills), and points on
    and right next to the peaks."""
    walk = 50 + np.cumsum(rng.normal(0, 0.3, (n, 2)), axis=0)
    peaks = np.repeat(t._c, 3, axis=0) + rng.normal(0, 1e-3, (3 * len(t.hills), 2))
    uni = rng.uniform(-20, 120, (n, 2))
    return np.concatenate([uni, walk, peaks, t._c])


def test_exp_matches_numpy_over_its_range():
    q = np.concatenate([np.linspace(0, 1e-6, 500), np.linspace(0, 1, 2000),
                        np.random.default_rng(0).uniform(0, 700, 50_000), [0.0, 40.0, 700.0]])
    np.testing.assert_allclose(exp_neg_array(q), np.exp(-q), rtol=1e-15, atol=0)
    assert exp_neg_array(np.array([0.0]))[0] == 1.0
    assert exp_neg_array(np.array([1e9]))[0] == pytest.approx(np.exp(-700.0), rel=1e-15)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 100_000), st.booleans())
def test_height_and_gradient_equal_the_numpy_form(seed, narrow):
    rng = np.random.default_rng(seed)
    t = _random_hills(rng, narrow=narrow)
    p = _points(rng, t, 700)
    scale = abs(t.base) + np.abs(t._h).sum()  # the round-off of the sum is ~1e-16 of it
    np.testing.assert_allclose(t.height(p[:, 0], p[:, 1]), _ref_height(t, p[:, 0], p[:, 1]),
                               rtol=1e-12, atol=1e-15 * scale)
    gscale = (np.abs(t._h) / t._s.min(axis=1)).sum()
    for a, b in zip(t.gradient(p[:, 0], p[:, 1]), _ref_gradient(t, p[:, 0], p[:, 1])):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15 * gscale)


def test_a_points_value_does_not_depend_on_its_neighbours():
    # the far hills are dropped per block of points, exactly as per point: a point gives the
    # same bits alone and among others (path-like blocks, far and near hills)
    rng = np.random.default_rng(3)
    t = _random_hills(rng, 15)
    p = _points(rng, t, 3 * BLOCK + 5)
    rad = rng.uniform(0, 3, len(p))
    z, (gx, gy) = t.height(p[:, 0], p[:, 1]), t.gradient(p[:, 0], p[:, 1])
    near = t.slope_bound_near(p[:, 0], p[:, 1], rad)
    for i in rng.choice(len(p), 60, replace=False):
        assert t.height(p[i, 0], p[i, 1]) == z[i]
        g = t.gradient(p[i, 0], p[i, 1])
        assert (g[0], g[1]) == (gx[i], gy[i])
        assert t.slope_bound_near(p[i, 0], p[i, 1], rad[i]) == near[i]


def test_shapes_empty_and_nan():
    t = GaussianHills((Hill((50, 50), 20, (5, 5)),), base=1.5)
    assert t.height(50, 50).shape == ()
    assert t.height(np.zeros((4, 5)), 0.0).shape == (4, 5)
    assert t.slope_bound_near(np.zeros(3), 1.0, 0.5).shape == (3,)
    assert t.height(np.zeros(0), np.zeros(0)).shape == (0,)
    assert float(GaussianHills((), base=2.0).height(3, 4)) == 2.0
    z = t.height([np.nan, 50.0, 50.0], [50.0, np.nan, 50.0])
    assert np.isnan(z[0]) and np.isnan(z[1]) and z[2] == pytest.approx(21.5)
    gx, _ = t.gradient([np.nan], [50.0])
    assert np.isnan(gx[0])
    # a NaN point or radius gets the hill's steepest slope, never a smaller bound
    steep = 20 / 5 * math.sqrt(2 / math.e)
    assert t.slope_bound_near([np.nan], [50.0], [1.0])[0] == pytest.approx(steep)
    assert t.slope_bound_near([99.0], [99.0], [np.nan])[0] == pytest.approx(steep)


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000), st.booleans())
def test_slope_bound_near_is_the_numpy_bound_or_above(seed, narrow):
    rng = np.random.default_rng(seed)
    t = _random_hills(rng, narrow=narrow)
    p = _points(rng, t, 500)
    rad = rng.choice([0.0, 0.01, 0.5, 5.0, 50.0], len(p)) * rng.uniform(0, 1, len(p))
    got = t.slope_bound_near(p[:, 0], p[:, 1], rad)
    ref = _ref_slope_near(t, p[:, 0], p[:, 1], rad)
    # far hills count at their supremum beyond R_FAR instead of their own tiny value
    slack = 2.0 * FAR_BOUND * (np.abs(t._h) / t._s.min(axis=1)).sum()
    assert np.all(got >= ref * (1 - 1e-14))
    assert np.all(got <= ref * (1 + 1e-14) + slack * (1 + 1e-12))
    assert np.all(got <= t.slope_bound * (1 + 1e-12))


def test_far_bound_bounds_the_far_terms():
    r = np.linspace(R_FAR, R_FAR + 30, 100_001)
    assert (r * np.exp(-r * r)).max() <= FAR_BOUND


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 100_000))
def test_slope_bound_near_bounds_the_gradient_in_the_disc(seed):
    """Brute force: the largest |grad Z| over a dense polar grid of the disc is within it."""
    rng = np.random.default_rng(seed)
    t = _random_hills(rng, int(rng.integers(1, 16)), narrow=bool(seed % 2))
    c = rng.uniform(0, 100, 2) if seed % 3 else t._c[0] + rng.normal(0, 1, 2)
    radius = float(rng.choice([0.05, 0.5, 3.0, 20.0]))
    rr, th = np.meshgrid(np.linspace(0, radius, 120), np.linspace(0, 2 * np.pi, 240))
    x, y = c[0] + rr * np.cos(th), c[1] + rr * np.sin(th)
    gx, gy = _ref_gradient(t, x, y)
    worst = float(np.hypot(gx, gy).max())
    assert worst <= t.slope_bound_near(c[0], c[1], radius) * (1 + 1e-12) + 1e-300


def _ref_children(idx, n, ends, new):
    """The numpy bookkeeping the check used before :mod:`trajopt.feasibility._certify`."""
    t0, t1, f0, f1, b0, b1, q0 = (a[idx] for a in ends)
    tn, fn, bn, pn = new
    m = int(n.sum())
    first = np.concatenate([[0], np.cumsum(n)[:-1]])
    is_first, is_last = np.zeros(m, bool), np.zeros(m, bool)
    is_first[first] = True
    is_last[first + n - 1] = True

    def split(lo_v, hi_v, mid):
        left, right = np.empty(m), np.empty(m)
        left[is_first], left[~is_first] = lo_v, mid
        right[is_last], right[~is_last] = hi_v, mid
        return left, right

    q = np.empty((m, 3))
    q[is_first], q[~is_first] = q0, pn
    return (*split(t0, t1, tn), *split(f0, f1, fn), *split(b0, b1, bn), q)


def test_certificate_bookkeeping_equals_the_numpy_form():
    rng = np.random.default_rng(7)
    k = 50
    t = np.sort(rng.uniform(0, 1, k + 1))
    ends = (t[:-1], t[1:], *rng.normal(0, 1, (4, k)), rng.normal(0, 1, (k, 3)))
    idx = np.sort(rng.choice(k, 20, replace=False))
    n = rng.integers(2, 9, len(idx))
    tn = _certify.subdivide(idx, n, ends[0], ends[1])
    reps = np.repeat(np.arange(len(idx)), n - 1)
    frac = np.concatenate([np.arange(1, j) / j for j in n])
    np.testing.assert_array_equal(tn, ends[0][idx][reps] + frac * (ends[1] - ends[0])[idx][reps])
    new = (tn, rng.normal(0, 1, len(tn)), rng.normal(0, 1, len(tn)), rng.normal(0, 1, (len(tn), 3)))
    for a, b in zip(_certify.children(idx, n, ends, new), _ref_children(idx, n, ends, new)):
        np.testing.assert_array_equal(a, b)


def test_triage_and_arc_bound_equal_the_numpy_form():
    rng = np.random.default_rng(11)
    k = 400
    knots = np.linspace(0, 1, 9)
    vmax = rng.uniform(1, 50, 8)
    span_in = rng.uniform(0, 1, 8) < 0.7
    t = np.sort(rng.uniform(0, 1, k + 1))
    t0, t1 = t[:-1], t[1:]
    t1[::37] = np.minimum(t0[::37] + 0.4, 1.0)  # some intervals span several knot spans
    f = rng.uniform(-1e-6, 0.05, (2, k))
    b = rng.uniform(-1e-6, 0.05, (2, k))
    lam_g, tol = 40.0, 1e-6
    ell, ok, hard, n_hard = _certify.arc_box(t0, t1, f[0], f[1], knots, vmax, span_in, lam_g, tol)
    j0 = np.clip(np.searchsorted(knots, t0, side="right") - 1, 0, 7)
    j1 = np.clip(np.searchsorted(knots, t1, side="left") - 1, 0, 7)
    wide = j1 - j0 > 1
    v = np.where(wide, vmax.max(), np.maximum(vmax[j0], vmax[j1]))
    np.testing.assert_array_equal(ell, v * (t1 - t0))
    np.testing.assert_array_equal(ok, np.where(wide, span_in.all(), span_in[j0] & span_in[j1]))
    np.testing.assert_array_equal(hard, lam_g * ell - (f[0] + f[1]) - 2 * tol > 0)
    assert n_hard == hard.sum()
    lam = np.where(hard, rng.uniform(1, lam_g, k), lam_g)
    idx, n, finite = _certify.triage(f[0], f[1], b[0], b[1], ell, lam, ok, tol)
    need_f = lam * ell - (f[0] + f[1]) - 2 * tol
    need_b = np.where(ok, -np.inf, ell - (b[0] + b[1]) - 2 * tol)
    open_ = np.flatnonzero((need_f > 0) | (need_b > 0))
    mf = np.maximum(0.5 * (f[0] + f[1]) + tol, 1e-300)[open_]
    mb = np.maximum(0.5 * (b[0] + b[1]) + tol, 1e-300)[open_]
    pieces = np.maximum(lam[open_] * ell[open_] / (2 * mf),
                        np.where(ok[open_], 0.0, ell[open_] / (2 * mb)))
    assert finite and len(open_) > 10
    np.testing.assert_array_equal(idx, open_)
    np.testing.assert_array_equal(n, np.clip(np.ceil(1.25 * pieces), 2, 4096).astype(int))


@pytest.mark.parametrize("kind", ["interp", "bspline"])
@pytest.mark.parametrize("m", [2, 3, 4, 5, 12, 24])
def test_the_checks_curve_equals_path_at(kind, m):
    from trajopt import Path
    from trajopt.feasibility.constraints import _curve

    rng = np.random.default_rng(m)
    p = Path(rng.uniform(0, 100, 3), rng.uniform(0, 100, 3), rng.uniform(-5, 105, (m - 2, 3)),
             kind)
    t = np.concatenate([[0.0, 1.0, -0.5, 1.5], np.sort(rng.uniform(0, 1, 3000)),
                        np.unique(p.basis._spline.t)])  # ends, outside (clipped), knots
    np.testing.assert_allclose(_curve(p)(t), p.at(t), rtol=0, atol=1e-12)


def test_slack_box_equals_the_numpy_form():
    rng = np.random.default_rng(5)
    p = rng.uniform(-20, 120, (500, 3))
    p[7, 1] = np.nan
    ground, margin = rng.uniform(0, 50, 500), rng.uniform(0, 0.5, 500)
    lo, hi = np.array([0.0, 0, 0]), np.array([100.0, 100, 100])
    above, slack, inside, out = _certify.slack_box(p, ground, margin, lo, hi)
    ins = np.minimum(p - lo, hi - p)
    np.testing.assert_array_equal(above, p[:, 2] - ground)
    np.testing.assert_array_equal(slack, p[:, 2] - ground - margin)
    np.testing.assert_array_equal(inside, ins.min(axis=1))
    np.testing.assert_array_equal(out, np.maximum(-ins, 0.0).sum(axis=1))
    assert np.isnan(inside[7]) and np.isnan(out[7])


@pytest.mark.parametrize("case", ["plain", "nan", "inf", "no_full", "none_away"])
def test_report_summary_equals_the_numpy_form(case):
    rng = np.random.default_rng(13)
    k = 300
    p = rng.uniform(-5, 105, (k, 3))
    above, slack = rng.normal(1, 2, k), rng.normal(0.5, 1, k)
    out, d_end = np.maximum(rng.normal(-1, 1, k), 0.0), rng.uniform(0, 5, k)
    thr, tol = 2.0, 1e-6
    if case == "nan":
        above[[3, 50]], slack[[4, 60]], out[5], p[6, 2] = np.nan, np.nan, np.nan, np.nan
    if case == "inf":
        slack[[7, 8]] = -np.inf, np.inf
    if case == "no_full":
        d_end = rng.uniform(0, 1.5, k)
    if case == "none_away":
        d_end = np.zeros(k)
    st = _certify.summary(p, above, slack, out, d_end, thr, tol)
    full = d_end >= thr
    if not full.any():
        full = d_end > tol
    ref_clear = above[full].min() if full.any() else above.min()
    ref_i = int(np.nanargmin(slack)) if np.isfinite(slack).any() else 0
    np.testing.assert_equal(st["min_clearance"], ref_clear)
    assert st["argmin"] == ref_i
    assert st["n_below_margin"] == ((slack < -tol) | ~np.isfinite(slack)).sum()
    assert st["n_out_of_bounds"] == (out > tol).sum()
    assert st["n_under_terrain"] == (above < -tol).sum()
    np.testing.assert_equal(st["max_bound_violation"], out.max())
    assert st["finite"] == bool(np.all(np.isfinite(p)) and np.all(np.isfinite(slack)))
