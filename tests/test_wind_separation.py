"""The separation scheme and the preflight in wind: the ground speeds the timing produces in a
tailwind exceed the still-air ``max_speed`` (the airspeed limit holds, docs/vehicle-energy-
wind.md), so every speed bound of the reservation table, the independent check and the
preflight estimates is the ground speed bound in the wind,
:attr:`swarm.scenarios.scenario.Scenario.ground_speed_max`."""

import math

import numpy as np
import pytest

from swarm import load_scenario
from swarm.fleet.deconflict import separation_check
from swarm.fleet.dispatch import MARGIN, fleet_tracks, need, plan_dt
from swarm.strategy.mission import plan_mission
from swarm.strategy.preflight import flight_time_bound
from trajopt import Path, Vehicle, time_parametrize
from trajopt.motion.timing import ground_speed_bound
from trajopt.motion.wind import Wind


def _windy_paper(paper, speed=8.0, direction=225.0):
    """yan2024 (metres) in a constant wind from the south-west: a tailwind along the corridor
    from the base at the origin to the fires in the north-east."""
    return load_scenario({**paper.to_dict(), "wind": {"speed": speed, "direction": direction,
                                                        "profile": "constant"}})


def _ground_speeds(track, t0, t1, dt=0.01):
    """The track's ground speeds (units/s) by finite differences of its positions."""
    t = np.arange(t0, t1 + dt, dt)
    p = track.position(t)
    return np.linalg.norm(np.diff(p, axis=0), axis=1) / dt


def test_ground_speed_max_is_the_airspeed_limit_in_a_tailwind_of_the_strongest_wind(paper):
    assert paper.ground_speed_max == paper.vehicle.max_speed  # calm: the still-air bound
    sc = _windy_paper(paper, 6.0)
    assert sc.ground_speed_max == pytest.approx(sc.vehicle.max_speed + 6.0)
    # a power profile grows with height: the bound takes its speed at the ceiling
    sc = load_scenario({**paper.to_dict(), "wind": {"speed": 5.0, "profile": "power"}})
    assert sc.wind_max == pytest.approx(5.0 * (100.0 / 10.0) ** (1 / 7))
    assert sc.ground_speed_max == pytest.approx(sc.vehicle.max_speed + sc.wind_max)


@pytest.mark.parametrize("seed", range(6))
def test_the_preflight_flight_time_is_a_lower_bound_in_any_wind(seed):
    """The timing flies cruise_speed as an *airspeed*: a tailwind shortens a leg below the
    still-air bound (length / cruise + cruise / accel). The preflight's bound in the wind
    stays below every timed duration, and is nearly met along a pure tailwind."""
    rng = np.random.default_rng(seed)
    veh = Vehicle()
    for _ in range(4):
        a = np.array([0.0, 0.0, 20.0])
        heading = rng.uniform(0, 2 * np.pi)
        b = a + np.array([np.cos(heading), np.sin(heading), 0.0]) * rng.uniform(60, 400)
        b[2] += rng.uniform(-10, 10)
        wind = Wind(speed=float(rng.uniform(2, 8)), direction=float(rng.uniform(0, 360)))
        tr = time_parametrize(Path.straight(a, b).dense(), veh, wind=wind,
                              terrain=lambda x, y: np.zeros(np.shape(x)))
        assert tr.solver.success
        bound, _ = flight_time_bound(a, b, veh, 1.0, wind, wind.speed)
        assert bound <= tr.duration * (1 + 1e-6), (bound, tr.duration)
    # a tailwind along the line: the still-air bound is not one; the wind's is nearly met
    wind = Wind(speed=8.0, direction=270.0)  # towards +x
    a, b = np.array([0.0, 0.0, 20.0]), np.array([400.0, 0.0, 20.0])
    tr = time_parametrize(Path.straight(a, b).dense(), veh, wind=wind,
                          terrain=lambda x, y: np.zeros(np.shape(x)))
    still, _ = flight_time_bound(a, b, veh, 1.0)
    windy, key = flight_time_bound(a, b, veh, 1.0, wind, wind.speed)
    assert still > tr.duration  # what the preflight estimated before: no lower bound
    assert windy <= tr.duration < 1.05 * windy and key == "cruise_speed"
    # a crosswind at right angles: the best the wind can do is its component along the
    # track at V cot(phi) -> the same as still air for phi = 90 deg, and no less
    c = float(ground_speed_bound([1.0, 0, 0], [0, 8.0, 0], veh.cruise_speed))
    assert c == pytest.approx(math.sqrt(veh.cruise_speed**2 - 64.0))


@pytest.fixture(scope="module")
def tailwind_dispatch(paper):
    sc = _windy_paper(paper)
    return sc, plan_mission(sc, seed=0, refine="none", dispatch=True, n_jobs=1)


def test_the_preflight_counts_the_separation_instants_of_the_check_it_predicts(
        tailwind_dispatch, monkeypatch):
    """The preflight refuses a mission whose separation check would take too many instants;
    its estimate is a lower bound of the check's instants only when it samples as the check
    does, at 1 % of the separation at the ground speed bound in the wind."""
    import re

    from swarm.scenarios.scenario import ScenarioError
    from swarm.strategy import preflight

    sc, m = tailwind_dispatch
    rep = m.dispatch.separation
    monkeypatch.setitem(preflight.LIMITS, "separation instants", 1)
    with pytest.raises(ScenarioError, match="instants") as e:
        preflight.check_mission(sc, source="s")
    got = re.search(r"samples every ([0-9.e-]+) s .* at least ([0-9.e+]+) instants", str(e.value))
    dt, instants = float(got.group(1)), float(got.group(2))
    assert dt == pytest.approx(0.01 * sc.fleet.separation / rep.speed_bound, rel=1e-2)
    assert instants <= rep.instants
    assert "vehicle.max_speed 12 + wind 8 m/s" in str(e.value)


def test_a_tailwind_dispatch_is_separated_at_the_ground_speeds_it_flies(tailwind_dispatch):
    """yan2024 in an 8 m/s tailwind along the corridor: the members' timed transits fly over
    the ground faster than the still-air max_speed (12 m/s). The reservation table's
    Lipschitz term and the independent check's bound are taken at the ground speed bound
    (Scenario.ground_speed_max), which covers every speed flown; with the still-air speed
    they did not (the table asked 12 x plan_dt of room for a UAV flying up to 20 m/s). An
    independent check at the largest observed speed finds no conflict."""
    sc, m = tailwind_dispatch
    d = m.dispatch
    veh, sep, k = sc.vehicle, sc.fleet.separation, sc.scale
    tracks = fleet_tracks(d)
    assert len(d.flights) >= 10
    v_obs = max(float(_ground_speeds(tr, tr.start_time, tr.end_time).max()) for tr in tracks)
    # the premise: the tailwind makes the fleet faster over the ground than max_speed ...
    assert v_obs * k > veh.max_speed + 1.0, v_obs
    # ... while the airspeed limit holds on every member's flown track (checked in the wind)
    assert all(f.limits.ok for f in d.flights)
    # the reservation table's room for the motion between its grid instants covers it
    assert need(sc) - sep * (1 + MARGIN) >= v_obs * plan_dt(sc) * (1 - 1e-9)
    # and so does the dispatch's own check (its bound is a true continuous-time bound)
    assert d.separation.speed_bound >= v_obs and d.separation.conflicts == 0
    assert v_obs * k <= sc.ground_speed_max * (1 + 1e-3)
    # the independent check, at the largest speed observed, on its own finer grid
    rep = separation_check(tracks, sep, speed_bound=v_obs, dt=0.002 * sep / v_obs,
                           t_start=0.0, t_end=d.t_end)
    assert rep.conflicts == 0 and rep.min - rep.bound >= sep, rep.summary()
