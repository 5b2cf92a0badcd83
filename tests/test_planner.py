"""swarm.planning.planner: PSO legs judged by the dense check only."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm import random_scenario
from swarm.planning.planner import plan_leg
from trajopt import Environment, GaussianHills, Hill, Workspace, check


def test_paper_legs_are_clear_and_near_the_straight_line(paper_env, paper):
    seq = paper.waypoints_sequence()
    for (_, a), (_, b) in zip(seq[:-1], seq[1:]):
        plan = plan_leg(paper_env, a, b, "constriction", seed=0)
        assert plan.feasible, plan.report.summary()
        straight = np.linalg.norm(b - a)
        assert straight - 1e-9 <= plan.length <= 1.15 * straight
        d = plan.to_dict()
        assert len(d["samples"]) >= 1000
        assert np.linalg.norm(np.diff(d["samples"], axis=0), axis=1).max() < 0.25
        assert d["feasible"] is True and len(d["history"]) == d["iterations"] == 100


def test_same_seed_bit_identical(paper_env):
    a = plan_leg(paper_env, [0, 0, 0], [44, 59, 30], "paper", seed=42)
    b = plan_leg(paper_env, [0, 0, 0], [44, 59, 30], "paper", seed=42)
    np.testing.assert_array_equal(a.path.waypoints, b.path.waypoints)
    np.testing.assert_array_equal(a.result.history, b.result.history)


def _wall():
    """A thin ridge (narrow peaks 1 apart) across a 40 x 40 box."""
    hills = tuple(Hill((20, y), 30, (0.8, 0.8)) for y in np.arange(0, 41, 1.0))
    return Environment(GaussianHills(hills), Workspace((0, 0, 0), (40, 40, 60)), 0.5)


def test_a_thin_ridge_is_crossed_not_tunnelled():
    env = _wall()
    plan = plan_leg(env, [5, 20, 5], [35, 20, 5], "constriction", seed=0)
    assert plan.penalty_samples >= 4 * 30 / 0.8  # SAMPLES_PER_FEATURE per narrowest spread
    assert plan.feasible, plan.report.summary()
    assert plan.path.dense()[:, 2].max() > 40  # over the ridge (crest ~42.7)


def test_tunnelling_is_caught_by_the_dense_check_and_retried(monkeypatch):
    """With the adaptive sampling switched off, 12 penalty samples let PSO tunnel through
    the ridge; the dense check refuses that and the planner retries with 3x the samples."""
    import swarm.planning.planner as planner

    monkeypatch.setattr(planner, "SAMPLES_PER_FEATURE", 0.0)
    env = _wall()
    first = plan_leg(env, [5, 20, 5], [35, 20, 5], "constriction", samples=12, seed=0,
                     max_rounds=1)
    assert not first.feasible and first.report.n_under_terrain > 0
    plan = plan_leg(env, [5, 20, 5], [35, 20, 5], "constriction", samples=12, seed=0,
                    max_rounds=4)
    assert plan.rounds >= 2 and plan.penalty_samples > 12
    assert plan.feasible == check(env, plan.path).feasible


def test_infeasible_leg_says_so():
    """A ceiling below the ridge: nothing is clear; feasible is False, not an exception."""
    hills = tuple(Hill((50, y), 95, (3, 3)) for y in np.arange(-10, 111, 3.0))
    env = Environment(GaussianHills(hills), Workspace((0, 0, 0), (100, 100, 60)), 0.5)
    plan = plan_leg(env, [20, 50, 5], [80, 50, 5], "paper", seed=0, max_rounds=2,
                    iterations=30)
    assert not plan.feasible
    d = plan.to_dict(samples=False)
    assert d["feasible"] is False and d["status"] == "infeasible" and "NOT clear" in d["message"]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10**6))
def test_property_feasible_paths_pass_a_ten_times_denser_check(seed):
    """Every PSO path reported feasible passes the independent check at 10x the density."""
    sc = random_scenario(seed, n_fires=(2, 3))
    seq = sc.waypoints_sequence()
    (_, a), (_, b) = seq[0], seq[1]
    plan = plan_leg(sc.environment, a, b, "constriction", seed=seed, iterations=40)
    fine = check(sc.environment, plan.path, spacing=0.005, min_points=20000)
    if plan.feasible:
        assert fine.feasible, fine.summary()
    assert plan.report.feasible == plan.feasible


def test_overrides_and_bad_preset(paper_env):
    plan = plan_leg(paper_env, [0, 0, 0], [42, 20, 35], "paper", particles=10, iterations=5,
                    seed=0)
    assert plan.result.iterations == 5 and plan.result.nfev == 50
    with pytest.raises(ValueError, match="preset"):
        plan_leg(paper_env, [0, 0, 0], [1, 1, 1], "bogus")


def test_a_leg_that_is_a_point_has_length_zero(paper_env):
    plan = plan_leg(paper_env, [10, 10, 5], [10, 10, 5], "paper", seed=0)
    assert plan.length == 0 and plan.feasible and plan.result.status == "trivial"
    d = plan.to_dict()
    assert len(d["samples"]) >= 1000 and d["samples"][0] == d["samples"][-1]
