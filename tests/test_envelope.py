"""trajopt.feasibility.envelope: a fixed wing's turn radius and climb angle, kept by the NLP refinement
and reported by the dense check (docs/vehicle-and-trajectories.md)."""

import numpy as np
import pytest

from swarm import load_scenario
from swarm.planning.legs import planning_environment
from trajopt import Path, Vehicle, check
from trajopt.feasibility.envelope import FlightEnvelope, casadi_constraints, measure

FW = {"kind": "fixed_wing", "max_speed": 20, "cruise_speed": 15, "min_speed": 10,
      "min_turn_radius": 60, "max_accel": 4, "max_climb_rate": 3, "max_descent_rate": 3}


def test_envelope_from_vehicle():
    assert FlightEnvelope.from_vehicle(Vehicle()) is None
    e = FlightEnvelope.from_vehicle(Vehicle(**FW), scale=2.0)
    assert e.max_curvature == pytest.approx(2.0 / 60)  # 60 m = 30 units
    assert e.max_climb_slope == pytest.approx(np.tan(np.arcsin(3 / 15)))


def test_measure_a_circle_and_a_ramp():
    th = np.linspace(0, np.pi, 3001)
    circle = np.c_[50 * np.cos(th), 50 * np.sin(th), 0 * th]
    e = FlightEnvelope(1 / 60, 0.2, 0.2)
    r = measure(circle, e)
    assert r.max_curvature == pytest.approx(1 / 50, rel=1e-4) and r.n_turn_violations > 0
    assert measure(circle * 1.5, e).n_turn_violations == 0
    ramp = np.c_[np.linspace(0, 100, 500), np.zeros(500), np.linspace(0, 30, 500)]
    assert measure(ramp, e).max_climb_slope == pytest.approx(0.3)
    assert measure(ramp, e).n_climb_violations > 0 and measure(ramp[::-1], e).max_descent_slope


def test_nlp_rows_have_the_sign_of_the_limits():
    import casadi as ca

    e = FlightEnvelope(1 / 60, 0.2, 0.2)
    for radius, ok in ((100.0, True), (40.0, False)):
        th = np.linspace(0, np.pi / 2, 400)
        q = np.c_[radius * np.sin(th), radius * (1 - np.cos(th)), 0 * th]
        p = Path.fit(q, 20)
        g = np.asarray(ca.DM(casadi_constraints(ca.DM(p.points), 22, [0.3, 0.5, 0.7], e)))
        assert np.all(g[:3] > 0) == ok, radius   # turn rows
        assert np.all(g[3:] > 0)                # level flight: climb and descent rows hold


def _hill(vehicle):
    d = {"name": "fw-hill", "workspace": {"lower": [0, 0, 0], "upper": [300, 100, 100]},
         "terrain": {"hills": [{"center": [150, 50], "height": 40, "spread": [15, 60]}]},
         "start": {"position": [20, 50, 20]},
         "fires": [{"name": "F1", "position": [280, 50, 20]}]}
    if vehicle:
        d["vehicle"] = vehicle
    return load_scenario(d)


def test_dense_check_reports_envelope_violations():
    sc = _hill(FW)
    env = planning_environment(sc)
    assert env.envelope is not None and sc.environment.envelope is None
    a, b = np.array(sc.start), np.array(sc.fires[0].position)
    steep = Path(a, b, [[150, 50, 70]], "interp")  # over the hill, 40-50 % slopes
    rep = check(env, steep)
    assert not rep.feasible and rep.n_climb_violations > 0
    assert "NOT flyable" in rep.summary()
    assert "max_curvature" in rep.to_dict()
    plain = check(sc.environment, steep)
    assert "max_curvature" not in plain.to_dict() and plain.n_turn_violations == 0


@pytest.mark.slow
def test_nlp_keeps_the_turn_radius_and_climb_angle():
    """Over a 40-unit hill: planned as a multirotor, the refined path climbs at 0.206 and
    turns at radius 51 m; as the fixed wing (R >= 60 m, climb slope <= 0.204) it keeps both."""
    from trajopt.refinement.nlp import NLPRefiner

    fw, mr = _hill(FW), _hill(None)
    a, b = np.array(fw.start), np.array(fw.fires[0].position)
    for sc, envelope_kept in ((fw, True), (mr, False)):
        env = planning_environment(sc)
        ref = NLPRefiner(env, max_rounds=3)
        r = ref.solve(Path.straight(a, b, ref.n_points - 2, kind="bspline"))
        assert r.success, r.message
        m = measure(r.path.dense(0.05), FlightEnvelope.from_vehicle(fw.vehicle))
        ok = m.n_turn_violations == 0 and m.n_climb_violations == 0
        assert ok == envelope_kept, m
        if envelope_kept:
            assert r.report.feasible and r.report.max_curvature <= 1 / 60 * (1 + 1e-3)
