"""Cross-check of the UAV allocation: Hamilton's largest remainder against the exact MILP.

    python experiments/allocation_crosscheck.py                 # full run (a few minutes)
    python experiments/allocation_crosscheck.py --quick         # a small run (~30 s)
    python experiments/allocation_crosscheck.py --out DIR --seed 1 --cases 2000

Sections, each written to ``DIR/<section>.csv`` and summarised in ``DIR/summary.md``:

  table3          yan2024's fires (Table 3) with the proportional and MILP counts for 20 UAVs.
  agreement       thousands of random instances (F, N, min_per_fire): do
                  ``swarm.fires.allocation.proportional`` and ``swarm.fires.allocation.milp`` agree?
                  (target: 100 % up to ties - equal counts, or, where the instance is tied,
                  equal objective sum |n - q|), and the time per solve of each.
  scale_counts    the counts MILP with 1,000 fires and 10,000 UAVs (with and without the
                  chord cut), against the closed-form rule.
  scale_assign    the per-UAV assignment MILP with 500 UAVs x 50 fires, without and with an
                  endurance limit; where its counts differ from the proportional ones.
  identification  the ABC reading of Sections 3.3/4.3: how close UAV samples of yan2024's
                  fires come to the exact S_f and A_f, against the number of samples.
  following       the stochastic reading of Eq. 12 (each UAV draws its fire): the mean of the
                  draws against the quotas, by number of draws.

Uses the public API only. Times are wall-clock medians on this machine; nothing here is
asserted by the tests.
"""

from __future__ import annotations

import argparse
import csv
import logging
import platform
import statistics
import time
from pathlib import Path

import numpy as np

try:
    from tqdm import tqdm
except ImportError:  # tqdm is in the experiments extra; without it, no progress bars
    def tqdm(x, **_):
        return x

import swarm
from swarm.fires.allocation import (
    assign,
    fire_table,
    milp,
    proportional,
    simulate_following,
    travel_costs,
)
from swarm.fires.fire import identify

DISTRIBUTIONS = ("uniform", "lognormal", "small_integers", "thousands", "one_big")


def _write_csv(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _ms(values: list[float]) -> float:
    return 1e3 * statistics.median(values) if values else float("nan")


def _random_control(rng: np.random.Generator, kind: str, k: int) -> np.ndarray:
    """One random F_contrl vector ``(k,)`` of the given kind (at least one positive)."""
    if kind == "uniform":
        f = rng.uniform(0, 1, k)
    elif kind == "lognormal":  # heavy tailed, like real fire sizes
        f = rng.lognormal(0, 2, k)
    elif kind == "small_integers":  # many exact ties
        f = rng.integers(0, 5, k).astype(float)
    elif kind == "thousands":  # Alabama-style round weights
        f = 100.0 * rng.integers(1, 20, k)
    else:  # one large fire among small ones: the minimum per fire binds
        f = rng.uniform(0, 1, k)
        f[rng.integers(k)] = 50.0 * k
    if not np.any(f > 0):
        f[0] = 1.0
    return f


# -- sections --------------------------------------------------------------------------------


def section_table3(n_uavs: int) -> tuple[list[dict], str]:
    t = fire_table(swarm.load_scenario("yan2024"), n_uavs)
    return t.rows(), t.to_text()


def section_agreement(cases: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for i in tqdm(range(cases), desc="agreement", unit="case"):
        kind = DISTRIBUTIONS[i % len(DISTRIBUTIONS)]
        k = int(rng.integers(1, 41))
        f = _random_control(rng, kind, k)
        n = int(rng.integers(1, 501))
        m = int(rng.choice([0, 0, 0, 1, 2]))
        t0 = time.perf_counter()
        a = proportional(f, n, m)
        t_prop = time.perf_counter() - t0
        t0 = time.perf_counter()
        b = milp(f, n, m)
        t_milp = time.perf_counter() - t0
        both = a.success and b.success
        same = both and a.counts == b.counts
        gap = abs(a.objective - b.objective) if both else float("nan")
        rows.append({
            "case": i, "distribution": kind, "fires": k, "uavs": n, "min_per_fire": m,
            "prop_success": a.success, "milp_success": b.success,
            "milp_status": b.status, "tied": a.tied if both else "",
            "same_counts": same,
            "agree_up_to_ties": (a.success == b.success) and (
                not both or (gap <= 1e-7 and (same or a.tied))),
            "objective_gap": gap, "prop_ms": 1e3 * t_prop, "milp_ms": 1e3 * t_milp,
            "milp_iterations": b.iterations,
            "sum_ok": (not b.success) or sum(b.counts) == n,
        })
    return rows


def section_scale_counts(repeats: int, seed: int, fires: int, uavs: int) -> list[dict]:
    rows = []
    rng = np.random.default_rng(seed)
    for r in tqdm(range(repeats), desc="scale counts", unit="run"):
        f = rng.lognormal(0, 1, fires)
        t0 = time.perf_counter()
        a = proportional(f, uavs)
        t_prop = time.perf_counter() - t0
        for tight in (True, False):
            t0 = time.perf_counter()
            b = milp(f, uavs, tight=tight)
            t = time.perf_counter() - t0
            rows.append({
                "run": r, "fires": fires, "uavs": uavs, "tight": tight,
                "success": b.success, "status": b.status, "milp_s": t,
                "prop_ms": 1e3 * t_prop, "same_counts": a.counts == b.counts,
                "objective_gap": abs(a.objective - b.objective) if b.success else float("nan"),
                "iterations": b.iterations,
            })
    return rows


def section_scale_assign(repeats: int, seed: int, uavs: int, fires: int) -> list[dict]:
    rows = []
    rng = np.random.default_rng(seed)
    for r in tqdm(range(repeats), desc="scale assignment", unit="run"):
        pos = np.c_[rng.uniform(0, 100, (uavs, 2)), rng.uniform(0, 10, uavs)]
        fp = np.c_[rng.uniform(0, 100, (fires, 2)), rng.uniform(0, 50, fires)]
        c = travel_costs(pos, fp)
        f = rng.lognormal(0, 1, fires)
        prop = proportional(f, uavs)
        for label, endurance in (("none", np.inf), ("60", 60.0), ("40", 40.0)):
            a = assign(c, f, endurance=endurance)
            differ = (sum(int(x != y) for x, y in zip(a.counts, prop.counts))
                      if a.success else "")
            rows.append({
                "run": r, "uavs": uavs, "fires": fires, "endurance": label,
                "success": a.success, "status": a.status, "solve_s": a.time_s,
                "travel": a.travel, "deviation": a.deviation,
                "fires_differing_from_proportional": differ,
                "idle_uavs": sum(1 for v in a.fire_of if v < 0) if a.success else "",
                "min_reachable": min(a.reachable), "note": a.notes[0] if a.notes else "",
            })
        a = assign(c, f, weight=1.0)  # a cheap goal: travel wins
        rows.append({
            "run": r, "uavs": uavs, "fires": fires, "endurance": "none, weight=1",
            "success": a.success, "status": a.status, "solve_s": a.time_s,
            "travel": a.travel, "deviation": a.deviation,
            "fires_differing_from_proportional": sum(
                int(x != y) for x, y in zip(a.counts, prop.counts)) if a.success else "",
            "idle_uavs": 0, "min_reachable": min(a.reachable),
            "note": a.notes[0] if a.notes else "",
        })
    return rows


def section_identification(samples: list[int], seeds: int) -> list[dict]:
    sc = swarm.load_scenario("yan2024")
    rows = []
    jobs = [(n, f.name, s) for n in samples for f in sc.fires for s in range(seeds)]
    for n, name, s in tqdm(jobs, desc="identification", unit="run"):
        r = identify(sc, name, n, seed=s)
        rows.append({
            "samples": n, "fire": name, "seed": s,
            "severity": r.severity, "severity_exact": r.exact.severity,
            "severity_error": r.severity_error,
            "area": r.area, "area_exact": r.exact.area, "area_error": r.area_error,
            "control_error": r.control_error, "time_s": r.time_s,
        })
    return rows


def section_following(trials: list[int], seed: int, n_uavs: int) -> list[dict]:
    fires = swarm.fires.fire.assess_all(swarm.load_scenario("yan2024"))
    rows = []
    for t in tqdm(trials, desc="following", unit="size"):
        s = simulate_following(fires, n_uavs, trials=t, seed=seed)
        rows.append({
            "trials": t, "uavs": n_uavs,
            "max_abs_mean_minus_quota": float(np.abs(s.mean - s.quotas).max()),
            "max_standard_error": float(s.standard_error.max()), "max_z": s.max_z,
            "hamilton_rate": s.hamilton_rate, "mean_deviation": s.mean_deviation,
            "hamilton_deviation": s.hamilton_deviation,
        })
    return rows


# -- the summary -----------------------------------------------------------------------------


def _summary(args, table_text, agree, counts, assign_rows, ident, follow, wall) -> str:
    out = ["# Allocation cross-check", ""]
    out.append(f"Command: `python experiments/allocation_crosscheck.py {args.cmdline}`  ")
    out.append(f"Machine: {platform.processor() or platform.machine()}, Python "
               f"{platform.python_version()}; total wall time {wall:.0f} s.")
    out += ["", "## yan2024: Table 3 with both allocations (20 UAVs)", "", "```", table_text,
            "```", ""]

    ok = [r for r in agree if r["prop_success"] and r["milp_success"]]
    infeas = [r for r in agree if not r["prop_success"]]
    n_agree = sum(r["agree_up_to_ties"] for r in agree)
    n_same = sum(r["same_counts"] for r in ok)
    tied = [r for r in ok if r["tied"]]
    untied_diff = [r for r in ok if not r["tied"] and not r["same_counts"]]
    out += [
        "## Agreement: proportional (Hamilton) vs MILP (cvxpy + HiGHS)", "",
        f"- random instances: **{len(agree)}** (fires 1-40, UAVs 1-500, min_per_fire 0-2; "
        f"F drawn {', '.join(DISTRIBUTIONS)})",
        f"- agree up to ties: **{n_agree} / {len(agree)} "
        f"({100 * n_agree / len(agree):.2f} %)**",
        f"- identical counts: {n_same} / {len(ok)} feasible instances; "
        f"the {len(ok) - n_same} others are all tied instances with equal objective"
        if not untied_diff else
        f"- identical counts: {n_same} / {len(ok)}; **{len(untied_diff)} untied differences**",
        f"- tied instances: {len(tied)}; largest objective gap "
        f"{max((r['objective_gap'] for r in ok), default=0):.2e}",
        f"- infeasible (N < fires x min_per_fire): {len(infeas)}, reported as such by both: "
        f"{all(not r['milp_success'] and r['milp_status'] == 'infeasible' for r in infeas)}",
        f"- every successful MILP allocation sums to N: {all(r['sum_ok'] for r in agree)}",
        f"- median time per solve: proportional **{_ms([r['prop_ms'] / 1e3 for r in agree]):.3f}"
        f" ms**, MILP **{_ms([r['milp_ms'] / 1e3 for r in agree]):.2f} ms** "
        f"(the MILP is built once per fire count and re-solved with new parameters)",
        "",
    ]
    tight = [r for r in counts if r["tight"]]
    plain = [r for r in counts if not r["tight"]]
    if counts:
        out += [
            f"## Scale: counts MILP, {counts[0]['fires']} fires x {counts[0]['uavs']} UAVs",
            "",
            f"- runs: {len(tight)}; all optimal: {all(r['success'] for r in counts)}; "
            f"same counts as Hamilton: {sum(r['same_counts'] for r in counts)}/{len(counts)}; "
            f"largest objective gap {max(r['objective_gap'] for r in counts):.2e}",
            f"- median MILP solve: **{statistics.median(r['milp_s'] for r in tight):.2f} s** "
            f"with the chord cut, {statistics.median(r['milp_s'] for r in plain):.2f} s "
            f"without; proportional {statistics.median(r['prop_ms'] for r in tight):.2f} ms",
            "",
        ]
    if assign_rows:
        out += [f"## Scale: per-UAV assignment, {assign_rows[0]['uavs']} UAVs x "
                f"{assign_rows[0]['fires']} fires", "",
                "| endurance | runs | all optimal | median solve (s) | median travel | "
                "median deviation | median fires differing from proportional |",
                "|---|---|---|---|---|---|---|"]
        for label in dict.fromkeys(r["endurance"] for r in assign_rows):
            rs = [r for r in assign_rows if r["endurance"] == label]
            good = [r for r in rs if r["success"]]
            med = (lambda key, g=good: statistics.median(r[key] for r in g)  # noqa: E731
                   if g else float("nan"))
            out.append(f"| {label} | {len(rs)} | {len(good) == len(rs)} | "
                       f"{med('solve_s'):.2f} | {med('travel'):.1f} | {med('deviation'):.0f} | "
                       f"{med('fires_differing_from_proportional'):.0f} |")
        notes = [r["note"] for r in assign_rows if r["note"]]
        if notes:
            out += ["", "Why the counts differ (first note of some runs):", ""]
            out += [f"- {n}" for n in list(dict.fromkeys(notes))[:4]]
        out.append("")
    if ident:
        out += ["## Fire identification by UAV samples (ABC, yan2024 F1-F5)", "",
                "| samples | median S_f error | max S_f error | median A_f error | "
                "max A_f error | median F error |", "|---|---|---|---|---|---|"]
        for n in dict.fromkeys(r["samples"] for r in ident):
            rs = [r for r in ident if r["samples"] == n]
            se = [r["severity_error"] for r in rs]
            ae = [r["area_error"] for r in rs]
            ce = [r["control_error"] for r in rs]
            out.append(f"| {n} | {statistics.median(se):.2e} | {max(se):.2e} | "
                       f"{statistics.median(ae):.2%} | {max(ae):.2%} | "
                       f"{statistics.median(ce):.2%} |")
        out += ["", "Errors are relative to the exact grid values (the unrounded Table 3 sums); "
                "half the samples are a Halton sweep, half the bee colony's.", ""]
    if follow:
        out += ["## Stochastic following (Eq. 12 per UAV), yan2024, "
                f"{follow[0]['uavs']} UAVs", "",
                "| draws | max abs(mean - quota) | max std. error | max z | "
                "share of draws = Hamilton | mean sum abs(n - q) per draw (Hamilton) |",
                "|---|---|---|---|---|---|"]
        for r in follow:
            out.append(f"| {r['trials']} | {r['max_abs_mean_minus_quota']:.4f} | "
                       f"{r['max_standard_error']:.4f} | {r['max_z']:.2f} | "
                       f"{r['hamilton_rate']:.3f} | {r['mean_deviation']:.3f} "
                       f"({r['hamilton_deviation']:.3f}) |")
        out.append("")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="results/allocation", help="output directory")
    p.add_argument("--quick", action="store_true", help="a small run (~30 s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cases", type=int, default=None, help="random agreement instances")
    p.add_argument("--uavs", type=int, default=20, help="fleet size for yan2024's tables")
    p.add_argument("--only", default=None,
                   help="comma-separated sections (table3, agreement, scale_counts, "
                        "scale_assign, identification, following)")
    args = p.parse_args(argv)
    args.cmdline = " ".join(argv) if argv is not None else " ".join(
        __import__("sys").argv[1:])
    logging.basicConfig(level=logging.WARNING)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    only = set(args.only.split(",")) if args.only else None

    def want(name: str) -> bool:
        return only is None or name in only

    quick = args.quick
    cases = args.cases or (300 if quick else 5000)
    t0 = time.perf_counter()
    table_rows, table_text = section_table3(args.uavs) if want("table3") else ([], "")
    _write_csv(out / "table3.csv", table_rows)
    agree = section_agreement(cases, args.seed) if want("agreement") else []
    _write_csv(out / "agreement.csv", agree)
    counts = (section_scale_counts(2 if quick else 5, args.seed, 1000, 10_000)
              if want("scale_counts") else [])
    _write_csv(out / "scale_counts.csv", counts)
    assign_rows = (section_scale_assign(1 if quick else 3, args.seed, 500, 50)
                   if want("scale_assign") else [])
    _write_csv(out / "scale_assign.csv", assign_rows)
    ident = (section_identification([50, 200, 1000] if quick else
                                    [50, 100, 200, 500, 1000, 2000, 5000],
                                    2 if quick else 5)
             if want("identification") else [])
    _write_csv(out / "identification.csv", ident)
    follow = (section_following([10, 100, 1000] if quick else [10, 100, 1000, 10_000, 100_000],
                                args.seed, args.uavs) if want("following") else [])
    _write_csv(out / "following.csv", follow)
    text = _summary(args, table_text, agree, counts, assign_rows, ident, follow,
                    time.perf_counter() - t0)
    (out / "summary.md").write_text(text + "\n")
    print(text)
    print(f"\nwrote {out}/summary.md and the CSV files beside it")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
