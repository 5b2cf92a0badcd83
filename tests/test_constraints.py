"""trajopt.feasibility.constraints and trajopt.cost.objective: Eqs. 5-7, the dense check, the PSO fitness."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import (
    Environment,
    GaussianHills,
    Hill,
    LegObjective,
    Path,
    Workspace,
    check,
    check_samples,
    polyline_length,
    violations,
)

PEAK = GaussianHills((Hill((50, 50), 60, (1.5, 1.5)),))  # narrow steep peak
ENV = Environment(PEAK, Workspace((0, 0, 0), (100, 100, 100)), clearance=0.5)


def test_margin_ramps_from_endpoints():
    s, e = np.array([0, 0, 0.0]), np.array([100, 0, 0.0])
    assert ENV.margin(s, s, e) == 0
    assert ENV.margin(e, s, e) == 0
    assert ENV.margin([0.5, 0, 0], s, e) == pytest.approx(0.5 * 0.5 / ENV.ramp)
    assert ENV.margin([50, 0, 0], s, e) == pytest.approx(0.5)
    assert ENV.ramp == 2.0
    assert Environment(PEAK, clearance=2.0).ramp == 8.0
    assert Environment(PEAK, clearance=0.0).ramp == 1.0
    assert Environment(PEAK, clearance=0.5, ramp=2.0).ramp == 2.0


def test_ground_level_leg_with_a_climb_is_clear():
    # take off from the ground, fly at ~5, land on the ground: clear
    p = Path([10, 10, 0], [50, 10, 0], [[12, 10, 5], [30, 10, 6], [48, 10, 5]], "interp")
    rep = check(ENV, p)
    assert rep.feasible, rep.summary()
    assert rep.min_clearance > 0.5


def test_tunnelling_through_a_narrow_peak_is_caught():
    # a straight line straight through the peak at height 30
    p = Path.straight([20, 50, 30], [80, 50, 30])
    rep = check(ENV, p)
    assert not rep.feasible
    assert rep.n_under_terrain > 0
    assert rep.min_clearance < 0
    assert 48 < rep.where[0] < 52
    assert "NOT clear" in rep.summary()
    # a sparse 10-sample penalty can miss it entirely: that is why the dense check exists
    depth, count = violations(ENV, p.sample(10)[None], p.start, p.end)
    assert depth[0] == 0 and count[0] == 0


def test_out_of_bounds_is_reported():
    p = Path([10, 10, 10], [90, 10, 10], [[50, -20, 10]], "interp")
    rep = check(ENV, p)
    assert not rep.feasible and rep.n_out_of_bounds > 0 and rep.max_bound_violation > 10


def test_nan_path_is_never_feasible():
    p = Path([0, 0, 0], [10, 10, 10], [[np.nan, 1, 1]])
    assert not check(ENV, p).feasible


def test_check_samples_and_report_round_trip():
    p = Path([10, 10, 0], [50, 10, 0], [[12, 10, 5], [30, 10, 6], [48, 10, 5]], "interp")
    rep = check_samples(ENV, p.dense())
    assert rep.feasible
    from trajopt import FeasibilityReport

    assert FeasibilityReport.from_dict(rep.to_dict()) == rep


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 100_000))
def test_objective_fast_path_equals_reference(seed):
    """LegObjective's buffered inner loop computes exactly polyline_length + violations."""
    rng = np.random.default_rng(seed)
    hills = GaussianHills(tuple(Hill(tuple(rng.uniform(0, 100, 2)), rng.uniform(10, 80),
                                     tuple(rng.uniform(1, 12, 2))) for _ in range(4)))
    env = Environment(hills, Workspace((0, 0, 0), (100, 100, 100)), rng.uniform(0, 2))
    obj = LegObjective(env, rng.uniform(0, 100, 3), rng.uniform(0, 100, 3), 3, 60, safety=0.0)
    w = rng.uniform(-20, 120, (int(rng.integers(1, 40)), 9))
    length, depth, count = obj.parts(w)
    pts = obj.samples(w)
    d2, c2 = violations(env, pts, obj.start, obj.end)
    np.testing.assert_allclose(length, polyline_length(pts), rtol=1e-12)
    np.testing.assert_allclose(depth, d2, rtol=1e-9, atol=1e-9)
    np.testing.assert_array_equal(count, c2)
    f = obj(w)
    np.testing.assert_allclose(f, length + obj.depth_weight * depth + obj.count_weight * count)
    # the same object answers the same way on a second call (buffers reused, not stale)
    np.testing.assert_array_equal(obj(w), f)


def test_objective_path_and_bounds():
    obj = LegObjective(ENV, [0, 0, 0], [10, 10, 10], 3)
    lo, hi = obj.bounds()
    assert lo.shape == (9,) and hi.shape == (9,)
    w = np.arange(9.0)
    p = obj.path(w)
    np.testing.assert_array_equal(p.waypoints, w.reshape(3, 3))
    np.testing.assert_allclose(obj.samples(w[None])[0], p.sample(100))
