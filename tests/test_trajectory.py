"""trajopt.motion.timing and trajopt.motion.trajectory: minimum-time profiles under vehicle limits, C^2
trajectories, the finite-difference limit check and the toppra cross-check
(docs/vehicle-and-trajectories.md)."""

import json

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarm import random_scenario
from swarm.planning.planner import plan_leg
from swarm.strategy.mission import plan_mission
from trajopt import Path, Trajectory, Vehicle, check_limits, time_parametrize
from trajopt.motion.timing import PLAN_FACTOR, TimingError, toppra_reference
from trajopt.motion.trajectory import TrajectoryError


def line(a, b, n=400):
    return np.linspace(a, b, n)


def test_straight_line_is_accelerate_cruise_brake():
    """Bang-cruise-bang: T = L / v + v / a exactly (L = 100 m, v = 10, a = 3)."""
    v = Vehicle()
    tr = time_parametrize(line([0, 0, 0], [100, 0, 0]), v, plan_factor=1.0)
    assert tr.duration == pytest.approx(100 / 10 + 10 / 3, rel=2e-3)
    assert tr.solver.success and tr.solver.status == "optimal"
    np.testing.assert_allclose(tr.velocity(0.0), 0, atol=1e-9)    # starts at rest
    np.testing.assert_allclose(tr.velocity(tr.duration), 0, atol=1e-3)  # ends at rest
    np.testing.assert_allclose(tr.position(tr.duration), [100, 0, 0], atol=1e-9)
    assert tr.speed(tr.duration / 2) == pytest.approx(10, rel=2e-3)


def test_climb_and_descent_rates_bind():
    v = Vehicle()
    up = time_parametrize(line([0, 0, 0], [0, 0, 40]), v, plan_factor=1.0)
    assert up.duration == pytest.approx(40 / 4 + 4 / 3, rel=3e-3)
    down = time_parametrize(line([0, 0, 40], [0, 0, 0]), v, plan_factor=1.0)
    assert down.duration == pytest.approx(40 / 3 + 3 / 3, rel=3e-3)
    assert up.check(v).max_climb <= 4 * (1 + 1e-3)
    assert down.check(v).max_descent <= 3 * (1 + 1e-3)


def test_turns_slow_down_to_the_centripetal_limit():
    """A circle of radius 5 m: |v|^2 / r <= 3 gives v = sqrt(15) = 3.87 m/s mid-turn."""
    th = np.linspace(0, 2 * np.pi, 2001)
    q = np.c_[5 * np.cos(th) - 5, 5 * np.sin(th), np.zeros_like(th)]
    tr = time_parametrize(q, Vehicle())
    assert tr.speed(tr.duration / 2) == pytest.approx(np.sqrt(15), rel=0.01)
    assert tr.check(Vehicle()).ok


def test_scale_converts_units_to_si():
    v = Vehicle()
    metres = time_parametrize(line([0, 0, 0], [300, 40, 20]), v)
    km = time_parametrize(line([0, 0, 0], [0.3, 0.04, 0.02]), v, scale=1000.0)
    assert km.duration == pytest.approx(metres.duration, rel=1e-6)
    # the same problem in other units: equal to the solver's tolerance
    np.testing.assert_allclose(km.position(3.0) * 1000, metres.position(3.0), atol=1e-4)
    np.testing.assert_allclose(km.velocity(3.0), metres.velocity(3.0), atol=1e-4)
    assert km.check(v).ok


def test_trajectory_is_c2_with_jerk_and_snap():
    env = random_scenario(5).environment
    sc = random_scenario(5)
    plan = plan_leg(env, sc.start, sc.fires[0].position, "constriction", seed=0)
    tr = time_parametrize(plan.path.dense(), Vehicle())
    tk = tr.times[1:-1]
    eps = 1e-9
    for f in (tr.position, tr.velocity, tr.acceleration):
        left, right = f(tk - eps), f(tk + eps)
        scale = np.abs(f(tr.times)).max() + 1.0
        assert np.abs(left - right).max() < 1e-5 * scale, f.__name__
    assert np.all(np.isfinite(tr.jerk(tr.sample(0.01))))
    assert np.all(np.isfinite(tr.snap(tr.sample(0.01))))
    # velocity is the derivative of position (SI), acceleration that of velocity
    t = np.linspace(0.1, tr.duration - 0.1, 50)
    h = 1e-5
    np.testing.assert_allclose((tr.position(t + h) - tr.position(t - h)) / (2 * h),
                               tr.velocity(t), atol=1e-4)
    np.testing.assert_allclose((tr.velocity(t + h) - tr.velocity(t - h)) / (2 * h),
                               tr.acceleration(t), atol=1e-3)
    np.testing.assert_allclose((tr.acceleration(t + h) - tr.acceleration(t - h)) / (2 * h),
                               tr.jerk(t), atol=0.05 * np.abs(tr.jerk(t)).max() + 1e-3)


def test_round_trip_through_the_dict_is_the_same_curve():
    tr = time_parametrize(Path.straight([0, 0, 0], [30, 20, 10]).dense(), Vehicle(), scale=2.0)
    d = json.loads(json.dumps(tr.to_dict()))
    assert set(d) >= {"duration", "t", "position", "velocity", "acceleration"}
    back = Trajectory.from_dict(d, scale=2.0)
    t = np.linspace(0, tr.duration, 333)
    np.testing.assert_array_equal(back.position(t), tr.position(t))
    np.testing.assert_array_equal(back.acceleration(t), tr.acceleration(t))
    with pytest.raises(TrajectoryError, match="scale"):
        tr.to_dict(scale=1.0)


def test_check_limits_catches_a_trajectory_too_fast_for_the_vehicle():
    v = Vehicle()
    tr = time_parametrize(line([0, 0, 0], [100, 0, 0]), v)
    t = tr.sample(0.02)
    assert check_limits(t, tr.position(t), v).ok
    fast = check_limits(t / 1.5, tr.position(t), v)  # 1.5x speed, 2.25x acceleration
    assert not fast.ok and any(s.startswith("max_speed") for s in fast.violations)
    assert any(s.startswith("max_accel") for s in fast.violations)
    slow = Vehicle(max_speed=12, cruise_speed=5, max_accel=3)
    assert not check_limits(t, tr.position(t), slow, speed=5).ok


def test_fixed_wing_flies_through_at_cruise_above_min_speed():
    fw = Vehicle(kind="fixed_wing", max_speed=25, cruise_speed=18, min_speed=12,
                 min_turn_radius=40, max_accel=4, max_climb_rate=3, max_descent_rate=4)
    th = np.linspace(0, np.pi / 2, 800)
    q = np.c_[120 * np.sin(th), 120 * (1 - np.cos(th)), 5 * th]
    tr = time_parametrize(q, fw)
    assert tr.solver.success
    # at cruise (the profile's ceiling, planned at PLAN_FACTOR of it)
    assert tr.solver.start_speed == pytest.approx(18 * PLAN_FACTOR, rel=1e-4)
    assert tr.solver.end_speed == pytest.approx(18 * PLAN_FACTOR, rel=1e-4)
    rep = tr.check(fw)
    assert rep.ok and rep.min_speed >= 12 * (1 - 1e-3)
    # a turn tighter than v_min^2 / a_max (36 m) cannot be flown: reported, never hidden
    tight = np.c_[10 * np.sin(th), 10 * (1 - np.cos(th)), 0 * th]
    bad = time_parametrize(tight, fw)
    assert not bad.solver.success and "limits" in bad.solver.message


def test_point_leg_and_bad_input():
    tr = time_parametrize(np.zeros((10, 3)), Vehicle())
    assert tr.duration == 0 and tr.solver.status == "trivial"
    np.testing.assert_array_equal(tr.position([0.0, 5.0]), 0)
    with pytest.raises(TimingError, match="scale"):
        time_parametrize(line([0, 0, 0], [1, 0, 0]), Vehicle(), scale=0)
    with pytest.raises(TimingError, match="speed"):
        time_parametrize(line([0, 0, 0], [1, 0, 0]), Vehicle(), speed=20)
    with pytest.raises(TimingError, match="samples"):
        time_parametrize(np.zeros((4, 2)), Vehicle())
    with pytest.raises(TimingError, match="samples"):
        time_parametrize([[0, 0, np.nan], [1, 1, 1]], Vehicle())
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        Trajectory([0, 1, 1], np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)))


@pytest.mark.parametrize("seed", range(3))
def test_a_tight_wiggle_is_timed_finite_and_within_limits(seed):
    """A path of 60 random steps of a millimetre allows a tiny fraction of the speed
    ceiling everywhere; normalised by the ceiling its ``b`` fell under the solver's
    tolerance, the profile touched zero between its points and the time to get there was
    infinite: ``h**3`` overflowed in the quintic, a NaN was cast to int and linspace died
    with "Maximum allowed size exceeded" (issue 19's crash). Now: finite, within limits."""
    import warnings

    p = np.cumsum(np.random.default_rng(seed).normal(0, 1e-3, (60, 3)), axis=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow, no invalid cast on the way
        tr = time_parametrize(p, Vehicle())
    assert tr.solver.success and np.all(np.isfinite(tr.times)) and 0 < tr.duration < 60
    assert np.all(np.isfinite(tr.velocities)) and np.all(np.isfinite(tr.accelerations))
    assert tr.check(Vehicle()).ok


def test_a_profile_that_stops_inside_the_path_is_reported_not_timed_forever():
    """A path that turns back on itself exactly (a cusp) must stop there; the result is
    finite and within the limits whatever the solver does at the cusp."""
    there = np.linspace([0, 0, 5], [10, 0, 5], 30)
    p = np.vstack([there, there[-2::-1]])
    tr = time_parametrize(p, Vehicle())
    assert np.all(np.isfinite(tr.times)) and tr.duration < 60
    assert tr.check(Vehicle()).ok


@pytest.mark.parametrize("waypoints", [
    [[32.82046129728438, 4.912061404017834, 17.35007744778818],
     [-24.469618168736513, 2.0817798894300097, 15.703041821847597],
     [-32.88514878029824, 38.55541545013649, 17.141868013673232]],
    [[6.300680265880203, -24.221204216330516, 24.244102554407043],
     [-0.8923171096592029, 39.09562666942557, 5.488299740271562]],
    [[34.92528667794352, -8.986063043544856, 4.943479561980105],
     [30.154631466320865, 31.578279750949477, 1.4479678500568594]],
    [[20.588960988569767, 27.676587514563252, 4.099560236599763],
     [19.80689401800685, -2.4140900581435076, 9.776502243821565],
     [18.744230203912593, 27.611446476656113, 9.673822726895178]],
])
def test_the_flown_acceleration_between_the_knots_keeps_the_limit(waypoints):
    """The quintic between two knots may bulge beyond both; the last uniform slow-down
    measures 15 instants inside each interval (four let these paths fly 3.0004-3.0007
    m/s^2, and a member's lifted route 3.0038, which the 0.01 s check then read as 3.003).
    Measured 100 times per interval: within 1e-4 of the limit."""
    veh = Vehicle()
    tr = time_parametrize(Path([0, 0, 0], [50, 0, 10], np.asarray(waypoints), "interp").dense(),
                          veh)
    tk = tr.times
    t = np.concatenate([tk, (tk[:-1, None] + np.diff(tk)[:, None]
                             * np.linspace(0, 1, 101)[1:-1]).ravel()])
    assert np.linalg.norm(tr.acceleration(t), axis=1).max() <= veh.max_accel * (1 + 1e-4)
    assert np.linalg.norm(tr.velocity(t), axis=1).max() <= veh.cruise_speed * (1 + 1e-4)


def test_knots_that_overflow_the_quintic_are_refused():
    # a knot interval of 1e150 s (the infinite profile of issue 19) made h**3 .. h**5
    # overflow to a curve that missed its end knot; one of 1e-70 s, inf coefficients
    z = np.zeros((2, 3))
    for h in (1e150, 1e-70):
        with pytest.raises(TrajectoryError, match="knot intervals must lie in"):
            Trajectory([0.0, h], [[0, 0, 0], [1, 0, 0]], z, z)
    big = np.array([[0, 0, 0], [1e300, 0, 0]])
    with pytest.raises(TrajectoryError, match="overflow"):
        Trajectory([0.0, 1e-3], big, z, z)


@pytest.mark.parametrize("leg", range(5))
def test_duration_agrees_with_toppra(paper, leg):
    """The same path, the same limits, toppra's reachability algorithm: within 1 %."""
    seq = paper.waypoints_sequence()
    plan = plan_leg(paper.environment, seq[leg][1], seq[leg + 1][1], "paper", seed=leg)
    q = plan.path.dense()
    ours = time_parametrize(q, paper.vehicle, paper.scale)
    ref = toppra_reference(q, paper.vehicle, paper.scale)
    assert ours.duration == pytest.approx(ref["duration"], rel=0.01)
    # toppra's polytope is an outer approximation of the acceleration ball and ours plans
    # at PLAN_FACTOR of each limit: ours is never faster
    assert ours.duration >= ref["duration"] * (1 - 1e-3)


def test_duration_agrees_with_toppra_on_random_legs():
    for seed in (1, 7):
        sc = random_scenario(seed, n_fires=1)
        plan = plan_leg(sc.environment, sc.start, sc.fires[0].position, "constriction",
                        seed=0)
        q = plan.path.dense()
        ours = time_parametrize(q, sc.vehicle)
        ref = toppra_reference(q, sc.vehicle)
        assert ours.duration == pytest.approx(ref["duration"], rel=0.01), seed
        assert ours.check(sc.vehicle).ok


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.floats(-40, 40), st.floats(-40, 40), st.floats(0, 30)),
                min_size=1, max_size=4),
       st.floats(2, 15), st.floats(0.5, 6))
def test_every_profile_meets_its_limits(points, vmax, amax):
    """Property: whatever the smooth path, the finite-difference check passes."""
    pts = np.vstack([[0, 0, 0], np.asarray(points), [50, 0, 10]])
    if np.min(np.linalg.norm(np.diff(pts, axis=0), axis=1)) < 1.0:
        return
    path = Path([0, 0, 0], [50, 0, 10], pts[1:-1], "interp")
    v = Vehicle(max_speed=vmax, cruise_speed=vmax, max_accel=amax)
    tr = time_parametrize(path.dense(), v)
    rep = tr.check(v)
    assert rep.ok, rep.summary()


@pytest.fixture(scope="module")
def mission_json(paper, tmp_path_factory):
    m = plan_mission(paper, seed=0)
    return json.loads(m.save(tmp_path_factory.mktemp("m")).read_text())


def test_mission_json_trajectories_pass_an_independent_finite_difference_check(mission_json):
    d = mission_json
    assert d["schema"] == 3
    vehicle = Vehicle.from_dict(d["scenario"]["vehicle"])
    scale = d["scenario"]["scale"]
    total = 0.0
    for leg in d["legs"]:
        tr = leg["trajectory"]
        t, p = np.asarray(tr["t"]), np.asarray(tr["position"])
        assert t[0] == 0 and tr["duration"] == pytest.approx(t[-1])
        samples = np.asarray(leg[leg["flown"]]["samples"])
        # dense enough: at most 0.5 s and one sample spacing apart
        assert np.diff(t).max() <= 0.5 + 1e-9
        step = np.linalg.norm(np.diff(samples, axis=0), axis=1).max()
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= step * (1 + 1e-6)
        np.testing.assert_allclose(p[0], leg["from"], atol=1e-9)
        np.testing.assert_allclose(p[-1], leg["to"], atol=1e-9)
        rep = check_limits(t, p, vehicle, scale)
        assert rep.ok, (leg["target"], rep.summary())
        # the stored velocities and accelerations agree with the limits too
        assert np.linalg.norm(tr["velocity"], axis=1).max() <= vehicle.max_speed
        assert np.linalg.norm(tr["acceleration"], axis=1).max() <= vehicle.max_accel * 1.001
        assert leg["duration"] == tr["duration"]
        total += tr["duration"]
    # take-off to the last fire: the flights plus the assessment hover at each earlier fire
    hover = d["scenario"]["fleet"]["assess_time"] * (len(d["legs"]) - 1)
    assert d["duration"] == pytest.approx(total + hover)


def test_mission_plans_with_the_tracking_margin(paper, mission_json):
    plan = mission_json["planning"]
    assert plan["clearance"] == pytest.approx(paper.planner.clearance + 1.0)
    assert plan["nominal_clearance"] == paper.planner.clearance
    for leg in mission_json["legs"]:
        rep = leg[leg["flown"]]
        if rep["feasible"]:
            assert rep["min_clearance"] >= plan["clearance"] - 1e-6
    off = plan_mission(paper, seed=0, tracking_margin=False, timing=False)
    assert off.planning_clearance == paper.planner.clearance
    assert all(leg.trajectory is None for leg in off.legs)
    assert "duration" not in off.to_dict(samples=False)


def _cvxpy_programme(K):
    """The speed-profile programme as it was posed through cvxpy (DPP, before the direct
    conic form): the independent reference for trajopt.motion.timing._Programme."""
    import cvxpy as cp
    import scipy.sparse as sp

    M = 2 * K + 1
    b, a, c, B = cp.Variable(K + 1), cp.Variable(K + 1), cp.Variable(M), cp.Variable(M)
    du = cp.Parameter(K, nonneg=True)
    P1, P2 = cp.Parameter((M, 3)), cp.Parameter((M, 3))
    ub, lb, amax = (cp.Parameter(M, nonneg=True) for _ in range(3))
    b0, bK = cp.Parameter(nonneg=True), cp.Parameter(nonneg=True)
    ev, od, ks = np.arange(K + 1) * 2, np.arange(K) * 2 + 1, np.arange(K)
    Sb = sp.csr_matrix((np.ones(M), (np.r_[ev, od], np.r_[np.arange(K + 1), ks])), (M, K + 1))
    Sa = sp.csr_matrix((np.r_[np.ones(K + 1), np.full(2 * K, 0.5)],
                        (np.r_[ev, od, od], np.r_[np.arange(K + 1), ks, ks + 1])), (M, K + 1))
    Od = sp.csr_matrix((np.ones(K), (od, ks)), shape=(M, K))
    acc = (cp.multiply(P1, cp.reshape(Sa @ a, (M, 1), order="C"))
           + cp.multiply(P2, cp.reshape(B, (M, 1), order="C")))
    cons = [b[1:] == b[:-1] + cp.multiply(du, a[:-1] + a[1:]),
            B == Sb @ b + Od @ cp.multiply(du, 0.75 * a[:-1] + 0.25 * a[1:]),
            b[0] == b0, b[K] == bK, B <= ub, B >= lb, cp.norm(acc, 2, axis=1) <= amax,
            cp.square(c) <= B, c >= 0, b[:-1] + cp.multiply(du, a[:-1]) >= 0]
    half = cp.hstack([cp.multiply(0.5, du), cp.multiply(0.5, du)])
    order = np.r_[np.arange(K) * 2, np.arange(K) * 2 + 1]
    prob = cp.Problem(cp.Minimize(2.0 * (half @ cp.inv_pos(c[:-1] + c[1:])[order])), cons)
    return prob, dict(du=du, P1=P1, P2=P2, ub=ub, lb=lb, amax=amax, b0=b0, bK=bK), b, a


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("fixed_wing", [False, True])
def test_conic_programme_equals_the_cvxpy_one(seed, fixed_wing):
    """The programme posed to Clarabel directly has the cvxpy formulation's optimum: the
    same travel time (to 1e-4; Clarabel stops at a 1e-6 gap) and b(s) within 2e-3 (the
    optimum is flat in a few directions: a = b'/2 there differs more, at the same time)."""
    from trajopt.motion.timing import CLARABEL_OPTIONS, _programme

    rng = np.random.default_rng(seed)
    K = 24
    M = 2 * K + 1
    u = np.linspace(0, 1, M)
    P1 = np.c_[np.ones(M), 0.3 * np.sin(6 * u + seed), 0.1 * np.cos(4 * u)]
    P2 = np.c_[np.zeros(M), 1.8 * np.cos(6 * u + seed), -0.4 * np.sin(4 * u)]
    du = np.diff(np.sort(np.r_[0, rng.uniform(0, 1, K - 1), 1]))
    ub = rng.uniform(0.6, 1.0, M)
    lb = np.full(M, 0.3) if fixed_wing else np.zeros(M)
    b0 = bK = 0.5 if fixed_wing else 0.0
    amax = rng.uniform(2.0, 4.0, M)
    status, bn, an, iters, _ = _programme(K).solve(du, P1, P2, ub, lb, amax, b0, bK)
    prob, prm, b, a = _cvxpy_programme(K)
    for key, val in dict(du=du, P1=P1, P2=P2, ub=ub, lb=lb, amax=amax, b0=b0, bK=bK).items():
        prm[key].value = val
    prob.solve(solver="CLARABEL", **CLARABEL_OPTIONS)
    assert status == prob.status == "optimal" and iters > 0
    a_ref = a.value
    np.testing.assert_allclose(bn, b.value, atol=2e-3)  # b is flat near the optimum

    def travel_time(bn, an):
        mid = bn[:-1] + du * (0.75 * an[:-1] + 0.25 * an[1:])
        pts = np.sqrt(np.maximum(np.c_[bn[:-1], mid, bn[1:]], 1e-12))
        return float((du * (1 / (pts[:, 0] + pts[:, 1]) + 1 / (pts[:, 1] + pts[:, 2]))).sum())

    assert travel_time(bn, an) == pytest.approx(travel_time(b.value, a_ref), rel=1e-4)


def test_every_timing_status_is_a_word_of_the_one_vocabulary(monkeypatch):
    """Issue 21, defect 11 (the timing's part): the speed-profile solve reported
    "solver_error", "user_limit", "unbounded_inaccurate" and "degenerate", words outside
    :class:`trajopt.base.status.Status` (kept as plain strings). Each is a member now."""
    import trajopt.motion.timing as timing
    from trajopt.base.status import SUCCESS, Status

    for word in timing._CLARABEL_STATUS.values():
        assert isinstance(Status.of(word), Status), word

    def broken(self, *a, **k):
        raise RuntimeError("the solver fell over")

    monkeypatch.setattr(timing._Programme, "solve", broken)
    tr = time_parametrize(line([0, 0, 0], [100, 0, 0]), Vehicle(), plan_factor=1.0)
    assert isinstance(tr.solver.status, Status) and tr.solver.status == "solver_error"
    assert not tr.solver.success and tr.solver.status not in SUCCESS
    assert isinstance(Status.of("degenerate"), Status)
