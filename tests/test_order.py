"""The visiting order (swarm/planning/order.py): exact Held-Karp, LKH, planned leg matrix, --order."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.planning.order import (
    EXACT_MAX,
    OrderError,
    brute_force,
    held_karp,
    lkh,
    path_length,
    plan_order,
    shortest_path,
)
from swarm.scenarios.scenario import random_scenario
from swarm.strategy.mission import plan_mission


@st.composite
def matrices(draw, max_fires=8):
    n = draw(st.integers(0, max_fires))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    d = rng.uniform(0.5, 20.0, (n + 1, n + 1))
    if draw(st.booleans()):
        d = (d + d.T) / 2  # planned legs are nearly symmetric; test both
    if n >= 2 and draw(st.booleans()):
        i, j = rng.integers(1, n + 1, 2)
        if i != j:
            d[i, j] = np.inf  # a leg that could not be made clear
    return d


@settings(max_examples=60, deadline=None)
@given(matrices())
def test_held_karp_is_optimal_against_brute_force(d):
    order, cost = held_karp(d)
    bo, bc = brute_force(d)
    assert sorted(order) == list(range(1, d.shape[0]))
    assert cost == pytest.approx(bc, rel=1e-12, abs=1e-12)
    assert path_length(d, order) == pytest.approx(cost, rel=1e-12, abs=1e-12)


@settings(max_examples=40, deadline=None)
@given(matrices())
def test_lkh_is_a_permutation_and_no_longer_than_file_order(d):
    n = d.shape[0] - 1
    order, cost = lkh(d)
    assert sorted(order) == list(range(1, n + 1))
    assert cost <= path_length(d, range(1, n + 1)) + 1e-9


def test_lkh_finds_the_optimum_on_small_instances():
    rng = np.random.default_rng(3)
    for n in range(3, 9):
        for _ in range(5):
            d = rng.uniform(1, 10, (n + 1, n + 1))
            assert lkh(d)[1] == pytest.approx(brute_force(d)[1], rel=1e-9)


def test_shortest_path_switches_to_lkh_beyond_the_exact_limit():
    rng = np.random.default_rng(0)
    small = rng.uniform(1, 10, (EXACT_MAX + 1, EXACT_MAX + 1))
    assert shortest_path(small)[2] == "held-karp"
    big = rng.uniform(1, 10, (EXACT_MAX + 6, EXACT_MAX + 6))
    order, cost, solver = shortest_path(big)
    assert solver == "lkh" and sorted(order) == list(range(1, EXACT_MAX + 6))


def test_bad_matrices_are_refused():
    with pytest.raises(OrderError, match="square"):
        held_karp(np.ones((2, 3)))
    with pytest.raises(OrderError, match=">= 0"):
        held_karp(np.array([[0, -1.0], [1, 0]]))


@pytest.fixture(scope="module")
def six_fires():
    sc = random_scenario(11, n_hills=4, n_fires=6, narrow=0.0)
    return sc, plan_order(sc, "shortest", seed=0, n_jobs=1, refine="none")


def test_shortest_order_is_optimal_on_the_planned_legs(six_fires):
    sc, (order, mat) = six_fires
    d = mat.lengths
    assert d.shape == (7, 7) and np.all(np.isfinite(d[:, 1:][~np.eye(7, dtype=bool)[:, 1:]]))
    best = min(path_length(d, p) for p in itertools.permutations(range(1, 7)))
    assert order.length == pytest.approx(best, rel=1e-12)
    assert order.optimal and order.solver == "held-karp"
    assert order.length <= order.given_length
    assert order.given_length == pytest.approx(path_length(d, range(1, 7)))


def test_mission_flies_the_shortest_order(six_fires):
    sc, (order, _) = six_fires
    m = plan_mission(sc, refine="none", order="shortest", n_jobs=1)
    given = plan_mission(sc, refine="none", order="given")
    assert [leg.target for leg in m.legs] == list(order.names)
    assert m.length == pytest.approx(order.length, rel=1e-9)
    assert m.legs[0].source == "start"
    for a, b in zip(m.legs[:-1], m.legs[1:]):
        assert a.target == b.source and a.end == b.start
    d = m.to_dict(samples=False)
    assert d["order"] == list(order.names) and d["order_detail"]["how"] == "shortest"
    assert given.to_dict(samples=False)["order"] == [f.name for f in sc.fires]


def test_unknown_order_is_refused(paper):
    with pytest.raises(ValueError, match="order: unknown order 'longest'"):
        plan_order(paper, "longest")
    with pytest.raises(ValueError, match="order"):
        plan_mission(paper, order="random")


def test_command_takes_the_order(tmp_path, capsys):
    import json

    from swarm.cli import main

    sc = random_scenario(5, n_hills=3, n_fires=3, narrow=0.0)
    f = tmp_path / "three.toml"
    f.write_text(sc.to_toml())
    assert main(["mission", "--scenario", str(f), "--out", str(tmp_path), "--refine", "none",
                 "--order", "shortest", "--no-dispatch", "--no-figures", "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert "order shortest (held-karp, optimal)" in out
    d = json.loads((tmp_path / "mission.json").read_text())
    assert d["order_detail"]["length"] <= d["order_detail"]["given_length"] + 1e-9
    assert "dispatch" not in d
