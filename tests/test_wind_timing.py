"""Timing in the wind: the airspeed limit with ground velocity = air velocity + wind, checked
by finite differences; the scenario's [wind] table (docs/vehicle-energy-wind.md)."""

import math

import numpy as np
import pytest

from swarm.scenarios.scenario import ScenarioError, load_scenario
from trajopt import Path, Vehicle, time_parametrize
from trajopt.motion.timing import ground_speed_bound
from trajopt.motion.trajectory import Trajectory, check_limits
from trajopt.motion.wind import Wind

VEH = Vehicle()
LINE = Path.straight([0, 0, 10], [400, 0, 10]).dense()  # 400 m east at 10 m


def _cruise_ground_speed(tr):
    """The ground speed in the middle of a straight leg (where it cruises)."""
    return float(tr.speed(0.5 * tr.duration))


def test_a_leg_upwind_takes_longer_than_in_still_air_and_downwind_less():
    still = time_parametrize(LINE, VEH)
    head = time_parametrize(LINE, VEH, wind=Wind(speed=5, direction=90))   # from the east
    tail = time_parametrize(LINE, VEH, wind=Wind(speed=5, direction=270))  # from the west
    assert head.duration > still.duration > tail.duration
    f = 0.998 * VEH.cruise_speed  # the programme plans at PLAN_FACTOR of the limit
    # cruise over the ground at V - 5 upwind, V + 5 downwind: the airspeed is V either way
    assert _cruise_ground_speed(head) == pytest.approx(f - 5, rel=2e-3)
    assert _cruise_ground_speed(tail) == pytest.approx(f + 5, rel=2e-3)
    assert _cruise_ground_speed(still) == pytest.approx(f, rel=2e-3)
    # the 400 m at 5 m/s instead of 10: close to twice as long (the ends accelerate)
    assert 1.7 < head.duration / still.duration < 2.0
    assert head.solver.wind_speed == pytest.approx(5.0)
    for tr, w in ((head, Wind(5, 90)), (tail, Wind(5, 270)), (still, None)):
        rep = tr.check(VEH, speed=VEH.cruise_speed, wind=w)
        assert rep.ok, rep.violations


def test_a_crosswind_leaves_the_ground_speed_of_the_exact_bound():
    # w_t + sqrt(V^2 - w_c^2) with a 6 m/s crosswind from the north and V = 10
    tr = time_parametrize(LINE, VEH, wind=Wind(speed=6, direction=0))
    f = 0.998 * VEH.cruise_speed
    assert _cruise_ground_speed(tr) == pytest.approx(math.sqrt(f**2 - 36), rel=2e-3)
    # the bound itself, against a brute-force search of |P' c - w| <= V
    rng = np.random.default_rng(3)
    for _ in range(50):
        d = rng.normal(size=3)
        w = rng.normal(size=3) * 3
        V = float(np.linalg.norm(w)) + rng.uniform(0.5, 5)
        c = float(ground_speed_bound(d, w, V))
        grid = np.linspace(0, 3 * c + 10, 200001)
        ok = np.linalg.norm(grid[:, None] * d - w, axis=1) <= V
        assert grid[ok].max() == pytest.approx(c, abs=2 * grid[1])
        assert np.linalg.norm(c * d - w) == pytest.approx(V, rel=1e-9)


def test_the_check_measures_the_airspeed_and_catches_a_perturbed_trajectory():
    w = Wind(speed=5, direction=270)
    tail = time_parametrize(LINE, VEH, wind=w)
    # over the ground it flies 15 m/s, above max_speed 12: only the wind makes that legal
    assert not tail.check(VEH).ok
    rep = tail.check(VEH, wind=w)
    assert rep.ok and rep.max_ground_speed > VEH.max_speed
    assert rep.max_speed == pytest.approx(0.998 * VEH.cruise_speed, rel=2e-3)
    # the same trajectory sped up by 3 %: the airspeed passes the cruise limit, and the
    # finite-difference check (positions and times only) says so
    k = 1.03
    fast = Trajectory(tail.times / k, tail.positions, tail.velocities * k,
                      tail.accelerations * k * k, tail.scale)
    bad = check_limits(fast.sample(0.01), fast.position(fast.sample(0.01)), VEH,
                       speed=VEH.cruise_speed, wind=w)
    assert not bad.ok and "max_speed" in bad.violations[0]
    # a still-air profile flown into a headwind: the airspeed is ground speed + 5
    still = time_parametrize(LINE, VEH)
    rep = still.check(VEH, wind=Wind(speed=5, direction=90))
    assert not rep.ok and rep.max_speed == pytest.approx(rep.max_ground_speed + 5, rel=1e-3)


def test_a_profile_wind_over_hills_keeps_the_airspeed_along_a_climbing_leg():
    """A power-law wind over Gaussian hills: the wind grows with the height above the
    ground under the leg; the timing's bound and the independent check agree."""
    from trajopt.terrains.terrain import GaussianHills, Hill

    hills = GaussianHills((Hill((150.0, 20.0), 60.0, (40.0, 40.0)),), 0.0)
    samples = Path([0, 0, 5], [300, 0, 20], [[100, 10, 70], [200, 30, 90]]).dense()
    w = Wind(speed=6, direction=250, profile="power", exponent=0.2)
    tr = time_parametrize(samples, VEH, wind=w, terrain=hills.height)
    assert tr.solver.success
    rep = tr.check(VEH, speed=VEH.cruise_speed, wind=w, terrain=hills.height)
    assert rep.ok, rep.violations
    # it cruises at the limit in that wind: 3 % below the limit is exceeded
    assert not tr.check(VEH, speed=VEH.cruise_speed * 0.97, wind=w, terrain=hills.height).ok


def test_a_fixed_wing_keeps_its_stall_margin_in_the_air_and_crosses_the_ends_at_cruise():
    fw = Vehicle(kind="fixed_wing", min_speed=12, min_turn_radius=30, cruise_speed=18,
                 max_speed=25)
    for w in (Wind(speed=6, direction=90), Wind(speed=6, direction=270)):
        tr = time_parametrize(LINE, fw, wind=w)
        rep = tr.check(fw, wind=w)
        assert tr.solver.success and rep.ok, rep.violations
        air0 = np.linalg.norm(tr.velocities[0] - w.velocity(tr.positions[0]))
        assert air0 == pytest.approx(18, rel=3e-3)  # through the ends at cruise airspeed


def test_a_wind_above_the_airspeed_limit_is_reported_not_hidden():
    tr = time_parametrize(LINE, VEH, wind=Wind(speed=11, direction=90))
    assert not tr.solver.success and tr.solver.status == "infeasible"
    assert "exceeds the airspeed limit" in tr.solver.message


# -- the scenario's [wind] -----------------------------------------------------------------


def _with_wind(wind):
    d = load_scenario("yan2024").to_dict()
    d["wind"] = wind
    return d


def test_the_wind_table_is_loaded_written_and_read_back():
    import tomllib

    sc = load_scenario(_with_wind({"speed": 5, "direction": 270, "profile": "log", "z0": 0.1}))
    assert sc.wind == Wind(speed=5.0, direction=270.0, profile="log", z0=0.1)
    assert load_scenario(tomllib.loads(sc.to_toml())).wind == sc.wind
    assert load_scenario("yan2024").wind.calm and load_scenario("yan2024").in_wind == {}
    assert set(sc.in_wind) == {"wind", "terrain"}
    # the spread engine's weather is the same wind: its 10 m speed and direction
    wx = sc.weather()
    assert wx.wind_speed == pytest.approx(5.0) and wx.wind_from == 270.0
    sc2 = load_scenario(_with_wind({"speed": 4, "profile": "power", "reference_height": 20}))
    assert sc2.weather().wind_speed == pytest.approx(4 * 0.5 ** (1 / 7))


@pytest.mark.parametrize("wind, message", [
    ({"speed": -1}, "wind.speed: must be >= 0, got -1"),
    ({"speed": "fast"}, "wind.speed: must be a number, got 'fast'"),
    ({"profile": "cubic"}, "wind.profile: unknown profile"),
    ({"gusts": 3}, "wind.gusts: unknown key"),
    ({"z0": 12}, "wind.z0: must be below reference_height"),
    ({"exponent": 0}, "wind.exponent: must be positive"),
    ([1, 2], "wind: must be a table"),
])
def test_bad_wind_tables_are_refused_in_one_line(wind, message):
    with pytest.raises(ScenarioError) as e:
        load_scenario(_with_wind(wind))
    assert message in str(e.value) and "\n" not in str(e.value)


def test_the_command_refuses_a_bad_wind_with_exit_2(tmp_path, capsys):
    from swarm.cli import main

    sc = load_scenario("yan2024")
    f = tmp_path / "windy.toml"
    text = sc.to_toml()
    assert "[wind]\nspeed = 0\n" in text
    f.write_text(text.replace("[wind]\nspeed = 0\n", "[wind]\nspeed = -3\n"))
    assert main(["assess", "--scenario", str(f)]) == 2
    err = capsys.readouterr().err
    assert "wind.speed: must be >= 0" in err and "Traceback" not in err


def test_a_mission_in_wind_times_its_legs_in_the_air():
    sc = load_scenario(_with_wind({"speed": 4, "direction": 200}))
    from swarm.strategy.mission import plan_mission

    m = plan_mission(sc, refine="none", iterations=10, particles=8)
    calm = plan_mission(load_scenario("yan2024"), refine="none", iterations=10, particles=8)
    for leg in m.legs:
        assert leg.limits.ok and leg.trajectory.solver.wind_speed == pytest.approx(4.0)
        assert leg.trajectory.check(sc.vehicle, **sc.in_wind).ok
    # yan2024's legs are short and steep: where the climb or the acceleration binds, the
    # wind changes nothing; where the airspeed does, the leg's duration moves
    changed = [abs(a.duration - b.duration) / b.duration for a, b in zip(m.legs, calm.legs)]
    assert max(changed) > 1e-2
