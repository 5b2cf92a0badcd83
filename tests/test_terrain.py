"""trajopt.terrains.terrain: Eq. 1, its gradient, the CasADi form and heightmaps."""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import GaussianHills, Heightmap, Hill, terrain_from_dict

HILLS = GaussianHills((Hill((25, 45), 67, (7, 8)), Hill((53, 27), 71, (6, 5)),
                       Hill((75, 75), 75, (3, 3))), base=1.5)


def eq1(x, y, t=HILLS):
    """Eq. 1 written out literally, one hill at a time."""
    z = t.base
    for h in t.hills:
        z = z + h.height * np.exp(-((x - h.center[0]) / h.spread[0]) ** 2
                                  - ((y - h.center[1]) / h.spread[1]) ** 2)
    return z


def test_height_matches_eq1_on_any_shape():
    rng = np.random.default_rng(0)
    for shape in [(), (7,), (3, 4), (2, 3, 5)]:
        x = rng.uniform(0, 100, shape)
        y = rng.uniform(0, 100, shape)
        z = HILLS.height(x, y)
        assert np.shape(z) == shape
        np.testing.assert_allclose(z, eq1(x, y), rtol=1e-13, atol=1e-12)


def test_height_broadcasts_and_far_field_is_base():
    z = HILLS.height(np.linspace(0, 100, 5)[:, None], np.linspace(0, 100, 3)[None, :])
    assert z.shape == (5, 3)
    assert HILLS.height(1e4, -1e4) == pytest.approx(1.5)
    # the underflow clamp does not change anything visible
    assert HILLS.height(200.0, 200.0) == 1.5


def test_peak_heights_and_terms():
    assert HILLS.height(75, 75) == pytest.approx(1.5 + 75, abs=1e-6)
    terms = HILLS.terms(np.array([25.0, 75.0]), np.array([45.0, 75.0]))
    assert terms.shape == (2, 3)
    np.testing.assert_allclose(terms.sum(-1) + 1.5, HILLS.height([25.0, 75.0], [45.0, 75.0]))
    assert terms[0, 0] == pytest.approx(67)


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 100), st.floats(0, 100))
def test_gradient_matches_finite_differences(x, y):
    gx, gy = HILLS.gradient(x, y)
    h = 1e-5
    fx = (HILLS.height(x + h, y) - HILLS.height(x - h, y)) / (2 * h)
    fy = (HILLS.height(x, y + h) - HILLS.height(x, y - h)) / (2 * h)
    assert gx == pytest.approx(fx, abs=1e-5)
    assert gy == pytest.approx(fy, abs=1e-5)


def test_casadi_expression_equals_numpy():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    f = ca.Function("Z", [x, y], [HILLS.casadi(x, y)])
    g = ca.Function("g", [x, y], [ca.gradient(HILLS.casadi(x, y), ca.vertcat(x, y))])
    rng = np.random.default_rng(1)
    for px, py in rng.uniform(0, 100, (20, 2)):
        assert float(f(px, py)) == pytest.approx(float(HILLS.height(px, py)), rel=1e-12, abs=1e-12)
        gx, gy = HILLS.gradient(px, py)
        np.testing.assert_allclose(np.array(g(px, py)).ravel(), [gx, gy], atol=1e-10)


def test_evaluator_reuses_buffers_and_agrees():
    ev = HILLS.evaluator(500)
    rng = np.random.default_rng(2)
    x, y = rng.uniform(0, 100, (2, 500))
    np.testing.assert_allclose(ev(x, y), HILLS.height(x, y), rtol=1e-13)


def test_hill_validation():
    with pytest.raises(ValueError, match="spread"):
        Hill((0, 0), 10, (0, 1))
    with pytest.raises(ValueError, match="finite"):
        Hill((0, float("nan")), 10, (1, 1))


def test_heightmap_interpolates_a_smooth_surface():
    g = np.linspace(0, 100, 101)
    hm = Heightmap.from_function(HILLS, g, g)
    rng = np.random.default_rng(3)
    x, y = rng.uniform(0, 100, (2, 200))
    err = np.abs(hm.height(x, y) - HILLS.height(x, y))
    assert err.max() < 0.05 * 75  # bicubic on a 1-unit grid of 3-unit-wide peaks
    np.testing.assert_allclose(hm.height(g[:5], g[:5]), HILLS.height(g[:5], g[:5]), atol=1e-9)
    # gradients of the spline against finite differences
    gx, gy = hm.gradient(x, y)
    h = 1e-5
    np.testing.assert_allclose(gx, (hm.height(x + h, y) - hm.height(x - h, y)) / (2 * h),
                               atol=1e-4)
    # clamped outside the grid
    assert hm.height(-10.0, 50.0) == pytest.approx(float(hm.height(0.0, 50.0)))


def test_heightmap_casadi_matches_scipy():
    g = np.linspace(0, 100, 41)
    hm = Heightmap.from_function(HILLS, g, g)
    xy = ca.MX.sym("xy", 2)
    f = ca.Function("Z", [xy], [hm.casadi(xy[0], xy[1])])
    rng = np.random.default_rng(4)
    for px, py in rng.uniform(0, 100, (20, 2)):
        assert float(f([px, py])) == pytest.approx(float(hm.height(px, py)), abs=1e-8)


def test_heightmap_layout_rows_are_y():
    x = np.arange(6.0)
    y = np.arange(5.0) * 2
    z = np.add.outer(10 * y, x)  # heights[j, i] = 10 y_j + x_i
    hm = Heightmap(x, y, z)
    assert hm.height(3.0, 4.0) == pytest.approx(43.0)


@pytest.mark.parametrize("bad, match", [
    (dict(x=[0, 1, 2], y=[0, 1, 2, 3], heights=np.zeros((4, 3))), "at least 4"),
    (dict(x=[0, 2, 1, 3], y=[0, 1, 2, 3], heights=np.zeros((4, 4))), "increasing"),
    (dict(x=[0, 1, 2, 3], y=[0, 1, 2, 3], heights=np.zeros((3, 4))), "shape"),
    (dict(x=[0, 1, 2, 3], y=[0, 1, 2, 3], heights=np.full((4, 4), np.nan)), "finite"),
])
def test_heightmap_validation(bad, match):
    with pytest.raises(ValueError, match=match):
        Heightmap(**bad)


def test_round_trip_dicts():
    t2 = terrain_from_dict(HILLS.to_dict())
    assert t2.to_dict() == HILLS.to_dict()
    g = np.linspace(0, 10, 5)
    hm = Heightmap.from_function(HILLS, g, g)
    hm2 = terrain_from_dict(hm.to_dict())
    np.testing.assert_array_equal(hm2.heights, hm.heights)
    with pytest.raises(ValueError, match="terrain.kind"):
        terrain_from_dict({"kind": "fractal"})


def test_is_this_a_dem_is_asked_one_way():
    """Issue 21, defect 8: "is this a DEM" was written four ways (``hasattr(t, "cell")``,
    ``getattr(t, "heights", None)``, ``getattr(t, "check_spacing", None)``,
    ``isinstance(t, Heightmap)``); :func:`trajopt.terrains.terrain.is_dem` is the one test. The
    dispatch (being changed on another branch) is left for the redesign step."""
    import re
    from pathlib import Path

    from trajopt import GaussianHills, Hill
    from trajopt.terrains.terrain import is_dem

    root = Path(__file__).resolve().parents[1]
    pat = re.compile(r'isinstance\([^)]*Heightmap\)|hasattr\([^)]*"cell"\)|getattr\([^)]*'
                     r'"(?:heights|check_spacing|knot_spacing|cell)"')
    left = {"swarm/fleet/dispatch.py"}  # for the redesign step
    bad = [f"{p.relative_to(root)}: {m.group(0)}"
           for d in ("swarm", "trajopt") for p in sorted((root / d).rglob("*.py"))
           if str(p.relative_to(root)) not in left | {"trajopt/terrains/terrain.py"}
           for m in pat.finditer(p.read_text(encoding="utf-8"))]
    assert not bad, bad
    x = np.linspace(0, 10, 6)
    assert is_dem(Heightmap.of_posts(x, x, np.zeros((6, 6))))
    assert not is_dem(GaussianHills((Hill((5, 5), 3, (2, 2)),)))


def test_every_terrain_has_the_capabilities_no_caller_probes_for():
    """Issue 21, "terrain capabilities on the protocol": ``cell``, ``check_spacing``,
    ``slope_bound_near``, ``frame``, ``is_large`` (and ``envelope``, ``ground``) were
    probed with getattr/hasattr in 21 places; they are on :class:`trajopt.terrains.terrain.Terrain`
    with defaults, every terrain class has them, and nothing in swarm/ or trajopt/ probes
    a terrain for them."""
    import re
    from pathlib import Path

    import trajopt.terrains.terrain as terrain_mod
    from trajopt.terrains.terrain import Terrain

    x = np.linspace(0, 10, 6)
    hills = GaussianHills((Hill((5, 5), 3, (2, 2)),))
    field = Heightmap(x, x, np.outer(np.sin(x), np.cos(x)))
    dem = Heightmap.of_posts(x, x, np.outer(np.sin(x), np.cos(x)))
    for t in (hills, field, dem):
        assert isinstance(t, Terrain)
        near = t.slope_bound_near(np.array([1.0, 5.0]), np.array([2.0, 5.0]), 0.5)
        assert near.shape == (2,) and np.all(near <= t.slope_bound + 1e-12)
        np.testing.assert_allclose(t.ground(3.0, 4.0), dem.envelope.ground(3.0, 4.0)
                                   if t is dem else t.height(3.0, 4.0))
        assert t.frame is None and t.is_large is False
    assert hills.cell is None and hills.check_spacing is None and hills.envelope is None
    assert field.cell == pytest.approx(2.0) and field.check_spacing == pytest.approx(0.5)
    assert field.envelope is None and dem.envelope is not None
    big = terrain_mod.LARGE
    try:
        terrain_mod.LARGE = 35
        assert dem.is_large and field.is_large and not hills.is_large
    finally:
        terrain_mod.LARGE = big
    root = Path(__file__).resolve().parents[1]
    probe = re.compile(r'(?:getattr|hasattr)\([^)]*"(?:cell|check_spacing|slope_bound_near|'
                       r'slope_bound|feature_size|frame|is_large|envelope|ground)"')
    bad = [f"{p.relative_to(root)}: {m.group(0)}"
           for d in ("swarm", "trajopt") for p in sorted((root / d).rglob("*.py"))
           for m in probe.finditer(p.read_text(encoding="utf-8"))]
    assert not bad, bad
