"""Speed benchmarks, measured side by side in one run and printed as ratios.

    python experiments/benchmark.py            # everything available
    python experiments/benchmark.py --quick    # fewer repeats
    python experiments/benchmark.py --only pso,mission

Sections:
  pso      one PSO leg with the ``paper`` preset (target: median <= 25 ms) and, when the
           ``bench`` extra is installed, pyswarms ``GlobalBestPSO`` on the identical
           objective and settings (``bh_strategy="nearest"``, the same velocity clamp):
           time ratio and median lengths (target: >= 5x faster at equal or better length).
  mission  ``fireswarm mission`` on ``yan2024`` as a user runs it: a fresh process,
           imports, planning and figures.
  refine   the refiners (experiments/bench_refine.py): NLP and SCP time per leg, gaps.
  ompl     when ``ompl`` is installed: BIT* and RRT* (0.1 s, 1 s, simplified) with the same
           validity rule against the mission's refinement, median gap and time.

Figures are wall-clock medians on this machine; nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import logging
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import swarm
from swarm.pso import minimize, preset
from trajopt import LegObjective, check

HERE = Path(__file__).resolve().parent


def _median_ms(ts: list[float]) -> float:
    return 1e3 * statistics.median(ts)


def _leg_length(env, obj: LegObjective, x: np.ndarray) -> float:
    """The dense-checked length of the path of ``x`` (NaN if the path is not clear)."""
    path = obj.path(x)
    return path.length if check(env, path).feasible else float("nan")


def bench_pso(repeats: int, report=print) -> dict:
    sc = swarm.load_scenario("yan2024")
    env = sc.environment
    seq = sc.waypoints_sequence()
    prm = preset("paper")
    legs = [(f"{a}->{b}", pa, pb) for (a, pa), (b, pb) in zip(seq[:-1], seq[1:])]
    have_pyswarms = importlib.util.find_spec("pyswarms") is not None
    rows = []
    ours_all, theirs_all = [], []
    for name, pa, pb in legs:
        obj = LegObjective(env, pa, pb, 3, 100)
        lo, hi = obj.bounds()
        obj(np.tile(lo, (prm.particles, 1)))  # allocate the work buffers once
        t_ours, l_ours, t_ps, l_ps = [], [], [], []
        for k in range(repeats):
            t0 = time.perf_counter()
            r = minimize(obj, lo, hi, prm, seed=k)
            t_ours.append(time.perf_counter() - t0)
            l_ours.append(_leg_length(env, obj, r.x))
            if have_pyswarms:
                t, x = _pyswarms_run(obj, lo, hi, prm, seed=k)
                t_ps.append(t)
                l_ps.append(_leg_length(env, obj, x))
        ours_all += t_ours
        theirs_all += t_ps
        row = {"leg": name, "ours_ms": _median_ms(t_ours),
               "ours_length": float(np.nanmedian(l_ours)),
               "ours_clear": int(np.isfinite(l_ours).sum())}
        if have_pyswarms:
            row.update(pyswarms_ms=_median_ms(t_ps), pyswarms_length=float(np.nanmedian(l_ps)),
                       pyswarms_clear=int(np.isfinite(l_ps).sum()))
        rows.append(row)
    report(f"\n== PSO leg, 'paper' preset (M=50, k=100, w=1.2, c1=c2=2, vmax=10% span), "
           f"{repeats} seeds per leg ==")
    head = f"{'leg':<10}{'ours ms':>9}{'length':>9}{'clear':>7}"
    if have_pyswarms:
        head += f"{'pyswarms ms':>13}{'length':>9}{'clear':>7}{'speed-up':>10}"
    report(head)
    for r in rows:
        line = (f"{r['leg']:<10}{r['ours_ms']:>9.1f}{r['ours_length']:>9.2f}"
                f"{r['ours_clear']:>5}/{repeats}")
        if have_pyswarms:
            line += (f"{r['pyswarms_ms']:>13.1f}{r['pyswarms_length']:>9.2f}"
                     f"{r['pyswarms_clear']:>5}/{repeats}"
                     f"{r['pyswarms_ms'] / r['ours_ms']:>9.1f}x")
        report(line)
    out = {"legs": rows, "ours_median_ms": _median_ms(ours_all)}
    # the swarm's own bookkeeping, with a trivial objective: what the two codes differ in
    cheap = lambda x: (x * x).sum(axis=1)  # noqa: E731
    lo, hi = np.zeros(9), np.full(9, 100.0)
    t_own = []
    for k in range(repeats):
        t0 = time.perf_counter()
        minimize(cheap, lo, hi, prm, seed=k)
        t_own.append(time.perf_counter() - t0)
    out["ours_overhead_ms"] = _median_ms(t_own)
    if have_pyswarms:
        out["pyswarms_overhead_ms"] = _median_ms(
            [_pyswarms_run(cheap, lo, hi, prm, k)[0] for k in range(repeats)])
    report(f"median over all legs: ours {out['ours_median_ms']:.1f} ms (target <= 25 ms)")
    if have_pyswarms:
        out["pyswarms_median_ms"] = _median_ms(theirs_all)
        out["speedup"] = out["pyswarms_median_ms"] / out["ours_median_ms"]
        report(f"                      pyswarms {out['pyswarms_median_ms']:.1f} ms -> "
               f"{out['speedup']:.1f}x faster (target >= 5x)")
        report(f"swarm bookkeeping alone (trivial objective): ours {out['ours_overhead_ms']:.1f} "
               f"ms, pyswarms {out['pyswarms_overhead_ms']:.1f} ms -> "
               f"{out['pyswarms_overhead_ms'] / out['ours_overhead_ms']:.1f}x; the shared "
               f"objective is {100 * (1 - out['ours_overhead_ms'] / out['ours_median_ms']):.0f}%"
               " of our leg time, which bounds the ratio on the identical objective")
    else:
        report("pyswarms not installed (pip install -e '.[bench]'): no side-by-side baseline")
    return out


def _pyswarms_run(obj, lo, hi, prm, seed: int) -> tuple[float, np.ndarray]:
    import pyswarms as ps

    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    vmax = prm.vmax_fraction * float((hi - lo).max())
    np.random.seed(seed)  # noqa: NPY002 - pyswarms draws from numpy's global generator
    t0 = time.perf_counter()
    opt = ps.single.GlobalBestPSO(
        n_particles=prm.particles, dimensions=len(lo),
        options={"c1": prm.c1, "c2": prm.c2, "w": prm.w}, bounds=(lo, hi),
        velocity_clamp=(-vmax, vmax), bh_strategy="nearest")
    _, pos = opt.optimize(obj, iters=prm.iterations, verbose=False)
    return time.perf_counter() - t0, np.asarray(pos)


def bench_mission(repeats: int, report=print) -> dict:
    report("\n== fireswarm mission on yan2024 (fresh process: imports, planning, figures) ==")
    out = {}
    for refine in ("nlp", "none"):
        ts = []
        with tempfile.TemporaryDirectory() as d:
            for _ in range(repeats):
                t0 = time.perf_counter()
                subprocess.run([sys.executable, "-m", "swarm.cli", "-q", "mission", "--out", d,
                                "--refine", refine], check=True)
                ts.append(time.perf_counter() - t0)
            m = json.loads((Path(d) / "mission.json").read_text())
        report(f"--refine {refine:<5} median {statistics.median(ts):.2f} s over {repeats} runs "
               f"(planning alone {m['time_s']:.2f} s)")
        out[refine] = {"median_s": statistics.median(ts), "planning_s": m["time_s"]}
    return out


def _ompl_plan(env, a, b, planner: str, budget: float):
    """One OMPL plan (``BITstar`` / ``RRTstar``, ``budget`` s, then path simplification) on
    the same validity rule as ours: a state is valid when it clears the ramped margin."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    sp = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, env.workspace.lower[i])
        bounds.setHigh(i, env.workspace.upper[i])
    sp.setBounds(bounds)
    ss = og.SimpleSetup(sp)
    ss.setStateValidityChecker(
        lambda st: bool(env.clearance_of(np.array([st[0], st[1], st[2]]), a, b) >= -1e-6))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(0.002)  # of the space's extent: 0.35 units here
    st, gl = si.allocState(), si.allocState()
    for i in range(3):
        st[i], gl[i] = float(a[i]), float(b[i])
    ss.setStartAndGoalStates(st, gl)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    t0 = time.perf_counter()
    solved = ss.solve(budget)
    if not ss.haveExactSolutionPath():
        return None, time.perf_counter() - t0
    ss.simplifySolution()
    pts = np.array([[s[k] for k in range(3)] for s in ss.getSolutionPath().getStates()])
    return pts, time.perf_counter() - t0 if solved else None


def bench_ompl(repeats: int, report=print) -> dict | None:
    """OMPL's BIT* and RRT* (0.1 s and 1 s, simplified) against the mission's refinement,
    on the paper's legs and the first leg of five random scenarios; gaps to the best of all."""
    if importlib.util.find_spec("ompl") is None:
        report("\nompl not installed (pip install ompl): no OMPL comparison")
        return None
    from swarm.mission import plan_mission
    from trajopt import check_samples
    from trajopt.constraints import CHECK_SPACING

    sc = swarm.load_scenario("yan2024")
    cases = [(sc, i) for i in range(len(sc.fires))]
    cases += [(swarm.random_scenario(2000 + k, n_fires=(2, 2)), 0) for k in range(5)]
    configs = [(p, t) for p in ("BITstar", "RRTstar") for t in (0.1, 1.0)]
    rows = []
    for scen, i in cases:
        env = scen.environment
        seq = scen.waypoints_sequence()
        a, b = seq[i][1], seq[i + 1][1]
        one = scen.replace(start=tuple(a), fires=(scen.fires[i],))
        m = plan_mission(one, seed=0, refine="nlp")
        leg = m.legs[0]  # PSO plus every refinement start, graph builds included
        t_ours = leg.pso.time_s + sum(r.time_s for _, r in leg.attempts)
        ours = leg.refined
        row = {"case": f"{scen.name}:{i}", "ours": (ours.length if ours.feasible else np.nan,
                                                    t_ours)}
        for planner, budget in configs:
            pts, t = _ompl_plan(env, a, b, planner, budget)
            L = np.nan
            if pts is not None:
                seg = [np.linspace(p, q, max(2, int(np.linalg.norm(q - p) / CHECK_SPACING)))
                       for p, q in zip(pts[:-1], pts[1:])]
                dense = np.vstack(seg)
                if check_samples(env, dense, a, b).feasible:
                    L = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
            row[f"{planner} {budget:g}s"] = (L, t)
        rows.append(row)
    keys = ["ours"] + [f"{p} {t:g}s" for p, t in configs]
    report("\n== OMPL (same validity rule) vs ours (PSO seeds + lifted lines, IPOPT) ==")
    report(f"{'method':<14}{'solved':>8}{'median gap %':>14}{'median time s':>15}")
    out = {}
    for k in keys:
        gaps, times, solved = [], [], 0
        for r in rows:
            best = np.nanmin([r[j][0] for j in keys])
            L, t = r[k]
            times.append(t)
            if np.isfinite(L):
                solved += 1
                gaps.append(100 * (L / best - 1))
        out[k] = {"solved": solved, "median_gap_pct": float(np.median(gaps)) if gaps else None,
                  "median_time_s": float(np.median(times))}
        g = "-" if not gaps else f"{np.median(gaps):.3f}"
        report(f"{k:<14}{solved:>5}/{len(rows)}{g:>14}{np.median(times):>15.3f}")
    report("OMPL paths are polylines (not smooth); 'solved' counts paths that also pass our "
           "dense check on the polyline")
    return out


def bench_refine(repeats: int, report=print) -> dict | None:
    path = HERE / "bench_refine.py"
    if not path.exists():
        return None
    spec = importlib.util.spec_from_file_location("bench_refine", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.run(report=report, repeat=repeats)


SECTIONS = {"pso": bench_pso, "mission": bench_mission, "refine": bench_refine,
            "ompl": bench_ompl}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    results = {}
    for name in args.only.split(","):
        if name not in SECTIONS:
            ap.error(f"unknown section {name!r} (choose from {', '.join(SECTIONS)})")
        reps = {"pso": 5 if args.quick else 15, "mission": 1 if args.quick else 3,
                "refine": 3 if args.quick else 5, "ompl": 1}[name]
        results[name] = SECTIONS[name](reps)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
