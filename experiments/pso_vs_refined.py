"""PSO-only against refined paths, leg by leg, on the paper scenario and a random suite.

    python experiments/pso_vs_refined.py                      # paper + 50 random scenarios
    python experiments/pso_vs_refined.py --scenarios 10 --jobs 2
    python experiments/pso_vs_refined.py --dask tcp://127.0.0.1:8786
    python experiments/pso_vs_refined.py --quick              # paper + 5 scenarios

Methods, per leg (every path judged by the same independent dense check, ``trajopt.check``):

  pso_paper         PSO only, the ``paper`` preset (Table 2: w = 1.2, c1 = c2 = 2, clamp)
  pso_constriction  PSO only, Clerc-Kennedy constriction
  pso_nlp           the pso_paper swarm's seeds (its best path and up to 3 distinct personal
                    bests, ``LegPlan.seeds``) refined by CasADi/IPOPT, the shortest clear
  pso_scp           the same seeds refined by the convex SCP (cvxpy/OSQP)
  pso_c_nlp         the pso_constriction swarm's seeds refined by CasADi/IPOPT
  line_nlp          IPOPT from the straight line lifted above the terrain (no PSO: shows
                    what global seeds are for)
  mission           what ``fireswarm mission`` does: the pso_nlp starts plus the fan of
                    lifted lines ``swarm.planning.legs.LINE_OFFSETS``, those that are clear to
                    begin with (and the PSO's best path always), the best
  multistart        IPOPT from both PSOs' seeds and nine lifted/side-stepped lines
                    (``trajopt.refinement.nlp.DEFAULT_OFFSETS``), the best: the best-known reference

Metrics: length, gap to the best known (%), feasible, min clearance, max curvature (1/units),
max turn angle between 400 samples (deg), time (s). Output in ``--out`` (default
``results/pso_vs_refined``): ``cases/<scenario>.json`` (one per scenario, written atomically:
re-running skips finished scenarios), ``legs.csv``, ``summary.md`` (medians and quartiles)
and ``gap_boxplot.png``, ``examples.png``. Seeded: scenario k is ``random_scenario(1000 + k)``
and every method's seed derives from the scenario and leg.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
import zlib
from pathlib import Path as FilePath
from typing import Any

# one BLAS/IPOPT thread per worker: on 2 cores more threads only add contention (measured)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

METHODS = ("pso_paper", "pso_constriction", "pso_nlp", "pso_scp", "pso_c_nlp", "line_nlp",
           "mission", "multistart")
SUITE_SEED = 1000
PSO_SEEDS = 4  # as swarm.planning.legs.PSO_SEEDS


def _scenario(name: str):
    import swarm

    if name == "yan2024":
        return swarm.load_scenario("yan2024")
    k = int(name.split("-")[1])
    return swarm.random_scenario(SUITE_SEED + k, n_hills=(3, 15), n_fires=(2, 4),
                                 narrow=0.3, blockers=0.6, name=name)


def _path_metrics(env, path, t: float) -> dict[str, Any]:
    from trajopt import check

    rep = check(env, path)
    return {"length": path.length, "feasible": rep.feasible, "min_clearance": rep.min_clearance,
            "max_curvature": path.max_curvature(),
            "max_turn_deg": float(np.degrees(path.turn_angles().max(initial=0.0))),
            "time_s": t}


def _refined_metrics(env, tries: list[Any], pso_s: float) -> dict[str, Any]:
    """Metrics of the best of several refinement results (their times added up)."""
    res = _best(tries)
    t_ref = sum(r.time_s for r in tries)
    m = _path_metrics(env, res.path, t_ref + pso_s)
    m.update(status=res.status, success=res.success, starts=len(tries), refine_s=t_ref)
    return m


def _best(results: list[Any]) -> Any:
    """The shortest clear refinement result, else the first (its failure says why)."""
    clear = [r for r in results if r.report.feasible]
    return min(clear, key=lambda r: r.length) if clear else results[0]


def run_scenario(name: str) -> dict[str, Any]:
    """All methods on every leg of one scenario (runs in a worker process)."""
    from swarm.planning.legs import LINE_OFFSETS
    from swarm.planning.planner import plan_leg
    from trajopt.refinement.nlp import DEFAULT_OFFSETS
    from trajopt.refinement.refine import lifted_line, make_refiner

    sc = _scenario(name)
    env = sc.environment
    nlp = make_refiner("nlp", env)
    scp = make_refiner("scp", env)
    seq = sc.waypoints_sequence()
    legs = []
    for i, ((src, a), (dst, b)) in enumerate(zip(seq[:-1], seq[1:])):
        seed = np.random.SeedSequence([SUITE_SEED, zlib.crc32(name.encode()), i])
        r_paper, r_con = (np.random.default_rng(s) for s in seed.spawn(2))
        out: dict[str, Any] = {"scenario": name, "leg": i, "from": src, "to": dst,
                               "straight": float(np.linalg.norm(b - a)),
                               "hills": len(getattr(sc.terrain, "hills", ()))}
        t0 = time.perf_counter()
        p_paper = plan_leg(env, a, b, "paper", seed=r_paper)
        out["pso_paper"] = _path_metrics(env, p_paper.path, time.perf_counter() - t0)
        t0 = time.perf_counter()
        p_con = plan_leg(env, a, b, "constriction", seed=r_con)
        out["pso_constriction"] = _path_metrics(env, p_con.path, time.perf_counter() - t0)
        seeds = p_paper.seeds(PSO_SEEDS)
        seeds_c = p_con.seeds(PSO_SEEDS)
        tries: dict[str, list[Any]] = {}
        for key, ref, sds, pso_key in (("pso_nlp", nlp, seeds, "pso_paper"),
                                       ("pso_scp", scp, seeds, "pso_paper"),
                                       ("pso_c_nlp", nlp, seeds_c, "pso_constriction")):
            tries[key] = [ref.solve(sd) for sd in sds]
            out[key] = _refined_metrics(env, tries[key], out[pso_key]["time_s"])
        lines = {}
        for off in DEFAULT_OFFSETS:
            t0 = time.perf_counter()
            r = nlp.solve(lifted_line(env, a, b, nlp.n_points, lateral=off))
            lines[off] = (r, time.perf_counter() - t0)
        r0, t0_line = lines[0.0]
        out["line_nlp"] = _refined_metrics(env, [r0], 0.0)
        out["line_nlp"]["time_s"] = t0_line
        # the mission's rule (swarm.planning.legs._refine): the PSO's best path always, further
        # seeds and lifted lines only when they are clear to begin with
        fan = [lines[o][0] for o in LINE_OFFSETS if lines[o][0].seed_report.feasible]
        mine = [r for i, r in enumerate(tries["pso_nlp"]) if i == 0 or r.seed_report.feasible]
        out["mission"] = _refined_metrics(env, mine + fan, out["pso_paper"]["time_s"])
        every = tries["pso_nlp"] + tries["pso_c_nlp"] + [r for r, _ in lines.values()]
        out["multistart"] = _refined_metrics(env, every, out["pso_paper"]["time_s"]
                                             + out["pso_constriction"]["time_s"])
        # the best known: the shortest clear path any method found on this leg
        clear = [out[k]["length"] for k in METHODS if out[k]["feasible"]]
        out["best_known"] = min(clear) if clear else math.nan
        for k in METHODS:
            L = out[k]["length"]
            out[k]["gap_pct"] = (100.0 * (L / out["best_known"] - 1.0)
                                 if out[k]["feasible"] and math.isfinite(out["best_known"])
                                 else math.nan)
        legs.append(out)
    return {"scenario": name, "legs": legs}


class _Bar:
    """The few calls of a tqdm bar, as a line per update (tqdm is in the experiments extra)."""

    def __init__(self, total: int, **_: Any) -> None:
        self.n, self.total = 0, total

    def update(self, k: int = 1) -> None:
        self.n += k
        print(f"scenarios {self.n}/{self.total}", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


def _run_all(names: list[str], cases: FilePath, jobs: int, dask: str | None) -> None:
    try:
        from tqdm import tqdm
    except ImportError:
        tqdm = _Bar
    if jobs > 1 and not dask:
        try:
            import joblib  # noqa: F401
        except ImportError:
            print("joblib is not installed (pip install -e '.[experiments]'): running the "
                  "scenarios one after another", file=sys.stderr)
            jobs = 1

    todo = [n for n in names if not (cases / f"{n}.json").exists()]
    if len(todo) < len(names):
        print(f"resuming: {len(names) - len(todo)} of {len(names)} scenarios already done")
    if not todo:
        return
    bar = tqdm(total=len(todo), desc="scenarios", unit="sc")

    from swarm.runtime.fileio import write_atomic  # the package's one atomic writer

    def save(res: dict[str, Any]) -> None:
        write_atomic(cases / f"{res['scenario']}.json", json.dumps(res, default=float),
                     "--out")
        bar.update(1)

    if dask:
        try:
            from dask.distributed import Client, as_completed
        except ImportError:
            raise SystemExit("--dask needs dask.distributed: pip install 'dask[distributed]'"
                             ) from None

        with Client(dask) as client:
            futures = client.map(run_scenario, todo, pure=False)
            for fut in as_completed(futures):
                save(fut.result())
    elif jobs == 1:
        for n in todo:
            save(run_scenario(n))
    else:
        from joblib import Parallel, delayed

        for res in Parallel(n_jobs=jobs, return_as="generator_unordered")(
                delayed(run_scenario)(n) for n in todo):
            save(res)
    bar.close()


def _load(cases: FilePath, names: list[str]) -> list[dict[str, Any]]:
    legs = []
    for n in names:
        legs += json.loads((cases / f"{n}.json").read_text())["legs"]
    return legs


def _q(xs: list[float], q: float) -> float:
    xs = [x for x in xs if math.isfinite(x)]
    return float(np.percentile(xs, q)) if xs else math.nan


def summarise(legs: list[dict[str, Any]], out: FilePath, command: str) -> str:
    with open(out / "legs.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["scenario", "leg", "from", "to", "hills", "straight", "best_known", "method",
                    "length", "gap_pct", "feasible", "min_clearance", "max_curvature",
                    "max_turn_deg", "time_s", "status"])
        for leg in legs:
            for k in METHODS:
                m = leg[k]
                w.writerow([leg["scenario"], leg["leg"], leg["from"], leg["to"], leg["hills"],
                            f"{leg['straight']:.6f}", f"{leg['best_known']:.6f}", k,
                            f"{m['length']:.6f}", f"{m['gap_pct']:.6f}", m["feasible"],
                            f"{m['min_clearance']:.6f}", f"{m['max_curvature']:.6f}",
                            f"{m['max_turn_deg']:.4f}", f"{m['time_s']:.6f}",
                            m.get("status", "")])
    n = len(legs)
    suite = [g for g in legs if g["scenario"] != "yan2024"]
    lines = [
        "# PSO-only vs refined paths",
        "",
        f"Command: `{command}`. {n} legs ({len(suite)} from the random suite). Gap: length "
        "above the best known (the shortest clear path any method found on the leg), for "
        "clear paths only; medians [25th, 75th percentile].",
        "",
        "| method | clear | gap % median [q25, q75] | gap <= 0.5 % | min clearance median | "
        "max curvature median | max turn deg median | time s median |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k in METHODS:
        gaps = [g[k]["gap_pct"] for g in legs]
        clear = sum(g[k]["feasible"] for g in legs)
        within = sum(1 for x in gaps if math.isfinite(x) and x <= 0.5)

        def med(key: str, k: str = k) -> float:
            return _q([g[k][key] for g in legs if g[k]["feasible"]], 50)

        lines.append(
            f"| {k} | {clear}/{n} | {_q(gaps, 50):.3f} [{_q(gaps, 25):.3f}, {_q(gaps, 75):.3f}] "
            f"| {within}/{n} | {med('min_clearance'):.3f} | {med('max_curvature'):.4f} | "
            f"{med('max_turn_deg'):.2f} | {_q([g[k]['time_s'] for g in legs], 50):.3f} |")
    # where local optima exist: the straight-line NLP ends above the best known
    local = [g for g in legs if not g["line_nlp"]["feasible"]
             or g["line_nlp"]["gap_pct"] > 0.5]
    better = sum(1 for g in local if g["pso_nlp"]["feasible"] and (
        not g["line_nlp"]["feasible"] or g["pso_nlp"]["length"] < g["line_nlp"]["length"]))
    lines.append("")
    for k, label in (("pso_nlp", "PSO (paper) + NLP"), ("pso_c_nlp", "PSO (constriction) + NLP"),
                     ("mission", "the mission's refinement (PSO seeds + lifted lines)")):
        gaps = [g[k]["gap_pct"] for g in legs]
        ok = sum(1 for x in gaps if math.isfinite(x) and x <= 0.5)
        lines.append(f"* {label} within 0.5 % of the best known on {ok}/{n} legs "
                     f"({100 * ok / max(n, 1):.1f} %).")
    lines += [
        f"* Legs with a local optimum (straight-line NLP infeasible or > 0.5 % above the best "
        f"known): {len(local)}; on {better} of them PSO + NLP is strictly better than the "
        "straight-line NLP.",
    ]
    paper = [g for g in legs if g["scenario"] == "yan2024"]
    if paper:
        lines += ["", "Paper scenario, per leg:", "",
                  "| leg | straight | best known | " + " | ".join(METHODS) + " |",
                  "|---|---|---|" + "---|" * len(METHODS)]
        for g in paper:
            cells = [f"{g[k]['length']:.3f}" + ("" if g[k]["feasible"] else " (not clear)")
                     for k in METHODS]
            lines.append(f"| {g['from']}->{g['to']} | {g['straight']:.3f} | "
                         f"{g['best_known']:.3f} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    (out / "summary.md").write_text(text)
    _plots(legs, out)
    return text


def _plots(legs: list[dict[str, Any]], out: FilePath) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 4.8))
    data = [[max(g[k]["gap_pct"], 1e-4) for g in legs if math.isfinite(g[k]["gap_pct"])]
            for k in METHODS]
    ax.boxplot(data, tick_labels=[f"{k}\n({len(d)} clear)" for k, d in zip(METHODS, data)],
               showfliers=True)
    ax.set_yscale("log")
    ax.set_ylabel("gap to best known, % (log; 1e-4 = none)")
    ax.set_title(f"Length gap per method over {len(legs)} legs")
    ax.grid(alpha=0.3, which="both", axis="y")
    fig.tight_layout()
    fig.savefig(out / "gap_boxplot.png", dpi=110)
    plt.close(fig)


def examples_figure(names: list[str], out: FilePath, n: int = 4) -> None:
    """A few legs where PSO alone is far from the best, with every method's path overlaid."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from swarm.planning.planner import plan_leg
    from trajopt.refinement.refine import lifted_line, make_refiner
    from trajopt.refinement.restarts import multistart

    legs = _load(out / "cases", names)
    pick = sorted((g for g in legs if math.isfinite(g["pso_paper"]["gap_pct"])),
                  key=lambda g: -g["pso_paper"]["gap_pct"])[:n]
    fig, axes = plt.subplots(1, len(pick), figsize=(4.6 * len(pick), 4.6), squeeze=False)
    for ax, g in zip(axes[0], pick):
        sc = _scenario(g["scenario"])
        env = sc.environment
        seq = sc.waypoints_sequence()
        a, b = seq[g["leg"]][1], seq[g["leg"] + 1][1]
        seed = np.random.SeedSequence([SUITE_SEED, zlib.crc32(g["scenario"].encode()), g["leg"]])
        r_paper, _ = (np.random.default_rng(s) for s in seed.spawn(2))
        plan = plan_leg(env, a, b, "paper", seed=r_paper)
        nlp = make_refiner("nlp", env)
        seeds = plan.seeds(PSO_SEEDS)
        paths = {"PSO (paper)": plan.path,
                 "PSO + NLP": _best([nlp.solve(s) for s in seeds]).path,
                 "line + NLP": nlp.solve(lifted_line(env, a, b, nlp.n_points)).path}
        ms = multistart(env, a, b, seeds=seeds)
        if ms.path is not None:
            paths["multistart"] = ms.path
        ws = env.workspace
        xx, yy = np.meshgrid(np.linspace(ws.lower[0], ws.upper[0], 150),
                             np.linspace(ws.lower[1], ws.upper[1], 150))
        ax.contourf(xx, yy, env.height(xx, yy), levels=20, cmap="viridis")
        for (label, path), st in zip(paths.items(), ["--", "-", ":", "-."]):
            s = path.sample(300)
            ax.plot(s[:, 0], s[:, 1], st, lw=2, label=f"{label} {path.length:.1f}")
        ax.plot(*a[:2], "ws", mec="k")
        ax.plot(*b[:2], "r*", ms=14, mec="k")
        ax.set_aspect("equal")
        ax.set_title(f"{g['scenario']} leg {g['leg']}: PSO (paper) "
                     f"{g['pso_paper']['gap_pct']:.0f} % above the best", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "examples.png", dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=50, help="random scenarios (default 50)")
    ap.add_argument("--quick", action="store_true", help="paper + 5 random scenarios")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="joblib workers")
    ap.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="run on a dask.distributed scheduler instead of joblib")
    ap.add_argument("--out", default="results/pso_vs_refined")
    ap.add_argument("--no-examples", action="store_true", help="skip examples.png")
    args = ap.parse_args(argv)
    n = 5 if args.quick else args.scenarios
    if n < 0 or args.jobs < 1:
        ap.error("--scenarios must be >= 0 and --jobs >= 1")
    out = FilePath(args.out)
    cases = out / "cases"
    cases.mkdir(parents=True, exist_ok=True)
    names = ["yan2024"] + [f"random-{k}" for k in range(n)]
    t0 = time.perf_counter()
    _run_all(names, cases, args.jobs, args.dask)
    command = "python experiments/pso_vs_refined.py " + " ".join(argv or sys.argv[1:])
    text = summarise(_load(cases, names), out, command.strip())
    if not args.no_examples:
        examples_figure(names, out)
    print(text)
    print(f"wrote {out}/summary.md, legs.csv, gap_boxplot.png"
          f"{'' if args.no_examples else ', examples.png'} in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
