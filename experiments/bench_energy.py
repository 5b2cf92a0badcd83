"""Energy and wind in the plan: the legs' and members' energies, the energy-blind against the
energy-aware dispatch, the durations in still air and in wind, and what it all costs in
planning time (docs/vehicle-energy-wind.md).

For each scenario (``yan2024``, whose units are metres, and ``jacksboro``, a real DEM in
metres) the whole mission with its dispatch is planned three times in one run, side by side:

1. ``blind``: calm, the energy-blind dispatch (``plan_mission(..., energy=False)``: planned
   flight time as the assignment's cost, no battery): the baseline, today's rule;
2. ``aware``: calm, the energy-aware dispatch (the sorties' Wh as the cost, a UAV sent only
   if it can fly out, hold station ``assess_time`` and come back with the reserve);
3. ``aware+wind``: the same in a constant ``--wind`` m/s wind from ``--direction``, every leg
   and member timed with the airspeed limit in that wind.

Per leg: length, duration and Wh calm and in wind, the locator's battery on arrival. Per run:
the UAVs sent to each fire, the UAVs that would run dry (land below the reserve), the Wh of
the sorties; and the planning time against the baseline. The vehicle is the scenario's (the
default: Zeng, Xu & Zhang 2019's Table I rotorcraft behind an 80 % drive, 100 Wh battery, 90 %
usable, 20 % reserve: 72 Wh to the reserve).

Run: ``python experiments/bench_energy.py [--scenario yan2024 jacksboro] [--wind 5]
[--direction 270] [--profile constant|power|log] [--refine nlp] [--uavs N] [--json out.json]
[--fly-line]``; ``--fly-line`` also flies a 100 m line in rotorpy in the same wind speed,
constant and with Dryden gusts (docs/vehicle-energy-wind.md). ``--fly-legs
[--fly-seconds S]`` instead flies every leg of the scenarios, timed in the wind, in rotorpy in
that wind plus Dryden gusts, and reports the max and RMS tracking error per leg (``S``: only
the first S seconds of each jacksboro leg; ``--legs F4->F5 ...``: only those legs; a whole
jacksboro leg takes 40-100 min of simulation on the shared machine).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

import numpy as np

from swarm import load_scenario
from swarm.strategy.mission import plan_mission
from trajopt.motion.energy import Battery, hover_power, power_model
from trajopt.motion.wind import Wind
from trajopt.refinement.registry import METHODS


def _runs(sc: Any, wind: Wind, refine: str, uavs: int | None) -> list[tuple[str, Any, float]]:
    """The three plans of the module text, timed: ``(label, mission, seconds)``. An
    untimed warm-up plan first (the locator's legs, no dispatch) pays what the first plan
    of a process pays alone (imports, the NLP's compiled functions, the terrain's caches),
    which otherwise inflated the baseline, the first timed run (by 30 % on yan2024)."""
    windy = load_scenario({**sc.to_dict(), "wind": wind.to_dict()})
    plan_mission(sc, seed=0, refine=refine, n_uavs=uavs, dispatch=False)
    out = []
    for label, s, energy in (("blind", sc, False), ("aware", sc, True),
                             ("aware+wind", windy, True)):
        t0 = time.perf_counter()
        m = plan_mission(s, seed=0, refine=refine, n_uavs=uavs, dispatch=True, n_jobs=1,
                         energy=energy)
        out.append((label, m, time.perf_counter() - t0))
    return out


def run(names: tuple[str, ...] = ("yan2024", "jacksboro"), wind: float = 5.0,
        direction: float = 270.0, profile: str = "constant", refine: str = "nlp",
        uavs: int | None = None, report=print) -> list[dict[str, Any]]:
    """Plan each scenario three ways and report; returns one row per leg and per run."""
    rows: list[dict[str, Any]] = []
    w = Wind(speed=wind, direction=direction, profile=profile)
    for name in names:
        sc = load_scenario(name)
        veh = sc.vehicle
        bat = Battery.of(veh)
        model = power_model(veh)
        runs = _runs(sc, w, refine, uavs)
        report(f"\n{name}: plan_mission(seed=0, refine={refine!r}, dispatch=True); scale "
               f"{sc.scale:g} m/unit; vehicle {veh.kind}, {veh.mass:.2f} kg, hover "
               f"{hover_power(veh):.1f} W, V_me {model.max_endurance_speed():.1f} m/s, "
               f"V_mr {model.max_range_speed():.1f} m/s; battery {veh.battery_wh:g} Wh, "
               f"{bat.available_wh:.1f} Wh to the {100 * veh.battery_reserve:.0f} % reserve; "
               f"wind {wind:g} m/s from {direction:g} deg ({profile})")
        calm, windy = runs[1][1], runs[2][1]
        head = (f"{'leg':10} {'km':>7} {'s calm':>8} {'s wind':>8} {'ratio':>6} "
                f"{'Wh calm':>8} {'Wh wind':>8} {'bat. calm':>9} {'bat. wind':>9}")
        report(head)
        report("-" * len(head))
        dc, dw = calm.to_dict(samples=False), windy.to_dict(samples=False)
        for leg, lw, a, b in zip(calm.legs, windy.legs, dc["legs"], dw["legs"]):
            km = leg.trajectory.length() * sc.scale / 1000.0
            row = {"scenario": name, "leg": f"{leg.source}->{leg.target}", "km": km,
                   "duration_calm_s": leg.duration, "duration_wind_s": lw.duration,
                   "wh_calm": leg.energy_wh, "wh_wind": lw.energy_wh,
                   "battery_calm": a["battery_arrive"], "battery_wind": b["battery_arrive"]}
            rows.append(row)
            report(f"{row['leg']:10} {km:7.3f} {leg.duration:8.1f} {lw.duration:8.1f} "
                   f"{lw.duration / leg.duration:6.3f} {leg.energy_wh:8.2f} "
                   f"{lw.energy_wh:8.2f} {100 * a['battery_arrive']:8.1f}% "
                   f"{100 * b['battery_arrive']:8.1f}%")
        report("-" * len(head))
        for label, d in (("calm", dc), ("wind", dw)):
            loc = d["energy"]["locator"]
            report(f"locator ({label}): {len(calm.legs)} legs + assess_time "
                   f"{sc.fleet.assess_time:g} s at each fire before the last = "
                   f"{loc['wh']:.2f} Wh of {loc['available_wh']:.1f}: battery at the end "
                   f"{100 * loc['battery_end']:.1f} %" + (" (RUNS DRY)" if loc["runs_dry"]
                                                          else ""))
        report("")
        head = (f"{'run':11} {'plan s':>7} {'x base':>6} {'energy s':>8} {'sent':>5} "
                f"{'per fire':>18} {'dry':>4} {'Wh sorties':>10} {'max Wh':>7} "
                f"{'min end %':>9}")
        report(head)
        report("-" * len(head))
        base_s = runs[0][2]
        for label, m, secs in runs:
            d = m.dispatch
            fl = [f.energy for f in d.flights]
            per = [sum(f.fire == fire for f in d.flights) for fire in m.order.names] \
                if m.order is not None else []
            en = d.energy
            row = {"scenario": name, "run": label, "plan_s": secs, "ratio": secs / base_s,
                   "energy_step_s": d.timings.get("energy", 0.0), "sent": len(d.flights),
                   "per_fire": dict(zip(m.order.names, per)), "runs_dry": en["runs_dry"],
                   "sortie_wh": en["total_wh"],
                   "max_sortie_wh": max((e["total_wh"] for e in fl), default=0.0),
                   "min_battery_end": min((e["battery_end"] for e in fl), default=1.0),
                   "members": [{"uav": f.uav, "fire": f.fire, **f.energy}
                               for f in d.flights]}
            rows.append(row)
            report(f"{label:11} {secs:7.1f} {secs / base_s:6.2f} {row['energy_step_s']:8.2f} "
                   f"{len(d.flights):5d} {' '.join(map(str, per)):>18} "
                   f"{len(en['runs_dry']):4d} {en['total_wh']:10.1f} "
                   f"{row['max_sortie_wh']:7.1f} {100 * row['min_battery_end']:9.1f}")
        report("-" * len(head))
        for label, m, _ in runs:
            if not m.dispatch.flights:
                report(f"members ({label}): none sent: "
                       f"{m.dispatch.assignment.message}")
                continue
            by: dict[str, list[Any]] = {}
            for f in m.dispatch.flights:
                by.setdefault(f.fire, []).append(f.energy)
            parts = [f"{k}: {len(v)} x {np.mean([e['energy_wh'] for e in v]):.1f} Wh out, "
                     f"sortie {max(e['total_wh'] for e in v):.1f}"
                     + (f", {sum(e['runs_dry'] for e in v)} dry" if any(
                         e["runs_dry"] for e in v) else "") for k, v in by.items()]
            report(f"members ({label}): " + "; ".join(parts))
    return rows


def fly_line(wind: float = 5.0, report=print) -> list[dict[str, Any]]:
    """rotorpy's wind models on a 100 m straight line at 10 m, flown at 10 m/s by the
    Hummingbird (swarm.fleet.flight.fly): still air, a crosswind and a headwind of ``wind`` m/s,
    constant and with Dryden gusts (swarm.fleet.flight.dryden_gusts, seed 0)."""
    from swarm.fleet.flight import dryden_gusts, fly
    from trajopt import Path, Vehicle, time_parametrize

    tr = time_parametrize(Path.straight([0, 0, 10], [100, 0, 10]).dense(), Vehicle())
    cases = [("still", (0.0, 0.0, 0.0)), ("crosswind (+y)", (0.0, wind, 0.0)),
             ("headwind (-x)", (-wind, 0.0, 0.0)),
             ("crosswind + Dryden", dryden_gusts((0.0, wind, 0.0), altitude=10)),
             ("headwind + Dryden", dryden_gusts((-wind, 0.0, 0.0), altitude=10))]
    report(f"\n100 m line at 10 m, 10 m/s, rotorpy Hummingbird, se3+drag, {wind:g} m/s wind")
    report(f"{'wind':20} {'max err m':>10} {'RMS m':>7}")
    out = []
    for name, w in cases:
        f = fly(tr, wind=w, name=name)
        out.append({"wind": name, "max_error_m": f.max_error, "rms_error_m": f.rms_error})
        report(f"{name:20} {f.max_error:10.3f} {f.rms_error:7.3f}")
    return out


def fly_legs(names: tuple[str, ...], wind: float = 5.0, direction: float = 270.0,
             refine: str = "nlp", seconds: dict[str, float] | None = None,
             report=print, legs: tuple[str, ...] = ()) -> list[dict[str, Any]]:
    """Every leg of each scenario, planned and timed in the ``[wind]`` (``wind`` m/s from
    ``direction``), flown in rotorpy in that wind plus its Dryden gusts
    (:func:`swarm.fleet.flight.scenario_wind`, seed 0); ``seconds[name]`` flies only the first
    that many seconds of each leg (settle 0); ``legs`` (names such as ``"F4->F5"``) flies
    only those. Max and RMS tracking error per leg, and the simulation's wall time."""
    from swarm.fleet.flight import fly, scenario_wind, window

    out = []
    for name in names:
        sc0 = load_scenario(name)
        sc = load_scenario({**sc0.to_dict(), "wind": {"speed": wind, "direction": direction}})
        m = plan_mission(sc, seed=0, refine=refine)
        cut = (seconds or {}).get(name)
        report(f"\n{name}: legs timed in {wind:g} m/s from {direction:g} deg, flown in rotorpy "
               f"(Hummingbird, se3+drag, 100 Hz) in that wind + Dryden gusts"
               + (f"; first {cut:g} s of each leg" if cut else ""))
        report(f"{'leg':10} {'flown s':>8} {'max err m':>10} {'RMS m':>7} {'margin m':>9} "
               f"{'wall s':>7}")
        for leg in m.legs:
            if legs and f"{leg.source}->{leg.target}" not in legs:
                continue
            tr = leg.trajectory
            if cut and tr.duration > cut:  # its first ``cut`` seconds (from rest: the start)
                tr = window(tr, 0.0, cut)
            f = fly(tr, sc.environment, wind=scenario_wind(sc, gusts=True),
                    name=f"{leg.source}->{leg.target}", settle=0.0 if cut else 1.0)
            row = {"scenario": name, "fly_leg": f.name, "flown_s": tr.duration,
                   "max_error_m": f.max_error, "rms_error_m": f.rms_error,
                   "margin_m": sc.vehicle.tracking_margin, "wall_s": f.time_s}
            out.append(row)
            report(f"{f.name:10} {tr.duration:8.1f} {f.max_error:10.3f} {f.rms_error:7.3f} "
                   f"{sc.vehicle.tracking_margin:9.2f} {f.time_s:7.0f}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", nargs="+", default=["yan2024", "jacksboro"])
    ap.add_argument("--wind", type=float, default=5.0, help="wind speed, m/s")
    ap.add_argument("--direction", type=float, default=270.0,
                    help="degrees the wind blows from (270: a westerly)")
    ap.add_argument("--profile", default="constant", choices=("constant", "power", "log"))
    ap.add_argument("--refine", default="nlp", choices=(*METHODS, "none"))
    ap.add_argument("--uavs", type=int, default=None, help="fleet size (default [fleet] size)")
    ap.add_argument("--json", default=None, help="write the rows to this file")
    ap.add_argument("--fly-line", action="store_true",
                    help="also fly a straight line in rotorpy in the wind (needs rotorpy)")
    ap.add_argument("--fly-legs", action="store_true",
                    help="only fly every leg of the scenarios, timed in the wind, in rotorpy "
                    "with Dryden gusts (needs rotorpy)")
    ap.add_argument("--fly-seconds", type=float, default=None,
                    help="with --fly-legs: fly only the first this many seconds of each "
                    "jacksboro leg (its legs last 680-1230 s)")
    ap.add_argument("--legs", nargs="+", default=(),
                    help="with --fly-legs: fly only these legs (e.g. 'F4->F5')")
    a = ap.parse_args(argv)
    try:
        Wind(speed=a.wind, direction=a.direction, profile=a.profile)
    except ValueError as e:
        print(f"bench_energy: {e}", file=sys.stderr)
        return 2
    if a.fly_legs:
        rows = fly_legs(tuple(a.scenario), a.wind, a.direction, a.refine,
                        {"jacksboro": a.fly_seconds} if a.fly_seconds else None,
                        legs=tuple(a.legs))
        if a.json:
            with open(a.json, "w") as f:
                json.dump(rows, f, indent=1)
        return 0
    rows = run(tuple(a.scenario), a.wind, a.direction, a.profile, a.refine, a.uavs)
    if a.fly_line:
        rows += fly_line(a.wind)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
