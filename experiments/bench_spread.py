"""The spread engines measured: against Rothermel and Anderson, against each other, and
how long an advance takes on a 100 x 100 grid and on the Jacksboro DEM.

    OMP_NUM_THREADS=1 python experiments/bench_spread.py                  # every section
    python experiments/bench_spread.py --only rothermel,crosscheck
    python experiments/bench_spread.py --only timing --engines pyretechnics

Sections (each engine that is installed; docs/spread.md quotes a run):

  rothermel   flat ground, uniform FM1 or GR2, a steady west wind of 5 mph midflame (the
              10-m wind of 7.10 m/s through 20 ft = 0.87 x 10 m and the unsheltered wind
              adjustment factor), moistures Scott & Burgan's D2L2: the head rate of spread
              (slope of x against the time of arrival along the ignition's row), the head
              fire-line intensity and the fire's length-to-breadth ratio, beside Rothermel
              (1972) computed by tests/rothermel_ref.py and Anderson's (1983) L/B; then the
              up- and downhill rates on a slope of 0.3 without wind, and FM4's live-fuel
              filing. The cases are the tests' (tests/test_spread.py).
  crosscheck  the same fires, engine against engine: head rate, breadth, burnt area, and the
              Jaccard index of the two burnt areas; the largest rate ForeFire's Farsite model
              computed (its own CSV log) against Rothermel; then ForeFire's head rate as its
              node spacing (``perimeter_resolution``) shrinks from 60 to 5 m.
  restart     the tests' restart case: the fire observed at 15 min, restarted from that
              perimeter or its burnt raster, against the fire run straight through (Jaccard
              index at 30 min).
  timing      a point fire advanced in steps: 100 x 100 cells of 30 m, FM1, 1 h in 10-min
              steps; and the Jacksboro DEM (swarm/data/jacksboro.tif read with rasterio,
              344 x 403 cells of 74.6 x 92.5 m), GR2, a 6 m/s wind from the south-west,
              ignited on the escarpment at fire F1 of the ``jacksboro`` scenario, 2 h in
              5-min steps: total, median and slowest advance, burnt area.
  monitor     ``fireswarm monitor``'s table (docs/monitor.md): jacksboro-spread with 20 UAVs
              (2 h, every 10 min) and a yan2024-scale case (the paper's hills and five
              fires at 10 m per unit, 20 UAVs, 30 min every 5 min), each replanned and as
              the static plan: one cycle's time, the observed fraction of the truth
              perimeter, the longest gap, the forecast Jaccard at +30 / +60 min with and
              without assimilation, separation and clearance by the independent checks.
              ``--figures DIR`` writes the jacksboro figures there.
  releases    the same 100 x 100 fire through pyretechnics 2024.11.7's API here and, with
              ``--pyretechnics-2026 PYTHON`` (an interpreter of a venv holding 2026.8.10
              and numpy 1.26), through 2026.8.10's.

Wall-clock on this shared machine; nothing here is asserted by the tests.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # the independent Rothermel reference

from rothermel_ref import FT, anderson_lb, rothermel, unsheltered_waf  # noqa: E402

from swarm.spread import (  # noqa: E402
    ENGINES,
    FUEL_MODELS,
    Landscape,
    Moisture,
    Weather,
    assess_spread,
    engine_available,
    fuel_number,
    make_model,
)

MPH = 0.44704
MIDFLAME_MPH = 5.0
SECTIONS = ("rothermel", "crosscheck", "restart", "timing", "monitor", "releases")
MONITOR_CASES = ("jacksboro-spread", "yan2024-spread")


def ten_metre_wind(fuel: str) -> float:
    depth = FUEL_MODELS[fuel_number(fuel)].depth_ft
    return MIDFLAME_MPH * MPH / (0.87 * unsheltered_waf(depth))


def flat_case(fuel: str):
    """The tests' flat cases: (landscape, weather, ignition, end time)."""
    cell, nx, ny, minutes = (20.0, 40, 20, 30.0) if fuel == "GR2" else (30.0, 40, 24, 20.0)
    x, y = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
    land = Landscape(x, y, np.zeros((ny, nx)), fuel)
    weather = Weather(ten_metre_wind(fuel), 270.0, Moisture())
    return land, weather, (x[nx // 8], y[ny // 2]), minutes * 60.0


def head_rate(fire, row: int, x0: float) -> float:
    x, toa = fire.landscape.x, fire.time_of_arrival()[row]
    ok = np.isfinite(toa) & (x > x0)
    reach = x[ok].max() - x0
    sel = ok & (x > x0 + 0.25 * reach) & (x < x0 + 0.9 * reach)
    return float(np.polyfit(toa[sel], x[sel], 1)[0])


def run_flat(engine: str, fuel: str, **options):
    land, weather, (x0, y0), end = flat_case(fuel)
    fire = make_model(land, weather, engine=engine, **options)
    fire.ignite(x0, y0)
    t0 = time.perf_counter()
    fire.advance(end)
    return fire, time.perf_counter() - t0


def section_rothermel(engines: list[str]) -> dict:
    print("## Head rate of spread, intensity and L/B against Rothermel (1972) and Anderson "
          "(1983)\n")
    limits = ", ".join(f"{f} {rothermel(f, *Moisture().as_tuple(), 0.0).wind_limit / 88:.1f}"
                       for f in ("FM1", "GR2"))
    print(f"Flat, uniform, west wind {MIDFLAME_MPH:g} mph midflame, moistures D2L2 "
          f"(1-h 6 %, 10-h 7 %, 100-h 8 %, herb 60 %, woody 90 %); Rothermel's wind limit "
          f"0.9 I_R (mph): {limits}.\n")
    print("| engine | fuel | 10-m wind m/s | head ROS m/min | Rothermel m/min | ROS error | "
          "head I kW/m | Rothermel I kW/m | S_f | L/B | Anderson L/B | L/B error | run s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    fires = {}
    for fuel in ("FM1", "GR2"):
        ref = rothermel(fuel, *Moisture().as_tuple(), MIDFLAME_MPH * 88.0)
        lb_ref = anderson_lb(MIDFLAME_MPH * MPH)
        for engine in engines:
            fire, secs = run_flat(engine, fuel)
            fires[engine, fuel] = fire
            land = fire.landscape
            rate = head_rate(fire, land.shape[0] // 2, land.x[land.shape[1] // 8])
            x0, y0, x1, y1 = fire.perimeter().bounds
            lb = (x1 - x0) / (y1 - y0)
            a = assess_spread(fire)
            print(f"| {engine} | {fuel} | {ten_metre_wind(fuel):.2f} | {rate * 60:.2f} | "
                  f"{ref.ros * FT:.2f} | {rate / ref.ros_m_s - 1:+.1%} | {a.intensity:.0f} | "
                  f"{ref.intensity_kw_m:.0f} | {a.severity:.1f} | {lb:.2f} | {lb_ref:.2f} | "
                  f"{lb / lb_ref - 1:+.1%} | {secs:.1f} |")
    print()
    section_slope(engines)
    fm4_note()
    return fires


def section_slope(engines: list[str]) -> None:
    """No wind, a slope of 0.3 rising east, FM1 (the tests' case): up- and downhill rates."""
    tan = 0.3
    ref = rothermel("FM1", *Moisture().as_tuple(), 0.0, slope=tan)
    print(f"No wind, slope {tan} (16.7 deg) rising east, FM1, 40 x 20 cells of 12 m, 30 min "
          f"(25 min for ForeFire): Rothermel's upslope rate R0 (1 + phi_s) = "
          f"{ref.ros * FT:.2f} m/min along the ground, R0 = {ref.ros0 * FT:.2f} m/min.\n")
    print("| engine | uphill m/min (along the ground) | error | downhill m/min (map) |")
    print("|---|---|---|---|")
    for engine in engines:
        x, y = (np.arange(40) + 0.5) * 12.0, (np.arange(20) + 0.5) * 12.0
        land = Landscape(x, y, 100 + tan * np.meshgrid(x, y)[0], "FM1")
        fire = make_model(land, Weather(0.0, 0.0, Moisture()), engine=engine)
        i = 13 if engine == "pyretechnics" else 20
        fire.ignite(x[i], y[10])
        fire.advance(1800.0 if engine == "pyretechnics" else 1500.0)
        up = head_rate(fire, 10, x[i]) * np.hypot(1, tan)
        toa = fire.time_of_arrival()[10]
        back = (x < x[i] - 12.0) & np.isfinite(toa)
        down = -np.polyfit(toa[back], x[back], 1)[0]
        print(f"| {engine} | {up * 60:.2f} | {up / ref.ros_m_s - 1:+.1%} | {down * 60:.2f} |")
    print()


def fm4_note() -> None:
    """Anderson's FM4 by pyretechnics' point functions against the reference, which files
    its live load as woody (as BehavePlus and ForeFire's table do)."""
    try:
        import pyretechnics.fuel_models as fm
        import pyretechnics.surface_fire as sf
    except ImportError:
        return
    out = []
    for herb, wood in ((0.60, 0.90), (0.90, 0.90)):
        m = Moisture(live_herbaceous=herb, live_woody=wood)
        moist = [m.dead_1h, m.dead_10h, m.dead_100h, 0.0, herb, wood]
        base = sf.calc_surface_fire_behavior_no_wind_no_slope(
            fm.moisturize(fm.fuel_model_table[4], moist))
        ref = rothermel("FM4", *m.as_tuple(), 0.0)
        out.append(f"live {herb:.0%}/{wood:.0%}: {base['base_spread_rate'] / (ref.ros0 * FT):.3f}")
    print("FM4 (live load herbaceous in pyretechnics, woody in the reference), no-wind rate "
          "pyretechnics / reference at herb/woody moistures " + ", ".join(out) + ".\n")


def section_restart(engines: list[str]) -> None:
    """The tests' restart case: observed at 15 min, compared at 30 min."""
    print("## Restart from an observed perimeter\n")
    print("30 x 16 cells of 30 m, GR2, 6 m/s from the west; the fire observed at 15 min, "
          "restarted from that perimeter (or its burnt raster) and advanced to 30 min, "
          "against the fire run straight through.\n")
    print("| engine | Jaccard from the perimeter | Jaccard from the burnt raster |")
    print("|---|---|---|")
    x, y = (np.arange(30) + 0.5) * 30.0, (np.arange(16) + 0.5) * 30.0
    land, weather = Landscape(x, y, np.zeros((16, 30)), "GR2"), Weather(6.0, 270.0)
    for engine in engines:
        fire = make_model(land, weather, engine=engine)
        fire.ignite(150.0, 240.0)
        fire.advance(900.0)
        straight = fire.copy()
        straight.advance(1800.0)
        out = []
        for observed in (fire.perimeter(), fire.burnt()):
            again = make_model(land, weather, engine=engine)
            again.restart(observed, 900.0)
            again.advance(1800.0)
            a, b = straight.perimeter(), again.perimeter()
            out.append(a.intersection(b).area / a.union(b).area)
        print(f"| {engine} | {out[0]:.3f} | {out[1]:.3f} |")
    print()


RELEASE_2026 = """
import sys, time, numpy as np
from pyretechnics.space_time_cube import SpaceTimeCube
import pyretechnics.eulerian_level_set as els
n, shape = 100, (7, 100, 100)
c = lambda v: SpaceTimeCube(shape, np.float32(v))
cubes = {"slope": c(0), "aspect": c(0), "fuel_model": c(1), "canopy_cover": c(0),
         "canopy_height": c(0), "canopy_base_height": c(0), "canopy_bulk_density": c(0),
         "wind_speed_10m": c(18.0), "upwind_direction": c(270.0),
         "fuel_moisture_dead_1hr": c(.06), "fuel_moisture_dead_10hr": c(.07),
         "fuel_moisture_dead_100hr": c(.08), "fuel_moisture_live_herbaceous": c(.9),
         "fuel_moisture_live_woody": c(.9), "foliar_moisture": c(.9)}
st = els.SpreadState(shape).ignite_cell((50, 25))
t0, t = time.perf_counter(), 0.0
for k in range(6):
    r = els.spread_fire_with_phi_field(cubes, st, (10.0, 30.0, 30.0), t, 10.0,
                                       surface_lw_ratio_model="rothermel")
    st, t = r["spread_state"], r["stop_time"]
m = st.get_full_matrices()
print(time.perf_counter() - t0, int(np.sum(np.asarray(m["phi"]) <= 0)))
"""


def section_releases(python_2026: str | None) -> None:
    """pyretechnics 2024.11.7 (here) against 2026.8.10 (another interpreter): the same
    100 x 100 fire through each release's own API (FM1, 18 km/h from the west, 1 h in
    10-min steps, Rothermel's L/W, the engines' defaults)."""
    import subprocess

    import pyretechnics.eulerian_level_set as els
    from pyretechnics.space_time_cube import SpaceTimeCube

    print("## pyretechnics releases\n")
    shape = (7, 100, 100)
    cube = {k: SpaceTimeCube(shape, v) for k, v in {
        "slope": 0.0, "aspect": 0.0, "fuel_model": 1, "canopy_cover": 0.0,
        "canopy_height": 0.0, "canopy_base_height": 0.0, "canopy_bulk_density": 0.0,
        "wind_speed_10m": 18.0, "upwind_direction": 270.0, "fuel_moisture_dead_1hr": .06,
        "fuel_moisture_dead_10hr": .07, "fuel_moisture_dead_100hr": .08,
        "fuel_moisture_live_herbaceous": .9, "fuel_moisture_live_woody": .9,
        "foliar_moisture": .9}.items()}
    out = {"phi": np.ones((100, 100)), "fire_type": np.zeros((100, 100), dtype="uint8"),
           **{k: np.zeros((100, 100)) for k in ("spread_rate", "spread_direction",
                                                  "fireline_intensity", "flame_length")},
           "time_of_arrival": np.full((100, 100), -1.0)}
    out["phi"][50, 25] = -1.0
    t0, t = time.perf_counter(), 0.0
    for _ in range(6):
        r = els.spread_fire_with_phi_field(cube, out, (10.0, 30.0, 30.0), t, 10.0,
                                           surface_lw_ratio_model="rothermel")
        out, t = r["output_matrices"], r["stop_time"]
    print(f"2024.11.7: {time.perf_counter() - t0:.2f} s, {int(np.sum(out['phi'] <= 0))} cells "
          f"burnt")
    if python_2026:
        r = subprocess.run([python_2026, "-c", RELEASE_2026], capture_output=True, text=True)
        if r.returncode == 0:
            secs, cells = r.stdout.split()
            print(f"2026.8.10 ({python_2026}): {float(secs):.3f} s, {cells} cells burnt")
        else:
            print(f"2026.8.10 ({python_2026}) failed: {r.stderr[-300:]}")
    print()


def section_crosscheck(engines: list[str], fires: dict) -> None:
    if not {"pyretechnics", "forefire"} <= set(engines):
        print("## Cross-check: skipped (needs both engines)\n")
        return
    print("## ForeFire against pyretechnics on the same fires\n")
    print("| fuel | head ROS m/min (pyretechnics / ForeFire) | ratio | breadth m | "
          "area m^2 | Jaccard |")
    print("|---|---|---|---|---|---|")
    for fuel in ("FM1", "GR2"):
        pr = fires.get(("pyretechnics", fuel)) or run_flat("pyretechnics", fuel)[0]
        ff = fires.get(("forefire", fuel)) or run_flat("forefire", fuel)[0]
        land = pr.landscape
        row, x0 = land.shape[0] // 2, land.x[land.shape[1] // 8]
        r_pr, r_ff = head_rate(pr, row, x0), head_rate(ff, row, x0)
        a, b = pr.perimeter(), ff.perimeter()
        breadth = [np.ptp(np.array(p.bounds)[[1, 3]]) for p in (a, b)]
        jac = a.intersection(b).area / a.union(b).area
        print(f"| {fuel} | {r_pr * 60:.2f} / {r_ff * 60:.2f} | {r_ff / r_pr:.3f} | "
              f"{breadth[0]:.0f} / {breadth[1]:.0f} | {a.area:.0f} / {b.area:.0f} | "
              f"{jac:.2f} |")
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp, "farsite.csv")
        run_flat("forefire", "FM1", parameters={"FarsiteLoggerCSVPath": str(log)})
        rates = np.genfromtxt(log, delimiter=";", names=True)["ROS"]
    ref = rothermel("FM1", *Moisture().as_tuple(), MIDFLAME_MPH * 88.0)
    print(f"\nForeFire's Farsite model, the largest rate it computed on the FM1 fire (its "
          f"CSV log): {rates.max() * 60:.3f} m/min; Rothermel {ref.ros * FT:.3f} m/min.")
    print("\nForeFire's head rate against its node spacing (FM1 case, Rothermel "
          f"{rothermel('FM1', *Moisture().as_tuple(), MIDFLAME_MPH * 88.0).ros * FT:.2f} "
          "m/min):\n")
    print("| perimeter_resolution m | head ROS m/min | error | run s |")
    print("|---|---|---|---|")
    ref = rothermel("FM1", *Moisture().as_tuple(), MIDFLAME_MPH * 88.0).ros_m_s
    for res in (60.0, 30.0, 15.0, 5.0):
        fire, secs = run_flat("forefire", "FM1", perimeter_resolution=res)
        land = fire.landscape
        r = head_rate(fire, land.shape[0] // 2, land.x[land.shape[1] // 8])
        print(f"| {res:g} | {r * 60:.2f} | {r / ref - 1:+.1%} | {secs:.1f} |")
    print()


def jacksboro_landscape(fuel: str = "GR2"):
    """The built-in DEM read with rasterio: heights south row first, cell sizes in metres at
    the tile's centre (pyproj's geodesic), and fire F1's point of the jacksboro scenario."""
    import rasterio
    from pyproj import Geod

    with rasterio.open(ROOT / "swarm" / "data" / "jacksboro.tif") as src:
        z = src.read(1).astype(float)[::-1]
        west, south, east, north = src.bounds
    ny, nx = z.shape
    geod = Geod(ellps="WGS84")
    latc, lonc = (south + north) / 2, (west + east) / 2
    dx = geod.inv(lonc, latc, lonc + (east - west) / nx, latc)[2]
    dy = geod.inv(lonc, latc, lonc, latc + (north - south) / ny)[2]
    land = Landscape((np.arange(nx) + 0.5) * dx, (np.arange(ny) + 0.5) * dy, z, fuel)
    lat, lon = 36.55666, -84.24167  # fire F1 of swarm/data/jacksboro.toml, on the escarpment
    point = ((lon - west) / (east - west) * nx * dx, (lat - south) / (north - south) * ny * dy)
    return land, point


def timed(engine: str, land, weather, point, step: float, horizon: float) -> dict:
    fire = make_model(land, weather, engine=engine)
    fire.ignite(*point)
    times, t = [], 0.0
    while t < horizon - 1e-9:
        t = min(horizon, t + step)
        t0 = time.perf_counter()
        fire.advance(t)
        times.append(time.perf_counter() - t0)
    a = assess_spread(fire)
    return {"total": sum(times), "median": float(np.median(times)), "max": max(times),
            "steps": len(times), "area_ha": a.area / 1e4, "cells": int(fire.burnt().sum()),
            "severity": a.severity}


def section_timing(engines: list[str]) -> None:
    print("## Advance timings\n")
    print("| case | engine | steps | total s | median step s | slowest step s | burnt ha | "
          "burnt cells | S_f |")
    print("|---|---|---|---|---|---|---|---|---|")
    n, cell = 100, 30.0
    x = (np.arange(n) + 0.5) * cell
    small = Landscape(x, x, np.zeros((n, n)), "FM1")
    jb, point = jacksboro_landscape("GR2")
    cases = [("100 x 100 x 30 m, FM1, 1 h / 10 min", small, Weather(5.0, 270.0),
              (750.0, 1500.0), 600.0, 3600.0),
             (f"Jacksboro {jb.shape[0]} x {jb.shape[1]} x {jb.dx:.1f}/{jb.dy:.1f} m, GR2, "
              f"2 h / 5 min", jb, Weather(6.0, 225.0), point, 300.0, 7200.0)]
    for name, land, weather, pt, step, horizon in cases:
        for engine in engines:
            r = timed(engine, land, weather, pt, step, horizon)
            print(f"| {name} | {engine} | {r['steps']} | {r['total']:.2f} | "
                  f"{r['median']:.2f} | {r['max']:.2f} | {r['area_ha']:.1f} | {r['cells']} | "
                  f"{r['severity']:.1f} |")
    print()


def yan2024_spread():
    """The yan2024-scale case: the paper's five hills and fires at 10 m per unit (a 1 km
    box), every fire lit at the start in GR1 (short, sparse grass) under a 3 m/s west wind,
    20 UAVs, sensors at 60 m; 30 min, replanned every 5 min, on 10 m cells."""
    from swarm.scenarios.scenario import Scenario, load_scenario

    d = load_scenario("yan2024").to_dict()
    d.update(name="yan2024-spread", units="unit", scale=10.0)
    d["fleet"] = {"size": 20, "separation": 3.0, "assess_time": 10.0}
    d["spread"] = {"fuel": "GR1", "wind_speed": 3.0, "wind_from": 270.0, "horizon": 1800.0,
                   "replan_interval": 300.0, "cell": 10.0}
    d["sensor"] = {"fov": 60.0, "altitude": 60.0}
    return Scenario.from_dict(d, "yan2024-spread")


def section_monitor(figures: str | None, cases: tuple[str, ...] = MONITOR_CASES) -> None:
    from swarm.scenarios.scenario import load_scenario
    from swarm.strategy.monitor import run_monitor

    print("\n## fireswarm monitor: replanned against the static plan (seed 0)\n")
    print("| case | UAVs | cycles | cycle s (median / max) | observed fraction (static) | "
          "longest gap s (static) | Jaccard +30 min with / without | +60 min with / without "
          "| separation: min / required, conflicts | flights clear | run s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    make = {"jacksboro-spread": lambda: load_scenario("jacksboro-spread"),
            "yan2024-spread": yan2024_spread}
    rows = []
    for sc in (make[c]() for c in cases):
        t0 = time.perf_counter()
        res = run_monitor(sc, 0, 20)
        run_s = time.perf_counter() - t0
        static = run_monitor(sc, 0, 20, mode="static")
        norot = run_monitor(sc, 0, 20, rotation=False)
        rows.append((sc.name, res, norot))
        m, ms = res.metrics, static.metrics
        ja = m["jaccard"]
        sep = res.separation
        print(f"| {sc.name} | 20 | {len(res.cycles)} | {m['cycle_time_s']['median']:.2f} / "
              f"{m['cycle_time_s']['max']:.2f} | {m['observed_fraction']:.3f} "
              f"({ms['observed_fraction']:.3f}) | {m['longest_gap_s']:.0f} "
              f"({ms['longest_gap_s']:.0f}) | {ja['1800']['with']:.3f} / "
              f"{ja['1800']['without']:.3f} | {ja['3600']['with']:.3f} / "
              f"{ja['3600']['without']:.3f} | {sep.min:.2f} / {sep.required:g}, "
              f"{sep.conflicts} (static {static.separation.conflicts}) | "
              f"{res.clearance['flights'] - len(res.clearance['not_clear'])}/"
              f"{res.clearance['flights']} (static "
              f"{static.clearance['flights'] - len(static.clearance['not_clear'])}/"
              f"{static.clearance['flights']}) | {run_s:.0f} |", flush=True)
        if figures and sc.name == "jacksboro-spread":
            import matplotlib

            matplotlib.use("Agg")
            from swarm.show.monitor_figures import save_monitor_figures

            Path(figures).mkdir(parents=True, exist_ok=True)
            for p in save_monitor_figures(res, figures, dpi=110, baseline=static):
                print(f"wrote {p}")
    print("\n## battery rotation (issue 23): the same runs, and without rotation (members go "
          "back when the reserve calls them and stay down)\n")
    print("| case | batteries in the horizon | spares | returns | relieved | hand-over gap s "
          "(median / max) | lowest battery on landing (reserve) | lowest aloft | observed "
          "fraction with / without rotation | without: lowest on landing | conflicts, "
          "flights clear (without) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, res, norot in rows:
        b, nb = res.metrics["battery"], norot.metrics["battery"]
        per_member = _member_wh(res) / b["available_wh"]

        def f(x, fmt=".3f"):
            return "-" if x is None else format(x, fmt)

        print(f"| {name} | {per_member:.1f} | {b['spares']} | {b['returns']} | "
              f"{b['relieved']} | {f(b['gap_median_s'], '.1f')} / {f(b['gap_max_s'], '.1f')} "
              f"| {f(b['lowest_landing'])} ({b['reserve']:g}) | {f(b['lowest_aloft'])} | "
              f"{res.metrics['observed_fraction']:.3f} / "
              f"{norot.metrics['observed_fraction']:.3f} | {f(nb['lowest_landing'])} | "
              f"{res.separation.conflicts}, {res.clearance['ok']} ({norot.separation.conflicts}"
              f", {norot.clearance['ok']}) |", flush=True)


def _member_wh(res) -> float:
    """The Wh a member on station through the whole horizon would draw hovering: how many
    batteries the horizon is."""
    from swarm.planning.endurance import hold_wh

    sc = res.scenario
    return hold_wh(sc, sc.fires[0].position, sc.spread.horizon)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=",".join(SECTIONS),
                    help=f"comma-separated sections of {SECTIONS}")
    ap.add_argument("--engines", nargs="+", default=["pyretechnics", "forefire"])
    ap.add_argument("--pyretechnics-2026", default=None, metavar="PYTHON",
                    help="an interpreter with pyretechnics 2026.8.10 (a numpy-1.26 venv) for "
                         "the releases section")
    ap.add_argument("--figures", default=None, metavar="DIR",
                    help="the monitor section's figures of jacksboro-spread go there")
    ap.add_argument("--cases", default=",".join(MONITOR_CASES),
                    help=f"the monitor section's cases, of {MONITOR_CASES}")
    args = ap.parse_args(argv)
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in only if s not in SECTIONS]
    if bad:
        print(f"--only: unknown section {bad[0]!r} (choose from {', '.join(SECTIONS)})",
              file=sys.stderr)
        return 2
    unknown = [e for e in args.engines if e not in ENGINES]
    if unknown:
        print(f"--engines: unknown engine {unknown[0]!r} (choose from {', '.join(ENGINES)})",
              file=sys.stderr)
        return 2
    engines = [e for e in args.engines if engine_available(e)]
    for e in set(args.engines) - set(engines):
        print(f"note: engine {e} is not installed; skipped", file=sys.stderr)
    if not engines:
        print("no spread engine is installed: pip install 'pyretechnics==2024.11.7'",
              file=sys.stderr)
        return 2
    fires: dict = {}
    if "rothermel" in only:
        fires = section_rothermel(engines)
    if "crosscheck" in only:
        section_crosscheck(engines, fires)
    if "restart" in only:
        section_restart(engines)
    if "timing" in only:
        section_timing(engines)
    if "monitor" in only and "pyretechnics" in engines:
        cases = tuple(c.strip() for c in args.cases.split(",") if c.strip())
        if any(c not in MONITOR_CASES for c in cases):
            print(f"--cases: choose from {', '.join(MONITOR_CASES)}", file=sys.stderr)
            return 2
        section_monitor(args.figures, cases)
    if "releases" in only and "pyretechnics" in engines:
        section_releases(args.pyretechnics_2026)
    return 0


if __name__ == "__main__":
    sys.exit(main())
