"""`fireswarm export --all-uavs` of a `fireswarm monitor` mission (docs/exports.md, "A
monitored horizon"): every UAV's route over the whole horizon (its dispatch, then its flight
of every cycle, holding on station until the next), split by cycle to fit `--max-items`,
or the flights of one cycle (`--cycle K`). Read back by MAVSDK's own importer over a
MAVLink upload and by pymavlink, and the routes re-checked against the DEM file's posts with
rasterio (tests/dem_readings.py)."""

import json

import dem_readings
import pyproj
import pytest
from monitor_mission import write_monitored
from test_export_mavsdk import assert_received_matches_plan, upload_plan

from swarm.cli import main
from swarm.exports.export import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_DELAY,
    MAV_CMD_NAV_LOITER_TIME,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    ExportOptions,
    cycle_parts,
    export_fleet,
)
from swarm.strategy.missionfile import MissionFormatError, mission_from_dict


@pytest.fixture(scope="module")
def monitored(tmp_path_factory):
    return write_monitored(tmp_path_factory.mktemp("monitor"))


def _latlon(m, p):
    """Local metres -> (lat, lon) through the DEM's own frame by pyproj."""
    tr = pyproj.Transformer.from_crs(m["geo"]["crs"], "EPSG:4326", always_xy=True)
    lon, lat = tr.transform(p[0], p[1])
    return lat, lon


def _flights(m, uav):
    return [(k, f) for k, c in enumerate(m["cycles"]) for f in c["flights"] if f["uav"] == uav]


def _within(seq, part):
    """``part`` is a contiguous run of ``seq``."""
    return any(seq[i:i + len(part)] == part for i in range(len(seq)))


def _listed(man):
    names = {"fleet.json"}
    for r in man["routes"]:
        names |= {r["file"], *r.get("parts", []), *([r["params"]] if "params" in r else [])}
    return names


@pytest.mark.slow
def test_whole_horizon_flies_every_cycle_flight_clear_of_the_dem_posts(monitored, tmp_path):
    src, tif = monitored
    m = json.loads(src.read_text())
    out = tmp_path / "fleet"
    assert main(["-q", "export", str(src), "--format", "plan", "--all-uavs", str(out)]) == 0
    man = json.loads((out / "fleet.json").read_text())
    assert _listed(man) == {p.name for p in out.iterdir()}  # fleet.json lists every file
    c = m["scenario"]["planner"]["clearance"]
    ends = [_latlon(m, p) for p in [m["legs"][0]["from"]] + [leg["to"] for leg in m["legs"]]
            + [d["base"] for d in m["dispatch"]]]
    flown = 0
    for r in man["routes"]:
        assert r["clear"] and "parts" not in r  # the default 250 items hold the horizon
        plan = out / r["file"]
        worst = dem_readings.clearance_minima(plan, tif, ends, 4.0 * c)
        assert worst["max4"] >= c - 0.5, (r["name"], worst)
        text = plan.read_text()
        _, received = upload_plan(text)
        assert_received_matches_plan(text, received)
        uav = "locator" if r["name"] == "locator" else f"uav{r['uav']}"
        fl = _flights(m, uav)
        assert r.get("cycles", []) == sorted({k for k, _ in fl})
        items = json.loads(text)["mission"]["items"]
        cmds = [it["command"] for it in items]
        assert cmds[-1] == MAV_CMD_NAV_RETURN_TO_LAUNCH
        pos = [(i, it) for i, it in enumerate(items) if it["command"] in (16, 19)]
        # each cycle flight's station, in order; held there until the next departure
        at = 0
        for j, (_, f) in enumerate(fl):
            lat, lon = _latlon(m, f["to"])
            i = next(i for i, it in pos if i > at and abs(it["params"][4] - lat) < 2e-8
                     and abs(it["params"][5] - lon) < 2e-8)
            if j + 1 < len(fl):
                assert items[i]["command"] == MAV_CMD_NAV_LOITER_TIME
                assert items[i]["params"][0] == pytest.approx(
                    fl[j + 1][1]["depart"] - f["arrive"], abs=0.01)
            at = i
            flown += 1
    assert flown == sum(len(c["flights"]) for c in m["cycles"]) > 0


@pytest.mark.slow
def test_max_items_splits_by_cycle_and_the_parts_chain(monitored):
    src, _ = monitored
    m = json.loads(src.read_text())
    n = 12
    files, routes = export_fleet(m, "plan", ExportOptions(max_items=n), base_dir=src.parent)
    man = json.loads(files["fleet.json"])
    assert _listed(man) == set(files)
    split = 0
    for entry, r in zip(man["routes"], routes):
        names = entry.get("parts", [entry["file"]])
        chain, speed = [], None
        for k, name in enumerate(names):
            items = json.loads(files[name])["mission"]["items"]
            assert len(items) <= n
            if k and items[0]["command"] == MAV_CMD_DO_CHANGE_SPEED and \
                    items[0]["params"] == speed:  # the speed then commanded, repeated
                items = items[1:]
            for it in items:
                if it["command"] == MAV_CMD_DO_CHANGE_SPEED:
                    speed = it["params"]
            chain += [it["command"] for it in items]
        assert chain == [it.command for it in r.items]  # nothing truncated, nothing added
        if len(names) > 1:
            split += 1
            pc = entry["part_cycles"]
            flat = [c for cyc in pc for c in cyc]
            runs = [c for i, c in enumerate(flat) if i == 0 or flat[i - 1] != c]
            assert runs == sorted(set(flat)) == entry.get("cycles", [])  # in order, each
            for a, b in zip(pc[:-1], pc[1:]):  # in one part, or in consecutive ones when it
                # alone is too long
                if a and b and a[-1] == b[0]:
                    assert len(cycle_parts(r, None, a[-1])[0][0]) > n
    assert split >= 3


@pytest.mark.slow
def test_one_cycle_is_flown_from_the_air(monitored, tmp_path):
    """--cycle K: one file per UAV that flies in cycle K, starting with the speed (no
    take-off, no delay; a relief, a spare up from its pad, waits and takes off), ending at
    its station, items as in the whole horizon's route."""
    from pymavlink import mavwp

    src, _ = monitored
    m = json.loads(src.read_text())
    k = 2
    whole = tmp_path / "whole"
    assert main(["-q", "export", str(src), "--format", "plan", "--all-uavs", str(whole)]) == 0
    out = tmp_path / f"cycle{k}"
    assert main(["-q", "export", str(src), "--format", "plan", "--all-uavs", str(out),
                 "--cycle", str(k)]) == 0
    man = json.loads((out / "fleet.json").read_text())
    assert man["cycle"]["index"] == k and _listed(man) == {p.name for p in out.iterdir()}
    uavs = sorted(f["uav"] for f in m["cycles"][k]["flights"])
    assert sorted("locator" if r["name"] == "locator" else f"uav{r['uav']}"
                  for r in man["routes"]) == uavs
    for r in man["routes"]:
        assert r["file"] == f"{r['name']}.cycle{k:02d}.plan" and r["clear"]
        f = next(f for f in m["cycles"][k]["flights"]
                 if f["uav"] == ("locator" if r["name"] == "locator" else f"uav{r['uav']}"))
        assert (r["depart"], r["arrive"]) == (f["depart"], f["arrive"])
        text = (out / r["file"]).read_text()
        _, received = upload_plan(text)
        assert_received_matches_plan(text, received)
        cmds = [x.command for x in received]
        if f.get("kind") == "relief":  # a spare up from its pad: it waits, then takes off
            assert cmds.index(MAV_CMD_NAV_DELAY) < cmds.index(MAV_CMD_NAV_TAKEOFF)
        else:
            assert cmds[0] == MAV_CMD_DO_CHANGE_SPEED
            assert MAV_CMD_NAV_TAKEOFF not in cmds and MAV_CMD_NAV_DELAY not in cmds
        items = json.loads(text)["mission"]["items"]
        last = [it for it in items if it["command"] in (16, 19)][-1]
        lat, lon = _latlon(m, f["to"])
        assert last["params"][4] == pytest.approx(lat, abs=2e-8)
        assert last["params"][5] == pytest.approx(lon, abs=2e-8)
        # the same items as in the route of the whole horizon (checked there, above)
        def plain(xs):
            return [(x["command"], x["frame"], x["params"]) for x in xs]  # no doJumpId

        full = plain(json.loads((whole / f"{r['name']}.plan").read_text())["mission"]["items"])
        items = plain(items)
        assert _within(full, items) or _within(full, items[1:])  # [0]: the speed then set
    wpl = tmp_path / "wpl"
    assert main(["-q", "export", str(src), "--format", "qgc-wpl", "--all-uavs", str(wpl),
                 "--cycle", "1"]) == 0
    for r in json.loads((wpl / "fleet.json").read_text())["routes"]:
        loader = mavwp.MAVWPLoader()
        assert loader.load(str(wpl / r["file"])) == r["items"] + 1  # home on line 0
        assert loader.wp(1).command == MAV_CMD_DO_CHANGE_SPEED


@pytest.mark.parametrize("value, extra, match", [
    ("-1", [], "0 to 2, got -1"), ("3", [], "0 to 2, got 3"),
    ("0", [], "no UAV flies in cycle 0"), ("x", [], "invalid int value: 'x'"),
    ("1", ["--no-all-uavs"], "give --all-uavs"), ("1", ["--no-cycles"], "no replanning cycles"),
])
def test_bad_cycle_exit_2_in_one_line_nothing_written(monitored, tmp_path, capsys, value,
                                                      extra, match):
    src, _ = monitored
    m = json.loads(src.read_text())
    if "--no-cycles" in extra:
        m.pop("cycles")
    mf = src.parent / f"bad-{value}-{len(extra)}.json"
    mf.write_text(json.dumps(m))
    args = ["-q", "export", str(mf), "--format", "plan", "--cycle", value]
    if "--no-all-uavs" not in extra:
        args += ["--all-uavs", str(tmp_path / "fleet")]
    try:
        rc = main(args)
    except SystemExit as e:  # argparse's own one-line usage error
        rc = e.code
    assert rc == 2
    err = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(err) == 1 and "--cycle" in err[0] and match in err[0], err
    assert list(tmp_path.iterdir()) == []


def test_cycle_flights_are_read_and_checked(monitored, capsys, tmp_path):
    """The reader checks a cycle flight's trajectory (from its `from` to its `to`); a file
    whose flights carry none (written before they did) exports no cycle, in one line."""
    src, _ = monitored
    m = json.loads(src.read_text())
    back = mission_from_dict(m)
    f = back.cycles[1]["flights"][0]
    assert f.trajectory is not None and f.depart <= f.arrive
    bad = json.loads(json.dumps(m))
    bad["cycles"][1]["flights"][0]["trajectory"]["position"][0][0] += 50.0
    with pytest.raises(MissionFormatError, match=r"cycles\[1\]\.flights\[0\]\.trajectory\."
                       r"position\[0\]: does not start at from"):
        mission_from_dict(bad)
    old = json.loads(json.dumps(m))
    for c in old["cycles"]:
        for fl in c["flights"]:
            fl.pop("trajectory")
    mission_from_dict(old)  # still a mission: the view draws it without the moves
    mf = src.parent / "old.json"
    mf.write_text(json.dumps(old))
    assert main(["-q", "export", str(mf), "--all-uavs", str(tmp_path / "f")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cycles[1].flights[0].trajectory" in err[0], err
    assert not (tmp_path / "f").exists()
