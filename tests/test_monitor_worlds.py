"""``fireswarm monitor``'s guarantees on worlds it was not developed on, with the battery
rotation at work: every flight of every UAV clear by the independent check (the flights back
to pads on the workspace's edge, the take-offs and descents included), 0 separation
conflicts over the whole horizon, and every battery landing with the reserve, recomputed
from mission.json's stored samples (docs/monitor.md, "Battery rotation").

The worlds:

* the paper's hills and five fires at 10 m per unit with their base at the workspace's
  corner, so that the pads lie on its edges (the benchmark's ``yan2024-spread``, on a
  battery that lasts about half its horizon);
* two draws of the tests' own generator (``tests/hills_world.py``: its distribution is in
  its docstring), at 10 m per unit, lit in GR1 under a west wind, the start on the ground
  at the corner.

On 150ed64, before the moves were flown rest to rest and checked as flown and the flight
back was costed as planned, the three worlds had 2, 3 and 7 flights not clear (the spline
through a lifted route's corner out of the workspace beside a pad on its edge; a descent
onto a pad judged on its own) and their lowest landings were at 0.027, -0.008 and -0.004
of the battery against a reserve of 0.2 (a flight back blocked by a member on its pad,
held a cycle longer; a relief sent farther than its battery could bring it back from).
"""

import json

import pytest
from hills_world import hills_world
from test_monitor_battery import recomputed_batteries

from swarm.scenarios.scenario import Scenario, load_scenario

pytestmark = pytest.mark.slow  # three monitored horizons of 12 members

SPREAD = {"fuel": "GR1", "wind_speed": 3.0, "wind_from": 270.0, "horizon": 1500.0,
          "replan_interval": 300.0, "cell": 10.0}


def yan2024_edge():
    d = load_scenario("yan2024").to_dict()
    d.update(name="yan2024-edge", units="unit", scale=10.0)
    d["fleet"] = {"size": 12, "separation": 3.0, "assess_time": 10.0}
    d["spread"] = dict(SPREAD)
    d["sensor"] = {"fov": 60.0, "altitude": 60.0}
    d.setdefault("vehicle", {})["battery_wh"] = 50.0
    return Scenario.from_dict(d, d["name"])


def hills_spread(seed):
    d = hills_world(seed, uavs=12)
    d.update(units="unit", scale=10.0)
    d["fleet"].update(separation=3.0, assess_time=10.0)
    d["spread"] = dict(SPREAD)
    d["sensor"] = {"fov": 60.0, "altitude": 60.0}
    d["vehicle"] = {"battery_wh": 50.0}
    return Scenario.from_dict(d, d["name"])


WORLDS = {"yan2024-edge": yan2024_edge, "hills-4": lambda: hills_spread(4),
          "hills-11": lambda: hills_spread(11)}


@pytest.fixture(scope="module", params=sorted(WORLDS))
def monitored(request):
    from swarm.strategy.monitor import run_monitor

    return run_monitor(WORLDS[request.param](), seed=0)


def test_every_flight_is_clear_and_separated_over_the_horizon(monitored):
    r = monitored
    assert r.clearance["ok"], r.clearance["not_clear"]
    assert r.clearance["flights"] > len(r.tracks)
    assert r.clearance["pieces"] >= r.clearance["flights"]
    assert r.separation.conflicts == 0
    assert r.separation.t_end >= r.scenario.spread.horizon


def test_every_battery_lands_with_the_reserve_recomputed_from_mission_json(monitored):
    from trajopt.motion.energy import Battery

    r = monitored
    doc = json.loads(json.dumps(r.to_dict()))
    bat = Battery.of(r.scenario.vehicle)
    per = recomputed_batteries(doc, r.scenario)
    landed = [(u, t0, t1, wh) for u, s in per.items() for t0, t1, wh in s if t1 is not None]
    assert landed  # the battery binds: members went back
    for u, t0, t1, wh in landed:
        # the recomputation (trapezoids on the stored samples) within 1 % of the battery
        assert bat.state_of_charge(wh) >= bat.reserve - 0.01, (u, t0, t1, wh)
    assert r.metrics["battery"]["lowest_landing"] >= bat.reserve
    assert r.metrics["battery"]["lowest_aloft"] >= bat.reserve
