"""Speed benchmarks, measured side by side in one run and printed as ratios.

    python experiments/benchmark.py            # issue 12's table, side by side (minutes)
    python experiments/benchmark.py --only table,pso,mission,refine,ompl   # plus details
    python experiments/benchmark.py --only pso --quick

Sections (``table`` first: issue 12's table, ours against pyswarms and OMPL, with the
targets and a verdict per row; the others give the details):
  table    every figure of issue 12's table measured in this run, and the correctness rows
           (zero false-feasible paths, same seed bit-identical, paper-leg lengths);
  pso      one PSO leg with the ``paper`` preset (target: median <= 6 ms), side by side
           per seed: ours as the mission runs it (compiled swarm step + fused leg kernel),
           ours on the numpy engine, and, when the ``bench`` extra is installed, pyswarms
           ``GlobalBestPSO`` handed the same objective object with the same settings
           (``bh_strategy="nearest"``, the same velocity clamp): time ratio and median
           lengths (target: pyswarms >= 3x slower at equal or better length).
  mission  ``fireswarm mission`` on ``yan2024`` as a user runs it: a fresh process,
           imports, planning and figures.
  refine   the refiners (experiments/bench_refine.py): NLP and SCP time per leg, gaps.
  ompl     when ``ompl`` is installed: BIT* and RRT* (0.1 s, 1 s, simplified) with the same
           validity rule against the mission's refinement, median gap and time.
  trajectory  the minimum-time speed profile against toppra (time, duration ratio) and
           rotorpy's MinSnap on the same waypoints (experiments/bench_trajectory.py).
  dem      the built-in DEM mission, leg by leg, against OMPL BIT* with 1 s per leg
           (experiments/bench_dem.py).
  swarm    dispatch time and conflicts for 10-200 UAVs (experiments/bench_swarm.py).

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
from swarm.optimisers.pso import minimize, preset
from trajopt import LegObjective, check

HERE = Path(__file__).resolve().parent


def _median_ms(ts: list[float]) -> float:
    return 1e3 * statistics.median(ts)


def _leg_length(env, obj: LegObjective, x: np.ndarray) -> float:
    """The dense-checked length of the path of ``x`` (NaN if the path is not clear)."""
    path = obj.path(x)
    return path.length if check(env, path).feasible else float("nan")


def bench_pso(repeats: int, report=print) -> dict:
    """One PSO leg, side by side per seed: ours as the mission runs it (the compiled swarm
    step calling the fused leg kernel), ours on the numpy engine (array expressions, the
    objective in numpy), and pyswarms handed our objective object itself."""
    sc = swarm.load_scenario("yan2024")
    env = sc.environment
    seq = sc.waypoints_sequence()
    prm = preset("paper")
    legs = [(f"{a}->{b}", pa, pb) for (a, pa), (b, pb) in zip(seq[:-1], seq[1:])]
    have_pyswarms = importlib.util.find_spec("pyswarms") is not None
    rows = []
    ours_all, numpy_all, theirs_all, exact = [], [], [], []
    cpu: dict[str, list[float]] = {"ours": [], "numpy": [], "pyswarms": []}
    for name, pa, pb in legs:
        obj = LegObjective(env, pa, pb, 3, 100)
        ref = LegObjective(env, pa, pb, 3, 100, engine="numpy")
        lo, hi = obj.bounds()
        for o in (obj, ref):  # work buffers, kernels loaded, outside the clock
            minimize(o, lo, hi, preset(prm, iterations=1), seed=0)
        t_ours, l_ours, t_np, t_ps, l_ps = [], [], [], [], []
        for k in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            r = minimize(obj, lo, hi, prm, seed=k)
            t_ours.append(time.perf_counter() - t0)
            cpu["ours"].append(time.process_time() - c0)
            l_ours.append(_leg_length(env, obj, r.x))
            t0, c0 = time.perf_counter(), time.process_time()
            minimize(ref, lo, hi, prm, seed=k, engine="numpy")
            t_np.append(time.perf_counter() - t0)
            cpu["numpy"].append(time.process_time() - c0)
            if have_pyswarms:
                c0 = time.process_time()
                t, x = _pyswarms_run(obj, lo, hi, prm, seed=k)
                cpu["pyswarms"].append(time.process_time() - c0)
                t_ps.append(t)
                l_ps.append(_leg_length(env, obj, x))
        exact.append(_exact_share(obj, lo, hi, prm))
        ours_all += t_ours
        numpy_all += t_np
        theirs_all += t_ps
        row = {"leg": name, "ours_ms": _median_ms(t_ours), "numpy_ms": _median_ms(t_np),
               "ours_length": float(np.nanmedian(l_ours)),
               "ours_clear": int(np.isfinite(l_ours).sum())}
        if have_pyswarms:
            row.update(pyswarms_ms=_median_ms(t_ps), pyswarms_length=float(np.nanmedian(l_ps)),
                       pyswarms_clear=int(np.isfinite(l_ps).sum()))
        rows.append(row)
    report(f"\n== PSO leg, 'paper' preset (M=50, k=100, w=1.2, c1=c2=2, vmax=10% span), "
           f"{repeats} seeds per leg, side by side ==")
    head = f"{'leg':<10}{'ours ms':>9}{'numpy eng.':>11}{'length':>9}{'clear':>7}"
    if have_pyswarms:
        head += f"{'pyswarms ms':>13}{'length':>9}{'clear':>7}{'ratio':>8}"
    report(head)
    for r in rows:
        line = (f"{r['leg']:<10}{r['ours_ms']:>9.1f}{r['numpy_ms']:>11.1f}"
                f"{r['ours_length']:>9.2f}{r['ours_clear']:>5}/{repeats}")
        if have_pyswarms:
            line += (f"{r['pyswarms_ms']:>13.1f}{r['pyswarms_length']:>9.2f}"
                     f"{r['pyswarms_clear']:>5}/{repeats}"
                     f"{r['pyswarms_ms'] / r['ours_ms']:>7.1f}x")
        report(line)
    out = {"legs": rows, "ours_median_ms": _median_ms(ours_all),
           "numpy_median_ms": _median_ms(numpy_all), "exact_share": float(np.mean(exact)),
           "cpu_median_ms": {k: _median_ms(v) for k, v in cpu.items() if v}}
    # the swarm's own bookkeeping, with a trivial objective: what the codes differ in
    cheap = lambda x: (x * x).sum(axis=1)  # noqa: E731
    lo, hi = np.zeros(9), np.full(9, 100.0)
    t_own, t_own_np, t_theirs = [], [], []
    for k in range(repeats):
        for eng, ts in (("auto", t_own), ("numpy", t_own_np)):
            t0 = time.perf_counter()
            minimize(cheap, lo, hi, prm, seed=k, engine=eng)
            ts.append(time.perf_counter() - t0)
        if have_pyswarms:
            t_theirs.append(_pyswarms_run(cheap, lo, hi, prm, k)[0])
    out["ours_overhead_ms"] = _median_ms(t_own)
    out["numpy_overhead_ms"] = _median_ms(t_own_np)
    report(f"median over all legs: ours {out['ours_median_ms']:.1f} ms (target <= 6 ms); "
           f"numpy engine {out['numpy_median_ms']:.1f} ms "
           f"({out['numpy_median_ms'] / out['ours_median_ms']:.1f}x ours)")
    report("CPU time medians (process_time): " + ", ".join(
        f"{k} {v:.1f} ms" for k, v in out["cpu_median_ms"].items()))
    report(f"exponentials evaluated at {100 * out['exact_share']:.1f} % of the samples the "
           "swarm visits (the rest are above the terrain's ceiling grid)")
    if have_pyswarms:
        out["pyswarms_overhead_ms"] = _median_ms(t_theirs)
        out["pyswarms_median_ms"] = _median_ms(theirs_all)
        out["speedup"] = out["pyswarms_median_ms"] / out["ours_median_ms"]
        report(f"pyswarms on the identical objective: {out['pyswarms_median_ms']:.1f} ms -> "
               f"ours {out['speedup']:.1f}x faster (target >= 3x)")
        report(f"swarm bookkeeping alone (trivial objective): ours {out['ours_overhead_ms']:.2f}"
               f" ms compiled, {out['numpy_overhead_ms']:.2f} ms numpy; pyswarms "
               f"{out['pyswarms_overhead_ms']:.2f} ms. With an objective of c ms per run the "
               f"ratio is ({out['pyswarms_overhead_ms']:.1f} + c') / "
               f"({out['ours_overhead_ms']:.1f} + c), c' >= c the objective behind a Python call")
    else:
        report("pyswarms not installed (pip install -e '.[bench]'): no side-by-side baseline")
    return out


def _exact_share(obj, lo, hi, prm) -> float:
    """The share of the samples of one run's populations below the kernel's terrain ceiling
    (where the fused kernel evaluates Eq. 1's exponentials)."""
    from trajopt.cost.objective_kernel import GRID, _ceiling

    pops = []
    minimize(lambda x: (pops.append(x.copy()), obj(x))[1], lo, hi, prm, seed=0,
             engine="numpy")
    pts = obj.samples(np.concatenate(pops)).reshape(-1, 3)
    top, x0, y0, sx, sy = _ceiling(obj.env.terrain, obj.env.workspace)
    gx, gy = (pts[:, 0] - x0) * sx, (pts[:, 1] - y0) * sy
    inside = (gx >= 0) & (gx < GRID) & (gy >= 0) & (gy < GRID)
    t = top[np.clip(gx, 0, GRID - 0.5).astype(int) * GRID + np.clip(gy, 0, GRID - 0.5).astype(int)]
    c = obj.env.clearance * (1.0 + obj.safety)
    return float(np.mean(~inside | (pts[:, 2] - c <= t)))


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


def ompl_setup(env, a, b, planner: str, spacing: float | None = None, proven: bool = False):
    """An OMPL ``SimpleSetup`` for leg a -> b on the same validity rule as ours (a state is
    valid when it clears the ramped margin above what our check proves against: the terrain,
    or a DEM's posts), path-length objective, ``planner`` (``BITstar``,
    ``RRTstar``, ...). Motions are checked every ``spacing`` units (default: 0.002 of the
    space's extent, 0.35 units on the paper's box); with ``proven`` by our own segment
    check instead (:func:`trajopt.feasibility.route.segment_clear`: check points every ``spacing``,
    the gaps between them proven, as the export's route check), so that no motion it accepts
    cuts the envelope between its checks. Also used by experiments/bench_dem.py."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LOG_ERROR)
    a, b = np.asarray(a, float), np.asarray(b, float)
    sp = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for i in range(3):
        bounds.setLow(i, env.workspace.lower[i])
        bounds.setHigh(i, env.workspace.upper[i])
    sp.setBounds(bounds)
    ss = og.SimpleSetup(sp)
    ss.setStateValidityChecker(
        lambda st: bool(env.checked_slack(np.array([st[0], st[1], st[2]]), a, b) >= -1e-6))
    si = ss.getSpaceInformation()
    si.setStateValidityCheckingResolution(
        0.002 if spacing is None else spacing / sp.getMaximumExtent())
    if proven:
        from trajopt.feasibility.route import segment_clear

        class Proven(ob.MotionValidator):
            def checkMotion(self, s1, s2, *last):
                return segment_clear(env, [s1[0], s1[1], s1[2]], [s2[0], s2[1], s2[2]], a, b,
                                     spacing)

        ss._motion = Proven(si)  # kept alive as long as the setup
        si.setMotionValidator(ss._motion)
    st, gl = si.allocState(), si.allocState()
    for i in range(3):
        st[i], gl[i] = float(a[i]), float(b[i])
    ss.setStartAndGoalStates(st, gl)
    ss.setOptimizationObjective(ob.PathLengthOptimizationObjective(si))
    ss.setPlanner(getattr(og, planner)(si))
    return ss


def _ompl_plan(env, a, b, planner: str, budget: float):
    """One OMPL plan (``BITstar`` / ``RRTstar``, ``budget`` s, then path simplification) on
    the same validity rule as ours (:func:`ompl_setup`)."""
    ss = ompl_setup(env, a, b, planner)
    t0 = time.perf_counter()
    solved = ss.solve(budget)
    if not ss.haveExactSolutionPath():
        return None, time.perf_counter() - t0
    ss.simplifySolution()
    pts = np.array([[s[k] for k in range(3)] for s in ss.getSolutionPath().getStates()])
    return pts, time.perf_counter() - t0 if solved else None


def detour_scenarios() -> list:
    """Two legs that must go a long way round: a ridge of 150-high peaks under the 100
    ceiling across the box, open only at its far end (the shortest way is about twice the
    straight line), and one with a narrow gap off the straight line."""
    def ridge(name: str, ys, start, end):
        hills = [{"center": [50.0, float(y)], "height": 150.0, "spread": [3.0, 3.0]}
                 for y in ys]
        return swarm.load_scenario({
            "name": name, "workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
            "terrain": {"hills": hills}, "start": {"position": start},
            "fires": [{"name": "F1", "position": end}]})

    return [ridge("detour-end", np.arange(0, 76, 2.5), [10, 10, 0], [90, 10, 0]),
            ridge("detour-gap", [*np.arange(0, 36, 2.5), *np.arange(57.5, 101, 2.5)],
                  [10, 15, 0], [90, 20, 0])]


def bench_ompl(repeats: int, report=print, legs: int = 12) -> dict | None:
    """OMPL's BIT* and RRT* (0.1 s and 1 s, simplified) against the mission's refinement,
    on the paper's legs, the first leg of five random scenarios and two detour legs
    (:func:`detour_scenarios`); gaps to the best of all."""
    if importlib.util.find_spec("ompl") is None:
        report("\nompl not installed (pip install ompl): no OMPL comparison")
        return None
    from swarm.strategy.mission import plan_mission
    from trajopt import check_samples
    from trajopt.feasibility.constraints import check_spacing

    sc = swarm.load_scenario("yan2024")
    cases = [(sc, i) for i in range(len(sc.fires))]
    cases += [(swarm.random_scenario(2000 + k, n_fires=(2, 2)), 0) for k in range(5)]
    cases += [(d, 0) for d in detour_scenarios()]
    cases = cases[:max(1, int(legs))]
    configs = [(p, t) for p in ("BITstar", "RRTstar") for t in (0.1, 1.0)]
    rows = []
    for scen, i in cases:
        env = scen.environment
        seq = scen.waypoints_sequence()
        a, b = seq[i][1], seq[i + 1][1]
        one = scen.replace(start=tuple(a), fires=(scen.fires[i],))
        m = plan_mission(one, seed=0, refine="nlp", tracking_margin=False)
        leg = m.legs[0]  # PSO plus every refinement start, graph builds included
        t_ours = leg.pso.time_s + leg.refine_seconds
        ours = leg.refined
        row = {"case": f"{scen.name}:{i}", "ours": (ours.length if ours.feasible else np.nan,
                                                    t_ours)}
        for planner, budget in configs:
            pts, t = _ompl_plan(env, a, b, planner, budget)
            L = np.nan
            if pts is not None:
                h = check_spacing(env) / 2
                seg = [np.linspace(p, q, max(2, int(np.linalg.norm(q - p) / h)))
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
    out["n"] = len(rows)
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


#: Refined lengths of the paper's legs before issue 12, to the printed 6 decimals
#: (unchanged or shorter is required).
PAPER_REFINED = (79.526410, 39.370039, 52.639542, 62.489999, 54.277067)


def _verdict(ok: bool | None, why: str = "") -> str:
    if ok is None:
        return "not measured" + (f" ({why})" if why else "")
    return "met" if ok else "NOT met" + (f": {why}" if why else "")


def _false_feasible(env, path) -> bool:
    """A path the check calls clear but a 20x finer brute-force sampling finds not clear."""
    from trajopt import check_samples
    from trajopt.feasibility.constraints import check_spacing

    if not check(env, path).feasible:
        return False
    fine = path.dense(check_spacing(env) / 20, 20_000)
    return not check_samples(env, fine, path.start, path.end).feasible


def bench_table(repeats: int, report=print, scenarios: int = 3, ompl_legs: int = 12) -> dict:
    """Issue 12's table, side by side in one run, with a verdict per target.

    Like for like with the issue's figures: legs planned at the scenario's own clearance
    (``tracking_margin=False``: the paper's lengths, and the multi-start reference's
    environment), and the fresh command without the members' dispatch (``--no-dispatch``),
    which the issue's 4-5 s did not include."""
    from swarm.strategy.mission import plan_mission
    from trajopt import multistart
    from trajopt.feasibility.constraints import check_spacing  # noqa: F401

    rows: list[tuple[str, str, str, str, str]] = []
    out: dict = {}
    # 1. the paper mission, planning only (a fresh scenario each time). The first plan in a
    # process pays the one-off costs (the NLP graph per hill count, the compiled point
    # functions and numba kernels loaded from their disk caches); a replan -- what a user
    # does when a fire grows -- reuses them. Both are reported; the target is judged on the
    # replan, the first plan is quoted beside it.
    ts, lengths, dumps = [], None, []
    for _ in range(max(1, repeats) + 1):
        sc = swarm.load_scenario("yan2024")
        m = plan_mission(sc, seed=0, refine="nlp", tracking_margin=False)
        ts.append(m.time_s)
        lengths = [leg.refined.length for leg in m.legs]
        dumps.append(json.dumps([leg.to_dict(samples=False)["pso"]["waypoints"]
                                 for leg in m.legs]) + json.dumps(lengths))
    t_first, t_plan = ts[0], statistics.median(ts[1:])
    n_starts = sum(len(leg.attempts) for leg in m.legs)
    rows.append(("yan2024 mission + refinement, planning (replan)",
                 f"{t_plan:.2f} s ({n_starts} starts; first in a process {t_first:.2f} s)",
                 "3.4 s (55 starts)", "<= 0.5 s", _verdict(t_plan <= 0.5, "IPOPT's own "
                 "work per iteration (MUMPS, barrier update), the certified checks and the "
                 "speed profiles; see 'refine' for the per-solve times")))
    same = len(set(dumps)) == 1 if len(dumps) > 1 else None
    shorter = all(L <= ref + 5e-7 for L, ref in zip(lengths, PAPER_REFINED))
    rows.append(("paper refined lengths", " ".join(f"{L:.6f}" for L in lengths),
                 " ".join(f"{v:.6f}" for v in PAPER_REFINED), "unchanged or shorter",
                 _verdict(shorter)))
    rows.append(("same seed, bit-identical", "yes" if same else ("no" if same is False else "-"),
                 "", "identical", _verdict(same, "needs repeats >= 2")))
    # 2. the whole command in a fresh process
    tf = []
    with tempfile.TemporaryDirectory() as d:
        for _ in range(max(1, repeats)):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "swarm.cli", "-q", "mission", "--no-figures",
                            "--no-dispatch", "--out", d], check=False)
            tf.append(time.perf_counter() - t0)
    t_fresh = statistics.median(tf)
    rows.append(("fireswarm mission --no-figures --no-dispatch (fresh)", f"{t_fresh:.2f} s",
                 "4-5 s",
                 "<= 2 s", _verdict(t_fresh <= 2.0, "imports (scipy, casadi; numba's import "
                                    "and first dispatch ~0.3 s) plus the planning above")))
    # 3. refined legs on new random scenarios, against the multistart best
    leg_t, gaps, false_ok, n_legs = [], [], 0, 0
    n_starts, n_solves, n_iters, t_pso, t_solves = [], [], [], [], []
    for k in range(scenarios):
        sc = swarm.random_scenario(7000 + k)
        env = sc.environment
        m = plan_mission(sc, seed=0, refine="nlp", tracking_margin=False)
        for leg in m.legs:
            n_legs += 1
            leg_t.append(leg.pso.time_s + leg.refine_seconds)
            n_starts.append(len(leg.attempts))
            n_solves.append(sum(r.rounds for _, r in leg.attempts))
            n_iters.append(sum(r.iterations for _, r in leg.attempts))
            t_pso.append(leg.pso.time_s)
            t_solves.append(sum(r.time_s for _, r in leg.attempts))
            flown = leg.best_path
            false_ok += _false_feasible(env, flown)
            if leg.pso.path is not flown:
                false_ok += _false_feasible(env, leg.pso.path)
            ms = multistart(env, leg.start, leg.end, seeds=leg.pso.seeds(4))
            mine = leg.refined.length if leg.refined.feasible else np.inf
            best = min(ms.length, mine)
            if np.isfinite(best):
                gaps.append(mine / best - 1)
    within = float(np.mean(np.asarray(gaps) <= 5e-3)) if gaps else float("nan")
    t_leg = statistics.median(leg_t) if leg_t else float("nan")
    med = statistics.median
    per_it = 1e3 * sum(t_solves) / max(sum(n_iters), 1)
    rows.append((f"refined leg, new random scenario ({n_legs} legs)", f"{t_leg:.2f} s median",
                 "0.6-2.0 s", "<= 0.1 s", _verdict(t_leg <= 0.1, (
                     f"the local solves: a median leg refines {med(n_starts):.0f} starts in "
                     f"{med(n_solves):.0f} IPOPT solves, {med(n_iters):.0f} iterations at "
                     f"{per_it:.2f} ms each (with the checks); the PSO {1e3 * med(t_pso):.0f} "
                     "ms. Fewer starts lose legs (docs/model.md)")) if leg_t else "-"))
    rows.append(("  ... within 0.5 % of the multistart best", f"{100 * within:.1f} % of legs",
                 "96.5 %", ">= 99 %", _verdict(within >= 0.99, f"{sum(g > 5e-3 for g in gaps)} "
                                                             "legs whose best basin no start "
                                                             "reached")))
    rows.append(("false-feasible paths (20x finer re-check)", str(false_ok), "", "0",
                 _verdict(false_ok == 0)))
    # 4. PSO and pyswarms
    pso = bench_pso(max(3, repeats), report=lambda *_: None)
    cpu = pso["cpu_median_ms"]  # one thread: CPU time is the work, wall adds the machine's load
    rows.append(("PSO leg, paper preset",
                 f"{pso['ours_median_ms']:.1f} ms wall, {cpu['ours']:.1f} ms CPU",
                 f"22-26 ms (numpy engine now {cpu['numpy']:.1f} ms CPU)", "<= 6 ms",
                 _verdict(cpu["ours"] <= 6.0, "the fused objective: scalar "
                 f"exponentials at {100 * pso['exact_share']:.0f} % of the samples")))
    if "speedup" in pso:
        ratio = cpu["pyswarms"] / cpu["ours"]
        rows.append(("pyswarms GlobalBestPSO, identical objective",
                     f"{ratio:.2f}x slower ({cpu['pyswarms']:.1f} ms CPU; wall "
                     f"{pso['speedup']:.2f}x)", "1.2-1.3x slower", ">= 3x slower",
                     _verdict(ratio >= 3.0, "pyswarms' own "
                     f"bookkeeping is {pso['pyswarms_overhead_ms']:.1f} ms, ours "
                     f"{pso['ours_overhead_ms']:.2f} ms; the shared objective bounds the "
                     "ratio")))
    # 5. OMPL BIT* (0.1 s per leg)
    om = bench_ompl(1, report=lambda *_: None, legs=ompl_legs)
    if om is not None:
        ours, bit = om["ours"], om["BITstar 0.1s"]
        rows.append(("vs OMPL BIT* 0.1 s per leg", f"{ours['solved']}/{om['n']} solved, gap "
                     f"{ours['median_gap_pct']:.3f} %, {ours['median_time_s']:.2f} s",
                     f"{bit['solved']}/{om['n']}, gap {bit['median_gap_pct'] or float('nan'):.3f}"
                     f" %", "all solved, <= 0.05 %, < 0.1 s",
                     _verdict(ours["solved"] == om["n"] and (ours["median_gap_pct"] or 0) <= 0.05
                              and ours["median_time_s"] < 0.1,
                              "time per leg, as above")))
    report("\n== issue 12: the table, measured side by side in this run ==")
    w = [max(len(r[i]) for r in rows + [("what", "ours", "before / baseline", "target",
                                          "verdict")]) for i in range(5)]
    head = ("what", "ours", "before / baseline", "target", "verdict")
    report("| " + " | ".join(h.ljust(w[i]) for i, h in enumerate(head)) + " |")
    report("|" + "|".join("-" * (x + 2) for x in w) + "|")
    for r in rows:
        report("| " + " | ".join(c.ljust(w[i]) for i, c in enumerate(r)) + " |")
    report("'before' times are issue 12's figures (measured on a quieter machine); the "
           "pyswarms and OMPL columns are measured in this run. On a loaded machine compare "
           "ratios, not seconds.")
    out["rows"] = rows
    return out


def _script(name: str):
    """Another benchmark script of experiments/ (they run alone too), loaded by path."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, Path(__file__).with_name(f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def bench_trajectory(reps: int) -> object:
    """The speed profile against toppra, and rotorpy's MinSnap (experiments/bench_trajectory.py)."""
    return _script("bench_trajectory").main(["--random", "1", "--repeat", str(reps)])


def bench_dem(reps: int) -> object:
    """The built-in DEM mission against OMPL BIT* at 1 s per leg (experiments/bench_dem.py;
    its ``--only tile`` runs the 3601 x 3601 tile, minutes)."""
    return _script("bench_dem").main(["--only", "jacksboro"])


def bench_swarm(reps: int) -> object:
    """Dispatch time against fleet size (experiments/bench_swarm.py; 10-200 UAVs, minutes)."""
    return _script("bench_swarm").main(["--jobs", "2"])


SECTIONS = {"table": bench_table, "pso": bench_pso, "mission": bench_mission,
            "refine": bench_refine, "ompl": bench_ompl, "trajectory": bench_trajectory,
            "dem": bench_dem, "swarm": bench_swarm}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--only", default="table",
                    help=f"comma-separated sections of {', '.join(SECTIONS)} (default: table)")
    ap.add_argument("--json", default=None, help="also write the figures to this JSON file")
    ap.add_argument("--scenarios", type=int, default=3,
                    help="random scenarios of the table's refined-leg rows (default: 3)")
    ap.add_argument("--ompl-legs", type=int, default=12,
                    help="legs of the table's OMPL row (default: 12: the paper's, 5 random "
                    "and 2 detours)")
    args = ap.parse_args(argv)
    results = {}
    for name in args.only.split(","):
        if name not in SECTIONS:
            ap.error(f"unknown section {name!r} (choose from {', '.join(SECTIONS)})")
        reps = {"table": 1 if args.quick else 2, "pso": 5 if args.quick else 15,
                "mission": 1 if args.quick else 3,
                "refine": 3 if args.quick else 5, "ompl": 1, "trajectory": 1 if args.quick else 3,
                "dem": 1, "swarm": 1}[name]
        if name == "table":
            results[name] = bench_table(reps, scenarios=args.scenarios,
                                        ompl_legs=args.ompl_legs)
        else:
            results[name] = SECTIONS[name](reps)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
