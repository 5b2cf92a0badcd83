"""trajopt.refinement.nlp: CasADi/IPOPT refinement (Eqs. 4-10 under Eqs. 5-7)."""

from __future__ import annotations

import numpy as np
import pytest

import swarm
import trajopt
from trajopt import Path, check
from trajopt.refinement.nlp import NLPRefiner
from trajopt.refinement.refine import lifted_line, make_refiner
from trajopt.refinement.registry import refine
from trajopt.refinement.restarts import multistart

# PSO seeds of the paper's legs (paper preset, seed 0; 3 interp waypoints, rounded): fixed
# here so these tests do not move with the PSO.
PAPER_SEEDS = {
    ("start", "F1"): [[27.25, 34.87, 23.85], [38.0, 51.74, 25.97], [36.88, 55.95, 26.7]],
    ("F1", "F2"): [[46.23, 44.91, 30.97], [44.47, 35.74, 31.94], [43.37, 31.77, 31.08]],
    ("F2", "F3"): [[51.36, 22.47, 44.47], [54.63, 23.1, 42.67], [68.84, 32.62, 43.7]],
    ("F3", "F4"): [[61.5, 46.37, 45.24], [55.4, 46.68, 48.36], [46.58, 48.06, 48.24]],
    ("F4", "F5"): [[43.27, 63.71, 49.24], [46.81, 66.46, 48.54], [60.26, 68.12, 45.25]],
}
# best known lengths (docs/architecture.md, "Reference lengths"; F2 -> F3 is 52.62-52.64: the lower end is used)
BEST_KNOWN = {("start", "F1"): 79.53, ("F1", "F2"): 39.37, ("F2", "F3"): 52.62,
              ("F3", "F4"): 62.49, ("F4", "F5"): 54.28}


@pytest.fixture(scope="module")
def paper():
    return swarm.load_scenario("yan2024")


@pytest.fixture(scope="module")
def legs(paper):
    seq = paper.waypoints_sequence()
    out = {}
    for (a, pa), (b, pb) in zip(seq[:-1], seq[1:]):
        out[(a, b)] = Path(pa, pb, PAPER_SEEDS[(a, b)])
    return out


@pytest.fixture(scope="module")
def nlp(paper):
    return make_refiner("nlp", paper.environment)


@pytest.fixture(scope="module")
def refined(nlp, legs):
    return {k: nlp.solve(seed) for k, seed in legs.items()}


def test_seeds_are_feasible(paper, legs):
    for seed in legs.values():
        assert check(paper.environment, seed).feasible


@pytest.mark.parametrize("leg", list(BEST_KNOWN))
def test_paper_legs_reach_best_known(refined, legs, leg):
    r = refined[leg]
    assert r.success, r.message
    assert r.method == "nlp" and r.status == "Solve_Succeeded"
    assert r.feasible and r.report.feasible
    assert not r.kept_seed and r.improved
    assert r.length <= BEST_KNOWN[leg] * (1 + 5e-4)  # within 0.05 % of the best known
    assert r.length <= legs[leg].length  # never worse than a feasible seed
    assert r.length == pytest.approx(r.path.length, rel=0, abs=0)
    assert r.path.kind == "bspline" and r.n_points == len(r.path.points)
    assert len(r.history) >= 1 and np.all(np.isfinite(r.history))
    assert r.iterations >= 1 and r.rounds >= 1 and r.time_s > 0


def test_refined_paths_pass_ten_times_denser_check(paper, refined):
    for r in refined.values():
        assert check(paper.environment, r.path, spacing=0.005).feasible


def test_endpoints_are_kept(refined, legs):
    for k, r in refined.items():
        np.testing.assert_array_equal(r.path.start, legs[k].start)
        np.testing.assert_array_equal(r.path.end, legs[k].end)


def test_infeasible_seed_is_repaired(paper, nlp):
    # the straight line start -> F1 cuts through mountain M1 (Table 1)
    seq = dict(paper.waypoints_sequence())
    seed = Path.straight(seq["start"], seq["F1"])
    assert not check(paper.environment, seed).feasible
    r = nlp.solve(seed)
    assert r.success and r.feasible and r.improved and not r.kept_seed
    assert r.length <= BEST_KNOWN[("start", "F1")] * (1 + 5e-4)


def test_max_iter_is_a_failure_that_keeps_the_seed(paper, legs):
    ref = NLPRefiner(paper.environment, n_samples=64, max_iter=1, max_rounds=1)
    seed = legs[("F2", "F3")]
    r = ref.solve(seed)
    assert not r.success
    assert r.solver_status == "Maximum_Iterations_Exceeded"
    assert r.kept_seed and r.path is seed and r.length == seed.length
    assert r.report.feasible == check(paper.environment, seed).feasible
    assert "Maximum_Iterations_Exceeded" in r.message


def test_same_inputs_same_result(paper, nlp, legs, refined):
    seed = legs[("start", "F1")]
    again = nlp.solve(seed)
    np.testing.assert_array_equal(again.path.points, refined[("start", "F1")].path.points)
    fresh = NLPRefiner(paper.environment).solve(seed)
    np.testing.assert_array_equal(fresh.path.points, again.path.points)


def test_refine_convenience_reuses_the_cached_refiner(paper, nlp, legs, refined):
    assert make_refiner("nlp", paper.environment) is nlp
    r = refine(paper.environment, legs[("F1", "F2")], "nlp")
    np.testing.assert_array_equal(r.path.points, refined[("F1", "F2")].path.points)


def test_mx_graph_matches_sx(paper, legs):
    seed = legs[("F2", "F3")]
    sx = NLPRefiner(paper.environment, n_samples=64, symbolic="SX").solve(seed)
    mx = NLPRefiner(paper.environment, n_samples=64, symbolic="MX").solve(seed)
    assert sx.success and mx.success
    assert mx.length == pytest.approx(sx.length, rel=1e-6)


def test_heightmap_terrain(paper, legs, refined):
    """A Heightmap sampled from Eq. 1 on a 1-unit grid: bspline interpolant in the graph."""
    env = paper.environment
    axis = np.linspace(0.0, 100.0, 101)
    hm = trajopt.Heightmap.from_function(env.terrain, axis, axis)
    env_hm = trajopt.Environment(hm, env.workspace, env.clearance)
    r = NLPRefiner(env_hm, n_samples=128).solve(legs[("F2", "F3")])
    assert r.success, r.message
    assert check(env_hm, r.path, spacing=0.005).feasible
    assert r.length == pytest.approx(refined[("F2", "F3")].length, rel=5e-3)


class _NaNHills(trajopt.GaussianHills):
    """Eq. 1 that turns to NaN in x > 30 (in numpy and in CasADi alike)."""

    def height(self, x, y):
        z = super().height(x, y)
        return np.where(np.asarray(x) > 30.0, np.nan, z)

    def gradient(self, x, y):
        gx, gy = super().gradient(x, y)
        bad = np.asarray(x) > 30.0
        return np.where(bad, np.nan, gx), np.where(bad, np.nan, gy)

    def casadi(self, x, y):
        import casadi as ca

        return ca.if_else(x > 30.0, np.nan, super().casadi(x, y))


def test_nan_terrain_is_a_failure_not_an_exception(paper, legs):
    env = paper.environment
    bad = trajopt.Environment(_NaNHills(env.terrain.hills), env.workspace, env.clearance)
    seed = legs[("F2", "F3")]
    r = NLPRefiner(bad, n_samples=64).solve(seed)
    assert not r.success and r.kept_seed and r.path is seed
    assert r.status == "Invalid_Number"


def test_bad_options_are_refused(paper):
    with pytest.raises(ValueError, match="n_points"):
        NLPRefiner(paper.environment, n_points=2)
    with pytest.raises(ValueError, match="symbolic"):
        NLPRefiner(paper.environment, symbolic="JIT")
    with pytest.raises(ValueError, match="seed"):
        NLPRefiner(paper.environment).solve("not a path")


def test_multistart_is_the_best_known_reference(paper, refined):
    seq = dict(paper.waypoints_sequence())
    ms = multistart(paper.environment, seq["F2"], seq["F3"], offsets=(0.0, 0.2, -0.2))
    assert ms.success and ms.best is not None
    assert ms.length == min(r.length for r in ms.results if r.feasible)
    assert len(ms.results) == len(ms.starts) == 3
    assert ms.length <= 52.64 * (1 + 5e-4)
    assert ms.to_dict()["best"]["feasible"]


def test_lifted_line_is_a_clear_straight_seed(paper):
    env = paper.environment
    seq = dict(paper.waypoints_sequence())
    p = lifted_line(env, seq["start"], seq["F1"])
    assert p.kind == "bspline" and len(p.points) == 24
    np.testing.assert_array_equal(p.start, seq["start"])
    np.testing.assert_array_equal(p.end, seq["F1"])
    assert check(env, p).feasible
    # the horizontal track stays on the straight line start -> F1
    d = (seq["F1"] - seq["start"])[:2]
    n = np.array([-d[1], d[0]]) / np.linalg.norm(d)
    assert np.abs((p.dense()[:, :2] - seq["start"][:2]) @ n).max() < 0.5
