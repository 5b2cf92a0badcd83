"""Fire assessment (swarm/fires/fire.py, Eqs. 14-16): Table 3 exactly, the other definitions, ABC reads."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm.fires.fire import (
    MAX_REGION_NODES,
    FireAssessment,
    FireError,
    Region,
    assess,
    assess_all,
    fire_hill,
    identify,
)
from swarm.scenarios.scenario import load_scenario, random_scenario

YAN = load_scenario("yan2024")

# Table 3 of Yan & Chen (2024): A_f, S_f, F_contrl for F1..F5.
TABLE3 = {
    "F1": (11787, 67, 789729),
    "F2": (6692, 71, 475132),
    "F3": (7323, 37, 270951),
    "F4": (2121, 75, 159075),
    "F5": (20207, 80, 1616560),
}


def _heightmap_scenario(z_of_xy, fires=None):
    x = np.linspace(0, 100, 51)
    xx, yy = np.meshgrid(x, x)
    d = YAN.to_dict()
    d.pop("fleet")  # its base (the paper's start) is under this ground
    d["terrain"] = {"kind": "heightmap", "x": x.tolist(), "y": x.tolist(),
                    "heights": z_of_xy(xx, yy).tolist()}
    d["start"] = {"position": [0, 0, 99]}
    d["fires"] = fires or [{"name": "A", "position": [50, 50, 99]}]
    return load_scenario(d)


# -- Table 3 ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", list(TABLE3))
def test_table3_exactly(name):
    a = assess(YAN, name)
    assert (a.area, a.severity, a.control) == TABLE3[name]  # all fifteen numbers, exactly
    assert a.method == "grid" and a.hill == int(name[1]) - 1 and a.nodes == 101 * 101


def test_table3_in_json_as_integers():
    rows = [a.to_dict() for a in assess_all(YAN)]
    assert [(r["area"], r["severity"], r["control"]) for r in rows] == list(TABLE3.values())
    text = json.dumps(rows)
    assert '"area": 11787,' in text and '"control": 1616560,' in text


def test_table3_rule_is_the_rounded_grid_sum_of_the_own_term():
    # docs/architecture.md (Fire assessment): A_f = round(sum of Mi's own term over the integer grid 0..100 x 0..100)
    g = np.arange(101.0)
    for a in assess_all(YAN):
        hill = YAN.terrain.hills[a.hill]
        raw = hill.term(g[None, :], g[:, None]).sum()
        assert a.area_raw == pytest.approx(raw, rel=1e-12)
        assert a.area == round(raw) and a.severity == hill.height
        assert a.peak == hill.center
    raw = [a.area_raw for a in assess_all(YAN, rounded=False)]
    assert raw[0] == pytest.approx(11787.254, abs=1e-3)


def test_integral_is_the_continuum_limit_of_the_grid():
    for g, i in zip(assess_all(YAN), assess_all(YAN, method="integral")):
        assert i.area == pytest.approx(g.area, rel=2e-3) and i.severity == g.severity
    # F1's mountain lies well inside the workspace: the integral is nearly h pi xs ys
    f1 = assess(YAN, "F1", method="integral")
    assert f1.area == pytest.approx(67 * math.pi * 7 * 8, rel=1e-6)
    assert f1.area < 67 * math.pi * 7 * 8  # minus the tails beyond the workspace
    # a finer grid converges to it
    fine = assess(YAN, "F5", step=0.25, rounded=False)
    exact = assess(YAN, "F5", method="integral")
    coarse = assess(YAN, "F5", rounded=False)
    assert abs(fine.area - exact.area) < abs(coarse.area - exact.area) / 3


def test_fire_without_hill_gets_the_hill_with_the_largest_term():
    d = YAN.to_dict()
    for f in d["fires"]:
        del f["hill"]
    s = load_scenario(d)
    terms = s.terrain.terms(*np.array([f.position[:2] for f in s.fires]).T)
    assert [fire_hill(s, f) for f in s.fires] == list(np.argmax(terms, axis=1))
    # F4 stands on M1's slope (25, 50), not on M4: the hill is found by where it is
    assert fire_hill(s, "F4") == 0 and fire_hill(YAN, "F4") == 3
    assert assess(s, "F4").area == TABLE3["F1"][0]


def test_far_fire_gets_its_nearest_hill_even_when_every_term_underflows():
    d = YAN.to_dict()
    d["terrain"]["hills"] = [{"center": [5, 5], "height": 10, "spread": [0.5, 0.5]},
                             {"center": [95, 95], "height": 10, "spread": [0.5, 0.5]}]
    d["fires"] = [{"name": "X", "position": [60, 70, 50]}]
    s = load_scenario(d)
    t = s.terrain.terms(60, 70)
    assert t.max() < 1e-300 and t[0] == t[1]  # both terms underflow to the same floor
    assert fire_hill(s, "X") == 1  # yet (95, 95) is nearer in spreads than (5, 5)


# -- region R --------------------------------------------------------------------------------


def test_heightmap_uses_the_region_and_plane_sums_are_exact():
    s = _heightmap_scenario(lambda x, y: np.full_like(x, 20.0))
    a = assess(s, "A")
    assert a.method == "region" and a.hill is None
    assert a.nodes == 317  # integer points in a disc of radius 10 (Gauss circle problem)
    # datum "min": flat ground is not fire (up to the bicubic spline's rounding)
    assert a.area == pytest.approx(0.0, abs=1e-9) and a.severity == pytest.approx(0, abs=1e-9)
    z = assess(s, "A", region=Region(datum="zero"))
    assert z.area == pytest.approx(20.0 * 317) and z.severity == pytest.approx(20.0)
    sq = assess(s, 0, region=Region(radius=10, shape="square", step=0.5, datum=5.0))
    assert sq.nodes == 41 * 41 and sq.area == pytest.approx(15.0 * 41 * 41 * 0.25)
    with pytest.raises(FireError, match="Gaussian-hill"):
        assess(s, "A", method="grid")


def test_region_on_a_cone_measures_height_above_the_lowest_ground():
    s = _heightmap_scenario(lambda x, y: 50.0 - np.hypot(x - 50, y - 50))
    a = assess(s, "A", region=Region(radius=10, step=0.5))
    assert a.region.radius == 10 and a.peak == (50.0, 50.0)
    assert a.severity == pytest.approx(10.0, abs=0.05)  # 50 at the tip - 40 at the rim
    cone = math.pi * 10**2 * 10 / 3  # volume of the cone above the rim
    assert a.area == pytest.approx(cone, rel=0.03)


def test_region_sum_over_everything_is_the_sum_of_all_hill_sums():
    # linearity of Eq. 1: the literal Eq. 14 over the whole grid (base 0) = sum of own terms
    whole = assess(YAN, "F1", region=Region(radius=100, shape="square", datum="zero"),
                   split=False)
    own = sum(a.area_raw for a in assess_all(YAN, rounded=False))
    assert whole.nodes == 101 * 101 and whole.area == pytest.approx(own, rel=1e-12)
    # split (the default): every node lies in all five regions, so the fires share the
    # ground and their A_f add up to it once, not five times
    shares = assess_all(YAN, region=Region(radius=100, shape="square", datum="zero"))
    assert sum(a.area for a in shares) == pytest.approx(own, rel=1e-12)
    assert all(a.area == pytest.approx(own / 5, rel=1e-12) for a in shares)


def test_region_radius_defaults_to_a_tenth_of_the_workspace():
    a = assess(YAN, "F2", method="region")
    assert a.region.radius == 10.0 and a.area > 0 and a.control == a.area * a.severity


def test_assessment_round_trips_through_dict():
    for a in (*assess_all(YAN), assess(YAN, "F3", region=7.5)):
        b = FireAssessment.from_dict(json.loads(json.dumps(a.to_dict())))
        assert b == a


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_any_random_scenario_is_assessed(seed):
    s = random_scenario(seed)
    for a, f in zip(assess_all(s), s.fires):
        hill = s.terrain.hills[a.hill]
        assert a.area == round(a.area_raw) and a.control == a.area * a.severity
        assert 0 <= a.severity <= hill.height and a.area >= 0
        assert s.workspace.contains([*a.peak, 0.0])
        r = assess(s, f, region=Region(radius=15))
        assert r.area >= 0 and 0 <= r.severity and r.control == r.area * r.severity


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"fire": "F9"}, "fire: no fire named 'F9'"),
        ({"fire": 5}, "fire: index"),
        ({"fire": "F1", "method": "exact"}, "method"),
        ({"fire": "F1", "step": 0}, "step"),
        ({"fire": "F1", "step": float("nan")}, "step"),
        ({"fire": "F1", "region": "big"}, "region"),
    ],
)
def test_bad_input_is_refused_naming_the_argument(kwargs, word):
    with pytest.raises(FireError, match=word):
        assess(YAN, **kwargs)


@pytest.mark.parametrize(
    "kw, word",
    [({"radius": -1}, "region.radius"), ({"shape": "hex"}, "region.shape"),
     ({"step": 0}, "region.step"), ({"datum": "sea"}, "region.datum"),
     ({"datum": float("inf")}, "region.datum")],
)
def test_bad_region_is_refused(kw, word):
    with pytest.raises(FireError, match=word):
        Region(**kw)


def test_region_without_grid_nodes_gets_a_finer_grid():
    # issue 8: "region.radius ... use a larger radius" named a setting a scenario cannot set;
    # a region holding no node of its grid is sampled at radius / 4 instead
    a = assess(YAN, "F1", region=Region(radius=0.1, step=5.0))
    assert a.step == pytest.approx(0.025) and a.nodes > 40 and a.region.step == a.step


def test_small_workspace_heightmap_is_assessed_without_naming_region():
    # a 4 x 4 workspace: the default radius 0.4 holds no node of the 1-unit grid
    x = np.linspace(0, 4, 9)
    h = (2.0 + np.exp(-((x[None, :] - 2.5) ** 2 + (x[:, None] - 2.5) ** 2))).tolist()
    s = load_scenario({"workspace": {"lower": [0, 0, 0], "upper": [4, 4, 10]},
                       "terrain": {"kind": "heightmap", "x": x.tolist(), "y": x.tolist(),
                                   "heights": h},
                       "start": {"position": [0, 0, 3]}, "fires": [{"position": [2.5, 2.5, 4]}]})
    a = assess(s, 0)
    assert a.method == "region" and a.nodes > 0 and a.area > 0 and a.severity > 0


def test_region_on_a_big_dem_is_capped_in_nodes():
    # issue 8: a 6 km disc on a 1 m grid was 1.1e8 nodes per fire; the step is coarsened
    s = _heightmap_scenario(lambda x, y: 50.0 - np.hypot(x - 50, y - 50))
    a = assess(s, "A", region=Region(radius=45, step=0.05))
    assert a.nodes <= MAX_REGION_NODES and a.step > 0.05
    assert abs(a.step / 0.05 - round(a.step / 0.05)) < 1e-9  # a whole multiple: anchored
    fine = assess(s, "A", region=Region(radius=45, step=0.2))
    assert a.area == pytest.approx(fine.area, rel=0.02)


def test_fires_on_one_hill_share_its_area():
    # issue 8: F1, F5 and F10 on M1 each got M1's whole A_f: the hill counted three times
    d = YAN.to_dict()
    d["fires"].append({"name": "F6", "position": [25, 45, 67], "hill": 0})
    d["fires"].append({"name": "F7", "position": [30, 45, 60]})  # M1 by position
    s = load_scenario(d)
    rows = {a.name: a for a in assess_all(s)}
    m1 = 11787.2542  # M1's own term over the integer grid (Table 3: round -> 11787)
    for name in ("F1", "F6", "F7"):
        assert rows[name].hill == 0 and rows[name].shared == 3
        assert rows[name].area == round(rows[name].area_raw)
        assert rows[name].area_raw == pytest.approx(m1 / 3, abs=1e-3)
        assert rows[name].severity == 67
    assert assess(s, "F6").area == rows["F6"].area  # one fire alone sees the same split
    assert assess(s, "F6", split=False).area == 11787  # the hill whole, if asked
    # the other hills keep Table 3, and so does the paper scenario itself
    assert [rows[f].area for f in ("F2", "F3", "F4", "F5")] == [6692, 7323, 2121, 20207]
    assert [a.shared for a in assess_all(YAN)] == [1] * 5


# -- identification by the bee colony --------------------------------------------------------


@pytest.mark.parametrize("name", list(TABLE3))
def test_uav_readings_find_severity_and_area(name):
    r = identify(YAN, name, 2000, seed=0)
    assert r.samples == 2000 and r.points.shape == (2000, 2) and r.values.shape == (2000,)
    assert r.severity_error < 1e-3  # the colony finds the peak
    assert r.area_error < 0.05  # the readings map the mountain
    assert r.severity <= r.exact.severity + 1e-9


def test_more_readings_estimate_better():
    err = {n: np.median([identify(YAN, f, n, seed=s).area_error for f in TABLE3
                         for s in range(2)]) for n in (200, 3000)}
    assert err[3000] < err[200] / 3


def test_identify_is_reproducible_and_region_aware():
    a = identify(YAN, "F2", 300, seed=4)
    b = identify(YAN, "F2", 300, seed=4)
    assert np.array_equal(a.points, b.points) and a.area == b.area
    r = identify(YAN, "F4", 1500, seed=0, region=Region(radius=12))
    assert r.exact.method == "region" and r.severity_error < 0.01 and r.area_error < 0.1
    d = r.to_dict()
    assert d["exact"]["method"] == "region" and d["samples"] == 1500
    with pytest.raises(FireError, match="samples"):
        identify(YAN, "F1", 2)
    with pytest.raises(FireError, match="survey"):
        identify(YAN, "F1", 100, survey=1.0)


def test_grid_method_on_a_huge_workspace_sums_the_hills_window():
    # a 1e6-unit workspace would be 1e12 grid nodes; the window of the hill holds the sum
    d = {"workspace": {"lower": [0, 0, 0], "upper": [1e6, 1e6, 100]},
         "terrain": {"hills": [{"center": [5e5, 5e5], "height": 50, "spread": [20, 30]}]},
         "start": {"position": [0, 0, 0]}, "fires": [{"position": [5e5, 5e5, 50]}]}
    s = load_scenario(d)
    a = assess(s, 0, rounded=False)
    assert a.nodes < 2e5 and a.severity == 50
    assert a.area == pytest.approx(50 * math.pi * 20 * 30, rel=1e-9)  # the Gaussian's integral
