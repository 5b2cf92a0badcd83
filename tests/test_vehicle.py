"""trajopt.vehicle: the [vehicle] table (docs/vehicle-and-trajectories.md) and Scenario.vehicle."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm import load_scenario
from swarm.scenario import ScenarioError
from trajopt.vehicle import Vehicle, VehicleError

DEFAULTS = {"kind": "multirotor", "max_speed": 12.0, "cruise_speed": 10.0, "max_accel": 3.0,
            "max_climb_rate": 4.0, "max_descent_rate": 3.0, "min_speed": 0.0,
            "min_turn_radius": 0.0, "tracking_margin": 1.0}


def test_defaults_are_the_documented_survey_quadrotor():
    assert Vehicle().to_dict() == DEFAULTS
    assert Vehicle.from_dict({}) == Vehicle() == Vehicle.from_dict(None)
    assert not Vehicle().fixed_wing and Vehicle().max_climb_angle == pytest.approx(math.pi / 2)


@pytest.mark.parametrize("d, key", [
    ({"max_speed": -1}, "vehicle.max_speed"),
    ({"max_speed": 0}, "vehicle.max_speed"),
    ({"max_accel": float("nan")}, "vehicle.max_accel"),
    ({"max_climb_rate": float("inf")}, "vehicle.max_climb_rate"),
    ({"max_descent_rate": "fast"}, "vehicle.max_descent_rate"),
    ({"cruise_speed": 13}, "vehicle.cruise_speed"),
    ({"tracking_margin": -0.1}, "vehicle.tracking_margin"),
    ({"min_speed": 2}, "vehicle.min_speed"),            # a multirotor hovers
    ({"min_turn_radius": 5}, "vehicle.min_turn_radius"),
    ({"kind": "blimp"}, "vehicle.kind"),
    ({"kind": 3}, "vehicle.kind"),
    ({"max_speed": True}, "vehicle.max_speed"),
    ({"wingspan": 2}, "vehicle.wingspan"),
    ({"kind": "fixed_wing", "min_turn_radius": 30}, "vehicle.min_speed"),
    ({"kind": "fixed_wing", "min_speed": 8}, "vehicle.min_turn_radius"),
    ({"kind": "fixed_wing", "min_speed": 11, "min_turn_radius": 30}, "vehicle.cruise_speed"),
    # issue 20: unit slips ran for minutes into an exhausted memory; refused on load
    ({"max_speed": 1e9, "cruise_speed": 1e9}, "vehicle.max_speed: must lie in"),
    ({"max_speed": 1e-9, "cruise_speed": 1e-9}, "vehicle.max_speed: must lie in"),
    ({"cruise_speed": 1e-9}, "vehicle.cruise_speed: must lie in"),
    ({"max_accel": 1e-6}, "vehicle.max_accel: must lie in"),
    ({"max_climb_rate": 1e-9}, "vehicle.max_climb_rate: must lie in"),
    ({"max_descent_rate": 0.01}, "vehicle.max_descent_rate: must lie in"),
    ({"tracking_margin": 1e6}, "vehicle.tracking_margin: must lie in"),
])
def test_bad_values_are_refused_in_one_line_naming_the_key(d, key):
    with pytest.raises(VehicleError, match=key.replace(".", r"\.")) as e:
        Vehicle.from_dict(d)
    assert "\n" not in str(e.value) and isinstance(e.value, ValueError)


def test_fixed_wing():
    fw = Vehicle.from_dict({"kind": "fixed_wing", "max_speed": 25, "cruise_speed": 18,
                            "min_speed": 12, "min_turn_radius": 40, "max_climb_rate": 3})
    assert fw.fixed_wing and fw.max_climb_angle == pytest.approx(math.asin(3 / 18))
    assert Vehicle.from_dict(fw.to_dict()) == fw


@settings(max_examples=60, deadline=None)
@given(st.floats(0.5, 40), st.floats(0.1, 1.0), st.floats(0.1, 20), st.floats(0.1, 10),
       st.floats(0.1, 10), st.floats(0, 5))
def test_round_trip(vmax, frac, acc, up, down, margin):
    v = Vehicle(max_speed=vmax, cruise_speed=vmax * frac, max_accel=acc, max_climb_rate=up,
                max_descent_rate=down, tracking_margin=margin)
    assert Vehicle.from_dict(v.to_dict()) == v


def test_scenario_carries_the_vehicle_actually_used(paper):
    assert paper.vehicle == Vehicle()
    assert paper.to_dict()["vehicle"] == DEFAULTS  # defaults filled in
    d = paper.to_dict()
    d["vehicle"] = {"max_speed": 15, "cruise_speed": 8}
    sc = load_scenario(d)
    assert sc.vehicle.cruise_speed == 8 and sc.vehicle.max_accel == 3.0
    assert sc.to_dict()["vehicle"]["max_accel"] == 3.0
    # TOML round trip keeps it
    again = load_scenario(sc.to_dict())
    assert again.vehicle == sc.vehicle
    import tomllib

    assert tomllib.loads(sc.to_toml())["vehicle"]["cruise_speed"] == 8


def test_scenario_file_with_a_bad_vehicle(tmp_path, paper):
    text = paper.to_toml().replace("cruise_speed = 10", "cruise_speed = -3")
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ScenarioError, match=r"bad\.toml: vehicle\.cruise_speed: must be positive"):
        load_scenario(f)
