"""trajopt.base.spline: the fixed cubic B-spline basis of Eqs. 8-10."""

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from trajopt import SplineBasis, basis


def test_interp_basis_reproduces_scipy_interpolation():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 100, (5, 3))
    t = np.linspace(0, 1, 37)
    ref = make_interp_spline(np.linspace(0, 1, 5), pts, k=3)(t)
    np.testing.assert_allclose(basis(5).at(t) @ pts, ref, atol=1e-10)


def test_interp_passes_through_its_points_and_ends():
    b = basis(5, "interp")
    np.testing.assert_allclose(b.at(b.nodes()), np.eye(5), atol=1e-12)


def test_bspline_basis_is_a_partition_of_unity_and_clamped():
    for m in (4, 8, 16, 30):
        b = basis(m, "bspline")
        a = b.at(np.linspace(0, 1, 101))
        np.testing.assert_allclose(a.sum(axis=1), 1.0, atol=1e-12)
        assert np.all(a >= -1e-12)
        np.testing.assert_allclose(a[0], np.eye(m)[0], atol=1e-12)
        np.testing.assert_allclose(a[-1], np.eye(m)[-1], atol=1e-12)


def test_matrix_is_cached_read_only_and_population_matmul():
    b = basis(5)
    m1, m2 = b.matrix(100), b.matrix(100)
    assert m1 is m2 and not m1.flags.writeable and m1.shape == (100, 5)
    pop = np.random.default_rng(1).uniform(0, 1, (7, 5, 3))
    out = m1 @ pop
    assert out.shape == (7, 100, 3)
    np.testing.assert_allclose(out[3], m1 @ pop[3])


def test_low_point_counts_lower_the_degree_and_bad_kinds_fail():
    assert SplineBasis(2).degree == 1
    assert SplineBasis(3).degree == 2
    assert SplineBasis(5).degree == 3
    with pytest.raises(ValueError, match="at least 2"):
        SplineBasis(1)
    with pytest.raises(ValueError, match="kind"):
        SplineBasis(5, "nurbs")


def test_derivative_matches_finite_difference():
    b = basis(6, "bspline")
    pts = np.random.default_rng(2).uniform(0, 10, (6, 3))
    t = np.linspace(0.05, 0.95, 9)
    h = 1e-6
    fd = (b.at(t + h) @ pts - b.at(t - h) @ pts) / (2 * h)
    np.testing.assert_allclose(b.derivative_at(t) @ pts, fd, atol=1e-4)
