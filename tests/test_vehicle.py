"""trajopt.motion.vehicle: the [vehicle] table (docs/vehicle-and-trajectories.md) and Scenario.vehicle."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from swarm import load_scenario
from swarm.scenarios.scenario import ScenarioError
from trajopt.motion.vehicle import ENERGY_KEYS, G, Vehicle, VehicleError

DEFAULTS = {"kind": "multirotor", "max_speed": 12.0, "cruise_speed": 10.0, "max_accel": 3.0,
            "max_climb_rate": 4.0, "max_descent_rate": 3.0, "min_speed": 0.0,
            "min_turn_radius": 0.0, "tracking_margin": 1.0,
            # energy (docs/vehicle-energy-wind.md): Zeng, Xu & Zhang 2019's Table I rotorcraft
            # behind an 80 % drive, a 100 Wh battery, 90 % usable, 20 % reserve
            "mass": 20.0 / G, "battery_wh": 100.0, "battery_usable": 0.9,
            "battery_reserve": 0.2, "drive_efficiency": 0.8, "air_density": 1.225,
            "rotor_disc_area": 0.503, "rotor_tip_speed": 120.0, "rotor_solidity": 0.05,
            "profile_drag_coefficient": 0.012, "induced_power_factor": 0.1,
            "fuselage_drag_area": 0.6 * 0.05 * 0.503, "descent_recovery": 0.0,
            "wing_area": 0.5, "aspect_ratio": 8.0, "oswald_efficiency": 0.8,
            "zero_lift_drag": 0.03}


def test_defaults_are_the_documented_survey_quadrotor():
    assert Vehicle().to_dict() == DEFAULTS
    assert set(ENERGY_KEYS) == set(DEFAULTS) - {
        "kind", "max_speed", "cruise_speed", "max_accel", "max_climb_rate",
        "max_descent_rate", "min_speed", "min_turn_radius", "tracking_margin"}
    assert Vehicle().weight == pytest.approx(20.0) and Vehicle().usable_wh == pytest.approx(72)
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
    ({"mass": 0}, "vehicle.mass"),
    ({"battery_wh": -5}, "vehicle.battery_wh"),
    ({"battery_usable": 1.2}, "vehicle.battery_usable"),
    ({"battery_usable": 0}, "vehicle.battery_usable"),
    ({"battery_reserve": 1.0}, "vehicle.battery_reserve"),
    ({"battery_reserve": -0.1}, "vehicle.battery_reserve"),
    ({"drive_efficiency": 1.5}, "vehicle.drive_efficiency"),
    ({"descent_recovery": 2}, "vehicle.descent_recovery"),
    ({"rotor_disc_area": 0}, "vehicle.rotor_disc_area"),
    ({"induced_power_factor": -0.1}, "vehicle.induced_power_factor"),
    ({"air_density": float("nan")}, "vehicle.air_density"),
    ({"oswald_efficiency": 0}, "vehicle.oswald_efficiency"),
    ({"wing_area": "big"}, "vehicle.wing_area"),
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
