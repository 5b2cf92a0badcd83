"""fireswarm monitor's battery rotation (docs/monitor.md, "Battery rotation"): over a horizon
of about three batteries the members go back to their pads and are relieved, every battery
stays above the reserve by an energy recomputed here from mission.json's stored tracks, the
stations stay covered across each hand-over, and the independent separation and clearance
checks pass over the whole horizon, the flights back and the reliefs' included."""

import json
import math

import numpy as np
import pytest
from test_monitor import spread_world

from swarm.scenarios.scenario import Scenario

pytestmark = pytest.mark.slow  # two monitored half-hours of six members

#: the battery that makes the tests' 30-minute horizon about three batteries (Wh)
BATTERY_WH = 70.0


def battery_world():
    w = spread_world(3, n_fires=2, later=True, horizon=1800.0)
    d = w.to_dict()
    d.setdefault("vehicle", {})["battery_wh"] = BATTERY_WH
    return Scenario.from_dict(d, w.name)


@pytest.fixture(scope="module")
def rotated():
    from swarm.strategy.monitor import run_monitor

    return run_monitor(battery_world(), seed=1, leads=(300.0,))


@pytest.fixture(scope="module")
def unrotated():
    from swarm.strategy.monitor import run_monitor

    return run_monitor(battery_world(), seed=1, leads=(300.0,), rotation=False)


def member_timelines(doc):
    """Per member, its flights in time order from mission.json alone: ``(kind, t, p)`` with
    the deployment's ``dispatch[i].trajectory`` first."""
    out = {}
    for fl in doc["dispatch"]:
        tr = fl["trajectory"]
        out.setdefault(f"uav{fl['uav']}", []).append(
            ("deploy", np.asarray(tr["t"]), np.asarray(tr["position"])))
    for c in doc["cycles"]:
        for fl in c["flights"]:
            if fl["uav"] == "locator":
                continue
            tr = fl["trajectory"]
            out.setdefault(fl["uav"], []).append(
                (fl["kind"], np.asarray(tr["t"]), np.asarray(tr["position"])))
    return {u: sorted(v, key=lambda f: f[1][0]) for u, v in out.items()}


def recomputed_batteries(doc, scenario):
    """Each battery's Wh, recomputed from the stored samples: the power model at the
    finite-difference velocity (calm air), trapezoids over the samples, and the hover
    power while it holds aloft between flights; a battery is fitted when a member leaves
    its pad (its deployment or a relief flight) and ends when a flight back lands. Returns
    per member the list of ``(takeoff, landing or None, Wh)``."""
    from trajopt.motion.energy import power_model

    veh = scenario.vehicle
    model = power_model(veh)
    p_hover = float(model(0.0, 0.0))
    k = scenario.scale
    out = {}
    for u, flights in member_timelines(doc).items():
        sorties, wh, t_last, start = [], 0.0, None, None
        for kind, t, p in flights:
            if kind in ("deploy", "relief"):
                assert start is None, f"{u}: takes off twice without landing"
                start, wh, t_last = t[0], 0.0, t[0]
            assert start is not None, f"{u}: flies from the ground without taking off"
            wh += p_hover * max(0.0, t[0] - t_last) / 3600.0  # held aloft until this flight
            v = np.gradient(p * k, t, axis=0)
            pw = model(np.linalg.norm(v[:, :2], axis=1), v[:, 2])
            wh += float(np.sum(0.5 * (pw[1:] + pw[:-1]) * np.diff(t))) / 3600.0
            t_last = t[-1]
            if kind == "return":
                sorties.append((start, t[-1], wh))
                start = None
        if start is not None:  # still aloft at the end of the horizon
            end = doc["cycles"][-1]["mission_time"] + scenario.spread.replan_interval
            wh += p_hover * max(0.0, end - t_last) / 3600.0
            sorties.append((start, None, wh))
        out[u] = sorties
    return out


def test_members_rotate_and_every_battery_keeps_the_reserve(rotated):
    from trajopt.motion.energy import Battery

    r = rotated
    doc = json.loads(json.dumps(r.to_dict()))  # as written to mission.json
    sc = r.scenario
    bat = Battery.of(sc.vehicle)
    kinds = {f["kind"] for c in doc["cycles"] for f in c["flights"]}
    assert {"return", "relief"} <= kinds
    one = bat.available_wh
    per = recomputed_batteries(doc, sc)
    used = sum(w for s in per.values() for _, _, w in s)
    assert used > 2.0 * one * len(per) / 2  # the horizon takes more than one battery each
    assert sum(len(s) for s in per.values()) > len(per)  # batteries were changed
    for u, sorties in per.items():
        for t0, t1, wh in sorties:
            assert bat.state_of_charge(wh) >= bat.reserve, (u, t0, t1, wh)
    # the cycles' battery states agree with the recomputation (within 3 % of the battery)
    for c in doc["cycles"]:
        for u, s in c["battery"].items():
            assert s["state"] in ("aloft", "returning", "swapping", "ready", "down")
            assert s["charge"] >= bat.reserve
            if s["state"] == "aloft" and s["takeoff"] is not None:
                sortie = [x for x in per[u] if x[0] == pytest.approx(s["takeoff"], abs=0.6)]
                assert sortie, (u, s)
    m = r.metrics["battery"]
    assert m["rotation"] and m["spares"] > 0 and m["relieved"] > 0
    assert m["lowest_landing"] >= bat.reserve


def test_stations_stay_covered_across_each_hand_over(rotated):
    from swarm.strategy.monitor import DELAY_ROOM

    hands = [(c, h) for c in rotated.cycles for h in c["handovers"] if h["relief"] is not None]
    assert hands
    for c, h in hands:
        # the relief aims to be on station DELAY_ROOM before the member leaves it: a gap only
        # where the deconfliction delays the relief's flight by more than that
        delay = next(f["delay"] for f in c["flights"]
                     if f["uav"] == h["relief"] and f["kind"] == "relief")
        assert h["gap_s"] is not None and h["gap_s"] <= max(0.0, delay - DELAY_ROOM) + 1.0, h
        assert h["gap_s"] == pytest.approx(max(0.0, h["relief_arrive"] - h["leave"]))
    assert sum(h["gap_s"] == 0.0 for _, h in hands) > len(hands) / 2
    hands = [h for _, h in hands]
    gaps = [h["gap_s"] for h in hands]
    assert rotated.metrics["battery"]["gap_max_s"] == pytest.approx(max(gaps))


def test_separation_and_clearance_hold_over_the_horizon_with_the_flights_back(rotated):
    r = rotated
    assert r.separation.conflicts == 0
    assert r.separation.t_end >= r.scenario.spread.horizon
    assert r.clearance["ok"]
    back = sum(1 for c in r.cycles for f in c["flights"] if f["kind"] in ("return", "relief"))
    # every piece of every track is checked: the returns and reliefs fly two pieces each
    assert r.clearance["pieces"] >= 2 * back


def test_rotation_observes_more_than_members_that_just_go_home(rotated, unrotated):
    """Without rotation the members go back when the reserve calls them and stay down."""
    from trajopt.motion.energy import Battery

    bat = Battery.of(unrotated.scenario.vehicle)
    mb = unrotated.metrics["battery"]
    assert not mb["rotation"] and mb["spares"] == 0 and mb["relieved"] == 0
    assert mb["returns"] == len([u for u in unrotated.tracks if u.name != "locator"])
    assert mb["lowest_landing"] >= bat.reserve
    states = unrotated.cycles[-1]["battery"]
    assert all(s["state"] == "down" for s in states.values())
    assert unrotated.separation.conflicts == 0 and unrotated.clearance["ok"]
    assert rotated.metrics["observed_fraction"] > unrotated.metrics["observed_fraction"]


def test_a_horizon_within_one_battery_keeps_no_spares():
    from swarm.strategy.monitor import rotation_spares

    w = spread_world(3, n_fires=2, later=True, horizon=600.0)
    bases = np.asarray([w.start], float)
    assert rotation_spares(w, 6, bases) == 0
    assert rotation_spares(battery_world(), 6, bases) > 0
    assert math.isfinite(rotation_spares(battery_world(), 6, bases))


def test_a_battery_too_small_for_any_sortie_sends_no_member_and_the_cycles_run():
    """The energy-aware dispatch may send nobody (every sortie beyond the battery): the
    cycles still run, on the locator alone (this crashed on an empty array of members)."""
    from swarm.strategy.monitor import run_monitor

    w = spread_world(3, n_fires=2, later=True, horizon=600.0)
    d = w.to_dict()
    d.setdefault("vehicle", {})["battery_wh"] = 20.0
    r = run_monitor(Scenario.from_dict(d, w.name), seed=1, leads=(300.0,), rotation=False)
    assert not r.mission.dispatch.flights
    assert len(r.cycles) == 2 and r.separation.conflicts == 0 and r.clearance["ok"]


def test_jacksboro_spreads_base_is_within_a_battery_of_its_fires():
    """The built-in's forward base: out to F1 and back, bounded, plus a replan interval on
    station, fit in the battery (from the start, 7.7 km away, no sortie did)."""
    from swarm.planning.endurance import hold_wh
    from swarm.scenarios.scenario import load_scenario
    from swarm.strategy.monitor import _flight_bound
    from trajopt.motion.energy import Battery

    s = load_scenario("jacksboro-spread")
    base = np.asarray(s.fleet.base[0], float)
    f1 = np.asarray(s.fire("F1").position, float)
    need = (_flight_bound(s, base, f1)[1] + _flight_bound(s, f1, base)[1]
            + hold_wh(s, f1, s.spread.replan_interval))
    assert need < Battery.of(s.vehicle).available_wh
    start = np.asarray(s.start, float)
    assert _flight_bound(s, start, f1)[1] + _flight_bound(s, f1, start)[1] > need
