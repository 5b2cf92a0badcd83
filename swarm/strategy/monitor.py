"""Monitoring a fire that moves: the replanning cycle over a spreading fire, and the twin
experiment that measures it (docs/monitor.md).

The paper plans a frozen world (Sect. 5: "in the real world, more factors will affect the
UAV swarm's flight path and fire identification"). :func:`run_monitor` joins fireswarm's
planning to a spread engine (:mod:`swarm.spread`), after the fire-tracking systems of
Bailon-Ruiz, Bit-Monnot & Lacroix (RAS 2022) and Seraj & Gombolay (2022):

0. **Deployment.** The fires burning at the start are located and assessed on their
   perimeter then, and the mission is planned and dispatched exactly as ``fireswarm
   mission`` does (:func:`swarm.strategy.mission.plan_mission` with ``dispatch=True``: the locator's
   legs, the members' timed and deconflicted flights to their stations).
1. Every ``[spread] replan_interval`` the engine is **advanced**; a fire that ignites later
   is flown to by the locator (a leg of the mission's planner) and joins the cycle once it
   has been assessed (``[fleet] assess_time`` after the locator's arrival).
2. **Observation and assimilation** (twin experiment): a *truth* fire burns under a
   perturbed wind and moisture (``[spread] truth``, else drawn from the seed); every UAV
   sees the ground inside its footprint (a disc of radius AGL x tan(fov / 2)); the forecast
   restarts (``FireModel.restart``, a burnt-cell raster) from the truth's burnt cells
   inside the footprints and its own elsewhere.
3. **Assessment** of every located fire on the forecast: A_f(t) the geodesic area of the
   engine's perimeter, S_f(t) from Byram's head intensity (:func:`swarm.spread.
   assess_spread`), F = A_f S_f (Eqs. 14-16).
4. **Stations** along the forecast perimeter half an interval ahead, one per footprint
   diameter of perimeter (``[sensor]``), ``altitude`` above the ground.
5. **Allocation with a switching cost**: an integer programme on HiGHS
   (``scipy.optimize.milp``) assigns members to stations, minimising the paper's
   deviation from the proportional shares q_f (Eq. 12, :func:`swarm.fires.allocation.quotas`),
   sum |n_f - q_f|, plus ``switch_cost`` for every member that leaves the fire it is on,
   plus the flight time as a fraction of the interval (``travel_weight``): a member stays
   on its fire unless moving cuts the deviation by more than the switching cost.
6. **Moves**: each member flies from where it is to its new station on the straight
   segment when the dense check passes it (:func:`trajopt.feasibility.route.check_polyline`), else
   on a leg of the mission's planner (:func:`swarm.planning.legs.plan_one_leg`); timed under
   ``[vehicle]`` (:func:`trajopt.motion.timing.time_parametrize`) and deconflicted by the
   dispatch's prioritised scheme (:func:`swarm.fleet.deconflict.prioritise`: the UAVs not moving
   and the locator fixed). The independent checks (:func:`swarm.fleet.deconflict.
   separation_check` over the whole horizon; the dense clearance check of every UAV's
   sampled track) give the verdict.

7. **Battery rotation** (``rotation=True``, replan mode): members go back to their pads
   before their battery would reach the ``[vehicle]`` reserve (a bound of the flight back,
   :func:`_flight_bound`), a member on the ground with a fresh battery takes each one's
   station as it leaves, and the spares on the ground are sized from the battery
   (:func:`rotation_spares`); docs/monitor.md, "Battery rotation".

``mode = "static"`` is the baseline: the members fly to the dispatch's stations and stay
there; nothing is replanned (the observation and the truth are the same).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.ops import unary_union

from ..fleet.dispatch import STATION_SPACING
from ..scenarios.landscape import geodesic_area, mission_landscape, to_geojson_latlon
from ..scenarios.scenario import Scenario, Sensor

__all__ = ["MODES", "MonitorResult", "footprint_union", "observed_fraction", "run_monitor",
           "truth_weather"]

log = logging.getLogger(__name__)

#: ``run_monitor(mode=...)``: replan every interval, or the static plan (the baseline).
MODES = ("replan", "static")
#: Samples of the observation metrics per replanning interval.
OBS_PER_INTERVAL = 10
#: Standard deviations of the truth's perturbation when ``[spread] truth`` is not given:
#: wind speed (fraction), wind direction (degrees), dead fuel moistures (fraction).
TRUTH_SIGMA = (0.2, 15.0, 0.15)
#: Jaccard lead times (s).
LEADS = (1800.0, 3600.0)
#: Least distance between two stations, in separations: the dispatch's.
STATION_GAP = STATION_SPACING
#: Seconds on the pad from landing to a fresh battery (the swap), before a member is a relief.
SWAP_S = 120.0
#: The members go back when their bound of the battery at landing comes within this fraction
#: of the energy to the reserve (a margin for the bound's own error).
RESERVE_MARGIN = 0.02
#: Seconds kept for the deconfliction's delays at a hand-over: a member going back leaves
#: this long before its battery's latest departure, and its relief aims to arrive this long
#: before that (docs/monitor.md, "Battery rotation").
DELAY_ROOM = 30.0
#: The flight back's Wh as costed before it is flown (:func:`_back_wh`) is this fraction more
#: than as planned without the hops over the UAVs holding still that the flight adds.
BACK_MARGIN = 0.05
#: A move whose bounded needs (:func:`_flight_bound` for the flight back after it) take at
#: most this fraction of the energy to the reserve is not costed closer (the planned flight
#: back, :func:`_can_move`).
ROOMY = 0.7

Array = NDArray[np.float64]


# --------------------------------------------------------------------------------------------
# the engine's inputs


def _moisture(items: Any) -> Any:
    from ..spread import Moisture

    return Moisture(**dict(items or ()))


def forecast_weather(scenario: Scenario) -> Any:
    from ..spread import Weather

    sp = scenario.spread
    return Weather(sp.wind_speed, sp.wind_from, _moisture(sp.moisture))


def truth_weather(scenario: Scenario, seed: int) -> Any:
    """The twin experiment's true weather: ``[spread] truth`` over the forecast's, or the
    forecast's perturbed by :data:`TRUTH_SIGMA` drawn from ``seed``."""
    from ..spread import Moisture, Weather

    sp = scenario.spread
    base = forecast_weather(scenario)
    if sp.truth is not None:
        t = dict(sp.truth)
        m = dict(zip(("dead_1h", "dead_10h", "dead_100h", "live_herbaceous", "live_woody"),
                     base.moisture.as_tuple()))
        m.update(dict(t.get("moisture", ())))
        return Weather(t.get("wind_speed", base.wind_speed), t.get("wind_from", base.wind_from),
                       Moisture(**m))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7919]))
    ds, dd, dm = rng.normal(0.0, 1.0, 3) * TRUTH_SIGMA
    m = base.moisture
    k = float(np.clip(1.0 + dm, 0.5, 1.5))
    return Weather(max(0.0, base.wind_speed * (1.0 + ds)), (base.wind_from + dd) % 360.0,
                   Moisture(max(0.01, m.dead_1h * k), max(0.01, m.dead_10h * k),
                            max(0.01, m.dead_100h * k), m.live_herbaceous, m.live_woody))


@dataclass
class _Fire:
    """One fire's three models (truth, forecast with assimilation, free forecast) and its
    ignition, in the landscape's metres."""

    name: str
    xy: tuple[float, float]
    ignition: float
    outline: Polygon | None
    truth: Any
    forecast: Any
    free: Any
    lit: dict[str, bool] = field(default_factory=dict)
    located: float | None = None  # when the locator finished assessing it

    def advance(self, which: str, t: float) -> None:
        model = getattr(self, which)
        if not self.lit.get(which) and self.ignition <= t:
            model.advance(self.ignition)
            if self.outline is not None:
                model.restart(self.outline, self.ignition)
            else:
                model.ignite(*self.xy)
            self.lit[which] = True
        model.advance(t)


def _fires(scenario: Scenario, land: Any, seed: int) -> list[_Fire]:
    from ..spread import make_model

    sp = scenario.spread
    k = scenario.scale
    fw, tw = forecast_weather(scenario), truth_weather(scenario, seed)
    out = []
    frame = scenario.frame
    for f in scenario.fires:
        outline = None
        if f.perimeter is not None:
            outline = Polygon(np.asarray(f.perimeter, float) * k)
        elif f.perimeter_latlon is not None and frame is not None:
            ll = np.asarray(f.perimeter_latlon, float)
            outline = Polygon(frame.from_latlon(ll[:, 0], ll[:, 1], frame.origin[2])[:, :2])
        ign = sp.start_time if f.ignition_time is None else f.ignition_time

        def model(w):
            return make_model(land, w, sp.engine, start_time=sp.start_time)

        out.append(_Fire(f.name, (f.position[0] * k, f.position[1] * k), ign, outline,
                         model(tw), model(fw), model(fw)))
    return out


# --------------------------------------------------------------------------------------------
# observation


def footprint_union(points: Array, radii: Array) -> Any:
    """The ground seen: the union of discs (local metres)."""
    discs = [Point(p).buffer(r, 32) for p, r in zip(points, radii) if r > 0]
    return unary_union(discs) if discs else Polygon()


def observed_fraction(perimeter: MultiPolygon, seen: Any) -> tuple[float, float]:
    """(observed length, total length) of a perimeter's boundary inside the ground seen."""
    if perimeter.is_empty:
        return 0.0, 0.0
    b = perimeter.boundary
    return float(b.intersection(seen).length) if not seen.is_empty else 0.0, float(b.length)


def _footprints(scenario: Scenario, pos: Array) -> tuple[Array, Array]:
    """(xy metres, radius metres) of UAVs at scenario-unit positions ``pos (n, 3)``."""
    from trajopt.terrains.terrain import terrain_ground

    k = scenario.scale
    sensor = scenario.sensor or Sensor()
    g = np.asarray(terrain_ground(scenario.terrain, pos[:, 0], pos[:, 1]), float).reshape(-1)
    agl = np.maximum((pos[:, 2] - g) * k, 0.0)
    return pos[:, :2] * k, agl * math.tan(math.radians(sensor.fov) / 2.0)


# --------------------------------------------------------------------------------------------
# stations and the allocation with a switching cost


def perimeter_stations(scenario: Scenario, perimeter: MultiPolygon) -> Array:
    """Stations (scenario units) along a perimeter (local metres): one per footprint
    diameter of boundary, ``[sensor] altitude`` above the ground, inside the workspace."""
    from trajopt.terrains.terrain import terrain_ground

    k = scenario.scale
    sensor = scenario.sensor or Sensor()
    spacing = 2.0 * sensor.footprint
    pts = []
    for poly in sorted(getattr(perimeter, "geoms", [perimeter]), key=lambda p: -p.area):
        ring = poly.exterior
        n = max(1, int(ring.length // spacing))
        pts += [ring.interpolate(i * ring.length / n).coords[0] for i in range(n)]
    if not pts:
        return np.zeros((0, 3))
    xy = np.asarray(pts, float) / k
    ws = scenario.workspace
    xy = np.clip(xy, np.asarray(ws.lo[:2]) + 1e-6, np.asarray(ws.hi[:2]) - 1e-6)
    g = np.asarray(terrain_ground(scenario.terrain, xy[:, 0], xy[:, 1]), float).reshape(-1)
    plan = np.asarray(scenario.terrain.height(xy[:, 0], xy[:, 1]), float).reshape(-1)
    z = np.maximum(g + sensor.altitude / k, plan + _hold_clearance(scenario))
    z = np.minimum(z, float(ws.hi[2]) - 1e-6)
    return np.column_stack([xy, z])


def switching_allocation(quota: Array, stations_of: list[Array], pos: Array,
                         current: list[int | None], fixed: dict[int, tuple[int, int]],
                         speed: float, interval: float, switch_cost: float = 1.0,
                         travel_weight: float = 0.5) -> list[tuple[int, int] | None]:
    """Members to stations: ``(fire, station)`` or None per member (module text, step 5).

    ``quota`` q_f per fire; ``stations_of[f]`` the stations (units); ``pos`` the members'
    positions (units); ``current[u]`` the fire member u is on (None: waiting or idle);
    ``fixed`` members that keep their station; ``speed`` units/s. Solved on HiGHS."""
    from scipy.optimize import Bounds, LinearConstraint, milp

    n, m = len(pos), len(quota)
    cols = [(f, s) for f in range(m) for s in range(len(stations_of[f]))]
    nx = n * len(cols)
    if not cols:
        return [None] * n
    st = np.array([stations_of[f][s] for f, s in cols])
    dist = np.linalg.norm(pos[:, None, :] - st[None, :, :], axis=2)
    fire_of = np.array([f for f, _ in cols])
    cost = travel_weight * dist / max(speed, 1e-9) / interval
    cur = np.array([-1 if c is None else c for c in current])
    cost += switch_cost * ((cur[:, None] >= 0) & (cur[:, None] != fire_of[None, :]))
    c = np.concatenate([cost.ravel(), np.ones(m)])  # + the deviations d_f
    rows, lo, hi = [], [], []

    def row():
        r = np.zeros(nx + m)
        rows.append(r)
        return r

    for u in range(n):  # a member takes at most one station
        row()[u * len(cols):(u + 1) * len(cols)] = 1.0
        lo.append(0.0)
        hi.append(1.0)
    for j in range(len(cols)):  # a station holds at most one member
        row()[j:nx:len(cols)] = 1.0
        lo.append(0.0)
        hi.append(1.0)
    r = row()  # as many members placed as there are stations for
    r[:nx] = 1.0
    k = min(n, len(cols))
    lo.append(k)
    hi.append(k)
    for f in range(m):  # d_f >= |n_f - q_f|
        cnt = np.zeros(nx)
        cnt.reshape(n, len(cols))[:, fire_of == f] = 1.0
        r1, r2 = row(), row()
        r1[:nx], r1[nx + f] = cnt, -1.0
        r2[:nx], r2[nx + f] = -cnt, -1.0
        lo += [-np.inf, -np.inf]
        hi += [quota[f], -quota[f]]
    lb, ub = np.zeros(nx + m), np.concatenate([np.ones(nx), np.full(m, np.inf)])
    for u, (f, s) in fixed.items():
        j = cols.index((f, s))
        lb[u * len(cols) + j] = 1.0
    integrality = np.concatenate([np.ones(nx), np.zeros(m)])
    res = milp(c, constraints=LinearConstraint(np.array(rows), lo, hi), bounds=Bounds(lb, ub),
               integrality=integrality, options={"disp": False, "time_limit": 30.0})
    if res.x is None:
        raise RuntimeError(f"switching allocation: HiGHS failed: {res.message}")
    x = np.round(res.x[:nx]).reshape(n, len(cols))
    out: list[tuple[int, int] | None] = []
    for u in range(n):
        j = np.flatnonzero(x[u] > 0.5)
        out.append(cols[int(j[0])] if len(j) else None)
    return out


# --------------------------------------------------------------------------------------------
# moves


def _hold_clearance(scenario: Scenario) -> float:
    """Height above the ground a UAV holding still keeps (units): the planner's clearance
    plus the vehicle's tracking margin, the dispatch's rule for its stations."""
    return float(scenario.environment.clearance) + float(
        scenario.vehicle.tracking_margin) / scenario.scale


class _Moved(NamedTuple):
    """A timed move: its ``pieces`` ((start s from 0, trajectory), rest to rest), the
    ``route`` it took, its ``length`` (units) and whether it is ``clear`` as flown (the
    independent check's rule, :func:`_flown_report`)."""

    pieces: tuple[tuple[float, Any], ...]
    route: str
    length: float
    clear: bool

    @property
    def duration(self) -> float:
        t, tr = self.pieces[-1]
        return float(t + tr.duration)


def _move(scenario: Scenario, env: Any, a: Array, b: Array, name: str, target: str,
          seed: Any, avoid: Array | None = None, own: bool = False) -> _Moved:
    """The timed flight a -> b (scenario units): the straight segment when the dense check
    passes it, else that segment lifted clear of the terrain as the dispatch lifts its shared
    routes (:func:`swarm.fleet.dispatch.lift_clear`), else (or with ``own``) a leg of the
    mission's planner; lifted over the UAVs holding still at ``avoid`` by the dispatch's
    :func:`swarm.fleet.dispatch.lift_over` when it passes near them. A lift at either end is
    flown vertically there, rest to rest, as the dispatch flies its climbs: the spline through
    a corner would overshoot it (out of the workspace beside a pad on its edge, or under the
    margin). The flight is checked as flown (:func:`_flown_report`); a straight or lifted
    route that is not clear so is replaced by the planner's leg, and one that is still not
    clear comes back with ``clear = False`` (the caller does not fly it)."""
    from trajopt.feasibility.route import check_polyline

    from ..fleet.dispatch import HOP, LIFT_DETOUR, TERRAIN_ROOM, lift_clear, lift_over
    from ..planning.legs import plan_one_leg

    a, b = np.asarray(a, float).reshape(3), np.asarray(b, float).reshape(3)
    h = max(_spacing(scenario), 1e-9)
    top = float(scenario.workspace.hi[2]) - 1e-6
    pts = np.linspace(a, b, max(2, int(np.linalg.norm(b - a) / h) + 1))
    route = "straight"
    if own or not check_polyline(env, pts, a, b)[0].feasible:
        got = None if own else lift_clear(env, pts, TERRAIN_ROOM * scenario.fleet.separation,
                                          scenario.vehicle, scenario.scale, h, a, b)
        if got is not None and float(got[0][:, 2].max()) <= top and _chord(
                _with_ends(a, got[0], b)) <= LIFT_DETOUR * _chord(pts) and check_polyline(
                env, _with_ends(a, got[0], b), a, b)[0].feasible:
            pts, route = got[0], "lifted"
        else:
            leg = plan_one_leg(scenario, name, a, target, b, seed=seed, env=env)
            pts, route = np.asarray(leg.pso.path.dense(), float), "own"
    if avoid is not None and len(avoid):
        # every point but those a separation from its ends (the flight starts or ends in
        # conflict with them: no lift helps, the deconfliction judges)
        need, sep = HOP * scenario.fleet.separation, scenario.fleet.separation
        far = (np.linalg.norm(avoid - a, axis=1) > sep) & (np.linalg.norm(avoid - b, axis=1)
                                                           > sep)
        q, _, _ = lift_over(pts, avoid[far], need, scenario.vehicle, scenario.scale, 0.0, top)
        if (q.shape != pts.shape or not np.array_equal(q, pts)) and float(
                q[:, 2].max()) <= top and check_polyline(env, _with_ends(a, q, b), a,
                                                         b)[0].feasible:
            pts, route = q, route + "+hop"
        elif q.shape != pts.shape or not np.array_equal(q, pts):
            log.debug("monitor: %s: the hop over the UAVs holding still is not clear of the "
                      "terrain or the ceiling: not hopped", name)
    pieces = _rest_to_rest(scenario, a, pts, b)
    clear = pieces is not None and _flown_report(scenario, env, pieces).feasible
    if not clear and route.split("+")[0] != "own":
        log.debug("monitor: %s: the %s flight to %s is not clear as flown: its own leg",
                  name, route, target)
        return _move(scenario, env, a, b, name, target, seed, avoid, own=True)
    if pieces is None:
        pieces = ((0.0, _vertical_flight(scenario, a, a)),)
    return _Moved(pieces, route, _chord(_with_ends(a, pts, b)), clear)


def _with_ends(a: Array, pts: Array, b: Array) -> Array:
    """``pts`` with ``a`` before and ``b`` after where they are not its ends already."""
    out = [pts]
    if np.linalg.norm(pts[0] - a) > 1e-9:
        out.insert(0, a.reshape(1, 3))
    if np.linalg.norm(pts[-1] - b) > 1e-9:
        out.append(b.reshape(1, 3))
    return np.vstack(out)


def _rest_to_rest(scenario: Scenario, a: Array, pts: Array, b: Array
                  ) -> tuple[tuple[float, Any], ...] | None:
    """The flight a -> ``pts`` -> b in pieces from rest to rest: vertically from ``a`` up
    (or down) to ``pts[0]`` where they differ, along ``pts``, and vertically on to ``b``;
    each timed within the vehicle's limits and verified (the dispatch's
    :func:`swarm.fleet.dispatch.timed`). None if a piece cannot be flown so."""
    from ..fleet.dispatch import Untimed, timed
    from ..planning.legs import export_dt

    out, t = [], 0.0
    for i, (p, q) in enumerate(((a, pts[0]), (None, None), (pts[-1], b))):
        if i == 1:
            try:
                tr = timed(pts if len(pts) >= 4 else np.linspace(pts[0], pts[-1], 4),
                           scenario.vehicle, scenario.scale, export_dt(scenario),
                           air=scenario.in_wind)
            except Untimed as e:
                log.debug("monitor: a flight piece cannot be timed: %s", e)
                return None
        elif np.linalg.norm(q - p) <= 1e-9:
            continue
        else:
            tr = _vertical_flight(scenario, p, q)
            if tr is None:
                return None
        out.append((t, tr))
        t += float(tr.duration)
    return tuple(out)


def _flown_report(scenario: Scenario, env: Any, pieces: Any, t0: float | None = None,
                  t1: float | None = None) -> Any:
    """The dense check (:func:`trajopt.feasibility.route.check_polyline`, the scenario's own
    clearance, ramped at the flight's two ends as for a leg) of a flight as flown: the track
    of ``pieces`` (or a :class:`~swarm.fleet.deconflict.Track`) from ``t0`` to ``t1``
    (default: all of it) sampled at most one check spacing apart at full speed. The one rule
    of :func:`_move` and the independent :func:`_clearance`."""
    from trajopt.feasibility.route import check_polyline

    from ..fleet.deconflict import Track

    tr = pieces if isinstance(pieces, Track) else Track("flight", tuple(pieces))
    t0 = tr.start_time if t0 is None else t0
    t1 = tr.end_time if t1 is None else t1
    dt = max(0.05, _spacing(scenario) * scenario.scale / scenario.ground_speed_max)
    q = np.asarray(tr.position(np.linspace(t0, t1, int((t1 - t0) / dt) + 2)), float)
    return check_polyline(env, q, q[0], q[-1])[0]


def _chord(p: Array) -> float:
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))


def _spacing(scenario: Scenario) -> float:
    from trajopt.terrains.terrain import sample_spacing

    s = sample_spacing(scenario.terrain)
    return s if s is not None else 0.01 * float(max(scenario.workspace.span[:2]))


# --------------------------------------------------------------------------------------------
# batteries: the members' rotation to their base (docs/monitor.md, "Battery rotation")


@dataclass
class _Battery:
    """One member's battery: ``takeoff`` (mission time its current battery left the pad; None
    on the ground), ``ready`` (when it is on its pad with a fresh battery), ``home`` (going
    back or on the ground), ``pad`` (units) and the Wh of the pieces of its track already
    counted (by their start time)."""

    pad: Array
    takeoff: float | None = 0.0
    ready: float = math.inf
    home: bool = False
    land: float | None = None  # when its flight back lands
    pieces: dict[float, float] = field(default_factory=dict)
    landings: list[float] = field(default_factory=list)  # state of charge on each landing


def _used_wh(scenario: Scenario, track: Any, b: _Battery, t: float) -> float:
    """Wh drawn from the battery fitted at ``b.takeoff`` up to mission time ``t``: every
    piece of ``track`` that starts in between counted whole (:func:`swarm.planning.endurance.
    leg_energy`), and the hover at the track's point between them (:func:`swarm.planning.endurance.
    hold_wh`)."""
    from ..planning.endurance import hold_wh, leg_energy

    if b.takeoff is None:
        return 0.0
    wh, at = 0.0, b.takeoff
    for ts, tr in track.pieces:
        if ts < b.takeoff - 1e-9 or ts > t:
            continue
        if ts > at:
            wh += hold_wh(scenario, np.asarray(track.position(at), float).reshape(3), ts - at)
        if ts not in b.pieces:
            b.pieces[ts] = leg_energy(tr, scenario)
        wh += b.pieces[ts]
        at = max(at, ts + tr.duration)
    if t > at:
        wh += hold_wh(scenario, np.asarray(track.position(at), float).reshape(3), t - at)
    return wh


def _bound_power(scenario: Scenario) -> float:
    """A bound (W) of the level-flight power of a flight at up to the cruise speed in the
    scenario's strongest wind: the largest of the power model at airspeeds 0 to cruise +
    wind."""
    from trajopt.motion.energy import power_model

    veh = scenario.vehicle
    v = np.linspace(0.0, veh.cruise_speed + scenario.wind_max, 25)
    return float(np.max(power_model(veh)(v, np.zeros_like(v))))


def _flight_bound(scenario: Scenario, a: Array, b: Array) -> tuple[float, float]:
    """(s, Wh) bounds of a flight a -> b (units) not yet planned: the longer of the
    straight distance at the cruise speed less the wind (at least half the cruise speed)
    and the height at the slower of the climb and descent rates, times 1.5 for the route's
    detours, plus 20 s of acceleration; at :func:`_bound_power`, plus the climb's potential
    energy."""
    from trajopt.motion.energy import power_model

    veh, k = scenario.vehicle, scenario.scale
    ground = max(veh.cruise_speed - scenario.wind_max, 0.5 * veh.cruise_speed)
    dz = float(b[2] - a[2]) * k
    s = 1.5 * max(float(np.linalg.norm(np.asarray(b[:2]) - a[:2])) * k / ground,
                  abs(dz) / min(veh.max_climb_rate, veh.max_descent_rate)) + 20.0
    climb = veh.mass * 9.81 * max(dz, 0.0) / power_model(veh).efficiency
    return s, (_bound_power(scenario) * s + climb) / 3600.0


def _wh(scenario: Scenario, m: _Moved) -> float:
    """The Wh of a timed move: :func:`swarm.planning.endurance.leg_energy` of each piece."""
    from ..planning.endurance import leg_energy

    return float(sum(leg_energy(tr, scenario) for _, tr in m.pieces))


def _back_wh(scenario: Scenario, env: Any, here: Array, pad: Array, name: str,
             cache: dict[tuple[float, ...], float]) -> float:
    """The Wh of the flight back from ``here`` to ``pad`` as :func:`_land` plans it (before
    the hops over the UAVs holding still that the flight itself adds: ``BACK_MARGIN`` more),
    once per pair of ends (``cache``); inf where no such flight is clear (no member is sent
    where it could not come back from)."""
    key = (*np.round(here, 9).tolist(), *np.round(pad, 9).tolist())
    if key not in cache:
        seed = np.random.SeedSequence([7, *(int(abs(x) * 1e6) % 2**32 for x in key)])
        m = _land(scenario, env, here, pad, name, seed, None)
        cache[key] = (1.0 + BACK_MARGIN) * _wh(scenario, m) if m.clear else math.inf
    return cache[key]


def _can_move(scenario: Scenario, env: Any, track: Any, b: _Battery, t: float, m: _Moved,
              goal: Array, mt: float, interval: float, avail_wh: float,
              backs: dict[tuple[float, ...], float], name: str) -> float | None:
    """Whether a member aloft may fly the move ``m`` from mission time ``t`` to ``goal`` in
    the cycle at ``mt``: what its battery has given by then, the move, the hover at ``goal``
    to the first cycle after it arrives (when it is next judged) and the flight back from
    there (:func:`_back_wh`) leave the reserve (less the :data:`RESERVE_MARGIN`); else that
    cycle would find it unable to go back. Returns that cycle's mission time (the move must
    arrive ``DELAY_ROOM`` before it), or None if the battery does not allow the move."""
    from ..planning.endurance import hold_wh

    arrive = t + m.duration + DELAY_ROOM  # room for the deconfliction's delay
    t_next = mt + interval * max(1, math.ceil((arrive - mt) / interval - 1e-9))
    need = (_used_wh(scenario, track, b, t) + _wh(scenario, m)
            + hold_wh(scenario, goal, max(0.0, t_next - arrive + DELAY_ROOM)))
    budget = avail_wh * (1.0 - RESERVE_MARGIN)
    if need + _flight_bound(scenario, goal, b.pad)[1] <= ROOMY * budget:
        return t_next  # far from the reserve: the bound will do
    return t_next if need + _back_wh(scenario, env, goal, b.pad, name, backs) <= budget else None


def _hold_left(scenario: Scenario, track: Any, b: _Battery, t: float, here: Array,
               avail_wh: float, back: _Moved) -> float:
    """How long (s) a member at ``here`` from mission time ``t`` may still hover and then fly
    the flight ``back`` to its pad with the reserve kept: the Wh left to the reserve (less
    the :data:`RESERVE_MARGIN`) after what its battery has given by ``t``
    (:func:`_used_wh`) and that flight's own energy (:func:`swarm.planning.endurance.
    leg_energy` of each piece), at the hover's power there; negative if that flight
    already lands under the reserve."""
    from ..planning.endurance import hold_wh

    left = avail_wh * (1.0 - RESERVE_MARGIN) - _used_wh(scenario, track, b, t) - _wh(scenario,
                                                                                   back)
    return left / max(hold_wh(scenario, here, 1.0), 1e-12)


def _nearest(ready: list[int], batt: dict[str, _Battery], names: list[str],
             here: Array) -> int | None:
    """The member on the ground with a fresh battery whose pad is nearest ``here``, taken
    out of ``ready`` (None if none)."""
    if not ready:
        return None
    r = min(ready, key=lambda j: (float(np.linalg.norm(batt[names[j]].pad - here)), j))
    ready.remove(r)
    return r


def _held(name: str, point: Array, scale: float) -> Any:
    """A UAV holding ``point`` (a member waiting on its pad)."""
    from trajopt.motion.trajectory import Trajectory

    from ..fleet.deconflict import Track

    z = np.zeros((1, 3))
    return Track(name, ((0.0, Trajectory(np.zeros(1), np.asarray(point, float).reshape(1, 3),
                                         z, z, scale)),))


def _spare_pads(scenario: Scenario, disp: Any, spares: int, tracks: dict[str, Any],
                arrive: dict[str, float], batt: dict[str, _Battery]) -> None:
    """The members kept on the ground as reliefs: pads by the dispatch's rule
    (:func:`swarm.fleet.dispatch.pads`) the pad spacing from the deployment's pads and from every
    point the deployment's flights and the locator pass (sampled every second)."""
    from ..fleet.dispatch import pads

    pts = [np.asarray(fl.pad, float).reshape(1, 3) for fl in disp.flights]
    pts += [np.asarray(g["pad"], float).reshape(1, 3) for g in disp.grounded]
    for tr in [disp.locator] + [fl.track for fl in disp.flights]:
        pts.append(np.asarray(tr.position(np.arange(0.0, tr.end_time + 1.0, 1.0)), float))
    at, _ = pads(scenario, spares, avoid=np.vstack(pts))
    first = 1 + max([fl.uav for fl in disp.flights] + [int(g["uav"]) for g in disp.grounded]
                    + [-1])
    for i, p in enumerate(at):
        u = f"uav{first + i}"
        tracks[u] = _held(u, p, scenario.scale)
        arrive[u] = 0.0
        batt[u] = _Battery(np.asarray(p, float), takeoff=None, ready=0.0, home=True)


def _vertical_flight(scenario: Scenario, a: Array, b: Array) -> Any:
    """The timed vertical flight a -> b (the take-off from a pad, or the descent onto it),
    rest to rest, within the vehicle's limits (the dispatch's
    :func:`swarm.fleet.dispatch.timed`); None if it cannot be flown so (e.g. in a wind
    stronger than the airspeed limit leaves room for)."""
    from ..fleet.dispatch import Untimed, _translated, _vertical, timed
    from ..planning.legs import export_dt

    a, b = np.asarray(a, float), np.asarray(b, float)
    try:
        if not scenario.in_wind:  # calm: the dispatch's, timed once per height, moved here
            return _translated(_vertical(float(b[2] - a[2]), scenario.vehicle,
                                         scenario.scale), a)
        return timed(np.linspace(a, b, 25), scenario.vehicle, scenario.scale,
                     export_dt(scenario), air=scenario.in_wind)
    except Untimed as e:
        log.debug("monitor: a vertical flight cannot be timed: %s", e)
        return None


def _launch(scenario: Scenario, env: Any, pad: Array, goal: Array, name: str, target: str,
            seed: Any, avoid: Array) -> _Moved:
    """A relief's flight: up ``TAKEOFF`` separations from its pad, then :func:`_move` to the
    station (pieces from 0)."""
    from ..fleet.dispatch import TAKEOFF

    top = np.asarray(pad, float) + [0.0, 0.0, TAKEOFF * scenario.fleet.separation]
    up = _vertical_flight(scenario, pad, top)
    m = _move(scenario, env, top, goal, name, target, seed, avoid)
    if up is None:
        return m._replace(clear=False)
    return _Moved(((0.0, up), *((up.duration + t, tr) for t, tr in m.pieces)), m.route,
                  m.length + float(top[2] - pad[2]), m.clear)


def _land(scenario: Scenario, env: Any, here: Array, pad: Array, name: str, seed: Any,
          avoid: Array) -> _Moved:
    """A member's flight back: :func:`_move` to ``TAKEOFF`` separations above its pad, then
    down onto it (pieces from 0)."""
    from ..fleet.dispatch import TAKEOFF

    top = np.asarray(pad, float) + [0.0, 0.0, TAKEOFF * scenario.fleet.separation]
    m = _move(scenario, env, here, top, name, "base", seed, avoid)
    down = _vertical_flight(scenario, top, pad)
    if down is None:
        return m._replace(clear=False)
    return _Moved((*m.pieces, (m.duration, down)), m.route, m.length + float(top[2] - pad[2]),
                  m.clear)


def _battery_states(scenario: Scenario, names: list[str], tracks: dict[str, Any],
                    batt: dict[str, _Battery], mt: float) -> dict[str, dict[str, Any]]:
    """Each member's battery at mission time ``mt`` (mission.json ``cycles[].battery``):
    ``state`` (``aloft``, ``returning``, ``swapping``, ``ready`` or ``down``), ``used_wh``
    since its battery was fitted, ``charge`` (state of charge, fraction of the usable
    energy), ``takeoff``."""
    from trajopt.motion.energy import Battery

    bat = Battery.of(scenario.vehicle)
    out = {}
    for u in names:
        b = batt[u]
        if b.takeoff is not None and (b.land is None or b.land > mt):
            used = _used_wh(scenario, tracks[u], b, mt)
            state = "returning" if b.home else "aloft"
        else:
            used = 0.0 if b.ready <= mt else (1.0 - b.landings[-1]) * bat.usable_wh \
                if b.landings else 0.0
            state = "ready" if b.ready <= mt else ("down" if b.ready == math.inf
                                                   else "swapping")
        out[u] = {"state": state, "used_wh": float(used),
                  "charge": float(bat.state_of_charge(used)), "takeoff": b.takeoff}
    return out


def _battery_metrics(scenario: Scenario, cycles: list[dict[str, Any]],
                     batt: dict[str, _Battery], rotate: bool, spares: int) -> dict[str, Any]:
    """``monitor.metrics.battery``: the rotation, the hand-overs and their gaps, the lowest
    state of charge on landing and in the cycles, against the reserve."""
    from trajopt.motion.energy import Battery

    bat = Battery.of(scenario.vehicle)
    hands = [h for c in cycles for h in c.get("handovers", ())]
    gaps = [h["gap_s"] for h in hands if h["gap_s"] is not None]
    land = [x for b in batt.values() for x in b.landings]
    aloft = [s["charge"] for c in cycles for s in c.get("battery", {}).values()
             if s["state"] in ("aloft", "returning")]
    return {"rotation": rotate, "spares": spares, "swap_s": SWAP_S,
            "reserve": bat.reserve, "available_wh": bat.available_wh,
            "returns": len(hands), "relieved": len(gaps),
            "unrelieved": len(hands) - len(gaps),
            "gap_max_s": max(gaps) if gaps else None,
            "gap_median_s": float(np.median(gaps)) if gaps else None,
            "lowest_landing": min(land) if land else None,
            "lowest_aloft": min(aloft) if aloft else None}


def rotation_spares(scenario: Scenario, n: int, pads_at: Array) -> int:
    """How many of ``n`` members wait on the ground as reliefs (docs/monitor.md): with m the
    replan intervals a battery holds station after its flights out and back to the
    farthest fire (:func:`_flight_bound`, hovering, the reserve kept), each cycle relieves
    about a 1/m of the members aloft, so n m / (m + 1) fly and the rest wait; none when the
    horizon fits in one battery."""
    from trajopt.motion.energy import Battery

    from ..planning.endurance import hold_wh

    sp = scenario.spread
    far = max((np.asarray(f.position, float) for f in scenario.fires),
              key=lambda p: float(np.min(np.linalg.norm(pads_at - p, axis=1))))
    pad = pads_at[int(np.argmin(np.linalg.norm(pads_at - far, axis=1)))]
    _, out = _flight_bound(scenario, pad, far)
    _, back = _flight_bound(scenario, far, pad)
    per_s = hold_wh(scenario, far, 1.0)
    left = Battery.of(scenario.vehicle).available_wh - out - back
    on_station = left / per_s if per_s > 0 else math.inf
    if on_station >= sp.horizon:
        return 0
    m = max(int(on_station // sp.replan_interval), 1)
    return min(n - 1, int(math.ceil(n / (m + 1))))


# --------------------------------------------------------------------------------------------
# the run


@dataclass(frozen=True, eq=False)
class MonitorResult:
    """The monitored horizon: the deployment ``mission`` (:class:`swarm.strategy.mission.
    MissionResult`), the ``cycles`` (mission.json's ``cycles[]``), the UAVs' whole
    ``tracks`` (locator first), the ``metrics`` of the twin experiment, the independent
    checks (``separation``, ``clearance``), and the series per observation sample."""

    scenario: Scenario
    mode: str
    mission: Any
    cycles: tuple[dict[str, Any], ...]
    tracks: tuple[Any, ...]
    metrics: dict[str, Any]
    separation: Any
    clearance: dict[str, Any]
    series: dict[str, list[float]]
    truth: dict[str, Any]
    time_s: float
    landscape: Any = None  # the swarm.spread.Landscape the fires burnt on
    arrival: dict[str, Array] = field(default_factory=dict)  # the truth's arrival times (s)
    local_perimeters: tuple[dict[str, Any], ...] = ()  # per cycle: forecast, local metres

    def to_dict(self) -> dict[str, Any]:
        """``mission.json`` (schema 3): the deployment mission's fields and ``cycles``,
        ``monitor`` (the metrics and checks); docs/mission-json.md."""
        d = self.mission.to_dict()
        d["scenario"] = self.scenario.to_dict()  # every fire, [spread] and [sensor] with them
        d["cycles"] = list(self.cycles)
        d["monitor"] = {"mode": self.mode, "metrics": self.metrics, "truth": self.truth,
                        "separation": self.separation.to_dict(), "clearance": self.clearance,
                        "series": self.series, "time_s": self.time_s}
        return d

    def save(self, out_dir: Any, name: str = "mission.json") -> Any:
        from pathlib import Path

        from ..runtime.fileio import write_atomic
        from .missionfile import json_text

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return write_atomic(out / name, json_text(self.to_dict()))


def _deployment(scenario: Scenario, fires: list[_Fire], t0: float, seed: int, n_uavs: int,
                ) -> Any:
    """The mission of the fires burning at ``t0``, planned and dispatched as ``fireswarm
    mission`` does; each fire's outline its forecast perimeter then (at least one cell)."""
    from .mission import plan_mission

    k = scenario.scale
    lit = [f for f in fires if f.ignition <= t0]
    if not lit:
        lit = [min(fires, key=lambda f: f.ignition)]
    out = []
    from ..spread import assess_spread

    for f in lit:
        f.advance("forecast", max(t0, f.ignition))
        fc = f.forecast.copy()  # what the members will find: half an interval ahead
        fc.advance(max(t0, f.ignition) + scenario.spread.replan_interval / 2.0)
        per = fc.perimeter()
        sev = max(assess_spread(fc).severity, 1e-3)
        poly = max(per.geoms, key=lambda p: p.area) if not per.is_empty else \
            Point(f.xy).buffer(f.forecast.landscape.dx, 4)
        ring = np.asarray(poly.exterior.coords, float)[:-1] / k
        sf = scenario.fire(f.name)
        out.append({**{kk: v for kk, v in sf.to_dict().items()
                       if kk not in ("perimeter", "perimeter_latlon", "area", "severity",
                                     "ignition_time")},
                    "perimeter": ring.tolist(), "severity": sev})
    d = scenario.to_dict()
    d["fires"] = out
    d.pop("spread", None)
    sc = Scenario.from_dict(d, scenario.name)
    mission = plan_mission(sc, seed=seed, n_uavs=n_uavs, refine=None, dispatch=False, n_jobs=1)
    if sc.vehicle.fixed_wing:
        return mission, [f.name for f in lit]
    from dataclasses import replace

    from ..fleet.dispatch import dispatch

    # a member must hold station until it is next judged (the first cycle after it arrives)
    # and a relief's flight on: an interval, and the hand-over's room, beyond the assessment
    hold = scenario.fleet.assess_time + scenario.spread.replan_interval + 2 * DELAY_ROOM
    return replace(mission, dispatch=dispatch(mission, n_jobs=1, hold_s=hold)), \
        [f.name for f in lit]


def run_monitor(scenario: Scenario, seed: int = 0, n_uavs: int | None = None, *,
                mode: str = "replan", switch_cost: float = 1.0, travel_weight: float = 0.5,
                assimilate: bool = True, leads: tuple[float, ...] = LEADS,
                rotation: bool = True,
                progress: Callable[[str], None] | None = None) -> MonitorResult:
    """Monitor ``scenario``'s spreading fires over ``[spread] horizon`` (module text).

    ``leads``: the forecast lead times (s) the Jaccard of the burnt area is measured at,
    with and without assimilation (the measurement is not part of a cycle's time).
    ``rotation``: members go back to their pads before their battery reaches the reserve
    and a relief from the ground takes their station (replan mode); False: they go back
    and stay on the ground (docs/monitor.md, "Battery rotation")."""
    from trajopt.motion.energy import Battery

    from ..fires.allocation import quotas
    from ..fleet.deconflict import DeconflictError, Placement, Track, prioritise, separation_check
    from ..planning.endurance import hold_wh
    from ..planning.legs import planning_environment
    from ..spread import assess_spread

    if mode not in MODES:
        raise ValueError(f"mode: must be one of {MODES}, got {mode!r}")
    sp = scenario.spread
    if sp is None:
        raise ValueError("spread: the scenario has no [spread] table (fireswarm monitor needs "
                         "fires that spread; docs/monitor.md)")
    t_all = time.perf_counter()
    n = int(n_uavs or scenario.fleet.size)
    k = scenario.scale
    veh = scenario.vehicle
    land = mission_landscape(scenario)
    fires = _fires(scenario, land, seed)
    t0, t_end = sp.start_time, sp.start_time + sp.horizon
    # the truth and the free forecast do not depend on the swarm: run them once
    for f in fires:
        f.advance("truth", t_end + max(leads))
        f.advance("free", t_end + max(leads))
    bases = np.asarray(scenario.fleet.base or (scenario.start,), float).reshape(-1, 3)
    rotate = rotation and mode == "replan"
    spares = rotation_spares(scenario, n, bases) if rotate else 0
    mission, first = _deployment(scenario, fires, t0, seed, n - spares)
    disp = mission.dispatch
    env = planning_environment(scenario)
    for name in first:
        for f in fires:
            if f.name == name:
                f.located = t0 + disp.assessed[name]
    tracks = {f"uav{fl.uav}": fl.track for fl in disp.flights}
    arrive = {f"uav{fl.uav}": fl.arrive for fl in disp.flights}  # mission time
    batt = {f"uav{fl.uav}": _Battery(np.asarray(fl.pad, float), takeoff=fl.depart)
            for fl in disp.flights}
    if spares:
        _spare_pads(scenario, disp, spares, tracks, arrive, batt)
    avail_wh = Battery.of(veh).available_wh
    backs: dict[tuple[float, ...], float] = {}  # _back_wh's flights back, by their ends
    on_fire: dict[str, int | None] = {}
    idx = {f.name: i for i, f in enumerate(fires)}
    for fl in disp.flights:
        on_fire[f"uav{fl.uav}"] = idx[fl.fire]
    names = sorted(tracks, key=lambda s: int(s[3:]))
    # mission time 0 is t0: tracks are on the mission clock, fire times on the model's
    locator = disp.locator
    loc_free = disp.locator.end_time
    cycles, local_per = [], []
    cycle_times = []
    station_now: dict[str, tuple[int, int] | None] = {u: None for u in names}
    interval = sp.replan_interval
    times = [t0 + i * interval for i in range(sp.cycles)]
    for ci, tc in enumerate(times):
        c0 = time.perf_counter()
        mt = tc - t0  # mission time
        # 1. advance; the locator flies to fires that have ignited and are not located
        for f in fires:
            f.advance("forecast", tc)
        flights = []
        pending = [f for f in fires if f.located is None and f.ignition <= tc]
        if pending and mode == "replan":
            here = locator.position(max(mt, loc_free))
            here = np.asarray(here, float).reshape(3)
            f = min(pending, key=lambda f: math.dist(here[:2], np.asarray(f.xy) / k))
            goal = np.asarray(scenario.fire(f.name).position, float)
            # over the members holding still (where their flights now end) and on their
            # pads, then placed among every member's track: it leaves when that is clear
            holders = np.array([np.asarray(tracks[u].position(max(mt, arrive[u])),
                                           float).reshape(3) for u in names
                                if batt[u].takeoff is not None]
                               + [np.asarray(batt[u].pad, float) for u in names
                                  if batt[u].takeoff is None]).reshape(-1, 3)
            m = _move(scenario, env, here, goal, "locator", f.name,
                      np.random.SeedSequence([seed, 31, ci]), holders)
            dep = max(mt, loc_free)
            nominal = Track("locator", tuple((dep - mt + t, tr) for t, tr in m.pieces))
            try:
                (pl,) = _deconflict(scenario, tracks, names, None, [nominal], mt, interval,
                                    prioritise)
            except DeconflictError as e:  # a member passes where the locator now holds
                pl = Placement("locator", None, 0.0, math.nan, str(e))
            if not m.clear or not pl.flown:
                log.warning("monitor: cycle %d: the locator does not fly to %s this cycle: %s",
                            ci, f.name, "its flight is not clear as flown" if not m.clear
                            else pl.reason)
            else:
                dep = mt + pl.track.start_time
                locator = Track("locator", (*locator.pieces,
                                            *((mt + t, tr) for t, tr in pl.track.pieces)))
                loc_free = dep + m.duration + scenario.fleet.assess_time
                f.located = t0 + loc_free
                flights.append({"uav": "locator", "fire": f.name, "kind": "locate",
                                "from": here.tolist(), "to": goal.tolist(), "depart": dep,
                                "arrive": dep + m.duration, "route": m.route,
                                "length": m.length, "delay": pl.delay,
                                "trajectory": flight_samples(locator, dep, dep + m.duration)})
        # 2. observe at tc and assimilate
        pos = np.array([np.asarray(tracks[u].position(mt), float).reshape(3)
                        for u in names]).reshape(-1, 3)
        lpos = np.asarray(locator.position(mt), float).reshape(1, 3)
        xy, rad = _footprints(scenario, np.vstack([lpos, pos]))
        seen = footprint_union(xy, rad)
        X, Y = np.meshgrid(land.x, land.y)
        seen_mask = shapely.intersects_xy(seen, X, Y) if not seen.is_empty else \
            np.zeros(land.shape, bool)
        located = [f for f in fires if f.located is not None and f.located <= tc
                   and f.lit.get("forecast")]
        if assimilate and mode == "replan":
            for f in located:
                tb, fb = f.truth.burnt(tc), f.forecast.burnt()
                if not np.any(seen_mask & (tb != fb)):
                    continue  # nothing seen differs from the forecast
                # the truth's front inside the footprints, the forecast's outside: a
                # polygon keeps where each front lies inside its cells (a burnt raster
                # sets every front back to the cell centres at each restart)
                obs = shapely.union(shapely.difference(f.forecast.perimeter(), seen),
                                    shapely.intersection(f.truth.perimeter(tc), seen))
                f.forecast.restart(obs, tc)
        # 3. assess; the forecast ahead (stations at half an interval, the Jaccard leads)
        assessments, perims, jac, local = [], {}, {}, {}
        local_per.append(local)
        ahead = {}
        for f in located:
            a = assess_spread(f.forecast)
            area = geodesic_area(scenario, a.perimeter)
            assessments.append({"fire": f.name, "area": area, "severity": a.severity,
                                "control": area * a.severity, "intensity": a.intensity,
                                "rate_of_spread": a.rate_of_spread})
            perims[f.name] = to_geojson_latlon(scenario, a.perimeter)
            local[f.name] = a.perimeter
            # the forecast itself goes on to half an interval ahead (the stations' time):
            # the next cycle's advance carries on from there, so no copy is advanced twice
            f.forecast.advance(tc + interval / 2.0)
            ahead[f.name] = f.forecast.perimeter()
            m0 = time.perf_counter()  # the twin experiment's measurement, not the cycle's
            fc = f.forecast.copy()
            for lead in leads:
                fc.advance(tc + lead)
                truth = f.truth.burnt(tc + lead)
                jac.setdefault(lead, []).append(
                    (_jaccard(fc.burnt(), truth), _jaccard(f.free.burnt(tc + lead), truth)))
            c0 += time.perf_counter() - m0
        # 4. batteries: who goes back to its pad now, and which member on the ground
        # relieves it (docs/monitor.md, "Battery rotation")
        going: dict[int, int | None] = {}  # member going back -> its relief (None: none)
        slack: dict[int, float] = {}  # s a member aloft may still hold and fly back
        launch: list[int] = []  # members on the ground sent up to make up the fleet
        handovers: list[dict[str, Any]] = []
        if mode == "replan":
            for u in names:
                b = batt[u]
                if b.home and b.takeoff is not None and b.land is not None and b.land <= mt:
                    b.takeoff = None  # landed: its battery is changed by b.ready
            ready = [ui for ui, u in enumerate(names)
                     if batt[u].takeoff is None and batt[u].ready <= mt + 1e-9]
            due, charge = [], []
            for ui, u in enumerate(names):
                b = batt[u]
                if b.home or b.takeoff is None or arrive[u] > mt + 1e-6:
                    continue  # on the ground, going back, or still flying to its station
                    # (decided at the first cycle it is there: every move it is given
                    # leaves it the battery to hold to then and fly back, _can_move)
                here = np.asarray(tracks[u].position(mt), float).reshape(3)
                used = _used_wh(scenario, tracks[u], b, mt)
                per_s = max(hold_wh(scenario, here, 1.0), 1e-12)
                # due: it cannot hold to the next cycle (and a relief's flight after it) and
                # keep DELAY_ROOM for the deconfliction then
                wait = interval + DELAY_ROOM + (_flight_bound(scenario, b.pad, here)[0]
                                                if rotate else 0.0)
                # how long it may still hold here and fly back with the reserve: bounded,
                # and as planned (_back_wh) where the bound comes within two waits of due
                back = _flight_bound(scenario, here, b.pad)[1]
                slack[ui] = (avail_wh * (1.0 - RESERVE_MARGIN) - used - back) / per_s
                if slack[ui] < 2.0 * wait:
                    back = _back_wh(scenario, env, here, b.pad, u, backs)
                    slack[ui] = (avail_wh * (1.0 - RESERVE_MARGIN) - used - back) / per_s
                log.debug("monitor: cycle %d: %s: used %.1f Wh, back %.1f Wh, slack %.0f s, wait "
                          "%.0f s", ci, u, used, back, slack[ui], wait)
                if slack[ui] < wait:
                    due.append((slack[ui], ui, here))
                else:
                    charge.append((used, ui, here))
            # the due first (least slack first), each with the nearest member on the ground
            # that has a fresh battery; those left make up the fleet aloft, then relieve the
            # members aloft with the least charge before they are due (so the hand-overs
            # spread over the cycles instead of coming in waves)
            for _, ui, here in sorted(due, key=lambda d: (d[0], d[1])):
                going[ui] = _nearest(ready, batt, names, here) if rotate else None
                if going[ui] is None and slack[ui] >= interval + DELAY_ROOM:
                    del going[ui]  # no relief yet: it can wait for one to the next cycle
            if rotate:
                aloft = sum(1 for ui, u in enumerate(names) if batt[u].takeoff is not None
                            and not batt[u].home and ui not in going)
                aloft += sum(1 for r in going.values() if r is not None)
                launch = ready[:max(0, n - spares - aloft)]
                del ready[:len(launch)]
                for _, ui, here in sorted(charge, key=lambda d: (-d[0], d[1])):
                    if not ready:
                        break
                    going[ui] = _nearest(ready, batt, names, here)
        reliefs = {r: ui for ui, r in going.items() if r is not None}
        # 5. stations and the allocation with a switching cost: over the members aloft
        # and the reliefs
        alloc: dict[str, Any] = {}
        movers, plans = [], []
        by_then: dict[str, float] = {}  # the latest departure of a move (cycle clock)
        act = [ui for ui, u in enumerate(names)
               if (ui in reliefs) or ui in launch or (batt[u].takeoff is not None
                                                       and not batt[u].home
                                                       and ui not in going)]
        if mode == "replan" and located and act:
            control = np.array([max(a["control"], 1e-9) for a in assessments])
            _, q = quotas(control, len(act))
            st_of = _distinct([perimeter_stations(scenario, ahead[f.name]) for f in located],
                              STATION_GAP * scenario.fleet.separation,
                              np.array([sf.position for sf in scenario.fires], float))
            lidx = {f.name: i for i, f in enumerate(located)}
            cur = [lidx.get(fires[on_fire[u]].name) if on_fire.get(u) is not None else None
                   for u in names]
            busy = {}
            for ui, u in enumerate(names):  # still flying: keeps its station
                if ui in act and arrive[u] > mt + 1e-6 and station_now[u] is not None:
                    fname, s = station_now[u]
                    if fname in lidx and s < len(st_of[lidx[fname]]):
                        busy[ui] = (lidx[fname], s)
            for r, ui in sorted(reliefs.items()):  # a relief takes the station nearest its
                # member's, on its fire if it has one free
                taken = set(busy.values())
                here = np.asarray(tracks[names[ui]].position(max(mt, arrive[names[ui]])),
                                  float).reshape(3)
                mine = cur[ui]
                cand = [(fi, s) for fi in range(len(located)) for s in range(len(st_of[fi]))
                        if (fi, s) not in taken]
                # not the member's own spot: the two hover apart for the hand-over, so the
                # relief need not wait for it to leave (and the station stays watched)
                apart = [c for c in cand if np.linalg.norm(st_of[c[0]][c[1]] - here)
                         >= STATION_GAP * scenario.fleet.separation]
                cand = apart or cand
                if not cand:
                    going[ui] = None
                    act.remove(r)
                    continue
                busy[r] = min(cand, key=lambda c: (c[0] != mine, float(np.linalg.norm(
                    st_of[c[0]][c[1]] - here)), c))
            reliefs = {r: ui for ui, r in going.items() if r is not None}
            sub = switching_allocation(np.asarray(q, float), st_of, pos[act],
                                       [cur[ui] for ui in act],
                                       {act.index(ui): v for ui, v in busy.items()},
                                       veh.cruise_speed / k, interval, switch_cost,
                                       travel_weight)
            pick: list[tuple[int, int] | None] = [None] * len(names)
            for j, ui in enumerate(act):
                pick[ui] = sub[j]
            up = set(reliefs) | set(launch)  # from their pads
            goals = {}
            for ui, u in enumerate(names):
                if pick[ui] is None or (ui in busy and ui not in reliefs):
                    continue
                fi, s = pick[ui]
                here = np.asarray(tracks[u].position(max(mt, arrive[u])), float).reshape(3)
                if ui in up or np.linalg.norm(st_of[fi][s] - here) * k >= 1.0:
                    goals[ui] = (here, st_of[fi][s])
            # what holds still: the members aloft that stay (where their flight now ends),
            # and every member on its pad (a relief waits on it until it leaves)
            still = [np.asarray(tracks[u].position(max(mt, arrive[u])), float).reshape(3)
                     for ui, u in enumerate(names) if ui not in goals
                     and batt[u].takeoff is not None] + [
                np.asarray(batt[u].pad, float) for u in names if batt[u].takeoff is None]
            for ui, u in enumerate(names):
                if pick[ui] is None or (ui in busy and ui not in reliefs):
                    continue
                fi, s = pick[ui]
                was = station_now[u], on_fire.get(u)
                station_now[u] = (located[fi].name, s)
                on_fire[u] = idx[located[fi].name]
                if ui not in goals:
                    continue
                here, goal = goals[ui]
                # what holds still while it flies: the UAVs that stay, the locator, the
                # other movers' stations (its own pad is the start of a relief's flight)
                avoid = np.array([p for p in still if ui not in up
                                  or np.linalg.norm(p - batt[u].pad) > 1e-9]
                                 + [lpos[0]] + [g for uj, (_, g) in goals.items()
                                                if uj != ui]).reshape(-1, 3)
                rng = np.random.SeedSequence([seed, ci, ui])
                if ui in up:  # up from its pad, then over to the station
                    m = _launch(scenario, env, here, goal, u, located[fi].name, rng, avoid)
                    kind, off = "relief", 0.0
                else:
                    m = _move(scenario, env, here, goal, u, located[fi].name, rng, avoid)
                    kind, off = "move", max(mt, arrive[u]) - mt
                if not m.clear:  # never flown: it holds where it is
                    log.warning("monitor: cycle %d: %s holds where it is: no flight to its "
                                "station on %s is clear as flown", ci, u, located[fi].name)
                    station_now[u] = None
                    if was[1] is None:
                        on_fire.pop(u, None)
                    else:
                        on_fire[u] = was[1]
                    continue
                t_next = _can_move(scenario, env, tracks[u], batt[u], mt + off, m, goal, mt,
                                   interval, avail_wh, backs, u)
                if t_next is None:
                    log.debug("monitor: cycle %d: %s stays: after its %s to %s its battery "
                              "would not hold to the next cycle and bring it back", ci, u,
                              kind, located[fi].name)
                    station_now[u] = was[0]
                    if was[1] is None:
                        on_fire.pop(u, None)
                    else:
                        on_fire[u] = was[1]
                    continue
                movers.append(Track(u, tuple((off + t, tr) for t, tr in m.pieces)))
                plans.append((u, located[fi].name, here, goal, m.route, m.length, kind))
                if kind == "move":  # it must arrive DELAY_ROOM before the cycle its
                    # battery was judged to (a relief's fresh one is not tight)
                    by_then[u] = t_next - mt - DELAY_ROOM - m.duration
            alloc = {f.name: {"quota": float(q[i]),
                              "uavs": sum(1 for p in pick if p is not None and p[0] == i),
                              "stations": len(st_of[i])} for i, f in enumerate(located)}
        latest_of: dict[str, float] = {}  # the latest departure of a flight back (cycle clock)
        unhopped: dict[str, tuple[Array, float]] = {}  # a flight back's start and departure
        if going:
            # the members going back: each holds its station until its relief's flight
            # would arrive, then flies to its pad; placed before the others
            at = {p[0]: j for j, p in enumerate(plans)}
            back_m, back_p = [], []
            for ui, r in sorted(going.items()):
                u = names[ui]
                t_here = max(mt, arrive[u])
                here = np.asarray(tracks[u].position(t_here), float).reshape(3)
                # what holds still: the members aloft (where their flight now ends: a pad
                # for one going back), the locator, and the members on their pads
                avoid = np.array([np.asarray(tracks[w].position(max(mt, arrive[w])),
                                             float).reshape(3)
                                  for w in names if w != u and batt[w].takeoff is not None]
                                 + [np.asarray(batt[w].pad, float) for w in names
                                    if w != u and batt[w].takeoff is None]
                                 + [lpos[0]]).reshape(-1, 3)
                m = _land(scenario, env, here, batt[u].pad, u,
                          np.random.SeedSequence([seed, ci, ui, 1]), avoid)
                if not m.clear:
                    log.warning("monitor: cycle %d: %s holds where it is: no flight back to "
                                "its pad is clear as flown", ci, u)
                    continue
                if r is not None and names[r] not in at and slack.get(ui, 0.0) >= (
                        interval + DELAY_ROOM):
                    continue  # its relief was not sent and it is not due: it stays
                # the latest it may leave (cycle clock): hovering here until then and flying
                # this very flight back still lands with the reserve
                left = _hold_left(scenario, tracks[u], batt[u], t_here, here, avail_wh, m)
                if left < 0:
                    log.warning("monitor: cycle %d: %s goes back at once and lands under the "
                                "reserve: its flight back takes %.0f s of hover more than its "
                                "battery has", ci, u, -left)
                latest = t_here - mt + max(0.0, left)
                go = max(t_here - mt, latest - DELAY_ROOM)
                if r is not None and names[r] in at:
                    # the relief leaves its pad so as to arrive DELAY_ROOM before the
                    # member must go, room for its own deconfliction delay (at once when it
                    # is relieved before it is due)
                    j = at[names[r]]
                    if go < interval:
                        movers[j] = movers[j].shifted(max(0.0, go - DELAY_ROOM
                                                          - movers[j].end_time))
                    wait = max(t_here - mt, min(movers[j].end_time + DELAY_ROOM, go))
                else:
                    wait = go
                log.debug("monitor: cycle %d: %s goes back: at %.0f s, latest %.0f s, waits to "
                          "%.0f s, flies %.0f s (%s)", ci, u, t_here, mt + latest, mt + wait,
                          m.duration, m.route)
                back_m.append(Track(u, tuple((wait + t, tr) for t, tr in m.pieces)))
                unhopped[u] = (here, wait)
                back_p.append((u, "base", here, batt[u].pad, m.route, m.length, "return"))
                latest_of[u] = max(latest, wait)
                station_now[u] = None
                on_fire[u] = None
            # then the reliefs, before the other moves: their arrival sets the hand-over
            first = [j for j, p in enumerate(plans) if p[6] == "relief"]
            rest = [j for j in range(len(plans)) if j not in first]
            movers = back_m + [movers[j] for j in first + rest]
            plans = back_p + [plans[j] for j in first + rest]
        placed = _deconflict(scenario, tracks, names, locator, movers, mt, interval,
                             prioritise, by_then)
        stuck = [j for j, (p, pl) in enumerate(zip(plans, placed))
                 if p[6] == "return" and not pl.flown]
        if stuck:  # a flight back blocked by a mover waiting in its way (one placed after
            # it, holding where it is until it leaves, whose own move may cross the flight
            # back's start): planned again without the hops (its lift's vertical ends may
            # be what passes the other) and placed last, once those movers are gone
            log.debug("monitor: cycle %d: %s placed again after the other moves", ci,
                      ", ".join(plans[j][0] for j in stuck))
            for j in stuck:
                u = plans[j][0]
                here, wait = unhopped[u]
                m = _land(scenario, env, here, batt[u].pad, u,
                          np.random.SeedSequence([seed, ci, names.index(u), 2]), None)
                if m.clear:
                    movers[j] = Track(u, tuple((wait + t, tr) for t, tr in m.pieces))
                    plans[j] = (*plans[j][:4], m.route, m.length, "return")
            order = [j for j in range(len(plans)) if j not in stuck] + stuck
            movers, plans = [movers[j] for j in order], [plans[j] for j in order]
            placed = _deconflict(scenario, tracks, names, locator, movers, mt, interval,
                                 prioritise, by_then)
        left: dict[str, float] = {}
        for (u, fname, here, goal, route, length, kind), pl in zip(plans, placed):
            b = batt[u]
            if not pl.flown:  # no departure keeps it clear: it holds where it is
                log.warning("monitor: cycle %d: %s holds where it is: %s", ci, u, pl.reason)
                station_now[u] = None
                continue
            dep = mt + pl.track.start_time
            pieces = tuple((t + mt, tr) for t, tr in pl.track.pieces)
            tracks[u] = Track(u, (*tracks[u].pieces, *pieces))
            arrive[u] = mt + pl.track.end_time
            if kind == "return":
                if dep > mt + latest_of[u] + 1e-6:  # the deconfliction's delay ate the room
                    log.warning("monitor: cycle %d: %s leaves for its pad at %.0f s, %.0f s "
                                "after its battery's latest departure: it lands under the "
                                "reserve", ci, u, dep, dep - mt - latest_of[u])
                b.home, b.land = True, arrive[u]
                b.landings.append(float(Battery.of(veh).state_of_charge(
                    _used_wh(scenario, tracks[u], b, arrive[u]))))
                log.debug("monitor: cycle %d: %s lands at %.0f s with %.3f of its battery",
                          ci, u, arrive[u], b.landings[-1])
                b.ready = arrive[u] + SWAP_S if rotate else math.inf
                left[u] = dep
            elif kind == "relief":
                b.takeoff, b.home, b.land, b.pieces = dep, False, None, {}
            flights.append({"uav": u, "fire": fname, "kind": kind, "from": here.tolist(),
                            "to": np.asarray(goal, float).tolist(), "depart": dep,
                            "arrive": arrive[u], "route": route, "length": length,
                            "delay": pl.delay, "trajectory": flight_samples(tracks[u], dep,
                                                                     arrive[u])})
        for ui, r in sorted(going.items()):
            u, v = names[ui], (names[r] if r is not None else None)
            got = v is not None and batt[v].takeoff is not None and not batt[v].home
            leave = left.get(u)
            came = arrive[v] if got else None
            handovers.append({"uav": u, "relief": v if got else None, "leave": leave,
                              "relief_arrive": came,
                              "gap_s": None if (leave is None or came is None)
                              else max(0.0, came - leave)})
            if v is not None and not got:
                station_now[v] = None
        if mode != "replan" and located:  # the static plan: the dispatch's members
            alloc = {f.name: {"uavs": sum(1 for u in names if on_fire.get(u) == idx[f.name])}
                     for f in located}
        cycle_times.append(time.perf_counter() - c0)
        cycles.append({
            "time": tc, "mission_time": mt, "perimeters": perims,
            "assessments": assessments, "allocation": alloc, "flights": flights,
            "jaccard": {str(int(lead)): {"with": float(np.mean([w for w, _ in v])),
                                         "without": float(np.mean([o for _, o in v]))}
                        for lead, v in jac.items()},
            "time_s": cycle_times[-1],
            **({"battery": _battery_states(scenario, names, tracks, batt, mt),
                "handovers": handovers} if mode == "replan" else {})})
        if progress is not None:
            progress(f"cycle {ci + 1}/{len(times)} t = {tc:.0f} s: {len(located)} fires, "
                     f"{len(flights)} flights ({cycle_times[-1]:.2f} s)")
    all_tracks = [locator] + [tracks[u] for u in names]
    metrics, series = _observation_metrics(scenario, fires, all_tracks, t0, t_end, interval)
    ja = {str(int(lead)): {w: float(np.nanmean([c["jaccard"][str(int(lead))][w]
                                                for c in cycles
                                                if str(int(lead)) in c["jaccard"]] or [np.nan]))
                           for w in ("with", "without")} for lead in leads}
    metrics["jaccard"] = ja
    metrics["cycle_time_s"] = {"median": float(np.median(cycle_times)),
                               "max": float(np.max(cycle_times))}
    if mode == "replan":
        metrics["battery"] = _battery_metrics(scenario, cycles, batt, rotate, spares)
    t_stop = max(t_end - t0, max(tr.end_time for tr in all_tracks)) + 1.0
    sep = separation_check(all_tracks, scenario.fleet.separation,
                           speed_bound=scenario.ground_speed_max / k, t_start=0.0,
                           t_end=t_stop)
    clear = _clearance(scenario, all_tracks, t_stop)
    tw = truth_weather(scenario, seed)
    truth = {"wind_speed": float(tw.wind_speed), "wind_from": float(tw.wind_from),
             "moisture": list(tw.moisture.as_tuple())}
    return MonitorResult(scenario, mode, mission, tuple(cycles), tuple(all_tracks), metrics,
                         sep, clear, series, truth, time.perf_counter() - t_all, land,
                         {f.name: f.truth.time_of_arrival() for f in fires}, tuple(local_per))


def flight_samples(track: Any, t0: float, t1: float) -> dict[str, Any]:
    """A cycle flight's ``trajectory`` in mission.json: ``track`` (a
    :class:`swarm.fleet.deconflict.Track` on the mission clock) sampled from ``t0`` to ``t1``
    every :data:`swarm.planning.legs.EXPORT_DT` s, as the dispatch writes its flights (the view
    and the per-cycle export fly these samples)."""
    from ..planning.legs import EXPORT_DT

    k = max(int(math.ceil((t1 - t0) / EXPORT_DT)), 1)
    t = np.linspace(t0, t1, k + 1)
    return {"t": t.tolist(), "position": np.asarray(track.position(t), float).tolist()}


def _distinct(stations: list[Array], gap: float, points: Array | None = None) -> list[Array]:
    """Each fire's stations without those closer than ``gap`` to one kept before (over
    all fires, in order) or to any of ``points`` (the fire points, where the locator
    hovers)."""
    kept: list[Array] = [] if points is None else list(np.asarray(points, float))
    out = []
    for st in stations:
        mine = []
        for p in st:
            if all(np.linalg.norm(p - q) >= gap for q in kept):
                kept.append(p)
                mine.append(p)
        out.append(np.asarray(mine, float).reshape(-1, 3))
    return out


def _jaccard(a: NDArray[np.bool_], b: NDArray[np.bool_]) -> float:
    u = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b) / u) if u else 1.0


def _deconflict(scenario: Scenario, tracks: dict[str, Any], names: list[str], locator: Any,
                movers: list[Any], mt: float, interval: float, prioritise: Any,
                latest: dict[str, float] | None = None) -> list[Any]:
    """The dispatch's prioritised scheme over one cycle (local clock from ``mt``): the UAVs
    not moving and the ``locator`` (None: it is the one mover) fixed, the movers placed in
    turn; a mover in ``latest`` leaves by then (cycle clock) or not at all."""
    from trajopt.motion.trajectory import Trajectory

    from ..fleet.deconflict import Track

    if not movers:
        return []
    k = scenario.scale
    moving = {m.name for m in movers}
    span = max([interval] + [m.end_time for m in movers]) + 5.0

    def local(name: str, tr: Any) -> Any:
        t = np.linspace(mt, mt + span, int(span / 0.5) + 2)
        p = np.asarray(tr.position(t), float)
        z = np.zeros_like(p)
        return Track(name, ((0.0, Trajectory(t - mt, p, z, z, k)),))

    fixed = ([local("locator", locator)] if locator is not None else []) + [
        local(u, tracks[u]) for u in names if u not in moving]
    # each mover waits where it holds (its track's first point) until the reservation
    # table gives it a departure that keeps the separation from everything placed before
    waiting = [(m.name, m.position(np.array([m.start_time]))[0], m) for m in movers]
    late = [(latest or {}).get(m.name, math.inf) for m in movers]
    return prioritise(fixed, waiting, scenario.fleet.separation,
                      speed=scenario.ground_speed_max / k, delay_step=1.0, latest=late)


def _clearance(scenario: Scenario, tracks: list[Any], t_stop: float) -> dict[str, Any]:
    """The independent clearance check of every flight of every UAV: a flight is a run of its
    track's pieces that follow each other without a pause (a take-off, the move and the
    descent onto a pad are one flight), checked as flown by :func:`_flown_report` (the
    scenario's own clearance, ramped at the flight's two ends as for a leg). ``flights``
    counts them, ``pieces`` the timed pieces they are made of."""
    env = scenario.environment
    bad, flights, pieces, worst = [], 0, 0, math.inf
    for tr in tracks:
        for t0, t1, n in _flights_of(tr):
            rep = _flown_report(scenario, env, tr, t0, t1)
            flights, pieces = flights + 1, pieces + n
            worst = min(worst, float(rep.min_clearance))
            if not rep.feasible:
                bad.append(f"{tr.name}@{t0:.0f}s")
    return {"flights": flights, "pieces": pieces, "not_clear": bad, "ok": not bad,
            "min_clearance": None if not math.isfinite(worst) else worst}


def _flights_of(track: Any, pause: float = 1e-6) -> list[tuple[float, float, int]]:
    """``(start, end, pieces)`` of each flight of ``track``: its pieces longer than 10 ms,
    joined where one starts within ``pause`` s of the previous one's end."""
    out: list[list[float]] = []
    for t0, piece in track.pieces:
        if piece.duration < 0.01:
            continue
        if out and t0 - out[-1][1] <= pause:
            out[-1][1] = max(out[-1][1], t0 + piece.duration)
            out[-1][2] += 1
        else:
            out.append([t0, t0 + piece.duration, 1])
    return [(a, b, int(n)) for a, b, n in out]


def _observation_metrics(scenario: Scenario, fires: list[_Fire], tracks: list[Any], t0: float,
                         t_end: float, interval: float) -> tuple[dict[str, Any], dict]:
    """The observed fraction of the truth perimeter through time (averaged over the samples
    after the first fire is lit) and the longest time any front cell went unobserved."""
    from ..spread.assessment import front_cells

    land = fires[0].truth.landscape
    X, Y = np.meshgrid(land.x, land.y)
    step = interval / OBS_PER_INTERVAL
    ts = np.arange(t0 + step, t_end + 1e-9, step)
    frac, at, last, worst = [], [], {}, 0.0
    for t in ts:
        pos = np.array([np.asarray(tr.position(t - t0), float).reshape(3) for tr in tracks])
        xy, rad = _footprints(scenario, pos)
        seen = footprint_union(xy, rad)
        obs = tot = 0.0
        mask = shapely.intersects_xy(seen, X, Y) if not seen.is_empty else np.zeros(
            land.shape, bool)
        front = np.zeros(land.shape, bool)
        for f in fires:
            if f.ignition > t:
                continue
            o, L = observed_fraction(f.truth.perimeter(t), seen)
            obs, tot = obs + o, tot + L
            front |= front_cells(f.truth.burnt(t))
        if tot > 0:
            frac.append(obs / tot)
            at.append(float(t))
        for cell in zip(*np.nonzero(front)):
            worst = max(worst, t - last.setdefault(cell, t))
            if mask[cell]:
                last[cell] = t
        for cell in [c for c in last if not front[c]]:
            del last[cell]
    metrics = {"observed_fraction": float(np.mean(frac)) if frac else 0.0,
               "longest_gap_s": float(worst), "samples": len(frac)}
    return metrics, {"t": at, "observed_fraction": [float(x) for x in frac]}


__all__ += ["perimeter_stations", "switching_allocation", "forecast_weather", "rotation_spares"]
