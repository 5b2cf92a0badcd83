"""Real-client test of the exported ``.plan``: MAVSDK imports it with its own QGroundControl
parser and uploads it over MAVLink (UDP on the loopback interface) to a MAVSDK
``MissionRawServer`` acting as the autopilot; the vehicle side must receive every item, in
order, with the commands, frames, parameters and coordinates of the route.

Both ends are the native MAVSDK library (PyPI ``mavsdk`` >= 4, in-process): a ground-station
instance (``ComponentType.GROUND_STATION``, ``MissionRaw``) and an autopilot instance
(``ComponentType.AUTOPILOT``, ``MissionRawServer`` on its server component), so the upload is
MAVLink's own mission protocol (MISSION_COUNT, MISSION_REQUEST_INT, MISSION_ITEM_INT,
MISSION_ACK) between two endpoints on 127.0.0.1.
"""

import contextlib
import json
import math
import socket
import threading
import time

import numpy as np
import pytest

from swarm.exports.export import (
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_NAV_DELAY,
    MAV_CMD_NAV_LAND,
    MAV_CMD_NAV_LOITER_TIME,
    MAV_CMD_NAV_RETURN_TO_LAUNCH,
    MAV_CMD_NAV_TAKEOFF,
    MAV_CMD_NAV_WAYPOINT,
    ExportOptions,
    export_fleet,
    export_mission,
)
from swarm.strategy.mission import plan_mission

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.mission_raw import MissionRaw, MissionRawError  # noqa: E402
from mavsdk.plugins.mission_raw_server import MissionRawServer  # noqa: E402
from test_export import ORIGIN, dispatch_from_legs  # noqa: E402


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def mavsdk_link(timeout: float = 20.0):
    """A MAVSDK ground station and a MAVSDK autopilot joined over UDP on 127.0.0.1, both in
    this process; yields (the ground station's autopilot system, the autopilot's server
    component). The one loopback link of the MAVSDK tests."""
    port = _free_udp_port()
    vehicle = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
    gcs = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert gcs.add_any_connection(f"udpin://127.0.0.1:{port}") == 0
        assert vehicle.add_any_connection(f"udpout://127.0.0.1:{port}") == 0
        server = vehicle.server_component()
        system = gcs.first_autopilot(timeout)
        assert system is not None, "the ground station saw no autopilot on the loopback link"
        yield system, server
    finally:
        gcs.destroy()
        vehicle.destroy()


def upload_plan(plan_text: str, timeout: float = 20.0):
    """Import ``plan_text`` with MAVSDK's QGC parser, upload it from a ground station to a
    MissionRawServer autopilot over UDP loopback; return (imported items, received items)."""
    with mavsdk_link(timeout) as (system, component):
        server = MissionRawServer(component)
        got, done = [], threading.Event()

        def on_mission(result, plan, _ud):
            got.append((result, list(plan.mission_items)))
            done.set()

        server.subscribe_incoming_mission(on_mission)
        client = MissionRaw(system)
        imported = client.import_qgroundcontrol_mission_from_string(plan_text).mission_items
        assert len(imported) > 0
        for attempt in range(20):  # raises MissionRawError unless the vehicle ACKs
            try:
                client.upload_mission(imported)
                break
            except MissionRawError as e:
                # right after discovery the ground station may not yet have the autopilot's
                # AUTOPILOT_VERSION (its MISSION_INT capability): wait for it, then retry
                if "INT_MESSAGES_NOT_SUPPORTED" not in str(e) or attempt == 19:
                    raise
                time.sleep(0.25)
        assert done.wait(timeout), "the autopilot side received no mission"
        result, received = got[-1]
        assert int(result) == 1  # MissionRawServerResult.SUCCESS
        return imported, received


def _close(a, b, tol):
    if a is None or (isinstance(a, float) and math.isnan(a)):
        return b is None or math.isnan(b)
    return abs(a - b) <= tol


def assert_received_matches_plan(plan_text, received):
    """Every item of the .plan file, in order, as the vehicle received it: seq, command,
    frame, params 1-4, latitude / longitude in 1e-7 degrees, altitude in metres."""
    items = json.loads(plan_text)["mission"]["items"]
    assert len(received) == len(items)
    for k, (it, r) in enumerate(zip(items, received)):
        assert r.seq == k and r.mission_type == 0
        assert r.command == it["command"] and r.frame == it["frame"], k
        assert r.autocontinue == 1
        p = it["params"]
        for j, v in enumerate((r.param1, r.param2, r.param3, r.param4)):
            assert _close(p[j], v, 1e-4), (k, j, p[j], v)
        if it["frame"] == 3:
            # int32 degrees * 1e7; a half-way value may round either way (1e-7 deg ~ 1 cm)
            assert abs(r.x - p[4] * 1e7) <= 0.5 + 1e-6 and abs(r.y - p[5] * 1e7) <= 0.5 + 1e-6, k
            assert r.z == pytest.approx(p[6], abs=1e-3)


@pytest.fixture(scope="module")
def refined_mission(paper):
    d = plan_mission(paper, seed=0, refine="nlp").to_dict()
    d["scenario"]["geo"] = {"origin": list(ORIGIN)}
    return d


@pytest.mark.parametrize("end, loiter, firmware", [("rtl", 0.0, "px4"), ("land", 15.0, "px4"),
                                                   ("none", 5.0, "ardupilot")])
def test_plan_uploaded_to_mavsdk_autopilot_item_by_item(refined_mission, end, loiter, firmware):
    opts = ExportOptions(end=end, loiter=loiter, firmware=firmware)
    text, route = export_mission(refined_mission, "plan", options=opts)
    assert route.feasible
    imported, received = upload_plan(text)
    assert [m.command for m in imported] == [m.command for m in received]
    assert_received_matches_plan(text, received)
    cmds = [r.command for r in received]
    # the structure a vehicle needs: take-off first, a speed, the waypoints, the end
    assert cmds[0] == MAV_CMD_NAV_TAKEOFF and cmds[1] == MAV_CMD_DO_CHANGE_SPEED
    fires = [it for it in route.items if it.tag in {"F1", "F2", "F3", "F4", "F5"}]
    assert [it.tag for it in fires] == ["F1", "F2", "F3", "F4", "F5"]
    want = MAV_CMD_NAV_LOITER_TIME if loiter else MAV_CMD_NAV_WAYPOINT
    assert all(it.command == want for it in fires)
    if loiter:
        assert sum(c == MAV_CMD_NAV_LOITER_TIME for c in cmds) == 5
        assert all(r.param1 == pytest.approx(loiter) for r in received
                   if r.command == MAV_CMD_NAV_LOITER_TIME)
    last = {"rtl": MAV_CMD_NAV_RETURN_TO_LAUNCH, "land": MAV_CMD_NAV_LAND,
            "none": want}[end]
    assert cmds[-1] == last
    # coordinates: the received fire items are the fires (local -> WGS84 via pymap3d)
    import pymap3d

    idx = [i for i, it in enumerate(route.items) if it.tag in {"F1", "F5"}]
    for i in idx:
        r = received[i]
        e, n, u = pymap3d.geodetic2enu(r.x * 1e-7, r.y * 1e-7, ORIGIN[2] + r.z, *ORIGIN)
        np.testing.assert_allclose([e, n, u], route.items[i].local, atol=0.02)


def test_every_per_uav_plan_uploads(refined_mission, tmp_path):
    d = dict(refined_mission)
    d["dispatch"] = dispatch_from_legs(d)
    files, routes = export_fleet(d, "plan", ExportOptions(loiter=30.0))
    assert all(r.feasible for r in routes)
    plans = {k: v for k, v in files.items() if k.endswith(".plan")}
    assert len(plans) == len(d["dispatch"]) + 1
    for name, text in plans.items():
        _, received = upload_plan(text)
        assert_received_matches_plan(text, received)
        cmds = [r.command for r in received]
        if name.startswith("uav"):
            uav = int(name[3:5])
            e = next(x for x in d["dispatch"] if x["uav"] == uav)
            if e["depart"] > 0:
                assert cmds[0] == MAV_CMD_NAV_DELAY
                assert received[0].param1 == pytest.approx(e["depart"], abs=0.01)
                cmds = cmds[1:]
        assert cmds[0] == MAV_CMD_NAV_TAKEOFF and cmds[-1] == MAV_CMD_NAV_RETURN_TO_LAUNCH
