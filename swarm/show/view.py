"""The mission in a browser: one self-contained HTML file with an interactive 3-D scene and,
for georeferenced missions, a lat/lon map (plotly; its JavaScript is inlined, so the file
opens offline).

Built from a ``mission.json`` dict alone (docs/view.md), read through the same versioned
reader as the export (:func:`swarm.strategy.missionfile.mission_from_dict`: an unknown schema or a
field of the wrong type is refused in one line, never drawn as far as it goes), with the
optional keys of format 2 drawn when the mission carries them:

* the terrain surface (the analytic Eq. 1 on a grid, or the DEM's own cells draped with a
  colour scale), with a stated vertical exaggeration on a DEM;
* the fires, sized by F_contrl (Eq. 16), the start and the fleet's bases
  (``scenario.fleet.base``);
* every leg's PSO and refined path, one legend group per leg (click to hide);
  hover gives leg, length, clearance and, when the leg carries a ``trajectory``, time and
  speed along it;
* with a ``dispatch`` list (or timed legs), every UAV's track and its position animated
  over mission time: a slider and a play button (plotly frames);
* with a georeference (``geo.origin`` in the mission or its scenario), a second tab: the
  route in latitude/longitude over the DEM's hillshade (computed here, no tiles; local
  points go through :func:`swarm.exports.export.to_geodetic`), and optionally a web tile layer
  (``tiles=URL``) behind a button, fetched only when pressed (and shown only online).
"""

from __future__ import annotations

import base64
import html
import io
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from trajopt import Workspace
from trajopt.base.errors import InputError
from trajopt.terrains.terrain import is_dem

from .figures import (
    CMAP,
    DEM_CMAP,
    LengthUnit,
    hillshade,
    leg_colours,
    length_unit,
    vertical_exaggeration,
)

__all__ = [
    "ViewError",
    "MAX_EXAGGERATION",
    "check_exaggeration",
    "MAX_TRACE_POINTS",
    "load_mission",
    "scene_figure",
    "map_figure",
    "view_html",
    "write_view",
]

log = logging.getLogger(__name__)

#: Points kept per path trace (dense samples are thinned evenly, the ends kept).
MAX_TRACE_POINTS = 1500
#: Frames of the time animation.
FRAMES = 120
#: Grid of the analytic surface, and the most DEM cells a side drawn.
SURFACE_GRID = 121
DEM_CELLS = 220


class ViewError(InputError):
    """A mission that cannot be viewed (the message names what is missing)."""


#: Largest vertical exaggeration accepted (a flat DEM's relief needs tens at most).
MAX_EXAGGERATION = 1000.0


def check_exaggeration(x: float | None, key: str = "--exaggeration") -> float | None:
    """``x`` (None: the default) checked: a finite number in (0, :data:`MAX_EXAGGERATION`];
    :class:`ViewError` naming ``key`` otherwise."""
    if x is None:
        return None
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not (
            0 < x <= MAX_EXAGGERATION):
        raise ViewError(f"{key}: need a number in (0, {MAX_EXAGGERATION:g}], got {x!r}")
    return float(x)


# --------------------------------------------------------------------------------------------
# reading a mission.json: through the versioned reader of swarm.strategy.missionfile


@dataclass
class _Scene:
    """What the view draws: the mission as the versioned reader validated it (``mission``, a
    :class:`swarm.strategy.missionfile.MissionResult` whose legs hold the stored paths and verdicts)
    and the display-only extras of the file (the fires table, the stated length)."""

    mission: Any
    fires: list[dict[str, Any]]
    bases: list[np.ndarray]
    geo_origin: tuple[float, float, float] | None
    crs: str | None
    colours: list[str] = field(default_factory=list)
    #: per leg, which path is flown, "clear" judged again against the scenario's terrain
    #: (:meth:`swarm.planning.legs.Leg.flown_path`, the reader's rule, as the export does), never
    #: by the verdict stored in the file
    flown: tuple[str, ...] = ()

    @property
    def scenario(self) -> Any:
        return self.mission.scenario

    @property
    def name(self) -> str:
        return self.scenario.name

    @property
    def units(self) -> str:
        return self.scenario.units

    @property
    def scale(self) -> float:
        return self.scenario.scale

    @property
    def terrain(self) -> Any:
        return self.scenario.terrain

    @property
    def workspace(self) -> Workspace:
        return self.scenario.workspace

    @property
    def start(self) -> np.ndarray:
        return np.asarray(self.scenario.start, float)

    @property
    def legs(self) -> tuple[Any, ...]:
        return self.mission.legs

    @property
    def dispatch(self) -> tuple[Any, ...]:
        return self.mission.flights

    @property
    def refine(self) -> str:
        return self.mission.refine

    @property
    def cycles(self) -> tuple[dict[str, Any], ...]:
        """``fireswarm monitor``'s replanning cycles as the reader kept them (none before
        schema 3)."""
        return self.mission.cycles

    @property
    def perimeter_fires(self) -> list[str]:
        """The fires with a stored perimeter in some cycle, in the scenario's order."""
        have = {n for c in self.cycles for n in c["perimeters"]}
        return [f["name"] for f in self.fires if f["name"] in have]

    @property
    def dem(self) -> bool:
        return is_dem(self.terrain)

    def fire_colour(self, name: str) -> str:
        for i, leg in enumerate(self.legs):
            if leg.target == name:
                return self.colours[i]
        return "#444444"


def load_mission(path: str | FilePath) -> dict[str, Any]:
    """The JSON object of a ``mission.json`` file, read within bounds
    (:func:`swarm.strategy.missionfile.read_mission_file`); validated when the view is built."""
    from ..strategy.missionfile import read_mission_file

    return read_mission_file(path)


def _fire_rows(mission: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """``mission.json``'s ``fires`` table by fire name, the numbers the view shows (A_f, S_f,
    F_contrl, UAV counts); entries or values of another type are left out (display only)."""
    rows: dict[str, dict[str, Any]] = {}
    table = mission.get("fires")
    for r in table if isinstance(table, list) else []:
        if not isinstance(r, Mapping) or not isinstance(r.get("name"), str):
            continue
        row = {k: float(r[k]) for k in ("area", "severity", "control")
               if isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)
               and math.isfinite(r[k])}
        u = r.get("uavs")
        if isinstance(u, Mapping):
            row["uavs"] = {k: int(v) for k, v in u.items() if k in ("proportional", "milp")
                           and isinstance(v, int) and not isinstance(v, bool)}
        rows[r["name"]] = row
    return rows


def _scene(mission: Mapping[str, Any], base_dir: str | FilePath | None = None,
           source: str = "mission.json") -> _Scene:
    """The scene of a ``mission.json`` object, read by the same versioned reader as the
    export (:func:`swarm.strategy.missionfile.mission_from_dict`): an unknown ``schema``, a field of
    the wrong type or a leg that is not one route is refused in one line
    (:class:`swarm.strategy.missionfile.MissionFormatError`)."""
    from ..strategy.missionfile import mission_from_dict

    m = mission_from_dict(mission, source, base_dir)
    sc = m.scenario
    sd = mission["scenario"]
    rows = _fire_rows(mission)
    fires = [{"name": f.name, "position": np.asarray(f.position, float),
              "row": rows.get(f.name, {})} for f in sc.fires]
    given = isinstance(sd.get("fleet"), Mapping) and sd["fleet"].get("base")
    bases = [np.asarray(b, float) for b in sc.fleet.base] if given else []
    origin, frame = sc.geo_origin, sc.frame  # the mission's geo.origin is the scenario's now
    env = sc.environment
    return _Scene(m, fires, bases, None if origin is None else tuple(map(float, origin)),
                  None if frame is None else frame.crs, colours=leg_colours(len(m.legs)),
                  flown=tuple(leg.flown_path(env).kind for leg in m.legs))


def _thin(a: np.ndarray, n: int = MAX_TRACE_POINTS) -> np.ndarray:
    """Indices of at most ``n`` evenly spread rows of ``a``, first and last kept."""
    if len(a) <= n:
        return np.arange(len(a))
    return np.unique(np.round(np.linspace(0, len(a) - 1, n)).astype(int))


def _part(leg: Any, key: str) -> Any:
    """The leg's stored path ``key`` ("pso" or "refined"): a PathRecord, or None."""
    return leg.pso if key == "pso" else leg.refined


def _trajectory(tp: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray | None] | None:
    """``(t (K,), position (K, 3), velocity (K, 3) or None)`` of a stored timed path."""
    if tp is None:
        return None
    return np.asarray(tp.t, float), np.asarray(tp.position, float), (
        None if tp.velocity is None else np.asarray(tp.velocity, float))


def _speeds(t: np.ndarray, p: np.ndarray, v: np.ndarray | None, scale: float) -> np.ndarray:
    """Speed (m/s): |velocity| when given (SI), else finite differences of positions."""
    if v is not None:
        return np.linalg.norm(v, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.nan_to_num(np.linalg.norm(np.gradient(p * scale, t, axis=0), axis=1))


def _locator_track(s: _Scene) -> tuple[np.ndarray, np.ndarray] | None:
    """The locator's (t, position) on the mission clock, the dispatch tracks' clock (s from
    its take-off): each leg's stored trajectory, started at the leg's
    :attr:`swarm.strategy.missionfile.MissionResult.leg_starts` (the legs before it flown and the
    ``[fleet] assess_time`` hover at each fire they reached), so it holds still at a fire
    while the fire is assessed."""
    parts = [_trajectory(leg.trajectory) for leg in s.legs]
    if not parts or any(p is None for p in parts):
        return None
    ts, ps = [], []
    for (t, p, _), start in zip(parts, s.mission.leg_starts):
        ts.append(t - t[0] + start)  # a leg-local or a mission clock alike
        ps.append(p)
    return np.concatenate(ts), np.vstack(ps)


# --------------------------------------------------------------------------------------------
# the UAVs and the perimeters over mission time (the animation clock)


@dataclass(frozen=True)
class _Track:
    """One UAV on the animation clock: ``t (K,)`` mission time (s, increasing) and
    ``position (K, 3)`` (units), held at its first sample before and its last after;
    between two stored flights it holds where the first ended."""

    name: str
    t: np.ndarray
    position: np.ndarray
    colour: str
    group: str

    def at(self, t: float) -> np.ndarray:
        return np.array([np.interp(t, self.t, self.position[:, j]) for j in range(3)])


def _joined(parts: Sequence[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Stored flights ``[(t, position), ...]`` of one UAV as one track, in departure order; a
    flight cut short by a later one ends where the later one departs."""
    parts = sorted((p for p in parts if len(p[0])), key=lambda p: float(p[0][0]))
    ts, ps = [], []
    for t, p in parts:
        if ts:
            keep = ts[-1] < t[0]  # a later flight takes over from its departure
            ts[-1], ps[-1] = ts[-1][keep], ps[-1][keep]
        ts.append(np.asarray(t, float))
        ps.append(np.asarray(p, float))
    t, p = np.concatenate(ts), np.vstack(ps)
    # equal times (one flight ending where the next departs): keep the later sample
    last = np.append(np.diff(t) > 0, True)
    return t[last], p[last]


def _tracks(s: _Scene) -> list[_Track]:
    """Every timed UAV's track on the mission clock (s from the locator's take-off): the
    locator's legs (:func:`_locator_track`) and, in a ``fireswarm monitor`` mission, its
    flights of every cycle; each member's ``dispatch`` trajectory and its cycle flights
    (``cycles[k].flights[j].trajectory``), the stored samples as written."""
    cycle: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for c in s.cycles:
        for f in c["flights"]:
            if f.trajectory is not None:
                cycle.setdefault(f.uav, []).append(
                    (np.asarray(f.trajectory.t, float), np.asarray(f.trajectory.position, float)))
    out = []
    loc = _locator_track(s)
    if loc is not None or "locator" in cycle:
        t, p = _joined(([loc] if loc is not None else []) + cycle.get("locator", []))
        out.append(_Track("locator", t, p, "black", "locator"))
    for d in s.dispatch:
        tj = _trajectory(d.trajectory)
        t, p = _joined([(tj[0], tj[1])] + cycle.get(f"uav{d.uav}", []))
        out.append(_Track(f"UAV {d.uav}→{d.fire}", t, p, s.fire_colour(d.fire), "dispatch"))
    # the spares of a battery rotation: on their pads until their first cycle flight (a relief)
    sent = {f"uav{d.uav}" for d in s.dispatch}
    for u in sorted((u for u in cycle if u != "locator" and u not in sent),
                    key=lambda u: int(u[3:])):
        t, p = _joined(cycle[u])
        fire = next(f.fire for c in s.cycles for f in c["flights"] if f.uav == u)
        out.append(_Track(f"UAV {u[3:]}→{fire}", t, p, s.fire_colour(fire), "dispatch"))
    return out


def _clock(s: _Scene, tracks: Sequence[_Track]) -> np.ndarray:
    """The animation's :data:`FRAMES` times (mission time, s): from the first timed sample to
    the last, and over a monitored horizon to its end (``[spread] horizon``)."""
    if not tracks:
        return np.array([])
    t0 = min(float(tr.t[0]) for tr in tracks)
    t1 = max(float(tr.t[-1]) for tr in tracks)
    if s.cycles and s.scenario.spread is not None:
        t1 = max(t1, float(s.scenario.spread.horizon))
    return np.linspace(t0, t1, FRAMES) if t1 > t0 else np.array([t0])


def _cycle_time(s: _Scene, c: Mapping[str, Any]) -> float:
    """A cycle's mission time (s from the locator's take-off)."""
    if c.get("mission_time") is not None:
        return float(c["mission_time"])
    sp = s.scenario.spread
    return float(c["time"]) - (0.0 if sp is None else float(sp.start_time))


def _rings(s: _Scene, geom: Mapping[str, Any]) -> list[np.ndarray]:
    """The rings ``(K, 2)`` of a stored GeoJSON MultiPolygon in local scenario units
    (``[lon, lat]`` converted through the scenario's frame where georeferenced, else local
    metres), outer rings and holes alike, each closed."""
    out = []
    frame = s.scenario.frame
    for poly in geom["coordinates"]:
        for ring in poly:
            a = np.asarray(ring, float).reshape(-1, 2)
            if len(a) < 3:
                continue
            xy = a if frame is None else frame.from_latlon(a[:, 1], a[:, 0])[:, :2]
            out.append(xy / s.scale)
    return out


def _perimeter_states(s: _Scene) -> list[tuple[float, dict[str, Any]]]:
    """``[(mission time, {fire: GeoJSON MultiPolygon}), ...]`` of the stored cycles, in time
    order: the forecast perimeters each cycle assessed."""
    return [(_cycle_time(s, c), dict(c["perimeters"])) for c in s.cycles]


def _perimeters_at(states: Sequence[tuple[float, dict[str, Any]]], names: Sequence[str],
                   t: float) -> list[Mapping[str, Any] | None]:
    """Per fire of ``names``, its perimeter of the latest cycle at or before ``t`` (None
    before its first)."""
    out: list[Mapping[str, Any] | None] = [None] * len(names)
    for tc, per in states:
        if tc > t + 1e-6:
            break
        for i, n in enumerate(names):
            if n in per:
                out[i] = per[n]
    return out


def _draped(s: _Scene, rings: Sequence[np.ndarray]) -> np.ndarray:
    """Rings laid on the terrain for the 3-D scene: each edge cut into pieces of at most
    one terrain sample (a DEM cell, else 1/200 of the workspace), every point on the ground
    plus 1 % of the height range; rings separated by a NaN row."""
    import shapely

    t, ws = s.terrain, s.workspace
    step = float(abs(t.x[1] - t.x[0])) if is_dem(t) else 0.005 * float(
        max(ws.upper[0] - ws.lower[0], ws.upper[1] - ws.lower[1]))
    lift = 0.01 * float(ws.upper[2] - ws.lower[2])
    parts = []
    for r in rings:
        d = shapely.get_coordinates(shapely.segmentize(shapely.LineString(r), step))
        z = np.asarray(t.height(d[:, 0], d[:, 1]), float) + lift
        parts += [np.column_stack([d, z]), np.full((1, 3), np.nan)]
    return np.vstack(parts) if parts else np.empty((0, 3))


def _gaps(a: np.ndarray) -> list[Any]:
    """A column with NaN gaps as plotly wants them (None breaks the line)."""
    return [None if not math.isfinite(v) else float(v) for v in a]


def _n_moves(s: _Scene) -> int:
    return sum(1 for c in s.cycles for f in c["flights"] if f.trajectory is not None)


def _cycle_moves(s: _Scene, n: int = 200) -> np.ndarray | None:
    """Every cycle flight's stored samples (at most ``n`` each), flights separated by a NaN
    row, or None when there is none."""
    parts = []
    for c in s.cycles:
        for f in c["flights"]:
            if f.trajectory is not None:
                p = np.asarray(f.trajectory.position, float)
                parts += [p[_thin(p, n)], np.full((1, 3), np.nan)]
    return np.vstack(parts) if parts else None


def _time_controls(times: np.ndarray, y: float = 0.04, x: float = 0.12
                   ) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """The animation's slider (one step per frame, named by its mission time) and its play /
    pause buttons: the same clock on every tab."""
    anim = dict(mode="immediate", frame=dict(duration=0, redraw=True),
                transition=dict(duration=0))
    sliders = [dict(  # the step labels crowd: hidden, the current time is shown above
        active=0, x=x, y=y, len=0.94 - x, pad=dict(t=0), ticklen=3, minorticklen=0,
        font=dict(color="rgba(0,0,0,0)", size=8),
        currentvalue=dict(prefix="mission time ", suffix=" s", xanchor="left",
                          font=dict(color="#222", size=13)),
        steps=[dict(method="animate", label=f"{t:.0f}", args=[[f"{t:.1f}"], anim])
               for t in times])]
    menus = [dict(type="buttons", direction="left", x=0.0, y=y, xanchor="left",
                  yanchor="top", pad=dict(t=10, r=10), showactive=False, buttons=[
                      dict(label="▶ play", method="animate", args=[None, dict(
                          frame=dict(duration=60, redraw=True), fromcurrent=True,
                          transition=dict(duration=0))]),
                      dict(label="❚❚ pause", method="animate", args=[[None], anim])])]
    return sliders, menus


PERIMETER_LINE = "#ff3300"
PERIMETER_FILL = "rgba(255, 80, 0, 0.35)"


# --------------------------------------------------------------------------------------------
# the 3-D scene


def _units(s: _Scene) -> tuple[LengthUnit, LengthUnit]:
    ws = s.workspace
    ext = float(max(ws.upper[0] - ws.lower[0], ws.upper[1] - ws.lower[1]))
    return length_unit(s.units, s.scale, ext), length_unit(s.units, s.scale, km=False)


def _surface_grid(s: _Scene, box: tuple[float, float, float, float] | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The terrain drawn: the DEM's cells (at most :data:`DEM_CELLS` a side) or Eq. 1 on a
    grid, over the workspace or over ``box`` (x0, x1, y0, y1) only."""
    ws, t = s.workspace, s.terrain
    x0, x1, y0, y1 = box or (ws.lower[0], ws.upper[0], ws.lower[1], ws.upper[1])
    if is_dem(t):
        ix = np.flatnonzero((t.x >= x0) & (t.x <= x1))
        iy = np.flatnonzero((t.y >= y0) & (t.y <= y1))
        ix = np.arange(max(ix[0] - 1, 0), min(ix[-1] + 2, len(t.x)))
        iy = np.arange(max(iy[0] - 1, 0), min(iy[-1] + 2, len(t.y)))
        kx = max(1, math.ceil(len(ix) / DEM_CELLS))
        ky = max(1, math.ceil(len(iy) / DEM_CELLS))
        ix, iy = ix[::kx], iy[::ky]
        return t.x[ix], t.y[iy], t.heights[np.ix_(iy, ix)]
    x = np.linspace(x0, x1, SURFACE_GRID)
    y = np.linspace(y0, y1, SURFACE_GRID)
    return x, y, t.height(*np.meshgrid(x, y))


def _focus(s: _Scene) -> tuple[float, float, float, float] | None:
    """Where a monitored horizon happens, (x0, x1, y0, y1) in units: the fires, every cycle's
    perimeters and the cycle flights, grown by a quarter of its size (at least 300 m) on
    each side, within the workspace; None for a mission without cycles (the whole
    workspace is drawn). The 3-D scene and the map open on it."""
    if not s.cycles:
        return None
    pts = [np.array([f["position"][:2] for f in s.fires])]
    for c in s.cycles:
        for g in c["perimeters"].values():
            pts += _rings(s, g)
        for f in c["flights"]:
            if f.trajectory is not None:
                pts.append(np.asarray(f.trajectory.position, float)[:, :2])
    a = np.vstack(pts)
    lo, hi = a.min(axis=0), a.max(axis=0)
    pad = np.maximum(0.25 * (hi - lo), 300.0 / s.scale)
    ws = s.workspace
    lo = np.maximum(lo - pad, np.asarray(ws.lower[:2], float))
    hi = np.minimum(hi + pad, np.asarray(ws.upper[:2], float))
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def _colourscale(name: str, n: int = 11) -> list[list[Any]]:
    """A matplotlib colour map as a plotly colour scale (the figures' and the view's agree)."""
    from matplotlib import colormaps
    from matplotlib.colors import to_hex

    cm = colormaps[name]
    return [[float(v), to_hex(cm(float(v)))] for v in np.linspace(0.0, 1.0, n)]


def _fire_sizes(fires: Sequence[Mapping[str, Any]]) -> list[float]:
    """Marker sizes (px) growing with sqrt(F_contrl); a fire not assessed gets the smallest."""
    c = [f["row"].get("control") for f in fires]
    vals = [float(v) for v in c if isinstance(v, (int, float)) and v > 0]
    top = max(vals) if vals else 1.0
    return [10.0 + 18.0 * math.sqrt(float(v) / top) if isinstance(v, (int, float)) and v > 0
            else 9.0 for v in c]


def _fmt(v: Any, nd: int = 2) -> str:
    """A number with thousands separators, ``-`` for a missing or non-finite one."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        return "-"
    return f"{f:,.{nd}f}" if math.isfinite(f) else "-"


def scene_figure(mission: Mapping[str, Any], exaggeration: float | None = None,
                 base_dir: str | FilePath | None = None) -> Any:
    """The interactive 3-D scene of ``mission`` (a mission.json dict) as a plotly Figure.

    Traces, in order: terrain surface; fires; start; bases (if the fleet has any); per leg
    its PSO path and refined path (if any); per dispatched UAV its track, and then one
    marker trace of every UAV's position at the animation time (if anything is timed).
    ``exaggeration`` overrides the vertical exaggeration (default: 1 on analytic terrain,
    :func:`swarm.show.figures.vertical_exaggeration` on a DEM), stated in the title.
    """
    check_exaggeration(exaggeration)
    return _scene_figure(_scene(mission, base_dir), mission, exaggeration)


def _scene_figure(s: _Scene, mission: Mapping[str, Any], exaggeration: float | None) -> Any:
    import plotly.graph_objects as go

    hu, vu = _units(s)
    ws = s.workspace
    disp = lambda p: (hu(p[:, 0]), hu(p[:, 1]), vu(p[:, 2]))  # noqa: E731
    traces = []
    # terrain
    box = _focus(s)
    bx0, bx1, by0, by1 = box or (ws.lower[0], ws.upper[0], ws.lower[1], ws.upper[1])
    gx, gy, gz = _surface_grid(s, box)
    traces.append(go.Surface(
        x=hu(gx), y=hu(gy), z=vu(gz), name="terrain",
        colorscale=_colourscale(DEM_CMAP if s.dem else CMAP), showscale=True,
        opacity=1.0 if s.dem else 0.92,
        colorbar=dict(title=dict(text=f"ground ({vu.label})"), len=0.6, x=1.0, y=0.35),
        hovertemplate=f"x %{{x:.1f}} {hu.label}<br>y %{{y:.1f}} {hu.label}<br>"
        f"ground %{{z:.1f}} {vu.label}<extra>terrain</extra>",
        lighting=dict(ambient=0.8, diffuse=0.55, roughness=0.9, specular=0.05),
        contours=dict(z=dict(show=True, usecolormap=True, width=1, project=dict(z=False)))
        if not s.dem else None))
    # fires, start, bases
    if s.fires:
        fp = np.array([f["position"] for f in s.fires])
        text = []
        for f in s.fires:
            r = f["row"]
            u = r.get("uavs") or {}
            text.append(
                f"<b>{html.escape(str(f['name']))}</b><br>A_f {_fmt(r.get('area'), 0)}<br>"
                f"S_f {_fmt(r.get('severity'), 0)}<br>F_contrl {_fmt(r.get('control'), 0)}"
                + (f"<br>UAVs {u.get('milp', u.get('proportional', '-'))}" if u else "")
                + ("" if r.get("control") is not None else "<br>(not assessed)"))
        traces.append(go.Scatter3d(
            x=hu(fp[:, 0]), y=hu(fp[:, 1]), z=vu(fp[:, 2]), mode="markers+text",
            name="fires (size: F_contrl)", text=[f["name"] for f in s.fires],
            textposition="top center", hovertext=text, hoverinfo="text",
            marker=dict(size=_fire_sizes(s.fires), color="red", symbol="diamond",
                        line=dict(color="black", width=1))))
    st = s.start
    traces.append(go.Scatter3d(
        x=[hu(st[0])], y=[hu(st[1])], z=[vu(st[2])], mode="markers", name="start",
        marker=dict(size=7, color="white", symbol="square", line=dict(color="black", width=2)),
        hovertemplate=f"start<br>{_fmt(hu(st[0]))}, {_fmt(hu(st[1]))} {hu.label}<br>"
        f"z {_fmt(vu(st[2]))} {vu.label}<extra></extra>"))
    if s.bases:
        b = np.array(s.bases)
        traces.append(go.Scatter3d(
            x=hu(b[:, 0]), y=hu(b[:, 1]), z=vu(b[:, 2]), mode="markers", name="bases",
            marker=dict(size=6, color="black", symbol="cross"),
            hovertemplate="base<br>%{x:.1f}, %{y:.1f}<extra></extra>"))
    # legs
    paths_z = []
    for i, leg in enumerate(s.legs):
        c = s.colours[i]
        label = f"P{i + 1} {leg.source}→{leg.target}"
        flown = s.flown[i]
        refined = leg.refined is not None  # else the PSO path is flown
        for key, dash, width in (("pso", "dash" if refined else "solid", 3 if refined else 5),
                                 ("refined", "solid", 6)):
            part = _part(leg, key)
            if part is None:
                continue
            p = np.asarray(part.samples, float)
            paths_z.append(p[:, 2])
            method = "PSO" if key == "pso" else str(part.method or s.refine)
            head = (f"<b>{label}</b> {method}{' (flown)' if key == flown else ''}<br>"
                    f"length {_fmt(hu(part.length))} {hu.label}<br>"
                    f"min clearance {_fmt(vu(part.min_clearance))} {vu.label}"
                    f"<br>clear {'yes' if part.feasible else 'NO'}")
            custom = None
            # the trajectory is of the path the writer timed (its stored verdicts)
            tj = _trajectory(leg.trajectory) if key == leg.flown else None
            if tj is not None:  # the flown path at its times: hover gives t and speed
                t, p, v = tj
                k = _thin(p)
                custom = np.column_stack([t[k], _speeds(t, p, v, s.scale)[k]])
                p = p[k]
                head += ("<br>t %{customdata[0]:.1f} s<br>speed %{customdata[1]:.1f} m/s")
            else:
                p = p[_thin(p)]
            x, y, z = disp(p)
            traces.append(go.Scatter3d(
                x=x, y=y, z=z, mode="lines", name=f"{label} {method}", legendgroup=f"leg{i}",
                line=dict(color=c, width=width, dash=dash), customdata=custom,
                hovertemplate=head + f"<br>x %{{x:.1f}}, y %{{y:.1f}} {hu.label}, "
                f"z %{{z:.1f}} {vu.label}<extra></extra>"))
    # timed tracks: the dispatched UAVs (and the locator when its legs are timed), with
    # their flights of every replanning cycle of a monitored horizon
    tracks = _tracks(s)
    for d in s.dispatch:
        p = np.asarray(d.trajectory.position, float)
        x, y, z = disp(p[_thin(p, 400)])
        traces.append(go.Scatter3d(
            x=x, y=y, z=z, mode="lines", name=f"dispatch tracks ({len(s.dispatch)} UAVs)",
            legendgroup="dispatch", showlegend=not any(
                getattr(tr, "legendgroup", None) == "dispatch" for tr in traces),
            line=dict(color=s.fire_colour(d.fire), width=2, dash="dot"),
            hovertemplate=f"<b>UAV {d.uav}</b> → {html.escape(str(d.fire))}<br>depart "
            f"{_fmt(d.depart, 1)} s, arrive {_fmt(d.arrive, 1)} s<extra></extra>"))
    moves = _cycle_moves(s)
    if moves is not None:
        x, y, z = disp(moves)
        traces.append(go.Scatter3d(
            x=_gaps(x), y=_gaps(y), z=_gaps(z), mode="lines", connectgaps=False,
            name=f"cycle flights ({_n_moves(s)})", line=dict(color="#555555", width=2),
            hoverinfo="skip", visible="legendonly"))
    frames, sliders, menus = [], [], []
    times = _clock(s, tracks)
    if tracks:
        states, pnames = _perimeter_states(s), s.perimeter_fires
        drape: dict[int, np.ndarray] = {}  # one draped outline per stored perimeter

        def outline(g: Mapping[str, Any] | None) -> tuple[list[Any], ...]:
            if g is None:
                return [], [], []
            if id(g) not in drape:
                drape[id(g)] = _draped(s, _rings(s, g))
            return tuple(_gaps(a) for a in disp(drape[id(g)]))

        per_index = len(traces)
        for i, (name, g) in enumerate(zip(pnames, _perimeters_at(states, pnames, times[0]))):
            x, y, z = outline(g)
            traces.append(go.Scatter3d(
                x=x, y=y, z=z, mode="lines", connectgaps=False,
                name="forecast perimeters (at the cycle)", legendgroup="perimeter", meta=name,
                showlegend=i == 0, line=dict(color=PERIMETER_LINE, width=7),
                hovertemplate=f"<b>{html.escape(name)}</b> perimeter<extra></extra>"))
        names = [tr.name for tr in tracks]
        cols = [tr.colour for tr in tracks]
        p0 = np.array([tr.at(times[0]) for tr in tracks])
        marker_index = len(traces)
        traces.append(go.Scatter3d(
            x=hu(p0[:, 0]), y=hu(p0[:, 1]), z=vu(p0[:, 2]), mode="markers",
            name="UAVs at time t", text=names,
            marker=dict(size=7, color=cols, line=dict(color="white", width=1)),
            hovertemplate="%{text}<extra></extra>"))
        for t in times:
            p = np.array([tr.at(float(t)) for tr in tracks])
            data = [go.Scatter3d(x=x, y=y, z=z) for x, y, z in
                    map(outline, _perimeters_at(states, pnames, float(t)))]
            data.append(go.Scatter3d(x=hu(p[:, 0]), y=hu(p[:, 1]), z=vu(p[:, 2])))
            frames.append(go.Frame(name=f"{t:.1f}", data=data, traces=list(
                range(per_index, per_index + len(pnames))) + [marker_index]))
        sliders, menus = _time_controls(times)
    # proportions: true in metres, heights stretched by the stated exaggeration
    ve = check_exaggeration(exaggeration) or vertical_exaggeration(s.terrain, ws, s.scale)
    if s.dem:
        zs = [gz.ravel()] + paths_z
        z0 = float(min(np.min(z) for z in zs))
        z1 = float(max(np.max(z) for z in zs))
        pad = 0.05 * (z1 - z0 or 1.0)
        z0, z1 = z0 - pad, z1 + pad
    else:
        z0, z1 = float(ws.lower[2]), float(ws.upper[2])
    ex = (bx1 - bx0) * s.scale
    ey = (by1 - by0) * s.scale
    ez = (z1 - z0) * s.scale * ve
    m = max(ex, ey)
    n_clear = sum(1 for i, leg in enumerate(s.legs) if _part(leg, s.flown[i]).feasible)
    title = (f"{html.escape(s.name)}: {len(s.legs)} legs, {n_clear} clear"
             + (f", length {_fmt(hu(mission['length']))} {hu.label}"
                if isinstance(mission.get("length"), (int, float)) else "")
             + f" — vertical exaggeration ×{ve:g}"
             + (f"; {len(s.cycles)} replanning cycles, drawn around the fires"
                if box else ""))
    fig = go.Figure(data=traces, frames=frames)
    fig.update_layout(
        title=dict(text=title, x=0.01, font=dict(size=15)),
        scene=dict(
            xaxis=dict(title=dict(text=f"x east ({hu.label})"), range=[hu(bx0), hu(bx1)]),
            yaxis=dict(title=dict(text=f"y north ({hu.label})"), range=[hu(by0), hu(by1)]),
            zaxis=dict(title=dict(text=f"z ({vu.label})"), range=[vu(z0), vu(z1)]),
            aspectmode="manual", aspectratio=dict(x=ex / m, y=ey / m, z=ez / m),
            camera=dict(eye=dict(x=-1.1, y=-1.35, z=0.8) if s.dem
                        else dict(x=-1.5, y=-1.75, z=1.05))),
        legend=dict(groupclick="togglegroup", itemsizing="constant", font=dict(size=11),
                    x=0.0, y=1.0, bgcolor="rgba(255,255,255,0.75)"),
        margin=dict(l=0, r=0, t=40, b=60 if frames else 0), height=800 if frames else 760,
        sliders=sliders, updatemenus=menus,
        uirevision="scene")
    return fig


# --------------------------------------------------------------------------------------------
# the map (lat/lon)


def _geodetic(s: _Scene, points: np.ndarray) -> np.ndarray:
    """Local ``(..., 3)`` -> (lat, lon, alt) through :func:`swarm.exports.export.to_geodetic`."""
    from ..exports.export import to_geodetic

    return to_geodetic(s.scenario, points)


def _cubic_terms(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The monomials u^a v^b, a + b <= 3, as columns ``(N, 10)``."""
    return np.column_stack([u ** a * v ** b for a in range(4) for b in range(4 - a)])


def _hillshade_lonlat(s: _Scene, cells: int = 360) -> tuple[str, tuple[float, ...]]:
    """The terrain's hillshade resampled onto a regular lon/lat grid: a PNG data URI and its
    bounds (lon0, lon1, lat0, lat1). Each pixel takes the shade of the local point that
    :func:`to_geodetic` maps there (a cubic least-squares inverse of it over the grid),
    so the image sits where the terrain is, in any local frame."""
    from matplotlib.image import imsave
    from scipy.ndimage import map_coordinates

    ws, t = s.workspace, s.terrain
    if is_dem(t):
        kx = max(1, math.ceil(len(t.x) / cells))
        ky = max(1, math.ceil(len(t.y) / cells))
        x, y, z = t.x[::kx], t.y[::ky], t.heights[::ky, ::kx]
    else:
        x = np.linspace(ws.lower[0], ws.upper[0], 241)
        y = np.linspace(ws.lower[1], ws.upper[1], 241)
        z = t.height(*np.meshgrid(x, y))
    dx, dy = float(np.diff(x).mean()), float(np.diff(y).mean())
    ve = vertical_exaggeration(t, ws, s.scale)
    rgba = hillshade(z * s.scale, dx * s.scale, dy * s.scale, ve)  # north row first
    # geodetic of a coarser lattice of nodes (the map is smooth): lon/lat -> (i, j) pixel
    xi = np.linspace(0, len(x) - 1, min(len(x), 60))
    yj = np.linspace(0, len(y) - 1, min(len(y), 60))
    II, JJ = np.meshgrid(xi, yj)
    X, Y = np.interp(II, np.arange(len(x)), x), np.interp(JJ, np.arange(len(y)), y)
    Z = t.height(X, Y)
    g = _geodetic(s, np.stack([X, Y, Z], axis=-1))
    lat, lon = g[..., 0].ravel(), g[..., 1].ravel()
    # the inverse map (lon, lat) -> (i, j): a cubic least-squares fit over the lattice, in
    # centred, unit-scaled coordinates (the map is smooth and nearly affine over a DEM;
    # its residual is logged: 2e-3 pixel on the test DEMs of 4 and 12 km)
    c0, c1 = (lon.min() + lon.max()) / 2, (lat.min() + lat.max()) / 2
    k0, k1 = max(float(np.ptp(lon)), 1e-12), max(float(np.ptp(lat)), 1e-12)
    A = _cubic_terms((lon - c0) / k0, (lat - c1) / k1)
    nodes = np.column_stack([II.ravel(), JJ.ravel()])
    coef = np.linalg.lstsq(A, nodes, rcond=None)[0]
    log.debug("hillshade lon/lat inverse: max residual %.2e px",
              float(np.abs(A @ coef - nodes).max()))
    W = len(x)
    H = max(2, int(round(W * (lat.max() - lat.min()) /
                         ((lon.max() - lon.min()) * math.cos(math.radians(lat.mean()))))))
    H = min(H, 4 * W)
    glon = np.linspace(lon.min(), lon.max(), W)
    glat = np.linspace(lat.max(), lat.min(), H)  # image rows north first
    LO, LA = np.meshgrid(glon, glat)
    ij = (_cubic_terms(((LO - c0) / k0).ravel(), ((LA - c1) / k1).ravel()) @ coef)
    ij = ij.reshape(H, W, 2)  # (H, W, 2): fractional (i, j) with j counted from the south
    ok = ((ij[..., 0] >= -0.5) & (ij[..., 0] <= len(x) - 0.5)
          & (ij[..., 1] >= -0.5) & (ij[..., 1] <= len(y) - 0.5))
    rows = (len(y) - 1) - np.nan_to_num(ij[..., 1])  # rgba is north first
    cols = np.nan_to_num(ij[..., 0])
    out = np.zeros((H, W, 4))
    for c in range(3):
        out[..., c] = map_coordinates(rgba[..., c], [rows, cols], order=1, mode="nearest")
    out[..., 3] = ok.astype(float)
    buf = io.BytesIO()
    imsave(buf, np.clip(out, 0, 1), format="png")
    uri = "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()
    return uri, (float(lon.min()), float(lon.max()), float(lat.min()), float(lat.max()))


def _map_points(s: _Scene) -> dict[str, Any]:
    """Everything the map shows, in (lat, lon, alt): legs' flown paths, fires, start, bases,
    dispatch tracks."""
    legs = []
    for i, leg in enumerate(s.legs):
        p = np.asarray(_part(leg, s.flown[i]).samples, float)
        legs.append(_geodetic(s, p[_thin(p, 800)]))
    fires = [_geodetic(s, f["position"]) for f in s.fires]
    tracks = []
    for d in s.dispatch:
        pos = np.asarray(d.trajectory.position, float)
        tracks.append((d, _geodetic(s, pos[_thin(pos, 300)])))
    return dict(legs=legs, fires=fires, start=_geodetic(s, s.start),
                bases=[_geodetic(s, b) for b in s.bases], tracks=tracks)


def _lonlat_rings(s: _Scene, geom: Mapping[str, Any]) -> list[np.ndarray]:
    """The rings ``(K, 2)`` of a stored perimeter in (lon, lat): the GeoJSON's own positions
    where the scenario is georeferenced (they are written so), else its local metres
    converted through :func:`swarm.exports.export.to_geodetic` like every point of the map."""
    if s.scenario.frame is not None:
        return [np.asarray(r, float).reshape(-1, 2) for poly in geom["coordinates"]
                for r in poly if len(r) >= 3]
    out = []
    for r in _rings(s, geom):
        g = _geodetic(s, np.column_stack([r, np.zeros(len(r))]))
        out.append(np.column_stack([g[:, 1], g[:, 0]]))
    return out


def _map_box(s: _Scene, bounds: tuple[float, float, float, float]
             ) -> tuple[float, float, float, float] | None:
    """(lon0, lon1, lat0, lat1) of :func:`_focus`'s box, within ``bounds`` (the
    hillshade's)."""
    box = _focus(s)
    if box is None:
        return None
    x0, x1, y0, y1 = box
    corners = np.array([[x, y, 0.0] for x in (x0, x1) for y in (y0, y1)])
    g = _geodetic(s, corners)
    lo0, lo1, la0, la1 = bounds
    return (max(lo0, float(g[:, 1].min())), min(lo1, float(g[:, 1].max())),
            max(la0, float(g[:, 0].min())), min(la1, float(g[:, 0].max())))


def _leg_hover(s: _Scene, i: int, leg: Any) -> str:
    hu, vu = _units(s)
    part = _part(leg, s.flown[i])
    return (f"<b>P{i + 1} {leg.source}→{leg.target}</b><br>"
            f"length {_fmt(hu(part.length))} {hu.label}<br>min clearance "
            f"{_fmt(vu(part.min_clearance))} {vu.label}")


def map_figure(mission: Mapping[str, Any], base_dir: str | FilePath | None = None,
               tiles: str | None = None) -> Any:
    """The route on a 2-D latitude/longitude map over the terrain's hillshade (an image
    computed here: nothing is fetched), or ``None`` if the mission has no georeference.

    Traces, in order: per leg its flown path; fires; start; bases (if any); per dispatched
    UAV its track. Arrows give each leg's direction. The axes keep true ground proportions
    at the scene's latitude (1 deg of longitude drawn cos(lat) as long as 1 deg of latitude).
    """
    s = _scene(mission, base_dir)
    return None if s.geo_origin is None else _map_figure(s, tiles)


def _map_figure(s: _Scene, tiles: str | None = None) -> Any:
    import plotly.graph_objects as go

    g = _map_points(s)
    uri, (lon0, lon1, lat0, lat1) = _hillshade_lonlat(s)
    traces, arrows = [], []
    for i, (leg, p) in enumerate(zip(s.legs, g["legs"])):
        if p is None:
            continue
        c = s.colours[i]
        traces.append(go.Scatter(
            x=p[:, 1], y=p[:, 0], mode="lines", line=dict(color=c, width=3),
            name=f"P{i + 1} {leg.source}→{leg.target}",
            legendgroup=f"leg{i}", customdata=p[:, 2],
            hovertemplate=_leg_hover(s, i, leg) + "<br>lat %{y:.5f}, lon %{x:.5f}<br>"
            "alt %{customdata:.0f} m<extra></extra>"))
        for f in (0.35, 0.7):
            k = int(f * (len(p) - 1))
            j = min(len(p) - 1, k + max(1, len(p) // 50))
            if j > k:
                arrows.append(dict(x=p[j, 1], y=p[j, 0], ax=p[k, 1], ay=p[k, 0], xref="x",
                                   yref="y", axref="x", ayref="y", showarrow=True,
                                   arrowhead=3, arrowsize=1.4, arrowwidth=2.2, arrowcolor=c,
                                   text=""))
    if g["fires"]:
        fp = np.array(g["fires"])
        traces.append(go.Scatter(
            x=fp[:, 1], y=fp[:, 0], mode="markers+text", name="fires (size: F_contrl)",
            text=[f["name"] for f in s.fires], textposition="top right",
            textfont=dict(color="white", size=13),
            marker=dict(size=_fire_sizes(s.fires), color="red", symbol="star",
                        line=dict(color="black", width=1)),
            hovertemplate="%{text}<br>lat %{y:.5f}, lon %{x:.5f}<extra></extra>"))
    st = g["start"]
    traces.append(go.Scatter(
        x=[st[1]], y=[st[0]], mode="markers", name="start",
        marker=dict(size=11, color="white", symbol="square", line=dict(color="black", width=2)),
        hovertemplate="start<br>lat %{y:.5f}, lon %{x:.5f}<extra></extra>"))
    if g["bases"]:
        b = np.array(g["bases"])
        traces.append(go.Scatter(
            x=b[:, 1], y=b[:, 0], mode="markers", name="bases",
            marker=dict(size=10, color="black", symbol="cross"),
            hovertemplate="base<br>lat %{y:.5f}, lon %{x:.5f}<extra></extra>"))
    for k, (d, p) in enumerate(g["tracks"]):
        traces.append(go.Scatter(
            x=p[:, 1], y=p[:, 0], mode="lines", legendgroup="dispatch", showlegend=k == 0,
            name=f"dispatch tracks ({len(g['tracks'])} UAVs)",
            line=dict(color=s.fire_colour(d.fire), width=1.5, dash="dot"),
            hovertemplate=f"UAV {d.uav} → {html.escape(str(d.fire))}"
            "<extra></extra>"))
    moves = _cycle_moves(s, 100)
    if moves is not None:
        ok = np.isfinite(moves[:, 0])
        g_m = np.full_like(moves, np.nan)
        g_m[ok] = _geodetic(s, moves[ok])
        traces.append(go.Scatter(
            x=_gaps(g_m[:, 1]), y=_gaps(g_m[:, 0]), mode="lines", connectgaps=False,
            name=f"cycle flights ({_n_moves(s)})", line=dict(color="#333333", width=1.2),
            hoverinfo="skip", visible="legendonly"))
    # the animation: the forecast perimeters of each cycle and the UAVs, one clock
    tracks = _tracks(s)
    times = _clock(s, tracks)
    frames, sliders, menus = [], [], []
    view_box = None
    if tracks:
        states, pnames = _perimeter_states(s), s.perimeter_fires

        def polygon(g: Mapping[str, Any] | None) -> tuple[list[Any], list[Any]]:
            """A stored perimeter's rings in (lon, lat) as written, NaN-separated."""
            if g is None:
                return [], []
            xs: list[Any] = []
            ys: list[Any] = []
            for ring in _lonlat_rings(s, g):
                xs += [*map(float, ring[:, 0]), None]
                ys += [*map(float, ring[:, 1]), None]
            return xs, ys

        per_index = len(traces)
        for i, (name, g) in enumerate(zip(pnames, _perimeters_at(states, pnames, times[0]))):
            x, y = polygon(g)
            traces.append(go.Scatter(
                x=x, y=y, mode="lines", fill="toself", fillcolor=PERIMETER_FILL,
                line=dict(color=PERIMETER_LINE, width=3), connectgaps=False,
                name="forecast perimeters (at the cycle)", legendgroup="perimeter", meta=name,
                showlegend=i == 0,
                hovertemplate=f"<b>{html.escape(name)}</b> perimeter<extra></extra>"))
        marker_index = len(traces)

        def uavs(t: float) -> np.ndarray:
            return _geodetic(s, np.array([tr.at(t) for tr in tracks]))

        g0 = uavs(float(times[0]))
        traces.append(go.Scatter(
            x=g0[:, 1], y=g0[:, 0], mode="markers", name="UAVs at time t",
            text=[tr.name for tr in tracks],
            marker=dict(size=8, color=[tr.colour for tr in tracks],
                        line=dict(color="black", width=1)),
            hovertemplate="%{text}<br>lat %{y:.5f}, lon %{x:.5f}<extra></extra>"))
        for t in times:
            gt = uavs(float(t))
            data = [go.Scatter(x=x, y=y) for x, y in
                    map(polygon, _perimeters_at(states, pnames, float(t)))]
            data.append(go.Scatter(x=gt[:, 1], y=gt[:, 0]))
            frames.append(go.Frame(name=f"{t:.1f}", data=data, traces=list(
                range(per_index, per_index + len(pnames))) + [marker_index]))
        sliders, menus = _time_controls(times, y=-0.1, x=0.2)
        if s.cycles:  # open on where the fires burn (zoom out to see all)
            view_box = _map_box(s, (lon0, lon1, lat0, lat1))
    lat_mid = 0.5 * (lat0 + lat1)
    shade = dict(source=uri, xref="x", yref="y", x=lon0, y=lat1, sizex=lon1 - lon0,
                 sizey=lat1 - lat0, sizing="stretch", layer="below", opacity=1.0,
                 name="hillshade")
    tile_imgs = _tile_images(tiles, lon0, lon1, lat0, lat1) if tiles else []
    images = tile_imgs + [shade]  # drawn in order: tiles under the hillshade
    if tile_imgs:  # relayout of every image: tiles shown (fetched) only on request
        n = len(tile_imgs)

        def state(on: bool) -> dict[str, Any]:
            d = {f"images[{k}].visible": on for k in range(n)}
            d[f"images[{n}].opacity"] = 0.45 if on else 1.0
            return d

        menus = [dict(type="buttons", direction="left", x=1.0, y=1.0, xanchor="right",
                      yanchor="bottom", pad=dict(b=4), showactive=True, active=0, buttons=[
                          dict(label="hillshade (offline)", method="relayout",
                               args=[state(False)]),
                          dict(label="web tiles (online)", method="relayout",
                               args=[state(True)])])] + menus  # the tiles' first
    x0, x1, y0, y1 = view_box or (lon0, lon1, lat0, lat1)
    fig = go.Figure(data=traces, frames=frames)
    fig.update_layout(
        title=dict(text=f"{html.escape(s.name)}: route in WGS84 over the terrain's hillshade "
                   f"(origin {s.geo_origin[0]:.5f}, {s.geo_origin[1]:.5f}"
                   + (f", {html.escape(str(s.crs))}" if s.crs else "") + ")",
                   x=0.01, font=dict(size=15)),
        images=images, updatemenus=menus,
        xaxis=dict(title=dict(text="longitude (° E)"), range=[x0, x1], showgrid=False,
                   tickformat=".3f", constrain="domain"),
        yaxis=dict(title=dict(text="latitude (° N)"), range=[y0, y1], showgrid=False,
                   tickformat=".3f", scaleanchor="x",
                   scaleratio=1.0 / math.cos(math.radians(lat_mid)), constrain="domain"),
        annotations=arrows, plot_bgcolor="white", height=800 if frames else 760,
        legend=dict(groupclick="togglegroup", bgcolor="rgba(255,255,255,0.8)"),
        sliders=sliders,
        margin=dict(l=70, r=10, t=40, b=110 if frames else 60))
    return fig


def _tile_images(tiles: str, lon0: float, lon1: float, lat0: float, lat1: float,
                 max_tiles: int = 6) -> list[dict[str, Any]]:
    """Layout images of the XYZ web tiles (``tiles``: a URL template with ``{z}``, ``{x}``,
    ``{y}``, e.g. ``https://tile.openstreetmap.org/{z}/{x}/{y}.png``) covering the box, at
    the largest zoom that needs at most ``max_tiles`` tiles across. Each tile is stretched
    onto its own lon/lat bounds (its Web-Mercator rows are close to linear in latitude over
    one tile at these zooms). Hidden until the "web tiles" button is pressed, so nothing is
    fetched before."""
    def tx(lon: float, z: int) -> int:
        return int((lon + 180.0) / 360.0 * 2 ** z)

    def ty(lat: float, z: int) -> int:
        r = math.radians(lat)
        return int((1.0 - math.asinh(math.tan(r)) / math.pi) / 2.0 * 2 ** z)

    def lon_of(x: int, z: int) -> float:
        return x / 2 ** z * 360.0 - 180.0

    def lat_of(y: int, z: int) -> float:
        return math.degrees(math.atan(math.sinh(math.pi * (1.0 - 2.0 * y / 2 ** z))))

    z = 1
    for zz in range(1, 20):
        if tx(lon1, zz) - tx(lon0, zz) + 1 > max_tiles or ty(lat0, zz) - ty(lat1, zz) + 1 > \
                max_tiles:
            break
        z = zz
    out = []
    for x in range(tx(lon0, z), tx(lon1, z) + 1):
        for y in range(ty(lat1, z), ty(lat0, z) + 1):
            url = tiles.replace("{z}", str(z)).replace("{x}", str(x)).replace("{y}", str(y))
            w, e, n, so = lon_of(x, z), lon_of(x + 1, z), lat_of(y, z), lat_of(y + 1, z)
            out.append(dict(source=url, xref="x", yref="y", x=w, y=n, sizex=e - w, sizey=n - so,
                            sizing="stretch", layer="below", visible=False, name="tile"))
    return out


# --------------------------------------------------------------------------------------------
# the page


_CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:0;color:#222}
header{padding:8px 14px;background:#1f2d3d;color:#fff}
header h1{font-size:17px;margin:0;font-weight:600}
header p{margin:2px 0 0;font-size:12px;opacity:.85}
nav.tabs{display:flex;gap:2px;padding:6px 10px 0;background:#eef1f4;border-bottom:1px solid #ccd}
nav.tabs button{border:1px solid #ccd;border-bottom:none;background:#dde3ea;padding:6px 14px;
 font-size:14px;cursor:pointer;border-radius:5px 5px 0 0}
nav.tabs button.active{background:#fff;font-weight:600}
section.panel{display:none;padding:4px 8px}
section.panel.active{display:block}
table.legs{border-collapse:collapse;margin:8px 12px 16px;font-size:13px}
table.legs th,table.legs td{border:1px solid #ccd;padding:3px 8px;text-align:right}
table.legs th:first-child,table.legs td:first-child{text-align:left}
td.bad{color:#b00;font-weight:600}
"""

_JS = """
document.querySelectorAll('nav.tabs button').forEach(function(b){
  b.addEventListener('click', function(){
    document.querySelectorAll('nav.tabs button').forEach(function(x){
      x.classList.toggle('active', x === b);});
    document.querySelectorAll('section.panel').forEach(function(p){
      p.classList.toggle('active', p.id === b.dataset.tab);});
    var el = document.getElementById(b.dataset.tab);
    el.querySelectorAll('.js-plotly-plot').forEach(function(g){ Plotly.Plots.resize(g); });
  });
});
"""


def _legs_table(s: _Scene) -> str:
    hu, vu = _units(s)
    rows = []
    for i, leg in enumerate(s.legs):
        k = s.flown[i]
        part = _part(leg, k)
        dur = None if leg.trajectory is None else leg.trajectory.duration
        ok = bool(part.feasible)
        rows.append(
            f"<tr><td>P{i + 1} {html.escape(str(leg.source))}→"
            f"{html.escape(str(leg.target))}</td>"
            f"<td>{'PSO' if k == 'pso' else html.escape(str(part.method or s.refine))}</td>"
            f"<td>{_fmt(hu(part.length))}</td>"
            f"<td>{_fmt(hu(leg.straight))}</td>"
            f"<td>{_fmt(vu(part.min_clearance), 3)}</td>"
            f"<td class='{'' if ok else 'bad'}'>{'yes' if ok else 'NO'}</td>"
            f"<td>{_fmt(dur, 1)}</td></tr>")
    return ("<table class='legs'><tr><th>leg</th><th>flown</th>"
            f"<th>length ({hu.label})</th><th>straight ({hu.label})</th>"
            f"<th>min clearance ({vu.label})</th><th>clear</th><th>duration (s)</th></tr>"
            + "".join(rows) + "</table>")


def view_html(mission: Mapping[str, Any], tiles: str | None = None,
              exaggeration: float | None = None,
              base_dir: str | FilePath | None = None, source: str = "mission.json") -> str:
    """The whole page: tabs "3-D scene" and (georeferenced) "map" (with ``tiles``, its web
    tile layer behind a button);
    plotly's JavaScript inlined once, so the file needs no network. ``source`` names the
    mission in errors."""
    from plotly.offline import get_plotlyjs

    check_exaggeration(exaggeration)
    s = _scene(mission, base_dir, source)
    config = dict(displaylogo=False, responsive=True,
                  toImageButtonOptions=dict(format="png", scale=2))
    tabs = [("scene", "3-D scene", _scene_figure(s, mission, exaggeration))]
    if s.geo_origin is not None:
        tabs.append(("map", "map (lat/lon)", _map_figure(s, tiles)))
    buttons = "".join(
        f"<button data-tab='tab-{k}' class='{'active' if i == 0 else ''}'>{label}</button>"
        for i, (k, label, _) in enumerate(tabs))
    def panel(k: str, fig: Any) -> str:
        return fig.to_html(full_html=False, include_plotlyjs=False, div_id=f"plot-{k}",
                           config=config, auto_play=False)

    panels = "".join(
        f"<section id='tab-{k}' class='panel{' active' if i == 0 else ''}'>{panel(k, fig)}"
        "</section>" for i, (k, _, fig) in enumerate(tabs))
    feasible = mission.get("feasible")
    summary = (f"{len(s.legs)} legs, {len(s.fires)} fires"
               + (f", {len(s.dispatch)} UAVs dispatched" if s.dispatch else "")
               + ("" if feasible is None else
                  ("; all legs clear" if feasible else "; SOME LEGS ARE NOT CLEAR"))
               + (f"; seed {s.mission.seed}" if "seed" in mission else "")
               + (f"; refine {html.escape(s.refine)}" if "refine" in mission else ""))
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>fireswarm: {html.escape(s.name)}</title><style>{_CSS}</style>"
        f"<script type='text/javascript'>{get_plotlyjs()}</script></head><body>"
        f"<header><h1>fireswarm mission: {html.escape(s.name)}</h1><p>{summary}. Drag to turn"
        " the scene, click a legend entry to hide it (a leg's PSO and refined paths go "
        "together).</p></header>"
        f"<nav class='tabs'>{buttons}</nav>{panels}{_legs_table(s)}"
        f"<script>{_JS}</script></body></html>")


def write_view(mission: Mapping[str, Any] | str | FilePath, out: str | FilePath | None = None,
               tiles: str | None = None, exaggeration: float | None = None) -> FilePath:
    """Write the view of ``mission`` (a mission.json dict or its path) to ``out`` (default:
    the mission file's name with ``.html``); returns the path. Written whole or not at all
    (:func:`swarm.runtime.fileio.write_atomic`); ``out`` may not be the mission file itself, and its
    folder must exist (:class:`swarm.runtime.fileio.OutputError` otherwise)."""
    from ..runtime.fileio import check_target, write_atomic

    base_dir, inputs, source = None, [], "mission.json"
    if not isinstance(mission, Mapping):
        src = FilePath(mission)
        base_dir, inputs, source = src.parent, [src], src.name
        if out is None:
            out = src.with_suffix(".html")
        check_target(out, "--out", inputs, "input mission")
        mission = load_mission(src)
    if out is None:
        raise ViewError("out: give the HTML file to write")
    check_target(out, "--out", inputs, "input mission")  # before the page is built
    return write_atomic(out, view_html(mission, tiles, exaggeration, base_dir, source),
                        "--out", inputs, "input mission")
