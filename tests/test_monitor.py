"""fireswarm monitor: the [spread] and [sensor] keys, the switching-cost allocation, the
replanning cycle over a spreading fire, the twin experiment's metrics, mission.json's cycles
(docs/monitor.md)."""

import json
import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Point, box
from shapely.ops import unary_union

from swarm.scenarios.scenario import Scenario, ScenarioError, load_scenario
from swarm.spread import engine_available

# pyretechnics, the default engine, is a core dependency: these tests never skip
assert engine_available("pyretechnics"), "pyretechnics 2024.11.7 (a core dependency) is missing"


#: the forecast leads of the tests' Jaccard (s): short, so the fires stay small
LEADS = (300.0, 600.0)


def spread_world(seed=0, n_fires=1, later=False, horizon=1200.0, every=300.0, uavs=6):
    """A world not tuned to: rough Gaussian hills on a 2 km square (metres), fires lit on
    their slopes, a wind from a random quarter, the start at a corner."""
    rng = np.random.default_rng(seed)
    L = 2000.0
    hills = [{"center": rng.uniform(0.2 * L, 0.8 * L, 2).tolist(),
              "height": float(rng.uniform(60, 200)),
              "spread": rng.uniform(150, 400, 2).tolist()} for _ in range(4)]
    fires = []
    for i in range(n_fires):
        x, y = rng.uniform(0.35 * L, 0.65 * L, 2)
        f = {"name": f"F{i + 1}", "position": [float(x), float(y), 400.0]}
        if later and i == n_fires - 1 and n_fires > 1:
            f["ignition_time"] = float(every)
        fires.append(f)
    wind, wfrom = float(rng.uniform(3, 5)), float(rng.uniform(0, 360))
    d = {"name": f"spread-world-{seed}",
         "workspace": {"lower": [0, 0, 0], "upper": [L, L, 400.0]},
         "terrain": {"kind": "gaussian_hills", "hills": hills},
         "start": {"position": [50.0, 50.0, 0.0]},
         "fires": fires, "planner": {"clearance": 5.0, "preset": "constriction"},
         "fleet": {"size": uavs, "separation": 3.0, "assess_time": 10.0},
         "spread": {"fuel": "GR2", "wind_speed": wind, "wind_from": wfrom,
                    "horizon": horizon, "replan_interval": every, "cell": 40.0,
                    # the truth: a stronger, veered wind and drier fine fuel
                    "truth": {"wind_speed": 1.6 * wind, "wind_from": (wfrom + 35.0) % 360,
                              "moisture": {"dead_1h": 0.04}}},
         "sensor": {"fov": 60.0, "altitude": 60.0}}
    # each fire on the ground (the hills' height there) + 20 m
    from trajopt.terrains.terrain import GaussianHills

    t = GaussianHills.from_dict(d["terrain"])
    for f in fires:
        f["position"][2] = float(t.height(*f["position"][:2])) + 20.0
    d["start"]["position"][2] = float(t.height(50.0, 50.0))
    return Scenario.from_dict(d, d["name"])


@pytest.fixture(scope="module")
def world():
    return spread_world(3, n_fires=2, later=True)


@pytest.fixture(scope="module")
def monitored(world):
    from swarm.strategy.monitor import run_monitor

    return run_monitor(world, seed=1, leads=LEADS)


# ---- [spread] and [sensor] -------------------------------------------------------------


def test_jacksboro_spread_is_built_in_with_its_keys():
    s = load_scenario("jacksboro-spread")
    assert s.spread.engine == "pyretechnics" and s.spread.fuel == "GR2"
    assert s.spread.horizon == 7200.0 and s.spread.replan_interval == 600.0
    assert s.spread.cycles == 12 and s.sensor.footprint == pytest.approx(120 * math.tan(
        math.radians(30)))
    assert [f.ignition_time for f in s.fires] == [0.0, 1800.0]
    back = Scenario.from_dict(s.to_dict(), "again")  # the keys round-trip
    assert back.spread == s.spread and back.sensor == s.sensor
    assert "[spread]" in s.to_toml() and "ignition_time = 1800" in s.to_toml()


@pytest.mark.parametrize("change, match", [
    ({"engine": "farsite"}, r"spread.engine: unknown engine"),
    ({"fuel": "XX9"}, r"spread.fuel: unknown fuel model"),
    ({"fuel": 98}, r"spread.fuel: is a non-burnable class"),
    ({"wind_speed": -1}, r"spread.wind_speed: must be >= 0"),
    ({"wind_from": 400}, r"spread.wind_from: must be in \[0, 360\]"),
    ({"moisture": {"dead_1h": 2.0}}, r"spread.moisture.dead_1h: must be a fraction"),
    ({"moisture": {"wet": 0.1}}, r"spread.moisture.wet: unknown key"),
    ({"horizon": 0}, r"spread.horizon: must be positive"),
    ({"replan_interval": 5}, r"spread.replan_interval: must be in \[10, horizon"),
    ({"replan_interval": 9000}, r"spread.replan_interval: must be in \[10, horizon"),
    ({"gusts": 3}, r"spread.gusts: unknown key"),
    ({"fuel_file": "nowhere.tif", "fuel": None}, r"spread.fuel_file: no such file"),
    ({"truth": {"wind_speed": "fast"}}, r"spread.truth.wind_speed: must be a number"),
])
def test_bad_spread_keys_fail_with_one_line_naming_the_key(world, change, match):
    d = world.to_dict()
    d["spread"].update(change)
    d["spread"] = {k: v for k, v in d["spread"].items() if v is not None}
    with pytest.raises(ScenarioError, match=match) as e:
        Scenario.from_dict(d, "x")
    assert "\n" not in str(e.value)


@pytest.mark.parametrize("fire, sensor, match", [
    ({"ignition_time": -5.0}, None, r"fires\[0\].ignition_time: must be >= 0"),
    ({"ignition_time": 99999.0}, None, r"fires\[0\].ignition_time: must lie in"),
    ({}, {"fov": 175.0}, r"sensor.fov: must be below 170"),
    ({}, {"altitude": 0}, r"sensor.altitude: must be positive"),
    ({}, {"zoom": 2}, r"sensor.zoom: unknown key"),
])
def test_bad_fire_and_sensor_keys(world, fire, sensor, match):
    d = world.to_dict()
    d["fires"][0].update(fire)
    if sensor is not None:
        d["sensor"] = sensor
    with pytest.raises(ScenarioError, match=match):
        Scenario.from_dict(d, "x")


def test_ignition_time_needs_a_spread_table(world):
    d = world.to_dict()
    del d["spread"]
    with pytest.raises(ScenarioError, match=r"fires\[1\].ignition_time: needs a \[spread\]"):
        Scenario.from_dict(d, "x")


def test_a_fuel_geotiff_on_the_dems_grid_is_read_at_the_cell_centres(tmp_path):
    import rasterio
    from rasterio.transform import Affine

    from swarm.scenarios.landscape import mission_landscape

    src = load_scenario("jacksboro-spread").terrain.source["file"]
    with rasterio.open(src) as dem:
        prof = dem.profile
        data = np.full((dem.height, dem.width), 102, dtype=np.int16)
        data[:, dem.width // 2:] = 98  # open water in the eastern half of the file
    prof.update(dtype="int16", count=1, nodata=None)
    good = tmp_path / "fuel.tif"
    with rasterio.open(good, "w", **prof) as f:
        f.write(data, 1)
    s = load_scenario("jacksboro-spread").to_dict()
    s["spread"].pop("fuel")
    s["spread"]["fuel_file"] = str(good)
    s["spread"].pop("window")
    sc = Scenario.from_dict(s, "fuel")
    land = mission_landscape(sc)
    assert set(np.unique(land.fuel)) == {98, 102}
    # west of the file's middle meridian is grass, east is water (read back with rasterio)
    lon_mid = (prof["transform"] @ (prof["width"] / 2, 0))[0]
    ll = sc.frame.to_latlon(np.array([[x, land.y[len(land.y) // 2], 0.0] for x in land.x]))
    row = land.fuel[len(land.y) // 2]
    far = np.abs(ll[:, 1] - lon_mid) > 2 * prof["transform"].a
    assert np.all((row == 102)[far] == (ll[:, 1] < lon_mid)[far])
    bad = tmp_path / "shifted.tif"
    prof2 = dict(prof, transform=prof["transform"] @ Affine.translation(0.5, 0))
    with rasterio.open(bad, "w", **prof2) as f:
        f.write(data, 1)
    s["spread"]["fuel_file"] = str(bad)
    with pytest.raises(ScenarioError, match="spread.fuel_file: its transform is not the DEM"):
        Scenario.from_dict(s, "fuel")


# ---- the allocation with a switching cost -------------------------------------------------


def test_members_on_station_stay_unless_moving_gains_more_than_it_costs():
    from swarm.strategy.monitor import switching_allocation

    st = [np.array([[0.0, float(i), 0.0] for i in range(6)]),
          np.array([[100.0, float(i), 0.0] for i in range(6)])]
    pos = np.array([[0.0, float(i), 0.0] for i in range(4)])  # all four on fire 0
    cur = [0, 0, 0, 0]
    q = np.array([2.6, 1.4])  # one member more on fire 1 cuts sum |n - q| from 2.8 to 0.8
    kw = dict(speed=10.0, interval=600.0, travel_weight=0.0)
    moved = switching_allocation(q, st, pos, cur, {}, switch_cost=1.0, **kw)
    assert sorted(p[0] for p in moved) == [0, 0, 0, 1]
    stay = switching_allocation(q, st, pos, cur, {}, switch_cost=2.5, **kw)
    assert [p[0] for p in stay] == [0, 0, 0, 0]
    fresh = switching_allocation(q, st, pos, [None] * 4, {}, switch_cost=2.5, **kw)
    assert sorted(p[0] for p in fresh) == [0, 0, 0, 1]  # waiting members pay no switch
    # a member still flying keeps its station
    kept = switching_allocation(q, st, pos, cur, {3: (0, 5)}, switch_cost=1.0, **kw)
    assert kept[3] == (0, 5)
    # a single station: only one member is placed
    one = switching_allocation(np.array([4.0]), [st[0][:1]], pos, [None] * 4, {}, **kw)
    assert sum(p is not None for p in one) == 1


def test_stations_lie_on_the_perimeter_one_footprint_diameter_apart(world):
    from swarm.strategy.monitor import perimeter_stations

    per = shapely.MultiPolygon([Point(1000, 1000).buffer(300, 64)])
    st = perimeter_stations(world, per)
    spacing = 2 * world.sensor.footprint
    assert len(st) == int(per.boundary.length // spacing)
    d = per.boundary.distance(shapely.points(st[:, :2]))
    assert np.all(d < 1e-6)
    g = world.terrain.height(st[:, 0], st[:, 1])
    assert np.allclose(st[:, 2] - g, world.sensor.altitude)
    gaps = np.linalg.norm(np.diff(st[:, :2], axis=0), axis=1)
    assert gaps.min() > 0.95 * spacing


# ---- the cycle -----------------------------------------------------------------------------


def test_the_cycle_locates_assesses_allocates_and_flies_safely(world, monitored):
    r = monitored
    assert len(r.cycles) == world.spread.cycles == 4
    names = [[a["fire"] for a in c["assessments"]] for c in r.cycles]
    assert "F2" in names[-1]  # lit after the start: the locator found it
    loc = [f for c in r.cycles for f in c["flights"] if f["uav"] == "locator"]
    assert [f["fire"] for f in loc] == ["F2"]
    areas = [a["area"] for c in r.cycles for a in c["assessments"] if a["fire"] == "F1"]
    assert areas and all(b >= a * 0.9 for a, b in zip(areas, areas[1:]))
    for c in r.cycles:
        for a in c["assessments"]:
            assert a["control"] == pytest.approx(a["area"] * a["severity"])
            assert 0 <= a["severity"] <= 100
        for u in c["allocation"].values():
            assert u["uavs"] <= u["stations"]
    assert r.separation.conflicts == 0
    assert r.clearance["ok"] and r.clearance["flights"] > len(r.tracks)


def test_observed_fraction_recomputed_independently_with_shapely(world, monitored):
    """The truth burnt area as the union of its burnt cells' squares, the footprints as
    discs around the tracks: the time average agrees with the monitor's."""
    r = monitored
    land = r.landscape
    tan = math.tan(math.radians(world.sensor.fov) / 2)
    fracs = []
    for t in r.series["t"]:
        pos = np.array([np.asarray(tr.position(t - world.spread.start_time)).reshape(3)
                        for tr in r.tracks])
        agl = pos[:, 2] - world.terrain.height(pos[:, 0], pos[:, 1])
        seen = unary_union([Point(p[:2]).buffer(a * tan, 64)
                            for p, a in zip(pos, agl) if a > 0])
        obs = tot = 0.0
        for toa in r.arrival.values():
            jj, ii = np.nonzero(toa <= t)
            if not len(jj):
                continue
            burnt = unary_union([box(land.x[i] - land.dx / 2, land.y[j] - land.dy / 2,
                                     land.x[i] + land.dx / 2, land.y[j] + land.dy / 2)
                                 for j, i in zip(jj, ii)])
            b = burnt.boundary
            obs += b.intersection(seen).length
            tot += b.length
        fracs.append(obs / tot)
    assert np.mean(fracs) == pytest.approx(r.metrics["observed_fraction"], abs=0.06)
    assert r.metrics["observed_fraction"] > 0.1


def test_replanning_observes_more_than_the_static_plan(world, monitored):
    from swarm.strategy.monitor import run_monitor

    static = run_monitor(world, seed=1, mode="static", leads=LEADS)
    assert monitored.metrics["observed_fraction"] > static.metrics["observed_fraction"]
    assert static.separation.conflicts == 0 and static.clearance["ok"]
    assert all(not c["flights"] for c in static.cycles)


def test_assimilation_improves_the_forecast(monitored):
    ja = monitored.metrics["jaccard"]
    for lead in ("300", "600"):
        assert ja[lead]["with"] >= ja[lead]["without"]
    assert ja["300"]["with"] > ja["300"]["without"]


@pytest.mark.slow
def test_the_same_seed_gives_the_same_cycles(world, monitored):
    from swarm.strategy.monitor import run_monitor

    again = run_monitor(world, seed=1, leads=LEADS)

    def strip(c):
        return {k: v for k, v in c.items() if k != "time_s"}

    assert json.dumps([strip(c) for c in again.cycles]) == json.dumps(
        [strip(c) for c in monitored.cycles])
    assert again.metrics["observed_fraction"] == monitored.metrics["observed_fraction"]

def test_the_truth_is_drawn_from_the_seed_unless_given(world):
    from swarm.strategy.monitor import forecast_weather, truth_weather

    d = world.to_dict()
    del d["spread"]["truth"]
    free = Scenario.from_dict(d, "x")
    a, b = truth_weather(free, 1), truth_weather(free, 2)
    assert a == truth_weather(free, 1) and a != b and a != forecast_weather(free)
    given = truth_weather(world, 1)
    assert given == truth_weather(world, 2)
    assert given.wind_speed == pytest.approx(1.6 * world.spread.wind_speed)
    assert given.moisture.dead_1h == 0.04 and given.moisture.dead_10h == 0.07


# ---- mission.json --------------------------------------------------------------------------


def test_mission_json_schema_3_carries_the_cycles_and_reads_back(world, monitored, tmp_path):
    from swarm.strategy.missionfile import MISSION_SCHEMA as SCHEMA
    from swarm.strategy.missionfile import MissionResult

    path = monitored.save(tmp_path)
    d = json.loads(path.read_text())
    assert d["schema"] == SCHEMA == 3
    assert [c["time"] for c in d["cycles"]] == [0.0, 300.0, 600.0, 900.0]
    c = d["cycles"][-1]
    for key in ("time", "perimeters", "assessments", "allocation", "flights"):
        assert key in c
    g = c["perimeters"]["F1"]
    assert g["type"] == "MultiPolygon" and len(g["coordinates"][0][0]) > 3
    assert d["scenario"]["spread"]["horizon"] == world.spread.horizon
    back = MissionResult.from_dict(d)
    assert back.schema == 3 and len(back.cycles) == 4
    d["cycles"][1]["time"] = -1.0
    with pytest.raises(ValueError, match=r"cycles\[1\].time: must increase"):
        MissionResult.from_dict(d)
    d["schema"] = 2  # a schema-2 file is read as before
    del d["cycles"]
    assert MissionResult.from_dict(d).schema == 2


def test_geojson_perimeters_are_lon_lat_where_georeferenced():
    from swarm.scenarios.landscape import geodesic_area, to_geojson_latlon

    s = load_scenario("jacksboro-spread")
    sq = shapely.MultiPolygon([box(0, 0, 1000, 1000)])
    g = to_geojson_latlon(s, sq)
    lon, lat = np.asarray(g["coordinates"][0][0]).T
    o = s.frame.origin
    assert np.all(np.abs(lat - o[0]) < 0.01) and np.all(np.abs(lon - o[1]) < 0.02)
    assert geodesic_area(s, sq) == pytest.approx(1e6, rel=2e-3)  # aeqd near its origin


# ---- the command ---------------------------------------------------------------------------


def test_monitor_command_writes_mission_json_and_figures(world, tmp_path, capsys):
    from swarm.cli import main

    f = tmp_path / "w.toml"
    f.write_text(world.to_toml())
    out = tmp_path / "out"
    assert main(["monitor", str(f), "--out", str(out), "--horizon", "600", "--dpi", "40"]) == 0
    text = capsys.readouterr().out
    assert "observed fraction" in text and "Jaccard" in text and "separation" in text
    d = json.loads((out / "mission.json").read_text())
    assert d["schema"] == 3 and len(d["cycles"]) == 2
    for name in ("isochrones.png", "observed_fraction.png", "fire_allocation.png"):
        assert (out / name).stat().st_size > 2000


def test_monitor_command_bad_input_is_one_line_status_2(tmp_path, capsys):
    from swarm.cli import main

    assert main(["monitor", "yan2024", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "has no [spread] table" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
    assert main(["monitor", "jacksboro-spread", "--horizon", "-3", "--out",
                 str(tmp_path / "o")]) == 2
    assert "--horizon" in capsys.readouterr().err


def test_stations_of_neighbouring_fires_keep_the_station_gap(world):
    from swarm.strategy.monitor import STATION_GAP, _distinct, perimeter_stations

    a = perimeter_stations(world, shapely.MultiPolygon([Point(900, 1000).buffer(150, 64)]))
    b = perimeter_stations(world, shapely.MultiPolygon([Point(902, 1000).buffer(150, 64)]))
    c = perimeter_stations(world, shapely.MultiPolygon([Point(1300, 1000).buffer(150, 64)]))
    gap = STATION_GAP * world.fleet.separation
    ka, kb, kc = _distinct([a, b, c], gap)
    assert len(ka) == len(a) and len(kb) == 0 and len(kc) == len(c)  # b: on a's stations
    every = np.vstack([ka, kc])
    d = np.linalg.norm(every[:, None] - every[None], axis=2) + np.eye(len(every)) * 1e9
    assert d.min() >= gap
    # nor on a fire point, where the locator hovers
    (kd,) = _distinct([a], gap, a[:1] + [0.0, 0.0, 1.0])
    assert len(kd) == len(a) - 1


def test_the_fire_feels_the_fleets_wind(world):
    """With a [wind] table the spread engine's wind is that wind (its speed at 10 m, its
    direction), and a second wind in [spread] is refused naming the key."""
    from swarm.scenarios.scenario import Scenario, ScenarioError

    d = world.to_dict()
    d["spread"].pop("wind_speed", None)
    d["spread"].pop("wind_from", None)
    d["wind"] = {"speed": 4.0, "direction": 200.0, "profile": "constant"}
    sc = Scenario.from_dict(d)
    assert sc.spread.wind_speed == pytest.approx(4.0) and sc.spread.wind_from == 200.0
    assert sc.spread.wind_speed == pytest.approx(sc.weather().wind_speed)
    d["spread"]["wind_speed"] = 6.0
    assert Scenario.from_dict(sc.to_dict()).spread == sc.spread  # it round-trips
    with pytest.raises(ScenarioError, match=r"spread\.wind_speed: differs from the \[wind\]"):
        Scenario.from_dict(d)



@pytest.mark.slow
def test_in_a_wind_the_horizons_speed_bounds_are_the_ground_speed_bound(monkeypatch):
    """With a [wind] the UAVs may fly faster over the ground than the airspeed limit: the
    monitor's reservation table (``prioritise(speed=)``) and its independent separation
    check (``speed_bound``) both use ``Scenario.ground_speed_max`` (max_speed + the
    strongest wind), as the dispatch does (docs/vehicle-energy-wind.md), never the
    still-air ``max_speed``; the horizon stays separated."""
    import swarm.fleet.deconflict as dc
    from swarm.scenarios.scenario import Scenario
    from swarm.strategy.monitor import run_monitor

    d = spread_world(5, n_fires=1, horizon=600.0).to_dict()
    d["spread"].pop("wind_speed", None)
    d["spread"].pop("wind_from", None)
    d["wind"] = {"speed": 7.0, "direction": 45.0, "profile": "constant"}
    sc = Scenario.from_dict(d)
    seen = {"prioritise": [], "check": []}
    real_p, real_c = dc.prioritise, dc.separation_check

    def prioritise(*a, **kw):
        seen["prioritise"].append(kw["speed"])
        return real_p(*a, **kw)

    def check(tracks, separation, speed_bound, *a, **kw):
        seen["check"].append(speed_bound)
        return real_c(tracks, separation, speed_bound, *a, **kw)

    monkeypatch.setattr(dc, "prioritise", prioritise)
    monkeypatch.setattr(dc, "separation_check", check)
    res = run_monitor(sc, seed=0)
    want = sc.ground_speed_max / sc.scale
    assert want > sc.vehicle.max_speed / sc.scale
    assert seen["check"]  # the horizon's check (a reservation only when a member moves)
    assert all(v == pytest.approx(want) for v in seen["check"] + seen["prioritise"]), seen
    assert res.separation.ok and res.separation.speed_bound == pytest.approx(want)
