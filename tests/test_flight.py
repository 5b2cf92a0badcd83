"""swarm.fleet.flight: every leg's trajectory flown in rotorpy, its SE(3) controller and its
Hummingbird model (docs/vehicle-and-trajectories.md). The simulated positions, not the
plan, are checked against the terrain."""

import numpy as np
import pytest

from swarm import random_scenario
from swarm.fleet.flight import FlatOutput, fly, fly_mission, plot_flight
from swarm.strategy.mission import plan_mission
from trajopt import Path, Vehicle, time_parametrize

pytestmark = pytest.mark.slow


def _assert_flown_safely(mission, flights):
    margin = mission.scenario.vehicle.tracking_margin
    for leg, f in zip(mission.legs, flights):
        assert f.exit.startswith("Timeout") or f.exit.startswith("Success"), f.exit
        assert f.t[-1] >= leg.trajectory.duration
        # the tracking margin the legs were planned with covers the error ...
        assert f.max_error <= margin, (f.name, f.max_error)
        # ... so the simulated vehicle stays above the terrain everywhere but where it sets
        # down on a fire that lies on the terrain surface (FlightResult's touchdown zones)
        assert f.min_height >= -1e-9, (f.name, f.min_height)
        assert f.ok


def test_yan2024_flown_in_rotorpy(paper, tmp_path):
    m = plan_mission(paper, seed=0, refine="nlp")
    flights = fly_mission(m)
    _assert_flown_safely(m, flights)
    # planned with clearance + margin and flown within the margin: the nominal clearance
    # holds on the flown path wherever the plan was clear
    for leg, f in zip(m.legs, flights):
        assert f.min_height_all >= -1e-9 and f.n_below == 0  # the paper's fires float
        if leg.refined.feasible:
            assert f.min_slack >= -1e-6, (f.name, f.min_slack)
    rms = [f.rms_error for f in flights]
    assert max(rms) < 0.5
    fig = plot_flight(flights, tmp_path / "flight.png", paper.environment)
    assert (tmp_path / "flight.png").stat().st_size > 10_000
    assert len(fig.axes) == 4


@pytest.mark.parametrize("seed", [2, 5])
def test_random_scenarios_flown_in_rotorpy(seed):
    sc = random_scenario(seed, n_fires=2)
    m = plan_mission(sc, seed=0, preset="constriction", iterations=60)
    flights = fly_mission(m)
    _assert_flown_safely(m, flights)


def test_flat_output_is_the_trajectory_in_metres():
    tr = time_parametrize(Path.straight([0, 0, 0], [20, 10, 5]).dense(), Vehicle(), scale=2.0)
    flat = FlatOutput(tr)
    out = flat.update(1.0)
    np.testing.assert_allclose(out["x"], tr.position(1.0) * 2.0)
    np.testing.assert_allclose(out["x_dot"], tr.velocity(1.0))
    np.testing.assert_allclose(out["x_dddot"], tr.jerk(1.0))
    after = flat.update(tr.duration + 5)
    np.testing.assert_allclose(after["x"], tr.end * 2.0)
    assert not after["x_dot"].any() and not after["x_ddot"].any()


def test_plain_se3_lags_behind_the_drag_compensated_controller():
    """rotorpy's SE3Control as shipped has no drag model: at 10 m/s the Hummingbird's rotor
    drag (~5 m/s^2) leaves it a steady error; the feed-forward removes most of it."""
    tr = time_parametrize(Path.straight([0, 0, 5], [80, 0, 5]).dense(), Vehicle())
    plain = fly(tr, controller="se3")
    comp = fly(tr)
    assert comp.max_error < 0.5 * plain.max_error
    with pytest.raises(ValueError, match="controller"):
        fly(tr, controller="pid")


def test_dryden_gusts_have_the_requested_intensity_and_are_reproducible():
    """rotorpy's Dryden filters as shipped give ~sigma sqrt(dt / (3 pi)) (0.035 m/s for 1 m/s
    at 100 Hz); dryden_gusts hands them the corrected intensities. Measured over 1500 s at
    20 Hz and 2 m (length scales 4.6 m vertical, 15 m horizontal: ~100 correlation times)."""
    from swarm.fleet.flight import dryden_gusts

    state = np.random.get_state()  # noqa: NPY002 (what rotorpy draws from)
    g = dryden_gusts((3.0, 4.0, 0.0), sigma=(1.0, 0.8, 0.4), altitude=2.0, sim_rate=20, seed=3)
    w = np.array([g.update(0.0, None) for _ in range(30_000)])
    assert np.array_equal(np.random.get_state()[1], state[1])  # noqa: NPY002 (untouched)
    np.testing.assert_allclose(w.mean(axis=0), [3.0, 4.0, 0.0], atol=0.3)
    np.testing.assert_allclose(w.std(axis=0), [1.0, 0.8, 0.4], rtol=0.25)
    again = dryden_gusts((3.0, 4.0, 0.0), sigma=(1.0, 0.8, 0.4), altitude=2.0, sim_rate=20,
                         seed=3)
    np.testing.assert_array_equal([again.update(0.0, None) for _ in range(50)], w[:50])


@pytest.mark.parametrize("wind", ["constant", "dryden"])
def test_straight_line_in_5_m_s_wind_within_the_margin(wind):
    """rotorpy's own wind models: a 5 m/s crosswind, constant (rotorpy's ConstantWind) or
    with its Dryden gusts (MIL-F-8785C intensities at 10 m). The drag feed-forward reads the
    wind rotorpy puts in the state, so the controller knows the wind (docs)."""
    from swarm.fleet.flight import dryden_gusts

    veh = Vehicle()
    tr = time_parametrize(Path.straight([0, 0, 10], [100, 0, 10]).dense(), veh)
    still = fly(tr)
    w = (0.0, 5.0, 0.0) if wind == "constant" else dryden_gusts((0.0, 5.0, 0.0), altitude=10)
    f = fly(tr, wind=w)
    assert f.exit.startswith("Timeout") and np.isfinite(f.max_error)
    assert f.max_error <= veh.tracking_margin
    assert f.rms_error >= still.rms_error - 1e-3  # the wind costs some tracking


def test_yan2024_legs_timed_and_flown_in_5_m_s_wind_with_gusts_within_the_margin(paper):
    """The scenario's [wind] (5 m/s from the west) times the legs (the airspeed limit) and is
    flown in rotorpy with its Dryden gusts (swarm.fleet.flight.scenario_wind): every leg tracked
    within tracking_margin; the max and RMS error per leg are docs/vehicle-energy-wind.md's."""
    from swarm.fleet.flight import scenario_wind
    from swarm.scenarios.scenario import load_scenario

    sc = load_scenario({**paper.to_dict(), "wind": {"speed": 5.0, "direction": 270.0}})
    m = plan_mission(sc, seed=0, refine="nlp")
    margin = sc.vehicle.tracking_margin
    for leg in m.legs:
        assert leg.limits.ok and leg.trajectory.solver.wind_speed == 5.0
        f = fly(leg.trajectory, sc.environment, wind=scenario_wind(sc, gusts=True),
                name=f"{leg.source}->{leg.target}")
        assert f.exit.startswith("Timeout") and f.max_error <= margin, (f.name, f.max_error)
        assert f.min_height >= -1e-9


def _hardest_stretch(tr, length, edge=10.0, dt=0.05):
    """The start of the ``length``-s stretch of ``tr`` (away from its first and last ``edge``
    s) over which the planned acceleration changes most: the turns and the climbs over the
    ridges, where the controller's error is largest (the cruise in between is steady)."""
    t = np.arange(0.0, tr.duration, dt)
    a = tr.acceleration(t)
    k = int(round(1.0 / dt))
    change = np.linalg.norm(a[k:] - a[:-k], axis=1)
    inside = (t[:-k] > edge) & (t[:-k] < tr.duration - edge - length)
    i = int(np.argmax(np.where(inside, change, -1.0)))
    return max(edge, float(t[i]) - 0.5 * length + 0.5)


def test_jacksboro_legs_timed_and_flown_in_5_m_s_wind_with_gusts_within_the_margin():
    """jacksboro (a real DEM, 4-12 km legs of 680-1230 s) timed in a 5 m/s westerly and flown
    in rotorpy in that wind plus its Dryden gusts. A whole leg takes 40-100 min to simulate
    here, too slow for the suite: each leg's hardest stretch (the largest change of the
    planned acceleration) and its arrival at the fire are flown, each from the planned state
    (swarm.fleet.flight.window, start="planned"); the whole legs are flown by `python
    experiments/bench_energy.py --fly-legs --scenario jacksboro` (docs/vehicle-energy-
    wind.md)."""
    from swarm import load_scenario
    from swarm.fleet.flight import scenario_wind, window

    sc0 = load_scenario("jacksboro")
    sc = load_scenario({**sc0.to_dict(), "wind": {"speed": 5.0, "direction": 270.0}})
    m = plan_mission(sc, seed=0, refine="nlp")
    margin = sc.vehicle.tracking_margin
    for leg in m.legs:
        tr = leg.trajectory
        assert leg.limits.ok and tr.solver.wind_speed == pytest.approx(5.0)
        t_hard = _hardest_stretch(tr, 4.0)
        # the hardest stretch ends in motion: no settling after it (the flat output would
        # hold its end at rest); the arrival ends at rest on the fire and settles there
        for t0, t1, settle in ((t_hard, t_hard + 4.0, 0.0),
                               (tr.duration - 4.0, tr.duration, 1.0)):
            f = fly(window(tr, t0, t1), sc.environment, wind=scenario_wind(sc, gusts=True),
                    start="planned", settle=settle,
                    name=f"{leg.source}->{leg.target} [{t0:.1f}, {t1:.1f}] s")
            assert f.exit.startswith("Timeout") and f.max_error <= margin, (f.name, f.max_error)
            assert f.min_height >= -1e-9, (f.name, f.min_height)


def test_a_window_flown_from_the_planned_state_starts_on_the_plan():
    """fly(..., start="planned") starts in the trajectory's state (its velocity, the attitude
    and rotor speeds the controller commands there), so a stretch cut out of a leg is
    tracked from its first instant; from hover it would start 10 m/s slow."""
    from swarm.fleet.flight import window

    tr = time_parametrize(Path.straight([0, 0, 10], [200, 0, 10]).dense(), Vehicle())
    w = window(tr, 8.0, 12.0)
    np.testing.assert_allclose(w.position(0.0), tr.position(8.0))
    np.testing.assert_allclose(w.velocity(w.duration), tr.velocity(12.0), atol=1e-9)
    planned = fly(w, start="planned", settle=0.0)
    hover = fly(w, settle=0.0)
    # the steady cruise error of the whole leg there is 0.19 m (the drag feed-forward's)
    assert planned.max_error < 0.25 and hover.max_error > 1.0
    with pytest.raises(ValueError, match="start"):
        fly(w, start="moving")
