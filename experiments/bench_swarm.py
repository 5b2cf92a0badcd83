"""How the dispatch scales with the fleet, measured in one run: issue 19's table.

* yan2024 (5 fires): the locator's mission (NLP) planned once, then the dispatch alone
  (shared routes, assignment, stations, member flights, the reservation table, the
  independent check) for each fleet size (default 20 and 200) on joblib (``--jobs``);
* a generated wide scenario (:func:`wide_world`: 600 x 600 units, 50 fires, four bases):
  the locator's mission planned once, then the dispatch for each fleet size (default 50,
  250 and 1000) on a dask cluster: ``--dask ADDRESS``, or by default two ``dask worker``
  processes and a ``dask scheduler`` started on the loopback interface
  (:func:`swarm.runtime.cluster.local_cluster`); time per UAV against fleet size;
* the built-in ``fireswarm mission --scenario jacksboro --no-figures`` (the whole
  command, dispatch included, a fresh process), wall time.

Every row is judged as the tests judge it: ``conflicts`` by the independent separation
check (:func:`swarm.fleet.deconflict.separation_check`), ``breaches`` the members whose flown
track (finite differences at 0.01 s) or any timed piece of it (:meth:`Trajectory.check`)
exceeds the vehicle's limits, or whose flown track the dense terrain check
(:func:`trajopt.check_samples`, against the DEM's posts on a DEM) does not pass. The
table ends with the issue's targets and whether each is met, then the time per UAV
against the fleet size.

    OMP_NUM_THREADS=1 python experiments/bench_swarm.py
    python experiments/bench_swarm.py --sizes 20 --wide-sizes 50 --no-jacksboro   # quick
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
from trajopt.refinement.registry import METHODS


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


#: Issue 19's targets: the dispatch's wall time (s) per (scenario kind, fleet size), and the
#: whole jacksboro command's.
TARGETS = {("yan2024", 20): 2.0, ("yan2024", 200): 60.0, ("wide", 1000): 600.0}
JACKSBORO_TARGET = 10.0


def breaches(d: Any, scenario: Any) -> list[str]:
    """The members whose flight breaks a guarantee other than separation: the flown track's
    limits (finite differences at 0.01 s, ``Flight.limits``), every timed piece's
    (:meth:`Trajectory.check`, in the scenario's wind) and the dense terrain check of the
    flown track sampled every 0.05 s (with the planning clearance, pad to station)."""
    from swarm.planning.legs import planning_environment
    from trajopt import check_samples

    env = planning_environment(scenario)
    veh, air = scenario.vehicle, scenario.in_wind
    out = []
    for f in d.flights:
        bad = [] if f.limits.ok else list(f.limits.violations)
        bad += [v for _, tr in f.track.pieces for v in tr.check(veh, **air).violations]
        _, p = f.samples(0.05)
        rep = check_samples(env, p, np.asarray(f.pad), np.asarray(f.station))
        if not rep.feasible:
            bad.append(f"terrain: {rep.summary()}")
        if bad:
            out.append(f"uav{f.uav}: {'; '.join(bad)}")
    return out


def run(mission: Any, n: int, jobs: int, dask: str | None, kind: str) -> dict:
    m = replace(mission, uavs=n, table=fire_table(mission.scenario, n))
    t0, c0 = time.perf_counter(), time.process_time()
    d = dispatch(m, n_jobs=jobs, dask=dask)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    s = d.separation
    bad = breaches(d, mission.scenario)
    return {"scenario": mission.scenario.name, "kind": kind, "fires": len(mission.legs),
            "uavs": n, "breaches": len(bad), "breach_list": bad[:10],
            "target_s": TARGETS.get((kind, n)),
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
            f"{r['delayed']:7d}  {r['max_delay_s']:9.1f}  {r['breaches']:8d}")


def _met(r: dict) -> str:
    ok = r["conflicts"] == 0 and r["breaches"] == 0
    if r.get("target_s") is None:
        return "yes" if ok else "NO"
    return "yes" if ok and r["time_s"] <= r["target_s"] else "NO"


def target_table(rows: list[dict], jb: dict | None) -> str:
    """Issue 19's table: fleet, fires, conflicts, breaches, dispatch seconds, target, met."""
    lines = ["| fleet | fires | scenario | where | conflicts | breaches | dispatch s | "
             "target | met? |", "|---:|---:|---|---|---:|---:|---:|---|---|"]
    for r in rows:
        t = r.get("target_s")
        target = "0 conflicts, 0 breaches" + (f", <= {t:g} s" if t is not None else "")
        lines.append(f"| {r['uavs']} | {r['fires']} | {r['scenario']} | {r['where']} | "
                     f"{r['conflicts']} | {r['breaches']} | {r['time_s']:.1f} | {target} | "
                     f"{_met(r)} |")
    if jb is not None:
        ok = jb["conflicts"] == 0 and not jb["over_limits"] and \
            jb["wall_s"] <= JACKSBORO_TARGET
        lines.append(f"| {jb['uavs']} | {jb['fires']} | jacksboro (whole command) | "
                     f"process | {jb['conflicts']} | {len(jb['over_limits'])} | "
                     f"{jb['wall_s']:.1f} (dispatch {jb['dispatch_s']:.1f}) | 0 conflicts, "
                     f"<= {JACKSBORO_TARGET:g} s | {'yes' if ok else 'NO'} |")
    return "\n".join(lines)


def per_uav_line(rows: list[dict]) -> str:
    """Time per UAV against the fleet size, per scenario."""
    out = []
    for sc in dict.fromkeys(r["scenario"] for r in rows):
        pts = [f"{r['uavs']}: {1e3 * r['per_uav_s']:.0f} ms" for r in rows
               if r["scenario"] == sc]
        out.append(f"time per UAV against fleet size, {sc}: " + ", ".join(pts))
    return "\n".join(out)


def jacksboro(out: Path) -> dict:
    """``fireswarm mission --scenario jacksboro --no-figures`` in a fresh process."""
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "swarm.cli", "-q", "mission", "--scenario",
                    "jacksboro", "--no-figures", "--out", str(out)], check=False)
    wall = time.perf_counter() - t0
    j = json.loads((out / "mission.json").read_text())
    return {"wall_s": wall, "uavs": j["dispatch_summary"]["uavs"],
            "fires": len(j["locator"]["arrive"]),
            "planning_s": j["time_s"], "conflicts": j["separation"]["conflicts"],
            "min": j["separation"]["min"], "over_limits": j["dispatch_summary"]["over_limits"],
            "grounded": len(j["dispatch_summary"]["grounded"]),
            "dispatch_s": j["dispatch_summary"]["timings_s"]["total"]}


def _mission(sc: Any, refine: str, cache: str | None, **kw: Any) -> Any:
    """The locator's mission of ``sc`` (:func:`plan_mission`), or the one planned before and
    kept in the folder ``cache`` (a pickle per scenario, refinement and fleet size): the
    dispatch rows are measured either way; the locator's 50-fire mission alone takes 5-17
    minutes on a loaded 2-core machine."""
    import pickle

    path = Path(cache) / f"{sc.name}-{refine}-{sc.fleet.size}.pkl" if cache else None
    if path is not None and path.exists():
        with path.open("rb") as f:
            return pickle.load(f)
    mission = plan_mission(sc, refine=refine, **kw)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            pickle.dump(mission, f)
    return mission


def main(argv: list[str] | None = None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="*", default=[20, 200],
                    help="fleet sizes on yan2024 (default: 20 200)")
    ap.add_argument("--wide-sizes", type=int, nargs="*", default=[50, 250, 1000],
                    help="fleet sizes on the wide 50-fire scenario (default: 50 250 1000)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="joblib workers")
    ap.add_argument("--dask", default=None, metavar="ADDRESS",
                    help="the wide scenario's dask scheduler (default: start one and two "
                    "workers on 127.0.0.1)")
    ap.add_argument("--workers", type=int, default=2, help="dask workers to start")
    ap.add_argument("--refine", default="nlp", choices=(*METHODS, "none"))
    ap.add_argument("--no-jacksboro", action="store_true", help="skip the jacksboro command")
    ap.add_argument("--json", default=None, help="also write the rows to this file")
    ap.add_argument("--cache", default=None, metavar="DIR",
                    help="keep the locators' planned missions in DIR and reuse them")
    args = ap.parse_args(argv)
    rows = []
    head = ("fleet  fires  scenario    where       wall s   CPU s  ms/UAV  conflicts  min dist"
            "  grounded  lifted  delayed  max delay  breaches")
    if args.sizes:
        sc = load_scenario("yan2024")
        t0 = time.perf_counter()
        mission = _mission(sc, args.refine, args.cache, n_jobs=args.jobs)
        print(f"{sc.name}: locator mission planned in {time.perf_counter() - t0:.1f} s",
              flush=True)
        for n in args.sizes:
            rows.append(run(mission, n, args.jobs, None, "yan2024"))
            print(_row(rows[-1]), flush=True)
    if args.wide_sizes:
        from swarm.runtime.cluster import local_cluster

        with contextlib.ExitStack() as stack:
            address = args.dask or stack.enter_context(local_cluster(args.workers))
            sc = load_scenario(wide_world(0, uavs=max(args.wide_sizes)))
            t0 = time.perf_counter()
            mission = _mission(sc, args.refine, args.cache, dask=address)
            print(f"{sc.name}: locator mission ({len(sc.fires)} fires) planned in "
                  f"{time.perf_counter() - t0:.1f} s, {mission.duration:.0f} s of flight "
                  f"and assessment", flush=True)
            for n in args.wide_sizes:
                rows.append(run(mission, n, args.jobs, address, "wide"))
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
    print("\n" + target_table(rows, jb))
    print(per_uav_line(rows))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "jacksboro": jb}, f, indent=1)
    return rows


if __name__ == "__main__":
    main()
