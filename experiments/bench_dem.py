"""Real terrain, measured: DEM missions against OMPL BIT*, before and after the posts rule,
random legs on ridges and valleys, and a 3601 x 3601 tile.

    python experiments/bench_dem.py                       # jacksboro, coarse, random, tile
    python experiments/bench_dem.py --only jacksboro --budget 1.0
    python experiments/bench_dem.py --only random --legs 24
    python experiments/bench_dem.py --only tile           # needs /usr/bin/time for the memory

Sections (called by experiments/benchmark.py as well):

  jacksboro  the built-in DEM mission (``plan_mission(load_scenario("jacksboro"),
             refine="nlp")``, PSO + IPOPT): planning time (second run in a process), then
             per leg the length *before* the posts rule (the DEM warped bilinearly into the
             local frame and fitted with an interpolating bicubic spline, the check proving
             against that copy: :func:`legacy_terrain`) and how far that path dips under the
             posts' envelope, the length *after* (planned on the upper spline, proven
             against the posts), and OMPL BIT* with ``--budget`` seconds (default 1) on the
             same leg and the same envelope: a state is valid when it is inside the
             workspace and clears the endpoint-ramped margin above the posts
             (``Environment.checked_slack >= 0``), motions checked every quarter grid cell;
             BIT*'s polyline raw and after OMPL's ``simplifySolution``, both re-checked by
             our check of the polyline.
  coarse     the same on the Jacksboro tile decimated to every third post (~270 m cells).
  random     ``--legs`` legs (default 24) between points drawn on ridges and in valleys of
             the Jacksboro tile (topographic position: the ground 40 m above or below its
             mean within 600 m), 3.8-14 km apart, clearance drawn in 40-60 m, each planned
             as a one-fire mission, against BIT* on the same leg and envelope.
  tile       a 3601 x 3601 one-arc-second GeoTIFF (one SRTM tile, 1 deg x 1 deg) made in a
             temporary folder by mirror-tiling the Jacksboro DEM and resampling it (never
             committed), and a 5-fire scenario with legs of 19-32 km on it: ``fireswarm
             mission --refine nlp --no-figures --no-dispatch`` in a fresh process under
             ``/usr/bin/time -v`` (wall and CPU time, peak memory; targets 30 s and 2 GiB).

Figures are wall-clock on this (shared) machine; nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import swarm
from trajopt.feasibility.route import check_polyline

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
JACKSBORO = ROOT / "swarm" / "data" / "jacksboro.toml"


# --------------------------------------------------------------------------------------------
# OMPL BIT* on one leg


def bitstar(env, a, b, budget: float = 1.0, spacing: float | None = None, seed: int = 0):
    """BIT* (OMPL) for ``budget`` s on leg a -> b under our validity rule (the envelope the
    check proves against).

    Returns ``(raw_length, simplified_length, time_s)``; lengths are NaN when BIT* found no
    exact solution or its polyline fails our check
    (:func:`trajopt.feasibility.route.check_polyline`, the export's: proven between its check
    points, on a DEM against the posts)."""
    import importlib.util

    from ompl import util as ou

    ou.RNG.setSeed(seed)
    a, b = np.asarray(a, float), np.asarray(b, float)
    spacing = spacing or getattr(env.terrain, "check_spacing", 0.05)
    spec = importlib.util.spec_from_file_location(
        "benchmark", Path(__file__).with_name("benchmark.py"))
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)  # its OMPL setup: one validity rule for both benchmarks
    ss = bench.ompl_setup(env, a, b, "BITstar", spacing, proven=True)
    t0 = time.perf_counter()
    ss.solve(budget)
    t = time.perf_counter() - t0
    if not ss.haveExactSolutionPath():
        return float("nan"), float("nan"), t

    def length() -> float:
        pts = np.array([[s[k] for k in range(3)] for s in ss.getSolutionPath().getStates()])
        # our check of its straight segments, proven between the check points (on a DEM
        # against the posts under every gap): BIT* checks its motions at `spacing` only
        if not check_polyline(env, pts, a, b)[0].feasible:
            return float("nan")
        return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())

    raw = length()
    ss.simplifySolution()
    return raw, length(), t


# --------------------------------------------------------------------------------------------
# the rule before issue 18, for the "before" column


def legacy_terrain(terrain):
    """The terrain as the pipeline read a georeferenced DEM before the posts rule: the
    raster warped into the local frame by ``rasterio.warp.reproject`` (bilinear) on the same
    grid, holes filled from the nearest cell, an interpolating bicubic spline
    (``Heightmap(x, y, z)``, its own envelope: the check proved against this copy)."""
    import rasterio
    from rasterio.crs import CRS
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, reproject
    from scipy.ndimage import distance_transform_edt

    from trajopt import Heightmap

    src_ref = terrain.source
    xs, ys, cell = terrain.x, terrain.y, float(src_ref["cell"])
    dst_tr = Affine(cell, 0.0, xs[0] - cell / 2, 0.0, -cell, ys[-1] + cell / 2)
    with rasterio.open(src_ref["file"]) as src:
        z = src.read(int(src_ref.get("band", 1)), masked=True).astype(float).filled(np.nan)
        out = np.full((len(ys), len(xs)), np.nan)
        reproject(z, out, src_transform=src.transform, src_crs=src.crs, src_nodata=np.nan,
                  dst_transform=dst_tr, dst_crs=CRS.from_proj4(terrain.frame.crs),
                  dst_nodata=np.nan, resampling=Resampling.bilinear)
    hole = ~np.isfinite(out)
    if hole.any():
        out = out[tuple(distance_transform_edt(hole, return_distances=False,
                                               return_indices=True))]
    return Heightmap(xs, ys, out[::-1] - terrain.frame.origin[2], frame=terrain.frame)


def legacy_scenario(sc, agl: list[float] | None):
    """``sc`` on :func:`legacy_terrain`, its start and fires ``agl`` metres above it again
    (as that pipeline placed them), or with ``agl=None`` where ``sc`` has them (the same
    legs; a point under the legacy surface is put on it)."""
    from trajopt import Environment

    t = legacy_terrain(sc.terrain)
    env = sc.environment
    pts = [sc.start, *(f.position for f in sc.fires)]
    if agl is None:
        z = [max(float(p[2]), float(t.height(p[0], p[1]))) for p in pts]
    else:
        z = [float(t.height(p[0], p[1])) + h for p, h in zip(pts, agl)]
    fires = tuple(dataclasses.replace(f, position=(f.position[0], f.position[1], zf))
                  for f, zf in zip(sc.fires, z[1:]))
    return dataclasses.replace(sc, environment=Environment(t, env.workspace, env.clearance,
                                                           env.ramp),
                               start=(sc.start[0], sc.start[1], z[0]), fires=fires)


def below_posts(sc_posts, leg) -> float:
    """The least height of ``leg``'s flown path above the posts' envelope of ``sc_posts``,
    beyond the clearance ramp of its endpoints (dense samples at a quarter cell)."""
    env = sc_posts.environment
    p = leg.best_path.dense(sc_posts.terrain.check_spacing)
    d = env.margin_model.distance(p, p[0], p[-1])
    far = d >= env.ramp_length(p[0], p[-1])
    g = env.checked_terrain.height(p[far, 0], p[far, 1])
    return float((p[far, 2] - g).min()) if far.any() else float("nan")


# --------------------------------------------------------------------------------------------
# scenarios


def _toml(path: Path):
    import tomllib

    return tomllib.loads(Path(path).read_text())


def _agl(d) -> list[float]:
    return [float(d["start"].get("agl", 0.0)), *(float(f.get("agl", 0.0)) for f in d["fires"])]


def write_scenario(folder: Path, dem: Path, points, clearance: float = 40.0,
                   name: str = "dem") -> Path:
    """A DEM scenario: ``points`` = [(name, lat, lon, agl), ...], the first the start."""
    lines = [f'name = "{name}"', 'units = "m"', "", "[terrain]", 'kind = "geotiff"',
             f'file = "{Path(dem).resolve()}"', "", "[planner]", f"clearance = {clearance}",
             'preset = "constriction"', ""]
    for i, (nm, la, lo, agl) in enumerate(points):
        if i == 0:
            lines += ["[start]", f"latlon = [{la}, {lo}]", f"agl = {agl}", ""]
        else:
            lines += ["[[fires]]", f'name = "{nm}"', f"latlon = [{la}, {lo}]", f"agl = {agl}",
                      "area = 50000.0", "severity = 2.0", ""]
    p = Path(folder) / f"{name}.toml"
    p.write_text("\n".join(lines))
    return p


def decimated_dem(src: Path, dst: Path, k: int = 3) -> Path:
    """``src`` with every ``k``-th post (the same posts; cells ``k`` times as large)."""
    import rasterio

    with rasterio.open(src) as s:
        z = s.read(1)[::k, ::k]
        tr, prof = s.transform, s.profile
    # post (r, c) of the new grid is post (k r, k c) of the old: its centre stays put
    from rasterio.transform import Affine

    t2 = Affine(tr.a * k, 0.0, tr.c + tr.a * (0.5 - k / 2), 0.0, tr.e * k,
                tr.f + tr.e * (0.5 - k / 2))
    prof.update(width=z.shape[1], height=z.shape[0], transform=t2)
    with rasterio.open(dst, "w", **prof) as d:
        d.write(z, 1)
    return dst


def random_points(sc, n: int, seed: int = 0, lo_m: float = 3800.0, hi_m: float = 14000.0):
    """``n`` pairs of points (lat, lon) on ridges and in valleys of ``sc``'s DEM (the ground
    at least 40 m above / below its mean within 600 m), ``lo_m``-``hi_m`` apart, with a
    clearance in 40-60 m each: ``[(a, b, clearance, kinds), ...]``."""
    from scipy.ndimage import uniform_filter

    t = sc.terrain
    z = t.heights
    k = max(1, int(round(600.0 / t.cell)))
    tpi = z - uniform_filter(z, size=2 * k + 1, mode="nearest")
    m = 4 * k  # away from the grid's edge
    inner = np.zeros(z.shape, bool)
    inner[m:-m, m:-m] = True
    ridge = np.argwhere((tpi > 40.0) & inner)
    valley = np.argwhere((tpi < -40.0) & inner)
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        kinds = rng.choice(["ridge", "valley"], 2)
        pick = [ridge if kk == "ridge" else valley for kk in kinds]
        (ja, ia), (jb, ib) = (p[rng.integers(len(p))] for p in pick)
        xa, ya, xb, yb = t.x[ia], t.y[ja], t.x[ib], t.y[jb]
        d = math.hypot(xb - xa, yb - ya)
        if not lo_m <= d <= hi_m:
            continue
        ll = sc.frame.to_latlon(np.array([[xa, ya, 0.0], [xb, yb, 0.0]]))
        out.append(((float(ll[0, 0]), float(ll[0, 1])), (float(ll[1, 0]), float(ll[1, 1])),
                    float(round(rng.uniform(40.0, 60.0), 1)), tuple(map(str, kinds))))
    return out


# --------------------------------------------------------------------------------------------
# the sections


def _plan(sc, warm: bool = True):
    from swarm.strategy.mission import plan_mission

    if warm:
        plan_mission(sc, seed=0, refine="nlp")  # numba kernels, CasADi graphs
    t0, c0 = time.perf_counter(), time.process_time()
    m = plan_mission(sc, seed=0, refine="nlp")
    return m, time.perf_counter() - t0, time.process_time() - c0


def _leg_row(sc, leg, before_leg, budget: float, same_leg=None) -> dict:
    from swarm.planning.legs import planning_environment

    ours = leg.best_path.length
    raw, simp, t_b = bitstar(planning_environment(sc), leg.start, leg.end, budget)
    best_b = np.nanmin([raw, simp]) if np.isfinite([raw, simp]).any() else np.nan
    r = leg.refined
    return {"leg": f"{leg.source}->{leg.target}", "straight": leg.straight,
            "before": before_leg.best_path.length if before_leg is not None else np.nan,
            "before_above_posts": below_posts(sc, before_leg) if before_leg is not None
            else np.nan,
            "before_same": same_leg.best_path.length if same_leg is not None else np.nan,
            "ours": ours, "ours_s": leg.pso.time_s + leg.refine_seconds,
            "above_posts": below_posts(sc, leg), "clear": bool(leg.flown == "refined"
                                                               or leg.pso.report.feasible),
            "status": str(r.status), "won": leg.refined_from,
            "attempts": [(a, str(x.status)) for a, x in leg.attempts],
            "bitstar": raw, "bitstar_simplified": simp, "bitstar_s": t_b,
            "ratio": ours / best_b if np.isfinite(best_b) else np.nan}


def _table(rows, report, clearance_col: bool = False) -> None:
    report(f"{'leg':<16}{'straight':>9}{'before':>9}{'b>posts':>8}{'before@':>9}{'after':>9}"
           f"{'>posts':>7}{'s':>6}{'BIT*':>9}{'BIT*+s':>9}{'after/BIT*':>11}  status (won)")
    for r in rows:
        report(f"{r['leg']:<16}{r['straight']:>9.1f}{r['before']:>9.1f}"
               f"{r['before_above_posts']:>8.1f}{r['before_same']:>9.1f}{r['ours']:>9.1f}"
               f"{r['above_posts']:>7.1f}"
               f"{r['ours_s']:>6.2f}{r['bitstar']:>9.1f}{r['bitstar_simplified']:>9.1f}"
               f"{r['ratio']:>11.4f}  {r['status']} ({r['won']})"
               + (f"  c={r['clearance']:g}" if clearance_col else ""))


def bench_dem(toml: Path, budget: float = 1.0, report=print, title: str = "") -> dict:
    """One DEM scenario, before and after the posts rule, against BIT*."""
    d = _toml(toml)
    t0 = time.perf_counter()
    sc = swarm.load_scenario(toml)
    t_load = time.perf_counter() - t0
    m, wall, cpu = _plan(sc)
    old = legacy_scenario(sc, _agl(d))
    mb, wall_b, cpu_b = _plan(old)
    ms, _, _ = _plan(legacy_scenario(sc, None), warm=False)
    report(f"\n== {title or sc.name}: {len(m.legs)} legs, clearance {sc.planner.clearance:g} m, "
           f"grid cell {sc.terrain.cell:.1f} m, {sc.terrain.knots} knot cells per cell ==")
    report(f"load {t_load:.2f} s; plan_mission(refine='nlp') {wall:.2f} s wall, {cpu:.2f} s CPU "
           f"(second run; target 5 s), all clear: {m.feasible}; before the posts rule "
           f"{wall_b:.2f} s wall, {cpu_b:.2f} s CPU")
    rows = [_leg_row(sc, leg, lb, budget, ls) for leg, lb, ls in zip(m.legs, mb.legs, ms.legs)]
    _table(rows, report)
    report(LEGEND)
    return {"load_s": t_load, "wall_s": wall, "cpu_s": cpu, "before_wall_s": wall_b,
            "before_cpu_s": cpu_b, "feasible": m.feasible, "legs": rows}


LEGEND = ("before = the old rule (bilinear warp + interpolating spline, proven against that "
          "copy; its points agl above that copy); b>posts / >posts = least height of the flown "
          "path above the 4-post maximum beyond the endpoint ramps (planned at the clearance + "
          "1 m tracking margin); before@ = the old rule on the same legs as after (what the "
          "posts rule costs); after = PSO + IPOPT on the upper spline, proven against the "
          "posts, points agl above the posts; BIT* on the same leg and envelope as after, "
          "re-checked by our check")


def bench_jacksboro(budget: float = 1.0, report=print) -> dict:
    return bench_dem(JACKSBORO, budget, report, "jacksboro (3 arc-seconds, built-in fires)")


def bench_coarse(budget: float = 1.0, report=print) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        dem = decimated_dem(JACKSBORO.with_suffix(".tif"), tmp / "jacksboro270.tif", 3)
        d = _toml(JACKSBORO)
        pts = [("start", *d["start"]["latlon"], d["start"].get("agl", 0.0))]
        pts += [(f["name"], *f["latlon"], f.get("agl", 0.0)) for f in d["fires"]]
        toml = write_scenario(tmp, dem, pts, d["planner"]["clearance"], "jacksboro270")
        return bench_dem(toml, budget, report, "jacksboro decimated to every third post "
                         "(~270 m cells)")


def bench_random(n: int = 24, budget: float = 1.0, report=print, seed: int = 0) -> dict:
    from swarm.strategy.mission import plan_mission

    sc0 = swarm.load_scenario("jacksboro")
    pairs = random_points(sc0, n, seed)
    report(f"\n== {n} random legs on the Jacksboro tile (ridges and valleys, 3.8-14 km, "
           "clearance 40-60 m) ==")
    rows = []
    t_plan = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, (a, b, c, kinds) in enumerate(pairs):
            toml = write_scenario(Path(tmp), JACKSBORO.with_suffix(".tif"),
                                  [("start", *a, 40.0), ("B", *b, 40.0)], c, f"leg{i}")
            sc = swarm.load_scenario(toml)
            t0 = time.process_time()
            m = plan_mission(sc, seed=i, refine="nlp")
            t_plan.append(time.process_time() - t0)
            mb = plan_mission(legacy_scenario(sc, [40.0, 40.0]), seed=i, refine="nlp")
            ms = plan_mission(legacy_scenario(sc, None), seed=i, refine="nlp")
            row = _leg_row(sc, m.legs[0], mb.legs[0], budget, ms.legs[0])
            row.update(leg=f"{i:02d} {kinds[0][0]}->{kinds[1][0]}", clearance=c)
            rows.append(row)
    _table(rows, report, clearance_col=True)
    ratio = np.array([r["ratio"] for r in rows])
    worse = int(np.sum(ratio > 1.0))
    dcf = sum(r["status"] == "Dense_Check_Failed" for r in rows)
    report(LEGEND)
    report(f"after/BIT*: median {np.nanmedian(ratio):.4f}, max {np.nanmax(ratio):.4f}; "
           f"{worse} of {len(rows)} legs longer than BIT*; {dcf} ended Dense_Check_Failed; "
           f"planning {np.median(t_plan):.2f} s CPU median per leg (r = ridge, v = valley)")
    return {"legs": rows, "worse_than_bitstar": worse, "dense_check_failed": dcf}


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
    ap.add_argument("--only", default="jacksboro,coarse,random,tile")
    ap.add_argument("--budget", type=float, default=1.0, help="BIT* seconds per leg")
    ap.add_argument("--legs", type=int, default=24, help="random legs (section random)")
    args = ap.parse_args(argv)
    out = {}
    only = args.only.split(",")
    if "jacksboro" in only:
        out["jacksboro"] = bench_jacksboro(args.budget)
    if "coarse" in only:
        out["coarse"] = bench_coarse(args.budget)
    if "random" in only:
        out["random"] = bench_random(args.legs, args.budget)
    if "tile" in only:
        out["tile"] = bench_tile()
    return out


if __name__ == "__main__":
    main()
