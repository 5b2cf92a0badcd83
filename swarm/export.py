"""Missions out to flight software: thinned waypoints in QGC WPL, QGroundControl .plan,
GeoJSON and CSV.

Local scenario coordinates (x east, y north, z up, in the scenario's units) become
geodetic WGS84 through the scenario's ``[geo] origin = [lat, lon, alt]`` and ``scale``
(metres per unit), with pymap3d's ENU -> geodetic conversion (exact on the ellipsoid, not a
flat-earth approximation). The origin's altitude is taken as metres above mean sea level.

The dense path of each leg (thousands of samples) is thinned to a few tens of waypoints
with a 3-D Ramer-Douglas-Peucker pass within ``tolerance`` (scenario units). The thinned
polyline is what a ground station flies straight between waypoints, so it is checked
against the terrain (:func:`trajopt.check_samples`, densified at the check's spacing); if
it is not clear, the tolerance is halved and the thinning repeated, a bounded number of
times. The :class:`ExportedRoute` says what tolerance was used and whether the check passed.

Altitudes: QGC WPL and .plan items use ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` (frame 3),
altitude in metres above the home position (the mission's start), which is how
QGroundControl plans by default and needs no geoid; home (item 0 of a WPL file) is in
``MAV_FRAME_GLOBAL`` (frame 0) at the origin-referenced AMSL altitude. GeoJSON carries
``[lon, lat, alt]`` with the altitude in metres above mean sea level (stated in each
feature's ``properties.altitude_datum``). CSV holds the dense local samples and their
geodetic coordinates.
"""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt import FeasibilityReport, check_samples
from trajopt.constraints import CHECK_SPACING

from .scenario import Scenario, load_scenario

__all__ = [
    "ExportedRoute",
    "FORMATS",
    "MAV_CMD_NAV_WAYPOINT",
    "MAV_FRAME_GLOBAL",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT",
    "rdp",
    "route_from_mission",
    "to_geodetic",
    "thin_leg",
    "export_mission",
]

Array = NDArray[np.float64]

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3
FORMATS = ("qgc-wpl", "plan", "geojson", "csv")


class ExportError(ValueError):
    """A mission that cannot be exported (the message says why)."""


def rdp(points: ArrayLike, tolerance: float) -> NDArray[np.intp]:
    """Ramer-Douglas-Peucker in 3-D: indices of ``points (K, 3)`` kept so that every dropped
    point lies within ``tolerance`` of the segment between the kept points around it.

    Iterative (no recursion limit); the first and last points are always kept.
    """
    p = np.asarray(points, float)
    n = len(p)
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = p[i], p[j]
        seg = b - a
        L2 = float(seg @ seg)
        q = p[i + 1 : j] - a
        if L2 == 0.0:
            d = np.linalg.norm(q, axis=1)
        else:
            t = np.clip(q @ seg / L2, 0.0, 1.0)
            d = np.linalg.norm(q - t[:, None] * seg, axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    return np.nonzero(keep)[0]


def _densify(poly: Array, spacing: float) -> Array:
    """Points along a polyline ``(K, 3)`` at most ``spacing`` apart (the flown route)."""
    out = [poly[:1]]
    for a, b in zip(poly[:-1], poly[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing)))
        t = np.linspace(0.0, 1.0, n + 1)[1:, None]
        out.append(a + t * (b - a))
    return np.vstack(out)


@dataclass(frozen=True)
class ThinnedLeg:
    """One leg's waypoints after thinning: ``waypoints (W, 3)`` local, the ``tolerance``
    finally used, and the dense check of the straight-segment route between them."""

    target: str
    waypoints: Array
    tolerance: float
    report: FeasibilityReport


def thin_leg(scenario: Scenario, samples: ArrayLike, tolerance: float = 0.25,
             target: str = "", max_halvings: int = 6) -> ThinnedLeg:
    """Thin one leg's dense ``samples (K, 3)`` and check the straight-segment route."""
    s = np.asarray(samples, float)
    tol = float(tolerance)
    if not tol > 0:
        raise ExportError(f"tolerance: must be a positive number, got {tolerance}")
    for _ in range(max_halvings + 1):
        wp = s[rdp(s, tol)]
        rep = check_samples(scenario.environment, _densify(wp, CHECK_SPACING), s[0], s[-1])
        if rep.feasible:
            break
        tol /= 2.0
    return ThinnedLeg(target, wp, tol, rep)


def to_geodetic(scenario: Scenario, points: ArrayLike,
                origin: Sequence[float] | None = None) -> Array:
    """Local ``points (..., 3)`` -> ``(..., 3)`` of (latitude deg, longitude deg, alt m AMSL).

    Through the scenario's :class:`trajopt.geo.LocalFrame` (pyproj): a DEM's own frame (its
    origin fixed; an ``origin`` that differs is refused), else the east-north-up frame of
    ``origin`` or of the scenario's ``[geo] origin``."""
    from trajopt.geo import GeoError

    from .georef import scenario_frame

    try:
        frame = scenario_frame(scenario, origin)
    except GeoError as e:
        raise ExportError(str(e)) from None
    if frame is None:
        raise ExportError(
            f"scenario {scenario.name!r} has no [geo] origin: add `[geo] origin = [lat, lon, "
            "alt]` to it or pass --origin LAT,LON,ALT")
    return frame.to_latlon(np.asarray(points, float) * scenario.scale)


@dataclass(frozen=True)
class ExportedRoute:
    """The route handed to a ground station: the thinned legs, the home point and origin."""

    scenario: Scenario
    legs: tuple[ThinnedLeg, ...]
    dense: tuple[Array, ...]
    origin: tuple[float, float, float]

    @property
    def feasible(self) -> bool:
        return all(leg.report.feasible for leg in self.legs)

    @property
    def home(self) -> Array:
        return np.asarray(self.scenario.start, float)

    def waypoints(self) -> tuple[Array, list[str]]:
        """All waypoints after home, in order ``(W, 3)`` local, and what each one is
        (``"F2"`` where a leg arrives, ``""`` between)."""
        pts, tags = [], []
        for leg in self.legs:
            pts.append(leg.waypoints[1:])
            tags += [""] * (len(leg.waypoints) - 2) + [leg.target]
        return np.vstack(pts), tags


def _flown_samples(leg: Mapping[str, Any]) -> list:
    r = leg.get("refined")
    if r and r.get("feasible") and r.get("samples"):
        return r["samples"]
    return leg["pso"]["samples"]


def route_from_mission(mission: Mapping[str, Any], tolerance: float = 0.25,
                       origin: Sequence[float] | None = None) -> ExportedRoute:
    """Thin every leg of a ``mission.json`` dict (its flown path: refined when that passed
    the check, else the PSO path)."""
    try:
        sc = load_scenario(mission["scenario"])
        legs_d = mission["legs"]
    except (KeyError, TypeError) as e:
        raise ExportError(f"mission: not a fireswarm mission.json (missing {e})") from None
    o = tuple(origin) if origin is not None else sc.geo_origin
    if o is None:
        to_geodetic(sc, np.zeros(3))  # raises the clear message
    dense = tuple(np.asarray(_flown_samples(leg), float) for leg in legs_d)
    legs = tuple(thin_leg(sc, s, tolerance, leg.get("target", "")) for s, leg in
                 zip(dense, legs_d))
    return ExportedRoute(sc, legs, dense, tuple(map(float, o)))


def _rel_alt(route: ExportedRoute, pts: Array) -> Array:
    return (pts[:, 2] - route.home[2]) * route.scenario.scale


def qgc_wpl(route: ExportedRoute) -> str:
    """QGC WPL 110 text: tab-separated, home on line 0 (frame 0, AMSL), then one
    MAV_CMD_NAV_WAYPOINT (16) per waypoint in MAV_FRAME_GLOBAL_RELATIVE_ALT (3)."""
    pts, _ = route.waypoints()
    geo = to_geodetic(route.scenario, pts, route.origin)
    home = to_geodetic(route.scenario, route.home, route.origin)
    rel = _rel_alt(route, pts)
    rows = ["QGC WPL 110"]
    fmt = lambda *f: "\t".join(str(v) for v in f)  # noqa: E731
    rows.append(fmt(0, 1, MAV_FRAME_GLOBAL, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0,
                    f"{home[0]:.8f}", f"{home[1]:.8f}", f"{home[2]:.3f}", 1))
    for i, (g, a) in enumerate(zip(geo, rel), start=1):
        rows.append(fmt(i, 0, MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0,
                        f"{g[0]:.8f}", f"{g[1]:.8f}", f"{a:.3f}", 1))
    return "\n".join(rows) + "\n"


def qgc_plan(route: ExportedRoute) -> str:
    """QGroundControl ``.plan`` JSON: mission items as ``SimpleItem`` waypoints (command 16,
    frame 3, relative altitude), ``plannedHomePosition`` [lat, lon, AMSL alt]."""
    pts, _ = route.waypoints()
    geo = to_geodetic(route.scenario, pts, route.origin)
    home = to_geodetic(route.scenario, route.home, route.origin)
    rel = _rel_alt(route, pts)
    items = [{
        "type": "SimpleItem", "autoContinue": True, "command": MAV_CMD_NAV_WAYPOINT,
        "doJumpId": i, "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
        "params": [0, 0, 0, None, round(float(g[0]), 8), round(float(g[1]), 8),
                   round(float(a), 3)],
        "Altitude": round(float(a), 3), "AltitudeMode": 1, "AMSLAltAboveTerrain": None,
    } for i, (g, a) in enumerate(zip(geo, rel), start=1)]
    plan = {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15,
                    "hoverSpeed": 5, "globalPlanAltitudeMode": 1,
                    "plannedHomePosition": [round(float(v), 8) for v in home],
                    "items": items},
    }
    return json.dumps(plan, indent=2)


def geojson(route: ExportedRoute) -> str:
    """A GeoJSON FeatureCollection: one LineString per leg ``[lon, lat, alt]`` (thinned),
    and a Point per fire, altitudes in metres above mean sea level."""
    feats = []
    for leg in route.legs:
        g = to_geodetic(route.scenario, leg.waypoints, route.origin)
        feats.append({"type": "Feature",
                      "geometry": {"type": "LineString",
                                   "coordinates": [[round(float(p[1]), 9), round(float(p[0]), 9),
                                                    round(float(p[2]), 3)] for p in g]},
                      "properties": {"target": leg.target, "waypoints": len(g),
                                     "tolerance": leg.tolerance, "clear": leg.report.feasible,
                                     "altitude_datum": "metres above mean sea level"}})
    for f in route.scenario.fires:
        g = to_geodetic(route.scenario, f.position, route.origin)
        feats.append({"type": "Feature",
                      "geometry": {"type": "Point", "coordinates": [float(g[1]), float(g[0]),
                                                                    float(g[2])]},
                      "properties": {"fire": f.name,
                                     "altitude_datum": "metres above mean sea level"}})
    return json.dumps({"type": "FeatureCollection", "features": feats})


def samples_csv(route: ExportedRoute) -> str:
    """CSV of the dense samples: leg, target, i, x, y, z (local), lat, lon, alt (AMSL)."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["leg", "target", "i", "x", "y", "z", "lat", "lon", "alt_m"])
    for k, (leg, s) in enumerate(zip(route.legs, route.dense), start=1):
        g = to_geodetic(route.scenario, s, route.origin)
        for i, (p, q) in enumerate(zip(s, g)):
            w.writerow([k, leg.target, i, f"{p[0]:.6f}", f"{p[1]:.6f}", f"{p[2]:.6f}",
                        f"{q[0]:.9f}", f"{q[1]:.9f}", f"{q[2]:.3f}"])
    return buf.getvalue()


WRITERS = {"qgc-wpl": qgc_wpl, "plan": qgc_plan, "geojson": geojson, "csv": samples_csv}
SUFFIX = {"qgc-wpl": ".waypoints", "plan": ".plan", "geojson": ".geojson", "csv": ".csv"}


def export_mission(mission: Mapping[str, Any], fmt: str, tolerance: float = 0.25,
                   origin: Sequence[float] | None = None) -> tuple[str, ExportedRoute]:
    """The text of ``mission`` in format ``fmt`` (one of :data:`FORMATS`) and its route."""
    if fmt not in WRITERS:
        raise ExportError(f"format: unknown format {fmt!r} (choose from {', '.join(FORMATS)})")
    route = route_from_mission(mission, tolerance, origin)
    return WRITERS[fmt](route), route
