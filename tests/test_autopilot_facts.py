"""The autopilot facts docs/vehicle-energy-wind.md relies on, checked against the real
libraries: MAVSDK's QGroundControl importer reads a ``.plan``'s ``geoFence`` and
``rallyPoints`` into fence and rally items (and a MAVSDK autopilot receives them over MAVLink),
pymavlink's numbers for the frames and commands, and a QGroundControl ``.params`` file whose
battery-failsafe values MAVSDK sets on a MAVSDK parameter server.

Both MAVSDK ends run in-process on the loopback interface, as in tests/test_export_mavsdk.py.
"""

import json
import threading
import time

import pytest

mavsdk = pytest.importorskip("mavsdk")
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink  # noqa: E402
from test_export_mavsdk import mavsdk_link as _link  # noqa: E402

# a fence polygon, an exclusion zone, a circle and two rally points near Jacksboro, TN
FENCE = [[36.30123456, -84.20234567], [36.30123456, -84.15876543], [36.34567891, -84.15876543],
         [36.34567891, -84.20234567]]
HOLE = [[36.3200001, -84.1800001], [36.3200001, -84.1700009], [36.3299999, -84.1700009]]
CIRCLE = {"center": [36.31234567, -84.19876543], "radius": 150.5}
RALLY = [[36.30555555, -84.19111111, 40.0], [36.34111111, -84.16222222, 55.5]]


def _plan(geofence=True, rally=True):
    plan = {
        "fileType": "Plan", "groundStation": "QGroundControl", "version": 1,
        "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 10,
                    "hoverSpeed": 5, "globalPlanAltitudeMode": 1,
                    "plannedHomePosition": [36.30555555, -84.19111111, 320.0],
                    "items": [{"type": "SimpleItem", "command": 22, "frame": 3,
                               "autoContinue": True, "doJumpId": 1,
                               "params": [0, 0, 0, 0, 36.30555555, -84.19111111, 30.0]}]},
    }
    if geofence:
        plan["geoFence"] = {"version": 2, "circles": [
            {"version": 1, "inclusion": False, "circle": CIRCLE}], "polygons": [
            {"version": 1, "inclusion": True, "polygon": FENCE},
            {"version": 1, "inclusion": False, "polygon": HOLE}]}
    if rally:
        plan["rallyPoints"] = {"version": 2, "points": RALLY}
    return json.dumps(plan)


def _deg(i):
    return i * 1e-7


def test_mavsdk_imports_geofence_and_rally_points_and_uploads_them():
    """``import_qgroundcontrol_mission_from_string`` returns ``geofence_items``: one
    MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001) / _EXCLUSION (5002) item per vertex,
    frame MAV_FRAME_GLOBAL, param1 = vertex count, then one MAV_CMD_NAV_FENCE_CIRCLE_*
    (5003/5004) per circle, param1 = radius; and ``rally_items``: MAV_CMD_NAV_RALLY_POINT
    (5100) in MAV_FRAME_GLOBAL_RELATIVE_ALT with the point's altitude. Coordinates are int32
    degrees * 1e7 (to 1e-7 deg). ``upload_geofence`` / ``upload_rally_points`` send them as
    MAVLink's fence and rally mission types, which a MissionRawServer receives in full."""
    with _link() as (system, server_component):
        server = MissionRawServer(server_component)
        got, done = [], threading.Event()

        def on_upload(result, plan, _ud):
            got.append((int(result), list(plan.mission_items)))
            if len(got) == 2:
                done.set()

        server.subscribe_incoming_mission(on_upload)
        client = MissionRaw(system)
        data = client.import_qgroundcontrol_mission_from_string(_plan())
        assert len(data.mission_items) == 1
        fence, rally = data.geofence_items, data.rally_items
        assert len(fence) == len(FENCE) + len(HOLE) + 1 and len(rally) == len(RALLY)
        poly = [(5001, p, len(FENCE)) for p in FENCE] + [(5002, p, len(HOLE)) for p in HOLE]
        for it, (cmd, (lat, lon), n) in zip(fence, poly):
            assert (it.command, it.frame, it.mission_type) == (cmd, 0, 1)
            assert it.param1 == n and it.z == 0.0
            assert abs(_deg(it.x) - lat) <= 0.5e-7 + 1e-12 and abs(_deg(it.y) - lon) <= 0.5e-7
        circ = fence[-1]
        assert (circ.command, circ.frame, circ.mission_type) == (5004, 0, 1)
        assert circ.param1 == pytest.approx(CIRCLE["radius"])
        assert abs(_deg(circ.x) - CIRCLE["center"][0]) <= 0.5e-7
        assert abs(_deg(circ.y) - CIRCLE["center"][1]) <= 0.5e-7
        for it, (lat, lon, alt) in zip(rally, RALLY):
            assert (it.command, it.frame, it.mission_type) == (5100, 3, 2)
            assert abs(_deg(it.x) - lat) <= 0.5e-7 and abs(_deg(it.y) - lon) <= 0.5e-7
            assert it.z == pytest.approx(alt)
        for attempt in range(20):
            try:
                client.upload_geofence(fence)
                break
            except MissionRawError as e:  # the autopilot's capabilities may not be in yet
                if "INT_MESSAGES_NOT_SUPPORTED" not in str(e) or attempt == 19:
                    raise
                time.sleep(0.25)
        client.upload_rally_points(rally)
        assert done.wait(20.0), "the autopilot side did not receive fence and rally points"
        (r1, f_in), (r2, r_in) = got
        assert r1 == r2 == 1  # MissionRawServerResult.SUCCESS
        assert [(i.command, i.x, i.y, i.mission_type) for i in f_in] == \
            [(i.command, i.x, i.y, 1) for i in fence]
        assert [(i.command, i.x, i.y, i.z, i.mission_type) for i in r_in] == \
            [(i.command, i.x, i.y, i.z, 2) for i in rally]


@pytest.mark.parametrize("drop", ["geofence", "rally"])
def test_mavsdk_refuses_a_plan_without_geofence_or_rally_sections(drop):
    """MAVSDK 4's importer needs both sections (each with ``version`` 2), even empty:
    without one the whole plan fails with FAILED_TO_PARSE_QGC_PLAN."""
    with _link() as (system, _):
        client = MissionRaw(system)
        with pytest.raises(MissionRawError, match="FAILED_TO_PARSE_QGC_PLAN"):
            client.import_qgroundcontrol_mission_from_string(
                _plan(geofence=drop != "geofence", rally=drop != "rally"))
        bad = json.loads(_plan())
        bad["geoFence"]["version"] = 1
        with pytest.raises(MissionRawError, match="FAILED_TO_PARSE_QGC_PLAN"):
            client.import_qgroundcontrol_mission_from_string(json.dumps(bad))


def test_pymavlink_numbers_of_the_frames_and_commands():
    """The numbers the exports write (docs/vehicle-energy-wind.md)."""
    m = mavlink
    assert (m.MAV_FRAME_GLOBAL, m.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            m.MAV_FRAME_GLOBAL_TERRAIN_ALT) == (0, 3, 10)
    assert (m.MAV_FRAME_GLOBAL_INT, m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT) == (5, 6, 11)
    assert "AGL" in m.enums["MAV_FRAME"][10].description
    assert (m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
            m.MAV_CMD_NAV_RALLY_POINT) == (5001, 5003, 5100)
    assert (m.MAV_MISSION_TYPE_MISSION, m.MAV_MISSION_TYPE_FENCE,
            m.MAV_MISSION_TYPE_RALLY) == (0, 1, 2)
    assert (m.MAV_PARAM_TYPE_INT32, m.MAV_PARAM_TYPE_REAL32) == (6, 9)


#: PX4's battery failsafe for a mission that must land with ``battery_reserve`` = 0.2 of
#: the usable energy: warn at the reserve, return at 0.10, land at 0.05 (docs).
PX4_FAILSAFE = [("BAT_LOW_THR", 0.20, 9), ("BAT_CRIT_THR", 0.10, 9),
                ("BAT_EMERGEN_THR", 0.05, 9), ("COM_LOW_BAT_ACT", 3, 6)]


def _params_file(rows, sysid=1, compid=1):
    """A QGroundControl parameter file: '#' comment lines, then one tab-separated row
    ``vehicle-id component-id name value type`` per parameter (type: MAV_PARAM_TYPE)."""
    head = ["# Onboard parameters for Vehicle 1", "#", "# Stack: PX4 Pro", "#",
            "# Vehicle-Id Component-Id Name Value Type"]
    body = [f"{sysid}\t{compid}\t{n}\t{v:.18g}\t{t}" for n, v, t in rows]
    return "\n".join(head + body) + "\n"


def _read_params_file(text):
    out = []
    for line in text.splitlines():
        if not line.strip() or line.startswith("#"):
            continue
        sysid, compid, name, value, ptype = line.split("\t")
        ptype = int(ptype)
        out.append((int(sysid), int(compid), name,
                    float(value) if ptype in (9, 10) else int(value), ptype))
    return out


def test_qgc_params_file_sets_the_battery_failsafe_through_mavsdk():
    """Write the .params rows, read them back, and set each on a MAVSDK parameter server
    (the autopilot side) with MAVSDK's Param plugin: the vehicle then holds the values."""
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.param_server import ParamServer

    text = _params_file(PX4_FAILSAFE)
    rows = _read_params_file(text)
    assert [(r[2], r[3], r[4]) for r in rows] == PX4_FAILSAFE
    with _link() as (system, server_component):
        server = ParamServer(server_component)
        # the firmware's defaults (PX4: 0.15, 0.07, 0.05, action 0 = warning only)
        server.provide_param_float("BAT_LOW_THR", 0.15)
        server.provide_param_float("BAT_CRIT_THR", 0.07)
        server.provide_param_float("BAT_EMERGEN_THR", 0.05)
        server.provide_param_int("COM_LOW_BAT_ACT", 0)
        param = Param(system)
        for _, _, name, value, ptype in rows:
            for attempt in range(20):
                try:
                    if ptype == 9:
                        param.set_param_float(name, value)
                    else:
                        param.set_param_int(name, value)
                    break
                except Exception:
                    if attempt == 19:
                        raise
                    time.sleep(0.25)
        for _, _, name, value, ptype in rows:
            held = (server.retrieve_param_float(name) if ptype == 9
                    else server.retrieve_param_int(name))
            assert held == pytest.approx(value, abs=1e-7), name
