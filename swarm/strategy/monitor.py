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

``mode = "static"`` is the baseline: the members fly to the dispatch's stations and stay
there; nothing is replanned (the observation and the truth are the same).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Point, Polygon
from shapely.ops import unary_union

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
#: Least distance between two stations, and how far a move passes from a UAV holding
#: still, in separations (the dispatch's STATION_SPACING and hop distance).
STATION_GAP = 1.25
HOP = 1.2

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


def _move(scenario: Scenario, env: Any, a: Array, b: Array, name: str, target: str,
          seed: Any, avoid: Array | None = None) -> tuple[Any, str, float]:
    """The timed flight a -> b (scenario units): the straight segment when the dense check
    passes it, else a leg of the mission's planner; lifted over the UAVs holding still at
    ``avoid`` by the dispatch's :func:`swarm.fleet.dispatch.lift_over` when it passes near them.
    (trajectory, route, length)."""
    from trajopt.feasibility.route import check_polyline
    from trajopt.motion.timing import time_parametrize

    from ..planning.legs import export_dt, plan_one_leg

    n = max(2, int(np.linalg.norm(b - a) / max(_spacing(scenario), 1e-9)) + 1)
    pts = np.linspace(a, b, n)
    rep, _ = check_polyline(env, pts, a, b)
    route = "straight"
    if not rep.feasible:
        leg = plan_one_leg(scenario, name, a, target, b, seed=seed, env=env)
        pts = np.asarray(leg.pso.path.dense(), float)
        route = "own"
    if avoid is not None and len(avoid):
        # over (or under) the UAVs holding still on the way, by the dispatch's own lift
        # (swarm.fleet.dispatch.lift_over); the lift at either end is flown vertically there
        from ..fleet.dispatch import lift_over

        need = HOP * scenario.fleet.separation
        far = (np.linalg.norm(avoid - a, axis=1) > need) & (np.linalg.norm(avoid - b, axis=1)
                                                            > need)
        top = float(scenario.workspace.hi[2]) - 1e-6
        q, la, lb = lift_over(pts, avoid[far], need, scenario.vehicle, scenario.scale, 0.0,
                              top)
        if q.shape != pts.shape or not np.array_equal(q, pts):
            ends = max(int(math.ceil(max(la, lb) / max(_spacing(scenario), 1e-9))), 2)
            up = np.linspace(a, q[0], ends)[:-1] if la > 0 else np.zeros((0, 3))
            down = np.linspace(q[-1], b, ends)[1:] if lb > 0 else np.zeros((0, 3))
            lifted = np.vstack([up, q, down])
            if float(lifted[:, 2].max()) <= top and check_polyline(env, lifted, a, b)[0].feasible:
                pts, route = lifted, route + "+hop"
    tr = time_parametrize(pts, scenario.vehicle, scenario.scale, max_dt=export_dt(scenario),
                          **scenario.in_wind)
    return tr, route, float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def _spacing(scenario: Scenario) -> float:
    from trajopt.terrains.terrain import sample_spacing

    s = sample_spacing(scenario.terrain)
    return s if s is not None else 0.01 * float(max(scenario.workspace.span[:2]))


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
    return plan_mission(sc, seed=seed, n_uavs=n_uavs, refine=None, dispatch=True, n_jobs=1), \
        [f.name for f in lit]


def run_monitor(scenario: Scenario, seed: int = 0, n_uavs: int | None = None, *,
                mode: str = "replan", switch_cost: float = 1.0, travel_weight: float = 0.5,
                assimilate: bool = True, leads: tuple[float, ...] = LEADS,
                progress: Callable[[str], None] | None = None) -> MonitorResult:
    """Monitor ``scenario``'s spreading fires over ``[spread] horizon`` (module text).

    ``leads``: the forecast lead times (s) the Jaccard of the burnt area is measured at,
    with and without assimilation (the measurement is not part of a cycle's time)."""
    from ..fires.allocation import quotas
    from ..fleet.deconflict import Track, prioritise, separation_check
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
    mission, first = _deployment(scenario, fires, t0, seed, n)
    disp = mission.dispatch
    env = planning_environment(scenario)
    for name in first:
        for f in fires:
            if f.name == name:
                f.located = t0 + disp.assessed[name]
    tracks = {f"uav{fl.uav}": fl.track for fl in disp.flights}
    arrive = {f"uav{fl.uav}": t0 + fl.arrive for fl in disp.flights}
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
            tr, route, length = _move(scenario, env, here, goal, "locator", f.name,
                                      np.random.SeedSequence([seed, 31, ci]))
            dep = max(mt, loc_free)
            locator = Track("locator", (*locator.pieces, (dep, tr)))
            loc_free = dep + tr.duration + scenario.fleet.assess_time
            f.located = t0 + loc_free
            flights.append({"uav": "locator", "fire": f.name, "from": here.tolist(),
                            "to": goal.tolist(), "depart": dep, "arrive": dep + tr.duration,
                            "route": route, "length": length, "delay": 0.0})
        # 2. observe at tc and assimilate
        pos = np.array([np.asarray(tracks[u].position(mt), float).reshape(3) for u in names])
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
            fc = f.forecast.copy()
            fc.advance(tc + interval / 2.0)
            ahead[f.name] = fc.perimeter()
            m0 = time.perf_counter()  # the twin experiment's measurement, not the cycle's
            for lead in leads:
                fc.advance(tc + lead)
                truth = f.truth.burnt(tc + lead)
                jac.setdefault(lead, []).append(
                    (_jaccard(fc.burnt(), truth), _jaccard(f.free.burnt(tc + lead), truth)))
            c0 += time.perf_counter() - m0
        # 4-5. stations and the allocation with a switching cost
        alloc: dict[str, Any] = {}
        if mode == "replan" and located:
            control = np.array([max(a["control"], 1e-9) for a in assessments])
            _, q = quotas(control, n)
            st_of = _distinct([perimeter_stations(scenario, ahead[f.name]) for f in located],
                              STATION_GAP * scenario.fleet.separation,
                              np.array([sf.position for sf in scenario.fires], float))
            lidx = {f.name: i for i, f in enumerate(located)}
            cur = [lidx.get(fires[on_fire[u]].name) if on_fire.get(u) is not None else None
                   for u in names]
            busy = {}
            for ui, u in enumerate(names):  # still flying: keeps its station
                if arrive[u] > mt + 1e-6 and station_now[u] is not None:
                    fname, s = station_now[u]
                    if fname in lidx and s < len(st_of[lidx[fname]]):
                        busy[ui] = (lidx[fname], s)
            pick = switching_allocation(np.asarray(q, float), st_of, pos, cur, busy,
                                        veh.cruise_speed / k, interval, switch_cost,
                                        travel_weight)
            movers, plans = [], []
            goals = {}
            for ui, u in enumerate(names):
                if pick[ui] is None or ui in busy:
                    continue
                fi, s = pick[ui]
                here = np.asarray(tracks[u].position(max(mt, arrive[u])), float).reshape(3)
                if np.linalg.norm(st_of[fi][s] - here) * k >= 1.0:
                    goals[ui] = (here, st_of[fi][s])
            still = [np.asarray(tracks[u].position(mt), float).reshape(3)
                     for ui, u in enumerate(names) if ui not in goals]
            for ui, u in enumerate(names):
                if pick[ui] is None or ui in busy:
                    continue
                fi, s = pick[ui]
                station_now[u] = (located[fi].name, s)
                on_fire[u] = idx[located[fi].name]
                if ui not in goals:
                    continue
                here, goal = goals[ui]
                # what holds still while it flies: the UAVs that stay, the locator, the
                # other movers' stations
                avoid = np.array(still + [lpos[0]] + [g for uj, (_, g) in goals.items()
                                                      if uj != ui]).reshape(-1, 3)
                tr, route, length = _move(scenario, env, here, goal, u, located[fi].name,
                                          np.random.SeedSequence([seed, ci, ui]), avoid)
                movers.append(Track(u, ((max(mt, arrive[u]) - mt, tr),)))
                plans.append((u, located[fi].name, here, goal, route, length))
            placed = _deconflict(scenario, tracks, names, locator, movers, mt, interval,
                                 prioritise)
            for (u, fname, here, goal, route, length), pl in zip(plans, placed):
                if not pl.flown:  # no departure keeps it clear: it holds where it is
                    log.warning("monitor: cycle %d: %s holds where it is: %s", ci, u,
                                pl.reason)
                    station_now[u] = None
                    continue
                dep = mt + pl.track.start_time
                pieces = tuple((t + mt, tr) for t, tr in pl.track.pieces)
                tracks[u] = Track(u, (*tracks[u].pieces, *pieces))
                arrive[u] = mt + pl.track.end_time
                flights.append({"uav": u, "fire": fname, "from": here.tolist(),
                                "to": goal.tolist(), "depart": dep, "arrive": arrive[u],
                                "route": route, "length": length, "delay": pl.delay})
            alloc = {f.name: {"quota": float(q[i]),
                              "uavs": sum(1 for p in pick if p is not None and p[0] == i),
                              "stations": len(st_of[i])} for i, f in enumerate(located)}
        elif located:  # the static plan: the dispatch's members, where they are
            alloc = {f.name: {"uavs": sum(1 for u in names if on_fire.get(u) == idx[f.name])}
                     for f in located}
        cycle_times.append(time.perf_counter() - c0)
        cycles.append({
            "time": tc, "mission_time": mt, "perimeters": perims,
            "assessments": assessments, "allocation": alloc, "flights": flights,
            "jaccard": {str(int(lead)): {"with": float(np.mean([w for w, _ in v])),
                                         "without": float(np.mean([o for _, o in v]))}
                        for lead, v in jac.items()},
            "time_s": cycle_times[-1]})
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
    t_stop = max(t_end - t0, max(tr.end_time for tr in all_tracks)) + 1.0
    sep = separation_check(all_tracks, scenario.fleet.separation,
                           speed_bound=veh.max_speed / k, t_start=0.0, t_end=t_stop)
    clear = _clearance(scenario, all_tracks, t_stop)
    tw = truth_weather(scenario, seed)
    truth = {"wind_speed": float(tw.wind_speed), "wind_from": float(tw.wind_from),
             "moisture": list(tw.moisture.as_tuple())}
    return MonitorResult(scenario, mode, mission, tuple(cycles), tuple(all_tracks), metrics,
                         sep, clear, series, truth, time.perf_counter() - t_all, land,
                         {f.name: f.truth.time_of_arrival() for f in fires}, tuple(local_per))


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
                movers: list[Any], mt: float, interval: float, prioritise: Any) -> list[Any]:
    """The dispatch's prioritised scheme over one cycle (local clock from ``mt``): the UAVs
    not moving and the locator fixed, the movers placed in turn."""
    from trajopt.motion.trajectory import Trajectory

    from ..fleet.deconflict import Track

    if not movers:
        return []
    k = scenario.scale
    veh = scenario.vehicle
    moving = {m.name for m in movers}
    span = max([interval] + [m.end_time for m in movers]) + 5.0

    def local(name: str, tr: Any) -> Any:
        t = np.linspace(mt, mt + span, int(span / 0.5) + 2)
        p = np.asarray(tr.position(t), float)
        z = np.zeros_like(p)
        return Track(name, ((0.0, Trajectory(t - mt, p, z, z, k)),))

    fixed = [local("locator", locator)] + [local(u, tracks[u]) for u in names
                                           if u not in moving]
    # each mover waits where it holds (its track's first point) until the reservation
    # table gives it a departure that keeps the separation from everything placed before
    waiting = [(m.name, m.position(np.array([m.start_time]))[0], m) for m in movers]
    return prioritise(fixed, waiting, scenario.fleet.separation, speed=veh.max_speed / k,
                      delay_step=1.0)


def _clearance(scenario: Scenario, tracks: list[Any], t_stop: float) -> dict[str, Any]:
    """The dense check (:func:`trajopt.feasibility.route.check_polyline`, the scenario's own
    clearance, ramped at each flight's ends as for a leg) of every flight of every UAV: its track
    sampled over the flight, at most one check spacing apart at full speed."""
    from trajopt.feasibility.route import check_polyline

    env = scenario.environment
    dt = max(0.05, _spacing(scenario) * scenario.scale / scenario.vehicle.max_speed)
    bad, flights, worst = [], 0, math.inf
    for tr in tracks:
        for t0, piece in tr.pieces:
            if piece.duration < 0.01:
                continue
            t = np.linspace(t0, t0 + piece.duration, int(piece.duration / dt) + 2)
            q = np.asarray(tr.position(t), float)
            rep, _ = check_polyline(env, q, q[0], q[-1])
            flights += 1
            worst = min(worst, float(rep.min_clearance))
            if not rep.feasible:
                bad.append(f"{tr.name}@{t0:.0f}s")
    return {"flights": flights, "not_clear": bad, "ok": not bad,
            "min_clearance": None if not math.isfinite(worst) else worst}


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


__all__ += ["perimeter_stations", "switching_allocation", "forecast_weather"]
