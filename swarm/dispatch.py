"""Dispatch: every member UAV flies from its base to a station at its fire, timed and deconflicted.

Fig. 6 of the paper: the locating UAV reaches a fire, the fire is assessed, and the member
UAVs allocated to it (Eq. 12) set off. Here that becomes a plan per member
(docs/swarm.md):

1. **The locator's timeline.** Each leg's flown path (refined if clear, else PSO) is
   time-parametrised under ``[vehicle]`` (:func:`trajopt.timing.time_parametrize`); at each
   fire the locator hovers ``[fleet] assess_time`` seconds. A fire is *assessed* at the
   locator's arrival + assess_time, and that is when its members take off.
2. **Pads.** Members wait on pads around their base (a square grid ``PAD_SPACING``
   separations apart, nearest first, inside the workspace, clear of the locator's flown
   path), spread over the bases in turn.
3. **Shared plans.** For every (base, fire) the route from above the base to the centre of
   the fire's station ring is planned once, by the mission's own leg planner
   (:func:`swarm.mission.plan_one_leg`: PSO + refinement, the dense check) and timed: its
   planned flight time is the cost fed to :func:`swarm.allocation.assign`, which picks which
   UAV goes where (Eq. 12's counts as the goal, travel time as the cost).
4. **Stations.** The members of a fire get distinct stations on a ring around it (radius:
   the fire's extent + ``STANDOFF`` separations, evenly spaced, at least
   ``STATION_SPACING`` separations apart; ``RING_RISE`` separations above the fire, and at least the
   clearance + the tracking margin above the ground); more rings when one does not hold them.
5. **Members' flights.** Vertical take-off ``TAKEOFF`` separations above the pad, then the
   shared route with its ends moved to the member's pad and station (a blend of the two
   offsets along the route), verified by the independent dense check (else the member's own
   leg is planned), time-parametrised; members of a fire leave one after another,
   ``STREAM`` separations of track apart at cruise speed, the far-side stations first.
6. **Deconfliction** (:mod:`swarm.deconflict`): the prioritised scheme (locator first, then
   by departure): departure delays, then SCP; the independent separation check gives the
   verdict reported in ``mission.json``'s ``separation``.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajopt import check_samples

from .deconflict import Placement, SeparationReport, Track, prioritise, separation_check
from .parallel import Call, map_batches
from .scenario import Scenario

__all__ = ["Dispatch", "Flight", "DispatchError", "dispatch", "moved", "pads", "stations",
           "STANDOFF", "ARRIVE", "RING_RISE", "PAD_SPACING", "TAKEOFF", "STATION_SPACING",
           "STREAM", "HOLD"]

log = logging.getLogger(__name__)

#: Time step (s) of the tracks written to mission.json: at most 0.5 s apart, dense enough to
#: check speed, acceleration and separation by finite differences (docs/mission-json.md);
#: a denser grid (0.1 s) made the jacksboro mission.json 30 MB. On a DEM the step may be
#: longer, as long as no UAV moves more than one sample spacing (a quarter cell) in it:
#: :func:`export_dt`.
EXPORT_DT = 0.5


def export_dt(scenario: Any) -> float:
    """The tracks' time step in mission.json: :data:`EXPORT_DT`, or on a DEM the time the
    vehicle takes at full speed to cross one sample spacing (a quarter cell), if longer."""
    spacing = getattr(scenario.terrain, "check_spacing", None)
    if spacing is None:
        return EXPORT_DT
    return max(EXPORT_DT, float(spacing) * scenario.scale / scenario.vehicle.max_speed)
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
#: Least distance between two stations (and from a station to any fire point), separations.
STATION_SPACING = 1.25
#: Along-track spacing of the members of one fire as they leave, in separations.
STREAM = 1.5
#: Seconds the check keeps watching after the last member's motion ends (all hovering).
HOLD = 5.0
#: A lifted route longer than this factor x the moved one gives way to the member's own leg.
LIFT_DETOUR = 1.5
#: Members planned per worker task (a large fire is split over the workers).
MEMBER_BATCH = 12
#: Distance a route keeps from UAVs holding still (on station, on a pad, the locator at a
#: fire) when it is lifted over them (:func:`hop_over`), in separations.
HOP = 1.2
#: Samples of the vertical take-off path.
_CLIMB_SAMPLES = 25


class DispatchError(ValueError):
    """A dispatch that cannot be planned as asked; the message names the cause."""


# --------------------------------------------------------------------------------------------
# timing: the flyable machinery (trajopt.timing), with the vehicle of the scenario


def _vehicle(scenario: Scenario) -> Any:
    from trajopt.vehicle import Vehicle

    v = getattr(scenario, "vehicle", None)
    return v if v is not None else Vehicle()


def _timed(samples: Array, vehicle: Any, scale: float, max_dt: float | None = None,
           air: dict[str, Any] | None = None) -> Any:
    """:func:`trajopt.timing.time_parametrize` of a sampled path (scenario units; knots at
    most ``max_dt`` s apart, default the timing's own), slowed uniformly (:func:`slowed`) if
    the finite-difference check finds a limit exceeded. ``air``: the scenario's
    :attr:`~swarm.scenario.Scenario.in_wind` (the airspeed limits in its wind)."""
    from trajopt.timing import MAX_DT, time_parametrize

    tr = time_parametrize(np.asarray(samples, float), vehicle, scale,
                          max_dt=MAX_DT if max_dt is None else max_dt, **(air or {}))
    return within_limits(tr, vehicle, air=air)


def _timed_path(path: Any, scenario: Any) -> Any:
    """A planned path flown in time (:func:`_timed`), sampled as the locator's legs are
    (``swarm.mission``): ``path.dense()`` on analytic terrain; on a DEM at the terrain's
    check spacing (a quarter cell, :func:`trajopt.path.export_samples`) with knots at most
    :func:`export_dt` apart. ``path.dense()``'s absolute spacing gave 144,000 knots on a
    29 km leg of a one-arc-second tile: 10 s of timing and ~70 MB of polynomial pieces per
    member flight (issue 11's long missions)."""
    spacing = getattr(scenario.terrain, "check_spacing", None)
    if spacing is None:
        return _timed(path.dense(), _vehicle(scenario), scenario.scale, air=scenario.in_wind)
    from trajopt.path import export_samples

    return _timed(export_samples(path, float(spacing)), _vehicle(scenario), scenario.scale,
                  max_dt=export_dt(scenario), air=scenario.in_wind)


def slowed(tr: Any, k: float) -> Any:
    """The same path flown ``k >= 1`` times slower: times x k, velocities / k,
    accelerations / k^2 (a uniform time scaling keeps the curve and its smoothness)."""
    from trajopt.trajectory import Trajectory

    return Trajectory(tr.times * k, tr.positions, tr.velocities / k, tr.accelerations / k**2,
                      tr.scale)


def within_limits(tr: Any, vehicle: Any, margin: float = 1.002, dt: float | None = None,
                  air: dict[str, Any] | None = None) -> Any:
    """``tr`` if its finite-difference check (:meth:`Trajectory.check`, samples ``dt``
    apart; in the wind of ``air``, the airspeed) passes, else slowed by the smallest uniform
    factor that brings every measured excess under its limit, times ``margin`` (in wind the
    airspeed does not scale with the slow-down: checked again, a few times)."""
    out = tr
    for _ in range(4):
        rep = out.check(vehicle, dt=dt, **(air or {}))
        if rep.ok:
            return out
        k = max(1.0, rep.max_speed / vehicle.max_speed,
                math.sqrt(rep.max_accel / vehicle.max_accel),
                rep.max_climb / vehicle.max_climb_rate,
                rep.max_descent / vehicle.max_descent_rate)
        out = slowed(out, k * margin)
        if not air:
            return out
    return out


def _trajectory(times: Array, positions: Array, vel_units: Array, acc_units: Array,
                scale: float) -> Any:
    from trajopt.trajectory import Trajectory

    return Trajectory(times, positions, vel_units * scale, acc_units * scale, scale)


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
    flown path) or of another pad, and outside the horizontal ``discs (F, 3)`` (x, y,
    radius: the airspace of the fires' station rings). Raises :class:`DispatchError` if
    the workspace has no room for ``n`` pads.
    """
    fl = scenario.fleet
    sep = fl.separation
    g = PAD_SPACING * sep
    keep = g if keep is None else float(keep)
    ws = scenario.workspace
    bases = np.asarray(fl.base or (scenario.start,), float)
    av = np.zeros((0, 3)) if avoid is None else np.asarray(avoid, float).reshape(-1, 3)
    cands = []
    reach = int(math.ceil(math.sqrt(n) + 2)) + 1
    for b in bases:
        agl = b[2] - float(_ground(scenario, b[:2])[0])
        while True:
            ij = np.arange(-reach, reach + 1)
            gx, gy = np.meshgrid(ij, ij, indexing="ij")
            xy = b[:2] + g * np.stack([gx.ravel(), gy.ravel()], axis=1)
            inside = np.all((xy >= ws.lo[:2]) & (xy <= ws.hi[:2]), axis=1)
            xy = xy[inside]
            z = _ground(scenario, xy) + agl
            pts = np.column_stack([xy, z])
            ok = pts[:, 2] <= ws.hi[2] - TAKEOFF * sep
            pts = pts[ok]
            if av.size and len(pts):
                from scipy.spatial import cKDTree

                near = cKDTree(av).query(pts, distance_upper_bound=keep)[0]
                pts = pts[~np.isfinite(near) | (near >= keep)]
            if discs is not None and len(discs):
                dd = np.linalg.norm(pts[:, None, :2] - np.asarray(discs)[None, :, :2], axis=2)
                pts = pts[np.all(dd >= np.asarray(discs)[None, :, 2], axis=1)]
            order = np.argsort(np.linalg.norm(pts - b, axis=1), kind="stable")
            if len(pts) >= n or reach > 4 * math.sqrt(n) + 10:
                cands.append(pts[order])
                break
            reach *= 2
    chosen: list[Array] = []
    base_of: list[int] = []
    ptr = [0] * len(bases)
    while len(chosen) < n:
        progressed = False
        for k in range(len(bases)):
            if len(chosen) >= n:
                break
            c = cands[k]
            while ptr[k] < len(c):
                p = c[ptr[k]]
                ptr[k] += 1
                if all(np.linalg.norm(p - q) >= g * (1 - 1e-9) for q in chosen):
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
    """The one-line reason no member can reach any fire: every route from a base to a fire
    is refused by the check; the shortest of them named, with why, and the ``[vehicle]``
    keys that shape them (a fixed wing's turn radius and climb rate; there is no endurance
    limit: a route that is clear is always flyable in time)."""
    def length(leg: Any) -> float:
        return min(leg.pso.length, leg.refined.length if leg.refined is not None else np.inf)

    (b, fi), (leg, tr) = min(shared.items(), key=lambda kv: length(kv[1][0]))
    rep = (leg.refined if leg.refined is not None else leg.pso).report
    veh = sc.vehicle
    keys = (f"vehicle.min_turn_radius {veh.min_turn_radius:g} m, vehicle.max_climb_rate "
            f"{veh.max_climb_rate:g} m/s, vehicle.max_descent_rate "
            f"{veh.max_descent_rate:g} m/s" if veh.fixed_wing
            else f"planner.clearance {sc.environment.clearance:g}")
    return (f"dispatch: no member UAV can reach any fire: none of the {len(shared)} routes "
            f"from the {len(used)} base(s) to the {len(fires)} fires is clear (the shortest, "
            f"base {b} -> {fires[fi].name}, {length(leg):.4g} {sc.units} in {tr.duration:.4g} "
            f"s of flight: {rep.summary()}); with {keys}, give the fleet bases farther from "
            "the fires or a more agile [vehicle]")


def _fire_radius(fire: Any) -> float:
    """The fire's extent about its point: the farthest perimeter vertex, else 0."""
    per = getattr(fire, "perimeter", None)
    if per is None or len(per) == 0:
        return 0.0
    xy = np.asarray(per, float).reshape(-1, 2)
    return float(np.linalg.norm(xy - np.asarray(fire.position[:2]), axis=1).max())


def ring_height(scenario: Scenario, fire: Any) -> float:
    """Height of a fire's station ring centre: :data:`RING_RISE` separations above the fire
    point (capped under the ceiling), so that members crossing the ring's middle on their
    way to the far side pass over the locator hovering at the fire, not through it."""
    sep = scenario.fleet.separation
    return float(min(fire.position[2] + RING_RISE * sep, scenario.workspace.hi[2] - 1e-6))


def ring_radius(scenario: Scenario, fire: Any, n: int) -> float:
    """Radius of a fire's first station ring for ``n`` members: the fire's extent +
    ``STANDOFF`` separations, and at least what ``n`` stations ``STATION_SPACING``
    separations apart need."""
    sep = scenario.fleet.separation
    r0 = _fire_radius(fire) + STANDOFF * sep
    return max(r0, STATION_SPACING * sep / (2 * math.sin(math.pi / n)) if n > 1 else 0.0)


def stations(scenario: Scenario, fire: Any, n: int, occupied: Array | None = None,
             approach: Array | None = None) -> Array:
    """``(n, 3)`` distinct stations for ``n`` members at ``fire`` (module text), at least
    ``STATION_SPACING`` separations from each other, from ``occupied (M, 3)`` (other fires'
    stations and fire points) and inside the workspace above the ground. Sorted far side
    first along ``approach`` (the horizontal direction the members arrive from), the order
    in which they should arrive. Raises :class:`DispatchError` if no room is found."""
    if n <= 0:
        return np.zeros((0, 3))
    sep = scenario.fleet.separation
    spacing = STATION_SPACING * sep
    ws = scenario.workspace
    c = np.asarray(fire.position, float)
    z0 = ring_height(scenario, fire)
    clear = _required_clearance(scenario)
    occ = np.zeros((0, 3)) if occupied is None else np.asarray(occupied, float).reshape(-1, 3)
    r0 = ring_radius(scenario, fire, n)

    def ring(r: float, m: int, phase: float) -> Array:
        a = phase + 2 * math.pi * np.arange(m) / m
        xy = c[:2] + r * np.stack([np.cos(a), np.sin(a)], axis=1)
        z = np.maximum(z0, _ground(scenario, xy) + clear)
        return np.column_stack([xy, z])

    def usable(p: Array, taken: list[Array]) -> bool:
        if not (np.all(p[:2] >= ws.lo[:2]) and np.all(p[:2] <= ws.hi[:2])):
            return False
        if p[2] > ws.hi[2] - 1e-6:
            return False
        others = np.vstack([occ, *taken]) if (taken or occ.size) else np.zeros((0, 3))
        return not others.size or float(np.linalg.norm(others - p, axis=1).min()) >= spacing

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
        r = r0  # rings outward, greedy, densest spacing
        for _ in range(60):
            m = max(int(2 * math.pi * r / spacing), 1)
            for p in ring(r, m, 0.5 * (r - r0) / max(r, 1e-9)):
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
    departure delay the deconfliction added; the :class:`swarm.deconflict.Track` flown;
    ``route`` "shared" (the (base, fire) plan moved to its ends) or "own" (its own leg);
    ``length`` of the flown route (units); ``scp`` windows reshaped."""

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
    limits: Any = None  # trajopt.trajectory.LimitReport of the flown track (0.01 s samples)
    hop: bool = False  # lifted over UAVs holding still on its way (hop_over)
    energy: Any = None  # swarm.endurance.flight_energy: Wh out, hold, back; battery states

    def samples(self, dt: float = 0.1) -> tuple[Array, Array]:
        """``(t, positions)`` from take-off to the end of its last motion, ``dt`` apart."""
        t1 = max(self.arrive, self.track.end_time)
        k = max(int(math.ceil((t1 - self.depart) / dt)), 1)
        t = np.linspace(self.depart, t1, k + 1)
        return t, self.track.position(t)

    def to_dict(self, dt: float | None = None) -> dict[str, Any]:
        """``mission.json``'s ``dispatch[i]``: the track sampled every :data:`EXPORT_DT` s
        (the bound for finite-difference checks, docs/mission-json.md)."""
        t, p = self.samples(EXPORT_DT if dt is None else dt)
        return {"uav": self.uav, "fire": self.fire, "base": list(self.pad),
                "base_index": self.base, "station": list(self.station),
                "depart": self.depart, "arrive": self.arrive, "delay": self.delay,
                "route": self.route, "hop": self.hop, "length": self.length,
                "scp_windows": self.scp,
                "limits": None if self.limits is None else self.limits.to_dict(),
                **(self.energy or {}),
                "trajectory": {"t": t.tolist(), "position": p.tolist()}}


@dataclass(frozen=True, eq=False)
class Dispatch:
    """The members' dispatch: ``flights`` (by uav id), the locator's :class:`Track` and per
    fire (visiting order) its ``arrivals``, ``assessed`` and ``covered`` times (the last
    member on station); ``separation`` the independent check's
    :class:`swarm.deconflict.SeparationReport`; ``assignment`` (the
    :class:`swarm.allocation.Assignment`); ``shared`` per (base, fire) route length and
    duration; ``timings`` wall time per step (s)."""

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
            tr = _timed_path(leg.best_path, sc)
        pieces.append((t, tr))
        t += tr.duration
        arrivals[leg.target] = t
        t += at
        assessed[leg.target] = t
    return Track("locator", tuple(pieces)), arrivals, assessed


def _plan_shared(scenario: Scenario, jobs: list[tuple[int, int, Array, Array, str]],
                 seed: int, refine: str, refine_options: dict[str, Any] | None,
                 starts: tuple[str, ...], pso_seeds: int) -> list[tuple[int, int, Any, Any]]:
    """Plan and time the (base, fire) routes of ``jobs`` (one worker's share)."""
    from .mission import plan_one_leg

    out = []
    for b, f, a, z, name in jobs:
        leg = plan_one_leg(scenario, f"base{b}", a, name, z,
                           seed=np.random.SeedSequence([int(seed), 104729, b, f]),
                           refine=refine, refine_options=refine_options,
                           refine_starts=starts, pso_seeds=pso_seeds)
        out.append((b, f, leg, _timed_path(leg.best_path, scenario)))
    return out


def _arc_fraction(tr: Any, t: Array) -> tuple[Array, Array, Array]:
    """Arc-length fraction ``w(t)`` of a trajectory and its first two time derivatives at
    ``t`` (units: 1, 1/s, 1/s^2): ``w' = |v| / L``, ``w'' = (v . a / |v|) / L``."""
    fine = np.linspace(0.0, tr.duration, max(4 * len(tr.times), 200))
    p = tr.position(fine)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    L = float(cum[-1])
    if L <= 0:
        z = np.zeros_like(t)
        return z, z, z
    w = np.interp(t, fine, cum / L)
    v = tr.velocity(t) / tr.scale
    acc = tr.acceleration(t) / tr.scale
    sp = np.linalg.norm(v, axis=1)
    at = np.where(sp > 1e-9, (v * acc).sum(axis=1) / np.maximum(sp, 1e-12),
                  np.linalg.norm(acc, axis=1) * np.where(t < tr.duration / 2, 1.0, -1.0))
    return w, sp / L, at / L


def moved(tr: Any, d0: Array, d1: Array, vehicle: Any) -> Any:
    """The shared trajectory ``tr`` with its ends moved by ``d0`` (start) and ``d1`` (end):
    ``P(t) = P_s(t / k) + (1 - w) d0 + w d1`` with ``w`` the shared route's arc-length
    fraction at ``t / k``; velocity and acceleration follow by the chain rule. The time
    factor ``k >= 1`` slows the profile by the largest stretch of the moved route over the
    shared one (and ``sqrt(1 + |d1 - d0| / L)`` for the acceleration), so speed and
    acceleration stay within the shared profile's; the caller verifies by finite
    differences (:func:`trajopt.trajectory.check_limits`)."""
    from trajopt.trajectory import Trajectory

    t = np.asarray(tr.times, float)
    w, w1, w2 = _arc_fraction(tr, t)
    dd = np.asarray(d1, float) - np.asarray(d0, float)
    v = tr.velocity(t) / tr.scale
    sp = np.linalg.norm(v, axis=1)
    vm = v + dd[None] * w1[:, None]
    ok = sp > 1e-9
    stretch = float((np.linalg.norm(vm[ok], axis=1) / sp[ok]).max()) if ok.any() else 1.0
    L = float(tr.length()) or 1.0
    k = max(1.0, stretch, math.sqrt(1.0 + float(np.linalg.norm(dd)) / L)) * 1.001
    pos = tr.positions + (1 - w)[:, None] * d0 + w[:, None] * d1
    vel = vm / k * tr.scale
    acc = (tr.acceleration(t) / tr.scale + dd[None] * w2[:, None]) / (k * k) * tr.scale
    return Trajectory(t * k, pos, vel, acc, tr.scale)


def _translated(tr: Any, d: Array) -> Any:
    from trajopt.trajectory import Trajectory

    return Trajectory(tr.times, tr.positions + d, tr.velocities, tr.accelerations, tr.scale)


def _verify(tr: Any, env: Any, vehicle: Any, dt: float = 0.02,
            air: dict[str, Any] | None = None) -> tuple[bool, str]:
    """Limits (finite differences; the airspeed in the wind of ``air``) and terrain/bounds
    (the dense check) of a trajectory."""
    from trajopt.trajectory import check_limits

    t = tr.sample(min(dt, max(tr.duration / 200, 1e-3)))
    p = tr.position(t)
    lim = check_limits(t, p, vehicle, tr.scale, **(air or {}))
    rep = check_samples(env, p)
    if lim.ok and rep.feasible:
        return True, "ok"
    return False, ("; ".join(lim.violations) if not lim.ok else rep.summary())


def lift_clear(env: Any, samples: Array, margin: float, width: float) -> Array | None:
    """The route ``samples (K, 3)`` lifted where it is not clear of the terrain: the deficit
    ``margin - slack`` (slack of the dense check, endpoint ramp included) is spread by a
    running maximum over ``2 width`` units of arc either side and smoothed by a Gaussian of
    standard deviation ``width / 2`` (so the lift is smooth, for the speed profile, and at
    least 0.9999 of the deficit everywhere), then tapered to zero at both ends over
    ``width`` (the endpoints stay). None if the lifted route is still not clear (e.g.
    under the ceiling)."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    p = np.asarray(samples, float)
    slack = env.clearance_of(p, p[0], p[-1])
    if np.all(slack >= 0):
        return p
    deficit = np.where(slack < margin, margin - slack, 0.0)
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    ds = float(np.median(seg)) if seg.size else 1.0
    w = max(int(width / max(ds, 1e-9)), 1)
    lift = gaussian_filter1d(maximum_filter1d(deficit, 4 * w + 1, mode="nearest"), w / 2,
                             mode="nearest")
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    x = np.clip(np.minimum(cum, cum[-1] - cum) / max(width, 1e-9), 0.0, 1.0)
    taper = x * x * (3 - 2 * x)
    q = p.copy()
    q[:, 2] += lift * taper
    return q if check_samples(env, q).feasible else None


def _required_lift(q: Array, tree: Any, pts: Array, need: float) -> tuple[Array, Array]:
    """Per position of ``q (K, 3)``: how much higher (``up``) or lower (``down``) it must be
    to pass ``need`` over (under) every point of ``pts`` (a :class:`scipy.spatial.cKDTree`
    ``tree``) it comes within ``need`` of; both 0 where it is clear of all."""
    k = min(16, len(pts))
    dist, idx = tree.query(q, k=k, distance_upper_bound=need)
    dist, idx = dist.reshape(len(q), k), idx.reshape(len(q), k)
    near = np.isfinite(dist)
    if not near.any():
        z = np.zeros(len(q))
        return z, z
    s = pts[np.where(near, idx, 0)]  # (K, k, 3)
    dh2 = ((s[..., :2] - q[:, None, :2]) ** 2).sum(axis=2)
    half = np.sqrt(np.maximum(need * need - dh2, 0.0))
    up = np.where(near, np.maximum(s[..., 2] + half - q[:, None, 2], 0.0), 0.0).max(axis=1)
    down = np.where(near, np.maximum(q[:, None, 2] - s[..., 2] + half, 0.0), 0.0).max(axis=1)
    return up, down


def _least_lift(want: Array, h: float, rise: Array, sink: Array, accel: float,
                penalty: float = 1e3) -> Array:
    """The least vertical offset ``L`` on a grid ``h`` s apart with ``L >= want`` where
    ``want > 0`` (passing over) and ``L <= want`` where ``want < 0`` (passing under), at
    rest at both ends (``L = L' = 0``), climbing at most at ``rise (n - 1,)`` and sinking
    at most at ``sink`` over each step (what the route's own climb leaves of the vehicle's
    rates) and accelerating at most at ``accel`` (finite differences). A linear programme (HiGHS):
    minimise ``sum |L|`` plus ``penalty`` x the shortfall, so it always has a solution and
    the shortfall (what the limits cannot reach, e.g. next to the station) is left to the
    deconfliction."""
    from scipy.optimize import linprog
    from scipy.sparse import csr_matrix

    n = want.size
    c_idx = np.nonzero(want != 0)[0]
    m = c_idx.size
    # variables x = (P, M, S): L = P - M (P, M >= 0), shortfalls S >= 0 at constrained
    # instants; rows: +-(L_{i+1} - L_i), +-(L_i - 2 L_{i+1} + L_{i+2}), then the wants
    i1, i2 = np.arange(n - 1), np.arange(n - 2)
    d1c = np.stack([i1, i1 + 1], axis=1)
    d1v = np.array([-1.0, 1.0])
    d2c = np.stack([i2, i2 + 1, i2 + 2], axis=1)
    d2v = np.array([1.0, -2.0, 1.0])
    rows, cols, vals = [], [], []
    r0 = 0
    for cidx, v, sgn in ((d1c, d1v, 1.0), (d1c, d1v, -1.0), (d2c, d2v, 1.0), (d2c, d2v, -1.0)):
        rr = np.repeat(np.arange(r0, r0 + len(cidx)), cidx.shape[1])
        for off, sv in ((0, 1.0), (n, -1.0)):  # P and M columns
            rows.append(rr)
            cols.append(cidx.ravel() + off)
            vals.append(np.tile(v * sgn * sv, len(cidx)))
        r0 += len(cidx)
    sign = np.sign(want[c_idx])
    # over: L + S >= want  ->  -L - S <= -want ; under: L - S <= want
    rw = np.arange(r0, r0 + m)
    rows += [rw, rw, rw]
    cols += [c_idx, c_idx + n, 2 * n + np.arange(m)]
    vals += [-sign, sign, -np.ones(m)]
    a_ub = csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(r0 + m, 2 * n + m))
    rhs = [np.maximum(rise, 0.0) * h, np.maximum(sink, 0.0) * h,
           np.full(n - 2, accel * h * h), np.full(n - 2, accel * h * h), -sign * want[c_idx]]
    ends = np.zeros((4, 2 * n + m))
    for r_, k_ in enumerate((0, 1, n - 2, n - 1)):
        ends[r_, k_], ends[r_, n + k_] = 1.0, -1.0
    cost = np.concatenate([np.ones(2 * n), np.full(m, penalty)])
    res = linprog(cost, A_ub=a_ub, b_ub=np.concatenate(rhs),
                  A_eq=ends, b_eq=np.zeros(4), bounds=(0, None), method="highs")
    if res.x is None:
        return np.zeros(n)
    return res.x[:n] - res.x[n:2 * n]


def hop_over(tr: Any, points: Array, need: float, vehicle: Any, env: Any = None,
             dt: float = 0.02, coarse: float = 0.1, max_stretch: float = 1.8) -> Any | None:
    """The timed route ``tr`` lifted over (or lowered under) the still UAVs at ``points
    (M, 3)`` (members on station, members waiting on their pads, the locator hovering at a
    fire), so that it passes at least ``need`` from every one of them: conflict-free by
    construction for what a departure delay cannot clear (docs/swarm.md).

    The offset is vertical, a function of time added to the motion: on a ``coarse`` grid,
    the height each instant lacks (``obstacle z + sqrt(need^2 - horizontal distance^2) -
    z``) or must lose to pass under, each stretch of conflict the smaller of the two (or
    all over), and the least offset that meets it within what the route's own climb leaves
    of the vehicle's climb and descent rates and half its acceleration, at rest at both ends
    (:func:`_least_lift`, a linear programme); what
    the offset path then comes near is added to the requirement and the programme solved
    again (at most four times). Velocity and acceleration follow by differentiating its
    cubic spline; :func:`within_limits` then slows the whole flight uniformly if the sum
    asks more than the vehicle can (the geometry, hence the clearance of every point, is
    unchanged by the slow-down). The result must keep the terrain clearance (``env``, the
    dense check). None if the route is clear of every point already, no offset clears
    more of its instants, or the slow-down exceeds ``max_stretch``."""
    from scipy.interpolate import CubicSpline
    from scipy.spatial import cKDTree

    from trajopt.trajectory import Trajectory

    pts = np.asarray(points, float).reshape(-1, 3)
    if not len(pts) or tr.duration < 10 * coarse:
        return None
    tree = cKDTree(pts)
    # a quick screen: positions 0.5 s apart, each within half a step's flight of the route
    ts = np.linspace(0.0, tr.duration, max(int(math.ceil(tr.duration / 0.5)), 2) + 1)
    reach = need + 0.5 * (ts[1] - ts[0]) * vehicle.max_speed / tr.scale
    if not np.isfinite(tree.query(tr.position(ts), distance_upper_bound=reach)[0]).any():
        return None

    def attempt(tr: Any) -> tuple[int, Any] | None:
        k = max(int(math.ceil(tr.duration / dt)), 8)
        tg = np.linspace(0.0, tr.duration, k + 1)
        p = tr.position(tg)
        up0, down0 = _required_lift(p, tree, pts, need)
        before = int((up0 > 0).sum())
        if not before:
            return None
        kc = max(int(math.ceil(tr.duration / coarse)), 10)
        tc = np.linspace(0.0, tr.duration, kc + 1)
        hc = tc[1] - tc[0]
        cell = np.clip(np.rint(tg / hc).astype(int), 0, kc)  # each fine instant's coarse one

        def coarse_max(v: Array) -> Array:
            out = np.zeros(kc + 1)
            np.maximum.at(out, cell, v)
            return out

        # the route's own vertical speed over each coarse step leaves the rest of the rates
        pz = tr.position(tc)[:, 2]
        vz = np.diff(pz) / hc
        rise = 0.9 * vehicle.max_climb_rate / tr.scale - np.maximum(vz, 0.0) - 0.1 * np.abs(vz)
        sink = 0.9 * vehicle.max_descent_rate / tr.scale + np.minimum(vz, 0.0) - 0.1 * np.abs(vz)
        accel = 0.5 * vehicle.max_accel / tr.scale
        best: tuple[int, Any] | None = None
        for mode in ("nearest", "over"):
            uc, dc = coarse_max(up0 * 1.02), coarse_max(down0 * 1.02)
            want = np.where(uc > 0, uc, 0.0)
            if mode == "nearest":
                runs = np.split(np.arange(kc + 1), np.nonzero(np.diff(uc > 0))[0] + 1)
                for run in runs:
                    if uc[run[0]] > 0 and dc[run].max() < uc[run].max():
                        want[run] = -dc[run]
            for _ in range(4):
                lc = _least_lift(want, hc, rise, sink, accel)
                lift = CubicSpline(tc, lc, bc_type="clamped")
                q = p.copy()
                q[:, 2] += lift(tg)
                up, down = _required_lift(q, tree, pts, need)
                if not (up > 0).any():
                    break
                # what the offset path comes near: more of the same side (a new stretch: over)
                ua, da = coarse_max(up * 1.02), coarse_max(down * 1.02)
                hit = ua > 0
                below = hit & (want < 0)
                want[below] = np.minimum(want[below], lc[below] - da[below])
                above = hit & (want >= 0)
                want[above] = np.maximum(want[above], lc[above] + ua[above])
            left = int((up > 0).sum())
            clear = env is None or check_samples(env, q).feasible
            log.debug("hop %s: %d of %d instants left near a still UAV, terrain %s", mode, left,
                      before, "clear" if clear else "NOT clear")
            if left >= before or not clear:
                continue
            if best is None or left < best[0]:
                best = (left, lift)
            if not left:
                break
        if best is None:
            return None
        cs = best[1]
        t = np.asarray(tr.times, float)
        dz = np.zeros((len(t), 3))
        pos, vel, acc = dz.copy(), dz.copy(), dz.copy()
        pos[:, 2], vel[:, 2], acc[:, 2] = cs(t), cs(t, 1), cs(t, 2)
        out = Trajectory(t, tr.positions + pos, tr.velocities + vel * tr.scale,
                         tr.accelerations + acc * tr.scale, tr.scale)
        # the offset's own rates interpolated between the knots: measured finer, wider margin
        slow = within_limits(out, vehicle, margin=1.02, dt=min(0.005, out.duration / 2000))
        log.debug("hop: %.1f s -> %.1f s", tr.duration, slow.duration)
        return best[0], slow

    # the route's own climb may leave no room for the offset: then slow it first (which
    # leaves the rates k times more room)
    found: tuple[int, Any] | None = None
    for k in (1.0, 1.25, 1.5):
        got = attempt(tr if k == 1.0 else slowed(tr, k))
        if got is not None and got[1].duration <= max_stretch * tr.duration and (
                found is None or got[0] < found[0]):
            found = got
        if found is not None and found[0] == 0:
            break
    return None if found is None else found[1]


def _chord(p: Array) -> float:
    return float(np.linalg.norm(np.diff(np.asarray(p, float), axis=0), axis=1).sum())


def _plan_members(scenario: Scenario, members: list[dict[str, Any]], seed: int,
                  refine: str, refine_options: dict[str, Any] | None,
                  starts: tuple[str, ...], pso_seeds: int) -> list[dict[str, Any]]:
    """Routes and timed pieces for the members of one fire (one worker's share): the shared
    (base, fire) trajectory moved to the member's ends, verified; else re-timed on the moved
    route; else the member's own leg planned and timed."""
    from .mission import plan_one_leg, planning_environment

    veh = _vehicle(scenario)
    env = planning_environment(scenario)  # the mission's rule: clearance + tracking margin
    air = scenario.in_wind
    out = []
    descents: dict[float, Any] = {}
    for m in members:
        pad, top, st = m["pad"], m["top"], m["station"]
        climb = _translated(m["climb"], pad)
        rise = m["rise"]
        above = st + np.array([0.0, 0.0, rise])  # arrival from above, then straight down
        if rise > 0 and rise not in descents:  # timed once per height, moved to each station
            descents[rise] = _timed(np.linspace([0.0, 0.0, rise], np.zeros(3), _CLIMB_SAMPLES),
                                    veh, scenario.scale, air=air)
        descent = _translated(descents[rise], st) if rise > 0 else None
        tr = moved(m["shared_traj"], top - m["from"], above - m["to"], veh)
        route = "shared"
        ok, why = _verify(tr, env, veh, air=air)
        if not ok:  # lift the moved route clear of the terrain where it clips, re-time it
            # 600 samples; on a DEM at least one per export_dt (a quarter cell at full
            # speed): 600 over a 25 km route are 40 m apart, and a lift measured only there
            # leaves the ridge between them in the margin (the route is then refused)
            dt = max(tr.duration / 600, 0.01)
            if getattr(scenario.terrain, "check_spacing", None) is not None:
                dt = min(dt, export_dt(scenario))
            samples = tr.position(tr.sample(dt))
            lifted = lift_clear(env, samples, 0.02 * scenario.fleet.separation,
                                2.0 * scenario.fleet.separation)
            why = why if lifted is not None else why + "; lifting it did not clear it"
            if lifted is not None and _chord(lifted) > LIFT_DETOUR * _chord(samples):
                why += f"; lifting it makes it over {LIFT_DETOUR:g} x longer"
                lifted = None
            if lifted is not None:
                tr = _timed(lifted, veh, scenario.scale, air=air)
                route = "shared-lifted"
                ok, why2 = _verify(tr, env, veh, air=air)
                why = f"{why}; lifted: {why2}"
        if not ok:  # the moved route clips the terrain: the member's own leg
            log.info("dispatch: uav %d to %s: moved route refused (%s); own leg", m["uav"],
                     m["fire"], why)
            leg = plan_one_leg(scenario, f"pad{m['uav']}", top, m["fire"], above,
                               seed=np.random.SeedSequence([int(seed), 15485863, m["uav"]]),
                               refine=refine, refine_options=refine_options,
                               refine_starts=starts, pso_seeds=pso_seeds)
            tr = _timed_path(leg.best_path, scenario)
            route = "own"
            ok, why = _verify(tr, env, veh, air=air)
            if not ok:
                log.warning("dispatch: uav %d route to %s: %s", m["uav"], m["fire"], why)
        hopped = False
        if ok and len(m.get("avoid", ())):  # over the UAVs holding still on its way
            up = hop_over(tr, m["avoid"], HOP * scenario.fleet.separation, veh, env)
            if up is not None and _verify(up, env, veh, air=air)[0]:
                tr, hopped = up, True
        out.append({**m, "climb": climb, "transit": tr, "descent": descent, "route": route,
                    "hop": hopped, "clear": ok,
                    "length": float(tr.length() + np.linalg.norm(top - pad) + rise)})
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
    from trajopt.trajectory import check_limits

    t = np.arange(depart, track.end_time + 0.01, 0.01)
    return check_limits(t, track.position(t), vehicle, scale, **(air or {}))


def _flyable(track: Track, vehicle: Any, scale: float, env: Any,
             air: dict[str, Any] | None = None) -> bool:
    """Whether a member's (swerved) track keeps the vehicle's limits (finite differences,
    0.01 s) and is clear of the terrain and inside the bounds (the dense check), take-off
    to rest."""
    t = np.arange(track.start_time, track.end_time + 0.01, 0.01)
    p = track.position(t)
    from trajopt.trajectory import check_limits

    return check_limits(t, p, vehicle, scale, **(air or {})).ok \
        and check_samples(env, p).feasible


def _path_of(track: Track, t0: float, t1: float, spacing: float) -> Array:
    """The path ``track`` flies over ``[t0, t1]``: its positions resampled ``spacing``
    units of arc apart (the instants it holds still dropped)."""
    t = np.linspace(t0, t1, max(int((t1 - t0) / 0.01), 8) + 1)
    p = track.position(t)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    keep = np.concatenate([[True], np.diff(cum) > 1e-9])
    cum, p = cum[keep], p[keep]
    m = max(int(math.ceil(cum[-1] / spacing)), 8)
    s = np.linspace(0.0, cum[-1], m + 1)
    return np.stack([np.interp(s, cum, p[:, k]) for k in range(3)], axis=1)


def retimed(track: Track, scenario: Scenario, env: Any) -> Track | None:
    """A member's swerved ``track`` (take-off, transit, the SCP's corrections) flown again
    under the vehicle's limits: the path it flies after take-off (from take-off on, if a
    correction reaches into the climb), lifted clear of the terrain where the SCP's
    linearised clearance let it dip (:func:`lift_clear`), time-parametrised anew by
    :func:`trajopt.timing.time_parametrize` and verified (limits, the dense terrain
    check). None if that fails."""
    veh = _vehicle(scenario)
    (tc, climb), (ts, _transit) = track.pieces[:2]  # then the descent, flown as one path
    first = min((t0 for t0, _ in track.deltas), default=ts)
    whole = first < ts - 1e-9
    a = tc if whole else ts
    spacing = max(0.05 * scenario.fleet.separation, 1e-3)
    path = _path_of(track, a, track.end_time, spacing)
    if not check_samples(env, path).feasible:  # the linearised terrain let it dip: lift it
        lifted = lift_clear(env, path, 0.02 * scenario.fleet.separation,
                            2.0 * scenario.fleet.separation)
        if lifted is None:
            log.info("dispatch: %s: the swerve clips the terrain and lifting it does not "
                     "clear it", track.name)
            return None
        path = lifted
    tr = _timed(path, veh, scenario.scale, air=scenario.in_wind)
    ok, why = _verify(tr, env, veh, air=scenario.in_wind)
    if not ok:
        log.info("dispatch: %s: the re-timed swerve is refused (%s)", track.name, why)
        return None
    pieces = ((tc, tr),) if whole else ((tc, climb), (ts, tr))
    return Track(track.name, pieces)


def _arrival(track: Track, station: Array, depart: float, tol: float = 1e-6) -> float:
    """When ``track`` reaches ``station`` for good (after the deconfliction's reshaping)."""
    t1 = track.end_time
    t = np.linspace(depart, t1, max(int((t1 - depart) / 0.01), 2) + 1)
    away = np.linalg.norm(track.position(t) - station, axis=1) > tol
    return float(t[np.nonzero(away)[0][-1] + 1]) if away.any() and away[-1] == 0 \
        else float(t1)


def dispatch(
    mission: Any,
    *,
    n_jobs: int = -1,
    dask: str | None = None,
    refine: str | None = None,
    refine_options: dict[str, Any] | None = None,
    refine_starts: tuple[str, ...] = ("pso",),
    pso_seeds: int = 1,
    max_delay: float | None = None,
    energy: bool = True,
) -> Dispatch:
    """Plan every member's flight for a planned ``mission`` (a :class:`MissionResult`;
    module text). ``refine`` defaults to the mission's method (``"none"`` keeps the PSO
    routes); the shared routes are refined from ``refine_starts`` (default the PSO seed
    only, the mission's refinement run on fewer starts: every route is still judged by the
    dense check). Work is split across fires on joblib (``n_jobs``) or on a dask scheduler
    (``dask``). Raises :class:`DispatchError` when the fleet cannot be placed (no room for
    pads or stations); conflicts the deconfliction could not remove are reported in
    ``separation``, not raised.

    With ``energy`` (default) the assignment's costs are the sorties' energies (Wh: out,
    hold station ``assess_time``, back; :func:`swarm.endurance.sortie_costs`) and a UAV is
    sent only where its battery's available energy covers them; ``energy=False`` is the
    energy-blind rule (planned flight time, no battery), whose flights may run dry
    (``dispatch[i].runs_dry``).
    """
    from .allocation import assign
    from .endurance import flight_energy, sortie_costs

    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    sc = mission.scenario
    fl = sc.fleet
    sep = fl.separation
    veh = _vehicle(sc)
    scale = sc.scale
    method = mission.refine if refine is None else refine
    seed = int(mission.seed)
    n = int(mission.uavs)

    t0 = time.perf_counter()
    loc, arrivals, assessed = locator_track(mission, veh)
    loc_pts = np.vstack([leg.best_path.dense() for leg in mission.legs])
    timings["locator"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # the ring airspace of a fire low over the ground (the ring for the fire's share of the
    # fleet, the hop's distance and a take-off height beyond it) is no place for a pad,
    # unless the workspace has no other room
    share = {r["name"]: int(r["uavs"]["proportional"]) for r in mission.fires}
    low = (TAKEOFF + ARRIVE + HOP + RING_RISE) * sep
    discs = np.array([[f.position[0], f.position[1],
                       ring_radius(sc, f, max(share.get(f.name, 1), 1))
                       + (HOP + TAKEOFF) * sep] for f in sc.fires
                      if ring_height(sc, f) - float(_ground(sc, f.position[:2])[0]) < low
                      ]).reshape(-1, 3)
    try:
        pad_pts, base_of = pads(sc, n, avoid=loc_pts, keep=2.0 * sep, discs=discs)
    except DispatchError:
        if not len(discs):
            raise
        log.info("dispatch: no room for %d pads outside the low fires' rings; pads under "
                 "them too", n)
        pad_pts, base_of = pads(sc, n, avoid=loc_pts, keep=2.0 * sep)
    bases = np.asarray(fl.base or (sc.start,), float)
    top_h = TAKEOFF * sep
    lift = np.array([0.0, 0.0, top_h])
    tops = pad_pts + lift
    btops = bases + lift
    # one vertical take-off, timed once, moved to every pad
    climb = _timed(np.linspace(np.zeros(3), lift, _CLIMB_SAMPLES), veh, scale, air=sc.in_wind)
    timings["pads"] = time.perf_counter() - t0

    # shared (base, fire) routes, in parallel across fires
    t0 = time.perf_counter()
    fires = list(sc.fires)
    hubs = np.array([[f.position[0], f.position[1], ring_height(sc, f)] for f in fires])
    used_bases = sorted(set(int(b) for b in base_of))
    jobs = [[(b, fi, btops[b], hubs[fi], fires[fi].name) for b in used_bases]
            for fi in range(len(fires))]
    res = map_batches(Call(_plan_shared, sc, seed, method, refine_options, refine_starts,
                           pso_seeds), jobs, n_jobs, dask)
    shared = {(b, f): (leg, tr) for b, f, leg, tr in res}
    timings["shared_routes"] = time.perf_counter() - t0

    # which UAV goes where: planned flight time as the cost, Eq. 12's counts as the goal
    t0 = time.perf_counter()
    cost = np.full((n, len(fires)), np.inf)
    for u in range(n):
        b = int(base_of[u])
        for fi in range(len(fires)):
            leg, tr = shared[(b, fi)]
            clear = leg.refined is not None and leg.refined.report.feasible \
                or leg.pso.report.feasible
            if clear:
                extra = (np.linalg.norm(tops[u] - btops[b]) * scale / veh.cruise_speed
                         + top_h * scale / veh.max_climb_rate)
                cost[u, fi] = tr.duration + extra
    control = [a.control for a in mission.table.assessments]
    if not np.isfinite(cost).any():  # no member has a clear route: say which and why
        raise DispatchError(_no_route(sc, shared, fires, used_bases))
    # the sorties' energies (out, hold station, back), the battery's available energy
    t_e = time.perf_counter()
    rises = [float(max(0.0, min(ARRIVE * sep, sc.workspace.hi[2] - 1e-6 - h[2]))) for h in hubs]
    wh, available, budget = sortie_costs(sc, shared, base_of, pad_pts, tops, btops, top_h,
                                         rises, np.isfinite(cost))
    timings["energy"] = time.perf_counter() - t_e
    if energy:
        asg = assign(wh, control, endurance=available)
        if not asg.success and not (wh <= available).any():
            # no sortie the battery covers: every member stays on its pad, said, not raised
            why = (f"no UAV can reach any fire and come back: the battery's {available:.1f} Wh "
                   f"to the reserve against the cheapest sortie's {float(np.min(wh)):.1f} Wh "
                   f"(out, hold station {fl.assess_time:g} s, back)")
            log.warning("dispatch: %s; no member is sent", why)
            asg = replace(asg, fire_of=(-1,) * n, counts=(0,) * len(fires),
                          targets=tuple(int(c) for c in mission.table.milp.counts)
                          if mission.table.milp.success else (), message=why,
                          notes=(why,), travel=0.0)
    else:
        asg = assign(cost, control)
    if not asg.success and not (energy and not (wh <= available).any()):
        raise DispatchError(f"assignment: {asg.message}" + (
            f" (energy: the battery's {available:.1f} Wh to the reserve must fly a member out, "
            f"hold station {fl.assess_time:g} s and back; the cheapest sortie takes "
            f"{float(np.min(wh)):.1f} Wh)" if energy else ""))
    timings["assign"] = time.perf_counter() - t0

    # stations per fire (distinct over all fires) and the members' order of departure
    t0 = time.perf_counter()
    order = [leg.target for leg in mission.legs]
    fire_idx = {f.name: i for i, f in enumerate(fires)}
    occupied = [np.asarray(f.position, float) for f in fires]
    members_of: dict[int, list[dict[str, Any]]] = {}
    tau = STREAM * sep * scale / veh.cruise_speed
    for name in order:
        fi = fire_idx[name]
        us = [u for u in range(n) if asg.fire_of[u] == fi]
        if not us:
            continue
        # arrival direction: the mean last tenth of the shared routes to this fire
        ends = [shared[(int(base_of[u]), fi)][0].best_path.dense() for u in us[:1]]
        e = ends[0]
        approach = e[-1] - e[int(0.9 * (len(e) - 1))]
        st = stations(sc, fires[fi], len(us), np.asarray(occupied), approach)
        occupied.extend(st)
        # the member whose pad is nearest the route's first stretch leaves first
        us = sorted(us, key=lambda u: (float(np.linalg.norm(pad_pts[u] - bases[base_of[u]])),
                                       u))
        rows = []
        for j, u in enumerate(us):
            b = int(base_of[u])
            leg, _ = shared[(b, fi)]
            rows.append({"uav": u, "fire": name, "base": b, "pad": pad_pts[u], "top": tops[u],
                         "station": st[j], "from": btops[b], "to": hubs[fi],
                         "shared_traj": shared[(b, fi)][1], "climb": climb,
                         "rise": float(max(0.0, min(ARRIVE * sep,
                                                    sc.workspace.hi[2] - 1e-6 - st[j][2]))),
                         "depart": assessed[name] + j * tau})
        members_of[fi] = rows
    # what each member's route must pass clear of, holding still while it flies: the
    # stations of the fires visited before its own and of its own fire's other members, the
    # fires the locator is still to hover at and its last position, the pads of the members
    # leaving after it
    rank = {name: i for i, name in enumerate(order)}
    every = [r for rows in members_of.values() for r in rows]
    st_of = {fi: np.array([r["station"] for r in rows]) for fi, rows in members_of.items()}
    for fi, rows in members_of.items():
        i = rank[fires[fi].name]
        before = [st_of[g] for g in st_of if rank[fires[g].name] < i]
        later_fires = np.array([fires[g].position for g in range(len(fires))
                                if rank.get(fires[g].name, -1) > i]
                               + [loc.last]).reshape(-1, 3)  # where the locator stays
        for r in rows:
            waiting = np.array([q["pad"] for q in every if q["depart"] > r["depart"]
                                ]).reshape(-1, 3)
            # its own fire's other stations: a member bound for a near station arrives
            # early, whatever the order of departure
            own = st_of[fi][[q is not r for q in rows]]
            r["avoid"] = np.vstack([*before, own, later_fires, waiting])
    timings["stations"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # batches of at most MEMBER_BATCH members, so a large fire spreads over the workers
    batches = [rows[k:k + MEMBER_BATCH] for rows in members_of.values()
               for k in range(0, len(rows), MEMBER_BATCH)]
    planned = map_batches(Call(_plan_members, sc, seed, method, refine_options, refine_starts,
                               pso_seeds), batches, n_jobs, dask)
    timings["member_routes"] = time.perf_counter() - t0

    # deconfliction: locator first, then members by departure
    t0 = time.perf_counter()
    from .mission import planning_environment

    env = planning_environment(sc)
    planned.sort(key=lambda m: (m["depart"], m["uav"]))
    movers = [Track(f"uav{m['uav']}", _pieces(m)) for m in planned]
    if max_delay is None:
        max_delay = max([60.0] + [tr.end_time - tr.start_time for tr in movers])
    horizon = max([loc.end_time] + [tr.end_time for tr in movers]) + max_delay + HOLD
    ws = sc.workspace
    terrain = sc.terrain
    placements: list[Placement] = prioritise(
        [loc], movers, sep, speed=veh.max_speed / scale, max_accel=veh.max_accel / scale,
        max_climb=veh.max_climb_rate / scale, max_descent=veh.max_descent_rate / scale,
        t_end=horizon, make_trajectory=lambda t, p, v, a: _trajectory(t, p, v, a, scale),
        lower=ws.lo, upper=ws.hi, ground=terrain.height, ground_gradient=terrain.gradient,
        clearance=_required_clearance(sc), delay_step=max(tau / 2, 0.25),
        max_delay=max_delay,
        flyable=lambda tr: _flyable(tr, veh, scale, env, sc.in_wind),
        retime=lambda tr: retimed(tr, sc, env))
    timings["deconflict"] = time.perf_counter() - t0

    flights = []
    for m, pl in zip(planned, placements):
        dep = m["depart"] + pl.delay
        arr = _arrival(pl.track, m["station"], dep)
        u, fi = int(m["uav"]), fire_idx[m["fire"]]
        route = budget["routes"][f"{int(m['base'])},{fi}"]
        hops = wh[u, fi] - route["out_wh"] - route["hold_wh"] - route["back_wh"]
        back = route["back_wh"] + hops / 2  # the route flown back, then over to its pad
        flights.append(Flight(int(m["uav"]), m["fire"], int(m["base"]),
                              tuple(map(float, m["pad"])), tuple(map(float, m["station"])),
                              float(dep), float(arr), float(pl.delay), pl.track, m["route"],
                              float(m["length"]), sum(r.success for r in pl.scp),
                              _limits(pl.track, dep, veh, scale, sc.in_wind),
                              bool(m["hop"]),
                              flight_energy(sc, pl.track, dep, m["station"], back)))
    flights.sort(key=lambda f: f.uav)
    t_end = max([loc.end_time] + [f.track.end_time for f in flights]) + HOLD

    # the independent check: every pair, locator included, on a dense common grid
    t0 = time.perf_counter()
    # the ground speed is at most the airspeed limit plus the wind
    report = separation_check([loc] + [f.track for f in flights], sep,
                              speed_bound=(veh.max_speed + sc.wind_max) / scale, t_start=0.0,
                              t_end=t_end)
    timings["check"] = time.perf_counter() - t0
    covered = {}
    for name in order:
        arr = [f.arrive for f in flights if f.fire == name]
        if arr:
            covered[name] = max(arr)
    shared_info = tuple({"base": int(b), "fire": fires[f].name,
                         "length": float(leg.best_path.length), "duration": float(tr.duration),
                         "clear": bool(leg.refined is not None and leg.refined.report.feasible
                                       or leg.pso.report.feasible)}
                        for (b, f), (leg, tr) in sorted(shared.items()))
    timings["total"] = time.perf_counter() - t_all
    log.info("dispatch: %d UAVs, %s", len(flights), report.summary())
    dry = [f.uav for f in flights if f.energy["runs_dry"]]
    if dry:
        log.warning("dispatch: %d UAVs would run dry (land below the %.0f %% reserve): %s",
                    len(dry), 100 * veh.battery_reserve, dry[:10])
    summary = {"aware": bool(energy), "available_wh": available, "hold_s": fl.assess_time,
               "runs_dry": dry, "total_wh": float(sum(f.energy["total_wh"] for f in flights)),
               "idle": [u for u in range(n) if asg.fire_of[u] < 0]}
    return Dispatch(tuple(flights), loc, arrivals, assessed, covered, report, asg,
                    shared_info, timings, float(t_end), summary)


def fleet_tracks(d: Dispatch) -> Sequence[Track]:
    """The locator's and every member's track, locator first."""
    return [d.locator] + [f.track for f in d.flights]
