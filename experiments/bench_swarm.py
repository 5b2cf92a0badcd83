"""How the dispatch scales with the fleet, measured in one run (issue 19's table).

* yan2024 (5 fires): the locator's mission (NLP) planned once, then the dispatch alone
  (shared routes, assignment, stations, member flights, the reservation table, the
  independent check) for each fleet size (default 20 and 200) on joblib (``--jobs``);
* a generated wide scenario (:func:`wide_world`: 600 x 600 units, 50 fires, four bases):
  the locator's mission planned once, then the dispatch for each fleet size (default 250,
  500 and 1000) on a dask cluster: ``--dask ADDRESS``, or by default two ``dask worker``
  processes and a ``dask scheduler`` started on the loopback interface
  (:func:`swarm.runtime.cluster.local_cluster`); time per UAV against fleet size;
* the built-in ``fireswarm mission --scenario jacksboro --no-figures`` (the whole
  command, dispatch included, a fresh process), wall time.

    OMP_NUM_THREADS=1 python experiments/bench_swarm.py
    python experiments/bench_swarm.py --sizes 20 --wide-sizes 100 --no-jacksboro   # quick
    python experiments/bench_swarm.py --dask tcp://127.0.0.1:8786
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from swarm.fires.allocation import fire_table
from swarm.fleet.dispatch import dispatch
from swarm.scenarios.scenario import load_scenario
from swarm.strategy.mission import plan_mission


def _height(hills: list[dict[str, Any]], x: float, y: float) -> float:
    z = 0.0
    for h in hills:
        (cx, cy), (sx, sy) = h["center"], h["spread"]
        z += h["height"] * np.exp(-((x - cx) / sx) ** 2 - ((y - cy) / sy) ** 2)
    return float(z)


def wide_world(seed: int = 0, size: float = 600.0, fires: int = 50, uavs: int = 1000,
               bases: int = 4, cell: float = 1.0) -> dict[str, Any]:
    """A wide scenario: ``size`` x ``size`` units (ceiling 100), hills drawn as in
    ``tests/hills_world.py`` (heights 30-85, spreads 3-12) at its density (4-10 per 100 x
    100), ``fires`` fires 1-6 units above the ground at least 30 apart and 10 under the
    ceiling, ``bases`` bases on the ground along the south edge, the start at the origin,
    ``uavs`` members. The terrain is the hills sampled every ``cell`` units (a heightmap,
    interpolated bicubically): the NLP's cost grows with the number of hills (324 of them
    here: 68 s per leg as hills, 1.5 s as a heightmap)."""
    rng = np.random.default_rng(seed)
    area = (size / 100.0) ** 2
    hills = [{"center": [float(rng.uniform(5, size - 5)), float(rng.uniform(5, size - 5))],
              "height": float(rng.uniform(30, 85)),
              "spread": [float(rng.uniform(3, 12)), float(rng.uniform(3, 12))]}
             for _ in range(int(rng.integers(4, 11) * area))]
    out: list[dict[str, Any]] = []
    while len(out) < fires:
        x, y = (float(v) for v in rng.uniform(10, size - 10, 2))
        z = _height(hills, x, y) + float(rng.uniform(1, 6))
        if z > 90 or any(np.hypot(x - f["position"][0], y - f["position"][1]) < 30
                         for f in out):
            continue
        out.append({"name": f"F{len(out) + 1}", "position": [x, y, z]})
    xs = np.linspace(0.1 * size, 0.9 * size, bases)
    g = np.arange(0.0, size + cell / 2, cell)
    X, Y = np.meshgrid(g, g)
    Z = np.zeros_like(X)
    for hl in hills:
        (cx, cy), (sx, sy) = hl["center"], hl["spread"]
        Z += hl["height"] * np.exp(-((X - cx) / sx) ** 2 - ((Y - cy) / sy) ** 2)
    return {
        "name": f"wide-{seed}",
        "workspace": {"lower": [0.0, 0.0, 0.0], "upper": [size, size, 100.0]},
        "terrain": {"kind": "heightmap", "x": g.tolist(), "y": g.tolist(),
                    "heights": Z.tolist()},
        "start": {"position": [0.0, 0.0, float(Z[0, 0])]},
        "fires": out,
        "fleet": {"size": int(uavs),  # the bases on grid nodes, where the surface is Z
                  "base": [[float(round(x / cell) * cell), 2 * cell,
                            float(Z[2, int(round(x / cell))])] for x in xs]},
    }


def run(mission: Any, n: int, jobs: int, dask: str | None) -> dict:
    m = replace(mission, uavs=n, table=fire_table(mission.scenario, n))
    t0, c0 = time.perf_counter(), time.process_time()
    d = dispatch(m, n_jobs=jobs, dask=dask)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = d.separation
    return {"scenario": mission.scenario.name, "fires": len(mission.legs), "uavs": n,
            "where": "dask" if dask else f"joblib {jobs}", "time_s": wall, "cpu_s": cpu,
            "per_uav_s": wall / n, "conflicts": s.conflicts, "min": s.min,
            "required": s.required, "bound": s.bound, "grounded": len(d.grounded),
            "uncovered": len(d.uncovered or {}), "hopped": sum(f.hop for f in d.flights),
            "delayed": sum(f.delay > 0 for f in d.flights),
            "max_delay_s": max((f.delay for f in d.flights), default=0.0),
            "over_limits": sum(not f.limits.ok for f in d.flights),
            "own_routes": sum(f.route == "own" for f in d.flights),
            "covered_s": max(d.covered.values(), default=0.0),
            "steps_s": {k: round(v, 2) for k, v in d.timings.items()}}


def _row(r: dict) -> str:
    return (f"{r['uavs']:5d}  {r['fires']:5d}  {r['scenario']:10s}  {r['where']:9s}  "
            f"{r['time_s']:7.1f}  {r['cpu_s']:6.1f}  {1e3 * r['per_uav_s']:6.0f}  "
            f"{r['conflicts']:9d}  {r['min']:8.3f}  {r['grounded']:8d}  {r['hopped']:6d}  "
            f"{r['delayed']:7d}  {r['max_delay_s']:9.1f}  {r['over_limits']:11d}")


def jacksboro(out: Path) -> dict:
    """``fireswarm mission --scenario jacksboro --no-figures`` in a fresh process."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "swarm.cli", "-q", "mission", "--scenario",
                    "jacksboro", "--no-figures", "--out", str(out)], check=False)
    wall = time.perf_counter() - t0
    j = json.loads((out / "mission.json").read_text())
    return {"wall_s": wall, "planning_s": j["time_s"], "conflicts": j["separation"]["conflicts"],
            "min": j["separation"]["min"], "over_limits": j["dispatch_summary"]["over_limits"],
            "grounded": len(j["dispatch_summary"]["grounded"]),
            "dispatch_s": j["dispatch_summary"]["timings_s"]["total"]}


def main(argv: list[str] | None = None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[20, 200],
                    help="fleet sizes on yan2024 (default: 20 200)")
    ap.add_argument("--wide-sizes", type=int, nargs="*", default=[250, 500, 1000],
                    help="fleet sizes on the wide 50-fire scenario (default: 250 500 1000)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="joblib workers")
    ap.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="the wide scenario's dask scheduler (default: start one and two "
                    "workers on 127.0.0.1)")
    ap.add_argument("--workers", type=int, default=2, help="dask workers to start")
    ap.add_argument("--refine", default="nlp", choices=("nlp", "scp", "none"))
    ap.add_argument("--no-jacksboro", action="store_true", help="skip the jacksboro command")
    ap.add_argument("--json", default=None, help="also write the rows to this file")
    args = ap.parse_args(argv)
    rows = []
    head = ("fleet  fires  scenario    where       wall s   CPU s  ms/UAV  conflicts  min dist"
            "  grounded  lifted  delayed  max delay  over limits")
    if args.sizes:
        sc = load_scenario("yan2024")
        t0 = time.perf_counter()
        mission = plan_mission(sc, refine=args.refine, n_jobs=args.jobs)
        print(f"{sc.name}: locator mission planned in {time.perf_counter() - t0:.1f} s",
              flush=True)
        for n in args.sizes:
            rows.append(run(mission, n, args.jobs, None))
            print(_row(rows[-1]), flush=True)
    if args.wide_sizes:
        from swarm.runtime.cluster import local_cluster

        with contextlib.ExitStack() as stack:
            address = args.dask or stack.enter_context(local_cluster(args.workers))
            sc = load_scenario(wide_world(0, uavs=max(args.wide_sizes)))
            t0 = time.perf_counter()
            mission = plan_mission(sc, refine=args.refine, dask=address)
            print(f"{sc.name}: locator mission ({len(sc.fires)} fires) planned in "
                  f"{time.perf_counter() - t0:.1f} s, {mission.duration:.0f} s of flight "
                  f"and assessment", flush=True)
            for n in args.wide_sizes:
                rows.append(run(mission, n, args.jobs, address))
                print(_row(rows[-1]), flush=True)
    print("\n" + head)
    for r in rows:
        print(_row(r))
    print("CPU: this process only (the workers' share is not counted)")
    jb = None
    if not args.no_jacksboro:
        with tempfile.TemporaryDirectory() as tmp:
            jb = jacksboro(Path(tmp))
        print(f"\nfireswarm mission --scenario jacksboro --no-figures: {jb['wall_s']:.1f} s "
              f"wall (planning {jb['planning_s']:.1f} s, of which the dispatch "
              f"{jb['dispatch_s']:.1f} s); {jb['conflicts']} conflicts, min {jb['min']:.3f}, "
              f"{len(jb['over_limits'])} over limits, {jb['grounded']} on their pads")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "jacksboro": jb}, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
