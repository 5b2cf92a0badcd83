"""The artificial bee colony (swarm/optimisers/abc.py, Eqs. 11-13): known optima, reproducibility, ask/tell."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.optimisers.abc import (
    ABC,
    ABCParams,
    ABCResult,
    fitness,
    minimize,
    selection_probabilities,
)
from trajopt.base.result import SolverResult


def sphere(X):
    return np.sum(X * X, axis=1)


def rosenbrock(X):
    return np.sum(100.0 * (X[:, 1:] - X[:, :-1] ** 2) ** 2 + (1.0 - X[:, :-1]) ** 2, axis=1)


def rastrigin(X):
    return 10.0 * X.shape[1] + np.sum(X * X - 10.0 * np.cos(2.0 * np.pi * X), axis=1)


# -- known optima, stated tolerances and budgets ---------------------------------------------
# Budgets: 25 sources, 25 onlookers, so about 50 evaluations per cycle.


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sphere_10d_to_1e_15_in_500_cycles(seed):
    r = minimize(sphere, -5.12 * np.ones(10), 5.12 * np.ones(10), ABCParams(iterations=500),
                 seed=seed)
    assert r.success
    assert r.fun < 1e-15
    assert np.max(np.abs(r.x)) < 1e-7


@pytest.mark.parametrize("seed", range(5))
def test_rosenbrock_2d_to_1e_2_in_1000_cycles(seed):
    r = minimize(rosenbrock, [-5, -5], [5, 5], ABCParams(iterations=1000), seed=seed)
    assert r.fun < 1e-2
    assert np.max(np.abs(r.x - 1.0)) < 0.15


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_rastrigin_5d_global_minimum_in_500_cycles(seed):
    r = minimize(rastrigin, -5.12 * np.ones(5), 5.12 * np.ones(5), ABCParams(iterations=500),
                 seed=seed)
    assert r.fun < 1e-8  # the global minimum 0, not one of the 11^5 local ones
    assert np.max(np.abs(r.x)) < 1e-4


# -- reproducibility and the ask/tell loop ---------------------------------------------------


def test_same_seed_bit_identical_and_different_seed_differs():
    kw = dict(params=ABCParams(sources=10, iterations=60))
    a = minimize(rastrigin, -5 * np.ones(3), 5 * np.ones(3), seed=7, **kw)
    b = minimize(rastrigin, -5 * np.ones(3), 5 * np.ones(3), seed=7, **kw)
    c = minimize(rastrigin, -5 * np.ones(3), 5 * np.ones(3), seed=8, **kw)
    assert np.array_equal(a.x, b.x) and a.fun == b.fun
    assert np.array_equal(a.history, b.history)
    assert (a.nfev, a.scouts) == (b.nfev, b.scouts)
    assert not np.array_equal(a.history, c.history)


def test_generator_seed_is_used_not_copied():
    g = np.random.default_rng(3)
    a = minimize(sphere, [-1, -1], [1, 1], ABCParams(iterations=5), seed=g)
    b = minimize(sphere, [-1, -1], [1, 1], ABCParams(iterations=5), seed=g)
    assert not np.array_equal(a.history, b.history)  # the generator moved on


def test_ask_tell_loop_reproduces_minimize():
    prm = ABCParams(sources=8, iterations=40, limit=5)
    ref = minimize(rastrigin, -5 * np.ones(2), 5 * np.ones(2), prm, seed=11)
    abc = ABC(-5 * np.ones(2), 5 * np.ones(2), prm, seed=11)
    phases = set()
    while abc.k < prm.iterations:
        phases.add(abc.phase)
        X = abc.ask()
        X[:] = 99.0  # ask returns a copy: scribbling on it changes nothing
        abc.tell(rastrigin(abc.ask()))
    assert phases == {"init", "employed", "onlooker", "scout"}
    res = abc.result()
    assert np.array_equal(res.x, ref.x) and np.array_equal(res.history, ref.history)
    assert res.nfev == ref.nfev and res.scouts == ref.scouts > 0


def test_batch_sizes_per_phase():
    abc = ABC([0, 0, 0], [1, 1, 1], ABCParams(sources=6, onlookers=4), seed=0)
    assert abc.ask().shape == (6, 3)  # the initial sources
    abc.tell(sphere(abc.ask()))
    assert abc.phase == "employed" and abc.ask().shape == (6, 3)
    abc.tell(sphere(abc.ask()))
    assert abc.phase == "onlooker" and abc.ask().shape == (4, 3)
    with pytest.raises(ValueError, match="expected 4 values"):
        abc.tell(np.zeros(3))


def test_employed_candidate_changes_exactly_one_dimension():
    abc = ABC(-np.ones(5), np.ones(5), ABCParams(sources=10), seed=1)
    abc.tell(sphere(abc.ask()))
    v = abc.ask()
    changed = np.count_nonzero(v != abc.x, axis=1)
    assert np.all(changed <= 1) and np.count_nonzero(changed) >= 8  # phi = 0 is measure zero


@settings(max_examples=25, deadline=None)
@given(
    lo=st.lists(st.floats(-100, 100), min_size=1, max_size=4),
    width=st.floats(1e-3, 50),
    seed=st.integers(0, 2**32 - 1),
)
def test_every_asked_point_stays_in_the_box(lo, width, seed):
    lo = np.asarray(lo)
    hi = lo + width
    abc = ABC(lo, hi, ABCParams(sources=5, limit=2), seed=seed)
    for _ in range(40):
        X = abc.ask()
        assert np.all(X >= lo) and np.all(X <= hi)
        abc.tell(-np.sum(X, axis=1))  # pushes toward the upper corner: clipping is exercised


# -- the onlooker rule, scouts, budget -------------------------------------------------------


def test_fitness_eq_12():
    f = np.array([0.0, 1.0, 3.0, -2.0, np.inf, np.nan])
    assert np.allclose(fitness(f), [1.0, 0.5, 0.25, 3.0, 0.0, 0.0])
    assert fitness(5.0).shape == ()


def test_selection_probabilities_eq_12():
    assert np.allclose(selection_probabilities([1, 3]), [0.25, 0.75])
    assert np.allclose(selection_probabilities([0, 0, 0, 0]), 0.25)
    with pytest.raises(ValueError, match="abc.fit"):
        selection_probabilities([1, -1])


def test_onlookers_prefer_fitter_sources():
    # Source 0 is far better than the others: onlookers should crowd onto it (Eq. 12).
    counts = np.zeros(4)
    for seed in range(30):
        abc = ABC(np.zeros(1), np.ones(1), ABCParams(sources=4, onlookers=40), seed=seed)
        abc.tell(np.array([0.0, 9.0, 9.0, 9.0]))
        abc.tell(np.full(4, 100.0))  # employed candidates all worse: sources unchanged
        counts += np.bincount(abc._owner, minlength=4)
    share = counts / counts.sum()
    expected = fitness([0.0, 9, 9, 9]) / fitness([0.0, 9, 9, 9]).sum()  # 1 vs 0.1: 10/13
    assert abs(share[0] - expected[0]) < 0.05


def test_flat_function_abandons_sources():
    r = minimize(lambda X: np.zeros(len(X)), [0, 0], [1, 1],
                 ABCParams(sources=5, iterations=50, limit=3), seed=0)
    # no candidate ever improves, so a scout flies on almost every cycle
    assert r.scouts >= 40 and r.fun == 0.0


def test_nan_is_inf_and_all_nan_fails_as_data():
    half = minimize(lambda X: np.where(X[:, 0] > 0.5, np.nan, sphere(X)), [0, 0], [1, 1],
                    ABCParams(sources=6, iterations=30), seed=0)
    assert half.success and half.x[0] <= 0.5
    none = minimize(lambda X: np.full(len(X), np.nan), [0], [1],
                    ABCParams(sources=4, iterations=5), seed=0)
    assert not none.success and none.status == "no_finite_value" and none.fun == np.inf


def test_max_nfev_and_callback_stop_early():
    r = minimize(sphere, [-1, -1], [1, 1], ABCParams(sources=10, iterations=1000), seed=0,
                 max_nfev=105)
    assert r.status == "max_nfev" and 105 <= r.nfev < 105 + 10
    assert len(r.history) == r.iterations
    r = minimize(sphere, [-1, -1], [1, 1], ABCParams(sources=10, iterations=1000), seed=0,
                 callback=lambda abc: abc.k >= 7)
    assert r.status == "callback" and r.iterations == 7


def test_x0_seeds_the_colony():
    r = minimize(sphere, -np.ones(3), np.ones(3), ABCParams(sources=5, iterations=1), seed=0,
                 x0=np.zeros(3))
    assert r.fun == 0.0 and np.array_equal(r.x, np.zeros(3))


def test_result_shape_mirrors_pso():
    r = minimize(sphere, [-1, -1], [1, 1], ABCParams(sources=5, iterations=30), seed=0)
    assert isinstance(r, ABCResult) and isinstance(r, SolverResult)
    assert r.iterations == 30 and r.history.shape == (30,)
    assert np.all(np.diff(r.history) <= 0)  # best so far never worsens
    assert 1 <= r.converged_at <= 30 and r.time_s >= 0
    assert r.history[-1] == r.fun


@pytest.mark.parametrize(
    "kw, word",
    [({"sources": 1}, "abc.sources"), ({"iterations": 0}, "abc.iterations"),
     ({"limit": 0}, "abc.limit"), ({"onlookers": 0}, "abc.onlookers")],
)
def test_bad_params_are_refused(kw, word):
    with pytest.raises(ValueError, match=word):
        ABCParams(**kw)


def test_bad_bounds_are_refused():
    with pytest.raises(ValueError, match="abc.bounds"):
        ABC([0, 1], [1, 1])
    with pytest.raises(ValueError, match="abc.bounds"):
        ABC([0, 0], [1, np.inf])
    with pytest.raises(ValueError, match="abc.max_nfev"):
        minimize(sphere, [0], [1], max_nfev=0)
