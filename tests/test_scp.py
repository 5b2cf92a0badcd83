"""trajopt.refinement.scp: sequential convex programming on cvxpy/OSQP (same problem as trajopt.refinement.nlp)."""

from __future__ import annotations

import numpy as np
import pytest
from test_nlp import BEST_KNOWN, PAPER_SEEDS

import swarm
import trajopt
from trajopt import Path, check
from trajopt.refinement.refine import make_refiner
from trajopt.refinement.registry import refine
from trajopt.refinement.scp import SCPRefiner


@pytest.fixture(scope="module")
def paper():
    return swarm.load_scenario("yan2024")


@pytest.fixture(scope="module")
def legs(paper):
    seq = paper.waypoints_sequence()
    return {(a, b): Path(pa, pb, PAPER_SEEDS[(a, b)])
            for (a, pa), (b, pb) in zip(seq[:-1], seq[1:])}


@pytest.fixture(scope="module")
def refined(paper, legs):
    scp = make_refiner("scp", paper.environment)
    return {k: scp.solve(seed) for k, seed in legs.items()}


@pytest.fixture(scope="module")
def refined_nlp(paper, legs):
    nlp = make_refiner("nlp", paper.environment)
    return {k: nlp.solve(seed) for k, seed in legs.items()}


@pytest.mark.parametrize("leg", list(BEST_KNOWN))
def test_paper_legs_match_the_nlp(refined, refined_nlp, legs, leg):
    r = refined[leg]
    assert r.success, r.message
    assert r.method == "scp" and r.status == "Converged"
    assert r.feasible and not r.kept_seed
    assert r.length <= refined_nlp[leg].length * (1 + 1e-3)  # within 0.1 % of the NLP
    assert r.length <= BEST_KNOWN[leg] * (1 + 5e-4)
    assert r.length <= legs[leg].length
    assert np.all(np.isfinite(r.history)) and len(r.history) >= 1


def test_refined_paths_pass_ten_times_denser_check(paper, refined):
    for r in refined.values():
        assert check(paper.environment, r.path, spacing=0.005).feasible


def test_qp_is_built_once_and_dpp(paper):
    scp = SCPRefiner(paper.environment)
    qp = scp.build(64)
    assert qp.problem.is_dpp()
    assert scp.build(64) is qp


def test_max_iter_is_a_failure_that_keeps_the_seed(paper, legs):
    seed = legs[("start", "F1")]
    r = SCPRefiner(paper.environment, n_samples=64, max_iter=1, max_rounds=1).solve(seed)
    assert not r.success and r.kept_seed and r.path is seed
    assert r.solver_status == "Max_Iterations"


def test_same_inputs_same_result(paper, legs, refined):
    seed = legs[("F2", "F3")]
    again = refine(paper.environment, seed, "scp")
    np.testing.assert_array_equal(again.path.points, refined[("F2", "F3")].path.points)


def test_heightmap_terrain(paper, legs, refined):
    env = paper.environment
    axis = np.linspace(0.0, 100.0, 101)
    hm = trajopt.Heightmap.from_function(env.terrain, axis, axis)
    env_hm = trajopt.Environment(hm, env.workspace, env.clearance)
    r = SCPRefiner(env_hm, n_samples=128).solve(legs[("F2", "F3")])
    assert r.success, r.message
    assert check(env_hm, r.path, spacing=0.005).feasible
    assert r.length == pytest.approx(refined[("F2", "F3")].length, rel=5e-3)


def test_nan_terrain_is_a_failure_not_an_exception(paper, legs):
    from test_nlp import _NaNHills

    env = paper.environment
    bad = trajopt.Environment(_NaNHills(env.terrain.hills), env.workspace, env.clearance)
    seed = legs[("F2", "F3")]
    r = SCPRefiner(bad, n_samples=64).solve(seed)
    assert not r.success and r.kept_seed and r.path is seed
    assert r.solver_status == "Invalid_Number"


def test_bad_options_are_refused(paper):
    with pytest.raises(ValueError, match="penalty"):
        SCPRefiner(paper.environment, penalty=0.0)
    with pytest.raises(ValueError, match="max_iter"):
        SCPRefiner(paper.environment, max_iter=0)
