"""swarm.optimisers.pso: Eqs. 2-3, presets, ask/tell, reproducibility."""

import numpy as np
import pytest

from swarm.optimisers.pso import PRESETS, PSO, PSOParams, minimize, preset, settled_at


def sphere(x):
    return (x * x).sum(axis=1)


def rastrigin(x):
    return 10 * x.shape[1] + (x * x - 10 * np.cos(2 * np.pi * x)).sum(axis=1)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_minimise_the_sphere(name):
    r = minimize(sphere, -5 * np.ones(5), 5 * np.ones(5), name, seed=0)
    assert r.success and r.iterations == 100 and r.nfev == 5000
    # w = 1.2 keeps the paper preset exploring (it never contracts), so it stays coarse
    tol = {"paper": 0.2, "constriction": 1e-6, "inertia": 1e-5}[name]
    assert r.fun < tol
    assert np.all(np.diff(r.history) <= 0)  # best-so-far never worsens
    assert r.history[-1] == r.fun


def test_constriction_on_rastrigin_2d_finds_the_global_basin():
    r = minimize(rastrigin, -5.12 * np.ones(2), 5.12 * np.ones(2),
                 preset("constriction", iterations=200), seed=3)
    assert r.fun < 1e-6 and np.abs(r.x).max() < 1e-3


def test_paper_preset_is_table_2_with_a_documented_clamp():
    p = PRESETS["paper"]
    assert (p.particles, p.iterations, p.w, p.c1, p.c2) == (50, 100, 1.2, 2.0, 2.0)
    assert p.vmax_fraction == 0.1


def test_w_above_one_diverges_without_the_clamp_and_not_with_it():
    """w = 1.2 > 1: velocities blow up unless clamped; positions stay in the box either way."""
    lo, hi = -np.ones(3), np.ones(3)
    free = PSO(lo, hi, PSOParams(20, 60, w=1.2, vmax_fraction=None), seed=1)
    clamped = PSO(lo, hi, PSOParams(20, 60, w=1.2, vmax_fraction=0.1), seed=1)
    for pso in (free, clamped):
        for _ in range(60):
            pso.tell(sphere(pso.ask()))
        assert np.all((pso.x >= lo) & (pso.x <= hi))
    assert np.abs(clamped.v).max() <= 0.2 + 1e-12
    assert np.abs(free.v).max() > 1.0


def test_same_seed_same_bits_and_generator_seeds():
    a = minimize(rastrigin, -5 * np.ones(4), 5 * np.ones(4), "paper", seed=7)
    b = minimize(rastrigin, -5 * np.ones(4), 5 * np.ones(4), "paper", seed=7)
    c = minimize(rastrigin, -5 * np.ones(4), 5 * np.ones(4), "paper", seed=8)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    assert not np.array_equal(a.history, c.history)
    g1 = minimize(sphere, -np.ones(2), np.ones(2), seed=np.random.default_rng(5))
    g2 = minimize(sphere, -np.ones(2), np.ones(2), seed=np.random.default_rng(5))
    np.testing.assert_array_equal(g1.x, g2.x)


def test_ask_tell_loop_equals_minimize():
    lo, hi = -3 * np.ones(3), 3 * np.ones(3)
    pso = PSO(lo, hi, PRESETS["constriction"], seed=11)
    for _ in range(PRESETS["constriction"].iterations):
        x = pso.ask()
        pso.tell(sphere(x))
    r = minimize(sphere, lo, hi, "constriction", seed=11)
    np.testing.assert_array_equal(pso.result().x, r.x)


def test_x0_seeds_the_swarm_and_callback_stops():
    r = minimize(sphere, -5 * np.ones(2), 5 * np.ones(2), preset("paper", iterations=1),
                 seed=0, x0=np.zeros(2))
    assert r.fun == 0.0
    r = minimize(sphere, -5 * np.ones(2), 5 * np.ones(2), seed=0, callback=lambda p: p.k >= 5)
    assert r.iterations == 5 and "callback" in r.message


def test_nan_objective_is_data_not_an_exception():
    r = minimize(lambda x: np.full(len(x), np.nan), -np.ones(2), np.ones(2), seed=0)
    assert not r.success and r.status == "no_finite_value"


def test_inertia_schedule_and_validation():
    p = PRESETS["inertia"]
    assert p.inertia(0) == pytest.approx(0.9) and p.inertia(p.iterations - 1) == pytest.approx(0.4)
    with pytest.raises(ValueError, match="pso.particles"):
        PSOParams(particles=1)
    with pytest.raises(ValueError, match="pso.vmax_fraction"):
        PSOParams(vmax_fraction=2.0)
    with pytest.raises(ValueError, match="preset"):
        preset("nope")
    with pytest.raises(ValueError, match="bounds"):
        PSO(np.ones(2), np.zeros(2))
    with pytest.raises(ValueError, match="expected 50"):
        PSO(-np.ones(2), np.ones(2)).tell(np.zeros(3))


def test_settled_at():
    assert settled_at([5, 4, 3, 3, 3]) == 3
    assert settled_at([5, 5, 5]) == 1
    assert settled_at([9, 8, 7, 6]) == 4


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_compiled_engine_gives_the_numpy_engines_bits(name):
    """The compiled swarm step is Eqs. 2-3 in numpy's order of operations, on the same
    random stream: every position, best and history entry is bit-identical."""
    lo, hi = -5.12 * np.ones(6), 5.12 * np.ones(6)
    x0 = np.full((2, 6), 0.5)
    runs = [minimize(rastrigin, lo, hi, name, seed=4, x0=x0, engine=e) for e in ("numba", "numpy")]
    for key in ("x", "history", "pbest", "pbest_f"):
        np.testing.assert_array_equal(getattr(runs[0], key), getattr(runs[1], key))
    assert runs[0].fun == runs[1].fun and runs[0].nfev == runs[1].nfev
    # ask/tell with the compiled engine, one draw per iteration, lands on the same bits
    pso = PSO(lo, hi, PRESETS[name], seed=4, x0=x0, engine="numba")
    for _ in range(PRESETS[name].iterations):
        pso.tell(rastrigin(pso.ask()))
    np.testing.assert_array_equal(pso.result().x, runs[1].x)


def test_compiled_objective_fast_path_and_the_generator_state():
    """minimize() calls an objective's compiled ``kernel`` when it has one; the result and
    the generator's state afterwards are those of the plain numpy loop."""
    import swarm
    from trajopt import LegObjective

    sc = swarm.load_scenario("yan2024")
    (_, a), (_, b) = sc.waypoints_sequence()[:2]
    obj = LegObjective(sc.environment, a, b, engine="numba")
    lo, hi = obj.bounds()
    g1, g2 = np.random.default_rng(9), np.random.default_rng(9)
    fast = minimize(obj, lo, hi, "paper", seed=g1, engine="numba")
    plain = minimize(lambda x: obj(x), lo, hi, "paper", seed=g2, engine="numpy")
    np.testing.assert_array_equal(fast.x, plain.x)
    np.testing.assert_array_equal(fast.history, plain.history)
    assert g1.random() == g2.random()


def test_engine_is_validated():
    with pytest.raises(ValueError, match="pso.engine"):
        minimize(sphere, -np.ones(2), np.ones(2), engine="fortran")
