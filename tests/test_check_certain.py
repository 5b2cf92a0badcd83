"""The dense check is certain for any terrain, and the margin ramp models take-off and arrival.

issue 8: "A path called clear that is not (needle terrain)" and "Short legs never get their
clearance, yet are called clear".
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import Environment, GaussianHills, Heightmap, Hill, Path, Workspace, check
from trajopt.feasibility.constraints import check_samples, check_spacing

NEEDLE = GaussianHills((Hill((50, 50), 90, (0.01, 0.01)),))
NEEDLE_ENV = Environment(NEEDLE, Workspace((0, 0, 0), (100, 100, 100)), clearance=0.5)


def test_needle_under_a_straight_line_is_not_clear():
    # issue 8's scenario: a straight leg at z = 5, 85 units under a needle peak
    p = Path.straight([10, 50, 5], [90, 50, 5])
    old = check_samples(NEEDLE_ENV, p.dense(0.05, 2000), p.start, p.end)  # the old fixed rule
    assert old.feasible  # ... stepped right over the needle
    rep = check(NEEDLE_ENV, p)
    assert not rep.feasible
    assert rep.n_under_terrain > 0 and rep.min_slack < -80
    assert abs(rep.where[0] - 50) < 0.05


def test_spacing_follows_the_narrowest_feature():
    assert check_spacing(NEEDLE_ENV) == pytest.approx(0.01 / 8)
    flat = Environment(GaussianHills(()), Workspace((0, 0, 0), (1000, 1000, 1000)))
    assert check_spacing(flat) == pytest.approx(0.5)  # 0.05 per 100 units of workspace
    x = np.arange(0.0, 101.0, 1.0)
    hm = Heightmap(x, x, np.zeros((len(x), len(x))))
    tall = Workspace((0, 0, 0), (100, 100, 1000))
    assert check_spacing(Environment(hm, tall)) == pytest.approx(0.25)  # a quarter cell


def test_a_clear_pass_beside_the_needle_is_proven():
    p = Path.straight([10, 50.5, 5], [90, 50.5, 5])
    rep = check(NEEDLE_ENV, p)
    assert rep.feasible, rep.summary()
    assert rep.n_uncertain == 0


def test_unprovable_stretch_counts_as_not_clear():
    # a path that grazes the margin: with no budget to split, it cannot be proven
    env = Environment(GaussianHills((Hill((50, 50), 20, (10, 10)),)), clearance=0.5)
    top = 20 + 0.5 + 1e-4
    p = Path([40, 50, top], [60, 50, top], [[50, 50, top]], "bspline")
    assert not check(env, p, budget=0).feasible
    assert check(env, p, budget=0).n_uncertain > 0


@settings(max_examples=12, deadline=None)
@given(st.integers(0, 10_000))
def test_clear_means_clear_on_narrow_random_terrain(seed):
    """Whenever the check says clear, a brute-force sampling 50x finer finds nothing."""
    rng = np.random.default_rng(seed)
    hills = tuple(Hill(tuple(rng.uniform(20, 80, 2)), rng.uniform(10, 90),
                       tuple(rng.uniform(0.05, 0.5, 2))) for _ in range(3))
    env = Environment(GaussianHills(hills), Workspace((0, 0, 0), (100, 100, 100)), 0.5)
    a = np.r_[rng.uniform(0, 100, 2), rng.uniform(0, 10)]
    b = np.r_[rng.uniform(0, 100, 2), rng.uniform(0, 10)]
    p = Path(a, b, rng.uniform([0, 0, 1], [100, 100, 12], (3, 3)), "interp")
    rep = check(env, p)
    if rep.feasible:
        fine = check_samples(env, p.dense(check_spacing(env) / 50, 10_000), p.start, p.end)
        assert fine.feasible, (rep.summary(), fine.summary())


# -- the ramp: take-off and arrival only ---------------------------------------------------


def test_short_leg_gets_the_full_margin_in_its_middle():
    flat = GaussianHills(())
    env = Environment(flat, Workspace((-100, -100, 0), (1000, 1000, 1000)), clearance=30)
    a, b = np.array([0.0, 0, 0]), np.array([200.0, 0, 0])
    assert env.ramp == 120  # 4 x clearance: the take-off distance
    assert env.ramp_length(a, b) == pytest.approx(50)  # a quarter of the 200-unit leg
    assert env.margin([100, 0, 26.2], a, b) == pytest.approx(30)
    # a 200-unit leg 26.2 above the ground (issue 8's DEM case) is not clear
    p = Path(a, b, [[2, 0, 26.2], [100, 0, 26.2], [198, 0, 26.2]], "interp")
    assert not check(env, p).feasible
    # climbing to 31 is clear, with at least the clearance in the middle
    q = Path(a, b, [[25, 0, 31], [100, 0, 31], [175, 0, 31]], "interp")
    rep = check(env, q)
    assert rep.feasible, rep.summary()
    assert rep.min_clearance >= 30


def test_a_very_short_leg_still_asks_the_full_clearance():
    env = Environment(GaussianHills(()), Workspace((0, 0, 0), (100, 100, 100)), clearance=0.5)
    a, b = np.array([10.0, 10, 0]), np.array([11.0, 10, 0])
    assert env.ramp_length(a, b) == pytest.approx(0.25)  # a quarter of the leg
    assert env.margin([10.5, 10, 0.4], a, b) == pytest.approx(0.5)
    # the column over an endpoint is its take-off corridor: a vertical climb is clear
    assert env.margin([10, 10, 3], a, b) == 0
    hop = Path(a, b, [[10, 10, 0.6], [10.5, 10, 0.7], [11, 10, 0.6]], "bspline")
    rep = check(env, hop)
    assert rep.feasible, rep.summary()
    assert rep.min_clearance >= 0.5


def test_clearance_that_cannot_fit_under_the_ceiling_is_refused():
    ws = Workspace((0, 0, 0), (100, 100, 100))
    with pytest.raises(ValueError, match=r"^planner\.clearance: 1e\+06 does not fit"):
        Environment(GaussianHills(()), ws, clearance=1e6)
    # a plateau at 70 everywhere leaves 30 units: 40 cannot fit
    plateau = GaussianHills((), base=70.0)
    with pytest.raises(ValueError, match="planner.clearance"):
        Environment(plateau, ws, clearance=40)
    Environment(GaussianHills(()), ws, clearance=40)  # fits: accepted


def test_planned_short_leg_is_clear_with_its_full_clearance():
    from swarm.planning.planner import plan_leg

    env = Environment(GaussianHills(()), Workspace((0, 0, 0), (100, 100, 100)), clearance=40)
    plan = plan_leg(env, [10, 10, 0], [60, 10, 0], seed=1)
    assert plan.feasible, plan.report.summary()
    assert plan.report.min_clearance >= 40 - 1e-6


def test_a_path_along_a_workspace_wall_is_proven_by_the_convex_hull():
    # refined control points are clipped onto the box: the curve may run along a wall
    env = Environment(GaussianHills((Hill((50, 50), 30, (8, 8)),)), Workspace(), 0.5)
    p = Path([0, 0, 0], [0, 60, 0], [[0, 5, 3], [0, 30, 3], [0, 55, 3]], "bspline")
    rep = check(env, p)
    assert rep.feasible and rep.n_uncertain == 0, rep.summary()
    q = Path([0, 0, 0], [0, 60, 0], [[-1, 5, 3], [0, 30, 3], [0, 55, 3]], "bspline")
    assert not check(env, q).feasible  # a wall crossed is still caught
