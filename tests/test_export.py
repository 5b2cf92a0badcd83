"""swarm.exports.export: routes (take-off, speeds, waypoints, loiter, end) kept clear by thin-with-repair,
read back by real parsers (pymavlink for QGC WPL), mission.json validated on load, unsafe
output never written. The MAVSDK upload test is tests/test_export_mavsdk.py."""

import csv
import io
import json
import math
import os

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.cli import main
from swarm.exports.export import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_DELAY,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_LOITER_TIME,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    ExportError,
    ExportOptions,
    export_fleet,
    export_mission,
    rdp,
)
from swarm.runtime.fileio import write_atomic
from swarm.scenarios.scenario import random_scenario
from swarm.strategy.mission import plan_mission
from swarm.strategy.missionfile import MissionFormatError, MissionResult
from trajopt import check_samples
from trajopt.feasibility.route import check_polyline, segment_spacing, slope_bound, thin_with_repair

ORIGIN = (46.55, 7.98, 1500.0)
FIRES = ["F1", "F2", "F3", "F4", "F5"]


@pytest.fixture(scope="module")
def mission_dict(paper):
    d = plan_mission(paper, seed=0, preset="constriction").to_dict()
    d["scenario"]["geo"] = {"origin": list(ORIGIN)}
    return d


def _copy(d):
    return json.loads(json.dumps(d))


def dispatch_from_legs(d, speed=10.0, per_fire=2, stagger=12.5):
    """A ``dispatch`` in the format of docs/mission-json.md built from a real mission's legs: ``per_fire`` members
    for each of the first two fires, waiting at the start, flying the mission's flown paths
    (start -> F1, and start -> F1 -> F2) at ``speed`` m/s, departures ``stagger`` s apart."""
    m = MissionResult.from_dict(d)
    scale = m.scenario.scale
    paths = [leg.flown_path(m.scenario.environment).samples for leg in m.legs[:2]]
    routes = [paths[0], np.vstack([paths[0], paths[1][1:]])]
    out, uav = [], 0
    for fire, pos in zip(FIRES[:2], routes):
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        for j in range(per_fire):
            dep = stagger * uav
            t, p = dep + s * scale / speed, pos
            if j % 2:  # this one's trajectory also holds its wait on the ground from t = 0
                t, p = np.concatenate([[0.0], t]), np.vstack([pos[:1], pos])
            out.append({"uav": uav, "fire": fire, "base": pos[0].tolist(),
                        "station": pos[-1].tolist(), "depart": dep, "arrive": float(t[-1]),
                        "trajectory": {"t": t.tolist(), "position": p.tolist()}})
            uav += 1
    return out


def _seg_dist(p, a, b):
    ab = b - a
    t = np.clip((p - a) @ ab / max(ab @ ab, 1e-300), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10**6), st.floats(0.01, 2.0))
def test_rdp_keeps_every_dropped_point_within_tolerance(seed, tol):
    rng = np.random.default_rng(seed)
    p = np.cumsum(rng.normal(0, 1, (200, 3)), axis=0)
    keep = rdp(p, tol)
    assert keep[0] == 0 and keep[-1] == len(p) - 1 and np.all(np.diff(keep) > 0)
    for i, j in zip(keep[:-1], keep[1:]):
        if j > i + 1:
            assert _seg_dist(p[i + 1:j], p[i], p[j]).max() <= tol + 1e-9


def _enu(lat, lon, alt):
    return np.array(pymap3d.geodetic2enu(lat, lon, alt, *ORIGIN))


# --------------------------------------------------------------------------------------------
# the route


def test_route_structure_takeoff_speed_waypoints_end(mission_dict):
    text, route = export_mission(mission_dict, "plan")
    assert route.feasible
    cmds = [it.command for it in route.items]
    assert cmds[0] == MAV_CMD_NAV_TAKEOFF and cmds[1] == MAV_CMD_DO_CHANGE_SPEED
    assert cmds[-1] == MAV_CMD_NAV_RETURN_TO_LAUNCH
    tags = [it.tag for it in route.items if it.tag.startswith("F")]
    assert tags == FIRES
    # the take-off climbs straight up from home to the first waypoint's height
    top, w1 = route.items[0].local, route.items[2].local
    assert top[:2] == pytest.approx(route.home[:2]) and top[2] == pytest.approx(w1[2])
    # every positioned item's local point is on the checked route, and the route is clear
    for leg in route.legs:
        rep, _ = check_polyline(route.scenario.environment, leg.waypoints, leg.start, leg.end,
                                spacing=segment_spacing(route.scenario.environment) / 3)
        assert rep.feasible, leg.name
    # the return: a climb over F5 to the return altitude, which clears the ground home
    ret = route.legs[-1]
    assert ret.name == "return" and ret.clear
    assert route.return_alt_m > 0


def test_end_land_none_and_loiter(mission_dict):
    _, land = export_mission(mission_dict, "plan", options=ExportOptions(end="land", loiter=12))
    assert land.items[-1].command == MAV_CMD_NAV_LAND
    loit = [it for it in land.items if it.command == MAV_CMD_NAV_LOITER_TIME]
    assert [it.tag for it in loit] == FIRES and all(it.params[0] == 12 for it in loit)
    _, none = export_mission(mission_dict, "plan", options=ExportOptions(end="none"))
    assert none.items[-1].tag == "F5" and none.items[-1].command == MAV_CMD_NAV_WAYPOINT


def test_qgc_wpl_parses_in_pymavlink_with_expected_items_and_coordinates(mission_dict, tmp_path):
    from pymavlink import mavwp

    text, route = export_mission(mission_dict, "qgc-wpl")
    f = tmp_path / "m.waypoints"
    f.write_text(text)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110" and all(line.count("\t") == 11 for line in lines[1:])
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(f))
    assert n == loader.count() == len(route.items) + 1  # home on line 0
    home = loader.wp(0)
    assert home.frame == 0 and (home.x, home.y) == pytest.approx(ORIGIN[:2], abs=1e-8)
    for k, it in enumerate(route.items, start=1):
        w = loader.wp(k)
        assert (w.seq, w.command, w.frame) == (k, it.command, it.frame)
        if it.local is not None and it.command != MAV_CMD_NAV_LAND:
            assert w.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT
            e, nn, _ = _enu(w.x, w.y, ORIGIN[2] + w.z)  # relative altitude above home (z = 0)
            np.testing.assert_allclose([e, nn, w.z], it.local, atol=2e-3)
    assert 5 <= sum(it.command == MAV_CMD_NAV_WAYPOINT for it in route.items) <= 300
    f5 = next(it for it in route.items if it.tag == "F5")
    np.testing.assert_allclose(f5.local, [74, 73, 44], atol=1e-6)


def test_plan_json_states_vehicle_and_speeds(mission_dict):
    d = _copy(mission_dict)
    d["scenario"].pop("vehicle", None)  # the defaults of [vehicle]
    for ld in d["legs"]:  # untimed legs: the vehicle's cruise speed throughout
        ld.pop("trajectory", None)
    text, route = export_mission(d, "plan", options=ExportOptions(firmware="ardupilot"))
    m = json.loads(text)["mission"]
    assert json.loads(text)["fileType"] == "Plan"
    assert m["firmwareType"] == 3 and m["vehicleType"] == 2
    assert m["cruiseSpeed"] == m["hoverSpeed"] == 10.0  # [vehicle] default cruise_speed
    assert m["plannedHomePosition"][:2] == pytest.approx(ORIGIN[:2])
    assert len(m["items"]) == len(route.items)
    for i, (it, r) in enumerate(zip(m["items"], route.items), start=1):
        assert it["type"] == "SimpleItem" and it["doJumpId"] == i
        assert it["command"] == r.command and len(it["params"]) == 7
        if it["frame"] == 3 and it["command"] != MAV_CMD_NAV_LAND:
            lat, lon, alt = it["params"][4:]
            np.testing.assert_allclose(_enu(lat, lon, ORIGIN[2] + alt), r.local, atol=2e-3)
    speeds = [it for it in m["items"] if it["command"] == MAV_CMD_DO_CHANGE_SPEED]
    assert len(speeds) == 1 and speeds[0]["params"][:2] == [1.0, 10.0]  # ground speed, cruise


def test_speed_changes_follow_a_leg_trajectory(mission_dict):
    """A leg trajectory (the format of docs/mission-json.md) that flies the first half of every leg at 4 m/s and
    the rest at 11 m/s gives DO_CHANGE_SPEED items at those speeds where it changes."""
    d = _copy(mission_dict)
    m = MissionResult.from_dict(d)
    t0 = 0.0
    for leg, ld in zip(m.legs, d["legs"]):
        pos = leg.flown_path(m.scenario.environment).samples
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
        v = np.where(s < s[-1] / 2, 4.0, 11.0)
        dt = np.diff(s) / v[1:]
        t = t0 + np.concatenate([[0.0], np.cumsum(dt)])
        ld["trajectory"] = {"duration": float(t[-1] - t[0]), "t": t.tolist(),
                            "position": pos.tolist()}
        t0 = float(t[-1])
    d["schema"] = 2
    d["scenario"]["vehicle"] = {"kind": "multirotor", "cruise_speed": 8.0, "max_speed": 12.0}
    _, route = export_mission(d, "plan")
    sp = [it.params[1] for it in route.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
    # a segment's speed is its chord over the planned time (a mean where it straddles the
    # change); every item is a material change from the one before
    assert len(sp) >= 3
    assert all(3.9 <= v <= 11.01 for v in sp)
    assert all(abs(b - a) > max(0.15 * a, 0.5) for a, b in zip(sp[:-1], sp[1:]))
    assert any(v == pytest.approx(4.0, abs=0.2) for v in sp)
    assert any(v == pytest.approx(11.0, abs=0.2) for v in sp)
    assert all(leg.timed for leg in route.legs if leg.name in FIRES)


def test_geojson_linestrings_lon_lat_alt_never_nan(mission_dict):
    text, route = export_mission(mission_dict, "geojson")
    g = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"))
    lines = [f for f in g["features"] if f["geometry"]["type"] == "LineString"]
    points = [f for f in g["features"] if f["geometry"]["type"] == "Point"]
    assert len(lines) == len(route.legs) and len(points) == 5
    for f, leg in zip(lines, route.legs):
        c = np.asarray(f["geometry"]["coordinates"])
        assert c.shape == (len(leg.waypoints), 3) and np.all(np.isfinite(c))
        assert "sea level" in f["properties"]["altitude_datum"]
        lon, lat, alt = c[-1]
        np.testing.assert_allclose(_enu(lat, lon, alt), leg.waypoints[-1], atol=2e-3)


def test_csv_samples(mission_dict):
    text, route = export_mission(mission_dict, "csv")
    rows = list(csv.DictReader(io.StringIO(text)))
    fl = [leg for leg in route.legs if leg.name in FIRES]
    assert len(rows) == sum(len(leg.dense) for leg in fl) >= 5000
    assert rows[-1]["target"] == "F5" and float(rows[-1]["x"]) == pytest.approx(74, abs=1e-5)


# --------------------------------------------------------------------------------------------
# thin with repair


def test_repair_makes_every_segment_clear_where_plain_rdp_cuts_the_margin(mission_dict, paper):
    """A coarse RDP tolerance (5 units) cuts the margin on plain RDP; repair splits until
    every straight segment is clear, without relaxing the check."""
    env = paper.environment
    m = MissionResult.from_dict(mission_dict)
    cut = 0
    for leg in m.legs:
        s = leg.flown_path(env).samples
        plain = s[rdp(s, 5.0)]
        rep_plain, _ = check_polyline(env, plain, leg.start, leg.end)
        cut += not rep_plain.feasible
        th = thin_with_repair(env, s, 5.0, leg.start, leg.end)
        assert th.clear and th.report.min_slack >= -1e-6
        assert set(rdp(s, 5.0)) <= set(th.indices)
    assert cut >= 1  # the repair had something to do


def test_repair_keeps_half_the_planned_reserve(paper):
    """A path 1 unit above the margin everywhere but its ends: a coarse RDP route cuts into
    that reserve; with ``keep`` every segment keeps at least half of what its samples had."""
    env = paper.environment
    m = plan_mission(paper, seed=0, preset="constriction")
    leg = m.legs[0]
    s = leg.pso.path.dense()
    s = s + np.array([0, 0, 1.0]) * np.minimum(
        1.0, np.minimum(np.linalg.norm(s - s[0], axis=1), np.linalg.norm(s - s[-1], axis=1)))[:, None]
    s[0], s[-1] = leg.start, leg.end
    plain = thin_with_repair(env, s, 2.0, leg.start, leg.end)
    kept = thin_with_repair(env, s, 2.0, leg.start, leg.end, keep=1.0)
    assert plain.clear and kept.clear
    own = env.clearance_of(s, leg.start, leg.end)
    for i, j, c in zip(kept.indices[:-1], kept.indices[1:], kept.segments):
        if j > i + 1:
            assert c.report.min_slack >= 0.5 * min(1.0, own[i:j + 1].min()) - 1e-6
    assert kept.report.min_slack >= plain.report.min_slack


def test_needle_peak_is_caught_by_the_terrain_following_spacing():
    """A straight segment under a needle hill (spread 0.01) that a fixed 0.05 spacing steps
    over is found not clear: the spacing follows the narrowest feature."""
    from swarm.scenarios.scenario import load_scenario

    sc = load_scenario({"name": "needle", "workspace": {"lower": [0, 0, 0],
                                                        "upper": [100, 100, 100]},
                        "terrain": {"kind": "gaussian_hills", "base": 0.0, "hills": [
                            {"center": [50.025, 50.0], "height": 90, "spread": [0.01, 0.01]}]},
                        "start": {"position": [10, 50, 5]},
                        "fires": [{"name": "F1", "position": [90, 50, 5]}]})
    env = sc.environment
    assert segment_spacing(env) <= 0.01 / 10
    a, b = np.array([10.0, 50, 5]), np.array([90.0, 50, 5])
    rep, _ = check_polyline(env, [a, b])
    assert not rep.feasible and rep.n_under_terrain > 0
    # what a fixed 0.05 spacing sees: every check point clear (the peak falls between two)
    pts = a + np.linspace(0, 1, 1601)[:, None] * (b - a)
    assert check_samples(env, pts, a, b).feasible
    # and even at that spacing the Lipschitz bound between check points finds the peak
    coarse, _ = check_polyline(env, [a, b], spacing=0.05)
    assert not coarse.feasible and coarse.n_under_terrain > 0


def test_lipschitz_bound_closes_the_gaps_between_check_points(paper):
    """slope_bound is a true bound of the slack's rate of change (random segments), and a
    verdict of clear holds at 50x the check's density."""
    env = paper.environment
    L = slope_bound(env)
    rng = np.random.default_rng(0)
    for _ in range(200):
        p = rng.uniform([0, 0, 0], [100, 100, 100], (2, 3))
        q = p[0] + np.linspace(0, 1, 2001)[:, None] * (p[1] - p[0])
        s = env.clearance_of(q, [0, 0, 0], [74, 73, 44])
        rate = np.abs(np.diff(s)) / np.linalg.norm(np.diff(q, axis=0), axis=1)
        assert rate.max() <= L
    m = plan_mission(paper, seed=1, preset="constriction")
    for leg in m.legs:
        s = leg.pso.path.dense()
        rep, _ = check_polyline(env, s, leg.start, leg.end)
        if rep.feasible:
            fine = np.vstack([a + np.linspace(0, 1, 51)[:, None] * (b - a)
                              for a, b in zip(s[:-1], s[1:])])
            assert check_samples(env, fine, leg.start, leg.end).feasible


@pytest.mark.parametrize("seed", [3, 11])
def test_random_scenarios_export_clear(seed):
    sc = random_scenario(seed, n_hills=(4, 8), n_fires=(2, 3))
    d = plan_mission(sc, seed=0, preset="constriction").to_dict()
    text, route = export_mission(d, "plan", origin=ORIGIN)
    m = MissionResult.from_dict(d)
    if all(leg.pso.feasible for leg in m.legs):
        assert route.feasible, route.violations()
    else:  # a leg the planner could not clear: refused, with the place said
        assert not route.feasible and route.violations()


# --------------------------------------------------------------------------------------------
# mission.json validated on load


def _bad_missions(d):
    """(name, crafted mission dict, a fragment of the expected one-line error)."""
    out = []
    x = _copy(d); x["legs"] = "abc"; out.append(("legs-str", x, "legs: expected a non-empty list"))
    x = _copy(d); x["legs"][1]["pso"]["samples"] = []; out.append(("empty", x, "legs[1].pso.samples"))
    x = _copy(d); x["legs"][0]["pso"]["samples"] = [[1, 2]] * 5
    out.append(("2-coord", x, "legs[0].pso.samples[0]: expected [x, y, z]"))
    x = _copy(d); x["legs"][2]["pso"]["samples"][7] = [1e308, 0, 0]
    out.append(("1e308", x, "legs[2].pso.samples[7]: lies far outside the workspace"))
    x = _copy(d); s = x["legs"][3]["pso"]["samples"]; x["legs"][3]["pso"]["samples"] = s[:len(s) // 2]
    out.append(("truncated", x, "does not end at its fire F4"))
    x = _copy(d); x["legs"] = x["legs"][::-1]
    out.append(("reversed", x, "legs[0].from: does not meet where the mission is (start)"))
    x = _copy(d); x["legs"][2]["from"] = [0, 0, 0]; out.append(("join", x, "legs[2].from"))
    x = _copy(d); x["schema"] = 7; out.append(("schema", x, "schema: unsupported version"))
    x = _copy(d); x["legs"][0]["target"] = "F9"; out.append(("target", x, "legs[0].target"))
    x = _copy(d); x["legs"][0]["pso"]["samples"][3][1] = float("nan")
    out.append(("nan", x, "legs[0].pso.samples[3]: expected finite numbers"))
    x = _copy(d); del x["legs"][0]["pso"]; out.append(("no-pso", x, "legs[0].pso: is required"))
    x = _copy(d); x["dispatch"] = [{"uav": 0}]; out.append(("dispatch", x, "dispatch[0].fire"))
    x = _copy(d); x["scenario"]["fires"] = 3; out.append(("scenario", x, "scenario: fires"))
    return out


def test_crafted_missions_refused_with_field_path(mission_dict):
    for name, d, msg in _bad_missions(mission_dict):
        with pytest.raises(MissionFormatError) as e:
            MissionResult.from_dict(d)
        assert msg in str(e.value), (name, str(e.value))
        assert "\n" not in str(e.value)


def test_crafted_missions_exit_2_one_line(mission_dict, tmp_path, capsys):
    for name, d, msg in _bad_missions(mission_dict):
        f = tmp_path / f"{name}.json"
        f.write_text(json.dumps(d))
        capsys.readouterr()
        assert main(["export", str(f), "--format", "plan"]) == 2, name
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and msg in err and "Traceback" not in err, (name, err)
        assert not (tmp_path / f"{name}.plan").exists()
    bad = tmp_path / "bad.json"
    for text in ("{", "[1, 2]", "\x00\xff"):
        bad.write_text(text)
        assert main(["export", str(bad)]) == 2
        assert capsys.readouterr().err.count("\n") == 1


def test_schema_1_files_still_load(mission_dict):
    d = _copy(mission_dict)
    d.pop("schema", None)
    m = MissionResult.from_dict(d)
    assert m.schema == 1 and len(m.legs) == 5
    assert MissionResult.from_dict(mission_dict).schema == 3  # what it writes
    # a loaded mission answers like a planned one: length, verdicts, best paths
    assert m.length == pytest.approx(mission_dict["length"], rel=1e-3)
    assert m.feasible == mission_dict["feasible"]
    assert [leg.flown for leg in m.legs] == ["pso"] * 5  # this mission was not refined
    assert m.legs[0].best_path.dense().shape[1] == 3


def test_flown_path_rule_rechecks_instead_of_trusting_the_file(mission_dict, paper):
    """A refined path wrongly flagged feasible (it runs along the ground) is not flown: the
    export re-checks it and flies the clear PSO path."""
    d = _copy(mission_dict)
    leg = d["legs"][0]
    a, b = np.asarray(leg["from"]), np.asarray(leg["to"])
    t = np.linspace(0, 1, 400)[:, None]
    bad = a + t * (b - a)
    bad[1:-1, 2] = 0.0  # on the ground between the endpoints: under the margin
    leg["refined"] = {"method": "nlp", "status": "Solve_Succeeded", "feasible": True,
                      "length": 1.0, "samples": bad.tolist()}
    m = MissionResult.from_dict(d)
    fp = m.legs[0].flown_path(paper.environment)
    assert fp.kind == "pso" and fp.refused is not None and not fp.refused.feasible
    # the stored verdict alone would have flown it
    assert m.legs[0].flown_path().kind == "refined" and m.legs[0].flown == "refined"
    _, route = export_mission(d, "plan")
    assert route.feasible and route.legs[0].kind == "pso"


# --------------------------------------------------------------------------------------------
# the command: unsafe output never written, inputs checked


def _unsafe(d):
    """Every path of leg 2 along the ground (both flagged feasible): no clear path to fly."""
    x = _copy(d)
    leg = x["legs"][1]
    a, b = np.asarray(leg["from"]), np.asarray(leg["to"])
    t = np.linspace(0, 1, 500)[:, None]
    p = a + t * (b - a)
    p[1:-1, 2] = 0.0
    leg["pso"]["samples"] = p.tolist()
    leg.pop("refined", None)
    return x


def test_not_clear_writes_nothing_says_where_exit_3(mission_dict, tmp_path, capsys):
    f = tmp_path / "m.json"
    f.write_text(json.dumps(_unsafe(mission_dict)))
    out = tmp_path / "q.waypoints"
    assert main(["-q", "export", str(f), "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert not out.exists() and not list(tmp_path.glob("*.tmp"))
    assert "leg 2 (to F2" in err and "NOT CLEAR at (" in err and "lat " in err
    assert "below the 0.5 m clearance margin" in err and "under the ground" in err
    assert "nothing written" in err
    assert main(["-q", "export", str(f), "--out", str(out), "--force"]) == 3
    assert out.read_text().startswith("QGC WPL 110")


def test_out_equal_to_input_refused(mission_dict, tmp_path, capsys):
    f = tmp_path / "m.json"
    text = json.dumps(mission_dict)
    f.write_text(text)
    assert main(["export", str(f), "--out", str(f)]) == 2
    assert "input mission" in capsys.readouterr().err
    assert main(["export", str(f), "--out", str(tmp_path / "." / "m.json")]) == 2
    assert f.read_text() == text


@pytest.mark.parametrize("origin, key", [("nan,7.1,900", "--origin[0]"),
                                         ("91,7.1,900", "--origin[0]"),
                                         ("46,400,900", "--origin[1]"),
                                         ("46,7,inf", "--origin[2]"),
                                         ("1,2", "--origin"), ("a,b,c", "--origin")])
def test_origin_validated_like_the_scenario(mission_dict, tmp_path, capsys, origin, key):
    d = _copy(mission_dict)
    del d["scenario"]["geo"]
    f = tmp_path / "m.json"
    f.write_text(json.dumps(d))
    assert main(["export", str(f), "--origin", origin, "--format", "geojson"]) == 2
    err = capsys.readouterr().err
    assert key in err and err.count("\n") == 1
    assert not (tmp_path / "m.geojson").exists()
    with pytest.raises(ExportError, match="no \\[geo\\] origin"):
        export_mission(d, "plan")


def test_huge_tolerance_is_repaired_not_written_unsafe(mission_dict, tmp_path):
    f = tmp_path / "m.json"
    f.write_text(json.dumps(mission_dict))
    out = tmp_path / "q.w"
    assert main(["-q", "export", str(f), "--tolerance", "1e9", "--out", str(out)]) == 0
    _, route = export_mission(mission_dict, "qgc-wpl", tolerance=1e9)
    assert route.feasible


def test_cli_export_formats_and_options(mission_dict, tmp_path, capsys):
    f = tmp_path / "mission.json"
    f.write_text(json.dumps(mission_dict))
    assert main(["export", str(f)]) == 0
    assert (tmp_path / "mission.waypoints").read_text().startswith("QGC WPL 110")
    assert main(["export", str(f), "--format", "plan", "--out", str(tmp_path / "x.plan"),
                 "--end", "land", "--loiter", "10", "--accept-radius", "3"]) == 0
    plan = json.loads((tmp_path / "x.plan").read_text())
    cmds = [it["command"] for it in plan["mission"]["items"]]
    assert cmds[-1] == MAV_CMD_NAV_LAND and cmds.count(MAV_CMD_NAV_LOITER_TIME) == 5
    assert {it["params"][1] for it in plan["mission"]["items"] if it["command"] == 16} == {3.0}
    capsys.readouterr()
    assert main(["export", str(f), "--loiter", "-1"]) == 2
    assert "loiter" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "nope.json")]) == 2


def test_write_atomic_unique_temp_and_old_file_kept_on_failure(tmp_path):
    p = tmp_path / "a.plan"
    write_atomic(p, "one")
    with pytest.raises(TypeError):
        write_atomic(p, 123)  # the write fails half-way: the old file stays, no temp left
    assert p.read_text() == "one" and os.listdir(tmp_path) == ["a.plan"]


# --------------------------------------------------------------------------------------------
# per-UAV exports


def test_all_uavs_files_delays_and_manifest(mission_dict, tmp_path, capsys):
    d = _copy(mission_dict)
    d["schema"] = 2
    d["dispatch"] = dispatch_from_legs(d)
    files, routes = export_fleet(d, "plan", ExportOptions(loiter=20))
    assert all(r.feasible for r in routes), [v for r in routes for v in r.violations()]
    assert list(files)[0] == "locator.plan" and list(files)[-1] == "fleet.json"
    for e in d["dispatch"]:
        r = next(r for r in routes if r.info.get("uav") == e["uav"])
        cmds = [it.command for it in r.items]
        if e["depart"] > 0:
            assert cmds[0] == MAV_CMD_NAV_DELAY and r.items[0].params[0] == e["depart"]
            cmds = cmds[1:]
        assert cmds[0] == MAV_CMD_NAV_TAKEOFF and cmds[-1] == MAV_CMD_NAV_RETURN_TO_LAUNCH
        # the planned 10 m/s (chord over planned time, a little under on curved stretches)
        sp = [it.params[1] for it in r.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
        assert sp and all(9.0 <= v <= 10.0 + 1e-9 for v in sp), sp
        st_item = next(it for it in r.items if it.tag == e["fire"])
        assert st_item.command == MAV_CMD_NAV_LOITER_TIME
        np.testing.assert_allclose(st_item.local, e["station"], atol=1e-9)
        assert r.items[0 if e["depart"] == 0 else 1].local[:2] == pytest.approx(e["base"][:2])
    f = tmp_path / "m.json"
    f.write_text(json.dumps(d))
    out = tmp_path / "fleet"
    assert main(["-q", "export", str(f), "--all-uavs", str(out), "--format", "qgc-wpl"]) == 0
    names = sorted(os.listdir(out))
    # each route file has its .params (battery failsafe, fence) beside it
    assert names == sorted(["fleet.json", "locator.waypoints", "locator.params"]
                           + [f"uav{e['uav']:02d}{x}" for e in d["dispatch"]
                              for x in (".waypoints", ".params")])
    man = json.loads((out / "fleet.json").read_text())
    assert man["fileType"] == "fireswarm-fleet" and len(man["routes"]) == 1 + len(d["dispatch"])
    for r in man["routes"][1:]:
        e = next(x for x in d["dispatch"] if x["uav"] == r["uav"])
        assert r["depart"] == e["depart"] and r["fire"] == e["fire"] and r["clear"]
        assert (out / r["file"]).read_text().startswith("QGC WPL 110")
    # a mission without dispatch: one line, exit 2
    capsys.readouterr()
    f.write_text(json.dumps(mission_dict))
    assert main(["export", str(f), "--all-uavs", str(tmp_path / "x")]) == 2
    assert "dispatch" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_all_uavs_unsafe_member_writes_nothing(mission_dict, tmp_path):
    d = _copy(mission_dict)
    d["dispatch"] = dispatch_from_legs(d)
    pos = np.asarray(d["dispatch"][1]["trajectory"]["position"])
    pos[1:-1, 2] = 0.0
    d["dispatch"][1]["trajectory"]["position"] = pos.tolist()
    f = tmp_path / "m.json"
    f.write_text(json.dumps(d))
    assert main(["-q", "export", str(f), "--all-uavs", str(tmp_path / "fleet")]) == 3
    assert not (tmp_path / "fleet").exists()
    assert math.isfinite(pos.sum())


def test_fixed_wing_plan_type_radius_and_airspeed(mission_dict):
    d = _copy(mission_dict)
    d["scenario"]["vehicle"] = {"kind": "fixed_wing", "min_speed": 12.0, "cruise_speed": 16.0,
                                "max_speed": 22.0, "min_turn_radius": 25.0}
    for ld in d["legs"]:
        ld.pop("trajectory", None)
    text, route = export_mission(d, "plan")
    m = json.loads(text)["mission"]
    assert m["vehicleType"] == 1 and m["cruiseSpeed"] == 16.0
    assert route.accept_radius == 25.0  # a fixed wing cannot meet waypoints closer than its turn
    wps = [it for it in route.items if it.command == MAV_CMD_NAV_WAYPOINT]
    assert all(it.params[1] == 25.0 for it in wps)
    assert route.items[0].command == MAV_CMD_NAV_TAKEOFF and route.items[0].params[0] == 15.0
    sp = [it for it in route.items if it.command == MAV_CMD_DO_CHANGE_SPEED]
    assert sp[0].params[:2] == (0.0, 16.0)  # airspeed, cruise


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["yan2024", "random"])
def test_default_flow_mission_then_export_plan_exits_0(scenario, tmp_path, capsys):
    """`fireswarm mission && fireswarm export out/mission.json --format plan` (the README's
    flow, default refinement) exits 0 with a clear route."""
    spec = "yan2024"
    if scenario == "random":
        spec = str(tmp_path / "r.toml")
        (tmp_path / "r.toml").write_text(random_scenario(5, n_hills=(4, 6), n_fires=2).to_toml())
    out = tmp_path / "out"
    rc = main(["-q", "mission", "--scenario", spec, "--out", str(out), "--no-figures"])
    assert rc == 0
    capsys.readouterr()
    rc = main(["export", str(out / "mission.json"), "--format", "plan", "--origin",
               "46.25,7.10,900"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "clear" in captured.out and "NOT CLEAR" not in captured.err
    plan = json.loads((out / "mission.plan").read_text())
    assert plan["mission"]["items"][0]["command"] == MAV_CMD_NAV_TAKEOFF


# --------------------------------------------------------------------------------------------
# issue 20: what a new user trips on


def test_takeoff_goes_to_the_routes_height_and_never_dips_into_the_first_leg():
    """The .plan took off to the clearance (40 m on jacksboro), then flew down to the first
    waypoint at 13-15 m above home, then climbed again. The take-off now goes to the height
    the route needs there, and no waypoint of the first leg is below it before the climb."""
    from swarm.exports.export import MIN_TAKEOFF_M
    from swarm.scenarios.scenario import load_scenario

    sc = load_scenario("jacksboro")  # clearance 40 m, ramped over 160 m from the start
    m = plan_mission(sc, seed=0, refine=None, timing=False).to_dict()
    # its 302 items at the default tolerance, not thinned further to fit the default
    # --max-items (250; docs/exports.md, "Mission size")
    _, route = export_mission(m, "plan", options=ExportOptions(max_items=None))
    assert route.feasible
    nav = [it for it in route.items if it.local is not None]
    top, first = nav[0], nav[1]
    assert top.command == MAV_CMD_NAV_TAKEOFF and top.params[6] >= MIN_TAKEOFF_M
    assert top.params[6] < sc.environment.clearance  # the route's own height there
    assert first.local[2] >= top.local[2] - 1e-9 and first.params[6] >= top.params[6] - 1e-6
    alts = [it.params[6] for it in nav[:6]]
    assert alts == sorted(alts)  # it climbs on into the first leg
    leg0 = route.legs[0]
    assert len(leg0.speeds) == len(leg0.waypoints) - 2  # one per segment after the climb


def test_a_clear_routes_reserve_is_never_negative():
    """uav16 printed "clear, -0.274 m above the margin" and "keeps the clearance margin but
    only -0.274 m of the tracking margin": the reserve was measured at points 3-D far from
    an endpoint but horizontally on its ramp. It is measured where the full margin applies
    (the dense check's own rule), so a clear route keeps it."""
    from trajopt import Heightmap, Workspace
    from trajopt.feasibility.environment import Environment

    x, y = np.linspace(0, 20, 41), np.linspace(0, 10, 21)
    env = Environment(Heightmap(x, y, 2.1 * np.meshgrid(x, y)[0]),
                      Workspace((0, 0, 0), (20, 10, 80)), 0.5, 2.0)
    s, e = np.array([1.0, 5, 60]), np.array([10.0, 5, 21])  # e on a steep slope
    # the last point before e: 1 unit from it horizontally (on the ramp), 2.06 in 3-D
    rep, _ = check_polyline(env, np.vstack([s, [8, 5, 50], [9, 5, 19.2], e]), s, e)
    assert rep.feasible and rep.min_clearance >= env.clearance


def test_the_route_line_says_what_the_reserve_is(mission_dict, tmp_path, capsys):
    f = tmp_path / "m.json"
    f.write_text(json.dumps(mission_dict))
    assert main(["export", str(f)]) == 0
    out, err = capsys.readouterr()
    line = next(x for x in out.splitlines() if x.startswith("locator:"))
    reserve = float(line.split("clear, ")[1].split(" m above the clearance margin")[0])
    assert reserve >= 0
    for w in err.splitlines():
        assert "only -" not in w


def test_the_dead_fleet_and_export_code_is_gone():
    """Issue 21, defect 9 (the dispatch/deconflict/export part): ``Route.nav_points``,
    ``deconflict.with_override``, ``_vel``/``_acc`` and the SCP's ``ScpResult`` were read by
    nothing but their own tests."""
    import swarm.fleet.deconflict as deconflict
    from swarm.exports.export import Route

    assert not hasattr(Route, "nav_points")
    for name in ("with_override", "_vel", "_acc", "ScpResult"):
        assert not hasattr(deconflict, name), name
