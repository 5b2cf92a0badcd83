"""How the dispatch scales with the fleet: plan, deconflict and check N members on yan2024.

The locator's mission (legs, refinement, timing) is planned once per scenario; then for each
fleet size the dispatch (swarm.dispatch.dispatch: shared routes, assignment, stations,
member routes, prioritised deconfliction, the independent check) is timed, with its
conflicts, minimum distance, delays and SCP windows. A second scenario puts ten fires on
the paper's terrain (the five of Table 1 and five more) for the 100-UAV / 10-fire target.

    python experiments/bench_swarm.py                      # sizes 10 20 50 100 200, joblib
    python experiments/bench_swarm.py --sizes 20 100 --jobs 2
    python experiments/bench_swarm.py --dask tcp://127.0.0.1:8786
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

from swarm.allocation import fire_table
from swarm.dispatch import dispatch
from swarm.mission import plan_mission
from swarm.scenario import load_scenario

#: Five more fires on the paper's terrain (x, y, height above the ground).
EXTRA_FIRES = ((15, 80, 3), (85, 15, 2), (65, 55, 4), (30, 25, 2), (90, 85, 3))


def ten_fires():
    """yan2024 with ten fires: Table 1's five and :data:`EXTRA_FIRES`."""
    sc = load_scenario("yan2024")
    d = sc.to_dict()
    for i, (x, y, agl) in enumerate(EXTRA_FIRES):
        z = float(sc.terrain.height(x, y)) + agl
        d["fires"].append({"name": f"F{6 + i}", "position": [x, y, z]})
    d["name"] = "yan2024-10fires"
    return load_scenario(d)


def run(mission, n: int, jobs: int, dask: str | None) -> dict:
    m = replace(mission, uavs=n, table=fire_table(mission.scenario, n))
    t0, c0 = time.perf_counter(), time.process_time()
    d = dispatch(m, n_jobs=jobs, dask=dask)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = d.separation
    return {"scenario": mission.scenario.name, "fires": len(mission.legs), "uavs": n,
            "time_s": wall, "cpu_s": cpu, "jobs": jobs,
            "conflicts": s.conflicts, "min": s.min, "required": s.required,
            "bound": s.bound, "hopped": sum(f.hop for f in d.flights),
            "delayed": sum(f.delay > 0 for f in d.flights),
            "max_delay_s": max(f.delay for f in d.flights),
            "scp_windows": sum(f.scp for f in d.flights),
            "over_limits": sum(not f.limits.ok for f in d.flights),
            "own_routes": sum(f.route == "own" for f in d.flights),
            "covered_s": max(d.covered.values()),
            "steps_s": {k: round(v, 2) for k, v in d.timings.items()}}


def main(argv: list[str] | None = None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 20, 50, 100, 200])
    ap.add_argument("--ten-fires", type=int, nargs="*", default=[100],
                    help="fleet sizes to run on the ten-fire scenario (default: 100)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="joblib workers")
    ap.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="run the parallel planning on a dask.distributed scheduler")
    ap.add_argument("--refine", default="nlp", choices=("nlp", "scp", "none"))
    ap.add_argument("--json", default=None, help="also write the rows to this file")
    args = ap.parse_args(argv)
    rows = []
    todo = [(load_scenario("yan2024"), args.sizes)]
    if args.ten_fires:
        todo.append((ten_fires(), args.ten_fires))
    for sc, sizes in todo:
        t0 = time.perf_counter()
        mission = plan_mission(sc, refine=args.refine, n_jobs=args.jobs, dask=args.dask)
        print(f"{sc.name}: locator mission planned in {time.perf_counter() - t0:.1f} s "
              f"({len(mission.legs)} legs, {mission.length:.1f} {sc.units})", flush=True)
        for n in sizes:
            r = run(mission, n, args.jobs, args.dask)
            rows.append(r)
            print(f"  {n:4d} UAVs  {r['time_s']:7.1f} s (CPU {r['cpu_s']:.1f} s)  "
                  f"conflicts {r['conflicts']}  "
                  f"min {r['min']:.3f} (>= {r['required']:g})  delayed {r['delayed']}  "
                  f"SCP {r['scp_windows']}  over limits {r['over_limits']}  "
                  f"covered at {r['covered_s']:.0f} s", flush=True)
    base = next((r for r in rows if r["uavs"] == 20 and r["fires"] == 5), rows[0])
    print("\nfleet  fires  wall s  CPU s  x of 20-UAV (CPU)  conflicts  min dist  hopped  "
          "delayed  SCP windows  over limits")
    for r in rows:
        ratio = r["cpu_s"] / base["cpu_s"]
        print(f"{r['uavs']:5d}  {r['fires']:5d}  {r['time_s']:6.1f}  {r['cpu_s']:5.1f}"
              f"  {ratio:17.2f}  {r['conflicts']:9d}  {r['min']:8.3f}  {r['hopped']:6d}"
              f"  {r['delayed']:7d}  {r['scp_windows']:11d}  {r['over_limits']:11d}")
    print("CPU: this process only (the joblib workers' share is not counted; --jobs 1 "
          "counts all)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
