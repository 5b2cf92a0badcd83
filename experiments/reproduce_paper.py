"""Reproduce Section 4.2 of Yan & Chen (2024) side by side with the paper.

    python experiments/reproduce_paper.py [--seeds 10] [--out results/paper] [--preset paper]

Plans the five-leg mission of Tables 1-2 with PSO for several seeds and writes
``OUT/REPORT.md`` (iterations to settle, per-leg time and path length against the paper's
figures: "all optimal fitness can be obtained after 62 iterations", MATLAB times 13.3, 7.9,
9.1, 11.2 and 13.1 s) and the paper's figures for the first seed (Figs. 3, 7-10).
Uses only the public API, as a user would.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

import numpy as np

import swarm
from swarm.show.figures import save_all
from swarm.strategy.mission import plan_mission

try:
    from tqdm import tqdm
except ImportError:  # pragma: no cover - tqdm is in the experiments extra
    def tqdm(x, **_):
        return x

PAPER_TIMES_S = [13.3, 7.9, 9.1, 11.2, 13.1]
PAPER_SETTLED = 62


def _q(xs, q):
    return float(np.percentile(np.asarray(xs, float), q))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--out", default="results/paper")
    ap.add_argument("--preset", default="paper", help="paper, constriction or inertia")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sc = swarm.load_scenario("yan2024")
    missions = [plan_mission(sc, seed=s, preset=args.preset)
                for s in tqdm(range(args.seeds), desc="seeds")]
    save_all(missions[0], out)
    n_legs = len(missions[0].legs)
    lines = [
        "# Yan & Chen (2024), Section 4.2, reproduced",
        "",
        f"Command: `python experiments/reproduce_paper.py --seeds {args.seeds} --preset "
        f"{args.preset}`. PSO preset `{args.preset}`, seeds 0..{args.seeds - 1}; medians "
        "[quartiles] over seeds. Lengths are arc lengths of the smoothed path; `clear` counts "
        "seeds whose path passed the independent dense check.",
        "",
        "| leg | straight | length | clear | settled at (paper: all by 62) | time ms "
        "| paper time s (MATLAB) |",
        "|---|---|---|---|---|---|---|",
    ]
    for i in range(n_legs):
        legs = [m.legs[i] for m in missions]
        L = [leg.pso.length for leg in legs]
        k = [leg.pso.result.converged_at for leg in legs]
        t = [1e3 * leg.pso.time_s for leg in legs]
        clear = sum(leg.pso.feasible for leg in legs)
        lines.append(
            f"| P{i + 1} {legs[0].source}->{legs[0].target} | {legs[0].straight:.2f} | "
            f"{statistics.median(L):.2f} [{_q(L, 25):.2f}, {_q(L, 75):.2f}] | "
            f"{clear}/{len(legs)} | {statistics.median(k):.0f} [{_q(k, 25):.0f}, "
            f"{_q(k, 75):.0f}] | {statistics.median(t):.1f} | "
            f"{PAPER_TIMES_S[i] if i < len(PAPER_TIMES_S) else '-'} |")
    worst = [max(leg.pso.result.converged_at for leg in m.legs) for m in missions]
    total_t = [sum(leg.pso.time_s for leg in m.legs) for m in missions]
    lines += [
        "",
        f"* Iteration by which every leg's best had settled: median {statistics.median(worst):.0f}"
        f" (range {min(worst)}-{max(worst)}); the paper reports {PAPER_SETTLED}.",
        f"* Whole five-leg PSO: median {1e3 * statistics.median(total_t):.0f} ms here against "
        f"{sum(PAPER_TIMES_S):.1f} s in MATLAB on the paper's i7-13700F "
        f"({sum(PAPER_TIMES_S) / statistics.median(total_t):.0f}x).",
        "* Settling is measured as the first iteration after which the best fitness changes by "
        "less than 1e-9 relative; the paper does not define its '62 iterations'.",
        "",
        "Figures (seed 0): " + ", ".join(f"`{p.name}`" for p in sorted(out.glob("fig*.png"))),
        "",
    ]
    (out / "REPORT.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
