"""UAV allocation (swarm/fires/allocation.py, Eq. 12): Hamilton vs the MILP, following, assignment."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linear_sum_assignment

from swarm.fires.allocation import (
    Allocation,
    AllocationError,
    assign,
    fire_table,
    milp,
    proportional,
    quotas,
    simulate_following,
    travel_costs,
)
from swarm.fires.fire import assess_all
from swarm.scenarios.scenario import load_scenario
from trajopt.base.result import SolverResult

YAN = load_scenario("yan2024")
ALABAMA = [1500, 1500, 900, 500, 500, 200]

controls = st.lists(
    st.one_of(
        st.floats(0, 1e6, allow_nan=False, allow_infinity=False),
        st.integers(0, 6).map(float),  # small integers: many exact ties
    ),
    min_size=1,
    max_size=25,
).filter(lambda f: any(v > 0 for v in f))


# -- the paper's numbers ---------------------------------------------------------------------


def test_table3_fires_with_20_uavs():
    t = fire_table(YAN, 20)
    rows = t.rows()
    assert [(r["area"], r["severity"], r["control"]) for r in rows] == [
        (11787, 67, 789729), (6692, 71, 475132), (7323, 37, 270951), (2121, 75, 159075),
        (20207, 80, 1616560)]
    assert [r["proportional"] for r in rows] == [5, 3, 1, 1, 10] == [r["milp"] for r in rows]
    total = 789729 + 475132 + 270951 + 159075 + 1616560
    assert rows[4]["probability"] == pytest.approx(1616560 / total)
    fires = t.to_dict()  # mission.json's "fires" list (docs/mission-json.md)
    assert set(fires[0]) >= {"name", "hill", "area", "severity", "control", "probability",
                             "uavs"}
    assert fires[0]["uavs"] == {"proportional": 5, "milp": 5}
    json.dumps(fires)
    text = t.to_text()
    assert "1616560" in text and "F5" in text and "M5" in text


@pytest.mark.parametrize("method", [proportional, milp])
def test_alabama_paradox_regression(method):
    a25, a26 = method(ALABAMA, 25), method(ALABAMA, 26)
    assert a25.counts == (7, 7, 4, 3, 3, 1)
    assert a26.counts == (8, 8, 5, 2, 2, 1)  # one more seat, yet fires 4 and 5 lose one
    assert a25.success and a26.success and not a25.tied and not a26.tied


# -- properties ------------------------------------------------------------------------------


@settings(max_examples=150, deadline=None)
@given(f=controls, n=st.integers(1, 500), m=st.integers(0, 3))
def test_proportional_sums_to_n_and_respects_the_quota(f, n, m):
    a = proportional(f, n, m)
    if n < m * len(f):
        assert not a.success and a.status == "infeasible" and a.counts == ()
        return
    c = np.asarray(a.counts)
    assert a.success and c.sum() == n and np.all(c >= m)
    q = np.asarray(a.quotas)
    assert q.sum() == pytest.approx(n)
    if m == 0:  # Hamilton satisfies the quota rule: floor(q) <= n_i <= ceil(q)
        assert np.all(c >= np.floor(q)) and np.all(c <= np.ceil(q))


@settings(max_examples=100, deadline=None)
@given(f=controls, n=st.integers(1, 300), m=st.integers(0, 3))
def test_proportional_equals_milp_up_to_ties(f, n, m):
    a, b = proportional(f, n, m), milp(f, n, m)
    assert a.success == b.success
    if not a.success:
        assert "infeasible" in a.message and "infeasible" in b.message
        return
    assert sum(b.counts) == n and min(b.counts) >= m
    assert a.objective == pytest.approx(b.objective, abs=1e-7)  # both optimal
    assert a.tied == b.tied
    if not a.tied:
        assert a.counts == b.counts


@settings(max_examples=15, deadline=None)
@given(f=controls, n=st.integers(1, 300))
def test_tight_and_plain_milp_share_the_optimum(f, n):
    assert milp(f, n, tight=True).objective == pytest.approx(milp(f, n, tight=False).objective,
                                                             abs=1e-7)


def test_tie_rule_larger_control_then_first_listed():
    assert proportional([1, 1], 1).counts == (1, 0)  # equal: the first listed
    a = proportional([1, 1, 2, 2], 3)  # quotas 0.5, 0.5, 1, 1: exact tie at 0.5
    assert a.counts == (1, 0, 1, 1) and a.tied
    b = milp([1, 1], 1)
    assert b.tied and b.objective == 1.0 and sorted(b.counts) == [0, 1]
    assert not proportional([1, 2], 1).tied


def test_minimum_per_fire():
    a = proportional([100, 1, 1, 1, 50, 50], 10, min_per_fire=1)
    assert a.counts == (3, 1, 1, 1, 2, 2)
    b = milp([100, 1, 1, 1, 50, 50], 10, min_per_fire=1)
    assert b.objective == pytest.approx(a.objective)
    assert proportional(ALABAMA, 26, min_per_fire=2).counts == (8, 8, 4, 2, 2, 2)
    zero = proportional([5, 0, 5], 4, min_per_fire=1)  # a fire with F = 0 still gets m
    assert zero.counts[1] == 1 and sum(zero.counts) == 4


@pytest.mark.parametrize("method", [proportional, milp])
def test_infeasible_minimum_is_said_not_hidden(method):
    a = method(ALABAMA, 11, min_per_fire=2)
    assert not a.success and a.status == "infeasible" and a.counts == ()
    assert "n_uavs=11 is fewer than 6 fires x min_per_fire=2 = 12" in a.message
    with pytest.raises(AllocationError, match="infeasible"):
        a.check()


# -- bad input -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "control, n, kw, word",
    [
        ([], 5, {}, "control: needs at least one fire"),
        ([1, float("nan")], 5, {}, "control: values must be finite, got nan at index 1"),
        ([1, float("inf")], 5, {}, "control: values must be finite"),
        ([3, -1], 5, {}, "control: values must be >= 0, got -1.0 at index 1"),
        ([0, 0], 5, {}, "control: at least one value must be positive"),
        ([[1, 2]], 5, {}, "control: need a 1-D"),
        ("abc", 5, {}, "control: need numbers"),
        ([1, 2], 0, {}, "n_uavs: must be an integer >= 1, got 0"),
        ([1, 2], 2.5, {}, "n_uavs"),
        ([1, 2], True, {}, "n_uavs"),
        ([1, 2], 5, {"min_per_fire": -1}, "min_per_fire"),
    ],
)
@pytest.mark.parametrize("method", [proportional, milp])
def test_bad_input_one_line_error_naming_argument(method, control, n, kw, word):
    with pytest.raises(AllocationError, match=word) as e:
        method(control, n, **kw)
    assert "\n" not in str(e.value) and isinstance(e.value, ValueError)


def test_unknown_solver_is_refused():
    with pytest.raises(AllocationError, match="solver: 'GUROBO' is not an installed"):
        milp([1, 2], 3, solver="GUROBO")
    with pytest.raises(AllocationError, match="solver"):
        milp([1, 2], 3, solver="OSQP")  # installed, but no integers


def test_another_mip_solver_agrees():
    assert milp(ALABAMA, 26, solver="SCIPY").counts == (8, 8, 5, 2, 2, 1)


def test_assessments_are_accepted_as_control_and_results_serialise():
    fires = assess_all(YAN)
    a = proportional(fires, 20)
    assert a.counts == proportional([f.control for f in fires], 20).counts
    b = milp(fires, 20)
    for r in (a, b):
        assert isinstance(r, Allocation) and isinstance(r, SolverResult)
        d = json.loads(json.dumps(r.to_dict()))
        assert d["counts"] == [5, 3, 1, 1, 10] and d["method"] in ("proportional", "milp")
    assert b.iterations >= 0 and b.time_s >= 0
    p, q = quotas(fires, 20)
    assert p.sum() == pytest.approx(1) and q == pytest.approx(20 * p)


# -- the stochastic reading of Eq. 12 --------------------------------------------------------


def test_following_mean_converges_to_the_quotas():
    s = simulate_following(ALABAMA, 25, trials=20_000, seed=0)
    assert s.counts.shape == (20_000, 6) and np.all(s.counts.sum(axis=1) == 25)
    assert np.allclose(s.mean, s.quotas, atol=5 * s.standard_error.max())
    assert s.max_z < 5
    assert s.mean_deviation > s.hamilton_deviation  # one random draw strays from Hamilton
    assert 0 <= s.hamilton_rate < 0.05
    few = simulate_following(ALABAMA, 25, trials=100, seed=0)
    assert np.abs(few.mean - few.quotas).max() > np.abs(s.mean - s.quotas).max()
    again = simulate_following(ALABAMA, 25, trials=100, seed=0)
    assert np.array_equal(few.counts, again.counts)
    json.dumps(s.to_dict())


# -- per-UAV assignment ----------------------------------------------------------------------


def _instance(u, f, seed):
    rng = np.random.default_rng(seed)
    pos = np.c_[rng.uniform(0, 100, (u, 2)), rng.uniform(0, 10, u)]
    fp = np.c_[rng.uniform(0, 100, (f, 2)), rng.uniform(0, 50, f)]
    return travel_costs(pos, fp), rng.lognormal(0, 1, f)


def _cheapest_with_counts(c, counts):
    cols = np.repeat(np.arange(c.shape[1]), counts)
    r, k = linear_sum_assignment(c[:, cols])
    return c[r, cols[k]].sum()


@pytest.mark.parametrize("seed", range(4))
def test_assignment_meets_the_targets_at_least_travel(seed):
    c, f = _instance(30, 4, seed)
    a = assign(c, f)
    assert a.success and a.counts == proportional(f, 30).counts == a.targets
    assert a.deviation == 0 and len(a.fire_of) == 30 and min(a.fire_of) >= 0
    assert np.bincount(a.fire_of, minlength=4).tolist() == list(a.counts)
    # the cheapest UAVs for those counts (an independent check by the Hungarian method)
    assert a.travel == pytest.approx(_cheapest_with_counts(c, a.counts), rel=1e-9)
    assert a.travel == pytest.approx(c[np.arange(30), a.fire_of].sum())


def test_small_weight_trades_the_goal_for_travel():
    c, f = _instance(30, 4, 0)
    strict, loose = assign(c, f), assign(c, f, weight=1.0)
    assert loose.travel < strict.travel and loose.deviation > 0
    assert loose.objective <= strict.travel + 1.0 * strict.deviation + 1e-6
    assert any("travel saved" in n for n in loose.notes)
    free = assign(c, f, weight=0.0)  # no goal: every UAV to its nearest fire
    assert free.fire_of == tuple(int(j) for j in np.argmin(c, axis=1))


def test_brute_force_on_a_tiny_instance():
    c, f = _instance(6, 2, 5)
    a = assign(c, f, weight=7.0)
    t = np.asarray(a.targets)
    best = min(
        c[np.arange(6), list(x)].sum() + 7.0 * np.abs(np.bincount(x, minlength=2) - t).sum()
        for x in itertools.product(range(2), repeat=6)
    )
    assert a.objective == pytest.approx(best)


def test_endurance_moves_uavs_and_says_why():
    c = np.array([[10.0, 90.0]] * 6 + [[50.0, 50.0]] * 4)  # six UAVs cannot reach fire 1
    a = assign(c, [1.0, 1.0], endurance=60.0)
    assert a.targets == (5, 5) and a.counts == (6, 4) and a.reachable == (10, 4)
    assert any("only 4 UAVs can reach it" in n for n in a.notes)
    assert any("can reach no other fire" in n for n in a.notes)
    idle = assign(np.vstack([c, [[np.inf, 99.0]]]), [1.0, 1.0], endurance=60.0)
    assert idle.fire_of[-1] == -1 and sum(idle.counts) == 10
    assert any("idle" in n for n in idle.notes)


def test_assignment_infeasible_and_bad_input():
    c = np.array([[10.0, 90.0], [10.0, 90.0], [10.0, 20.0]])
    a = assign(c, [1, 1], endurance=50.0, min_per_fire=2)
    assert not a.success and "fire 1 is within reach of 1 UAVs" in a.message
    assert not assign(np.full((2, 2), 99.0), [1, 1], endurance=5.0).success
    # Hall's condition fails: both fires reachable by two, but the same single UAV
    hall = assign(np.array([[1.0, 1.0], [1.0, 99.0], [1.0, 99.0]]), [1, 1], endurance=5.0,
                  min_per_fire=2)
    assert not hall.success and hall.status == "infeasible"
    with pytest.raises(AllocationError, match="costs: need shape"):
        assign(np.zeros((3, 3)), [1, 1])
    with pytest.raises(AllocationError, match="costs: values"):
        assign(-np.ones((3, 2)), [1, 1])
    with pytest.raises(AllocationError, match="endurance"):
        assign(np.ones((3, 2)), [1, 1], endurance=[1, 2])
    with pytest.raises(AllocationError, match="weight"):
        assign(np.ones((3, 2)), [1, 1], weight=-1)
    json.dumps(assign(np.ones((3, 2)), [1, 1]).to_dict())


def test_travel_costs():
    c = travel_costs([[0, 0, 0], [3, 4, 0]], [[0, 0, 0], [0, 0, 12]])
    assert c.shape == (2, 2) and c[1, 0] == 5.0 and c[1, 1] == 13.0
    planned = travel_costs([[0, 0, 0]], [[3, 4, 0]], lengths=[[7.5]])
    assert planned[0, 0] == 7.5
    kept = travel_costs([[0, 0, 0]], [[3, 4, 0]], lengths=[[np.nan]])
    assert kept[0, 0] == 5.0
    with pytest.raises(AllocationError, match="uav_positions"):
        travel_costs([[0, 0]], [[0, 0, 0]])


@settings(max_examples=10, deadline=None)
@given(u=st.integers(5, 40), f=st.integers(1, 6), seed=st.integers(0, 1000))
def test_assignment_property_every_uav_once_counts_are_targets(u, f, seed):
    c, w = _instance(u, f, seed)
    assume(w.sum() > 0)
    a = assign(c, w)
    assert a.success and sum(a.counts) == u and a.counts == a.targets


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_fire_table_names_the_fire_whose_control_is_not_finite():
    # issue 8: "control: values must be finite, got nan" named no fire (and came after the
    # planning); a scenario built past the loader's bounds overflows A_f
    from dataclasses import replace

    from swarm.fires.fire import FireError
    from trajopt import GaussianHills, Hill
    from trajopt.feasibility.environment import Environment

    t = GaussianHills((Hill((50, 50), 1e308, (40, 40)),), 0.0)
    # clearance 0: no path is planned here, and no clearance fits under such a mountain
    s = replace(YAN, environment=Environment(t, YAN.workspace, 0.0), fires=YAN.fires[:1])
    with pytest.raises(FireError, match=r"fires\[0\] \(F1\): F_contrl = A_f x S_f is inf"):
        fire_table(s)


@settings(max_examples=30, deadline=None)
@given(f=controls, n=st.integers(1, 300), m=st.integers(0, 3), tight=st.booleans())
def test_direct_highs_equals_the_cvxpy_programme(f, n, m, tight):
    """HIGHS is posed to highspy directly; the cvxpy form (on SciPy's HiGHS) is the same
    programme: the same status and optimum, and the same counts unless the instance ties."""
    a, b = milp(f, n, m, tight=tight), milp(f, n, m, solver="SCIPY", tight=tight)
    assert a.success == b.success and (a.status == b.status or not a.success)
    if a.success:
        assert a.objective == pytest.approx(b.objective, abs=1e-7)
        assert a.tied or a.counts == b.counts


def test_both_milp_paths_solve_a_near_tie_to_optimality():
    # found by the property test above: at scipy's default 1e-4 gap the cvxpy path stopped
    # at (2, 1, 1), 1.9999855, above the optimum (1, 2, 1), 1.9999797
    a = milp([689615.0, 689616.0, 6.0], 4, 1)
    b = milp([689615.0, 689616.0, 6.0], 4, 1, solver="SCIPY")
    assert a.counts == b.counts == (1, 2, 1)
    assert a.objective == pytest.approx(b.objective, abs=1e-12)


def test_milp_on_highs_needs_no_cvxpy():
    import subprocess
    import sys

    code = ("import sys; from swarm.fires.allocation import milp; "
            "a = milp([3.0, 1.0, 2.0], 7); "
            "print(a.counts, 'cvxpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "(4, 1, 2) False"
