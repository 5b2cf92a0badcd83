"""swarm.export: thinning, QGC WPL / .plan / GeoJSON / CSV read back by real parsers."""

import csv
import io
import json

import numpy as np
import pymap3d
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.cli import main
from swarm.export import (
    MAV_CMD_NAV_WAYPOINT,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    ExportError,
    export_mission,
    rdp,
)
from swarm.mission import plan_mission

ORIGIN = (46.55, 7.98, 1500.0)


@pytest.fixture(scope="module")
def mission_dict(paper):
    d = plan_mission(paper, seed=0, preset="constriction").to_dict()
    d["scenario"]["geo"] = {"origin": list(ORIGIN)}
    return d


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


def test_qgc_wpl_parses_in_pymavlink_with_expected_count_and_coordinates(mission_dict, tmp_path):
    from pymavlink import mavwp

    text, route = export_mission(mission_dict, "qgc-wpl")
    assert route.feasible
    f = tmp_path / "m.waypoints"
    f.write_text(text)
    lines = text.splitlines()
    assert lines[0] == "QGC WPL 110" and all(line.count("\t") == 11 for line in lines[1:])
    loader = mavwp.MAVWPLoader()
    n = loader.load(str(f))
    pts, tags = route.waypoints()
    assert n == loader.count() == len(pts) + 1  # home on line 0
    assert 5 <= len(pts) <= 200  # tens of waypoints, not thousands
    home = loader.wp(0)
    assert home.frame == 0 and (home.x, home.y) == pytest.approx(ORIGIN[:2], abs=1e-8)
    for k in range(1, n):
        w = loader.wp(k)
        assert w.command == MAV_CMD_NAV_WAYPOINT and w.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT
        e, nn, _ = _enu(w.x, w.y, ORIGIN[2] + w.z)  # relative altitude above home (z = 0)
        np.testing.assert_allclose([e, nn, w.z], pts[k - 1], atol=2e-3)
    # every leg ends on its fire
    ends = [i for i, t in enumerate(tags) if t]
    assert [tags[i] for i in ends] == ["F1", "F2", "F3", "F4", "F5"]
    np.testing.assert_allclose(pts[ends[-1]], [74, 73, 44], atol=1e-6)


def test_thinned_route_is_checked_clear(mission_dict, paper):
    from swarm.export import _densify
    from trajopt import check_samples
    from trajopt.constraints import CHECK_SPACING

    _, route = export_mission(mission_dict, "csv")
    for leg in route.legs:
        assert leg.report.feasible and leg.tolerance <= 0.25
        rep = check_samples(paper.environment, _densify(leg.waypoints, CHECK_SPACING / 2))
        assert rep.feasible


def test_plan_json_structure(mission_dict):
    text, route = export_mission(mission_dict, "plan")
    plan = json.loads(text)
    assert plan["fileType"] == "Plan" and plan["version"] == 1
    m = plan["mission"]
    assert m["plannedHomePosition"][:2] == pytest.approx(ORIGIN[:2])
    pts, _ = route.waypoints()
    assert len(m["items"]) == len(pts)
    for i, (it, p) in enumerate(zip(m["items"], pts), start=1):
        assert it["type"] == "SimpleItem" and it["command"] == 16 and it["doJumpId"] == i
        assert it["frame"] == 3 and len(it["params"]) == 7
        lat, lon, alt = it["params"][4:]
        np.testing.assert_allclose(_enu(lat, lon, ORIGIN[2] + alt), p, atol=2e-3)


def test_geojson_linestrings_lon_lat_alt(mission_dict):
    text, route = export_mission(mission_dict, "geojson")
    g = json.loads(text)
    assert g["type"] == "FeatureCollection"
    lines = [f for f in g["features"] if f["geometry"]["type"] == "LineString"]
    points = [f for f in g["features"] if f["geometry"]["type"] == "Point"]
    assert len(lines) == 5 and len(points) == 5
    for f, leg in zip(lines, route.legs):
        c = np.asarray(f["geometry"]["coordinates"])
        assert c.shape == (len(leg.waypoints), 3)
        assert "sea level" in f["properties"]["altitude_datum"]
        lon, lat, alt = c[-1]
        np.testing.assert_allclose(_enu(lat, lon, alt), leg.waypoints[-1], atol=2e-3)
        assert -180 <= lon <= 180 and -90 <= lat <= 90


def test_csv_samples(mission_dict):
    text, route = export_mission(mission_dict, "csv")
    rows = list(csv.DictReader(io.StringIO(text)))
    assert len(rows) == sum(len(s) for s in route.dense) >= 5000
    r = rows[-1]
    assert r["target"] == "F5" and float(r["x"]) == pytest.approx(74, abs=1e-5)


def test_missing_origin_and_bad_format(mission_dict):
    d = json.loads(json.dumps(mission_dict))
    del d["scenario"]["geo"]
    with pytest.raises(ExportError, match="no \\[geo\\] origin"):
        export_mission(d, "qgc-wpl")
    text, _ = export_mission(d, "qgc-wpl", origin=ORIGIN)
    assert text.startswith("QGC WPL 110")
    with pytest.raises(ExportError, match="format"):
        export_mission(mission_dict, "kml")


def test_cli_export(mission_dict, tmp_path, capsys):
    f = tmp_path / "mission.json"
    f.write_text(json.dumps(mission_dict))
    assert main(["export", str(f)]) == 0
    assert (tmp_path / "mission.waypoints").read_text().startswith("QGC WPL 110")
    assert main(["export", str(f), "--format", "plan", "--out", str(tmp_path / "x.plan")]) == 0
    assert json.loads((tmp_path / "x.plan").read_text())["fileType"] == "Plan"
    capsys.readouterr()
    assert main(["export", str(f), "--origin", "1,2"]) == 2
    assert "--origin" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["export", str(bad)]) == 2
