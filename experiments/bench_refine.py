"""Benchmark of the refiners (trajopt.refinement.nlp, trajopt.refinement.scp) on the paper's five
legs.

Prints, and returns from :func:`run` as a dict, the refiners' figures against the reference
lengths of the paper's legs (``docs/architecture.md``, "Reference lengths"):

* per leg: PSO seed length, NLP and SCP refined lengths, their gap to the best-known length
  (length / best - 1, the one meaning of "gap", docs/architecture.md), the SCP - NLP length
  difference, the dense-check verdicts;
* refinement time per leg after the first build (median over ``repeat`` solves of each
  leg, then the median over legs), and the first-call (build) times;
* the NLP's symbolic variants measured side by side: the parametric graph (the default,
  one graph per hill count and K in the process, its point functions compiled when a C
  compiler is present), and the per-environment SX, MX, MX with ``expand=True``.

Usage: ``python experiments/bench_refine.py [--repeat N]``; ``experiments/benchmark.py``
calls :func:`run`. Timings are wall clock on whatever else the machine is doing: read
the ratios, not the absolute numbers.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from typing import Any

import numpy as np

import swarm
from swarm.planning.planner import plan_leg
from trajopt import check
from trajopt.refinement.nlp import NLPRefiner
from trajopt.refinement.scp import SCPRefiner

#: Best-known lengths of the paper's legs (docs/architecture.md; F2 -> F3 is 52.62-52.64).
BEST_KNOWN = {("start", "F1"): 79.53, ("F1", "F2"): 39.37, ("F2", "F3"): 52.62,
              ("F3", "F4"): 62.49, ("F4", "F5"): 54.28}


def _timed(ref: Any, seed: Any, repeat: int) -> tuple[Any, float, float]:
    t0 = time.perf_counter()
    first = ref.solve(seed)
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        ref.solve(seed)
        times.append(time.perf_counter() - t0)
    return first, t_first, float(np.median(times))


def run(report: Callable[[str], Any] = print, repeat: int = 5, pso_seed: int = 0
        ) -> dict[str, Any]:
    """Run the benchmark; ``report`` receives the printed lines. Returns the figures."""
    sc = swarm.load_scenario("yan2024")
    env = sc.environment
    seq = sc.waypoints_sequence()
    legs = [((a, b), plan_leg(env, pa, pb, "paper", seed=pso_seed).path)
            for (a, pa), (b, pb) in zip(seq[:-1], seq[1:])]
    out: dict[str, Any] = {"legs": [], "repeat": repeat}
    refiners = {"nlp": NLPRefiner(env), "scp": SCPRefiner(env)}
    report(f"{'leg':10s} {'seed':>8s} {'NLP':>9s} {'gap%':>7s} {'SCP':>9s} {'gap%':>7s} "
           f"{'SCP-NLP%':>9s} {'t_nlp ms':>8s} {'t_scp ms':>8s}  first nlp/scp s")
    first_times: dict[str, list[float]] = {"nlp": [], "scp": []}
    times: dict[str, list[float]] = {"nlp": [], "scp": []}
    for (a, b), seed in legs:
        row: dict[str, Any] = {"leg": f"{a}->{b}", "seed_length": seed.length,
                               "best_known": BEST_KNOWN[(a, b)]}
        for m, ref in refiners.items():
            r, t_first, t_med = _timed(ref, seed, repeat)
            first_times[m].append(t_first)
            times[m].append(t_med)
            row[m] = {
                "length": r.length,
                "gap_to_best_pct": 100 * (r.length / BEST_KNOWN[(a, b)] - 1),
                "status": r.status,
                "success": r.success,
                "feasible": r.feasible,
                "feasible_x10": check(env, r.path, spacing=0.005).feasible,
                "rounds": r.rounds,
                "iterations": r.iterations,
                "constraint_samples": r.n_samples,
                "time_s_median": t_med,
                "time_s_first": t_first,
            }
        row["scp_minus_nlp_pct"] = 100 * (row["scp"]["length"] / row["nlp"]["length"] - 1)
        out["legs"].append(row)
        report(f"{a + '->' + b:10s} {seed.length:8.3f} {row['nlp']['length']:9.4f} "
               f"{row['nlp']['gap_to_best_pct']:7.3f} {row['scp']['length']:9.4f} "
               f"{row['scp']['gap_to_best_pct']:7.3f} {row['scp_minus_nlp_pct']:9.4f} "
               f"{1e3 * times['nlp'][-1]:8.1f} {1e3 * times['scp'][-1]:8.1f}  "
               f"{first_times['nlp'][-1]:.2f}/{first_times['scp'][-1]:.2f}")
    for m in refiners:
        out[f"{m}_median_ms"] = 1e3 * float(np.median(times[m]))
        out[f"{m}_max_ms"] = 1e3 * float(np.max(times[m]))
    out["nlp_max_gap_pct"] = max(r["nlp"]["gap_to_best_pct"] for r in out["legs"])
    out["scp_max_gap_pct"] = max(r["scp"]["gap_to_best_pct"] for r in out["legs"])
    out["scp_nlp_max_gap_pct"] = max(r["scp_minus_nlp_pct"] for r in out["legs"])
    out["all_feasible"] = all(r[m]["feasible_x10"] for r in out["legs"] for m in refiners)
    report(f"NLP: median {out['nlp_median_ms']:.1f} ms per leg (target <= 30), worst gap to "
           f"best known {out['nlp_max_gap_pct']:+.3f} % (target <= 0.05 %)")
    report(f"SCP: median {out['scp_median_ms']:.1f} ms per leg (target <= 150), worst gap "
           f"to best known {out['scp_max_gap_pct']:+.3f} %, length above the NLP's "
           f"{out['scp_nlp_max_gap_pct']:+.4f} % (target <= 0.1 %)")

    # the NLP's symbolic variants, fresh refiners (build included in 'first')
    report("NLP graph variants (K = 128):  build s   median ms per leg")
    variants: dict[str, Any] = {}
    for kind in ("parametric", "SX", "MX", "MX-expand"):
        ref = NLPRefiner(env, symbolic=kind, n_samples=128)
        t0 = time.perf_counter()
        ref.build(128)
        build = time.perf_counter() - t0
        med = [_timed(ref, seed, repeat)[2] for _, seed in legs]
        variants[kind] = {"build_s": build, "median_ms": 1e3 * float(np.median(med))}
        report(f"  {kind:10s} {build:8.2f}   {variants[kind]['median_ms']:8.1f}")
    out["nlp_variants"] = variants
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="timed solves per leg (default 5)")
    ap.add_argument("--pso-seed", type=int, default=0, help="PSO seed of the leg seeds")
    args = ap.parse_args()
    run(print, repeat=args.repeat, pso_seed=args.pso_seed)


if __name__ == "__main__":
    main()
