"""Missions out to flight software: routes a ground station and an autopilot accept, written
as QGC WPL 110, QGroundControl ``.plan``, GeoJSON or CSV (docs/exports.md).

The mission is read only through :meth:`swarm.strategy.missionfile.MissionResult.from_dict` (the
versioned ``mission.json`` schema, every field validated) and the one flown-path rule,
:meth:`swarm.planning.legs.Leg.flown_path`: the refined path when it is clear, else the PSO path,
where *clear* is judged again here against the scenario's terrain, never read from the file.

**The route.** Each leg's flown samples are thinned with repair
(:func:`trajopt.feasibility.route.thin_with_repair`: Ramer-Douglas-Peucker within ``tolerance``,
waypoints closer than the acceptance radius merged, then every straight segment that cuts the
clearance margin split at the sample nearest its worst violation until all are clear; a segment that
is clear but gives away more than half of the reserve the planned path had above the margin, up
to the vehicle's tracking margin, is split too). Every straight
segment the vehicle is told to fly (take-off climb, waypoints, the return) is then verified by
the segment check at a spacing that follows the terrain
(:func:`trajopt.feasibility.route.check_polyline`). The items, in order:

1. ``MAV_CMD_NAV_DELAY`` (member UAVs of ``--all-uavs`` only): wait on the ground until the
   UAV's departure time, counted from the moment all missions are started together;
2. ``MAV_CMD_NAV_TAKEOFF`` straight up from home to the height the route needs there, the
   first waypoint's (at least :data:`MIN_TAKEOFF_M`), never sinking into the first leg after
   it (the climbed-out first segment is above the planned one, so never lower);
3. ``MAV_CMD_DO_CHANGE_SPEED`` to the first segment's planned speed, and again wherever the
   planned speed changes materially (by more than :data:`SPEED_STEP` and 0.5 m/s). Planned
   speeds come from the leg's timed ``trajectory`` when it follows the flown path (chord length
   over time between the waypoints), else the vehicle's ``cruise_speed``;
4. ``MAV_CMD_NAV_WAYPOINT`` per waypoint, with the acceptance radius in param 2, and at each
   fire ``MAV_CMD_NAV_LOITER_TIME`` instead when ``loiter`` > 0 s;
5. the end: ``rtl`` climbs over the last fire to the *return altitude* (the highest ground on
   the straight line home + clearance + the vehicle's tracking margin), then
   ``MAV_CMD_NAV_RETURN_TO_LAUNCH`` (ArduPilot and PX4 both return at no less than their
   current altitude); ``land`` is ``MAV_CMD_NAV_LAND`` at the last fire; ``none`` stops.

Geodetic coordinates: local x east, y north, z up (scenario units) times ``scale`` (metres
per unit), through the scenario's :class:`trajopt.terrains.geo.LocalFrame` (pyproj, exact): a DEM's
own azimuthal-equidistant frame, else the east-north-up frame of the origin (``--origin``, the
scenario's ``[geo] origin``, or ``mission.json``'s ``geo.origin``; the origin's altitude is
metres above mean sea level). Waypoint altitudes are in the frame of ``alt_frame``
(:data:`ALT_FRAMES`): ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (metres above home, the default),
``MAV_FRAME_GLOBAL`` (AMSL) or ``MAV_FRAME_GLOBAL_TERRAIN_ALT`` (above the DEM, ArduPilot
only; the terrain-following path between items is what is checked:
:mod:`swarm.exports.autopilot`); a WPL file's line 0 and a ``.plan``'s ``plannedHomePosition`` are
AMSL. The ``.plan`` carries the geofence and rally points of :mod:`swarm.exports.autopilot`; a route
with more than ``max_items`` items is thinned at a larger tolerance (repair keeps it clear)
until it fits, or refused (a fleet's route is split into parts that chain).

A route that is not clear is never written unless asked (``force=True``, ``--force``); the
command then says on stderr which leg, where (x, y, z and lat/lon) and by how much.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt import FeasibilityReport
from trajopt.base.errors import InputError
from trajopt.feasibility.route import check_polyline, rdp, segment_spacing, thin_with_repair
from trajopt.motion.vehicle import Vehicle, VehicleError

from ..scenarios.scenario import Scenario, ScenarioError, check_geo_origin
from . import autopilot

__all__ = [
    "ALT_FRAMES",
    "END_ACTIONS",
    "MAX_ITEMS",
    "MAV_FRAME_GLOBAL_TERRAIN_ALT",
    "split_items",
    "ExportError",
    "ExportOptions",
    "FIRMWARES",
    "FORMATS",
    "MAV_CMD_DO_CHANGE_SPEED",
    "MAV_CMD_NAV_DELAY",
    "MAV_CMD_NAV_LAND",
    "MAV_CMD_NAV_LOITER_TIME",
    "MAV_CMD_NAV_RETURN_TO_LAUNCH",
    "MAV_CMD_NAV_TAKEOFF",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "MAV_FRAME_MISSION",
    "MissionItem",
    "Route",
    "RouteLeg",
    "export_vehicle",
    "home_of",
    "vehicle_accept_radius",
    "export_fleet",
    "export_mission",
    "fleet_routes",
    "mission_route",
    "rdp",
    "render",
    "to_geodetic",
]

Array = NDArray[np.float64]

# MAVLink common.xml
MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_NAV_DELAY = 93
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
MAV_FRAME_MISSION = 2
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
MAV_FRAME_GLOBAL_TERRAIN_ALT = 10
#: ``--alt-frame``: the MAV_FRAME of the positioned items.
ALT_FRAMES = {"relative": MAV_FRAME_GLOBAL_RELATIVE_ALT, "amsl": MAV_FRAME_GLOBAL,
              "terrain": MAV_FRAME_GLOBAL_TERRAIN_ALT}
#: Default ``--max-items``: QGroundControl edits and uploads a plan of up to about 250 items
#: without slowing (beyond, QGC #12236), well inside what the autopilots store (ArduPilot
#: about 718 items on small boards, PX4 more).
MAX_ITEMS = 250
#: How many times the thinning tolerance may double to fit ``max_items`` (16 x at most).
FIT_DOUBLINGS = 4
#: Default nominal pack voltage (V) for ArduPilot's mAh thresholds: a 6S pack (6 x 3.7 V),
#: the usual one of the 2-5 kg survey multirotor the vehicle defaults describe.
BATTERY_VOLTS = 6 * autopilot.CELL_VOLTS
NAV_COMMANDS = (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME, MAV_CMD_NAV_TAKEOFF,
                MAV_CMD_NAV_LAND)

FORMATS = ("qgc-wpl", "plan", "geojson", "csv")
SUFFIX = {"qgc-wpl": ".waypoints", "plan": ".plan", "geojson": ".geojson", "csv": ".csv"}
END_ACTIONS = ("rtl", "land", "none")
#: ``.plan`` firmwareType (MAV_AUTOPILOT): PX4 = 12, ArduPilot = 3, generic = 0.
FIRMWARES = {"px4": 12, "ardupilot": 3, "generic": 0}
#: ``.plan`` vehicleType (MAV_TYPE) per vehicle kind.
VEHICLE_TYPES = {"multirotor": 2, "fixed_wing": 1}
#: A planned speed change is material when larger than this fraction of the commanded speed
#: and than :data:`SPEED_STEP_MIN` m/s.
SPEED_STEP = 0.15
SPEED_STEP_MIN = 0.5
#: Slowest speed ever commanded (m/s): a hovering start has a planned mean speed near zero.
SPEED_FLOOR = 1.0
#: Default acceptance radius (m) of a multirotor: ArduCopter's WPNAV_RADIUS default (2 m). A
#: fixed wing uses its min_turn_radius (it cannot meet waypoints closer than that).
ACCEPT_RADIUS = 2.0
#: Lowest take-off altitude above home (m).
MIN_TAKEOFF_M = 1.0
#: Minimum take-off pitch (deg) a fixed wing is given (param 1 of MAV_CMD_NAV_TAKEOFF).
TAKEOFF_PITCH = 15.0
NAN = float("nan")


class ExportError(InputError):
    """A mission that cannot be exported (the message says which field or option, and why)."""


# --------------------------------------------------------------------------------------------
# the vehicle and the options


def export_vehicle(scenario: Scenario, raw: Mapping[str, Any] | None = None) -> Vehicle:
    """The vehicle a route is exported for (SI units, docs/exports.md): ``scenario.vehicle``
    when the scenario has one, else the raw ``[vehicle]`` table of the mission file,
    validated by :meth:`trajopt.motion.vehicle.Vehicle.from_dict` (one model, one set of defaults:
    the survey multirotor of the scenario format)."""
    v = getattr(scenario, "vehicle", None)
    if v is not None:
        return v
    try:
        return Vehicle.from_dict(raw)
    except VehicleError as e:
        raise ExportError(f"scenario.{e}") from None


def vehicle_accept_radius(veh: Vehicle) -> float:
    """Default acceptance radius (m): :data:`ACCEPT_RADIUS`, or a fixed wing's turn radius."""
    if veh.kind == "fixed_wing":
        return max(ACCEPT_RADIUS, veh.min_turn_radius)
    return ACCEPT_RADIUS


def _accept(veh: Vehicle, opts: ExportOptions) -> float:
    """The acceptance radius (m) a route is made with: the option, else the vehicle's."""
    return vehicle_accept_radius(veh) if opts.accept_radius is None else float(
        opts.accept_radius)


@dataclass(frozen=True)
class ExportOptions:
    """How the route is made: RDP ``tolerance`` (scenario units), the ``end`` action
    (:data:`END_ACTIONS`), ``loiter`` seconds at each fire (0: fly through), the
    ``accept_radius`` in metres (None: the vehicle's), the ``.plan`` ``firmware``
    (:data:`FIRMWARES`) and ``force`` (write a route that is not clear)."""

    tolerance: float = 0.25
    end: str = "rtl"
    loiter: float = 0.0
    accept_radius: float | None = None
    firmware: str = "px4"
    force: bool = False
    alt_frame: str = "relative"
    max_items: int | None = MAX_ITEMS
    battery_volts: float = BATTERY_VOLTS

    def __post_init__(self) -> None:
        t = self.tolerance
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not (0 < t < math.inf):
            raise ExportError(f"tolerance: must be a positive finite number, got {t!r}")
        if self.end not in END_ACTIONS:
            raise ExportError(f"end: must be one of {', '.join(END_ACTIONS)}, got {self.end!r}")
        lo = self.loiter
        if isinstance(lo, bool) or not isinstance(lo, (int, float)) or not (0 <= lo < math.inf):
            raise ExportError(f"loiter: must be a finite number of seconds >= 0, got {lo!r}")
        r = self.accept_radius
        if r is not None and (isinstance(r, bool) or not isinstance(r, (int, float))
                              or not (0 <= r < math.inf)):
            raise ExportError(f"accept_radius: must be a finite number of metres >= 0, got "
                              f"{r!r}")
        if self.firmware not in FIRMWARES:
            raise ExportError(f"firmware: must be one of {', '.join(FIRMWARES)}, got "
                              f"{self.firmware!r}")
        if self.alt_frame not in ALT_FRAMES:
            raise ExportError(f"--alt-frame: must be one of {', '.join(ALT_FRAMES)}, got "
                              f"{self.alt_frame!r}")
        if self.alt_frame == "terrain" and self.firmware != "ardupilot":
            raise ExportError(f"--alt-frame: terrain (MAV_FRAME_GLOBAL_TERRAIN_ALT, 10) is "
                              f"flown by ArduPilot only (PX4 refuses the frame); use "
                              f"--firmware ardupilot, or --alt-frame amsl for "
                              f"{self.firmware!r}")
        n = self.max_items
        if n is not None and (isinstance(n, bool) or not isinstance(n, int) or n < 4):
            raise ExportError(f"--max-items: must be a whole number >= 4 (take-off, speed, "
                              f"waypoint, end), got {n!r}")
        v = self.battery_volts
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0 < v < 1000):
            raise ExportError(f"--battery-volts: must be a pack voltage in (0, 1000) V, got "
                              f"{v!r}")


def parse_origin(text: str | Sequence[float], key: str = "--origin"
                 ) -> tuple[float, float, float]:
    """``"LAT,LON,ALT"`` (or three numbers) -> a valid origin by the scenario's ``[geo]
    origin`` rule (:func:`swarm.scenarios.scenario.check_geo_origin`); ExportError naming
    ``key``."""
    if isinstance(text, str):
        parts = text.split(",")
        try:
            vals: list[Any] = [float(p) for p in parts]
        except ValueError:
            raise ExportError(f"{key}: need LAT,LON,ALT (three numbers), got {text!r}") from None
    else:
        vals = list(text)
    try:
        return check_geo_origin(vals, key, "origin")
    except ScenarioError as e:
        raise ExportError(str(e).split(": ", 1)[1]) from None


# --------------------------------------------------------------------------------------------
# geodesy


def to_geodetic(scenario: Scenario, points: ArrayLike,
                origin: Sequence[float] | None = None) -> Array:
    """Local ``points (..., 3)`` -> ``(..., 3)`` of (latitude deg, longitude deg, alt m AMSL).

    Through the scenario's :class:`trajopt.terrains.geo.LocalFrame` (pyproj): a DEM's own frame (its
    origin fixed; an ``origin`` that differs is refused), else the east-north-up frame of
    ``origin`` or of the scenario's ``[geo] origin``."""
    from trajopt.terrains.geo import GeoError

    from ..scenarios.georef import scenario_frame

    try:
        frame = scenario_frame(scenario, origin)
    except GeoError as e:
        raise ExportError(str(e)) from None
    if frame is None:
        raise ExportError(
            f"scenario {scenario.name!r} has no [geo] origin: add `[geo] origin = [lat, lon, "
            "alt]` to it or pass --origin LAT,LON,ALT")
    out = frame.to_latlon(np.asarray(points, float) * scenario.scale)
    if not np.all(np.isfinite(out)):
        raise ExportError(f"origin: geodetic coordinates are not finite for origin "
                          f"{list(frame.origin) if hasattr(frame, 'origin') else origin}")
    return out


# --------------------------------------------------------------------------------------------
# the route


@dataclass(frozen=True)
class MissionItem:
    """One mission item: MAVLink ``command``, ``frame``, the seven ``params`` (param1-4, then
    latitude, longitude, altitude; NaN = unset) and, for positioned items, the ``local``
    point it is at (scenario units); ``tag`` says what it is ("F2", "takeoff", ...)."""

    command: int
    frame: int
    params: tuple[float, ...]
    local: tuple[float, float, float] | None = None
    tag: str = ""


@dataclass(frozen=True)
class RouteLeg:
    """One checked piece of the route: ``name`` ("F1", "return", "land", ...), which path it
    came from (``kind``), the leg's endpoints, the ``dense`` samples it was thinned from, the
    ``waypoints (W, 3)`` flown straight between, the segment check's ``report``, the planned
    ``speeds (W - 1,)`` in m/s, ``splits`` made by repair, waypoints left ``close`` together
    (nearer than the acceptance radius), and why the refined path was passed over
    (``refused``)."""

    name: str
    kind: str
    start: Array
    end: Array
    dense: Array
    waypoints: Array
    report: FeasibilityReport
    speeds: Array
    splits: int = 0
    close: int = 0
    refused: FeasibilityReport | None = None
    timed: bool = False

    @property
    def clear(self) -> bool:
        return self.report.feasible


@dataclass(frozen=True)
class Route:
    """A vehicle's whole route: home, its checked legs and the mission items after home."""

    name: str
    scenario: Scenario
    origin: tuple[float, float, float]
    vehicle: Vehicle
    options: ExportOptions
    home: Array
    legs: tuple[RouteLeg, ...]
    items: tuple[MissionItem, ...]
    accept_radius: float
    return_alt_m: float | None = None
    delay: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    #: the geofence's inclusion polygon [[lat, lon], ...] and maximum altitude (m above home)
    fence: tuple[tuple[float, float], ...] = ()
    fence_alt_m: float = 0.0
    #: rally points (lat, lon, metres above home) and what each is ("base", "F2 leg", ...)
    rally: tuple[tuple[float, float, float], ...] = ()
    rally_tags: tuple[str, ...] = ()

    @property
    def feasible(self) -> bool:
        return all(leg.clear for leg in self.legs)

    @property
    def reserve(self) -> float:
        """Least height above the clearance margin over the route's full-margin points (by
        the margin's own rule: at least the leg's ramp length from both ends, horizontally),
        in metres: how much of the vehicle's tracking margin the route leaves. Never below
        zero (less the check's tolerance) for a clear route. The final descent of
        ``end = "land"`` is not counted: it ends on the ground."""
        c = self.scenario.environment.clearance
        low = min(leg.report.min_clearance for leg in self.legs if leg.kind != "land")
        if not math.isfinite(low):  # no point of the route is a full ramp from its ends
            return float(min(leg.report.min_slack for leg in self.legs)) * self.scenario.scale
        return float(low - c) * self.scenario.scale

    def violations(self) -> list[str]:
        """One line per leg that is not clear: which, where (x, y, z and lat/lon) and how far
        below the margin (or out of the workspace)."""
        out = []
        sc = self.scenario
        u = sc.units
        for k, leg in enumerate(self.legs, start=1):
            rep = leg.report
            if rep.feasible:
                continue
            w = np.asarray(rep.where, float)
            try:
                g = to_geodetic(sc, w, self.origin)
                ll = f"lat {g[0]:.7f}, lon {g[1]:.7f}, {g[2]:.1f} m AMSL"
            except ExportError:
                ll = "lat/lon not finite"
            if math.isfinite(rep.min_slack) and np.all(np.isfinite(w)):
                depth = -rep.min_slack
                agl = w[2] - float(sc.environment.checked_terrain.height(w[0], w[1]))
                metres = f" ({depth * sc.scale:.3g} m)" if (sc.scale != 1 or u != "m") else ""
                how = (f"{depth:.3g} {u}{metres} below the {sc.environment.clearance:g} {u} "
                       f"clearance margin, " + (f"{-agl:.3g} {u} under the ground" if agl < 0
                                                 else f"{agl:.3g} {u} above the ground"))
            else:
                how = "not finite"
            oob = (f"; {rep.n_out_of_bounds} check points out of the workspace by up to "
                   f"{rep.max_bound_violation:.3g} {u}") if rep.n_out_of_bounds else ""
            what = leg.name if leg.kind in ("rtl", "land") else f"to {leg.name}"
            out.append(f"{self.name} leg {k} ({what}, {leg.kind} path): NOT CLEAR at "
                       f"({w[0]:.3f}, {w[1]:.3f}, {w[2]:.3f}) [{ll}]: {how}{oob}")
        return out


def _speeds_from(timed: Any, dense: Array, idx: NDArray[np.intp], scale: float
                 ) -> Array | None:
    """Planned speed (m/s) of each thinned segment: chord length over the time the timed
    trajectory takes between the two waypoints. None if the trajectory does not follow
    ``dense`` (e.g. it was made on the refined path and the PSO path is flown)."""
    from scipy.spatial import cKDTree

    pos, t = np.asarray(timed.position, float), np.asarray(timed.t, float)
    if len(pos) < 2:
        return None
    step = float(np.max(np.linalg.norm(np.diff(dense, axis=0), axis=1), initial=0.0))
    dist, _ = cKDTree(dense).query(pos)
    if float(np.max(dist)) > max(2.0 * step, 1e-6):
        return None
    # arc length along the dense path of each trajectory point -> time at each waypoint
    s_dense = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    s_traj = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pos, axis=0), axis=1))])
    if s_traj[-1] <= 0 or s_dense[-1] <= 0:
        return None
    # a wait before departure or after arrival (the vehicle still): times of the motion only
    i0 = int(np.searchsorted(s_traj, 0.0, side="right")) - 1
    i1 = int(np.searchsorted(s_traj, s_traj[-1], side="left")) + 1
    s_traj, t = s_traj[i0:i1], t[i0:i1]
    tw = np.interp(s_dense[idx] / s_dense[-1] * s_traj[-1], s_traj, t)
    wp = dense[idx]
    chord = np.linalg.norm(np.diff(wp, axis=0), axis=1) * scale
    dt = np.diff(tw)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(dt > 0, chord / dt, NAN)
    return v


def _clamp_speeds(v: Array | None, n: int, veh: Vehicle) -> tuple[Array, bool]:
    lo = max(veh.min_speed, SPEED_FLOOR)
    if v is None or not np.any(np.isfinite(v)):
        return np.full(n, float(np.clip(veh.cruise_speed, lo, veh.max_speed))), False
    v = np.where(np.isfinite(v), v, veh.cruise_speed)
    return np.clip(v, lo, max(lo, veh.max_speed)), True


def _thin(sc: Scenario, name: str, kind: str, dense: Array, a: Array, b: Array,
          opts: ExportOptions, gap: float, timed: Any, veh: Vehicle,
          refused: FeasibilityReport | None = None) -> RouteLeg:
    th = thin_with_repair(sc.environment, dense, opts.tolerance, a, b, min_gap=gap,
                          keep=veh.tracking_margin / sc.scale)
    v = _speeds_from(timed, dense, th.indices, sc.scale) if timed is not None else None
    speeds, used = _clamp_speeds(v, len(th.waypoints) - 1, veh)
    return RouteLeg(name, kind, a, b, dense, th.waypoints, th.report, speeds, th.splits,
                    th.close, refused, used)


def _recheck(sc: Scenario, leg: RouteLeg, waypoints: Array) -> RouteLeg:
    """``leg`` with its waypoints replaced and the straight segments checked again."""
    rep, _ = check_polyline(sc.environment, waypoints, leg.start, leg.end)
    return RouteLeg(leg.name, leg.kind, leg.start, leg.end, leg.dense, waypoints, rep,
                    leg.speeds, leg.splits, leg.close, leg.refused, leg.timed)


def _takeoff(sc: Scenario, first: RouteLeg, home: Array) -> RouteLeg:
    """``first`` (the route's first leg, waypoints from its start) with the take-off
    inserted: the leg's start, the point above ``home`` at the first waypoint's height (at
    least :data:`MIN_TAKEOFF_M` above home, and the leg's start), then the waypoints, without
    those of them lower than the take-off height before the route climbs past it (the
    vehicle would climb, then sink into the leg: the take-off dip) as long as the route
    stays clear without them."""
    wps = first.waypoints
    w1 = wps[1] if len(wps) > 1 else first.end
    zt = max(float(w1[2]), float(first.start[2]),
             float(home[2]) + MIN_TAKEOFF_M / sc.scale)
    top = np.array([home[0], home[1], zt])
    k = 1
    while k < len(wps) - 1 and wps[k][2] < zt - 1e-9:
        k += 1
    # Drop the low waypoints if that stays clear, else keep one more of them. The route
    # start -> top -> wps[k:] is clear when its two new segments are and the segments of
    # wps[k:] are: those are checked once (segment i is wps[i] -> wps[i + 1]), so the search
    # costs one short check per k, not a check of the whole route.
    if k > 1:
        _, bad = check_polyline(sc.environment, wps, first.start, first.end)
        while k > 1 and not np.any(bad >= k):
            head, _ = check_polyline(sc.environment, np.vstack([first.start, top, wps[k]]),
                                     first.start, first.end)
            if head.feasible:
                break
            k -= 1
        if np.any(bad >= k):  # the kept waypoints are not clear whichever are dropped
            k = 1
    leg = _recheck(sc, first, np.vstack([first.start, top, wps[k:]]))
    return replace(leg, speeds=first.speeds[k - 1:])  # the planned speeds of the kept segments


def _return_altitude(sc: Scenario, a: Array, home: Array, veh: Vehicle) -> float:
    """Lowest altitude (scenario units) at which the straight line from above ``a`` to above
    ``home`` keeps the clearance plus the tracking margin over the ground (on a DEM the
    highest post of every cell the line can be over:
    :meth:`trajopt.terrains.posts.PostEnvelope.segment_max`)."""
    env = sc.environment
    h = segment_spacing(env)
    g = env.checked_terrain
    if hasattr(g, "segment_max"):
        ground = g.segment_max(a, home, h)
    else:
        n = max(2, int(math.ceil(float(np.linalg.norm((home - a)[:2])) / h)) + 1)
        t = np.linspace(0.0, 1.0, n)
        xy = a[None, :2] + t[:, None] * (home - a)[None, :2]
        ground = float(np.max(g.height(xy[:, 0], xy[:, 1])))
    return max(ground + env.clearance + veh.tracking_margin / sc.scale, float(a[2]),
               float(home[2]) + env.clearance)


def home_of(sc: Scenario, start: ArrayLike) -> Array:
    """Where the vehicle stands before its take-off to the leg's ``start``: the start itself,
    or on a DEM, when the start is above it, the lowest post of the cell under it
    (:meth:`trajopt.terrains.posts.PostEnvelope.lowest`). A DEM's legs start on the planning
    surface, above the ground; the route's altitudes are relative to home, so a home taken no
    higher than the ground can be means they are never flown lower than planned."""
    p = np.asarray(start, float)
    posts = sc.terrain.envelope
    if posts is None:
        return p
    return np.array([p[0], p[1], min(float(p[2]), float(posts.lowest(p[0], p[1])))])


def _terrain_leg(sc: Scenario, leg: RouteLeg, gap: float) -> RouteLeg:
    """``leg`` flown in the terrain frame: split until its terrain-following path is clear
    (:func:`swarm.exports.autopilot.terrain_follow`), that path's report, the speeds carried
    over."""
    w, orig, rep = autopilot.terrain_follow(sc, leg.waypoints, leg.start, leg.end, gap)
    speeds = leg.speeds[np.minimum(orig, len(leg.speeds) - 1)] if len(leg.speeds) else \
        leg.speeds
    return replace(leg, waypoints=w, report=rep, speeds=speeds,
                   splits=leg.splits + len(w) - len(leg.waypoints))


def _build(name: str, sc: Scenario, origin: tuple[float, float, float], veh: Vehicle,
           opts: ExportOptions, home: Array, legs: list[RouteLeg], delay: float,
           end_ok: bool = True, bases: Sequence[ArrayLike] = (),
           holds: Sequence[float | None] | None = None) -> Route:
    """Take-off, speeds, waypoints / loiters, the end; every straight segment checked (in
    the terrain frame, every terrain-following segment); the geofence and rally points.

    ``holds[k]`` (s), when given and not None, is the loiter at the end of leg ``k`` (a
    monitored UAV waiting on its station for its next flight) instead of ``--loiter``. The
    index of each leg's first item is kept in ``info["leg_items"]`` (where a route of a
    monitored horizon is split by cycle)."""
    env = sc.environment
    accept = _accept(veh, opts)
    frame = ALT_FRAMES[opts.alt_frame]
    if opts.alt_frame == "terrain" and sc.terrain.envelope is None:
        raise ExportError(f"--alt-frame: terrain needs a scenario on a DEM (heights above "
                          f"the DEM the autopilot's terrain data holds); scenario "
                          f"{sc.name!r} has analytic terrain, got 'terrain'")
    items: list[MissionItem] = []
    geo_cache: dict[tuple[float, float, float], Array] = {}

    def geo(p: Array) -> Array:
        key = tuple(map(float, p))
        if key not in geo_cache:
            geo_cache[key] = to_geodetic(sc, p, origin)
        return geo_cache[key]

    def rel(p: Array) -> float:
        return float((p[2] - home[2]) * sc.scale)

    def alt(p: Array) -> float:
        """The item's altitude in the route's frame (metres)."""
        if frame == MAV_FRAME_GLOBAL:
            return float(geo(p)[2])
        if frame == MAV_FRAME_GLOBAL_TERRAIN_ALT:
            return float((p[2] - autopilot.dem_reading(sc, p)) * sc.scale)
        return rel(p)

    def nav(cmd: int, p: Array, p1: float = 0.0, p2: float = 0.0, p3: float = 0.0,
            p4: float = NAN, tag: str = "") -> None:
        g = geo(p)
        items.append(MissionItem(cmd, frame, (p1, p2, p3, p4, float(g[0]), float(g[1]),
                                              alt(p)), tuple(map(float, p)), tag))

    speed_type = 0.0 if veh.kind == "fixed_wing" else 1.0  # airspeed / ground speed
    current: list[float] = []

    def speed(v: float) -> None:
        if current and abs(v - current[0]) <= max(SPEED_STEP * current[0], SPEED_STEP_MIN):
            return
        items.append(MissionItem(MAV_CMD_DO_CHANGE_SPEED, MAV_FRAME_MISSION,
                                 (speed_type, round(float(v), 2), -1.0, 0.0, 0.0, 0.0, 0.0),
                                 None, "speed"))
        current[:] = [float(v)]

    if delay > 0:
        items.append(MissionItem(MAV_CMD_NAV_DELAY, MAV_FRAME_MISSION,
                                 (round(float(delay), 2), -1.0, -1.0, -1.0, 0.0, 0.0, 0.0),
                                 None, "delay"))
    # take-off: straight up from home to the height the route needs there (on a DEM home
    # is the lowest post under the leg's start: home_of), and never into a descent
    # (_takeoff); checked from the leg's start up: below it (a DEM's home under the
    # planning surface) is the vertical take-off from the ground
    lift, home = np.asarray(home, float), home_of(sc, home)  # the leg's start, and home
    legs[0] = _takeoff(sc, legs[0], home)
    if frame == MAV_FRAME_GLOBAL_TERRAIN_ALT:  # the vehicle follows its terrain data
        gap = max(accept / sc.scale, segment_spacing(env))
        legs = [_terrain_leg(sc, leg, gap) for leg in legs]
    top = legs[0].waypoints[1]
    # param 1: minimum pitch (deg), used by fixed wings only (ArduPlane / PX4 take-off)
    nav(MAV_CMD_NAV_TAKEOFF, top, TAKEOFF_PITCH if veh.kind == "fixed_wing" else 0.0,
        tag="takeoff")
    leg_items = []
    for li, leg in enumerate(legs):
        leg_items.append(0 if li == 0 else len(items))
        wps = leg.waypoints
        start = 2 if leg is legs[0] else 1  # leg 0: home, take-off top, then waypoints
        sp = leg.speeds
        hold = holds[li] if holds is not None and holds[li] is not None else opts.loiter
        for k in range(start, len(wps)):
            seg = min(max(k - (2 if leg is legs[0] else 1), 0), len(sp) - 1)
            speed(float(sp[seg]))
            last = k == len(wps) - 1
            if last and hold > 0:
                nav(MAV_CMD_NAV_LOITER_TIME, wps[k], round(float(hold), 2), 0.0, 0.0, NAN,
                    leg.name)
            else:
                nav(MAV_CMD_NAV_WAYPOINT, wps[k], 0.0, float(accept), 0.0, NAN,
                    leg.name if last else "")
    final = legs[-1].end
    ret_alt = None
    if opts.end == "rtl" and end_ok:
        zr = _return_altitude(sc, final, lift, veh)
        over, back = np.array([*final[:2], zr]), np.array([*home[:2], zr])
        # checked down to the start (below it, a DEM's home under the planning surface: the
        # vertical landing on the ground)
        pts = [final] + ([over] if zr > final[2] + 1e-9 else []) + [back, lift]
        rep, _ = check_polyline(env, np.vstack(pts), final, lift)
        ret = np.vstack(pts)
        legs.append(RouteLeg("return", "rtl", final, lift, ret, ret, rep,
                             np.full(len(ret) - 1, current[0] if current else veh.cruise_speed)))
        if zr > final[2] + 1e-9:
            nav(MAV_CMD_NAV_WAYPOINT, over, 0.0, float(accept), 0.0, NAN, "climb")
        items.append(MissionItem(MAV_CMD_NAV_RETURN_TO_LAUNCH, MAV_FRAME_MISSION,
                                 (0.0,) * 7, None, "rtl"))
        ret_alt = rel(np.array([0, 0, zr]))
    elif opts.end == "land" and end_ok:
        ground = np.array([*final[:2], float(env.terrain.height(final[0], final[1]))])
        rep, _ = check_polyline(env, np.vstack([final, ground]), final, ground)
        legs.append(RouteLeg("land", "land", final, ground, np.vstack([final, ground]),
                             np.vstack([final, ground]), rep, np.full(1, SPEED_FLOOR)))
        g = geo(final)
        # the ground: 0 above home / above the terrain; its AMSL height in frame 0
        z_land = float(geo(ground)[2]) if frame == MAV_FRAME_GLOBAL else 0.0
        items.append(MissionItem(MAV_CMD_NAV_LAND, frame,
                                 (0.0, 0.0, 0.0, NAN, float(g[0]), float(g[1]), z_land),
                                 tuple(map(float, ground)), "land"))
    route = Route(name, sc, origin, veh, opts, np.asarray(home, float), tuple(legs),
                  tuple(items), float(accept), ret_alt, float(delay),
                  info={"leg_items": leg_items})
    return _fence_and_rally(route, bases)


def _fence_and_rally(route: Route, bases: Sequence[ArrayLike]) -> Route:
    """``route`` with its geofence and rally points (:mod:`swarm.exports.autopilot`); every
    positioned item and rally point checked to lie inside the fence."""
    sc, veh = route.scenario, route.vehicle
    grow = veh.tracking_margin + route.accept_radius
    fence = np.round(autopilot.fence_latlon(
        sc, grow, lambda p: to_geodetic(sc, p, route.origin)), 8)
    safe = autopilot.safe_altitude(sc, veh.tracking_margin)
    places = [np.asarray(route.home, float)]
    tags = ["home"]
    for b in bases:
        b = np.asarray(b, float)
        if min(float(np.linalg.norm((b - p)[:2])) for p in places) > 1e-9:
            places.append(b)
            tags.append("base")
    for leg_name, p in autopilot.landing_points(
            sc, [leg for leg in route.legs if leg.kind not in ("rtl", "land")]):
        places.append(p)
        tags.append(f"{leg_name} leg")
    places, tags = places[:autopilot.MAX_RALLY], tags[:autopilot.MAX_RALLY]
    g = to_geodetic(sc, np.vstack(places), route.origin)
    rally_alt = round(float((safe - route.home[2]) * sc.scale), 3)
    rally = tuple((round(float(q[0]), 8), round(float(q[1]), 8), rally_alt) for q in g)
    pos = np.asarray([it.params[4:6] for it in route.items if it.local is not None], float)
    out = ~autopilot.inside(fence, np.vstack([pos, np.asarray(rally)[:, :2]]))
    if out.any():  # pragma: no cover - every point is checked inside the workspace
        raise RuntimeError(f"{route.name}: {int(out.sum())} positioned item(s) or rally "
                           "point(s) outside the geofence")
    top = max(float(np.max(leg.waypoints[:, 2])) for leg in route.legs)
    if route.options.alt_frame == "terrain":
        top = max(top, *(float(np.max(autopilot.terrain_path(sc, leg.waypoints)[:, 2]))
                         for leg in route.legs if leg.kind not in ("rtl", "land")))
    high = max((top - route.home[2]) * sc.scale, rally_alt) + veh.tracking_margin
    return replace(route, fence=tuple(map(tuple, fence.tolist())),
                   fence_alt_m=float(math.ceil(high)), rally=rally, rally_tags=tuple(tags))


def _load(mission: Any, origin: Sequence[float] | str | None, source: str = "mission.json",
          base_dir: Any = None) -> tuple[Any, tuple, Vehicle]:
    from ..strategy.missionfile import MissionResult

    # one way in: a planned MissionResult goes through its mission.json form as well
    raw = mission.to_dict() if isinstance(mission, MissionResult) else mission
    m = MissionResult.from_dict(raw, source, base_dir)
    sc = m.scenario
    if origin is not None:
        o = parse_origin(origin) if isinstance(origin, str) else parse_origin(list(origin))
    elif sc.geo_origin is not None:  # the scenario's, or the mission's geo.origin (read above)
        o = tuple(map(float, sc.geo_origin))
    else:
        raise ExportError(
            f"origin: scenario {sc.name!r} has no [geo] origin: add `[geo] origin = [lat, lon, "
            "alt]` to it or pass --origin LAT,LON,ALT")
    sraw = raw.get("scenario", {}) if isinstance(raw, Mapping) else {}
    veh = export_vehicle(sc, sraw.get("vehicle") if isinstance(sraw, Mapping) else None)
    return m, tuple(map(float, o)), veh


def mission_route(mission: Any, options: ExportOptions | None = None,
                  origin: Sequence[float] | str | None = None, source: str = "mission.json",
                  base_dir: Any = None) -> Route:
    """The locating UAV's route from a ``mission.json`` object (or a MissionResult);
    ``source`` names it in errors, ``base_dir`` is its folder (for a DEM named relatively)."""
    opts = options or ExportOptions()
    m, o, veh = _load(mission, origin, source, base_dir)
    route = _fit(lambda op: _locator_route(m, o, veh, op), opts)
    if route.feasible:  # one not clear is reported as such (exit 3; --force writes it)
        _refuse_long(route)
    return route


def _fit(make: Any, opts: ExportOptions) -> Route:
    """``make(opts)``'s route, or, when it is clear and has more than ``opts.max_items``
    items, the first one that fits as the thinning tolerance doubles, at most
    :data:`FIT_DOUBLINGS` times (repair keeps every one clear; RDP keeps every sample within
    the tolerance of the route, so that bounds how far it departs from the planned path);
    else the first. A route that is not clear is returned as it is, to be reported."""
    route = make(opts)
    n = opts.max_items
    if n is None or len(route.items) <= n or not route.feasible:
        return route
    tol = opts.tolerance
    for _ in range(FIT_DOUBLINGS):
        tol *= 2.0
        r = make(replace(opts, tolerance=tol))
        if len(r.items) <= n and r.feasible:
            r.info["tolerance"] = tol
            return r
    return route


def _refuse_long(route: Route) -> None:
    n = route.options.max_items
    if n is not None and len(route.items) > n:
        raise ExportError(f"--max-items: route {route.name} needs {len(route.items)} items "
                          f"(thinned at up to {2 ** FIT_DOUBLINGS} x --tolerance), more than "
                          f"--max-items {n}; raise it (ArduPilot stores about 718 on small "
                          "boards) or export with --all-uavs, which splits a route into parts")


def split_items(items: Sequence[MissionItem], n: int) -> list[list[MissionItem]]:
    """``items`` in parts of at most ``n`` that chain (docs/exports.md): each part but the
    last ends at a waypoint, where the vehicle holds (a mission's end); the next starts
    with the speed then commanded and flies on from there. Cuts only before a waypoint or
    loiter item (never inside the take-off; a part flown from the air, without one, before
    any). ExportError when ``n`` is too small."""
    items = list(items)
    airborne = not any(x.command == MAV_CMD_NAV_TAKEOFF for x in items)
    cuts = [i for i, it in enumerate(items) if i > 0 and it.command in (
        MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME) and (airborne or any(
            x.command == MAV_CMD_NAV_TAKEOFF for x in items[:i]))]
    parts: list[list[MissionItem]] = []
    s, head = 0, []
    while len(head) + len(items) - s > n:
        ok = [c for c in cuts if c > s + (0 if head else 1) and len(head) + c - s <= n]
        if not ok:
            raise ExportError(f"--max-items: {n} is too few to split route items into "
                              "parts that chain (a part needs its take-off or speed and "
                              "a waypoint)")
        c = ok[-1]
        parts.append(head + items[s:c])
        speeds = [it for it in items[:c] if it.command == MAV_CMD_DO_CHANGE_SPEED]
        head, s = speeds[-1:], c
    parts.append(head + items[s:])
    return parts


def _cycle_flights(m: Any) -> dict[str, list[tuple[int, Any]]]:
    """A monitored mission's cycle flights by UAV (``"locator"``, ``"uavN"``): ``[(cycle
    index, swarm.strategy.missionfile.CycleFlight), ...]`` in time order; ExportError for a flight
    without its stored trajectory (a file written before they were)."""
    out: dict[str, list[tuple[int, Any]]] = {}
    for k, c in enumerate(m.cycles):
        for j, f in enumerate(c["flights"]):
            if f.trajectory is None:
                raise ExportError(f"cycles[{k}].flights[{j}].trajectory: {f.uav}'s flight has "
                                  "no stored trajectory (a mission.json written before the "
                                  "per-cycle export); run fireswarm monitor again")
            out.setdefault(f.uav, []).append((k, f))
    for v in out.values():
        v.sort(key=lambda e: e[1].depart)
    return out


def _cycle_legs(sc: Scenario, flights: Sequence[tuple[int, Any]], opts: ExportOptions,
                gap: float, veh: Vehicle) -> list[RouteLeg]:
    """One leg per cycle flight: its stored trajectory thinned with repair at its speeds."""
    legs = []
    for _, f in flights:
        pos = np.asarray(f.trajectory.position, float)
        legs.append(_thin(sc, f.fire or "station", "cycle", pos, pos[0], pos[-1], opts, gap,
                          f.trajectory, veh))
    return legs


def _waits(arrivals: Sequence[float | None], departs: Sequence[float]) -> list[float | None]:
    """The hold on station at the end of each leg but the last: the next departure less its
    arrival (None where a time is unknown); the last leg keeps ``--loiter``."""
    out: list[float | None] = []
    for a, d in zip(arrivals, departs):
        out.append(None if a is None else max(0.0, float(d) - float(a)))
    return out + [None]


def _locator_route(m: Any, o: tuple, veh: Vehicle, opts: ExportOptions,
                   bases: Sequence[ArrayLike] = (),
                   flights: Sequence[tuple[int, Any]] = ()) -> Route:
    """The locator's route: its legs and, over a monitored horizon, its cycle flights
    (``flights``), holding at each fire as the mission's clock does."""
    sc = m.scenario
    gap = _accept(veh, opts) / sc.scale
    legs = []
    for leg in m.legs:
        fp = leg.flown_path(sc.environment)
        a, b = np.asarray(leg.start, float), np.asarray(leg.end, float)
        # the trajectory's speeds are used only where it follows the flown samples
        legs.append(_thin(sc, leg.target, fp.kind, fp.samples, a, b, opts, gap,
                          leg.trajectory, veh, fp.refused))
    holds = None
    if flights:
        legs += _cycle_legs(sc, flights, opts, gap, veh)
        starts = m.leg_starts
        arrive = [None if leg.trajectory is None else s + leg.duration
                  for s, leg in zip(starts, m.legs)] + [f.arrive for _, f in flights]
        depart = starts[1:] + [f.depart for _, f in flights]
        holds = _waits(arrive[:-1], depart)
    r = _build("locator", sc, o, veh, opts, np.asarray(sc.start, float), legs, 0.0,
               bases=bases, holds=holds)
    r.info["leg_cycles"] = [None] * len(m.legs) + [k for k, _ in flights]
    return r


def _sorties(e: Any, flights: Sequence[tuple[int, Any]]) -> list[list[tuple[int | None, Any]]]:
    """A member's flights, its deployment ``e`` (None for a spare that first flies as a
    relief) and its cycle flights, as sorties: a new one starts after each flight back to
    its pad (``kind`` ``return``: it lands there and changes its battery)."""
    out: list[list[tuple[int | None, Any]]] = [[] if e is None else [(None, e)]]
    for k, f in flights:
        out[-1].append((k, f))
        if getattr(f, "kind", "") == "return":
            out.append([])
    return [s for s in out if s]


def _member_routes(sc: Scenario, o: tuple, veh: Vehicle, opts: ExportOptions, gap: float,
                   bases: Sequence[ArrayLike], uav: int, e: Any,
                   flights: Sequence[tuple[int, Any]]) -> list[Route]:
    """Member ``uav``'s routes, one per sortie (:func:`_sorties`): each waits on its pad
    until its first departure, takes off, flies its deployment (``e``, the dispatch entry)
    and / or its cycle flights, holding on station until each next departure, and ends
    after its last flight (a flight back lands on the pad). The first sortie is
    ``uavNN``, a later one ``uavNN.sortieK`` (K = 1, 2, ...)."""
    routes = []
    for si, sortie in enumerate(_sorties(e, flights)):
        legs, arrive, depart = [], [], []
        for k, f in sortie:
            pos = np.asarray(f.trajectory.position, float)
            if k is None:  # the deployment: base to station
                a, b = np.asarray(f.base, float), np.asarray(f.station, float)
                legs.append(_thin(sc, f.fire, "dispatch", pos, a, b, opts, gap,
                                  f.trajectory, veh))
            else:
                legs += _cycle_legs(sc, [(k, f)], opts, gap, veh)
            arrive.append(f.arrive)
            depart.append(f.depart)
        cyc = [(k, f) for k, f in sortie if k is not None]
        holds = _waits(arrive[:-1], depart[1:]) if len(sortie) > 1 else None
        home = np.asarray(sortie[0][1].base, float) if sortie[0][0] is None else \
            np.asarray(sortie[0][1].trajectory.position[0], float)
        name = f"uav{uav:02d}" + ("" if si == 0 else f".sortie{si}")
        r = _build(name, sc, o, veh, opts, home, legs, float(depart[0]), bases=bases,
                   holds=holds)
        last = sortie[-1][1]
        r.info.update(uav=uav, fire=(e.fire if e is not None else "") if not cyc
                      else (cyc[-1][1].fire or (e.fire if e is not None else "")),
                      depart=float(depart[0]), arrive=float(last.arrive),
                      leg_cycles=[k for k, _ in sortie], flights=dict(cyc), sortie=si)
        routes.append(r)
    return routes


def fleet_routes(mission: Any, options: ExportOptions | None = None,
                 origin: Sequence[float] | str | None = None, source: str = "mission.json",
                 base_dir: Any = None, cycle: int | None = None) -> list[Route]:
    """One route per member UAV of ``mission.json``'s ``dispatch`` (docs/exports.md): wait on
    the ground until ``depart`` (MAV_CMD_NAV_DELAY), take off at its base, fly its
    trajectory's positions thinned with repair at the trajectory's speeds, loiter at its
    station if asked, end. The locator's route comes first.

    Over a monitored horizon (``cycles``, ``fireswarm monitor``) each UAV's route goes on
    with its flight of every cycle, from station to station, each its stored trajectory
    thinned with repair, holding on station (MAV_CMD_NAV_LOITER_TIME) until its next
    departure; the end action after the last. ``info["leg_cycles"]`` says which cycle each
    leg flies (None: the deployment), where :func:`cycle_parts` splits it; ``cycle`` is
    checked against the mission (:func:`check_cycle`) before any route is built."""
    opts = options or ExportOptions()
    m, o, veh = _load(mission, origin, source, base_dir)
    check_cycle(cycle, m)
    if not m.flights:
        raise ExportError("dispatch: the mission has no member UAV flights to export (no "
                          "'dispatch' entries in mission.json)")
    sc = m.scenario
    # no thinning beyond the tolerance to fit --max-items here: the dispatch checked the
    # members' separation on their planned paths; a long route is split (export_fleet)
    gap = _accept(veh, opts) / sc.scale
    bases = [np.asarray(sc.start, float)] + [np.asarray(e.base, float) for e in m.flights]
    later = _cycle_flights(m)
    routes = [_locator_route(m, o, veh, opts, bases, later.get("locator", ()))]
    deployed = {e.uav: e for e in m.flights}
    spares = sorted(int(u[3:]) for u in later if u != "locator" and int(u[3:]) not in deployed)
    for uav in sorted(deployed) + spares:
        for r in _member_routes(sc, o, veh, opts, gap, bases, uav, deployed.get(uav),
                                later.get(f"uav{uav}", [])):
            routes.append(r)
    routes[0].info["flights"] = {k: f for k, f in later.get("locator", [])}
    for r in routes:
        r.info["cycle_times"] = [float(c["time"]) for c in m.cycles]
    return routes


def _speed_head(items: Sequence[MissionItem], st: int) -> list[MissionItem]:
    """What a part starting at item ``st`` needs first: the speed then commanded (none if
    the part starts with one, or at the route's start)."""
    if st == 0 or items[st].command == MAV_CMD_DO_CHANGE_SPEED:
        return []
    return [it for it in items[:st] if it.command == MAV_CMD_DO_CHANGE_SPEED][-1:]


def cycle_parts(route: Route, n: int | None, cycle: int | None = None
                ) -> list[tuple[list[MissionItem], list[int]]]:
    """``route``'s items as files: ``[(items, cycles it flies), ...]``, split by cycle.

    The route is cut only where a cycle's flight begins (:func:`fleet_routes`'s
    ``info["leg_cycles"]``): a whole horizon of at most ``n`` items is one file; a longer one
    is packed into as few parts of consecutive cycles as fit ``n``, and a single cycle that
    does not fit is split further by :func:`split_items`. Each part after the first starts
    with the speed then commanded and flies on from where the one before ended (holding on
    station). With ``cycle`` K: only the part(s) of K's flight (none if it does not fly in
    K). ``n`` None: no limit."""
    items = list(route.items)
    starts = route.info.get("leg_items", [0])
    kc = route.info.get("leg_cycles") or [None] * len(starts)
    bounds: list[tuple[int, int | None]] = []
    for st, c in zip(starts, kc):
        if not bounds or bounds[-1][1] != c:
            bounds.append((st, c))
    segs = [(st, bounds[i + 1][0] if i + 1 < len(bounds) else len(items), c)
            for i, (st, c) in enumerate(bounds)]

    def fit(chunk: list[MissionItem], cyc: list[int]) -> list[tuple[list[MissionItem],
                                                                   list[int]]]:
        if n is None or len(chunk) <= n:
            return [(chunk, cyc)]
        return [(p, cyc) for p in split_items(chunk, n)]

    if cycle is not None:
        sel = [sg for sg in segs if sg[2] == cycle]
        if not sel:
            return []
        st, en, c = sel[0]
        return fit(_speed_head(items, st) + items[st:en], [cycle])
    parts: list[tuple[list[MissionItem], list[int]]] = []
    i = 0
    while i < len(segs):
        st = segs[i][0]
        head = _speed_head(items, st)
        j = i
        while n is not None and j + 1 < len(segs) and len(head) + segs[j + 1][1] - st <= n:
            j += 1
        if n is None:
            j = len(segs) - 1
        parts += fit(head + items[st:segs[j][1]],
                     [c for _, _, c in segs[i:j + 1] if c is not None])
        i = j + 1
    return parts


# --------------------------------------------------------------------------------------------
# writers


def _home_geo(route: Route) -> Array:
    return to_geodetic(route.scenario, route.home, route.origin)


def _num(v: float, nd: int) -> str:
    return "nan" if not math.isfinite(v) else f"{v:.{nd}f}"


def qgc_wpl(route: Route, items: Sequence[MissionItem] | None = None) -> str:
    """QGC WPL 110 text: tab-separated, home on line 0 (frame 0, AMSL), then the items (or
    ``items``, a part of them: :func:`split_items`). A WPL file has no fence or rally
    points."""
    home = _home_geo(route)
    fmt = lambda *f: "\t".join(str(v) for v in f)  # noqa: E731
    rows = ["QGC WPL 110",
            fmt(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0, f"{home[0]:.8f}",
                f"{home[1]:.8f}", f"{home[2]:.3f}", 1)]
    for i, it in enumerate(route.items if items is None else items, start=1):
        p = it.params
        rows.append(fmt(i, 0, it.frame, it.command, *(_num(v, 6) for v in p[:4]),
                        _num(p[4], 8), _num(p[5], 8), _num(p[6], 3), 1))
    return "\n".join(rows) + "\n"


def qgc_plan(route: Route, part: Sequence[MissionItem] | None = None) -> str:
    """QGroundControl ``.plan`` JSON (fileType Plan, version 1; mission version 2) with the
    vehicle type, the speeds and every item (or those of ``part``: :func:`split_items`) as a
    ``SimpleItem`` (NaN params as null); ``geoFence`` (version 2) holds the route's
    inclusion polygon, ``rallyPoints`` (version 2) its rally points, altitudes above home."""
    home = _home_geo(route)
    items = []
    for i, it in enumerate(route.items if part is None else part, start=1):
        p = [None if not math.isfinite(v) else round(float(v), 8 if k in (4, 5) else 6)
             for k, v in enumerate(it.params)]
        d: dict[str, Any] = {"type": "SimpleItem", "autoContinue": True, "command": it.command,
                             "doJumpId": i, "frame": it.frame, "params": p}
        if it.frame == MAV_FRAME_GLOBAL_RELATIVE_ALT:
            d.update(Altitude=p[6], AltitudeMode=1, AMSLAltAboveTerrain=None)
        items.append(d)
    veh = route.vehicle
    plan = {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "geoFence": {"circles": [], "version": 2,
                     "polygons": [{"version": 1, "inclusion": True,
                                   "polygon": [list(v) for v in route.fence]}]
                     if route.fence else []},
        "rallyPoints": {"points": [list(p) for p in route.rally], "version": 2},
        "mission": {"version": 2, "firmwareType": FIRMWARES[route.options.firmware],
                    "vehicleType": VEHICLE_TYPES[veh.kind],
                    "cruiseSpeed": veh.cruise_speed, "hoverSpeed": veh.cruise_speed,
                    "globalPlanAltitudeMode": 1,
                    "plannedHomePosition": [round(float(home[0]), 8), round(float(home[1]), 8),
                                            round(float(home[2]), 3)],
                    "items": items},
    }
    return json.dumps(plan, indent=2, allow_nan=False)


def geojson(route: Route) -> str:
    """A GeoJSON FeatureCollection: one LineString per route leg ``[lon, lat, alt]`` (the
    straight segments flown, altitudes metres AMSL) and a Point per fire. Never NaN."""
    sc = route.scenario
    feats = []
    for leg in route.legs:
        g = to_geodetic(sc, leg.waypoints, route.origin)
        feats.append({"type": "Feature",
                      "geometry": {"type": "LineString",
                                   "coordinates": [[round(float(p[1]), 9), round(float(p[0]), 9),
                                                    round(float(p[2]), 3)] for p in g]},
                      "properties": {"route": route.name, "leg": leg.name, "path": leg.kind,
                                     "waypoints": len(g), "clear": leg.clear,
                                     "min_slack": _finite(leg.report.min_slack),
                                     "altitude_datum": "metres above mean sea level"}})
    for f in sc.fires:
        g = to_geodetic(sc, f.position, route.origin)
        feats.append({"type": "Feature",
                      "geometry": {"type": "Point", "coordinates": [float(g[1]), float(g[0]),
                                                                    float(g[2])]},
                      "properties": {"fire": f.name,
                                     "altitude_datum": "metres above mean sea level"}})
    try:
        return json.dumps({"type": "FeatureCollection", "features": feats}, allow_nan=False)
    except ValueError as e:  # pragma: no cover - coordinates are validated finite above
        raise ExportError(f"geojson: {e}") from None


def _finite(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def samples_csv(route: Route) -> str:
    """CSV of the dense flown samples: leg, target, path, i, x, y, z, lat, lon, alt_m."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["leg", "target", "path", "i", "x", "y", "z", "lat", "lon", "alt_m"])
    k = 0
    for leg in route.legs:
        if leg.kind in ("rtl", "land"):
            continue
        k += 1
        g = to_geodetic(route.scenario, leg.dense, route.origin)
        for i, (p, q) in enumerate(zip(leg.dense, g)):
            w.writerow([k, leg.name, leg.kind, i, f"{p[0]:.6f}", f"{p[1]:.6f}", f"{p[2]:.6f}",
                        f"{q[0]:.9f}", f"{q[1]:.9f}", f"{q[2]:.3f}"])
    return buf.getvalue()


WRITERS = {"qgc-wpl": qgc_wpl, "plan": qgc_plan, "geojson": geojson, "csv": samples_csv}
#: The formats that are missions (an autopilot's item limit and the .params apply).
MISSION_FORMATS = ("qgc-wpl", "plan")


def render(route: Route, fmt: str, part: Sequence[MissionItem] | None = None) -> str:
    """The text of ``route`` in ``fmt`` (one of :data:`FORMATS`); of ``part`` of its items
    for a mission format."""
    if fmt not in WRITERS:
        raise ExportError(f"format: unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    if part is not None and fmt in MISSION_FORMATS:
        return WRITERS[fmt](route, part)
    return WRITERS[fmt](route)


def params_file(route: Route) -> str | None:
    """The QGroundControl ``.params`` text of ``route`` (battery failsafe and fence,
    :func:`swarm.exports.autopilot.failsafe_params`), None for the ``generic`` firmware."""
    return autopilot.params_text(route) if autopilot.failsafe_params(route) else None


def export_mission(mission: Any, fmt: str, tolerance: float = 0.25,
                   origin: Sequence[float] | str | None = None,
                   options: ExportOptions | None = None) -> tuple[str, Route]:
    """The text of ``mission`` (a ``mission.json`` object) in ``fmt`` and its route.

    Raises :class:`ExportError` / :class:`swarm.strategy.missionfile.MissionFormatError` for bad
    input; a route that is not clear is still returned (``route.feasible`` False) for the caller to
    refuse or, explicitly, write."""
    if fmt not in WRITERS:
        raise ExportError(f"format: unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    opts = options or ExportOptions(tolerance=tolerance)
    route = mission_route(mission, opts, origin)
    return render(route, fmt), route


def fleet_manifest(routes: Sequence[Route], files: Sequence[str], fmt: str,
                   mission_file: str = "") -> dict[str, Any]:
    """The fleet manifest (``fleet.json``): per route its file, UAV, fire, departure and
    arrival (s from the common start), items, clearance verdict and reserve."""
    out = []
    for r, f in zip(routes, files):
        out.append({"name": r.name, "file": f, "uav": r.info.get("uav"),
                    "fire": r.info.get("fire"), "depart": r.delay,
                    "arrive": r.info.get("arrive"), "items": len(r.items),
                    "waypoints": int(sum(it.command in NAV_COMMANDS for it in r.items)),
                    "clear": r.feasible, "reserve_m": round(r.reserve, 4),
                    "return_altitude_m": r.return_alt_m,
                    "home": [float(v) for v in _home_geo(r)]})
    r0 = routes[0]
    for entry, r in zip(out, routes):
        entry.update(fence_max_alt_m=r.fence_alt_m, rally_points=len(r.rally),
                     alt_frame=r.options.alt_frame)
    return {"fileType": "fireswarm-fleet", "version": 1, "mission": mission_file,
            "format": fmt, "origin": list(r0.origin),
            "start": "start every file at the same moment (t = 0, the locator's take-off); "
                     "each member waits on the ground for its 'depart' seconds "
                     "(MAV_CMD_NAV_DELAY) before it takes off",
            "end": r0.options.end, "loiter_s": r0.options.loiter,
            "accept_radius_m": r0.accept_radius, "routes": out}


def check_cycle(cycle: Any, m: Any) -> int | None:
    """``--cycle`` (None: the whole horizon) checked against the mission ``m``: a whole
    number naming one of its ``cycles`` (0 = the first) in which some UAV flies;
    ExportError naming the option and the value otherwise."""
    if cycle is None:
        return None
    n = len(m.cycles)
    if not n:
        raise ExportError(f"--cycle: the mission has no replanning cycles (mission.json "
                          f"'cycles', written by fireswarm monitor), got {cycle!r}")
    if isinstance(cycle, bool) or not isinstance(cycle, int) or not 0 <= cycle < n:
        raise ExportError(f"--cycle: need a cycle of the mission, 0 to {n - 1}, got "
                          f"{cycle!r}")
    if not m.cycles[cycle]["flights"]:
        busy = [k for k, c in enumerate(m.cycles) if c["flights"]]
        raise ExportError(f"--cycle: no UAV flies in cycle {cycle} (t = "
                          f"{m.cycles[cycle]['time']:g} s); cycles with flights: "
                          f"{', '.join(map(str, busy)) or 'none'}, got {cycle!r}")
    return cycle


def export_fleet(mission: Any, fmt: str, options: ExportOptions | None = None,
                 origin: Sequence[float] | str | None = None, mission_file: str = "",
                 base_dir: Any = None, cycle: int | None = None
                 ) -> tuple[dict[str, str], list[Route]]:
    """Texts of every route of the fleet (``{file name: text}``, the manifest
    ``fleet.json`` last) and the routes.

    A monitored mission (``cycles``) is exported over its whole horizon, each UAV's route
    split by cycle where it exceeds ``--max-items`` (:func:`cycle_parts`); with ``cycle``
    K, only the flights of cycle K (files ``uavNN.cycleKK.<ext>``), flown from the air."""
    if fmt not in WRITERS:
        raise ExportError(f"format: unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    name = FilePath(mission_file).name if mission_file else "mission.json"
    opts = options or ExportOptions()
    routes = fleet_routes(mission, opts, origin, name, base_dir, cycle)
    if cycle is not None:  # the UAVs that fly in the cycle
        routes = [r for r in routes if cycle in (r.info.get("leg_cycles") or ())]
    files: dict[str, str] = {}
    firsts, chains, params, counts, covers = [], [], [], [], []
    wps = []
    tag = "" if cycle is None else f".cycle{cycle:02d}"
    for r in routes:
        n = opts.max_items if fmt in MISSION_FORMATS else None
        parts = cycle_parts(r, n, cycle)
        if fmt not in MISSION_FORMATS:  # a map or the samples: the route whole
            parts = [(list(r.items), parts[0][1] if parts else [])]
        names = ([f"{r.name}{tag}{SUFFIX[fmt]}"] if len(parts) == 1 else
                 [f"{r.name}{tag}.part{k}{SUFFIX[fmt]}" for k in range(1, len(parts) + 1)])
        whole = cycle is None and len(parts) == 1
        for fname, (part, _) in zip(names, parts):
            files[fname] = render(r, fmt, None if whole else part)
        firsts.append(names[0])
        chains.append(names)
        counts.append(sum(len(p) for p, _ in parts))
        wps.append(int(sum(it.command in NAV_COMMANDS for p, _ in parts for it in p)))
        covers.append([c for _, cyc in parts for c in cyc])
        ptext = params_file(r) if fmt in MISSION_FORMATS else None
        if ptext is not None:
            files[f"{r.name}{tag}.params"] = ptext
        params.append(None if ptext is None else f"{r.name}{tag}.params")
    man = fleet_manifest(routes, firsts, fmt, mission_file)
    for entry, r, names, pname, k, w, cyc in zip(man["routes"], routes, chains, params,
                                                 counts, wps, covers):
        if len(names) > 1:
            entry["parts"] = names
        if pname is not None:  # its battery failsafe and fence, beside it
            entry["params"] = pname
        if r.info.get("leg_cycles") and any(c is not None for c in r.info["leg_cycles"]):
            entry["cycles"] = sorted(set(cyc))
        if cycle is not None:  # this cycle's flight only
            f = r.info["flights"][cycle]
            entry.update(cycle=cycle, depart=f.depart, arrive=f.arrive, fire=f.fire or None,
                         items=k, waypoints=w)
        elif len(names) > 1:
            entry["part_cycles"] = [c for _, c in cycle_parts(
                r, opts.max_items if fmt in MISSION_FORMATS else None)]
    if any(len(c) > 1 for c in chains):
        man["parts"] = ("a route in parts: upload part k + 1 when the vehicle reaches the last "
                        "waypoint of part k, where it holds (the end of a mission); part k + 1 "
                        "starts with the speed and flies on from there")
    if cycle is not None:
        man["cycle"] = {"index": cycle, "time": routes[0].info["cycle_times"][cycle]}
        man["start"] = ("the flights of one replanning cycle: each UAV is in the air, holding "
                        "on its station; start its file at its 'depart' (s of mission time, "
                        "from the locator's take-off); it flies on from where it holds")
    files["fleet.json"] = json.dumps(man, indent=1, allow_nan=False) + "\n"
    return files, routes

