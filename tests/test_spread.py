"""Fire spread (swarm/spread/): the engines against Rothermel (1972) and Anderson (1983),
against each other, on slopes, deterministic, restarted from observed perimeters, and the
paper's assessment of a spreading fire.

The Rothermel reference is tests/rothermel_ref.py, written from the published equations
and sharing no code with either engine. Fires on flat ground under a wind from the west
(``wind_from = 270``) run along +x; the head rate is the slope of x against the time of
arrival along the ignition's row, over the middle of the run (the first quarter is the
ignition's transient, the last cells the front still crossing)."""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pytest
import shapely
from rothermel_ref import FT, anderson_lb, rothermel, unsheltered_waf
from shapely.geometry import Point

from swarm.spread import (
    FUEL_MODELS,
    EngineUnavailable,
    FireModel,
    Landscape,
    Moisture,
    SpreadError,
    Weather,
    assess_spread,
    engine_available,
    fuel_number,
    make_model,
    midflame_wind,
    rate_from_arrival,
    region_polygons,
    severity_from_intensity,
)
from swarm.spread.assessment import INTENSITY_ANCHORS, front_cells

ROOT = Path(__file__).resolve().parents[1]
HAVE_FOREFIRE = engine_available("forefire")
needs_forefire = pytest.mark.skipif(not HAVE_FOREFIRE, reason="forefire 2.5.0 not installed")
ENGINES = [pytest.param("pyretechnics"),  # a core dependency: never skipped
           pytest.param("forefire", marks=needs_forefire)]

MOISTURE = Moisture()  # Scott & Burgan D2L2: 1-h 6 %, 10-h 7 %, 100-h 8 %, herb 60 %, woody 90 %
MIDFLAME_MPH = 5.0  # midflame wind of the validation cases (2.235 m/s)
MPH = 0.44704


def ten_metre_wind(fuel: str, mph: float = MIDFLAME_MPH) -> float:
    """The 10-m wind (m/s) whose midflame wind over ``fuel`` is ``mph``: 20 ft = 0.87 x
    10 m, then the unsheltered wind adjustment factor, computed here independently."""
    depth = FUEL_MODELS[fuel_number(fuel)].depth_ft
    return mph * MPH / (0.87 * unsheltered_waf(depth))


def grid(nx: int, ny: int, cell: float, z=None, fuel="GR2") -> Landscape:
    x = (np.arange(nx) + 0.5) * cell
    y = (np.arange(ny) + 0.5) * cell
    return Landscape(x, y, np.zeros((ny, nx)) if z is None else z(*np.meshgrid(x, y)), fuel)


@functools.cache
def flat_fire(engine: str, fuel: str):
    """A point fire on flat uniform ``fuel`` under a steady west wind (5 mph midflame):
    40 x 20 cells of 20 m (GR2, 30 min) or 40 x 24 of 30 m (FM1, 20 min)."""
    cell, nx, ny, minutes = (20.0, 40, 20, 30.0) if fuel == "GR2" else (30.0, 40, 24, 20.0)
    land = grid(nx, ny, cell, fuel=fuel)
    fire = make_model(land, Weather(ten_metre_wind(fuel), 270.0, MOISTURE), engine=engine)
    fire.ignite(land.x[nx // 8], land.y[ny // 2])
    fire.advance(minutes * 60.0)
    return fire


def head_rate(fire, row: int, x0: float) -> float:
    """m/s along +x from the arrival times of ``row``, over the middle of the run."""
    x, toa = fire.landscape.x, fire.time_of_arrival()[row]
    ok = np.isfinite(toa) & (x > x0)
    reach = x[ok].max() - x0
    sel = ok & (x > x0 + 0.25 * reach) & (x < x0 + 0.9 * reach)
    return float(np.polyfit(toa[sel], x[sel], 1)[0])


# ---- (a) the head rate of spread against Rothermel (1972) ---------------------------------


def test_reference_midflame_wind_is_the_engines():
    # the ForeFire adapter feeds ForeFire our midflame wind; pyretechnics computes its own
    for fuel in ("FM1", "GR2", "FM4"):
        u10 = ten_metre_wind(fuel)
        assert midflame_wind(u10, fuel_number(fuel)) == pytest.approx(MIDFLAME_MPH * MPH, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("fuel", ["FM1", "GR2"])
def test_head_rate_of_spread_matches_rothermel(fuel):
    fire = flat_fire("pyretechnics", fuel)
    ref = rothermel(fuel, *MOISTURE.as_tuple(), MIDFLAME_MPH * 88.0)
    assert MIDFLAME_MPH * 88.0 < ref.wind_limit  # Rothermel's wind limit does not bind
    land = fire.landscape
    rate = head_rate(fire, land.shape[0] // 2, land.x[land.shape[1] // 8])
    # target 10 % (issue 22); measured +0.3 % (FM1) and +0.4 % (GR2)
    assert rate == pytest.approx(ref.ros_m_s, rel=0.10), (rate * 60, ref.ros * FT)


@pytest.mark.slow
@pytest.mark.parametrize("fuel", ["FM1", "GR2"])
def test_head_fireline_intensity_matches_byram_from_rothermel(fuel):
    # Byram's I = H_A R = I_R t_r R / 60 at the head (Andrews 2018 Eq. 57)
    fire = flat_fire("pyretechnics", fuel)
    ref = rothermel(fuel, *MOISTURE.as_tuple(), MIDFLAME_MPH * 88.0)
    a = assess_spread(fire)
    assert a.intensity == pytest.approx(ref.intensity_kw_m, rel=0.10)
    assert a.rate_of_spread == pytest.approx(ref.ros_m_s, rel=0.10)


# ---- (b) the fire's length-to-breadth ratio against Anderson (1983) ------------------------


@pytest.mark.slow
@pytest.mark.parametrize("fuel", ["FM1", "GR2"])
def test_length_to_breadth_matches_anderson_1983(fuel):
    # pyretechnics' "behave" ellipse is Anderson's (1983) L/B at the effective wind, which
    # is the midflame wind on flat ground. From a point ignition the fire is that ellipse,
    # so its L/B is the formula's. Tolerance 10 %: the breadth spans 13-16 cells and the
    # contour of the level set places each flank to about a quarter cell (measured -1.5 %
    # for FM1, -1.7 % for GR2).
    fire = flat_fire("pyretechnics", fuel)
    x0, y0, x1, y1 = fire.perimeter().bounds
    lb = (x1 - x0) / (y1 - y0)
    assert lb == pytest.approx(anderson_lb(MIDFLAME_MPH * MPH), rel=0.10)
    assert anderson_lb(MIDFLAME_MPH * MPH) == pytest.approx(1.590, abs=1e-3)


# ---- (c) the two engines against each other ------------------------------------------------


@needs_forefire
@pytest.mark.slow
@pytest.mark.parametrize("fuel", ["FM1", "GR2"])
def test_engines_agree_on_the_head_and_differ_on_the_flanks(fuel):
    pr, ff = flat_fire("pyretechnics", fuel), flat_fire("forefire", fuel)
    land = pr.landscape
    row, x0 = land.shape[0] // 2, land.x[land.shape[1] // 8]
    r_pr, r_ff = head_rate(pr, row, x0), head_rate(ff, row, x0)
    ref = rothermel(fuel, *MOISTURE.as_tuple(), MIDFLAME_MPH * 88.0).ros_m_s
    # Both run Rothermel's rate at the head (ForeFire's Farsite model gives our reference's
    # point rate to 5 digits). Tolerance 20 %: ForeFire's front is a ring of marker nodes
    # whose head lags that rate by 5 % (GR2) and 12 % (FM1) on these grids, whatever the
    # node spacing from 60 down to 5 m (docs/spread.md).
    assert r_ff == pytest.approx(r_pr, rel=0.20), (r_ff * 60, r_pr * 60)
    assert r_ff == pytest.approx(ref, rel=0.20)
    # The flanks are where the models part: pyretechnics spreads an Anderson ellipse,
    # ForeFire moves each node at Rothermel's rate for the wind *normal* to the front, so
    # flanks burn at the no-wind rate and its fire is two to three times narrower.
    b_pr = np.ptp(np.array(pr.perimeter().bounds)[[1, 3]])
    b_ff = np.ptp(np.array(ff.perimeter().bounds)[[1, 3]])
    assert b_ff < 0.7 * b_pr
    # ... and both put the fire downwind of the ignition
    for f in (pr, ff):
        c = f.perimeter().centroid
        assert c.x > x0 and abs(c.y - land.y[row]) < 2 * land.dy


# ---- (d) determinism -----------------------------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_the_same_inputs_give_the_same_fire(engine):
    def run():
        land = grid(16, 12, 30.0, z=lambda X, Y: 0.05 * X + 0.02 * Y, fuel="GR2")
        fire = make_model(land, Weather(6.0, 250.0), engine=engine)
        fire.ignite(100.0, 180.0)
        fire.advance(300.0)
        fire.ignite(300.0, 100.0, t=400.0)  # a later ignition, scheduled
        fire.advance(900.0)
        return fire

    a, b = run(), run()
    assert isinstance(a, FireModel) and a.engine == engine
    np.testing.assert_array_equal(a.time_of_arrival(), b.time_of_arrival())
    np.testing.assert_array_equal(a.fireline_intensity(), b.fireline_intensity())
    assert a.perimeter().equals_exact(b.perimeter(), 0.0)
    # a copy advanced leaves the original as it was, and matches the original advanced
    c = a.copy()
    c.advance(1200.0)
    np.testing.assert_array_equal(a.time_of_arrival(), b.time_of_arrival())
    assert a.time == 900.0 and c.time == 1200.0
    a.advance(1200.0)
    np.testing.assert_array_equal(a.time_of_arrival(), c.time_of_arrival())


@needs_forefire
def test_two_forefire_models_do_not_share_one_session():
    # pyforefire keeps one global session per process; the adapter runs each advance in
    # its own worker, so two fires advanced in turn are each the fire run alone
    land = grid(20, 12, 30.0, fuel="GR2")

    def fire(x):
        f = make_model(land, Weather(6.0, 270.0), engine="forefire")
        f.ignite(x, 180.0)
        return f

    alone = fire(100.0)
    alone.advance(600.0)
    alone.advance(1200.0)
    a, b = fire(100.0), fire(450.0)
    a.advance(600.0)
    b.advance(600.0)
    a.advance(1200.0)
    np.testing.assert_array_equal(a.time_of_arrival(), alone.time_of_arrival())
    assert not (a.burnt() & ~alone.burnt()).any()
    assert b.perimeter().centroid.x > a.perimeter().centroid.x + 200


# ---- (e) slopes ----------------------------------------------------------------------------


@pytest.mark.slow
def test_uphill_spreads_faster_by_rothermels_slope_factor():
    tan = 0.3  # 16.7 degrees, rising to the east
    land = grid(40, 20, 12.0, z=lambda X, Y: 100 + tan * X, fuel="FM1")
    fire = make_model(land, Weather(0.0, 0.0, MOISTURE))
    x_ig, row = land.x[13], 10
    fire.ignite(x_ig, land.y[row])
    fire.advance(1800.0)
    up = head_rate(fire, row, x_ig)
    toa, x = fire.time_of_arrival()[row], land.x
    back = (x < x_ig - land.dx) & np.isfinite(toa)
    down = -np.polyfit(toa[back], x[back], 1)[0]
    ref = rothermel("FM1", *MOISTURE.as_tuple(), 0.0, slope=tan)
    # Rothermel's rate is along the ground; on the map it is R cos(slope angle)
    assert up * math.hypot(1, tan) == pytest.approx(ref.ros_m_s, rel=0.10)
    assert up > 3 * down
    assert ref.phi_s == pytest.approx(5.275 * (0.74 * 2000 / 43560 / 32) ** -0.3 * tan ** 2)


@needs_forefire
@pytest.mark.slow
def test_forefire_spreads_downhill_as_fast_as_uphill():
    # ForeFire 2.5.0's Farsite model squares the slope, so downhill burns like uphill: why
    # it is a cross-check on flat ground only (docs/spread.md). If this fails, ForeFire has
    # fixed it: revisit the adapter's halved altitude layer.
    tan = 0.3
    land = grid(40, 20, 12.0, z=lambda X, Y: 100 + tan * X, fuel="FM1")
    fire = make_model(land, Weather(0.0, 0.0, MOISTURE), engine="forefire")
    x_ig, row = land.x[20], 10
    fire.ignite(x_ig, land.y[row])
    fire.advance(1500.0)
    x0, _, x1, _ = fire.perimeter().bounds
    assert (x1 - x_ig) == pytest.approx(x_ig - x0, rel=0.15)
    ref = rothermel("FM1", *MOISTURE.as_tuple(), 0.0, slope=tan).ros_m_s
    assert (x1 - x_ig) / 1500.0 == pytest.approx(ref, rel=0.25)


# ---- restarts from an observed perimeter -----------------------------------------------------


@pytest.mark.parametrize("engine", ENGINES)
def test_a_restart_from_an_observed_perimeter_carries_on_the_fire(engine):
    land = grid(30, 16, 30.0, fuel="GR2")
    weather = Weather(6.0, 270.0)
    fire = make_model(land, weather, engine=engine)
    fire.ignite(150.0, 240.0)
    fire.advance(900.0)
    observed = fire.perimeter()
    ahead = fire.copy()
    ahead.advance(1800.0)

    again = make_model(land, weather, engine=engine)
    again.restart(observed, 900.0)
    assert again.time == 900.0
    assert again.perimeter().area == pytest.approx(observed.area, rel=0.05)
    again.advance(1800.0)
    a, b = ahead.perimeter(), again.perimeter()
    jaccard = a.intersection(b).area / a.union(b).area
    # measured 0.985 and 0.93 (ForeFire re-spaces the restored nodes as it goes)
    assert jaccard > {"pyretechnics": 0.95, "forefire": 0.85}[engine], jaccard
    assert b.buffer(land.dx).contains(observed)
    # the observed cells burn from the observation's time (nothing earlier is known)
    assert np.all(again.time_of_arrival()[again.burnt(900.0)] == 900.0)

    # a burnt raster works the same way, but it is coarser than the engine's front: cells
    # are burnt when their centre is (pyretechnics), or when the front entered them
    # (ForeFire's burning map, about 60 % more than its node polygon on a fire this size);
    # measured 0.93 and 0.72
    raster = make_model(land, weather, engine=engine)
    raster.restart(fire.burnt(), 900.0)
    raster.advance(1800.0)
    c = raster.perimeter()
    jaccard = a.intersection(c).area / a.union(c).area
    assert jaccard > {"pyretechnics": 0.90, "forefire": 0.65}[engine], jaccard


def test_restart_replaces_the_forecast_by_the_observation():
    land = grid(24, 16, 30.0, fuel="GR2")
    fire = make_model(land, Weather(6.0, 270.0))
    fire.ignite(150.0, 240.0)
    fire.advance(900.0)
    small = Point(200.0, 240.0).buffer(60.0)  # observed: smaller than the forecast
    fire.restart(small)
    burnt = fire.burnt()
    X, Y = np.meshgrid(land.x, land.y)
    np.testing.assert_array_equal(burnt, shapely.intersects_xy(small, X, Y))
    assert np.all(np.isnan(fire.fireline_intensity()[~burnt]))
    assert fire.perimeter().area == pytest.approx(small.area, rel=0.10)


# ---- properties on worlds the engines were not tuned to ------------------------------------


def random_world(seed: int, engine: str):
    """A second scenario generator: rough random terrain, patchy fuel with non-burnable
    cells, a random wind, two ignitions (one later)."""
    rng = np.random.default_rng(seed)
    nx, ny, cell = rng.integers(14, 22), rng.integers(10, 16), rng.uniform(15, 40)
    x, y = (np.arange(nx) + 0.5) * cell, (np.arange(ny) + 0.5) * cell
    X, Y = np.meshgrid(x, y)
    z = sum(rng.uniform(20, 80) * np.exp(-((X - rng.uniform(0, x[-1])) ** 2 +
                                           (Y - rng.uniform(0, y[-1])) ** 2) /
                                         (2 * rng.uniform(2, 6) ** 2 * cell ** 2))
            for _ in range(3))
    fuel = rng.choice([1, 2, 101, 102, 122, 141, 165, 99], size=(ny, nx),
                      p=[.15, .15, .15, .2, .1, .1, .05, .1])
    land = Landscape(x, y, z, fuel)
    weather = Weather(rng.uniform(0, 9), rng.uniform(0, 360),
                      Moisture(rng.uniform(.03, .09), .08, .10, rng.uniform(.4, 1.2), 1.0))
    fire = make_model(land, weather, engine=engine)
    burnable = [(j, i) for j in range(ny) for i in range(nx) if fuel[j, i] != 99]
    for t in (0.0, 300.0):
        j, i = burnable[rng.integers(len(burnable))]
        fire.ignite(x[i], y[j], t=t)
    return fire


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_fires_on_random_worlds_keep_the_invariants(engine, seed):
    fire = random_world(seed, engine)
    steps = (200.0, 600.0, 1200.0)
    areas, masks = [], []
    for t in steps:
        fire.advance(t)
        areas.append(fire.perimeter().area)
        masks.append(fire.burnt())
    land, toa = fire.landscape, fire.time_of_arrival()
    # nothing burns without fuel; burnt areas only grow; arrivals lie in the run
    assert not np.any(np.isfinite(toa[land.fuel == 99]))
    assert all(a1 <= a2 + 1e-6 for a1, a2 in zip(areas, areas[1:]))
    assert all(not (m1 & ~m2).any() for m1, m2 in zip(masks, masks[1:]))
    assert np.all(toa[np.isfinite(toa)] <= steps[-1]) and np.all(toa[np.isfinite(toa)] >= 0)
    # a past perimeter holds the cells burnt by then (the current one is the engine's own
    # front: pyretechnics' level set holds its burnt cells, ForeFire's nodes need not)
    X, Y = np.meshgrid(land.x, land.y)
    for t, mask in zip(steps, masks):
        if t < fire.time or engine == "pyretechnics":
            inside = shapely.intersects_xy(fire.perimeter(t).buffer(1e-6), X, Y)
            assert not (mask & ~inside).any(), t
    # every burnt cell but an ignition was reached from a neighbour that burnt earlier
    j, i = np.nonzero(np.isfinite(toa))
    pad = np.pad(toa, 1, constant_values=np.inf)
    earliest = np.min([pad[1 + j + dj, 1 + i + di] for dj in (-1, 0, 1) for di in (-1, 0, 1)
                       if dj or di], axis=0)
    lit = toa[j, i] - earliest
    assert np.sum(lit < -1e-9) <= 2  # at most the two ignitions came first


def test_a_dem_read_back_with_rasterio_burns_uphill_first():
    # the built-in Jacksboro DEM through rasterio alone: a window on the escarpment
    import rasterio
    from pyproj import Geod
    from rasterio.windows import Window

    with rasterio.open(ROOT / "swarm/data/jacksboro.tif") as src:
        win = Window(330, 60, 24, 18)  # steep ground (mean slope 0.52 around the centre)
        z = src.read(1, window=win).astype(float)[::-1]  # south row first
        t = src.transform
    west, north = t.c + t.a * win.col_off, t.f + t.e * win.row_off
    east, south = west + t.a * z.shape[1], north + t.e * z.shape[0]
    geod = Geod(ellps="WGS84")
    lat = (south + north) / 2
    dx = geod.inv(west, lat, east, lat)[2] / z.shape[1]
    dy = geod.inv(west, south, west, north)[2] / z.shape[0]
    land = Landscape((np.arange(z.shape[1]) + 0.5) * dx, (np.arange(z.shape[0]) + 0.5) * dy,
                     z, "FM1")
    j, i = 9, 12
    fire = make_model(land, Weather(0.0, 0.0))
    fire.ignite(land.x[i], land.y[j])
    fire.advance(3600.0)
    burnt = fire.burnt()
    assert burnt.sum() > 8
    # no wind: the fire climbs, so the burnt ground lies above the ignition on average
    assert z[burnt].mean() > z[j, i]


# ---- the assessment ----------------------------------------------------------------------


def test_severity_scale_is_the_fire_characteristics_chart():
    xs, ys = zip(*INTENSITY_ANCHORS)
    np.testing.assert_allclose(severity_from_intensity(np.array(xs)), ys)
    assert severity_from_intensity(346.0) == 25.0 and severity_from_intensity(3460.0) == 75.0
    assert severity_from_intensity(0.0) == 0.0 and severity_from_intensity(1e6) == 100.0
    i = np.linspace(0, 20000, 2001)
    assert np.all(np.diff(severity_from_intensity(i)) >= 0)
    assert math.isnan(severity_from_intensity(float("nan")))
    with pytest.raises(ValueError, match="intensity"):
        severity_from_intensity(-1.0)


def test_assessment_is_the_perimeters_area_times_the_fronts_severity():
    land = grid(20, 14, 30.0, fuel="GR2")
    fire = make_model(land, Weather(6.0, 270.0))
    a0 = assess_spread(fire)
    assert (a0.area, a0.severity, a0.control) == (0.0, 0.0, 0.0)
    fire.ignite(150.0, 210.0)
    fire.advance(1200.0)
    a = assess_spread(fire)
    assert a.area == pytest.approx(fire.perimeter().area) and a.area > 0
    front = front_cells(fire.burnt())
    assert a.intensity == pytest.approx(np.nanmax(fire.fireline_intensity()[front]))
    assert a.severity == pytest.approx(severity_from_intensity(a.intensity))
    assert a.control == pytest.approx(a.area * a.severity)
    earlier = assess_spread(fire, 600.0)
    assert 0 < earlier.area < a.area
    d = a.to_dict()
    assert d["method"] == "spread" and d["perimeter"]["type"] == "MultiPolygon"


def test_static_fires_are_not_assessed_by_the_spread_mapping():
    # Table 3 stays exact: swarm.fires.fire neither imports nor calls swarm.spread
    text = (ROOT / "swarm" / "fires" / "fire.py").read_text()
    assert "swarm.spread" not in text and "from .spread" not in text
    from swarm.fires.fire import assess_all
    from swarm.scenarios.scenario import load_scenario

    got = [(round(f.area), round(f.severity)) for f in assess_all(load_scenario("yan2024"))]
    assert got == [(11787, 67), (6692, 71), (7323, 37), (2121, 75), (20207, 80)]


# ---- geometry helpers --------------------------------------------------------------------


def test_region_polygons_and_rate_from_arrival_on_known_fields():
    x = y = (np.arange(41) + 0.5) * 10.0
    X, Y = np.meshgrid(x, y)
    r = np.hypot(X - 205, Y - 205)
    disc = region_polygons(r, 100.0, x, y)  # the disc of radius 100 m
    assert disc.area == pytest.approx(math.pi * 100 ** 2, rel=0.01)
    assert region_polygons(r, -1.0, x, y).is_empty
    toa = np.where(r < 150, r / 0.5, np.inf)  # a circle growing at 0.5 m/s
    ros = rate_from_arrival(toa, 10.0, 10.0)
    inner = (r > 40) & (r < 140)  # nearer the centre the 3 x 3 plane sees the curvature
    np.testing.assert_allclose(ros[inner], 0.5, rtol=0.03)
    assert np.all(np.isnan(ros[r >= 150]))


# ---- bad input: one line naming the field and the value ------------------------------------


@pytest.mark.parametrize("make, match", [
    (lambda: Landscape([0, 1, 2], [0, 1, 2], np.zeros((3, 3)), "XX9"), "fuel.*XX9"),
    (lambda: Landscape([0, 1, 2], [0, 1, 2], np.zeros((3, 3)), 55), "fuel.*55"),
    (lambda: Landscape([0, 1, 3], [0, 1, 2], np.zeros((3, 3))), "landscape.x.*evenly"),
    (lambda: Landscape([0, 1, 2], [0, 1, 2], np.zeros((2, 3))), "elevation.*shape"),
    (lambda: Landscape([0, 1, 2], [0, 1, 2], np.full((3, 3), np.nan)), "elevation.*finite"),
    (lambda: Weather(-1.0, 0.0), "weather.wind_speed"),
    (lambda: Weather(3.0, "west"), "weather.wind_from.*west"),
    (lambda: Moisture(dead_1h=2.0), "moisture.dead_1h"),
])
def test_bad_inputs_name_the_field(make, match):
    with pytest.raises(SpreadError, match=match):
        make()


def test_bad_calls_name_the_field():
    land = grid(8, 8, 30.0)
    with pytest.raises(SpreadError, match="engine.*nope"):
        make_model(land, Weather(3.0, 0.0), engine="nope")
    with pytest.raises(SpreadError, match="wind_speed.*shape"):
        make_model(land, Weather(np.ones((3, 3)), 0.0))
    fire = make_model(land, Weather(3.0, 0.0), start_time=100.0)
    with pytest.raises(SpreadError, match="ignition.*outside"):
        fire.ignite(1e6, 10.0)
    with pytest.raises(SpreadError, match="ignition time"):
        fire.ignite(50.0, 50.0, t=50.0)
    fire.advance(200.0)
    with pytest.raises(SpreadError, match="advance time"):
        fire.advance(150.0)
    with pytest.raises(SpreadError, match="perimeter time"):
        fire.perimeter(500.0)
    with pytest.raises(SpreadError, match="restart.*shape"):
        fire.restart(np.ones((3, 3), bool))


def test_a_missing_engine_says_what_to_install(monkeypatch):
    from swarm.spread import forefire_engine, pyretechnics_engine

    monkeypatch.setattr(pyretechnics_engine, "installed_version", lambda: None)
    monkeypatch.setattr(forefire_engine, "installed_version", lambda: "2.4.2")
    land = grid(8, 8, 30.0)
    with pytest.raises(EngineUnavailable, match=r"pip install 'pyretechnics==2024\.11\.7'"):
        make_model(land, Weather(3.0, 0.0))
    with pytest.raises(EngineUnavailable, match="forefire 2.4.2.*2.5.0"):
        make_model(land, Weather(3.0, 0.0), engine="forefire")
    assert not engine_available("pyretechnics")
    monkeypatch.setattr(pyretechnics_engine, "installed_version", lambda: "2026.10.20")
    with pytest.raises(EngineUnavailable, match="2026.10.20.*2024.11.7"):
        make_model(land, Weather(3.0, 0.0))


def test_fuel_models_are_the_standard_53_and_5_non_burnable():
    assert len(FUEL_MODELS) == 58 and sum(m.burnable for m in FUEL_MODELS.values()) == 53
    assert sum(1 for n in FUEL_MODELS if n <= 13) == 13
    assert sum(1 for n in FUEL_MODELS if n > 100) == 40
    assert fuel_number("gr2") == 102 == fuel_number(102) == fuel_number("102")
    assert not FUEL_MODELS[99].burnable and FUEL_MODELS[1].depth_ft == 1.0
