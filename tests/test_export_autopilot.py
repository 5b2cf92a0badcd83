"""The autopilot's rules in the exports (docs/exports.md, "The autopilot's rules"): the
geofence and rally points read back by MAVSDK's own QGroundControl importer, the three
altitude frames re-checked against the DEM file with rasterio, ``--max-items`` (thinned to
fit, refused, split into parts that chain), the ``.params`` battery failsafe read back by
QGroundControl's file rules, and bad values of the new options."""

import json

import dem_readings
import numpy as np
import pytest
from dem_scene import write_dem_scenario
from test_autopilot_facts import _read_params_file
from test_export import ORIGIN, dispatch_from_legs

from swarm.cli import main
from swarm.exports.autopilot import inside
from swarm.exports.export import (
    MAV_CMD_DO_CHANGE_SPEED,
    ExportOptions,
    export_fleet,
    export_mission,
    mission_route,
    params_file,
    split_items,
)
from swarm.strategy.mission import plan_mission


@pytest.fixture(scope="module")
def mission_dict(paper):
    d = plan_mission(paper, seed=0, preset="constriction").to_dict()
    d["scenario"]["geo"] = {"origin": list(ORIGIN)}
    return d


@pytest.fixture(scope="module")
def dem_mission(tmp_path_factory):
    """The small UTM ridge DEM of tests/dem_scene.py, planned without refinement."""
    folder = tmp_path_factory.mktemp("dem")
    scen = write_dem_scenario(folder)
    out = folder / "out"
    assert main(["-q", "mission", "--scenario", str(scen), "--out", str(out), "--refine",
                 "none", "--no-figures", "--no-dispatch"]) == 0
    return out / "mission.json", folder / "dem.tif"


def test_geofence_and_rally_points_through_mavsdk_importer(mission_dict):
    pytest.importorskip("mavsdk")
    from mavsdk.plugins.mission_raw import MissionRaw
    from test_export_mavsdk import mavsdk_link

    text, route = export_mission(mission_dict, "plan")
    assert route.feasible and len(route.fence) == 16 and route.rally_tags[0] == "home"
    assert len(route.rally) >= 2  # home and at least one landing point along a leg
    with mavsdk_link() as (system, _):
        data = MissionRaw(system).import_qgroundcontrol_mission_from_string(text)
    fence, rally = data.geofence_items, data.rally_items
    assert len(fence) == len(route.fence) and len(rally) == len(route.rally)
    for it, (lat, lon) in zip(fence, route.fence):
        assert (it.command, it.frame, it.mission_type) == (5001, 0, 1)
        assert it.param1 == len(route.fence)
        assert abs(it.x * 1e-7 - lat) <= 0.5e-7 + 1e-12 and abs(it.y * 1e-7 - lon) <= 0.5e-7
    for it, (lat, lon, alt) in zip(rally, route.rally):
        assert (it.command, it.frame, it.mission_type) == (5100, 3, 2)
        assert abs(it.x * 1e-7 - lat) <= 0.5e-7 + 1e-12 and abs(it.y * 1e-7 - lon) <= 0.5e-7
        assert it.z == pytest.approx(alt, abs=1e-3)
    # every positioned item and rally point inside the polygon as the importer returned it
    poly = [(it.x * 1e-7, it.y * 1e-7) for it in fence]
    pos = [(it.x * 1e-7, it.y * 1e-7) for it in data.mission_items if it.x or it.y]
    assert len(pos) == sum(it.local is not None for it in route.items)
    assert inside(poly, np.asarray(pos)).all()
    assert inside(poly, np.asarray([(it.x * 1e-7, it.y * 1e-7) for it in rally])).all()
    # the rally altitude clears the highest ground of the workspace by the margins
    top = float(np.max(route.scenario.environment.checked_terrain.height(
        *np.meshgrid(np.linspace(0, 100, 101), np.linspace(0, 100, 101)))))
    c = route.scenario.environment.clearance
    assert route.rally[0][2] >= (top + c - route.home[2]) * route.scenario.scale
    assert route.fence_alt_m >= route.rally[0][2] + route.vehicle.tracking_margin


def _items(plan):
    return json.loads(plan.read_text())["mission"]


@pytest.mark.slow
def test_three_altitude_frames_rechecked_against_the_dem(dem_mission, tmp_path):
    """relative, amsl and terrain frames of the same mission, read back against the GeoTIFF
    with rasterio: the relative and AMSL routes are the same points; the terrain-frame
    altitude + rasterio's bilinear reading at the item is the planned AMSL height; and the
    path ArduPilot flies between terrain-frame items (the bilinear reading plus the height
    above it interpolated) keeps the clearance above the highest of the 4 posts."""
    mission, tif = dem_mission
    m = json.loads(mission.read_text())
    c = m["scenario"]["planner"]["clearance"]
    plans = {}
    for frame in ("relative", "amsl", "terrain"):
        plans[frame] = tmp_path / f"{frame}.plan"
        assert main(["-q", "export", str(mission), "--format", "plan", "--alt-frame", frame,
                     "--firmware", "ardupilot", "--out", str(plans[frame])]) == 0
    rel, amsl = _items(plans["relative"]), _items(plans["amsl"])
    home = rel["plannedHomePosition"]
    pr = [it for it in rel["items"] if it["frame"] == 3]
    pa = [it for it in amsl["items"] if it["frame"] == 0]
    assert len(pr) == len(pa) > 3
    for a, b in zip(pr, pa):
        assert a["params"][4:6] == b["params"][4:6]
        assert b["params"][6] == pytest.approx(home[2] + a["params"][6], abs=2e-3)
    route = mission_route(json.loads(mission.read_text()),
                          ExportOptions(alt_frame="terrain", firmware="ardupilot"),
                          base_dir=mission.parent)
    assert route.feasible
    ter = _items(plans["terrain"])
    pt = [it for it in ter["items"] if it["frame"] == 10]
    lat = np.array([it["params"][4] for it in pt])
    lon = np.array([it["params"][5] for it in pt])
    agl = np.array([it["params"][6] for it in pt])
    bil = dem_readings.readings(tif, lat, lon)["bilinear"]
    from swarm.exports.export import to_geodetic

    planned = to_geodetic(route.scenario, np.array([it.local for it in route.items
                                                     if it.local is not None]), route.origin)
    land = np.array([it["command"] == 21 for it in pt])
    err = np.abs(agl + bil - planned[:, 2])[~land]
    print("terrain frame: |AGL + rasterio bilinear - planned AMSL| max", err.max())
    assert err.max() < 0.05  # the pipeline's transform vs rasterio's (the reading's error)
    # the terrain-following path between items against the file's posts
    import pyproj

    geod = pyproj.Geod(ellps="WGS84")
    sc = route.scenario
    ends = [to_geodetic(sc, p, route.origin)[:2] for p in
            [sc.start] + [f.position for f in sc.fires]]
    worst = {"terrain": np.inf, "terrain_anywhere": np.inf}
    pts_ll = np.array([[it["params"][4], it["params"][5]] for it in pt])
    for a, b, ha, hb in zip(pts_ll[:-1], pts_ll[1:], agl[:-1], agl[1:]):
        t = np.linspace(0, 1, 400)
        ll = a + t[:, None] * (b - a)
        r = dem_readings.readings(tif, ll[:, 0], ll[:, 1])
        z = r["bilinear"] + ha + t * (hb - ha)  # ArduPilot's terrain-following path
        far = np.ones(len(t), bool)
        for la, lo in ends:
            far &= np.asarray(geod.inv(np.full(len(t), lo), np.full(len(t), la), ll[:, 1],
                                       ll[:, 0])[2]) > 4.0 * c
        worst["terrain_anywhere"] = min(worst["terrain_anywhere"],
                                        float(np.nanmin(z - r["max4"])))
        if far.any():
            worst["terrain"] = min(worst["terrain"], float(np.nanmin((z - r["max4"])[far])))
    points = [tuple(e) for e in ends]
    for frame in ("relative", "amsl"):
        if frame == "amsl":  # dem_readings reads relative altitudes: AMSL less home's
            d = json.loads(plans["amsl"].read_text())
            for it in d["mission"]["items"]:
                if it["frame"] == 0:
                    it["params"][6] -= home[2]
            plans["amsl"].write_text(json.dumps(d))
        worst[frame] = dem_readings.clearance_minima(plans[frame], tif, points, 4.0 * c)["max4"]
    print("least height above the highest of 4 posts:", worst)
    for frame in ("relative", "amsl", "terrain"):
        assert worst[frame] >= c - 0.5, (frame, worst)
    assert worst["terrain_anywhere"] >= -1e-6  # never under the posts, take-off included


def test_max_items_thins_to_fit_refuses_and_splits_a_fleet_into_parts(mission_dict, tmp_path,
                                                                       capsys):
    _, full = export_mission(mission_dict, "plan")
    n = len(full.items)
    _, fit = export_mission(mission_dict, "plan", options=ExportOptions(max_items=n - 1))
    assert len(fit.items) <= n - 1 and fit.feasible and fit.info["tolerance"] > 0.25
    src = tmp_path / "m.json"
    src.write_text(json.dumps(mission_dict))
    out = tmp_path / "r.plan"
    assert main(["-q", "export", str(src), "--format", "plan", "--max-items", "5",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--max-items" in err[0] and "items" in err[0]
    assert not out.exists() and not out.with_suffix(".params").exists()
    d = dict(mission_dict)
    d["dispatch"] = dispatch_from_legs(d)
    files, routes = export_fleet(d, "plan", ExportOptions(max_items=6))
    man = json.loads(files["fleet.json"])
    loc = next(r for r in man["routes"] if r["name"] == "locator")
    assert len(loc["parts"]) > 1 and "parts" in man
    chain = []
    for k, name in enumerate(loc["parts"]):
        items = json.loads(files[name])["mission"]["items"]
        assert len(items) <= 6
        if k:  # a later part starts with the speed and flies on
            assert items[0]["command"] == MAV_CMD_DO_CHANGE_SPEED
            items = items[1:]
        chain += [(it["command"], it["params"]) for it in items]
    want = json.loads(json.dumps([(it.command, it.params) for it in routes[0].items]))
    got = json.loads(json.dumps(chain).replace("NaN", "null"))
    want = [(c, [None if v != v else round(v, 8 if j in (4, 5) else 6) for j, v in
                 enumerate(p)]) for c, p in want]
    assert [c for c, _ in got] == [c for c, _ in want]
    assert split_items(routes[0].items, 10**6) == [list(routes[0].items)]


@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_params_file_holds_the_battery_failsafe_and_fence(mission_dict, firmware):
    _, route = export_mission(mission_dict, "plan",
                              options=ExportOptions(firmware=firmware, battery_volts=22.2))
    rows = {r[2]: (r[3], r[4]) for r in _read_params_file(params_file(route))}
    v = route.vehicle
    r = v.battery_reserve
    if firmware == "px4":
        assert rows["BAT_LOW_THR"] == (pytest.approx(r), 9)
        assert rows["BAT_CRIT_THR"] == (pytest.approx(r / 2), 9)
        assert rows["BAT_EMERGEN_THR"][0] == pytest.approx(min(0.05, r / 4))
        assert rows["COM_LOW_BAT_ACT"] == (3, 6)
        assert rows["GF_MAX_VER_DIST"][0] == route.fence_alt_m
    else:
        mah = v.battery_wh * v.battery_usable / 22.2 * 1000
        assert rows["BATT_CAPACITY"] == (round(mah), 6)
        assert rows["BATT_LOW_MAH"][0] == pytest.approx(r * mah, abs=0.1)
        assert rows["BATT_CRT_MAH"][0] == pytest.approx(r / 2 * mah, abs=0.1)
        assert rows["BATT_FS_LOW_ACT"] == (2, 2) and rows["BATT_FS_CRT_ACT"] == (1, 2)
        assert rows["FENCE_ALT_MAX"][0] == max(route.fence_alt_m, 10.0)
        assert rows["FENCE_TYPE"] == (5, 2)
    assert params_file(export_mission(mission_dict, "plan", options=ExportOptions(
        firmware="generic"))[1]) is None


@pytest.mark.parametrize("args, key", [
    (["--alt-frame", "agl"], "--alt-frame"), (["--max-items", "2"], "--max-items"),
    (["--max-items", "many"], "--max-items"), (["--battery-volts", "-3"], "--battery-volts"),
    (["--battery-volts", "nan"], "--battery-volts"),
    (["--alt-frame", "terrain"], "--alt-frame"),  # PX4 (the default) refuses frame 10
    (["--alt-frame", "terrain", "--firmware", "ardupilot"], "--alt-frame"),  # no DEM
])
def test_bad_new_options_exit_2_in_one_line_nothing_written(mission_dict, tmp_path, capsys,
                                                            args, key):
    src = tmp_path / "m.json"
    src.write_text(json.dumps(mission_dict))
    out = tmp_path / "r.plan"
    try:
        rc = main(["-q", "export", str(src), "--format", "plan", "--out", str(out), *args])
    except SystemExit as e:  # argparse's own one-line usage error
        rc = e.code
    assert rc == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(err) == 1 and key in err[0] and args[1] in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json"]


@pytest.mark.parametrize("frame, number", [("amsl", 0), ("terrain", 10)])
def test_amsl_and_terrain_frame_plans_upload_to_a_mavsdk_autopilot(dem_mission, frame, number):
    """MAVSDK imports the frame-0 and frame-10 plans and a MissionRawServer receives every
    positioned item in that frame with its altitude (ArduPilot takes frame 10; PX4 would
    refuse it, which is why the export refuses terrain with --firmware px4)."""
    pytest.importorskip("mavsdk")
    from test_export_mavsdk import upload_plan

    mission, _ = dem_mission
    text, route = export_mission(json.loads(mission.read_text()), "plan",
                                 options=ExportOptions(alt_frame=frame, firmware="ardupilot"))
    assert route.feasible
    _, received = upload_plan(text)
    items = json.loads(text)["mission"]["items"]
    assert len(received) == len(items)
    pos = [(r, it) for r, it in zip(received, items) if it["command"] in (16, 19, 21, 22)]
    assert pos and all(r.frame == number for r, _ in pos)
    for r, it in pos:
        assert abs(r.x - it["params"][4] * 1e7) <= 0.5 + 1e-6
        assert r.z == pytest.approx(it["params"][6], abs=1e-3)


def test_terrain_frame_splits_a_segment_whose_terrain_following_path_dips(tmp_path):
    """A straight segment 2 m above the clearance at both ends and clear all along, flown in
    the terrain frame, follows the DEM's bilinear reading at the interpolated height above
    it: across this slope that path comes 4.2 m under the margin of the highest of the 4
    posts. The export splits the segment at its middles until the path is clear."""
    from swarm.exports.autopilot import terrain_follow, terrain_path
    from swarm.scenarios.scenario import load_scenario
    from trajopt.feasibility.route import check_polyline

    sc = load_scenario(str(write_dem_scenario(tmp_path)))
    env, posts = sc.environment, sc.terrain.envelope
    xy = np.array([[3054.3909, 1827.2724], [3513.8428, 1200.5061]])  # local metres
    w = np.column_stack([xy, posts.height(xy[:, 0], xy[:, 1]) + env.clearance + 2.0])
    far = w + [5000.0, 5000.0, 0.0]  # the leg's ends far away: the full margin all along
    assert check_polyline(env, w, far[0], far[1])[0].feasible
    dip = check_polyline(env, terrain_path(sc, w), far[0], far[1])[0]
    assert not dip.feasible and dip.min_slack < -4.0
    split, orig, rep = terrain_follow(sc, w, far[0], far[1], 2.0)
    assert rep.feasible and len(split) > 2 and list(orig) == [0] * (len(split) - 1)
    assert check_polyline(env, terrain_path(sc, split), far[0], far[1])[0].feasible
    # the path flown, against the posts themselves: never under the margin
    p = terrain_path(sc, split, 1.0)
    assert float(np.min(p[:, 2] - posts.height(p[:, 0], p[:, 1]))) >= env.clearance - 1e-6
