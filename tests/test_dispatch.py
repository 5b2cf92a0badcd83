"""Dispatch of every member UAV (swarm/fleet/dispatch.py) and the [fleet] table (swarm/scenarios/scenario.py)."""

import json

import numpy as np
import pytest

from swarm.fleet.deconflict import SampledTrack, separation_check
from swarm.fleet.dispatch import STATION_SPACING, pads, stations
from swarm.scenarios.scenario import Fleet, ScenarioError, load_scenario
from swarm.strategy.mission import plan_mission
from trajopt.motion.trajectory import check_limits

# -- [fleet] ----------------------------------------------------------------------------------


def test_fleet_defaults_are_the_documented_ones(paper):
    f = paper.fleet
    assert f == Fleet(20, ((0.0, 0.0, 0.0),), 3.0, 30.0)
    assert paper.to_dict()["fleet"] == {"size": 20, "base": [[0.0, 0.0, 0.0]],
                                        "separation": 3.0, "assess_time": 30.0}
    again = load_scenario(paper.to_dict())
    assert again.fleet == f


def _with_fleet(paper, fleet, geo=None):
    d = paper.to_dict()
    d["fleet"] = fleet
    d.pop("geo", None)
    if geo is not None:
        d["geo"] = {"origin": geo}
    return d


@pytest.mark.parametrize("fleet, message", [
    ({"size": 0}, "fleet.size: must be >= 1, got 0"),
    ({"size": 2.5}, "fleet.size: must be an integer"),
    ({"separation": -1}, "fleet.separation: must be positive, got -1"),
    ({"separation": "3"}, "fleet.separation: must be a number"),
    ({"assess_time": float("nan")}, "fleet.assess_time: must be finite"),
    ({"assess_time": -5}, "fleet.assess_time: must be >= 0"),
    ({"base": []}, "fleet.base: must be a non-empty list"),
    ({"base": [[1, 2]]}, "fleet.base[0]: must be a list of 3 numbers"),
    ({"base": [[200, 0, 0]]}, "fleet.base[0]: must lie inside the workspace"),
    ({"base": [[25, 45, 1]]}, "fleet.base[0]: is under the terrain"),
    ({"base": [[0, 0, 0], [1, 0, 0]]}, "fleet.base[1]: is closer than fleet.separation"),
    ({"base_latlon": [[46.2, 7.1]]}, "fleet.base_latlon: needs a georeferenced scenario"),
    ({"base": [[0, 0, 0]], "base_latlon": [[46.2, 7.1]]}, "either fleet.base or"),
    ({"wings": 4}, "fleet.wings: unknown key"),
])
def test_bad_fleet_tables_are_refused_in_one_line(paper, fleet, message):
    with pytest.raises(ScenarioError) as e:
        load_scenario(_with_fleet(paper, fleet))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_base_latlon_uses_the_georeference(paper):
    sc = load_scenario(_with_fleet(paper, {"base_latlon": [[46.25009, 7.10013]]},
                                   geo=[46.25, 7.10, 900.0]))
    (x, y, z), = sc.fleet.base
    assert x == pytest.approx(10.0, abs=0.2) and y == pytest.approx(10.0, abs=0.2)
    assert z == pytest.approx(float(sc.terrain.height(x, y)))  # on the ground
    with pytest.raises(ScenarioError, match=r"fleet.base_latlon\[0\]: need latitude"):
        load_scenario(_with_fleet(paper, {"base_latlon": [[95.0, 7.1]]},
                                  geo=[46.25, 7.10, 900.0]))


def test_uavs_default_to_the_fleet_size(paper):
    d = _with_fleet(paper, {"size": 7})
    m = plan_mission(load_scenario(d), refine="none", iterations=5, particles=8)
    assert m.uavs == 7 and sum(r["uavs"]["proportional"] for r in m.fires) == 7


# -- geometry ---------------------------------------------------------------------------------


def test_pads_are_distinct_inside_and_clear_of_the_locator(paper):
    avoid = np.linspace([0, 0, 0], [44, 59, 30], 200)
    p, base_of = pads(paper, 60, avoid=avoid, keep=6.0)
    sep = paper.fleet.separation
    d = np.linalg.norm(p[:, None] - p[None], axis=2) + np.eye(60) * 1e9
    assert d.min() >= 1.5 * sep - 1e-9
    assert np.all(paper.workspace.contains(p))
    assert np.all(np.linalg.norm(avoid[None] - p[:, None], axis=2).min(axis=1) >= 6.0)
    assert np.allclose(p[:, 2], paper.terrain.height(p[:, 0], p[:, 1]))
    assert set(base_of) == {0}


@pytest.mark.parametrize("n", [1, 5, 10, 40])
def test_stations_are_distinct_and_clear(paper, n):
    sep = paper.fleet.separation
    fire = paper.fire("F5")  # beside the narrow peak M4
    others = np.array([f.position for f in paper.fires])
    st = stations(paper, fire, n, others, approach=np.array([1.0, 1.0, 0.0]))
    assert st.shape == (n, 3)
    if n > 1:
        d = np.linalg.norm(st[:, None] - st[None], axis=2) + np.eye(n) * 1e9
        assert d.min() >= STATION_SPACING * sep - 1e-9
    assert np.linalg.norm(others[None] - st[:, None], axis=2).min() >= STATION_SPACING * sep
    ground = paper.terrain.height(st[:, 0], st[:, 1])
    assert np.all(st[:, 2] >= ground + paper.environment.clearance)
    assert np.all(paper.workspace.contains(st))
    proj = (st[:, :2] - np.asarray(fire.position[:2])) @ np.array([1.0, 1.0])
    assert np.all(np.diff(proj) <= 1e-9)  # far side first


# -- the paper's mission, dispatched ------------------------------------------------------------


@pytest.fixture(scope="module")
def dispatched(paper):
    return plan_mission(paper, refine="nlp", dispatch=True, n_jobs=1)


@pytest.mark.slow
def test_yan2024_dispatches_all_20_uavs_without_conflict(dispatched):
    m = dispatched
    d = m.dispatch
    assert len(d.flights) == 20 and sorted(f.uav for f in d.flights) == list(range(20))
    assert d.separation.conflicts == 0 and d.separation.min >= 3.0
    counts = {r["name"]: r["uavs"]["proportional"] for r in m.fires}
    for name, c in counts.items():
        assert sum(f.fire == name for f in d.flights) == c
    for f in d.flights:
        assert f.depart >= d.assessed[f.fire] - 1e-9  # after the locator assessed it
        assert f.arrive > f.depart
        assert np.allclose(f.track.position(d.t_end), f.station, atol=1e-6)
        assert np.allclose(f.track.position(0.0), f.pad)
    assert d.covered == {name: max(f.arrive for f in d.flights if f.fire == name)
                         for name in counts}


@pytest.mark.slow
def test_mission_json_carries_the_timeline_and_an_independent_check_agrees(dispatched, tmp_path):
    path = dispatched.save(tmp_path)
    j = json.loads(path.read_text())
    assert j["order"] == ["F1", "F2", "F3", "F4", "F5"]
    assert j["scenario"]["fleet"]["separation"] == 3.0
    assert j["separation"]["required"] == 3.0 and j["separation"]["conflicts"] == 0
    assert set(j["covered"]) == {"F1", "F2", "F3", "F4", "F5"}
    assert len(j["dispatch"]) == 20
    # re-check from the file alone: samples, linear interpolation, holds at pad and station
    tracks = [SampledTrack("locator", np.asarray(j["locator"]["trajectory"]["t"]),
                           np.asarray(j["locator"]["trajectory"]["position"]))]
    from trajopt.motion.vehicle import Vehicle

    veh = Vehicle(**{k: v for k, v in j["scenario"].get("vehicle", {}).items()})
    for e in j["dispatch"]:
        t = np.asarray(e["trajectory"]["t"])
        p = np.asarray(e["trajectory"]["position"])
        assert np.all(np.diff(t) <= 0.5 + 1e-9) and t[0] == pytest.approx(e["depart"])
        assert np.allclose(p[0], e["base"]) and np.allclose(p[-1], e["station"], atol=1e-6)
        lim = check_limits(t, p, veh, j["scenario"]["scale"], rtol=0.02)
        assert lim.ok, lim.summary()  # every flight, swerved or not, within the limits
        assert e["limits"]["ok"] and not j["dispatch_summary"]["over_limits"]
        tracks.append(SampledTrack(f"uav{e['uav']}", np.concatenate([[0.0], t]),
                                   np.vstack([p[:1], p])))
    speed = max(tr.max_speed() for tr in tracks)
    rep = separation_check(tracks, 3.0, speed_bound=speed, t_start=0.0,
                           t_end=j["dispatch_summary"]["end"])
    assert rep.conflicts == 0, rep.summary()
    assert rep.min >= 3.0


# -- conflict-free by construction, flyable, deterministic --------------------------------------


def test_lift_over_keeps_its_distance_from_still_uavs_and_is_flown_within_limits(paper):
    from swarm.fleet.dispatch import lift_over
    from trajopt.motion.timing import time_parametrize

    veh = paper.vehicle
    path = np.linspace([-105.0, 5.0, 20.0], [95.0, 5.0, 20.0], 400)  # a level line
    still = np.array([[50.0, 5.0, 20.0], [50.0, 7.0, 21.0], [45.0, 4.0, 19.0],
                      [95.0, 6.0, 21.0]])  # the last one beside the end
    q, la, lb = lift_over(path, still, 3.6, veh, paper.scale, quantum=0.75)
    assert la == 0 and lb > 0 and lb % 0.75 == pytest.approx(0, abs=1e-9)
    assert np.allclose(q[0], path[0]) and np.allclose(q[-1], path[-1] + [0, 0, lb])
    tr = time_parametrize(q, veh)
    assert tr.solver.success and tr.check(veh).ok
    t = np.arange(0.0, tr.duration, 0.005)
    p = tr.position(t)
    assert np.linalg.norm(p[:, None] - still[None], axis=2).min() >= 3.6 - 1e-2
    assert np.abs(p[:, 1] - 5.0).max() < 1e-6  # lifted, not moved sideways
    # the lift ramps at a quarter of the cruise speed's climb: the flight stays brisk
    flat = time_parametrize(path, veh)
    assert tr.duration <= 1.15 * flat.duration
    # a route climbing past a still UAV within its disc (1.6 units from its start) passes
    # over it as a whole: it climbs before it gets there, not through it
    climb = np.linspace([0.0, 0.0, 10.0], [10.0, 0.0, 40.0], 300)
    q, la, lb = lift_over(climb, np.array([[5.0, 1.0, 30.0]]), 3.6, veh, paper.scale)
    dh = np.hypot(q[:, 0] - 5.0, q[:, 1] - 1.0)
    inside = dh < 3.6
    assert inside.any() and la > 15  # it climbs at the start (vertically) to pass over
    assert np.all(q[inside, 2] >= 30.0 + np.sqrt(3.6**2 - dh[inside] ** 2) - 1e-9)


def _ten_fires(paper):
    d = paper.to_dict()
    for i, (x, y, agl) in enumerate(((15, 80, 3), (85, 15, 2), (65, 55, 4), (30, 25, 2),
                                     (90, 85, 3))):
        d["fires"].append({"name": f"F{6 + i}",
                           "position": [x, y, float(paper.terrain.height(x, y)) + agl]})
    d["name"] = "yan2024-10fires"
    return load_scenario(d)


@pytest.mark.slow
def test_a_crowded_fleet_on_ten_fires_is_separated_flyable_and_clear(paper):
    # 60 members on ten fires, four of them inside the pad field's reach: the independent
    # check finds no conflict, every flight keeps the vehicle's limits and the terrain
    from swarm.planning.legs import planning_environment

    sc = _ten_fires(paper)
    m = plan_mission(sc, refine="none", n_uavs=60, dispatch=True, n_jobs=1)
    d = m.dispatch
    assert len(d.flights) == 60
    assert d.separation.conflicts == 0, d.separation.summary()
    assert d.separation.min - d.separation.bound >= 3.0
    env = planning_environment(sc)
    from trajopt import check_samples

    for f in d.flights:
        assert f.limits.ok, (f.uav, f.limits.violations)
        t, p = f.samples(0.01)
        assert check_samples(env, p).feasible, f.uav
        assert np.all(sc.workspace.contains(p))


def test_the_dispatch_is_deterministic(paper):
    a = plan_mission(paper, refine="none", n_uavs=12, dispatch=True, n_jobs=1).dispatch
    b = plan_mission(paper, refine="none", n_uavs=12, dispatch=True, n_jobs=2).dispatch
    assert [f.uav for f in a.flights] == [f.uav for f in b.flights]
    for fa, fb in zip(a.flights, b.flights):
        assert (fa.fire, fa.depart, fa.arrive, fa.station) == (fb.fire, fb.depart, fb.arrive,
                                                               fb.station)
        ta, pa = fa.samples(0.25)
        tb, pb = fb.samples(0.25)
        assert np.array_equal(ta, tb) and np.array_equal(pa, pb)
    assert a.separation.min == b.separation.min


def test_a_fixed_wing_fleet_is_not_dispatched_and_says_why(tmp_path, caplog, paper):
    """issue 20: a fixed wing whose routes were all unflyable ended with "assignment:
    infeasible: no UAV can reach any fire within its endurance" (naming no key) and an empty
    out/ left behind. The members take off vertically and hold station (docs/swarm.md): a
    fixed-wing fleet is not dispatched, the command says so, and writes the locator's
    mission whole (exit 0, or 3 when its legs are not clear)."""
    import json

    from swarm.cli import main

    d = paper.to_dict()
    d["vehicle"].update(kind="fixed_wing", min_speed=8.0, min_turn_radius=500.0)
    d["fleet"]["size"] = 4
    f = tmp_path / "fw.json"
    f.write_text(json.dumps(d))
    out = tmp_path / "out"
    code = main(["mission", "--scenario", str(f), "--out", str(out), "--refine", "none",
                 "--no-figures"])
    assert code in (0, 3)
    assert "dispatch skipped: the members take off vertically and hover on station: a " \
        "fixed_wing vehicle cannot" in caplog.text
    m = json.loads((out / "mission.json").read_text())
    assert not m.get("dispatch")


def test_a_moved_route_keeps_its_new_ends_and_rejoins_the_shared_route(paper):
    # the end offsets fade out by a smootherstep over BLEND x their length (at least four
    # separations): the middle of a long route is the shared route itself, and the moved
    # trajectory (the shared profile, its knots moved, slowed by the factor the limits
    # need) is within them
    from swarm.fleet.dispatch import BLEND, moved, moved_trajectory
    from trajopt.motion.timing import time_parametrize

    veh, sep = paper.vehicle, paper.fleet.separation
    p = np.linspace([10.0, 10.0, 60.0], [90.0, 70.0, 80.0], 301)  # 102 units long
    d0, d1 = np.array([1.0, -2.0, 0.5]), np.array([-1.5, 1.0, 2.0])
    q = moved(p, d0, d1, sep)
    assert np.allclose(q[0], p[0] + d0) and np.allclose(q[-1], p[-1] + d1)
    s = np.linalg.norm(p - p[0], axis=1)
    reach = max(BLEND * np.linalg.norm(d1), 4 * sep)  # 12 units: the longer of the two
    mid = (s > reach) & (s < s[-1] - reach)
    assert mid.sum() > 150 and np.array_equal(q[mid], p[mid])
    tr = time_parametrize(p, veh)
    # slowed uniformly into the limits (a straight route flown at full speed: 1.5 x here)
    mt = moved_trajectory(tr, d0, d1, veh, sep, max_stretch=2.0)
    assert mt is not None and mt.check(veh).ok and mt.duration > tr.duration
    # beyond the default 1.02 the moved route is timed anew instead
    assert moved_trajectory(tr, d0, d1, veh, sep) is None
    assert np.allclose(mt.position(np.array([0.0, mt.duration])), [p[0] + d0, p[-1] + d1])


def test_lift_clear_lifts_a_route_over_a_hill_smoothly_and_flyably(paper):
    # a level line through the top of yan2024's hill at (25, 45) (67 units high) comes out
    # clear of the terrain by the dense check, lifted only (the same horizontal path),
    # and timed within the vehicle's limits; a route already clear is returned as it is
    from swarm.fleet.dispatch import lift_clear
    from swarm.planning.legs import planning_environment
    from trajopt import check_samples
    from trajopt.motion.timing import time_parametrize

    veh, sep = paper.vehicle, paper.fleet.separation
    env = planning_environment(paper)
    p = np.linspace([0.0, 45.0, 66.0], [50.0, 45.0, 66.0], 201)
    assert not check_samples(env, p).feasible
    q, l0, l1 = lift_clear(env, p, 0.1 * sep, veh, paper.scale, 0.25)
    assert check_samples(env, q).feasible
    assert np.allclose(q[:, 1], 45.0) and np.all(np.diff(q[:, 0]) > 0)
    assert np.all(q[:, 2] >= 66.0 - 1e-9) and l0 >= 0 and l1 >= 0
    # not tapered: the ends' lifts are returned (the take-off and descent make them up)
    assert q[0, 2] == pytest.approx(66.0 + l0) and q[-1, 2] == pytest.approx(66.0 + l1)
    tr = time_parametrize(q, veh)
    assert tr.solver.success and tr.check(veh).ok
    high = p + [0.0, 0.0, 20.0]
    same, a, b = lift_clear(env, high, 0.1 * sep, veh, paper.scale, 0.25)
    assert same is high and (a, b) == (0.0, 0.0)
