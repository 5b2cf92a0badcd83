"""What a mission will need, estimated from the scenario before anything is planned.

Planning, timing and the dispatch allocate in proportion to quantities the scenario fixes
before any path exists: a flight's time steps grow with its duration (the flown path is
timed every :func:`swarm.planning.legs.export_dt` seconds), the separation check's instants with
the mission's duration over ``0.01 x separation / v`` (its grid,
:func:`swarm.fleet.deconflict.separation_check`; ``v`` the ground speed bound in the scenario's
wind), the pads with the fleet, the leg matrix of ``--order shortest`` with the square of
the fires. Each is bounded here *from below* (a flight is never shorter than the straight
line flown at cruise airspeed, in the strongest tailwind the scenario's wind gives, within
the acceleration and climb limits), and a mission whose lower bound already exceeds a limit
is refused at once, in one line naming the scenario key(s) to change and the limit
(:class:`swarm.scenarios.errors.ScenarioError`), instead of running for minutes into an exhausted
memory. The limits are in :data:`LIMITS` (docs/scenario-format.md, "Limits").

:func:`check_mission` is called by :func:`swarm.strategy.mission.plan_mission` and, before it makes
its output folder, by ``fireswarm mission``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..scenarios.scenario import ScenarioError

__all__ = ["LIMITS", "check_mission", "flight_time_bound"]

#: The limits the estimates are held to.
LIMITS = {
    # UAVs of one mission ([fleet] size, --uavs): the dispatch pairs every member with every
    # other (200 UAVs took 144 s on this project's machine)
    "uavs": 1000,
    # time steps of one timed flight (at 0.5 s: 5.8 days of flight)
    "flight steps": 1_000_000,
    # instants of the separation check (8 bytes each in its time grid: 400 MB)
    "separation instants": 50_000_000,
    # fires of `--order shortest`: n^2 legs planned (30 fires: 930 legs)
    "order fires": 30,
}


def _human(seconds: float) -> str:
    for unit, s in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= s:
            return f"{seconds / s:.3g} {unit}"
    return f"{seconds:.3g} s"


def flight_time_bound(a: Sequence[float], b: Sequence[float], vehicle: Any,
                      scale: float = 1.0, wind: Any = None,
                      wind_max: float = 0.0) -> tuple[float, str]:
    """A lower bound (seconds) on the time ``vehicle`` takes from ``a`` to ``b`` (scenario
    units, ``scale`` metres each) and the ``[vehicle]`` key that sets it: the straight line
    at ``cruise_speed`` (the speed profile's ceiling), from rest to rest within
    ``max_accel`` (a multirotor), the climb within ``max_climb_rate`` and the descent within
    ``max_descent_rate``.

    In a ``wind`` (:class:`trajopt.motion.wind.Wind`) of at most ``wind_max`` m/s, ``cruise_speed``
    bounds the *airspeed* (docs/vehicle-energy-wind.md), so the ground speed may exceed it
    in a tailwind. The displacement ``d`` is then ``int v_air dt + int w dt`` with ``int w dt
    = S e`` (``e`` the wind's direction, ``0 <= S <= wind_max T``), so ``T >= |d| /
    max_s c(s)``, ``c(s)`` the ground speed along ``d`` at airspeed ``cruise_speed`` in the
    wind ``s e`` (:func:`trajopt.motion.timing.ground_speed_bound`, concave in ``s``: its maximum
    over ``[0, wind_max]`` is at ``min(wind_max, V cot phi)``, ``phi`` the angle between ``d``
    and ``e``); the acceleration from and to rest is bounded with the largest ground speed
    ``cruise_speed + wind_max``."""
    from trajopt.motion.timing import ground_speed_bound

    d = (np.asarray(b, float) - np.asarray(a, float)) * scale
    length = float(np.linalg.norm(d))
    v, acc = vehicle.cruise_speed, vehicle.max_accel
    v_top = v  # the largest ground speed along the line
    v_acc = v  # the largest ground speed at all (the acceleration phase's ceiling)
    w = 0.0 if wind is None or wind.calm else float(wind_max)
    if w > 0.0 and length > 0.0:
        e = wind.unit_vector
        cos = float(np.dot(d / length, e))
        sin = math.sqrt(max(1.0 - cos * cos, 0.0))
        if cos > 0.0:
            s = w if sin * w <= v * cos else v * cos / sin
            v_top = float(ground_speed_bound(d / length, s * e, v))
        v_acc = v + w
    bounds = {"cruise_speed": length / v_top}
    if not vehicle.fixed_wing:  # starts and stops at rest: accelerates to cruise and back
        if length < v_acc * v_acc / acc:  # never reaches cruise: the acceleration sets it
            bounds["max_accel"] = 2.0 * math.sqrt(length / acc)
        else:
            bounds["cruise_speed"] = max(length / v_top, length / v_acc + v_acc / acc)
    dz = float(d[2])
    bounds["max_climb_rate" if dz > 0 else "max_descent_rate"] = abs(dz) / (
        vehicle.max_climb_rate if dz > 0 else vehicle.max_descent_rate)
    key = max(bounds, key=bounds.__getitem__)
    return bounds[key], key


def _legs(scenario: Any, order: str, dispatch: bool) -> list[tuple[str, str, Any, Any]]:
    """Every leg the mission will plan and time: the locator's (consecutive in the given
    order; every pair for the shortest order) and, with the dispatch, base -> fire."""
    pts = [("start", scenario.start)] + [(f.name, f.position) for f in scenario.fires]
    if order == "shortest":
        legs = [(pa[0], pb[0], pa[1], pb[1]) for i, pa in enumerate(pts)
                for pb in pts[1:] if pb is not pa]
    else:
        legs = [(pa[0], pb[0], pa[1], pb[1]) for pa, pb in zip(pts[:-1], pts[1:])]
    if dispatch:
        bases = scenario.fleet.base or (scenario.start,)
        legs += [(f"base {k}", f.name, b, f.position) for k, b in enumerate(bases)
                 for f in scenario.fires]
    return legs


def _pads_bound(scenario: Any, spacing: float) -> float:
    """Most points ``spacing`` apart that fit in the workspace's (x, y) box: the hexagonal
    packing bound of discs of diameter ``spacing`` in the box grown by half of it (inf for a
    spacing too small to count)."""
    lo, hi = np.asarray(scenario.workspace.lower, float), np.asarray(
        scenario.workspace.upper, float)
    wx, wy = (hi - lo)[:2]
    with np.errstate(over="ignore", divide="ignore"):
        n = 2.0 / math.sqrt(3.0) * float(wx + spacing) * float(wy + spacing) / np.float64(
            spacing) ** 2
    return float(math.floor(n)) if math.isfinite(n) else math.inf


def check_mission(scenario: Any, n_uavs: int | None = None, dispatch: bool = True,
                  order: str = "given", timing: bool = True,
                  tracking_margin: bool = True, source: str | None = None) -> None:
    """Refuse (:class:`ScenarioError`, one line naming the key and the limit) a mission of
    ``scenario`` that cannot be planned within :data:`LIMITS`, or whose planning clearance
    (``clearance`` + the vehicle's ``tracking_margin`` when ``tracking_margin``) does not
    fit under the ceiling. ``n_uavs`` defaults to ``[fleet] size``; ``source`` names the
    scenario in the error (its file; default: its name)."""
    from ..fleet.dispatch import PAD_SPACING
    from ..planning.legs import export_dt, planning_environment

    src = scenario.name if source is None else source
    veh, fl, scale = scenario.vehicle, scenario.fleet, scenario.scale
    n = fl.size if n_uavs is None else int(n_uavs)
    who = "fleet.size" if n == fl.size else "--uavs"
    if n > LIMITS["uavs"]:
        raise ScenarioError(f"{src}: {who}: at most {LIMITS['uavs']:,} UAVs per mission (the "
                            f"dispatch deconflicts every pair), got {n:,}")
    try:  # the clearance the legs are planned with must fit under the ceiling
        planning_environment(scenario, tracking_margin)
    except ValueError as e:  # trajopt.Environment's refusal, naming planner.clearance
        c = scenario.planner.clearance
        extra = veh.tracking_margin / scale if tracking_margin else 0.0
        raise ScenarioError(
            f"{src}: planner.clearance {c:g} + vehicle.tracking_margin {extra:g} (planned "
            f"with both): {str(e).split(': ', 1)[-1]}; lower them or raise "
            "workspace.upper[2]") from None
    n_fires = len(scenario.fires)
    if order == "shortest" and n_fires > LIMITS["order fires"]:
        raise ScenarioError(f"{src}: fires: --order shortest plans every pair of the {n_fires} "
                            f"fires ({n_fires * (n_fires + 1):,} legs); at most "
                            f"{LIMITS['order fires']} fires (use --order given)")
    if not (timing or dispatch):
        return
    step = export_dt(scenario)
    legs = _legs(scenario, order, dispatch)
    times = [flight_time_bound(a, b, veh, scale, scenario.wind, scenario.wind_max)
             for _, _, a, b in legs]
    worst = int(np.argmax([t for t, _ in times]))
    t_leg, key = times[worst]
    if t_leg / step > LIMITS["flight steps"]:
        name_a, name_b, a, b = legs[worst]
        dist = float(np.linalg.norm(np.subtract(b, a))) * scale
        raise ScenarioError(
            f"{src}: vehicle.{key}: {getattr(veh, key):g} makes leg {name_a} -> {name_b} "
            f"({dist:.4g} m) last at least {_human(t_leg)}, more than the "
            f"{LIMITS['flight steps']:,} time steps of {step:g} s a timed flight may have "
            f"({_human(LIMITS['flight steps'] * step)})")
    if not dispatch:
        return
    g = PAD_SPACING * fl.separation
    room = _pads_bound(scenario, g)
    if n > room:
        raise ScenarioError(f"{src}: {who}: {n:,} UAVs need pads {g:g} units apart "
                            f"({PAD_SPACING:g} x fleet.separation), but the workspace holds "
                            f"at most {int(room):,}; fewer UAVs or a smaller "
                            "fleet.separation")
    # the locator's flight, a lower bound on the mission's duration
    if order == "shortest":
        t_loc = max(flight_time_bound(scenario.start, f.position, veh, scale, scenario.wind,
                                      scenario.wind_max)[0]
                    for f in scenario.fires)
    else:  # the first legs are the locator's, in order
        t_loc = sum(t for t, _ in times[:n_fires])
    t_mission = t_loc + fl.assess_time * max(n_fires - 1, 0)
    # the separation check's grid: 1 % of the separation at the ground speed bound in the
    # wind (swarm.fleet.dispatch's; Scenario.ground_speed_max)
    v_ground = scenario.ground_speed_max
    dt = min(0.05, 0.01 * fl.separation * scale / v_ground)
    instants = t_mission / dt
    if instants > LIMITS["separation instants"]:
        windy = f" + wind {scenario.wind_max:g}" if scenario.wind_max > 0 else ""
        raise ScenarioError(
            f"{src}: fleet.separation: {fl.separation:g} with vehicle.max_speed "
            f"{veh.max_speed:g}{windy} m/s: the separation check samples every {dt:.3g} s "
            f"(1 % of the separation at full speed), at least {instants:.3g} instants over the "
            f"mission's {_human(t_mission)} or more, more than the limit "
            f"{LIMITS['separation instants']:.3g}; raise fleet.separation or lower "
            "vehicle.max_speed")
