"""trajopt.motion.wind: the [wind] table, its profiles against their textbook forms, and its
refusals (docs/vehicle-energy-wind.md)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt.motion.wind import Wind, WindError


def test_direction_is_where_the_wind_blows_from():
    # a northerly blows towards -y (south), a westerly towards +x (east)
    np.testing.assert_allclose(Wind(speed=4, direction=0).velocity([0, 0, 10]), [0, -4, 0],
                               atol=1e-12)
    np.testing.assert_allclose(Wind(speed=4, direction=270).velocity([0, 0, 10]), [4, 0, 0],
                               atol=1e-12)
    np.testing.assert_allclose(Wind(speed=2, direction=45).velocity([0, 0, 10]),
                               [-math.sqrt(2), -math.sqrt(2), 0], atol=1e-12)
    assert Wind().calm and not Wind(speed=1).calm


def test_constant_profile_is_the_same_at_every_height():
    w = Wind(speed=5, direction=90)
    pts = np.array([[0, 0, 0.5], [3, 4, 50], [1, 1, 400]])
    np.testing.assert_allclose(w.velocity(pts), np.tile([-5.0, 0, 0], (3, 1)), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 20), st.floats(0.05, 0.5), st.floats(1, 100), st.floats(0.01, 500))
def test_power_law_against_its_textbook_form(u, alpha, href, h):
    """Hellmann's power law U(h) = U_ref (h / h_ref)^alpha."""
    w = Wind(speed=u, profile="power", exponent=alpha, reference_height=href)
    assert float(w.speed_at(h)) == pytest.approx(u * (h / href) ** alpha, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.floats(0.1, 20), st.floats(1e-3, 0.9), st.floats(1, 100), st.floats(1, 500))
def test_log_law_against_its_textbook_form(u, z0, href, h):
    """The neutral surface layer: U(h) = (u* / kappa) ln(h / z0), with u* fixed by U(h_ref)."""
    w = Wind(speed=u, profile="log", z0=z0, reference_height=href)
    kappa = 0.4
    u_star = kappa * u / math.log(href / z0)
    assert float(w.speed_at(h)) == pytest.approx(u_star / kappa * math.log(h / z0), rel=1e-12)


def test_profiles_meet_the_reference_speed_and_vanish_at_the_ground():
    for prof in ("power", "log"):
        w = Wind(speed=6, direction=180, profile=prof, reference_height=10)
        assert float(w.speed_at(10.0)) == pytest.approx(6.0)
        assert float(w.speed_at(0.0)) == 0.0 and float(w.speed_at(-3.0)) == 0.0
        h = np.linspace(0, 200, 400)
        assert np.all(np.diff(w.speed_at(h)) >= 0)  # never decreasing with height
    assert float(Wind(speed=6, profile="log", z0=0.5).speed_at(0.3)) == 0.0  # below z0


def test_height_is_above_the_terrain_and_in_metres():
    w = Wind(speed=5, profile="power", exponent=0.2, reference_height=10)
    # points in units of 2 m: z = 30 units over ground at 25 units is 10 m above the ground
    v = w.velocity([[1.0, 2.0, 30.0]], terrain_height=[25.0], scale=2.0)
    np.testing.assert_allclose(v, [[0, -5.0, 0]], atol=1e-12)
    # vectorised: (2, 4, 3) points, (2, 4) ground
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 50, (2, 4, 3))
    ground = rng.uniform(0, 10, (2, 4))
    out = w.velocity(pts, ground)
    assert out.shape == (2, 4, 3)
    np.testing.assert_allclose(out[..., 1], -w.speed_at(pts[..., 2] - ground))


@pytest.mark.parametrize("d, msg", [
    ({"z0": -1}, "wind.z0: must be positive, got -1.0"),
    ({"speed": -2}, "wind.speed: must be >= 0, got -2.0"),
    ({"exponent": 0}, "wind.exponent: must be positive, got 0.0"),
    ({"reference_height": float("nan")}, "wind.reference_height: must be finite"),
    ({"direction": "north"}, "wind.direction: must be a number, got 'north'"),
    ({"speed": True}, "wind.speed: must be a number"),
    ({"profile": "gusty"}, "wind.profile: unknown profile"),
    ({"z0": 12, "reference_height": 10}, "wind.z0: must be below reference_height"),
    ({"gust": 3}, "wind.gust: unknown key"),
])
def test_bad_values_are_refused_in_one_line_naming_the_field(d, msg):
    with pytest.raises(WindError) as e:
        Wind.from_dict(d)
    assert str(e.value).startswith(msg) and "\n" not in str(e.value)
    assert isinstance(e.value, ValueError)
    with pytest.raises(WindError, match="wind: must be a table"):
        Wind.from_dict([5, 90])


def test_round_trip():
    w = Wind(speed=5, direction=225, profile="log", z0=0.1, reference_height=20)
    assert Wind.from_dict(w.to_dict()) == w and Wind.from_dict(None) == Wind()
    with pytest.raises(WindError, match="points"):
        w.velocity([1, 2])
