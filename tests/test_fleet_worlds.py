"""The fleet's guarantees on worlds the dispatch was not developed on (issue 19): the
default mission (``plan_mission`` with the dispatch, as ``fireswarm mission`` runs it: NLP
refinement, seed 0, the scenario's fleet of 20) on 50 scenarios of
:func:`tests.hills_world.hills_world` (seeds 0-49; its docstring states the distribution:
4-10 Gaussian hills of heights 30-85 and spreads 3-12, 3-6 fires 1-6 units above the
ground, the start on the ground at the origin), and on 4 more (seeds 100-103) with 50
members. On every one:

* no crash;
* 0 separation conflicts by the independent check (locator and members, 2.5 ms grid);
* 0 limit breaches: every member's flown track (finite differences at 0.01 s) and every
  piece of it (``Trajectory.check``), and every leg of the locator, within the vehicle;
* every fire covered, or a one-line reason for it (``Dispatch.uncovered``).

The missions run two at a time in forked processes (each in one process itself)."""

import math
import traceback
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import pytest
from hills_world import hills_world

WORLDS = [(seed, None) for seed in range(50)] + [(seed, 50) for seed in range(100, 104)]


def _fly(seed: int, uavs: int | None) -> dict:
    """One world's default mission, summed up as plain data (or the traceback)."""
    from swarm import load_scenario
    from swarm.strategy.mission import plan_mission

    try:
        sc = load_scenario(hills_world(seed, uavs))
        m = plan_mission(sc, seed=0, refine="nlp", dispatch=True, n_jobs=1)
        d = m.dispatch
        veh = sc.vehicle
        breaches = [f"uav{f.uav}: {', '.join(f.limits.violations)}" for f in d.flights
                    if not f.limits.ok]
        breaches += [f"uav{f.uav} piece {k}: {', '.join(tr.check(veh).violations)}"
                     for f in d.flights for k, (_, tr) in enumerate(f.track.pieces)
                     if not tr.check(veh).ok]
        breaches += [f"locator {leg.target}: {', '.join(leg.limits.violations)}"
                     for leg in m.legs if leg.limits is not None and not leg.limits.ok]
        fires = [f.name for f in sc.fires]
        return {"world": seed, "uavs": len(d.flights) + len(d.grounded),
                "conflicts": d.separation.conflicts, "min": d.separation.min,
                "bound": d.separation.bound, "summary": d.separation.summary(),
                "breaches": breaches, "covered": sorted(d.covered),
                "uncovered": dict(d.uncovered or {}), "fires": fires,
                "grounded": len(d.grounded), "feasible": m.feasible}
    except Exception:
        return {"world": seed, "crash": traceback.format_exc()}


@pytest.fixture(scope="module")
def flown():
    with ProcessPoolExecutor(2, mp_context=get_context("fork")) as pool:
        return list(pool.map(_fly, *zip(*WORLDS)))


@pytest.mark.slow
def test_no_mission_crashes(flown):
    crashes = [r for r in flown if "crash" in r]
    assert not crashes, "\n".join(f"world {r['world']}:\n{r['crash']}" for r in crashes)
    assert len(flown) == len(WORLDS) >= 50


@pytest.mark.slow
def test_the_independent_check_finds_no_conflict(flown):
    bad = [f"world {r['world']}: {r['summary']}" for r in flown
           if "crash" not in r and r["conflicts"]]
    assert not bad, "\n".join(bad)
    for r in flown:
        if "crash" not in r:
            assert r["min"] - r["bound"] >= 3.0, r


@pytest.mark.slow
def test_no_flight_breaks_a_vehicle_limit(flown):
    bad = [f"world {r['world']}: {b}" for r in flown if "crash" not in r
           for b in r["breaches"]]
    assert not bad, "\n".join(bad)


@pytest.mark.slow
def test_every_fire_is_covered_or_says_why(flown):
    for r in flown:
        if "crash" in r:
            continue
        for name in r["fires"]:
            why = r["uncovered"].get(name)
            assert (name in r["covered"]) != (why is not None), (r["world"], name)
            if why is not None:
                assert why.strip() and "\n" not in why
    # the fleet flies: members left on their pads are the exception (reported, counted)
    grounded = sum(r["grounded"] for r in flown if "crash" not in r)
    members = sum(r["uavs"] for r in flown if "crash" not in r)
    assert grounded <= math.ceil(0.01 * members), (grounded, members)


@pytest.mark.slow
def test_two_hundred_members_on_a_hills_world_keep_their_separation():
    """A fleet of 200 on one of the generator's worlds (seed 0): the default mission with
    the dispatch, then the independent check run again on the flown tracks on a grid twice
    as fine as the dispatch's own (1.25 ms): no pair closer than the separation, every
    member accounted for, every flight within the vehicle's limits."""
    from swarm import load_scenario
    from swarm.fleet.deconflict import separation_check
    from swarm.fleet.dispatch import _still_track
    from swarm.strategy.mission import plan_mission

    sc = load_scenario(hills_world(0, 200))
    m = plan_mission(sc, seed=0, refine="nlp", dispatch=True, n_jobs=2)
    d = m.dispatch
    assert len(d.flights) + len(d.grounded) == 200
    assert len(d.grounded) <= 2, d.grounded  # the fleet flies
    sep, veh = sc.fleet.separation, sc.vehicle
    tracks = [d.locator] + [f.track for f in d.flights] + [
        _still_track(f"uav{g['uav']}", g["pad"], sc.scale) for g in d.grounded]
    bound = (veh.max_speed + sc.wind_max) / sc.scale
    rep = separation_check(tracks, sep, speed_bound=bound, t_start=0.0, t_end=d.t_end,
                           dt=d.separation.dt / 2)
    assert rep.uavs == 201 and rep.conflicts == 0, rep.summary()
    assert rep.min - rep.bound >= sep, rep.summary()
    assert d.separation.conflicts == 0
    bad = [f.uav for f in d.flights if not f.limits.ok
           or not all(tr.check(veh).ok for _, tr in f.track.pieces)]
    assert not bad, bad
