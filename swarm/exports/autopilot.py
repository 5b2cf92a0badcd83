"""The autopilot's own rules for an exported route (docs/exports.md, "The autopilot's rules"):
the geofence and rally points of a QGroundControl ``.plan``, the altitude frames, and the
battery and fence parameters of a QGroundControl ``.params`` file.

* **Geofence**: one inclusion polygon, the workspace rectangle (the area every point of the
  route is checked to lie in) grown on each side by the vehicle's tracking margin plus the
  acceptance radius, :data:`FENCE_EDGE_VERTICES` vertices per side (more where a straight
  lat/lon edge, as an autopilot tests it, would stray from the local side by more than half
  that growth: :func:`fence_latlon`). The
  ``.plan`` format has no fence altitude: the maximum altitude is a vehicle parameter
  (PX4 ``GF_MAX_VER_DIST``, ArduPilot ``FENCE_ALT_MAX``, both metres above home), written to
  the ``.params`` file: the route's highest point (or the rally altitude, if higher) plus the
  tracking margin, rounded up to the metre.
* **Rally points**: the bases first (the route's home, then every other base of the fleet),
  then one landing point per leg: the flattest ground under the leg (least slope of the
  terrain, by central differences one check feature wide), among the leg's samples farther
  than the clearance ramp from both of its ends (its fire, its start), where the route
  itself descends. An autopilot that diverts (battery, fence) goes to the nearest rally
  point, so one per leg keeps one near the whole route. Their altitude (metres above home)
  is the **safe altitude** of the workspace: its highest ground plus the clearance plus the
  tracking margin, so the straight line to any of them from anywhere inside the fence is
  clear. At most :data:`MAX_RALLY` points (ArduPilot's ``RALLY_TOTAL`` limit on small
  boards is 10).
* **Terrain frame** (MAV_FRAME_GLOBAL_TERRAIN_ALT, ArduPilot only): an item's altitude is
  its height above the DEM's *bilinear reading between the posts* at the item
  (:meth:`trajopt.terrains.posts.PostEnvelope.ground`), the reading ArduPilot's ``AP_Terrain`` makes
  of its own grid (bilinear between the 4 posts around). Between two items ArduPilot holds
  the height above its terrain linearly interpolated between theirs; that terrain-following
  path (:func:`terrain_path`) is what the clearance check is given, and a segment of it that
  is not clear is split at its middle until it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from trajopt.feasibility.route import check_polyline, segment_spacing

if TYPE_CHECKING:  # pragma: no cover
    from ..scenarios.scenario import Scenario
    from .export import Route

Array = NDArray[np.float64]

#: Vertices per side of the fence rectangle.
FENCE_EDGE_VERTICES = 4
#: Most rally points written (ArduPilot's RALLY_TOTAL on boards with little storage).
MAX_RALLY = 10
#: Nominal voltage of one Li-ion/LiPo cell (V), for a pack's mAh from its Wh.
CELL_VOLTS = 3.7
#: QGroundControl parameter file types (MAV_PARAM_TYPE).
INT8, INT32, REAL32 = 2, 6, 9


# --------------------------------------------------------------------------------------------
# terrain frame


def dem_reading(sc: Scenario, xy: Array) -> Array:
    """The DEM's bilinear reading between its posts at local points ``(..., 2+)`` (scenario
    units): what an autopilot's terrain database holds there."""
    posts = sc.terrain.envelope
    if posts is None:
        raise ValueError("terrain frame: the scenario has no DEM")
    xy = np.asarray(xy, float)
    return np.asarray(posts.ground(xy[..., 0], xy[..., 1]), float)


def terrain_path(sc: Scenario, waypoints: Array, spacing: float | None = None) -> Array:
    """The path an autopilot flies through ``waypoints (W, 3)`` given as heights above the
    DEM: along each straight horizontal segment, the DEM reading plus the height above it
    interpolated linearly between the two ends; points every ``spacing`` (default: the
    segment check's)."""
    w = np.asarray(waypoints, float)
    h = segment_spacing(sc.environment) if spacing is None else spacing
    agl = w[:, 2] - dem_reading(sc, w)
    out = [w[:1]]
    for k in range(len(w) - 1):
        a, b = w[k], w[k + 1]
        n = max(1, int(math.ceil(float(np.linalg.norm((b - a)[:2])) / h)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        xy = a[None, :2] + t * (b - a)[None, :2]
        z = dem_reading(sc, xy) + agl[k] + t[:, 0] * (agl[k + 1] - agl[k])
        seg = np.column_stack([xy, z])
        seg[-1] = b  # the item itself: its height above the reading is exact
        out.append(seg)
    return np.vstack(out)


def terrain_follow(sc: Scenario, waypoints: Array, start: Array, end: Array,
                   min_gap: float) -> tuple[Array, NDArray[np.intp], Any]:
    """``waypoints`` of a leg with segments split at their middles until the terrain-following
    path through them keeps the clearance (or a failing segment is shorter than twice
    ``min_gap``, scenario units, horizontally: then the report says where it is not clear).
    Returns the waypoints, the index of the original segment each new one is part of, and
    the check's report on the terrain-following path."""
    env = sc.environment
    w = np.asarray(waypoints, float)
    orig = np.arange(len(w) - 1)
    while True:
        rep, _ = check_polyline(env, terrain_path(sc, w), start, end)
        if rep.feasible:
            return w, orig, rep
        bad = [k for k in range(len(w) - 1)
               if float(np.linalg.norm((w[k + 1] - w[k])[:2])) > 2 * min_gap
               and not check_polyline(env, terrain_path(sc, w[k:k + 2]), start, end)[0].feasible]
        if not bad:
            return w, orig, rep
        rows, src = [w[0]], []
        for k in range(len(w) - 1):
            if k in bad:
                rows.append(0.5 * (w[k] + w[k + 1]))
                src.append(orig[k])
            rows.append(w[k + 1])
            src.append(orig[k])
        w, orig = np.asarray(rows), np.asarray(src, np.intp)


# --------------------------------------------------------------------------------------------
# fence and rally points


def _ground_max(sc: Scenario) -> float:
    """An upper bound of the checked terrain over the workspace (scenario units)."""
    from trajopt.feasibility.route import slope_bound

    env = sc.environment
    lo, hi = np.asarray(env.workspace.lower, float), np.asarray(env.workspace.upper, float)
    g = env.checked_terrain
    if hasattr(g, "box_max"):
        return float(g.box_max(lo[0], lo[1], hi[0], hi[1]))
    n = 201
    xs, ys = np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n)
    X, Y = np.meshgrid(xs, ys)
    top = float(np.max(g.height(X, Y)))
    L = slope_bound(env)  # Gaussian hills: the gradient bound closes the grid's gaps
    if L is not None:
        top += L * 0.5 * math.hypot(xs[1] - xs[0], ys[1] - ys[0])
    return top


def safe_altitude(sc: Scenario, tracking_margin_m: float) -> float:
    """The workspace's highest ground + the clearance + the tracking margin (scenario units,
    the local z): level flight at it is clear anywhere in the workspace."""
    return _ground_max(sc) + sc.environment.clearance + tracking_margin_m / sc.scale


def fence_local(sc: Scenario, grow_m: float, k: int = FENCE_EDGE_VERTICES) -> Array:
    """The fence's vertices ``(4 k, 2)`` in local coordinates, counter-clockwise from the
    south-west corner: the workspace rectangle grown by ``grow_m`` metres, ``k`` per side."""
    env = sc.environment
    b = grow_m / sc.scale
    x0, y0 = env.workspace.lower[0] - b, env.workspace.lower[1] - b
    x1, y1 = env.workspace.upper[0] + b, env.workspace.upper[1] + b
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1], [x0, y0]])
    t = np.linspace(0.0, 1.0, k + 1)[:-1, None]
    return np.vstack([a + t * (c - a) for a, c in zip(corners[:-1], corners[1:])])


def fence_latlon(sc: Scenario, grow_m: float, to_geo: Any) -> Array:
    """The fence polygon ``(n, 2)`` of (lat, lon): :func:`fence_local` through ``to_geo``
    (local (N, 3) -> (lat, lon, alt)), with :data:`FENCE_EDGE_VERTICES` per side, doubled
    (up to 64) while a straight lat/lon edge strays from the local side it stands for by
    more than half of ``grow_m`` at its middle (strong meridian convergence, near a pole)."""
    k = FENCE_EDGE_VERTICES
    while True:
        v = fence_local(sc, grow_m, k)
        mid = 0.5 * (v + np.roll(v, -1, axis=0))
        g = to_geo(np.column_stack([np.vstack([v, mid]), np.zeros(2 * len(v))]))
        gv, gm = g[:len(v), :2], g[len(v):, :2]
        lon = _unwrap(gv[:, 1], gv[0, 1])
        chord = 0.5 * (np.column_stack([gv[:, 0], lon])
                       + np.roll(np.column_stack([gv[:, 0], lon]), -1, axis=0))
        dlon = (_unwrap(gm[:, 1], gv[0, 1]) - chord[:, 1]) * np.cos(np.radians(chord[:, 0]))
        stray = 111_320.0 * np.hypot(gm[:, 0] - chord[:, 0], dlon)
        if float(np.max(stray)) <= 0.5 * grow_m or k >= 64:
            return gv
        k *= 2


def _unwrap(lon: Array, ref: float) -> Array:
    """Longitudes within 180 degrees of ``ref`` (a polygon across the antimeridian)."""
    return ref + np.mod(np.asarray(lon, float) - ref + 180.0, 360.0) - 180.0


def _slope(sc: Scenario, xy: Array) -> Array:
    g = sc.environment.checked_terrain
    ground = g.ground
    d = 20.0 * segment_spacing(sc.environment)  # one feature of the terrain
    x, y = xy[:, 0], xy[:, 1]
    gx = (ground(x + d, y) - ground(x - d, y)) / (2 * d)
    gy = (ground(x, y + d) - ground(x, y - d)) / (2 * d)
    return np.hypot(gx, gy)


def landing_points(sc: Scenario, legs: Sequence[Any]) -> list[tuple[str, Array]]:
    """One landing point per leg (module text), ``(leg name, local point on the ground)``:
    the flattest ground under the leg's samples farther than the clearance ramp from both
    its ends and one feature inside the workspace (legs with none are passed over)."""
    env = sc.environment
    lo, hi = np.asarray(env.workspace.lower, float), np.asarray(env.workspace.upper, float)
    d = 20.0 * segment_spacing(env)
    out = []
    for leg in legs:
        p = np.asarray(leg.dense, float)
        far = ((np.linalg.norm(p[:, :2] - leg.start[:2], axis=1) > env.ramp)
               & (np.linalg.norm(p[:, :2] - leg.end[:2], axis=1) > env.ramp)
               & np.all((p[:, :2] >= lo[:2] + d) & (p[:, :2] <= hi[:2] - d), axis=1))
        if not far.any():
            continue
        q = p[far]
        k = int(np.argmin(_slope(sc, q[:, :2])))
        x, y = q[k, :2]
        out.append((leg.name, np.array([x, y, float(env.terrain.height(x, y))])))
    return out


def inside(polygon_latlon: Sequence[Sequence[float]], points_latlon: Array) -> NDArray[np.bool_]:
    """Which ``points (N, 2+)`` of (lat, lon) lie in the polygon, edges straight in lat/lon
    (as PX4's and ArduPilot's fence tests take them)."""
    from shapely import Polygon, covers, points

    v = np.asarray(polygon_latlon, float)
    ref = float(v[0, 1])
    poly = Polygon(np.column_stack([_unwrap(v[:, 1], ref), v[:, 0]]))
    p = np.asarray(points_latlon, float)
    return np.asarray(covers(poly, points(_unwrap(p[:, 1], ref), p[:, 0])), bool)


# --------------------------------------------------------------------------------------------
# the .params file


def failsafe_params(route: Route) -> list[tuple[str, float, int]]:
    """The battery failsafe and fence parameters of ``route`` for its firmware: ``(name,
    value, MAV_PARAM_TYPE)`` rows (docs/exports.md, "Battery failsafe and fence parameters").
    Empty for ``generic``."""
    veh, opts = route.vehicle, route.options
    r = float(veh.battery_reserve)
    alt = float(route.fence_alt_m)
    if opts.firmware == "px4":
        return [("BAT_LOW_THR", round(r, 4), REAL32),
                ("BAT_CRIT_THR", round(r / 2, 4), REAL32),
                ("BAT_EMERGEN_THR", round(min(0.05, r / 4), 4), REAL32),
                ("COM_LOW_BAT_ACT", 3, INT32),
                ("GF_ACTION", 3, INT32),
                ("GF_MAX_VER_DIST", alt, REAL32)]
    if opts.firmware == "ardupilot":
        mah = veh.battery_wh * veh.battery_usable / opts.battery_volts * 1000.0
        plane = veh.kind == "fixed_wing"
        return [("BATT_CAPACITY", int(round(mah)), INT32),
                ("BATT_LOW_MAH", round(r * mah, 1), REAL32),
                ("BATT_CRT_MAH", round(r / 2 * mah, 1), REAL32),
                ("BATT_FS_LOW_ACT", 1 if plane else 2, INT8),  # RTL
                ("BATT_FS_CRT_ACT", 2 if plane else 1, INT8),  # Land
                ("FENCE_ENABLE", 1, INT8),
                ("FENCE_TYPE", 5, INT8),  # bit 0 max altitude + bit 2 polygon
                ("FENCE_ACTION", 1, INT8),  # RTL (Copter: RTL or Land; Plane: RTL)
                ("FENCE_ALT_MAX", max(alt, 10.0), REAL32)]
    return []


def params_text(route: Route, sysid: int = 1, compid: int = 1) -> str:
    """A QGroundControl parameter file (its "Save to file" format): ``#`` comment lines, then
    one tab-separated ``vehicle-id component-id name value type`` row per parameter."""
    stack = {"px4": "PX4 Pro", "ardupilot": "ArduPilot"}.get(route.options.firmware, "")
    head = [f"# Onboard parameters for Vehicle {sysid} (fireswarm route {route.name})", "#",
            f"# Stack: {stack}", "#", "# Vehicle-Id Component-Id Name Value Type"]
    body = []
    for name, value, ptype in failsafe_params(route):
        v = repr(float(value)) if ptype == REAL32 else str(int(value))
        body.append(f"{sysid}\t{compid}\t{name}\t{v}\t{ptype}")
    return "\n".join(head + body) + "\n"
