"""The battery of every flight: the locator's legs and each member's sortie, out, hold, back.

The energy of a timed trajectory is :func:`trajopt.motion.energy.energy_wh` (Zeng, Xu & Zhang 2019's
rotary-wing power, or the drag polar of a fixed wing) from the airspeed in the scenario's
``[wind]``; the battery is the ``[vehicle]``'s (:class:`trajopt.motion.energy.Battery`:
``battery_wh``, ``battery_usable``, ``battery_reserve``). The state of charge is the fraction of the
usable energy left (what an autopilot's battery estimate shows); a flight *runs dry* when it would
land below the reserve.

**A member's sortie** (docs/vehicle-energy-wind.md, "Allocation under energy"): take off from
its pad, fly to its station, hold station for ``[fleet] assess_time`` seconds hovering in the
wind there, and come back to its base: the route flown in reverse (timed anew: climb and
descent swap), then down onto the pad. :func:`sortie_costs` gives, per (UAV, fire), the Wh of
that whole sortie on the shared (base, fire) route: the cost the assignment minimises
(:func:`swarm.fires.allocation.assign`) with the battery's available energy as each UAV's
endurance, so a UAV is sent only where it can go, hold and come back with the reserve.
:func:`flight_energy` gives the figures of a member's own flown track, written with its
``dispatch[i]`` entry of mission.json.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from trajopt.motion.energy import Battery, energy_wh, power_model

__all__ = ["leg_energy", "hold_wh", "return_trajectory", "sortie_costs", "flight_energy",
           "locator_energy", "track_trajectory"]


def _air(scenario: Any) -> dict[str, Any]:
    return scenario.in_wind


def leg_energy(trajectory: Any, scenario: Any) -> float:
    """Wh drawn to fly a timed ``trajectory`` with the scenario's vehicle in its wind."""
    return float(energy_wh(trajectory, scenario.vehicle, **_air(scenario)))


def hold_wh(scenario: Any, where: Sequence[float], seconds: float) -> float:
    """Wh of hovering ``seconds`` at ``where`` (scenario units) in the scenario's wind there
    (a fixed wing's loiter is not modelled: its cruise power at ``cruise_speed`` instead)."""
    if seconds <= 0:
        return 0.0
    veh = scenario.vehicle
    model = power_model(veh)
    w = 0.0
    if not scenario.wind.calm:
        p = np.asarray(where, float)
        ground = float(np.asarray(scenario.terrain.height(p[0], p[1])))
        w = float(np.linalg.norm(scenario.wind.velocity(p, ground, scenario.scale)[:2]))
    speed = veh.cruise_speed if veh.fixed_wing else w
    return float(model(speed, 0.0)) * float(seconds) / 3600.0


def return_trajectory(trajectory: Any, scenario: Any) -> Any:
    """The path of ``trajectory`` flown back, end to start, timed anew under the vehicle's
    limits in the scenario's wind (:func:`trajopt.motion.timing.time_parametrize`)."""
    from trajopt.motion.timing import time_parametrize

    tr = trajectory
    n = max(int(math.ceil(tr.duration / 0.25)), 2)
    back = tr.position(np.linspace(tr.duration, 0.0, n + 1))
    return time_parametrize(back, scenario.vehicle, scenario.scale, **_air(scenario))


def _vertical_wh(scenario: Any, height: float, up: bool) -> float:
    """Wh of a vertical climb (``up``) or descent of ``height`` units from or to the ground
    (the wind at its own height above that ground)."""
    from trajopt.motion.timing import time_parametrize

    if height <= 0:
        return 0.0
    a, b = np.zeros(3), np.array([0.0, 0.0, height])
    seg = np.linspace(a, b, 25) if up else np.linspace(b, a, 25)
    tr = time_parametrize(seg, scenario.vehicle, scenario.scale)
    wind = None if scenario.wind.calm else scenario.wind
    return float(energy_wh(tr, scenario.vehicle, wind=wind))


def track_trajectory(track: Any, t0: float, t1: float, dt: float = 0.25) -> Any:
    """A deconflicted :class:`swarm.fleet.deconflict.Track` over ``[t0, t1]`` as one
    :class:`trajopt.Trajectory` (time from ``t0``): knots ``dt`` apart at which its position,
    velocity and acceleration are the track's own (swerves included)."""
    from trajopt.motion.trajectory import Trajectory

    k = max(int(math.ceil((t1 - t0) / dt)), 1)
    t = np.linspace(t0, t1, k + 1)
    scale = track.pieces[0][1].scale
    return Trajectory(t - t0, track.position(t), track.velocity(t), track.acceleration(t),
                      scale)


def sortie_costs(scenario: Any, shared: dict[tuple[int, int], tuple[Any, Any]],
                 base_of: Sequence[int], pads: np.ndarray, tops: np.ndarray,
                 btops: np.ndarray, takeoff: float, rise: Sequence[float],
                 clear: np.ndarray, hold_s: float | None = None
                 ) -> tuple[np.ndarray, float, dict[str, Any]]:
    """``(costs (U, F) Wh, endurance Wh, detail)``: the Wh of UAV u's whole sortie to fire f
    (module text) on the shared route ``shared[(base, f)] = (leg, trajectory)``; ``inf``
    where the route is not clear (``clear (U, F)``). ``pads``/``tops`` are the UAVs' pads
    and the points ``takeoff`` units above them, ``btops`` the bases' tops, ``rise[f]`` the
    height the members descend onto fire f's stations. The endurance is the battery's
    available energy (to the reserve). ``detail`` holds per (base, fire) the out, hold and
    back Wh. The hold on station is ``hold_s`` seconds (default ``[fleet] assess_time``)."""
    veh = scenario.vehicle
    scale = scenario.scale
    hold_s = scenario.fleet.assess_time if hold_s is None else float(hold_s)
    memo: dict[tuple[float, bool], float] = {}

    def vertical(h: float, up: bool) -> float:  # timed once per height and way
        if (h, up) not in memo:
            memo[(h, up)] = _vertical_wh(scenario, h, up)
        return memo[(h, up)]

    climb_wh, land_wh = vertical(takeoff, True), vertical(takeoff, False)
    per: dict[tuple[int, int], dict[str, float]] = {}
    for (b, f), (_leg, tr) in shared.items():
        down, up = vertical(rise[f], False), vertical(rise[f], True)
        out = climb_wh + leg_energy(tr, scenario) + down
        back = up + leg_energy(return_trajectory(tr, scenario), scenario) + land_wh
        per[(b, f)] = {"out_wh": out, "hold_wh": hold_wh(scenario, tr.end, hold_s),
                       "back_wh": back}
    u_n, f_n = clear.shape
    cost = np.full((u_n, f_n), np.inf)
    # the short hop between a pad's top and its base's top, both ways, at the hover power
    # (above the cruise power of Zeng's rotorcraft: a bound, not an estimate)
    p_hover = float(power_model(veh)(veh.cruise_speed if veh.fixed_wing else 0.0, 0.0))
    for u in range(u_n):
        b = int(base_of[u])
        hop_s = 2.0 * float(np.linalg.norm(tops[u] - btops[b])) * scale / veh.cruise_speed
        for f in range(f_n):
            if clear[u, f]:
                e = per[(b, f)]
                cost[u, f] = e["out_wh"] + e["hold_wh"] + e["back_wh"] + p_hover * hop_s / 3600
    bat = Battery.of(veh)
    detail = {"hold_s": hold_s, "available_wh": bat.available_wh,
              "routes": {f"{b},{f}": v for (b, f), v in sorted(per.items())}}
    return cost, bat.available_wh, detail


def flight_energy(scenario: Any, track: Any, depart: float, station: Sequence[float],
                  back_wh: float, hold_s: float | None = None) -> dict[str, Any]:
    """A member's figures for mission.json's ``dispatch[i]``: ``energy_wh`` of its flown
    ``track`` (take-off at ``depart`` to rest on station, :func:`track_trajectory`), ``hold_s``
    and ``hold_wh`` on station (``hold_s``, default ``[fleet] assess_time``), ``return_wh``
    (``back_wh``: its base's route flown back),
    ``battery_arrive`` and ``battery_end`` (state of charge on station and back on its pad,
    fractions of the usable energy) and ``runs_dry`` (it would land below the reserve)."""
    bat = Battery.of(scenario.vehicle)
    out = leg_energy(track_trajectory(track, depart, track.end_time), scenario)
    hold_s = scenario.fleet.assess_time if hold_s is None else float(hold_s)
    hold = hold_wh(scenario, station, hold_s)
    total = out + hold + float(back_wh)
    return {"energy_wh": out, "hold_s": hold_s, "hold_wh": hold, "return_wh": float(back_wh),
            "total_wh": total, "battery_arrive": float(bat.state_of_charge(out)),
            "battery_end": float(bat.state_of_charge(total)), "runs_dry": not bat.suffices(total)}


def locator_energy(mission: Any) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Per leg ``{"energy_wh", "battery_arrive"}`` and the locator's summary ``{"wh",
    "battery_end", "runs_dry"}``: its legs and the ``assess_time`` hover at every fire
    before the last (the mission's duration, :attr:`MissionResult.duration`), on one
    battery. Legs without a trajectory or stored energy are skipped (None)."""
    sc = mission.scenario
    bat = Battery.of(sc.vehicle)
    used = 0.0
    rows: list[dict[str, Any]] = []
    for i, leg in enumerate(mission.legs):
        e = getattr(leg, "energy_wh", None)
        if e is None:
            rows.append({})
            continue
        if i > 0:  # the hover at the fire this leg leaves
            used += hold_wh(sc, leg.start, sc.fleet.assess_time)
        used += float(e)
        rows.append({"energy_wh": float(e), "battery_arrive": float(bat.state_of_charge(used))})
    summary = {"wh": used, "battery_end": float(bat.state_of_charge(used)),
               "available_wh": bat.available_wh, "runs_dry": not bat.suffices(used)}
    return rows, summary
