"""Real terrain, measured: the built-in DEM mission against OMPL BIT*, and a 3601 x 3601 tile.

    python experiments/bench_dem.py                 # both sections
    python experiments/bench_dem.py --only jacksboro --budget 1.0
    python experiments/bench_dem.py --only tile     # needs /usr/bin/time for the memory

Sections (called by experiments/benchmark.py as well):

  jacksboro  ``plan_mission(load_scenario("jacksboro"), refine="nlp")`` (PSO + IPOPT from the
             PSO seeds), wall and CPU time, then per leg: our refined length and time (PSO
             plus every refinement attempt) beside OMPL BIT* with ``--budget`` seconds
             (default 1) on the same leg and validity rule: a state is valid when it is inside
             the workspace and clears the endpoint-ramped margin
             (``Environment.clearance_of >= 0``), motions checked every quarter grid cell.
             BIT*'s polyline is reported raw and after OMPL's ``simplifySolution``; both are
             re-checked by our dense check on the polyline.
  tile       a 3601 x 3601 one-arc-second GeoTIFF (one SRTM tile, 1 deg x 1 deg) made in a
             temporary folder by mirror-tiling the Jacksboro DEM and resampling it (never
             committed), and a 5-fire scenario with legs of 19-32 km on it: ``fireswarm
             mission --refine nlp --no-figures --no-dispatch`` in a fresh process under
             ``/usr/bin/time -v`` (wall and CPU time, peak memory; targets 30 s and 2 GiB).

Figures are wall-clock on this (shared) machine; nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import swarm
from trajopt import check_samples

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent


# --------------------------------------------------------------------------------------------
# OMPL BIT* on one leg


def bitstar(env, a, b, budget: float = 1.0, spacing: float | None = None, seed: int = 0):
    """BIT* (OMPL) for ``budget`` s on leg a -> b under our validity rule.

    Returns ``(raw_length, simplified_length, time_s)``; lengths are NaN when BIT* found no
    exact solution or its polyline fails our dense check."""
    import importlib.util

    from ompl import util as ou

    ou.RNG.setSeed(seed)
    a, b = np.asarray(a, float), np.asarray(b, float)
    spacing = spacing or getattr(env.terrain, "check_spacing", 0.05)
    spec = importlib.util.spec_from_file_location(
        "benchmark", Path(__file__).with_name("benchmark.py"))
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)  # its OMPL setup: one validity rule for both benchmarks
    ss = bench.ompl_setup(env, a, b, "BITstar", spacing)
    t0 = time.perf_counter()
    ss.solve(budget)
    t = time.perf_counter() - t0
    if not ss.haveExactSolutionPath():
        return float("nan"), float("nan"), t

    def length() -> float:
        pts = np.array([[s[k] for k in range(3)] for s in ss.getSolutionPath().getStates()])
        dense = np.vstack([np.linspace(p, q, max(2, int(np.ceil(np.linalg.norm(q - p)
                                                                 / spacing)) + 1))
                           for p, q in zip(pts[:-1], pts[1:])])
        if not check_samples(env, dense, a, b).feasible:
            return float("nan")
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    raw = length()
    ss.simplifySolution()
    return raw, length(), t


def bench_jacksboro(budget: float = 1.0, report=print) -> dict:
    from swarm.mission import plan_mission

    t0 = time.perf_counter()
    sc = swarm.load_scenario("jacksboro")
    t_load = time.perf_counter() - t0
    plan_mission(sc, seed=0, refine="nlp")  # warm: numba kernels, CasADi graphs
    t0, c0 = time.perf_counter(), time.process_time()
    m = plan_mission(sc, seed=0, refine="nlp")
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    report(f"\n== jacksboro: {len(m.legs)} legs, clearance {sc.planner.clearance:g} m, DEM cell "
           f"{sc.terrain.cell:.1f} m ==")
    report(f"load {t_load:.2f} s; plan_mission(refine='nlp') {wall:.2f} s wall, {cpu:.2f} s CPU "
           f"(second run; target 5 s); all clear: {m.feasible}")
    report(f"{'leg':<14}{'straight m':>11}{'ours m':>11}{'ours s':>8}{'BIT* m':>11}"
           f"{'BIT*+simp m':>12}{'BIT* s':>8}{'ours/BIT*':>10}  {'won':<10}{'PSO-seeded NLP'}")
    rows = []
    for leg in m.legs:
        ours = leg.best_path.length
        t_ours = leg.pso.time_s + leg.refine_seconds
        raw, simp, t_b = bitstar(sc.environment, leg.start, leg.end, budget)
        best_b = np.nanmin([raw, simp]) if np.isfinite([raw, simp]).any() else np.nan
        pso = [r for label, r in leg.attempts if label == "pso"]
        pso_ok = bool(pso and pso[0].success and pso[0].report.feasible)
        pso_txt = (f"{'succeeded' if pso_ok else 'failed'} ({pso[0].status})" if pso
                   else "not run")
        rows.append({"leg": f"{leg.source}->{leg.target}", "straight": leg.straight,
                     "ours": ours, "ours_s": t_ours, "ours_clear": bool(leg.refined.feasible),
                     "refined_success": bool(leg.refined.success), "won": leg.refined_from,
                     "pso_seeded_success": pso_ok, "attempts": [a for a, _ in leg.attempts],
                     "bitstar": raw, "bitstar_simplified": simp, "bitstar_s": t_b})
        report(f"{leg.source + '->' + leg.target:<14}{leg.straight:>11.1f}{ours:>11.1f}"
               f"{t_ours:>8.2f}{raw:>11.1f}{simp:>12.1f}{t_b:>8.2f}{ours / best_b:>10.4f}  "
               f"{leg.refined_from:<10}{pso_txt}")
    report("ours = PSO + IPOPT from the PSO seeds (smooth cubic B-spline, dense-checked at a "
           "quarter cell); BIT* polylines re-checked by the same dense check; won = the start "
           "whose refinement was kept (pso = the PSO's best path)")
    return {"load_s": t_load, "wall_s": wall, "cpu_s": cpu, "feasible": m.feasible,
            "legs": rows}


# --------------------------------------------------------------------------------------------
# one SRTM-sized tile


def write_tile(path: Path, n: int = 3601) -> Path:
    """A 1 deg x 1 deg, one-arc-second (n x n) GeoTIFF with the Jacksboro ground, mirror-tiled
    over the degree and resampled bilinearly (scipy.ndimage.zoom, order 1)."""
    import rasterio
    from matplotlib.cbook import get_sample_data
    from rasterio.transform import from_origin
    from scipy.ndimage import zoom

    z = np.asarray(get_sample_data("jacksboro_fault_dem.npz")["elevation"], np.float32)
    need = 1201  # 3" cells in a degree
    reps = (int(np.ceil(need / z.shape[0])) + 1, int(np.ceil(need / z.shape[1])) + 1)
    tile = np.block([[z[:: 1 if i % 2 == 0 else -1, :: 1 if j % 2 == 0 else -1]
                      for j in range(reps[1])] for i in range(reps[0])])[:need, :need]
    big = zoom(tile, n / need, order=1).astype(np.float32)[:n, :n]
    west, north = -85.0 - 0.5 / 3600, 37.0 + 0.5 / 3600  # an SRTM tile N36W085
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1, dtype="float32",
                       crs="EPSG:4326", transform=from_origin(west, north, 1 / 3600, 1 / 3600),
                       compress="deflate", predictor=3, tiled=True) as dst:
        dst.write(big, 1)
    return path


TILE_POINTS = [("start", 36.10, -84.85), ("F1", 36.22, -84.70), ("F2", 36.45, -84.55),
               ("F3", 36.60, -84.30), ("F4", 36.75, -84.55), ("F5", 36.55, -84.80)]


def tile_scenario(folder: Path, dem: Path) -> Path:
    lines = ['name = "srtm-tile"', 'units = "m"', "", "[terrain]", 'kind = "geotiff"',
             f'file = "{dem.name}"', "", "[planner]", "clearance = 40.0",
             'preset = "constriction"', ""]
    for name, la, lo in TILE_POINTS:
        if name == "start":
            lines += ["[start]", f"latlon = [{la}, {lo}]", "agl = 0.0", ""]
        else:
            lines += ["[[fires]]", f'name = "{name}"', f"latlon = [{la}, {lo}]", "agl = 40.0",
                      "area = 50000.0", "severity = 2.0", ""]
    p = folder / "tile.toml"
    p.write_text("\n".join(lines))
    return p


def bench_tile(report=print) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        dem = write_tile(tmp / "N36W085.tif")
        t_make = time.perf_counter() - t0
        scen = tile_scenario(tmp, dem)
        out = tmp / "out"
        # the members' dispatch (issue 11, experiments/bench_swarm.py) is not part of this
        # target: the locator's mission, loaded, assessed, planned and refined, written out
        cmd = [sys.executable, "-m", "swarm.cli", "mission", "--scenario", str(scen), "--out",
               str(out), "--refine", "nlp", "--no-figures", "--no-dispatch"]
        timed = ["/usr/bin/time", "-v", *cmd] if Path("/usr/bin/time").exists() else cmd
        t0 = time.perf_counter()
        r = subprocess.run(timed, capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - t0
        rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", r.stderr)
        peak = int(rss.group(1)) / 1024 ** 2 if rss else float("nan")
        cpu = sum(float(m) for m in re.findall(r"(?:User|System) time \(seconds\): ([\d.]+)",
                                                 r.stderr)) or float("nan")
        mission = json.loads((out / "mission.json").read_text()) if r.returncode == 0 else {}
        size = (out / "mission.json").stat().st_size / 1e6 if mission else float("nan")
    report(f"\n== one SRTM tile: 3601 x 3601 cells (1\"), made in {t_make:.1f} s ==")
    report(" ".join(["$", "fireswarm", *cmd[3:]]))
    report(f"exit {r.returncode}; {wall:.1f} s wall (target 30 s), {cpu:.1f} s CPU (user + "
           f"system), peak memory {peak:.2f} GiB (target 2 GiB); mission.json {size:.2f} MB")
    if mission:
        for leg in mission["legs"]:
            ref = leg.get("refined", {})
            pso_ok = str(ref.get("start", "")).split("/")[0] == "pso" and ref.get("success")
            report(f"  {leg['source']}->{leg['target']}: straight {leg['straight']:.0f} m, "
                   f"PSO {leg['pso']['length']:.0f} m, refined {ref.get('length', 0):.0f} m "
                   f"({ref.get('status')}), clear {ref.get('feasible')}, won: "
                   f"{ref.get('start')} ({len(ref.get('attempts') or [])} start(s) refined; "
                   f"the PSO-seeded NLP {'succeeded' if pso_ok else 'failed'})")
        report(f"  planning {mission['time_s']:.1f} s of it; all clear: {mission['feasible']}")
    else:
        report(r.stderr[-2000:])
    return {"exit": r.returncode, "wall_s": wall, "cpu_s": cpu, "peak_gib": peak,
            "mission_mb": size,
            "planning_s": mission.get("time_s"), "feasible": mission.get("feasible")}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="jacksboro,tile")
    ap.add_argument("--budget", type=float, default=1.0, help="BIT* seconds per leg")
    args = ap.parse_args(argv)
    out = {}
    only = args.only.split(",")
    if "jacksboro" in only:
        out["jacksboro"] = bench_jacksboro(args.budget)
    if "tile" in only:
        out["tile"] = bench_tile()
    return out


if __name__ == "__main__":
    main()
