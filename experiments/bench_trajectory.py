"""Benchmark of the time parametrisation: ours (convex b(s) programme, cvxpy/Clarabel)
against toppra on the same paths, and rotorpy's minimum-snap trajectory on the same thinned
waypoints, side by side in one run.

For every leg's flown path of a planned mission (yan2024 and a few random scenarios):

- ours: :func:`trajopt.time_parametrize` wall time (median of ``--repeat`` runs after one
  warm-up that builds the cached programme) and duration;
- toppra (Pham & Pham 2018): the same path and limits
  (:func:`trajopt.motion.timing.toppra_reference`, 1000 stations), wall time, duration and
  the ratio ours / toppra;
- MinSnap (rotorpy.trajectories.minsnap, Mellinger & Kumar 2011; time allocation from an
  average speed): on the leg's waypoints thinned by Ramer-Douglas-Peucker at 0.25 units,
  (a) at ``v_avg = cruise_speed``: its duration, peak acceleration and whether it meets the
  vehicle's limits; (b) time-scaled to the limits: the largest ``v_avg`` (bisection) whose
  trajectory passes the same finite-difference check, its duration and peak acceleration.

Run: ``python experiments/bench_trajectory.py [--random 3] [--refine nlp] [--repeat 5]``.
``run(...)`` returns the rows for experiments/benchmark.py.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

import numpy as np

from swarm import load_scenario, random_scenario
from swarm.exports.export import rdp
from swarm.strategy.mission import plan_mission
from trajopt import check_limits, time_parametrize
from trajopt.motion.timing import toppra_reference
from trajopt.refinement.registry import METHODS


def _minsnap(points_m: np.ndarray, v_avg: float, v_max: float):
    from rotorpy.trajectories.minsnap import MinSnap

    return MinSnap(points_m, v_max=v_max, v_avg=v_avg, verbose=False)


def _sample_minsnap(ms: Any, dt: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    T = float(ms.t_keyframes[-1])
    t = np.linspace(0.0, T, max(int(np.ceil(T / dt)), 2) + 1)
    out = [ms.update(tt) for tt in t]
    x = np.array([o["x"] for o in out])
    a = np.array([o["x_ddot"] for o in out])
    return t, x, a


def minsnap_at_limits(points_m: np.ndarray, vehicle: Any, iters: int = 10) -> dict[str, Any]:
    """rotorpy's MinSnap through ``points_m (W, 3)`` (metres): at ``v_avg = cruise`` and at the
    largest ``v_avg`` that meets ``vehicle``'s limits by the finite-difference check (its own
    midpoint speed bound at ``max_speed``; a QP it cannot solve counts as not meeting them)."""
    cruise = vehicle.cruise_speed

    def evaluate(v_avg: float) -> dict[str, Any]:
        try:
            ms = _minsnap(points_m, v_avg, vehicle.max_speed)
        except (TypeError, ValueError, ArithmeticError):  # its QP found no solution
            nan = float("nan")
            return {"v_avg": v_avg, "duration": nan, "peak_accel": nan, "peak_speed": nan,
                    "ok": False}
        t, x, a = _sample_minsnap(ms)
        rep = check_limits(t, x, vehicle, 1.0, speed=cruise)
        return {"v_avg": v_avg, "duration": float(t[-1]), "peak_accel": rep.max_accel,
                "peak_speed": rep.max_speed, "ok": rep.ok}

    naive = evaluate(cruise)
    lo, hi = 0.05 * cruise, cruise
    best = evaluate(lo)
    if naive["ok"]:
        best = naive
    else:
        for _ in range(iters):
            mid = 0.5 * (lo + hi)
            r = evaluate(mid)
            if r["ok"]:
                lo, best = mid, r
            else:
                hi = mid
    return {"naive": naive, "limits": best}


def bench_leg(name: str, samples: np.ndarray, vehicle: Any, scale: float, repeat: int,
              tolerance: float = 0.25) -> dict[str, Any]:
    time_parametrize(samples, vehicle, scale)  # warm-up: builds the cached programme
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        tr = time_parametrize(samples, vehicle, scale)
        times.append(time.perf_counter() - t0)
    ref = toppra_reference(samples, vehicle, scale)
    wp = samples[rdp(samples, tolerance)] * scale
    ms = minsnap_at_limits(wp, vehicle)
    rep = tr.check(vehicle)
    return {
        "leg": name, "length_m": tr.solver.length_m, "waypoints": len(wp),
        "ours_ms": 1e3 * statistics.median(times), "ours_s": tr.duration,
        "ours_peak_accel": rep.max_accel, "ours_ok": rep.ok,
        "toppra_ms": 1e3 * ref["time_s"], "toppra_s": ref["duration"],
        "ratio_toppra": tr.duration / ref["duration"],
        "minsnap_cruise_s": ms["naive"]["duration"],
        "minsnap_cruise_peak_accel": ms["naive"]["peak_accel"],
        "minsnap_cruise_ok": ms["naive"]["ok"],
        "minsnap_v_avg": ms["limits"]["v_avg"], "minsnap_s": ms["limits"]["duration"],
        "minsnap_peak_accel": ms["limits"]["peak_accel"],
        "ratio_minsnap": ms["limits"]["duration"] / tr.duration,
    }


def run(n_random: int = 2, refine: str = "nlp", repeat: int = 5, seed: int = 0,
        progress: bool = True) -> list[dict[str, Any]]:
    """Rows (one per leg) for yan2024 and ``n_random`` random scenarios."""
    scenarios = [load_scenario("yan2024")] + [random_scenario(s, n_fires=2)
                                              for s in range(1, n_random + 1)]
    rows = []
    for sc in scenarios:
        m = plan_mission(sc, seed=seed, refine=refine, timing=False)
        for leg in m.legs:
            if leg.best_path.length == 0:
                continue
            row = bench_leg(f"{sc.name} {leg.source}->{leg.target}", leg.best_path.dense(),
                            sc.vehicle, sc.scale, repeat)
            rows.append(row)
            if progress:
                print(f"  {row['leg']}: {row['ours_ms']:.1f} ms, ratio {row['ratio_toppra']:.4f}",
                      file=sys.stderr)
    return rows


def table(rows: list[dict[str, Any]]) -> str:
    head = ("| leg | m | ours ms | toppra ms | ours s | toppra s | ours/toppra | ours peak a | "
            "MinSnap@cruise s (peak a, ok) | MinSnap@limits v_avg, s, peak a | MinSnap/ours |")
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        lines.append(
            f"| {r['leg']} | {r['length_m']:.1f} | {r['ours_ms']:.1f} | {r['toppra_ms']:.0f} | "
            f"{r['ours_s']:.2f} | {r['toppra_s']:.2f} | {r['ratio_toppra']:.4f} | "
            f"{r['ours_peak_accel']:.2f} | {r['minsnap_cruise_s']:.2f} "
            f"({r['minsnap_cruise_peak_accel']:.2f}, {'yes' if r['minsnap_cruise_ok'] else 'no'})"
            f" | {r['minsnap_v_avg']:.2f}, {r['minsnap_s']:.2f}, {r['minsnap_peak_accel']:.2f} | "
            f"{r['ratio_minsnap']:.2f} |")
    ms = [r["ours_ms"] for r in rows]
    rt = [r["ratio_toppra"] for r in rows]
    sp = [r["toppra_ms"] / r["ours_ms"] for r in rows]
    rm = [r["ratio_minsnap"] for r in rows]
    lines += ["", f"ours: median {statistics.median(ms):.1f} ms per leg (max {max(ms):.1f}); "
              f"toppra / ours wall time median {statistics.median(sp):.1f}x; duration ours / "
              f"toppra {min(rt):.4f}..{max(rt):.4f}; MinSnap at the same limits takes "
              f"{statistics.median(rm):.2f}x our duration (median, {min(rm):.2f}..{max(rm):.2f}); "
              f"all ours within limits: {all(r['ours_ok'] for r in rows)}"]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--random", type=int, default=2, help="random scenarios besides yan2024")
    p.add_argument("--refine", default="nlp", choices=(*METHODS, "none"))
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--json", default=None, help="also write the rows to this file")
    a = p.parse_args(argv)
    rows = run(a.random, a.refine, a.repeat)
    print(table(rows))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
