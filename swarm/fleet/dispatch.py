"""Dispatch: every member UAV flies from its base to a station at its fire, timed and kept
``separation`` from every other UAV by construction.

Fig. 6 of the paper: the locating UAV reaches a fire, the fire is assessed, and the member
UAVs allocated to it (Eq. 12) set off. Here that becomes a plan per member
(docs/swarm.md):

1. **The locator's timeline.** Each leg's flown path (refined if clear, else PSO) is
   time-parametrised under ``[vehicle]`` (:func:`trajopt.motion.timing.time_parametrize`); at each
   fire the locator hovers ``[fleet] assess_time`` seconds. A fire is *assessed* at the
   locator's arrival + assess_time, and that is when its members may take off.
2. **Pads.** Members wait on pads around their base (a square grid ``PAD_SPACING``
   separations apart, nearest first, inside the workspace, clear of the locator's flown
   path, not under a fire), spread over the bases in turn.
3. **Shared plans.** For every (base, fire) the route from above the base to the centre of
   the fire's station ring is planned once, by the mission's own leg planner
   (:func:`swarm.planning.legs.plan_one_leg`: PSO + refinement, the dense check) and timed: its
   planned flight time is the cost fed to :func:`swarm.fires.allocation.assign`, which picks which
   UAV goes where (Eq. 12's counts as the goal, travel time as the cost).
4. **Stations.** The members of a fire get stations on a ring around it (radius: the
   fire's extent + ``STANDOFF`` separations, ``RING_RISE`` separations above the fire, at
   least the clearance + the tracking margin above the ground; more rings when one does not
   hold them), at least ``STATION_SPACING`` separations *horizontally* from every other
   station, every fire point and every pad, and ``HOP`` separations from every point of the
   locator's path after the fire is assessed.
5. **Members' flights, clear of every UAV that holds still.** A vertical take-off
   ``TAKEOFF`` separations above the pad, the shared route with its ends moved to the
   member's pad and to ``ARRIVE`` separations above its station (else its own leg), lifted
   (:func:`lift_over`) where it passes within ``HOP`` separations of a point where a UAV
   holds still (every pad, every station, every fire point), and a vertical descent onto
   the station; each piece timed by :func:`trajopt.motion.timing.time_parametrize` (within the
   vehicle's limits by construction, checked by :meth:`Trajectory.check`), the route by the
   dense terrain check, the whole flight measured against the still points.
6. **Deconfliction** (:func:`swarm.fleet.deconflict.prioritise`): prioritised planning against a
   space-time reservation table (the locator first, then the members by departure), where
   a member's only freedom is to wait on its pad; the independent separation check gives
   the verdict reported in ``mission.json``'s ``separation``.

Why the search always finds a departure: the pads' columns, the stations' columns and the
fire points are at least ``STATION_SPACING`` separations apart horizontally, so a climb or a
descent at any height passes clear of all of them, and the lift makes every route clear of
them too; once every UAV placed before a member has stopped (on station, and the locator at
its last fire), only still points are left, and the member's flight keeps its distance
from each. A member whose flight cannot be made so (a lift above the ceiling, a route that
cannot be timed) is not flown: it stays on its pad and ``dispatch_summary.grounded`` says
why.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from trajopt import check_samples
from trajopt.base.errors import InputError
from trajopt.terrains.terrain import sample_spacing

from ..planning.legs import EXPORT_DT, export_dt
from ..runtime.parallel import Call, Pending, map_batches, start_batches
from ..scenarios.scenario import Scenario
from .deconflict import SeparationReport, Track, prioritise, separation_check
from .records import DispatchRecord, TimedPath

if TYPE_CHECKING:
    from trajopt.refinement.options import RefinerOptions

__all__ = ["Dispatch", "Flight", "DispatchError", "dispatch", "lift_over", "moved",
           "moved_trajectory", "pads", "start_shared",
           "stations", "STANDOFF", "ARRIVE", "RING_RISE", "PAD_SPACING", "TAKEOFF",
           "STATION_SPACING", "STREAM", "HOLD", "HOP", "MARGIN", "CEILING_ROOM",
           "SHARED_BASES", "BLEND", "TERRAIN_ROOM", "lift_clear", "timed", "Untimed"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Ring radius beyond the fire's extent, in separations.
STANDOFF = 2.0
#: Members arrive this many separations above their station and descend onto it, so that
#: on their way in they pass over the members already on station.
ARRIVE = 1.25
#: Height of the station ring above the fire point, in separations.
RING_RISE = 1.5
#: Pad grid spacing, in separations.
PAD_SPACING = 1.5
#: Vertical take-off height above the pad before the transit, in separations.
TAKEOFF = 2.0
#: Least horizontal distance between two stations, and from a station to any fire point
#: and any pad, in separations (so that a climb or descent column passes clear of them).
STATION_SPACING = 1.25
#: Along-track spacing of the members of one fire as they leave, in separations.
STREAM = 1.5
#: Seconds the check keeps watching after the last member's motion ends (all hovering).
HOLD = 5.0
#: A lifted route longer than this factor x the moved one gives way to the member's own leg.
LIFT_DETOUR = 1.5
#: A fire's members come from its nearest bases, this many (straight-line distance): one
#: shared route is planned per (base, fire), so with many bases and fires the routes
#: would be the dispatch's largest cost (4 bases x 50 fires: 200 routes).
SHARED_BASES = 2
#: Members planned per worker task (a large fire is split over the workers).
MEMBER_BATCH = 12
#: Distance a route keeps from every point where a UAV holds still (pads, stations, fire
#: points), in separations: at least what the reservation table asks (the separation x
#: (1 + MARGIN) + its Lipschitz bound, at most 0.1 separation) plus room for the spline
#: between the route's samples.
HOP = 1.2
#: Separations a station keeps under the ceiling: the arrival from above (ARRIVE) and two
#: more for the lift of the routes passing over the other stations on the way in.
CEILING_ROOM = ARRIVE + 2.0
#: Relative margin on the separation in the reservation table (swarm.fleet.deconflict).
MARGIN = 0.02
#: Clearance (separations) a route lifted clear of the terrain keeps beyond the planning
#: clearance: room for the timing's spline between its samples (0.02 left 20 of 54 lifted
#: routes of the wide benchmark clipping the terrain once timed).
TERRAIN_ROOM = 0.1
#: Samples of the vertical take-off and descent paths.
_CLIMB_SAMPLES = 25


class DispatchError(InputError):
    """A dispatch that cannot be planned as asked; the message names the cause."""


def plan_dt(scenario: Any) -> float:
    """The reservation table's time step (s): a tenth of a separation at full speed (the
    ground speed bound in the wind, :attr:`swarm.scenarios.scenario.Scenario.ground_speed_max`), at
    most 0.05 s (:func:`swarm.fleet.deconflict.prioritise`)."""
    v = scenario.ground_speed_max / scenario.scale
    return min(0.05, 0.1 * scenario.fleet.separation / v)


def need(scenario: Any) -> float:
    """The distance the reservation table asks at its grid instants (units): the separation
    x (1 + :data:`MARGIN`) + the Lipschitz bound ``v plan_dt``, ``v`` the ground speed bound
    in the wind (:attr:`swarm.scenarios.scenario.Scenario.ground_speed_max`)."""
    v = scenario.ground_speed_max / scenario.scale
    return scenario.fleet.separation * (1 + MARGIN) + v * plan_dt(scenario)


# --------------------------------------------------------------------------------------------
# timing: the flyable machinery (trajopt.motion.timing), with the vehicle of the scenario


def _vehicle(scenario: Scenario) -> Any:
    from trajopt.motion.vehicle import Vehicle

    v = getattr(scenario, "vehicle", None)
    return v if v is not None else Vehicle()


class Untimed(Exception):
    """A path the timing could not fly within the limits (the message says why)."""


def timed(samples: Array, vehicle: Any, scale: float, max_dt: float | None = None,
           air: dict[str, Any] | None = None) -> Any:
    """:func:`trajopt.motion.timing.time_parametrize` of a sampled path (scenario units; knots at
    most ``max_dt`` s apart, default the timing's own; ``air``: the scenario's
    :attr:`~swarm.scenarios.scenario.Scenario.in_wind`, the airspeed limit in its wind): within the
    vehicle's limits by construction, verified by :meth:`Trajectory.check` (in that wind).
    Raises :class:`Untimed` when the programme fails or the check does not pass."""
    from trajopt.motion.timing import MAX_DT, TimingError, time_parametrize
    from trajopt.motion.trajectory import TrajectoryError

    try:
        tr = time_parametrize(np.asarray(samples, float), vehicle, scale,
                              max_dt=MAX_DT if max_dt is None else max_dt, **(air or {}))
    except (TimingError, TrajectoryError) as e:
        raise Untimed(str(e)) from None
    if tr.solver is not None and not tr.solver.success:
        raise Untimed(f"the timing failed: {tr.solver.message}")
    rep = tr.check(vehicle, **(air or {}))
    if not rep.ok:
        raise Untimed(f"the timed path exceeds the limits: {', '.join(rep.violations)}")
    return tr


def _route_samples(path: Any, scenario: Any) -> Array:
    """A planned path's samples as the locator's legs are timed (``swarm.strategy.mission``):
    ``path.dense()`` on analytic terrain; on a DEM at the terrain's check spacing (a quarter
    cell, :func:`trajopt.base.path.export_samples`). ``path.dense()``'s absolute spacing gave
    144,000 knots on a 29 km leg of a one-arc-second tile: 10 s of timing and ~70 MB of
    polynomial pieces per member flight (issue 11's long missions)."""
    spacing = sample_spacing(scenario.terrain)
    if spacing is None:
        return np.asarray(path.dense(), float)
    from trajopt.base.path import export_samples

    return np.asarray(export_samples(path, spacing), float)


def _timed_route(samples: Array, scenario: Any) -> Any:
    """A route's samples flown in time (:func:`timed`), its knots at most :func:`export_dt`
    apart on a DEM."""
    dem = sample_spacing(scenario.terrain) is not None
    return timed(samples, _vehicle(scenario), scenario.scale,
                  export_dt(scenario) if dem else None, air=scenario.in_wind)


# --------------------------------------------------------------------------------------------
# geometry: pads and stations


def _ground(scenario: Scenario, xy: Array) -> Array:
    xy = np.asarray(xy, float).reshape(-1, 2)
    return np.asarray(scenario.terrain.height(xy[:, 0], xy[:, 1]), float)


def _required_clearance(scenario: Scenario) -> float:
    """Height above ground a hovering member keeps: the planner's clearance plus the
    vehicle's tracking margin (in scenario units)."""
    tm = float(getattr(_vehicle(scenario), "tracking_margin", 0.0)) / scenario.scale
    return float(scenario.environment.clearance) + tm


def pads(scenario: Scenario, n: int, avoid: Array | None = None, keep: float | None = None,
         discs: Array | None = None) -> tuple[Array, Array]:
    """``(pads (n, 3), base_of (n,))``: where each of ``n`` members waits (module text).

    Bases take turns; each takes its nearest free grid point (spacing ``PAD_SPACING``
    separations), inside the workspace, at the base's height above the ground, not within
    ``keep`` (default: the pad spacing) of any point of ``avoid (K, 3)`` (the locator's
    flown path), at least the pad spacing from another pad, and outside the horizontal
    ``discs (F, 3)`` (x, y, radius: the fire points, the airspace of the fires' station
    rings). Raises :class:`DispatchError` if the workspace has no room for ``n`` pads.
    """
    from scipy.spatial import cKDTree

    fl = scenario.fleet
    sep = fl.separation
    g = PAD_SPACING * sep
    keep = g if keep is None else float(keep)
    ws = scenario.workspace
    bases = np.asarray(fl.base or (scenario.start,), float)
    av = np.zeros((0, 3)) if avoid is None else np.asarray(avoid, float).reshape(-1, 3)
    av_tree = cKDTree(av) if av.size else None
    dsc = np.zeros((0, 3)) if discs is None else np.asarray(discs, float).reshape(-1, 3)
    cands = []
    per_base = int(math.ceil(n / len(bases)))
    for b in bases:
        agl = b[2] - float(_ground(scenario, b[:2])[0])
        reach = int(math.ceil(math.sqrt(per_base) + 2)) + 1
        while True:
            ij = np.arange(-reach, reach + 1)
            gx, gy = np.meshgrid(ij, ij, indexing="ij")
            xy = b[:2] + g * np.stack([gx.ravel(), gy.ravel()], axis=1)
            inside = np.all((xy >= ws.lo[:2]) & (xy <= ws.hi[:2]), axis=1)
            xy = xy[inside]
            z = _ground(scenario, xy) + agl
            pts = np.column_stack([xy, z])
            pts = pts[pts[:, 2] <= ws.hi[2] - TAKEOFF * sep]
            if av_tree is not None and len(pts):
                near = av_tree.query(pts, distance_upper_bound=keep)[0]
                pts = pts[~np.isfinite(near) | (near >= keep)]
            if len(dsc) and len(pts):
                dd = np.linalg.norm(pts[:, None, :2] - dsc[None, :, :2], axis=2)
                pts = pts[np.all(dd >= dsc[None, :, 2], axis=1)]
            order = np.argsort(np.linalg.norm(pts - b, axis=1), kind="stable")
            if len(pts) >= n or reach > 4 * math.sqrt(n) + 10:
                cands.append(pts[order])
                break
            reach *= 2
    # the bases take turns; a pad of one base must keep the pad spacing from the pads of
    # the others (a base's own grid points are the spacing apart already)
    chosen: list[Array] = []
    base_of: list[int] = []
    cell: dict[tuple[int, int], list[int]] = {}
    ptr = [0] * len(bases)

    def free(p: Array) -> bool:
        i, j = int(math.floor(p[0] / g)), int(math.floor(p[1] / g))
        for di in (-1, 0, 1):
            for dj in (-1, 0, 1):
                for q in cell.get((i + di, j + dj), ()):
                    if np.linalg.norm(p - chosen[q]) < g * (1 - 1e-9):
                        return False
        return True

    while len(chosen) < n:
        progressed = False
        for k in range(len(bases)):
            if len(chosen) >= n:
                break
            c = cands[k]
            while ptr[k] < len(c):
                p = c[ptr[k]]
                ptr[k] += 1
                if len(bases) == 1 or free(p):
                    key = (int(math.floor(p[0] / g)), int(math.floor(p[1] / g)))
                    cell.setdefault(key, []).append(len(chosen))
                    chosen.append(p)
                    base_of.append(k)
                    progressed = True
                    break
        if not progressed:
            raise DispatchError(f"fleet: room for only {len(chosen)} pads of {n} around the "
                                f"bases (pad spacing {g:g} inside the workspace)")
    return np.asarray(chosen), np.asarray(base_of, dtype=np.int64)


def _no_route(sc: Scenario, shared: dict[tuple[int, int], Any], fires: Sequence[Any],
              used: Sequence[int]) -> str:
    """Why no member can reach any fire, in one line: every route from a base to a fire is
    refused by the check; the shortest of them named, with the check's verdict, and the key
    that shapes them (``[planner] clearance``; a fixed-wing fleet is not dispatched)."""
    def length(leg: Any) -> float:
        return min(leg.pso.length, leg.refined.length if leg.refined is not None else np.inf)

    (b, fi), (leg, tr) = min(shared.items(), key=lambda kv: length(kv[1][0]))
    rep = (leg.refined if leg.refined is not None else leg.pso).report
    flight = f" in {tr.duration:.4g} s of flight" if tr is not None else ""
    return (f"dispatch: no member UAV can reach any fire: none of the {len(shared)} routes "
            f"from the {len(used)} base(s) to the {len(fires)} fires is clear (the shortest, "
            f"base {b} -> {fires[fi].name}, {length(leg):.4g} {sc.units}{flight}: "
            f"{rep.summary()}); with planner.clearance {sc.environment.clearance:g}, give "
            "the fleet bases farther from the fires or a lower clearance")


def _fire_radius(fire: Any) -> float:
    """The fire's extent about its point: the farthest perimeter vertex, else 0."""
    per = getattr(fire, "perimeter", None)
    if per is None or len(per) == 0:
        return 0.0
    xy = np.asarray(per, float).reshape(-1, 2)
    return float(np.linalg.norm(xy - np.asarray(fire.position[:2]), axis=1).max())


def ring_height(scenario: Scenario, fire: Any) -> float:
    """Height of a fire's station ring centre: :data:`RING_RISE` separations above the fire
    point, so that members crossing the ring's middle on their way to the far side pass
    over the locator hovering at the fire, not through it; and low enough under the
    ceiling for an arrival :data:`ARRIVE` separations above it and a lift over its
    neighbours (:data:`CEILING_ROOM`)."""
    sep = scenario.fleet.separation
    return float(min(fire.position[2] + RING_RISE * sep,
                     scenario.workspace.hi[2] - CEILING_ROOM * sep))


def ring_radius(scenario: Scenario, fire: Any, n: int) -> float:
    """Radius of a fire's first station ring for ``n`` members: the fire's extent +
    ``STANDOFF`` separations, and at least what ``n`` stations ``STATION_SPACING``
    separations apart need."""
    sep = scenario.fleet.separation
    r0 = _fire_radius(fire) + STANDOFF * sep
    return max(r0, STATION_SPACING * sep / (2 * math.sin(math.pi / n)) if n > 1 else 0.0)


def stations(scenario: Scenario, fire: Any, n: int, occupied: Array | None = None,
             approach: Array | None = None, avoid: Array | None = None) -> Array:
    """``(n, 3)`` stations for ``n`` members at ``fire`` (module text): at least
    ``STATION_SPACING`` separations *horizontally* from each other and from every point of
    ``occupied (M, 3)`` (other stations, fire points, pads), ``HOP`` separations from every
    point of ``avoid (K, 3)`` (the locator's path once the fire is assessed), inside the
    workspace and above the ground. Sorted far side first along ``approach`` (the
    horizontal direction the members arrive from), the order in which they should arrive.
    Raises :class:`DispatchError` if no room is found."""
    from scipy.spatial import cKDTree

    if n <= 0:
        return np.zeros((0, 3))
    sep = scenario.fleet.separation
    spacing = STATION_SPACING * sep
    ws = scenario.workspace
    c = np.asarray(fire.position, float)
    z0 = ring_height(scenario, fire)
    clear = _required_clearance(scenario)
    occ = np.zeros((0, 3)) if occupied is None else np.asarray(occupied, float).reshape(-1, 3)
    occ_tree = cKDTree(occ[:, :2]) if len(occ) else None
    av = np.zeros((0, 3)) if avoid is None else np.asarray(avoid, float).reshape(-1, 3)
    av_tree = cKDTree(av) if len(av) else None
    r0 = ring_radius(scenario, fire, n)
    top = ws.hi[2] - CEILING_ROOM * sep  # room above for the arrival and a lift

    def ring(r: float, m: int, phase: float) -> Array:
        a = phase + 2 * math.pi * np.arange(m) / m
        xy = c[:2] + r * np.stack([np.cos(a), np.sin(a)], axis=1)
        z = np.maximum(z0, _ground(scenario, xy) + clear)
        return np.column_stack([xy, z])

    def usable(p: Array, taken: list[Array]) -> bool:
        if not (np.all(p[:2] >= ws.lo[:2]) and np.all(p[:2] <= ws.hi[:2])):
            return False
        if p[2] > top:
            return False
        if occ_tree is not None and occ_tree.query(p[:2], distance_upper_bound=spacing)[0] \
                < spacing:
            return False
        if av_tree is not None and av_tree.query(p, distance_upper_bound=HOP * sep)[0] \
                < HOP * sep:
            return False
        return not taken or float(np.linalg.norm(np.asarray(taken)[:, :2] - p[:2],
                                                 axis=1).min()) >= spacing

    out: list[Array] = []
    # a station far above the ring (on a hillside) makes long climbs: first look for stations
    # within two separations of the ring height, then anywhere above the ground
    for high in (2.0 * sep, math.inf):
        # evenly spaced on the first ring when the whole group fits (a few phases tried)
        for phase in np.linspace(0, 2 * math.pi / max(n, 1), 8, endpoint=False):
            taken: list[Array] = []
            for p in ring(r0, n, float(phase)):
                if p[2] - z0 <= high and usable(p, taken):
                    taken.append(p)
            if len(taken) == n:
                out = taken
                break
        if out:
            break
        # rings outward from the standoff (not from the one ring's radius, which for a big
        # group leaves the whole disc inside it empty), greedy, densest spacing
        r1 = r = _fire_radius(fire) + STANDOFF * sep
        for _ in range(60):
            m = max(int(2 * math.pi * r / spacing), 1)
            for p in ring(r, m, 0.5 * (r - r1) / max(r, 1e-9)):
                if len(out) < n and p[2] - z0 <= high and usable(p, out):
                    out.append(p)
            if len(out) >= n:
                break
            r += 1.5 * sep
        if len(out) >= n:
            break
        out = []
    if len(out) < n:
        raise DispatchError(f"fleet: no room for {n} stations at fire {fire.name} (spacing "
                            f"{spacing:g} inside the workspace)")
    st = np.asarray(out)
    if approach is not None and np.linalg.norm(approach[:2]) > 1e-9:
        u = np.asarray(approach[:2], float) / np.linalg.norm(approach[:2])
        st = st[np.argsort(-((st[:, :2] - c[:2]) @ u), kind="stable")]
    return st


# --------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True, eq=False)
class Flight:
    """One member's plan: ``uav`` id, its ``fire``, ``base`` index, ``pad`` (where it waits),
    ``station``; ``depart``/``arrive`` (s, mission time) after deconfliction; ``delay`` the
    departure delay the reservation table gave it; the :class:`swarm.fleet.deconflict.Track`
    flown; ``route`` "shared" (the (base, fire) plan moved to its ends), "shared-lifted"
    (lifted clear of the terrain) or "own" (its own leg); ``length`` of the flown route
    (units); ``hop`` whether it was lifted over UAVs holding still; ``scp`` is always 0 (no
    flight is reshaped after it is timed; kept for mission.json's readers)."""

    uav: int
    fire: str
    base: int
    pad: tuple[float, float, float]
    station: tuple[float, float, float]
    depart: float
    arrive: float
    delay: float
    track: Track
    route: str
    length: float
    scp: int = 0
    limits: Any = None  # trajopt.motion.trajectory.LimitReport of the flown track (0.01 s samples)
    hop: bool = False  # lifted over UAVs holding still on its way (lift_over)
    energy: Any = None  # swarm.planning.endurance.flight_energy: Wh out, hold, back; battery states

    def samples(self, dt: float = 0.1) -> tuple[Array, Array]:
        """``(t, positions)`` from take-off to the end of its last motion, ``dt`` apart."""
        t1 = max(self.arrive, self.track.end_time)
        k = max(int(math.ceil((t1 - self.depart) / dt)), 1)
        t = np.linspace(self.depart, t1, k + 1)
        return t, self.track.position(t)

    def record(self, dt: float | None = None) -> DispatchRecord:
        """Its ``mission.json`` entry (:class:`swarm.fleet.records.DispatchRecord`, the one
        type a written and a read dispatch entry share): the track sampled every
        :data:`EXPORT_DT` s (the bound for finite-difference checks, docs/mission-json.md)."""
        t, p = self.samples(EXPORT_DT if dt is None else dt)
        return DispatchRecord(
            self.uav, self.fire, self.pad, self.station, self.depart, self.arrive,
            TimedPath(t, p), base_index=self.base, delay=self.delay, route=self.route,
            hop=self.hop, length=self.length, scp_windows=self.scp,
            limits=None if self.limits is None else self.limits.to_dict(),
            energy=self.energy)

    def to_dict(self, dt: float | None = None) -> dict[str, Any]:
        """``mission.json``'s ``dispatch[i]``: :meth:`record`'s."""
        return self.record(dt).to_dict()


@dataclass(frozen=True, eq=False)
class Dispatch:
    """The members' dispatch: ``flights`` (by uav id), the locator's :class:`Track` and per
    fire (visiting order) its ``arrivals``, ``assessed`` and ``covered`` times (the last
    member on station), ``uncovered`` (fire: why it is not covered); ``separation`` the
    independent check's :class:`swarm.fleet.deconflict.SeparationReport`; ``assignment`` (the
    :class:`swarm.fires.allocation.Assignment`); ``shared`` per (base, fire) route length and
    duration; ``grounded`` the members that stay on their pads (uav, fire, pad, reason);
    ``timings`` wall time per step (s)."""

    flights: tuple[Flight, ...]
    locator: Track
    arrivals: dict[str, float]
    assessed: dict[str, float]
    covered: dict[str, float]
    separation: SeparationReport
    assignment: Any
    shared: tuple[dict[str, Any], ...]
    timings: dict[str, float]
    t_end: float
    uncovered: dict[str, str] | None = None
    grounded: tuple[dict[str, Any], ...] = ()
    energy: Any = None  # the assignment's energy rule and the sorties' budget (to_dict)

    @property
    def conflicts(self) -> int:
        return self.separation.conflicts

    def locator_samples(self, dt: float = 0.1) -> tuple[Array, Array]:
        k = max(int(math.ceil(self.t_end / dt)), 1)
        t = np.linspace(0.0, self.t_end, k + 1)
        return t, self.locator.position(t)

    def to_dict(self, dt: float = EXPORT_DT) -> dict[str, Any]:
        """``mission.json``'s ``dispatch``, ``covered``, ``locator``, ``separation`` and
        ``dispatch_summary`` (docs/swarm.md); the tracks ``dt`` seconds apart."""
        t, p = self.locator_samples(dt)
        a = self.assignment
        return {
            "dispatch": [f.to_dict(dt) for f in self.flights],
            "covered": dict(self.covered),
            "locator": {"arrive": dict(self.arrivals), "assessed": dict(self.assessed),
                        "trajectory": {"t": t.tolist(), "position": p.tolist()}},
            "separation": self.separation.to_dict(),
            "dispatch_summary": {
                "uavs": len(self.flights),
                "assignment": None if a is None else {
                    "success": a.success, "message": a.message, "counts": list(a.counts),
                    "targets": list(a.targets), "travel_s": a.travel, "notes": list(a.notes)},
                "shared_routes": list(self.shared),
                "own_routes": sum(f.route == "own" for f in self.flights),
                "hopped": sum(f.hop for f in self.flights),
                "delayed": sum(f.delay > 0 for f in self.flights),
                "scp_windows": sum(f.scp for f in self.flights),
                "over_limits": [f.uav for f in self.flights
                                if f.limits is not None and not f.limits.ok],
                "max_delay": max((f.delay for f in self.flights), default=0.0),
                "grounded": [dict(g) for g in self.grounded],
                "uncovered": dict(self.uncovered or {}),
                "end": self.t_end,
                "timings_s": dict(self.timings),
                **({} if self.energy is None else {"energy": dict(self.energy)}),
            },
        }


# --------------------------------------------------------------------------------------------
# the steps


def locator_track(mission: Any, vehicle: Any) -> tuple[Track, dict[str, float], dict[str, float]]:
    """The locator's :class:`Track` over the mission's legs (each flown path timed, a hover of
    ``assess_time`` at every fire) and the arrival / assessed time per fire."""
    sc = mission.scenario
    at = sc.fleet.assess_time
    pieces = []
    arrivals, assessed = {}, {}
    t = 0.0
    for leg in mission.legs:
        tr = getattr(leg, "trajectory", None)
        if tr is None:
            tr = _timed_route(_route_samples(leg.best_path, sc), sc)
        pieces.append((t, tr))
        t += tr.duration
        arrivals[leg.target] = t
        t += at
        assessed[leg.target] = t
    return Track("locator", tuple(pieces)), arrivals, assessed


def _plan_shared(scenario: Scenario, jobs: list[tuple[int, int, Array, Array, str]],
                 seed: int, refine: str, refine_options: Mapping[str, Any] | RefinerOptions | None,
                 starts: tuple[str, ...], pso_seeds: int
                 ) -> list[tuple[int, int, Any, Array, Any]]:
    """Plan and time the (base, fire) routes of ``jobs`` (one worker's share): ``(base,
    fire, leg, samples, trajectory or None)`` (None: it could not be timed)."""
    from ..planning.legs import plan_one_leg

    out = []
    for b, f, a, z, name in jobs:
        leg = plan_one_leg(scenario, f"base{b}", a, name, z,
                           seed=np.random.SeedSequence([int(seed), 104729, b, f]),
                           refine=refine, refine_options=refine_options,
                           refine_starts=starts, pso_seeds=pso_seeds)
        samples = _route_samples(leg.best_path, scenario)
        try:
            tr = _timed_route(samples, scenario)
        except Untimed as e:
            log.warning("dispatch: route base%d -> %s: %s", b, name, e)
            tr = None
        out.append((b, f, leg, samples, tr))
    return out


def _shared_jobs(scenario: Scenario, n: int) -> list[list[tuple[int, int, Array, Array, str]]]:
    """The (base, fire) routes to plan, one batch per fire: from the tops of the bases that
    get pads (the first ``n``, in turn) to each fire's ring centre, from its
    :data:`SHARED_BASES` nearest bases."""
    sc = scenario
    sep = sc.fleet.separation
    bases = np.asarray(sc.fleet.base or (sc.start,), float)
    used = np.arange(min(int(n), len(bases)))
    fires = list(sc.fires)
    hubs = np.array([[f.position[0], f.position[1], ring_height(sc, f)] for f in fires])
    jobs = []
    for fi in range(len(fires)):
        near = used[np.argsort(np.linalg.norm(bases[used, :2] - hubs[fi, :2], axis=1),
                               kind="stable")[:SHARED_BASES]]
        jobs.append([(int(b), fi, bases[b] + [0.0, 0.0, TAKEOFF * sep], hubs[fi],
                      fires[fi].name) for b in sorted(near)])
    return jobs


def start_shared(scenario: Scenario, n: int, seed: int, refine: str, *, n_jobs: int = -1,
                 dask: str | None = None,
                 refine_options: Mapping[str, Any] | RefinerOptions | None = None,
                 refine_starts: tuple[str, ...] = ("pso",), pso_seeds: int = 1,
                 wait: bool = False) -> Pending:
    """The shared routes of a dispatch of ``n`` members (:func:`_shared_jobs`, planned by
    :func:`_plan_shared`): started at once on the workers (:func:`swarm.runtime.parallel.
    start_batches`), so that :func:`swarm.strategy.mission.plan_mission` plans the locator's legs
    meanwhile; ``wait`` plans them now (:func:`swarm.runtime.parallel.map_batches`, which keeps
    little work in this process). They depend on the scenario and the fleet only, not on
    the locator's legs. Pass the result to :func:`dispatch` (``prefetched``)."""
    call = Call(_plan_shared, scenario, int(seed), refine, refine_options, refine_starts,
                pso_seeds)
    jobs = _shared_jobs(scenario, n)
    if wait:
        out = map_batches(call, jobs, n_jobs, dask)
        return Pending(lambda: out)
    return start_batches(call, jobs, n_jobs, dask)


def _arc(p: Array) -> Array:
    """Cumulative arc length of the polyline ``p (N, 3)`` (0 first)."""
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


#: The end offsets of a moved route fade out over this many times their length (or four
#: separations, at most half the route): the route leaves the shared one gently (a slope of
#: about 1/3 of the way along) and is back on it soon, where the shared route was planned.
BLEND = 3.0


def _fade(s: Array, d0: Array, d1: Array, L: float, sep: float
          ) -> tuple[Array, Array, Array, Array, Array, Array]:
    """The start offset's weight ``1 - S(s / l0)`` and the end offset's ``S((s - L + l1) /
    l1)`` at arc lengths ``s`` and their first two derivatives in ``s``: ``S`` the
    smootherstep ``6x^5 - 15x^4 + 10x^3`` (zero slope and curvature at both ends), ``l =
    min(L / 2, max(BLEND |d|, 4 sep))``."""
    out = []
    for d, x0, sign in ((d0, 0.0, -1.0), (d1, None, 1.0)):
        length = min(0.5 * L, max(BLEND * float(np.linalg.norm(d)), 4.0 * sep, 1e-9))
        x = np.clip((s if x0 is not None else s - (L - length)) / length, 0.0, 1.0)
        S = x**3 * (10 - 15 * x + 6 * x * x)
        S1 = 30 * x * x * (1 - x) ** 2 / length
        S2 = 60 * x * (1 - x) * (1 - 2 * x) / length**2
        out += [1 - S, -S1, -S2] if sign < 0 else [S, S1, S2]
    return tuple(out)  # type: ignore[return-value]


def moved(samples: Array, d0: Array, d1: Array, sep: float) -> Array:
    """The shared route ``samples (N, 3)`` with its ends moved by ``d0`` (start) and ``d1``
    (end): ``P + B0(s) d0 + B1(s) d1``, the weights fading along the arc ``s`` near each
    end (:func:`_fade`)."""
    p = np.asarray(samples, float)
    cum = _arc(p)
    b0, _, _, b1, _, _ = _fade(cum, np.asarray(d0, float), np.asarray(d1, float),
                               float(cum[-1]), sep)
    return p + b0[:, None] * np.asarray(d0, float) + b1[:, None] * np.asarray(d1, float)


def _arc_of(tr: Any, t: Array) -> tuple[Array, Array, Array, float]:
    """Arc length ``s(t)`` of a trajectory (scenario units) and its first two time
    derivatives at ``t``: ``s' = |v|``, ``s'' = v . a / |v|``; and the whole length."""
    fine = np.linspace(0.0, tr.duration, max(4 * len(tr.times), 200))
    cum = _arc(tr.position(fine))
    v = tr.velocity(t) / tr.scale
    acc = tr.acceleration(t) / tr.scale
    sp = np.linalg.norm(v, axis=1)
    at = np.where(sp > 1e-9, (v * acc).sum(axis=1) / np.maximum(sp, 1e-12),
                  np.linalg.norm(acc, axis=1) * np.where(t < tr.duration / 2, 1.0, -1.0))
    return np.interp(t, fine, cum), sp, at, float(cum[-1])


def moved_trajectory(tr: Any, d0: Array, d1: Array, vehicle: Any, sep: float,
                     max_stretch: float = 1.02) -> Any | None:
    """The shared trajectory ``tr`` with its ends moved by ``d0`` and ``d1`` (the route of
    :func:`moved`, its profile kept): knots ``P_s + B0(s) d0 + B1(s) d1`` with the chain
    rule's velocities and accelerations (``s`` the arc length, :func:`_arc_of`), then
    slowed uniformly by the least factor that brings the exact speed, acceleration, climb
    and descent of the resulting curve (at its knots and 15 instants between each two)
    within the limits (a uniform time scaling divides speeds by the factor and
    accelerations by its square, exactly). None if that factor exceeds ``max_stretch``:
    then the moved route is timed anew (a faster flight). Saves the speed-profile
    programme for the members whose ends are near the shared route's."""
    from trajopt.motion.trajectory import Trajectory

    t = np.asarray(tr.times, float)
    if t.size < 2:
        return None
    s, s1, s2, L = _arc_of(tr, t)
    if L <= 0:
        return None
    d0, d1 = np.asarray(d0, float), np.asarray(d1, float)
    b0, b01, b02, b1, b11, b12 = _fade(s, d0, d1, L, sep)
    off1 = b01[:, None] * d0 + b11[:, None] * d1          # d offset / ds
    off2 = b02[:, None] * d0 + b12[:, None] * d1          # d2 offset / ds2
    pos = tr.positions + b0[:, None] * d0 + b1[:, None] * d1
    vel = tr.velocities + off1 * s1[:, None] * tr.scale
    acc = tr.accelerations + (off2 * (s1 * s1)[:, None] + off1 * s2[:, None]) * tr.scale
    out = Trajectory(t, pos, vel, acc, tr.scale)
    tt = np.concatenate([t, (t[:-1, None] + np.diff(t)[:, None] * np.linspace(0, 1, 17)[1:-1]
                             ).ravel()])
    v, a = out.velocity(tt), out.acceleration(tt)
    k = max(1.0, float(np.linalg.norm(v, axis=1).max()) / vehicle.cruise_speed,
            math.sqrt(float(np.linalg.norm(a, axis=1).max()) / vehicle.max_accel),
            float(v[:, 2].max()) / vehicle.max_climb_rate,
            float(-v[:, 2].min()) / vehicle.max_descent_rate) * (1 + 1e-4)
    if k > max_stretch:
        return None
    return Trajectory(t * k, pos, vel / k, acc / (k * k), tr.scale)


def lift_clear(env: Any, samples: Array, margin: float, vehicle: Any, scale: float,
               spacing: float, start: Array | None = None, end: Array | None = None
               ) -> tuple[Array, float, float] | None:
    """The route ``samples (N, 3)`` lifted where it is not clear of the terrain: ``(lifted
    samples, lift at the start, lift at the end)``, or None if the lifted route is still not
    clear (the dense check; e.g. under the ceiling). On a resampling ``spacing`` apart the
    deficit ``margin - slack`` (the dense check's slack, its endpoint ramp included) is
    joined by the same ramps as :func:`lift_over`'s (:func:`_smooth_lift`); not tapered at
    the ends, where the vertical take-off and descent make up what it leaves. The
    clearance ramps from ``start`` and ``end`` (default the route's ends; a member's pad
    and station: its flight's ends)."""
    p = np.asarray(samples, float)
    a = p[0] if start is None else np.asarray(start, float)
    b = p[-1] if end is None else np.asarray(end, float)
    if check_samples(env, p, a, b).feasible:
        return p, 0.0, 0.0
    cum = _arc(p)
    m = max(int(math.ceil(cum[-1] / max(spacing, 1e-9))), 8)
    su = np.linspace(0.0, cum[-1], m + 1)
    h = su[1] - su[0]
    pu = np.stack([np.interp(su, cum, p[:, k]) for k in range(3)], axis=1)
    g, sigma, extra = _ramp_shape(vehicle, scale, 4 * h)
    lift = np.zeros(len(su))
    q = p
    for _ in range(3):  # what the dense check still finds between the samples: again
        slack = env.clearance_of(pu + np.c_[np.zeros((len(su), 2)), lift], a, b)
        deficit = np.where(slack < margin, lift + margin - slack, 0.0)
        if not (deficit > lift).any():
            break
        lift = _smooth_lift(np.maximum(deficit, lift), pu[:, 2], h, g, sigma, 0.0, 1e-3 * h)
        q = _resampled(p, cum, su, lift, h)
        if check_samples(env, q, a, b).feasible:
            return q, float(lift[0]), float(lift[-1])
        margin *= 2
    return None


def _ramp_envelope(req: Array, z0: Array, rise: float) -> Array:
    """The lowest height profile above ``req`` (absolute heights; ``-inf`` where nothing is
    asked) that climbs, per sample, at most the route ``z0``'s own climb + ``rise``, and
    sinks at most its own descent + ``rise``: a lifted route may always fly level, and
    ramps up or down ``rise`` per sample faster than the route itself. With the climb and
    descent budgets ``U`` and ``D`` (their running sums) it is ``max(max_{k >= i} (req_k -
    U_k) + U_i, max_{k <= i} (req_k + D_k) - D_i)``, by running maxima (O(n))."""
    dz = np.diff(z0)
    U = np.r_[0.0, np.cumsum(np.maximum(dz, 0.0) + rise)]
    D = np.r_[0.0, np.cumsum(np.maximum(-dz, 0.0) + rise)]
    after = (np.maximum.accumulate((req - U)[::-1]))[::-1] + U  # to reach a later ask
    before = np.maximum.accumulate(req + D) - D                 # coming down from one
    return np.maximum(after, before)


def _ramp_shape(vehicle: Any, scale: float, floor: float) -> tuple[float, float, float]:
    """The lifts' ramps: ``(g, sigma, extra)``: the steepest extra climb or descent ``g`` (80
    % of the smaller of the climb and descent rates over the cruise speed: flown at cruise
    speed), the Gaussian that rounds a ramp's corners (so that the vertical acceleration
    at cruise speed there is at most 0.75 ``max_accel``; at least ``floor``) and what it
    takes off a corner's height, ``0.8 g sigma``."""
    v, a = vehicle.cruise_speed / scale, vehicle.max_accel / scale
    g = 0.8 * min(vehicle.max_climb_rate, vehicle.max_descent_rate) / vehicle.cruise_speed
    sigma = max(floor, 2.0 * g * v * v / (0.75 * a * math.sqrt(2 * math.pi)))
    return g, sigma, 0.8 * g * sigma


def _smooth_lift(want: Array, z0: Array, h: float, g: float, sigma: float, extra: float,
                 tail: float) -> Array:
    """The least smooth lift at least ``want`` (per sample ``h`` apart along the route, whose
    heights are ``z0``): the heights asked (+ ``extra``) joined by :func:`_ramp_envelope`'s
    ramps, smoothed by a Gaussian of ``sigma``, its far tails (below ``tail``) cut
    continuously, and never below ``want``."""
    from scipy.ndimage import gaussian_filter1d

    req = np.where(want > 0, z0 + want + extra, -np.inf)
    env = np.maximum(_ramp_envelope(req, z0, g * h) - z0, 0.0)
    env = np.maximum(gaussian_filter1d(env, sigma / h, mode="nearest") - tail, 0.0)
    return np.maximum(env, want)


def _resampled(p: Array, cum: Array, su: Array, lift: Array, h: float) -> Array:
    """The route ``p`` (arc lengths ``cum``) with ``lift`` (given on the uniform arc
    lengths ``su``, ``h`` apart) added: the resampling's points where (or beside where) it
    is lifted, the route's own samples elsewhere (none within half a step of a resampled
    point: two samples almost on top of each other, one on the polyline and one on the
    route, make a kink the speed profile crawls through)."""
    from scipy.ndimage import maximum_filter1d

    near = maximum_filter1d((lift > 0).astype(np.int8), 5, mode="nearest") > 0
    if not near.any():
        return p
    lo_s, hi_s = su[near].min() - 0.5 * h, su[near].max() + 0.5 * h
    runs = np.split(np.nonzero(near)[0], np.nonzero(np.diff(np.nonzero(near)[0]) > 1)[0] + 1)
    own = np.ones(len(cum), dtype=bool)
    for r in runs:
        own &= ~((cum > su[r[0]] - 0.5 * h) & (cum < su[r[-1]] + 0.5 * h))
    own[[0, -1]] = own[[0, -1]] | (cum[[0, -1]] < lo_s) | (cum[[0, -1]] > hi_s)
    s_out = np.union1d(cum[own], su[near])
    q = np.stack([np.interp(s_out, cum, p[:, k]) for k in range(3)], axis=1)
    q[:, 2] += np.interp(s_out, su, lift)
    return q


def lift_over(samples: Array, points: Array, clearance: float, vehicle: Any, scale: float,
              quantum: float = 0.0, ceiling: float = math.inf) -> tuple[Array, float, float]:
    """The route ``samples (N, 3)`` lifted over every point of ``points (M, 3)`` it passes
    within ``clearance`` of horizontally, so that it passes at least ``clearance`` from
    each: ``(lifted samples, lift at the start, lift at the end)``.

    On a uniform resampling of the route along its arc (a tenth of the clearance apart),
    each pass through a point's disc (the samples ``dh < clearance`` from it
    horizontally) goes either under the point, the whole pass at least ``sqrt(clearance^2
    - dh^2)`` below it, or over it, the whole pass that much above it (a route climbing
    past a point within its disc cannot be under it at one sample and over it at the
    next). A pass that is not under counts; the heights they ask are joined by ramps
    (:func:`_ramp_envelope`) that climb or sink at most ``g`` (80 % of the vehicle's climb
    or descent rate over its cruise speed, the smaller: the vehicle flies them at cruise
    speed) faster than the route itself, and may fly level (a route that climbs by itself
    needs less lift further on), and the lift is smoothed by a Gaussian of
    ``sigma`` (so that the vertical acceleration at cruise speed over a ramp's corner is
    at most 0.75 ``max_accel``; the heights asked are raised by ``0.8 g sigma``, what the
    smoothing takes off a corner, and the lift never below them). A point the lift brings
    the route up to (within a tenth of the clearance of its band) is passed over too,
    which may reach another: repeated until none is left (a lift that stopped short of a
    point it passes under would have a kink, and the spline through it overshoots). The
    horizontal path is unchanged, so the distances it was computed from still hold. The
    lift is not tapered at the ends: the vertical take-off and the descent onto the
    station make up what it leaves there; with
    ``quantum`` > 0 the lift at each end is raised to a multiple of it (not above
    ``ceiling``), so that those vertical flights come in few heights (each timed once).
    The samples returned are the route's own and, where it is lifted, the resampling's.
    """
    from scipy.spatial import cKDTree

    p = np.asarray(samples, float)
    pts = np.asarray(points, float).reshape(-1, 3)
    cum = _arc(p)
    if not len(pts) or cum[-1] <= 0:
        return p, 0.0, 0.0
    m = int(math.ceil(cum[-1] / (0.1 * clearance)))
    su = np.linspace(0.0, cum[-1], m + 1)
    h = su[1] - su[0]
    pu = np.stack([np.interp(su, cum, p[:, k]) for k in range(3)], axis=1)
    pairs = cKDTree(pu[:, :2]).sparse_distance_matrix(cKDTree(pts[:, :2]), clearance,
                                                      output_type="ndarray")
    if not len(pairs):
        return p, 0.0, 0.0
    order = np.lexsort((pairs["i"], pairs["j"]))  # by point, then along the route
    i, j, dh = pairs["i"][order], pairs["j"][order], pairs["v"][order]
    first = np.r_[True, (np.diff(j) != 0) | (np.diff(i) != 1)]
    run = np.cumsum(first) - 1
    starts = np.nonzero(first)[0]
    half = np.sqrt(np.maximum(clearance**2 - dh**2, 0.0))
    over = pts[j, 2] + half - pu[i, 2]  # the lift that passes the pair's point above it
    under = pts[j, 2] - half            # the route is clear below this
    g, sigma, extra = _ramp_shape(vehicle, scale, clearance)
    z0 = pu[:, 2]
    lift = np.zeros(len(su))
    slack = 0.1 * clearance  # room for the spline between the samples
    for _ in range(12):
        above = (z0[i] + lift[i] > under - slack).astype(np.int8)
        active = (np.maximum.reduceat(above, starts) > 0)[run]
        deficit = np.zeros(len(su))
        np.maximum.at(deficit, i[active], over[active])
        if not (deficit > lift * (1 + 1e-9) + 1e-12).any():
            break
        lift = _smooth_lift(np.maximum(deficit, lift), z0, h, g, sigma, extra,
                            1e-3 * clearance)
    if not (lift > 0).any():
        return p, 0.0, 0.0
    ends = [float(lift[0]), float(lift[-1])]
    if quantum > 0:
        for k, dist in ((0, su), (1, su[-1] - su)):
            if ends[k] > 0:
                lq = math.ceil(ends[k] / quantum - 1e-9) * quantum
                if pu[-k, 2] + lq > ceiling:  # no room under the ceiling: the exact lift
                    continue
                x = np.clip(1.0 - dist * g / max(lq, 1e-9), 0.0, 1.0)
                lift += (lq - ends[k]) * x * x * (3 - 2 * x)
                ends[k] = lq
        lift[0], lift[-1] = ends
    return _resampled(p, cum, su, lift, h), ends[0], ends[1]


def _spacing(scenario: Any, samples: Array) -> float:
    """The resampling step of a terrain lift: the route's median sample spacing, at most a
    DEM's check spacing (a quarter cell)."""
    seg = np.linalg.norm(np.diff(np.asarray(samples, float), axis=0), axis=1)
    h = float(np.median(seg)) if seg.size else 1.0
    cs = sample_spacing(scenario.terrain)
    return min(h, cs) if cs is not None else h


def _chord(p: Array) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(p, float), axis=0), axis=1).sum())


@lru_cache(maxsize=512)
def _vertical_at(dz: float, vehicle: Any, scale: float) -> Any:
    return timed(np.linspace(np.zeros(3), [0.0, 0.0, dz], _CLIMB_SAMPLES), vehicle, scale)


def _vertical(dz: float, vehicle: Any, scale: float) -> Any:
    """A rest-to-rest vertical flight of ``dz`` units (up if > 0, down if < 0) from the
    origin, timed once per height and vehicle in a process."""
    return _vertical_at(round(float(dz), 9), vehicle, float(scale))


def _translated(tr: Any, d: Array) -> Any:
    from trajopt.motion.trajectory import Trajectory

    return Trajectory(tr.times, tr.positions + d, tr.velocities, tr.accelerations, tr.scale,
                      tr.solver)


def _clearance_of_flight(pieces: Sequence[Any], points: Array, spacing: float,
                         v_max: float, reach: float) -> float:
    """A lower bound of the least distance from the flight (its timed ``pieces``) to
    ``points``, exact to ``spacing`` where it is below ``reach``: each piece sampled 20
    ``spacing`` of flight apart, and ``spacing`` apart around the samples that come within
    ``reach`` + that step (a point of the flight lies within half a step of a sample)."""
    from scipy.spatial import cKDTree

    if not len(points):
        return math.inf
    tree = cKDTree(points)
    best = math.inf
    for tr in pieces:
        dt = max(20 * spacing / max(v_max, 1e-9), 1e-4)
        t = tr.sample(dt)
        d = tree.query(tr.position(t))[0]
        step = 20 * spacing
        close = np.nonzero(d < reach + step)[0]
        far = np.ones(d.size, dtype=bool)
        far[close] = False
        if far.any():  # no point of the flight near these samples comes within reach
            best = min(best, float(d[far].min()) - step / 2)
        if close.size:  # 41 instants across the two steps around each close sample
            lo = t[np.maximum(close - 1, 0)]
            hi = t[np.minimum(close + 1, len(t) - 1)]
            fine = np.unique((lo[:, None] + (hi - lo)[:, None] * np.linspace(0, 1, 41)).ravel())
            best = min(best, float(tree.query(tr.position(fine))[0].min()) - spacing)
    return best


def _plan_members(scenario: Scenario, members: list[dict[str, Any]], seed: int,
                  refine: str, refine_options: Mapping[str, Any] | RefinerOptions | None,
                  starts: tuple[str, ...], pso_seeds: int, still: Array,
                  need_m: float) -> list[dict[str, Any]]:
    """Flights for the members of one batch (one worker's share), module text step 5: the
    shared (base, fire) route moved to the member's ends (lifted clear of the terrain where
    it clips it, else the member's own leg), lifted over the points where UAVs hold still
    (``still``: every pad, then every station, in uav order, then the fire points), timed
    piece by piece, and measured: its least distance to those points (its own pad and
    station aside) must be at least ``need_m``, the reservation table's. A member for which
    that fails is returned with ``reason`` set (it stays on its pad)."""
    from ..planning.legs import plan_one_leg, planning_environment

    veh = _vehicle(scenario)
    sc = scenario
    sep = sc.fleet.separation
    env = planning_environment(sc)  # the mission's rule: clearance + tracking margin
    n = int(members[0]["n"]) if members else 0
    v_max = sc.ground_speed_max / sc.scale  # over the ground, in the wind
    top_z = sc.workspace.hi[2] - 1e-6
    air = sc.in_wind
    out = []
    for m in members:
        u = int(m["uav"])
        pad, top, st = m["pad"], m["top"], m["station"]
        above = st + np.array([0.0, 0.0, m["rise"]])  # arrival from above, then straight down
        mask = np.ones(len(still), dtype=bool)
        mask[[u, n + u]] = False  # its own pad and station
        others = still[mask]
        tries: list[tuple[str, Array | None, float, float]] = []
        base = moved(m["shared_samples"], top - m["from"], above - m["to"], sep)
        # every terrain check of the transit with the clearance ramp of the whole flight,
        # from the pad to the station
        if check_samples(env, base, pad, st).feasible:
            tries.append(("shared", base, 0.0, 0.0))
        else:  # lift the moved route clear of the terrain where it clips it
            lifted = lift_clear(env, base, TERRAIN_ROOM * sep, veh, sc.scale, _spacing(sc, base),
                                pad, st)
            if lifted is not None and _chord(lifted[0]) <= LIFT_DETOUR * _chord(base):
                tries.append(("shared-lifted", *lifted))
        tries.append(("own", None, 0.0, 0.0))
        reason = "no route"
        row = None
        relifted: Any = None  # a timed route that clipped the terrain, lifted, tried again
        was_hop = False
        for route, path, l0, l1 in tries:
            if reason != "no route":
                log.debug("dispatch: uav%d: %s", u, reason)
            if path is None:  # the member's own leg (lifted clear of the terrain if need be)
                leg = plan_one_leg(sc, f"pad{u}", top, m["fire"], above,
                                   seed=np.random.SeedSequence([int(seed), 15485863, u]),
                                   refine=refine, refine_options=refine_options,
                                   refine_starts=starts, pso_seeds=pso_seeds)
                path = _route_samples(leg.best_path, sc)
                lifted = lift_clear(env, path, TERRAIN_ROOM * sep, veh, sc.scale,
                                    _spacing(sc, path), pad, st)
                if lifted is None:
                    reason = f"its own leg to {m['fire']} is not clear of the terrain"
                    continue
                path, l0, l1 = lifted
            q, la, lb = lift_over(path, others, HOP * sep, veh, sc.scale, 0.25 * sep,
                                  top_z)
            la, lb = la + l0, lb + l1
            hop = q.shape != path.shape or not np.array_equal(q, path) or (
                was_hop and path is relifted)
            if q[:, 2].max() > top_z:
                reason = (f"lifting its {route} route over the UAVs holding still takes it "
                          f"above the ceiling")
                continue
            if hop and not check_samples(env, q, pad, st).feasible:
                reason = f"its {route} route lifted over the UAVs holding still clips the terrain"
                continue
            try:
                climb = _translated(_vertical(TAKEOFF * sep + la, veh, sc.scale),
                                    pad)
                transit = None
                if route == "shared" and not hop and m["shared_traj"] is not None:
                    transit = moved_trajectory(m["shared_traj"], top - m["from"],
                                               above - m["to"], veh, sep)
                    if transit is not None and not transit.check(veh, **air).ok:
                        transit = None
                if transit is None:
                    transit = _timed_route(q, sc)
                # the flown curve (the timing's spline through the samples), as the route was
                flown = transit.position(transit.sample(max(transit.duration / len(q), 1e-3)))
                if not check_samples(env, flown, pad, st).feasible:
                    reason = f"its {route} route, timed, clips the terrain"
                    # the flown curve lifted clear where it clips (with the terrain room),
                    # tried before the member's own leg: the spline between the samples of
                    # a route over a rough DEM may dip under where its samples do not
                    if route != "own" and relifted is None:
                        relift = lift_clear(env, flown, TERRAIN_ROOM * sep, veh, sc.scale,
                                            _spacing(sc, flown), pad, st)
                        if relift is not None and \
                                _chord(relift[0]) <= LIFT_DETOUR * _chord(base):
                            relifted, was_hop = relift[0], hop
                            tries.insert(len(tries) - 1, ("shared-lifted", relift[0],
                                                          la + relift[1], lb + relift[2]))
                    continue
                down = m["rise"] + lb
                descent = _translated(_vertical(-down, veh, sc.scale),
                                      st + np.array([0.0, 0.0, down])) if down > 0 else None
            except Untimed as e:
                reason = f"its {route} route cannot be timed: {e}"
                continue
            pieces = [climb, transit] + ([descent] if descent is not None else [])
            gap = _clearance_of_flight(pieces, others, 0.02 * sep, v_max, need_m)
            if gap < need_m:
                reason = (f"its {route} route passes {gap:.3g} from a UAV holding still "
                          f"(asked {need_m:.3g})")
                continue
            row = {**m, "climb": climb, "transit": transit, "descent": descent,
                   "route": route, "hop": bool(hop), "reason": "",
                   "length": float(transit.length() + TAKEOFF * sep + la + down)}
            break
        if row is None:
            log.warning("dispatch: uav%d to %s stays on its pad: %s", u, m["fire"], reason)
            row = {**m, "climb": None, "transit": None, "descent": None, "route": "none",
                   "hop": False, "reason": reason, "length": 0.0}
        out.append({k: v for k, v in row.items() if k not in ("shared_samples",
                                                              "shared_traj")})
    return out


def _pieces(m: dict[str, Any]) -> tuple[tuple[float, Any], ...]:
    """A planned member's timed pieces: take-off, transit, and the descent onto its
    station (when it arrives from above)."""
    t1 = m["depart"] + m["climb"].duration
    out = [(m["depart"], m["climb"]), (t1, m["transit"])]
    if m.get("descent") is not None:
        out.append((t1 + m["transit"].duration, m["descent"]))
    return tuple(out)


def _limits(track: Track, depart: float, vehicle: Any, scale: float,
            air: dict[str, Any] | None = None) -> Any:
    """The finite-difference limit check of a member's flown track, take-off to rest (the
    airspeed in the wind of ``air``)."""
    from trajopt.motion.trajectory import check_limits

    t = np.arange(depart, track.end_time + 0.01, 0.01)
    return check_limits(t, track.position(t), vehicle, scale, **(air or {}))


def _still_track(name: str, point: Array, scale: float) -> Track:
    """A UAV that holds ``point`` for the whole mission (a member left on its pad)."""
    from trajopt.motion.trajectory import Trajectory

    z = np.zeros((1, 3))
    return Track(name, ((0.0, Trajectory(np.zeros(1), np.asarray(point, float).reshape(1, 3),
                                         z, z, scale)),))


def dispatch(
    mission: Any,
    *,
    n_jobs: int = -1,
    dask: str | None = None,
    refine: str | None = None,
    refine_options: Mapping[str, Any] | RefinerOptions | None = None,
    refine_starts: tuple[str, ...] = ("pso",),
    pso_seeds: int = 1,
    prefetched: Pending | None = None,
    energy: bool = True,
    hold_s: float | None = None,
) -> Dispatch:
    """Plan every member's flight for a planned ``mission`` (a :class:`MissionResult`;
    module text). ``refine`` defaults to the mission's method (``"none"`` keeps the PSO
    routes); the shared routes are refined from ``refine_starts`` (default the PSO seed
    only, the mission's refinement run on fewer starts: every route is still judged by the
    dense check). Work is split across fires on joblib (``n_jobs``) or on a dask scheduler
    (``dask``); ``prefetched`` is :func:`start_shared`'s result when the shared routes were
    started before (the same routes). Raises :class:`DispatchError` when the fleet cannot
    be placed (no room for
    pads or stations, a fixed-wing fleet); separation is kept by construction and verified
    by the independent check in ``separation``.

    With ``energy`` (default) the assignment's costs are the sorties' energies (Wh: out,
    hold station ``assess_time``, back; :func:`swarm.planning.endurance.sortie_costs`) and a UAV is
    sent only where its battery's available energy covers them; ``energy=False`` is the
    energy-blind rule (planned flight time, no battery), whose flights may run dry
    (``dispatch[i].runs_dry``). ``hold_s`` is the time a member must be able to hold station
    (default ``[fleet] assess_time``; ``fireswarm monitor``: until it is next judged).
    """
    from ..fires.allocation import Assignment, assign
    from ..planning.endurance import flight_energy, sortie_costs

    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    sc = mission.scenario
    fl = sc.fleet
    sep = fl.separation
    veh = _vehicle(sc)
    if veh.fixed_wing:
        from ..planning.legs import DISPATCH_NEEDS_HOVER

        raise DispatchError(f"vehicle.kind: {DISPATCH_NEEDS_HOVER}")
    scale = sc.scale
    method = mission.refine if refine is None else refine
    seed = int(mission.seed)
    n = int(mission.uavs)
    fires = list(sc.fires)
    fire_idx = {f.name: i for i, f in enumerate(fires)}
    order = [leg.target for leg in mission.legs]

    t0 = time.perf_counter()
    loc, arrivals, assessed = locator_track(mission, veh)
    leg_pts = [leg.best_path.dense() for leg in mission.legs]
    loc_pts = np.vstack(leg_pts)
    timings["locator"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # no pad under a fire point, nor in the ring airspace of a fire low over the ground
    # (the ring for the fire's share of the fleet, the hop's distance and a take-off height
    # beyond it), unless the workspace has no other room for the latter
    share = {r["name"]: int(r["uavs"]["proportional"]) for r in mission.fires}
    low = (TAKEOFF + ARRIVE + HOP + RING_RISE) * sep
    under = np.array([[f.position[0], f.position[1], STATION_SPACING * sep]
                      for f in fires]).reshape(-1, 3)
    rings = np.array([[f.position[0], f.position[1],
                       ring_radius(sc, f, max(share.get(f.name, 1), 1))
                       + (HOP + TAKEOFF) * sep] for f in fires
                      if ring_height(sc, f) - float(_ground(sc, f.position[:2])[0]) < low
                      ]).reshape(-1, 3)
    try:
        pad_pts, base_of = pads(sc, n, avoid=loc_pts, keep=2.0 * sep,
                                discs=np.vstack([under, rings]))
    except DispatchError:
        if not len(rings):
            raise
        log.info("dispatch: no room for %d pads outside the low fires' rings; pads under "
                 "them too", n)
        pad_pts, base_of = pads(sc, n, avoid=loc_pts, keep=2.0 * sep, discs=under)
    bases = np.asarray(fl.base or (sc.start,), float)
    top_h = TAKEOFF * sep
    lift = np.array([0.0, 0.0, top_h])
    tops = pad_pts + lift
    btops = bases + lift
    timings["pads"] = time.perf_counter() - t0

    # shared (base, fire) routes, in parallel across fires (or started before, while the
    # locator's legs were planned: plan_mission)
    t0 = time.perf_counter()
    hubs = np.array([[f.position[0], f.position[1], ring_height(sc, f)] for f in fires])
    if prefetched is None:
        prefetched = start_shared(sc, n, seed, method, n_jobs=n_jobs, dask=dask,
                                  refine_options=refine_options, refine_starts=refine_starts,
                                  pso_seeds=pso_seeds, wait=True)
    shared = {(b, f): (leg, samples, tr) for b, f, leg, samples, tr in prefetched.result()}
    timings["shared_routes"] = time.perf_counter() - t0

    # which UAV goes where: planned flight time as the cost, Eq. 12's counts as the goal
    t0 = time.perf_counter()
    from ..planning.legs import (  # the one flown rule (swarm.strategy.mission imports this module)
        flown_clear,
    )

    cost = np.full((n, len(fires)), np.inf)
    for (b, fi), (leg, _, tr) in shared.items():
        clear = flown_clear(leg)
        if clear and tr is not None:
            us = np.nonzero(base_of == b)[0]
            extra = (np.linalg.norm(tops[us] - btops[b], axis=1) * scale / veh.cruise_speed
                     + top_h * scale / veh.max_climb_rate)
            cost[us, fi] = tr.duration + extra
    control = [a.control for a in mission.table.assessments]
    zeros = (0,) * len(fires)
    # the sorties' energies (out, hold station, back), the battery's available energy
    t_e = time.perf_counter()
    rises = [float(max(0.0, min(ARRIVE * sep, sc.workspace.hi[2] - 1e-6 - h[2]))) for h in hubs]
    timed_routes = {k: (v[0], v[2]) for k, v in shared.items() if v[2] is not None}
    hold = fl.assess_time if hold_s is None else float(hold_s)
    wh, available, budget = sortie_costs(sc, timed_routes, base_of, pad_pts, tops, btops,
                                         top_h, rises, np.isfinite(cost), hold)
    timings["energy"] = time.perf_counter() - t_e
    if not np.isfinite(cost).any():  # no route from any base to any fire is clear
        msg = "no clear route from any base to any fire: every member idle"
        log.warning("%s (%s)", _no_route(sc, {k: (v[0], v[2]) for k, v in shared.items()},
                                         fires, sorted(set(map(int, base_of)))), msg)
        asg = Assignment(False, "Not_Run", msg, 0, 0.0, (-1,) * n, zeros, zeros, 0.0, 0,
                         0.0, 0.0, zeros, (msg,))
    elif energy and not (wh <= available).any():
        # no sortie the battery covers: every member stays on its pad, said, not raised
        why = (f"no UAV can reach any fire and come back: the battery's {available:.1f} Wh "
               f"to the reserve against the cheapest sortie's {float(np.min(wh)):.1f} Wh "
               f"(out, hold station {hold:g} s, back)")
        log.warning("dispatch: %s; no member is sent", why)
        targets = tuple(int(c) for c in mission.table.milp.counts) \
            if mission.table.milp.success else zeros
        asg = Assignment(False, "Not_Run", why, 0, 0.0, (-1,) * n, zeros, targets, 0.0, 0,
                         0.0, 0.0, zeros, (why,))
    else:
        asg = assign(wh, control, endurance=available) if energy else assign(cost, control)
        if not asg.success:
            raise DispatchError(f"assignment: {asg.message}" + (
                f" (energy: the battery's {available:.1f} Wh to the reserve must fly a member "
                f"out, hold station {hold:g} s and back; the cheapest sortie takes "
                f"{float(np.min(wh)):.1f} Wh)" if energy else ""))
    timings["assign"] = time.perf_counter() - t0

    # stations per fire (apart from every other station, fire point and pad) and the
    # members' order of departure
    t0 = time.perf_counter()
    occupied = [np.asarray([f.position for f in fires], float), pad_pts]
    members_of: dict[int, list[dict[str, Any]]] = {}
    tau = STREAM * sep * scale / veh.cruise_speed
    station_of = np.zeros((n, 3))
    for k, name in enumerate(order):
        fi = fire_idx[name]
        us = [u for u in range(n) if asg.fire_of[u] == fi]
        if not us:
            continue
        # arrival direction: the last tenth of the shared route to this fire
        e = shared[(int(base_of[us[0]]), fi)][1]
        approach = e[-1] - e[int(0.9 * (len(e) - 1))]
        # where the locator flies once this fire is assessed: its later legs
        later = np.vstack(leg_pts[k + 1:]) if k + 1 < len(leg_pts) else None
        st = stations(sc, fires[fi], len(us), np.vstack(occupied), approach, later)
        occupied.append(st)
        # the member whose pad is nearest the route's first stretch leaves first
        us = sorted(us, key=lambda u: (float(np.linalg.norm(pad_pts[u] - bases[base_of[u]])),
                                       u))
        rows = []
        for j, u in enumerate(us):
            b = int(base_of[u])
            station_of[u] = st[j]
            rows.append({"uav": u, "n": n, "fire": name, "base": b, "pad": pad_pts[u],
                         "top": tops[u], "station": st[j], "from": btops[b], "to": hubs[fi],
                         "shared_samples": shared[(b, fi)][1],
                         "shared_traj": shared[(b, fi)][2],
                         "rise": float(max(0.0, min(ARRIVE * sep,
                                                    sc.workspace.hi[2] - 1e-6 - st[j][2]))),
                         "depart": assessed[name] + j * tau})
        members_of[fi] = rows
    idle = [u for u in range(n) if asg.fire_of[u] < 0]
    station_of[idle] = pad_pts[idle]  # no fire in reach: they stay on their pads
    # the points where UAVs hold still: every pad, every station (uav order), fire points
    still = np.vstack([pad_pts, station_of, [f.position for f in fires]])
    timings["stations"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # batches of at most MEMBER_BATCH members, so a large fire spreads over the workers
    batches = [rows[k:k + MEMBER_BATCH] for rows in members_of.values()
               for k in range(0, len(rows), MEMBER_BATCH)]
    planned = map_batches(Call(_plan_members, sc, seed, method, refine_options, refine_starts,
                               pso_seeds, still, need(sc)), batches, n_jobs, dask)
    planned += [{"uav": u, "fire": None, "base": int(base_of[u]), "pad": pad_pts[u],
                 "station": pad_pts[u], "depart": math.inf, "transit": None,
                 "reason": "no fire in its reach (the assignment leaves it idle)"
                 if np.isfinite(cost[u]).any() else
                 "no clear route from its base to any fire"}
                for u in idle]
    timings["member_routes"] = time.perf_counter() - t0

    # deconfliction: the reservation table, the locator first, then members by departure
    t0 = time.perf_counter()
    planned.sort(key=lambda m: (m["depart"], m["uav"]))
    movers = [(f"uav{m['uav']}", m["pad"],
               Track(f"uav{m['uav']}", _pieces(m)) if m["transit"] is not None else None)
              for m in planned]
    placements = prioritise([loc], movers, sep, speed=sc.ground_speed_max / scale,
                            plan_dt=plan_dt(sc), delay_step=max(tau / 2, 0.25),
                            margin=MARGIN)
    timings["deconflict"] = time.perf_counter() - t0

    flights, grounded = [], []
    for m, pl in zip(planned, placements):
        if not pl.flown:
            grounded.append({"uav": int(m["uav"]), "fire": m["fire"],
                             "pad": list(map(float, m["pad"])),
                             "reason": m["reason"] or pl.reason})
            continue
        dep = pl.track.start_time
        u, fi = int(m["uav"]), fire_idx[m["fire"]]
        route = budget["routes"][f"{int(m['base'])},{fi}"]
        hops = wh[u, fi] - route["out_wh"] - route["hold_wh"] - route["back_wh"]
        back = route["back_wh"] + hops / 2  # the route flown back, then over to its pad
        flights.append(Flight(int(m["uav"]), m["fire"], int(m["base"]),
                              tuple(map(float, m["pad"])), tuple(map(float, m["station"])),
                              float(dep), float(pl.track.end_time), float(pl.delay), pl.track,
                              m["route"], float(m["length"]), 0,
                              _limits(pl.track, dep, veh, scale, sc.in_wind), bool(m["hop"]),
                              flight_energy(sc, pl.track, dep, m["station"], back, hold)))
    flights.sort(key=lambda f: f.uav)
    grounded.sort(key=lambda g: g["uav"])
    t_end = max([loc.end_time] + [f.track.end_time for f in flights]) + HOLD

    # the independent check: every pair, locator and members left on their pads included,
    # on a dense common grid
    t0 = time.perf_counter()
    tracks = [loc] + [f.track for f in flights] + [
        _still_track(f"uav{g['uav']}", np.asarray(g["pad"]), scale) for g in grounded]
    # the ground speed is at most the airspeed limit plus the wind
    report = separation_check(tracks, sep, speed_bound=sc.ground_speed_max / scale,
                              t_start=0.0, t_end=t_end)
    timings["check"] = time.perf_counter() - t0
    covered, uncovered = {}, {}
    counts = dict(zip([f.name for f in fires], asg.counts))
    for name in order:
        left = [g for g in grounded if g["fire"] == name]
        arr = [f.arrive for f in flights if f.fire == name]
        if left:
            uncovered[name] = (f"{len(left)} of its {len(left) + len(arr)} members stay on "
                               f"their pads (uav{left[0]['uav']}: {left[0]['reason']})")
        elif arr:
            covered[name] = max(arr)
        elif not np.isfinite(cost[:, fire_idx[name]]).any():
            uncovered[name] = "no clear route to it from any base"
        else:
            uncovered[name] = (f"no member allocated (Eq. 12 gives it {counts.get(name, 0)} "
                               f"of {n}; --min-per-fire 1 gives every fire one)")
    shared_info = tuple({"base": int(b), "fire": fires[f].name,
                         "length": float(leg.best_path.length),
                         "duration": float(tr.duration) if tr is not None else None,
                         "clear": flown_clear(leg)}
                        for (b, f), (leg, _, tr) in sorted(shared.items()))
    timings["total"] = time.perf_counter() - t_all
    log.info("dispatch: %d UAVs flown, %d on their pads, %s", len(flights), len(grounded),
             report.summary())
    dry = [f.uav for f in flights if f.energy["runs_dry"]]
    if dry:
        log.warning("dispatch: %d UAVs would run dry (land below the %.0f %% reserve): %s",
                    len(dry), 100 * veh.battery_reserve, dry[:10])
    summary = {"aware": bool(energy), "available_wh": available, "hold_s": hold,
               "runs_dry": dry, "total_wh": float(sum(f.energy["total_wh"] for f in flights)),
               "idle": [u for u in range(n) if asg.fire_of[u] < 0]}
    return Dispatch(tuple(flights), loc, arrivals, assessed, covered, report, asg,
                    shared_info, timings, float(t_end), uncovered, tuple(grounded), summary)


def fleet_tracks(d: Dispatch) -> Sequence[Track]:
    """The locator's and every member's track, locator first."""
    return [d.locator] + [f.track for f in d.flights]
