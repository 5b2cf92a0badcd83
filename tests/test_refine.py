"""trajopt.refinement.refine: the shared result, the factory, and properties of both refiners."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_nlp import PAPER_SEEDS

import swarm
from swarm.planning.planner import plan_leg
from trajopt import Path, check, lifted_line
from trajopt.refinement.nlp import NLPRefiner
from trajopt.refinement.refine import METHODS, RefineResult, discretisation, energy, make_refiner
from trajopt.refinement.scp import SCPRefiner


@pytest.fixture(scope="module")
def paper():
    return swarm.load_scenario("yan2024")


@pytest.fixture(scope="module")
def seed(paper):
    seq = dict(paper.waypoints_sequence())
    return Path(seq["F1"], seq["F2"], PAPER_SEEDS[("F1", "F2")])


def test_factory_makes_each_method(paper):
    assert isinstance(make_refiner("nlp", paper.environment), NLPRefiner)
    assert isinstance(make_refiner("scp", paper.environment), SCPRefiner)
    assert set(METHODS) == {"nlp", "scp"}


def test_factory_refuses_unknown_method(paper):
    with pytest.raises(ValueError, match="'ipopt'"):
        make_refiner("ipopt", paper.environment)


def test_factory_caches_per_environment_and_options(paper):
    env = paper.environment
    a = make_refiner("nlp", env, n_points=12)
    assert make_refiner("nlp", env, n_points=12) is a
    assert make_refiner("nlp", env, n_points=14) is not a
    assert make_refiner("scp", env, n_points=12) is not a


def test_the_cache_holds_refiners_with_dict_and_list_options(paper):
    """Issue 21, defect 5: an ``ipopt`` dict or a ``path_constraints`` list made the key
    unhashable and the refiner was silently rebuilt on every call (every leg)."""
    env = paper.environment

    def no_op(env, P, disc):
        return P[0, 0], -1e9, 1e9

    kw = {"ipopt": {"print_level": 0, "mu_strategy": "adaptive"}, "path_constraints": [no_op]}
    a = make_refiner("nlp", env, **kw)
    assert make_refiner("nlp", env, ipopt={"mu_strategy": "adaptive", "print_level": 0},
                        path_constraints=[no_op]) is a
    assert make_refiner("nlp", env, ipopt={"print_level": 1},
                        path_constraints=[no_op]) is not a
    assert make_refiner("scp", env, osqp={"eps_abs": 1e-6}) is make_refiner(
        "scp", env, osqp={"eps_abs": 1e-6})
    with pytest.raises(ValueError, match="refine option ipopt.x"):
        make_refiner("nlp", env, ipopt={"x": bytearray(b"1")})


@pytest.mark.parametrize("method", METHODS)
def test_to_dict_is_the_mission_json_refined_block(paper, seed, method):
    r = make_refiner(method, paper.environment).solve(seed)
    assert isinstance(r, RefineResult)
    d = r.to_dict()
    for key in ("method", "status", "length", "time_s", "feasible", "min_clearance", "samples"):
        assert key in d
    assert d["method"] == method and d["feasible"] is True
    samples = np.asarray(d["samples"])
    assert samples.shape[0] >= 1000 and samples.shape[1] == 3
    assert np.linalg.norm(np.diff(samples, axis=0), axis=1).max() < 0.25
    # length is the arc length of that same path
    seg = np.linalg.norm(np.diff(samples, axis=0), axis=1).sum()
    assert d["length"] == pytest.approx(seg, rel=1e-4)
    json.dumps(d)  # plain JSON types only
    assert "samples" not in r.to_dict(samples=False)


def test_energy_is_the_sampled_sum_of_squared_segments():
    disc = discretisation(10, 64, 512)
    rng = np.random.default_rng(0)
    P = rng.uniform(0, 100, size=(10, 3))
    p = Path(P[0], P[-1], P[1:-1], "bspline").sample(512)
    assert energy(disc.Q, P) == pytest.approx(511 * (np.diff(p, axis=0) ** 2).sum(), rel=1e-10)
    # Cauchy-Schwarz: energy >= length^2 of the sampled polyline
    assert energy(disc.Q, P) >= np.linalg.norm(np.diff(p, axis=0), axis=1).sum() ** 2


def test_refiner_shares_no_state_between_calls(paper, seed):
    """Solving another leg in between does not change a result (same inputs, same result)."""
    seq = dict(paper.waypoints_sequence())
    other = Path(seq["F4"], seq["F5"], PAPER_SEEDS[("F4", "F5")])
    for method in METHODS:
        ref = make_refiner(method, paper.environment)
        first = ref.solve(seed)
        ref.solve(other)
        again = ref.solve(seed)
        np.testing.assert_array_equal(first.path.points, again.path.points)
        assert first.status == again.status


# --------------------------------------------------------------------------------------------
# property: over varied scenarios (many hills, narrow peaks, blocked legs)


@settings(max_examples=8, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(scenario=st.integers(0, 10_000), leg=st.integers(0, 5))
def test_refined_paths_are_verified_and_never_worse(scenario, leg):
    sc = swarm.random_scenario(scenario, n_fires=(2, 3))
    env = sc.environment
    seq = sc.waypoints_sequence()
    k = leg % (len(seq) - 1)
    plan = plan_leg(env, seq[k][1], seq[k + 1][1], "paper", seed=0)
    for method in METHODS:
        r = make_refiner(method, env).solve(plan.path)
        assert isinstance(r, RefineResult)
        assert r.report.feasible == check(env, r.path).feasible
        if r.feasible and not r.kept_seed:
            # every refined path called feasible passes the check at ten times the density
            assert check(env, r.path, spacing=0.005).feasible, (method, r.message)
        if plan.feasible:
            assert r.feasible
            assert r.length <= plan.length
        if not r.success:
            assert r.kept_seed and r.path is plan.path
        assert math.isfinite(r.time_s)


def test_a_start_that_cannot_beat_the_best_stops_early(paper, seed):
    """``solve(beat=...)``: a round already no shorter than the length to beat ends the
    refinement (Not_Competitive: not a success, the seed kept, the round's path kept as the
    unchecked candidate); a reachable length to beat changes nothing."""
    ref = NLPRefiner(paper.environment)
    full = ref.solve(seed)
    assert full.success
    lost = ref.solve(seed, beat=0.5 * full.length)
    assert lost.status == "Not_Competitive" and not lost.success
    assert lost.kept_seed and lost.path is seed and lost.candidate is not None
    assert lost.candidate_report is None and lost.rounds == 1
    assert lost.candidate.length >= 0.5 * full.length
    same = ref.solve(seed, beat=2.0 * full.length)
    assert same.success and same.length == full.length
    with pytest.raises(ValueError, match="seed_report"):
        ref.solve(seed, seed_report="clear")


def test_pruning_keeps_the_multistart_best(paper):
    """The mission's multi-start with and without pruning the losing starts: the same kept
    path on every paper leg (pruning only skips work that could not win)."""
    from trajopt.refinement.restarts import line_starts, refine_starts

    env = paper.environment
    ref = make_refiner("nlp", env)
    seq = paper.waypoints_sequence()
    for (_, a), (_, b) in zip(seq[:-1], seq[1:]):
        starts = line_starts(env, a, b, ref.n_points, (0.0, 0.2, -0.2, 0.35))
        pruned = refine_starts(ref, starts, distinct=True)
        full = refine_starts(ref, starts, distinct=True, prune=False)
        assert pruned.feasible and full.feasible
        assert pruned.length == pytest.approx(full.length, rel=1e-9)
        assert check(env, pruned.path).feasible


def test_fallback_starts_are_refined_only_when_nothing_before_them_is_clear(paper):
    """refine_starts(fallback=...): after a clear result the fallback is never consumed (not
    even built); when no start gives a clear path, the fallback starts are refined by the
    same rules and the best of them is kept."""
    from trajopt.refinement.restarts import line_starts, refine_starts

    env = paper.environment
    ref = make_refiner("nlp", env)
    (_, a), (_, b) = paper.waypoints_sequence()[:2]
    built = []

    def lazy():
        for lab, p in line_starts(env, a, b, ref.n_points, (0.2, -0.2)):
            built.append(lab)
            yield lab, p

    clear = refine_starts(ref, line_starts(env, a, b, ref.n_points, (0.0,)), fallback=lazy())
    assert clear.feasible and built == [] and clear.labels == ("line+0.00",)
    # a first start that goes straight through the hills at ground level and cannot be
    # repaired within one round: the fallback takes over
    ground = Path.straight(np.asarray(a, float), np.asarray(b, float), ref.n_points - 2,
                           kind="bspline")
    weak = make_refiner("nlp", env, max_rounds=1, max_iter=1)
    rescued = refine_starts(weak, [("flat", ground)], fallback=lazy())
    assert not rescued.results[0].report.feasible
    assert built == ["line+0.20", "line-0.20"]
    assert rescued.labels[0] == "flat" and set(rescued.labels[1:]) <= {"line+0.20", "line-0.20"}
    # a lifted line is clear to begin with: it is kept even when its own solve stops early
    assert rescued.feasible and rescued.best_label in ("line+0.20", "line-0.20")


def test_a_verified_path_whose_back_offs_grew_is_polished_at_twice_the_samples(paper):
    """The refiner's final round on the paper's F2 -> F3 from the lifted line, whose rounds
    raise the constraints between samples: once more at twice the samples with the
    back-offs cut to a quarter, kept because it verifies, passes the dense check and is
    shorter; ``polish=False`` keeps the back-offs. Without grown back-offs (F1 -> F2) no
    polish."""
    env = paper.environment
    seq = paper.waypoints_sequence()
    (_, a), (_, b) = seq[2], seq[3]
    start = lifted_line(env, a, b)
    plain = NLPRefiner(env, polish=False).solve(start)
    done = NLPRefiner(env).solve(start)
    assert plain.success and done.success
    assert plain.max_backoff > 2 * plain_safety(env) and not plain.info["polished"]
    assert done.info["polished"] and done.n_samples == 2 * plain.n_samples
    assert done.rounds == plain.rounds + 1 and done.max_backoff < plain.max_backoff
    assert check(env, done.path).feasible and done.length < plain.length
    (_, a), (_, b) = seq[1], seq[2]
    flat = NLPRefiner(env).solve(lifted_line(env, a, b))
    assert flat.success and not flat.info["polished"]
    assert flat.max_backoff <= 2 * plain_safety(env)


def plain_safety(env):
    return NLPRefiner(env).safety


def test_a_multistart_polishes_only_the_result_it_keeps(paper):
    """refine_starts rule 7: every start is refined without the polish; the kept result is
    polished afterwards (here it changes: F2 -> F3 from the lifted lines), and no result
    keeps the refiner's resume state."""
    from trajopt.refinement.restarts import line_starts, refine_starts

    env = paper.environment
    ref = make_refiner("nlp", env)
    seq = paper.waypoints_sequence()
    (_, a), (_, b) = seq[2], seq[3]
    ms = refine_starts(ref, line_starts(env, a, b, ref.n_points, (0.0, -0.35)), prefer_first=0)
    assert ms.feasible and ms.best.info["polished"]
    assert all(not r.info["polished"] for r in ms.results if r is not ms.best)
    assert all(r._resume is None for r in ms.results)
    alone = NLPRefiner(env, polish=False).solve(line_starts(env, a, b, ref.n_points, (0.0,))[0][1])
    assert ms.length < alone.length and check(env, ms.path).feasible


@pytest.mark.parametrize("error, data", [(RuntimeError("Error in Function::call"), True),
                                         (FloatingPointError("overflow"), True),
                                         (TypeError("unsupported operand"), False),
                                         (KeyError("n_samples"), False),
                                         (NotImplementedError(), False)])
def test_a_solver_failure_is_data_and_a_bug_propagates(paper, seed, error, data):
    """Issue 21, defect 12: ``Refiner.solve`` caught every Exception, so a bug in a round
    became a "failed solve" (status Solver_Error) and the mission went on with the seed."""
    from trajopt.refinement.nlp import NLPRefiner

    class Broken(NLPRefiner):
        def _solve_round(self, *args, **kwargs):
            raise error

    ref = Broken(paper.environment)
    if data:
        r = ref.solve(seed)
        assert not r.success and r.status == "Solver_Error" and r.kept_seed
    else:
        with pytest.raises(type(error)):
            ref.solve(seed)



def test_the_resume_state_is_a_named_dataclass(paper, seed):
    """Issue 21, "the refiner's resume state becomes a dataclass, not a 10-tuple": a
    verified solve keeps a :class:`trajopt.refinement.refiner.ResumeState` for :meth:`Refiner.polish`,
    whose fields are named; the polish uses it once."""
    from trajopt.refinement.refiner import ResumeState

    ref = NLPRefiner(paper.environment, polish=False)
    r = ref.solve(seed)
    assert r.success and isinstance(r._resume, ResumeState)
    st = r._resume
    assert st.seed is seed and st.rounds == r.rounds and st.iterations == r.iterations
    assert st.last.points.shape == (ref.n_points, 3) and len(st.history) >= 1
    p = ref.polish(r)
    assert p._resume is None and p.report.feasible and p.length <= r.length
