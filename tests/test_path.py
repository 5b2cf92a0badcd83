"""trajopt.base.path: Path, Eq. 4 length, dense sampling, fitting."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import Path, polyline_length


def test_polyline_length_is_eq4_and_vectorised():
    p = np.array([[0, 0, 0], [3, 4, 0], [3, 4, 12.0]])
    assert polyline_length(p) == pytest.approx(5 + 12)
    pop = np.stack([p, 2 * p])
    np.testing.assert_allclose(polyline_length(pop), [17, 34])


def test_length_of_a_circle_arc():
    # a quadratic B-spline cannot be a circle; use a dense fitted helix-free planar arc
    th = np.linspace(0, np.pi, 2001)
    arc = np.stack([10 * np.cos(th), 10 * np.sin(th), 0 * th], axis=1)
    p = Path.fit(arc, 30, "bspline")
    assert p.length == pytest.approx(10 * np.pi, rel=1e-4)


def test_straight_path_length_equals_distance():
    p = Path.straight([0, 0, 0], [44, 59, 30], n=3)
    assert p.length == pytest.approx(np.linalg.norm([44, 59, 30]), rel=1e-12)
    assert p.points.shape == (5, 3)
    np.testing.assert_allclose(p.at([0, 1]), [[0, 0, 0], [44, 59, 30]], atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["interp", "bspline"]),
       st.integers(1, 12))
def test_dense_samples_are_uniform_and_fine(seed, kind, n):
    rng = np.random.default_rng(seed)
    p = Path(rng.uniform(0, 100, 3), rng.uniform(0, 100, 3), rng.uniform(0, 100, (n, 3)), kind)
    d = p.dense()
    step = np.linalg.norm(np.diff(d, axis=0), axis=1)
    assert len(d) >= 1000
    assert step.max() < 0.25
    np.testing.assert_allclose(d[0], p.start, atol=1e-9)
    np.testing.assert_allclose(d[-1], p.end, atol=1e-9)
    # the exported samples measure the path's arc length (chords fall short by ~(h k)^2/24;
    # these random paths are far more contorted than any planned leg)
    assert polyline_length(d) <= p.length * (1 + 1e-9)
    assert polyline_length(d) == pytest.approx(p.length, rel=2e-3)


def test_fit_follows_a_smooth_seed_closely():
    """The refiners' least-squares start: 16 control points fitted to a 3-waypoint seed."""
    seed = Path([0, 0, 0], [50, 60, 20], [[10, 25, 15], [30, 30, 25], [45, 45, 22]], "interp")
    q = Path.fit(seed.dense(0.1), 16, "bspline")
    np.testing.assert_allclose(q.start, seed.start)
    np.testing.assert_allclose(q.end, seed.end)
    assert q.length == pytest.approx(seed.length, rel=5e-3)
    dev = np.linalg.norm(q.dense(min_points=500)[:, None] - seed.dense(0.05)[None], axis=2)
    assert dev.min(axis=1).max() < 0.3


def test_round_trip_and_geometry_helpers():
    p = Path([0, 0, 0], [10, 0, 0], [[5, 5, 0]], "interp")
    q = Path.from_dict(p.to_dict())
    np.testing.assert_array_equal(q.points, p.points)
    assert p.max_curvature() > 0
    assert Path.straight([0, 0, 0], [10, 0, 0]).max_curvature() == pytest.approx(0, abs=1e-9)
    assert p.turn_angles().max() < 0.2  # smooth: small turn between 400 samples
    with pytest.raises(ValueError, match="spacing"):
        p.dense(0)


def test_zero_length_leg():
    p = Path.straight([1, 2, 3], [1, 2, 3])
    assert p.length == pytest.approx(0, abs=1e-9)
    assert p.dense().shape == (1000, 3)
