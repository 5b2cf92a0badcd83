"""trajopt.motion.energy: the power models against their papers' own figures, and the energy of
timed trajectories (docs/vehicle-energy-wind.md)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trajopt import Path, Vehicle, time_parametrize
from trajopt.motion.energy import (
    ZENG2019,
    ZENG_ZHANG2017,
    Battery,
    EnergyError,
    FixedWingPower,
    RotaryWingPower,
    energy_wh,
    hover_power,
    power_along,
    power_model,
)
from trajopt.motion.trajectory import Trajectory
from trajopt.motion.vehicle import G
from trajopt.motion.wind import Wind

ZENG = RotaryWingPower.zeng2019()


def test_zeng2019_table_i_hover_power():
    """Zeng, Xu & Zhang 2019, Table I: P0 = delta/8 rho s A Omega^3 R^3 = 79.86 W and
    Pi = (1 + k) W^1.5 / sqrt(2 rho A) = 88.63 W, v0 = sqrt(W / (2 rho A)) = 4.03 m/s, so
    hovering costs P0 + Pi = 168.48 W."""
    t = ZENG2019
    assert t["blade_angular_velocity"] * t["rotor_radius"] == pytest.approx(t["rotor_tip_speed"])
    s = t["blade_count"] * t["blade_chord"] / (math.pi * t["rotor_radius"])
    assert s == pytest.approx(t["rotor_solidity"], abs=5e-4)
    assert t["fuselage_flat_plate_area"] / (s * t["rotor_disc_area"]) == \
        pytest.approx(t["fuselage_drag_ratio"], abs=5e-3)
    assert ZENG.blade_profile == pytest.approx(79.86, abs=5e-3)
    assert ZENG.induced == pytest.approx(88.63, abs=5e-3)
    assert ZENG.induced_velocity == pytest.approx(4.03, abs=5e-3)
    assert ZENG.hover == pytest.approx(168.48, abs=1e-2)
    assert float(ZENG.level(0.0)) == pytest.approx(ZENG.hover, rel=1e-12)


def test_zeng2019_speeds_of_maximum_endurance_and_range():
    """The paper's Fig. 3 (Table I's curve): the power is least at V_me ~ 10.2 m/s (maximum
    endurance), the energy per metre at V_mr ~ 18.3 m/s (maximum range, where the line
    through the origin is tangent to P(V)); 10.21 and 18.29 m/s computed from Table I."""
    vme, vmr = ZENG.max_endurance_speed(), ZENG.max_range_speed()
    assert vme == pytest.approx(10.2, abs=0.05)
    assert vmr == pytest.approx(18.3, abs=0.05)
    # tangency: at V_mr the derivative of P equals P / V
    h = 1e-4
    dP = float(ZENG.level(vmr + h) - ZENG.level(vmr - h)) / (2 * h)
    assert dP == pytest.approx(float(ZENG.level(vmr)) / vmr, rel=1e-4)
    # the least power, and it is below hover: forward flight at V_me is cheaper
    assert float(ZENG.level(vme)) == pytest.approx(126.0, abs=0.05)
    assert float(ZENG.level(vme)) < ZENG.hover


def test_zeng2019_power_grows_as_v_cubed_at_high_speed():
    """Eq. 12 for V >> v0: the induced term vanishes like Pi v0 / V, the parasite term wins."""
    V = 60.0
    approx = (ZENG.blade_profile * (1 + 3 * V**2 / 120**2) + ZENG.induced * 4.0285 / V
              + 0.5 * 0.6 * 1.225 * 0.05 * 0.503 * V**3)
    assert float(ZENG.level(V)) == pytest.approx(approx, rel=1e-3)


def test_zeng_zhang2017_fixed_wing_drag_polar():
    """Zeng & Zhang 2017: with their c1 = 9.26e-4 and c2 = 2250, P(V) = c1 V^3 + c2 / V is
    least, 100 W, at V_me = (c2 / 3 c1)^(1/4) = 30 m/s; V_mr = (c2 / c1)^(1/4) = 39.5 m/s."""
    fw = FixedWingPower(**ZENG_ZHANG2017, weight=10 * G)
    assert fw.max_endurance_speed() == pytest.approx(30.0, abs=0.01)
    assert float(fw.level(30.0)) == pytest.approx(100.0, abs=0.01)
    assert fw.max_range_speed() == pytest.approx(39.48, abs=0.01)
    v = np.linspace(5, 80, 2000)
    assert v[np.argmin(fw.level(v))] == pytest.approx(fw.max_endurance_speed(), abs=0.05)
    assert v[np.argmin(fw.level(v) / v)] == pytest.approx(fw.max_range_speed(), abs=0.05)


def test_vehicle_default_is_zeng_table_i_behind_its_drive():
    v = Vehicle()
    m = power_model(v)
    assert isinstance(m, RotaryWingPower)
    for f in ("blade_profile", "induced", "tip_speed", "induced_velocity", "parasite", "weight"):
        assert getattr(m, f) == pytest.approx(getattr(ZENG, f), rel=1e-12), f
    assert hover_power(v) == pytest.approx(ZENG.hover / v.drive_efficiency)
    assert Battery.of(v).available_wh == pytest.approx(100 * 0.9 * 0.8)


def test_fixed_wing_vehicle_drag_polar_from_its_wing():
    v = Vehicle(kind="fixed_wing", min_speed=10, min_turn_radius=40, cruise_speed=14,
                max_speed=20, wing_area=0.6, aspect_ratio=9, oswald_efficiency=0.85,
                zero_lift_drag=0.025, mass=3.0)
    m = power_model(v)
    assert isinstance(m, FixedWingPower)
    rho, S, W = 1.225, 0.6, 3.0 * G
    assert m.c1 == pytest.approx(0.5 * rho * 0.025 * S)
    assert m.c2 == pytest.approx(2 * W**2 / (math.pi * 0.85 * 9 * rho * S))
    # the lift coefficient at V_me is the classical sqrt(3 C_D0 pi e AR)
    vme = m.max_endurance_speed()
    cl = 2 * W / (rho * S * vme**2)
    assert cl == pytest.approx(math.sqrt(3 * 0.025 * math.pi * 0.85 * 9), rel=1e-9)


@settings(max_examples=80, deadline=None)
@given(st.floats(0, 40), st.floats(-6, 6), st.floats(0, 1))
def test_power_is_positive_and_continuous(vh, vz, rec):
    m = RotaryWingPower.from_vehicle(Vehicle(descent_recovery=rec))
    p = float(m(vh, vz))
    assert p >= m.blade_profile / m.efficiency - 1e-9 and p > 0
    eps = 1e-7
    for dv, dz in ((eps, 0), (0, eps), (0, -eps)):
        assert abs(float(m(vh + dv, vz + dz)) - p) < 1e-3


def test_climb_adds_mgv_and_descent_follows_descent_recovery():
    v = Vehicle(drive_efficiency=1.0)
    m = power_model(v)
    assert float(m(5.0, 2.0)) == pytest.approx(float(m.level(5.0)) + v.weight * 2.0)
    assert float(m(5.0, -2.0)) == pytest.approx(float(m.level(5.0)))  # default: no credit
    half = power_model(Vehicle(drive_efficiency=1.0, descent_recovery=0.5))
    assert float(half(5.0, -2.0)) == pytest.approx(float(m.level(5.0)) - 0.5 * v.weight * 2)
    full = power_model(Vehicle(drive_efficiency=1.0, descent_recovery=1.0))
    assert float(full(0.0, -30.0)) == pytest.approx(m.blade_profile)  # floored at P0


def _hover(seconds, at=(0.0, 0.0, 5.0), scale=1.0):
    z = np.zeros((2, 3))
    return Trajectory(np.array([0.0, seconds]), np.array([at, at]), z, z, scale)


def test_the_wh_of_a_hover_is_its_power_times_its_time():
    v = Vehicle()
    assert energy_wh(_hover(600.0), v) == pytest.approx(hover_power(v) * 600 / 3600, rel=1e-12)
    # hold_s adds the same hover at the end of a trajectory
    assert energy_wh(_hover(100.0), v, hold_s=500) == pytest.approx(energy_wh(_hover(600.0), v))
    # a point leg (one knot) costs nothing
    one = Trajectory(np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3)), np.zeros((1, 3)))
    assert energy_wh(one, v) == 0.0


def test_hovering_in_wind_costs_the_power_of_flying_at_the_wind_speed():
    v = Vehicle()
    w = Wind(speed=8.0, direction=200)
    e = energy_wh(_hover(360.0), v, wind=w)
    assert e == pytest.approx(float(power_model(v)(8.0)) * 360 / 3600, rel=1e-12)
    assert e < energy_wh(_hover(360.0), v)  # 8 m/s of airspeed needs less than hover


def test_a_climb_adds_m_g_dz():
    """Vertical leg from rest to rest: the climb costs W dz / efficiency on top of what the same
    motion costs without the climb term (descent_recovery = 1 makes the term odd in v_z)."""
    veh = Vehicle(descent_recovery=1.0)
    dz = 40.0
    up = time_parametrize(Path.straight([0, 0, 10], [0, 0, 10 + dz]).dense(), veh)
    down = time_parametrize(Path.straight([0, 0, 10 + dz], [0, 0, 10]).dense(), veh)
    e_up, e_down = energy_wh(up, veh), energy_wh(down, veh)
    m = power_model(veh)
    t = up.sample(0.001)
    level_only = float(np.trapezoid(m.level(np.zeros_like(t)), t)) / m.efficiency / 3600
    assert e_up - level_only == pytest.approx(veh.weight * dz / m.efficiency / 3600, rel=1e-4)
    # a descent of the same profile (slower: 3 m/s down) credits W dz in full at recovery 1
    t = down.sample(0.001)
    level_down = float(np.trapezoid(m.level(np.zeros_like(t)), t)) / m.efficiency / 3600
    assert level_down - e_down == pytest.approx(veh.weight * dz / m.efficiency / 3600, rel=1e-4)
    # at the default recovery 0 the descent costs the level (hover) power
    d0 = Vehicle()
    assert energy_wh(down, d0) == pytest.approx(level_down, rel=1e-4)


def test_energy_quadrature_matches_a_fine_sum_on_a_real_leg():
    veh = Vehicle()
    p = Path.straight([0, 0, 2], [60, 30, 20]).dense()
    tr = time_parametrize(p, veh, scale=1.5)
    w = Wind(speed=5, direction=90, profile="log")
    e = energy_wh(tr, veh, wind=w)
    t = tr.sample(0.0005)
    fine = float(np.trapezoid(power_along(tr, veh, t, wind=w), t)) / 3600
    va0 = tr.velocity(0.0) - w.velocity(tr.position(0.0), 0.0, 1.5)
    va1 = tr.velocity(tr.duration) - w.velocity(tr.position(tr.duration), 0.0, 1.5)
    fine += 0.5 * veh.mass * (va1 @ va1 - va0 @ va0) / veh.drive_efficiency / 3600
    assert e == pytest.approx(fine, rel=1e-6)


def test_the_power_uses_the_airspeed_in_a_head_and_a_tail_wind():
    """At 10 m/s ground speed along +x, a 5 m/s wind from the east is 15 m/s of airspeed and
    one from the west 5 m/s. On Zeng's U-shaped curve both cost more than 10 m/s (the
    minimum is at 10.2 m/s), the slow tailwind side the most: with the timing fixed, a
    tailwind does not save energy on a rotorcraft."""
    veh = Vehicle()
    tr = time_parametrize(Path.straight([0, 0, 20], [300, 0, 20]).dense(), veh)
    mid = tr.duration / 2
    vg = float(tr.speed(mid))
    assert vg == pytest.approx(10.0, rel=3e-3)  # the profile plans at 99.8 % of cruise
    m = power_model(veh)
    head, tail = Wind(speed=5, direction=90), Wind(speed=5, direction=270)
    assert float(power_along(tr, veh, mid, head)) == pytest.approx(float(m(vg + 5)), rel=1e-9)
    assert float(power_along(tr, veh, mid, tail)) == pytest.approx(float(m(vg - 5)), rel=1e-9)
    still = energy_wh(tr, veh)
    assert energy_wh(tr, veh, wind=tail) > energy_wh(tr, veh, wind=head) > still


def test_battery_budget():
    b = Battery.of(Vehicle(battery_wh=80, battery_usable=0.95, battery_reserve=0.25))
    assert b.usable_wh == pytest.approx(76.0) and b.available_wh == pytest.approx(57.0)
    assert b.suffices(57.0) and not b.suffices(57.1)
    assert float(b.state_of_charge(57.0)) == pytest.approx(0.25)


def test_bad_input_names_the_argument():
    with pytest.raises(EnergyError, match="hold_s"):
        energy_wh(_hover(10.0), Vehicle(), hold_s=-1)
    with pytest.raises(EnergyError, match="trajectory"):
        energy_wh([1, 2], Vehicle())
    with pytest.raises(EnergyError, match="vehicle"):
        power_model({"kind": "multirotor"})
    fw = Vehicle(kind="fixed_wing", min_speed=10, min_turn_radius=40, cruise_speed=14,
                 max_speed=20)
    with pytest.raises(EnergyError, match="hold_s"):
        energy_wh(_hover(10.0), fw, hold_s=5)
