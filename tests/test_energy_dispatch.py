"""Allocation and dispatch under energy, and the energy in mission.json (docs/mission-json.md,
docs/vehicle-energy-wind.md): on a scenario where the battery binds, the energy-aware
dispatch sends no UAV it cannot bring back with the reserve, the energy-blind one does, and
each flight's energy is recomputed here from the trajectory stored in mission.json."""

import copy
import json

import numpy as np
import pytest

from swarm.scenarios.scenario import load_scenario
from swarm.strategy.mission import plan_mission
from swarm.strategy.missionfile import MissionFormatError, MissionResult
from trajopt.motion.energy import Battery, power_model


def binding_scenario(battery_wh: float = 25.0, wind: dict | None = None) -> dict:
    """Written for this test: three fires 0.4, 1.4 and 3.2 km from the base over low hills.
    A 25 Wh battery (18 Wh to the 20 % reserve) covers a sortie (out, 30 s on station,
    back) to the first two, not to the third."""
    hills = [{"center": [300.0, 330.0], "height": 30.0, "spread": [60.0, 60.0]},
             {"center": [1000.0, 1050.0], "height": 40.0, "spread": [80.0, 80.0]},
             {"center": [2300.0, 2250.0], "height": 35.0, "spread": [70.0, 70.0]}]
    d = {"name": "binding", "workspace": {"lower": [0, 0, 0], "upper": [2500, 2500, 150]},
         "terrain": {"kind": "gaussian_hills", "base": 0.0, "hills": hills},
         "start": {"position": [50.0, 50.0, 0.0]},
         "fires": [{"name": "F1", "position": [300.0, 300.0, 35.0], "hill": 0},
                   {"name": "F2", "position": [1000.0, 1000.0, 45.0], "hill": 1},
                   {"name": "F3", "position": [2300.0, 2200.0, 40.0], "hill": 2}],
         "planner": {"clearance": 5.0},
         "vehicle": {"battery_wh": battery_wh},
         "fleet": {"size": 6, "separation": 10.0}}
    if wind:
        d["wind"] = wind
    return d


def _plan(energy: bool):
    sc = load_scenario(binding_scenario())
    m = plan_mission(sc, refine="none", dispatch=True, n_jobs=1, iterations=30, particles=12,
                     energy=energy)
    return sc, json.loads(m.to_json())


@pytest.fixture(scope="module")
def aware():
    return _plan(True)


@pytest.fixture(scope="module")
def blind():
    return _plan(False)


def _fd_energy_wh(t, p, vehicle, scale=1.0):
    """Wh of sampled positions, by this test's own arithmetic: central differences for the
    velocity, the vehicle's power model at that (still-air) speed, the trapezoid rule."""
    t = np.asarray(t, float)
    p = np.asarray(p, float) * scale
    v = np.gradient(p, t, axis=0)
    power = power_model(vehicle)(np.linalg.norm(v[:, :2], axis=1), v[:, 2])
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))) / 3600.0


def test_every_flight_of_the_energy_aware_dispatch_comes_back_with_the_reserve(aware):
    sc, d = aware
    bat = Battery.of(sc.vehicle)
    en = d["dispatch_summary"]["energy"]
    assert en["aware"] and en["runs_dry"] == [] and en["available_wh"] == bat.available_wh
    counts = d["dispatch_summary"]["assignment"]["counts"]
    assert counts[2] == 0 and sum(counts) == 6  # nobody to the far fire, all six sent
    hover = power_model(sc.vehicle)(0.0, 0.0)
    for f in d["dispatch"]:
        tr = f["trajectory"]
        # the energy out, recomputed from the stored track, agrees with the written figure
        e_out = _fd_energy_wh(tr["t"], tr["position"], sc.vehicle)
        assert e_out == pytest.approx(f["energy_wh"], rel=0.02)
        assert f["hold_wh"] == pytest.approx(hover * sc.fleet.assess_time / 3600, rel=1e-9)
        # the way back: the stored track reversed, re-timed, integrated the same way
        back = _fd_energy_wh(*_flown_back(tr, sc), sc.vehicle)
        assert back == pytest.approx(f["return_wh"], rel=0.1)
        total = e_out + f["hold_wh"] + back
        assert total <= bat.available_wh * 1.01, (f["uav"], total)
        assert not f["runs_dry"]
        assert f["battery_arrive"] == pytest.approx(1 - f["energy_wh"] / bat.usable_wh)
        assert f["battery_end"] == pytest.approx(1 - f["total_wh"] / bat.usable_wh)
        assert f["battery_end"] >= sc.vehicle.battery_reserve - 1e-9


def _flown_back(tr, sc):
    from trajopt.motion.timing import time_parametrize

    q = np.asarray(tr["position"], float)[::-1]
    back = time_parametrize(q, sc.vehicle, sc.scale)
    t = back.sample(0.25)
    return t, back.position(t)


def test_the_energy_blind_dispatch_sends_uavs_that_would_run_dry(blind, aware):
    sc, d = blind
    bat = Battery.of(sc.vehicle)
    en = d["dispatch_summary"]["energy"]
    assert not en["aware"]
    counts = d["dispatch_summary"]["assignment"]["counts"]
    assert counts == d["dispatch_summary"]["assignment"]["targets"]  # Eq. 12's counts
    far = [f for f in d["dispatch"] if f["fire"] == "F3"]
    assert far and sorted(en["runs_dry"]) == sorted(f["uav"] for f in far)
    for f in far:
        tr = f["trajectory"]
        total = (_fd_energy_wh(tr["t"], tr["position"], sc.vehicle) + f["hold_wh"]
                 + _fd_energy_wh(*_flown_back(tr, sc), sc.vehicle))
        assert total > bat.available_wh and f["runs_dry"] and f["battery_end"] < 0.2
    # and the energy-aware dispatch's total energy is the smaller
    assert aware[1]["dispatch_summary"]["energy"]["total_wh"] < en["total_wh"]


def test_every_leg_carries_its_energy_and_the_locators_battery(aware):
    sc, d = aware
    bat = Battery.of(sc.vehicle)
    used = 0.0
    hover = power_model(sc.vehicle)(0.0, 0.0) * sc.fleet.assess_time / 3600
    for i, leg in enumerate(d["legs"]):
        tr = leg["trajectory"]
        assert _fd_energy_wh(tr["t"], tr["position"], sc.vehicle) == pytest.approx(
            leg["energy_wh"], rel=0.01)
        used += leg["energy_wh"] + (hover if i else 0.0)
        assert leg["battery_arrive"] == pytest.approx(1 - used / bat.usable_wh)
    loc = d["energy"]["locator"]
    assert loc["wh"] == pytest.approx(used) and loc["runs_dry"] == (used > bat.available_wh)


def test_the_reader_reads_files_with_and_without_the_energy(aware):
    sc, d = aware
    m = MissionResult.from_dict(d)
    assert m.legs[0].energy_wh == pytest.approx(d["legs"][0]["energy_wh"])
    assert m.flights[0].energy_wh == pytest.approx(d["dispatch"][0]["energy_wh"])
    old = copy.deepcopy(d)
    old.pop("energy")
    for leg in old["legs"]:
        for k in ("energy_wh", "battery_arrive"):
            leg.pop(k)
    for f in old["dispatch"]:
        for k in ("energy_wh", "hold_s", "hold_wh", "return_wh", "total_wh",
                  "battery_arrive", "battery_end", "runs_dry"):
            f.pop(k)
    m = MissionResult.from_dict(old)
    assert m.legs[0].energy_wh is None and m.flights[0].energy_wh is None
    bad = copy.deepcopy(d)
    bad["legs"][1]["energy_wh"] = -2.0
    with pytest.raises(MissionFormatError, match=r"legs\[1\]\.energy_wh: expected a number >= 0"):
        MissionResult.from_dict(bad)


def test_a_battery_that_covers_no_sortie_sends_no_member_and_says_why(caplog):
    sc = load_scenario(binding_scenario(battery_wh=6.0))  # 4.3 Wh to the reserve
    m = plan_mission(sc, refine="none", dispatch=True, n_jobs=1, iterations=30, particles=12)
    d = json.loads(m.to_json())
    assert d["dispatch"] == [] and d["covered"] == {}
    a = d["dispatch_summary"]["assignment"]
    assert not a["success"] and a["counts"] == [0, 0, 0]
    assert "no UAV can reach any fire and come back" in a["message"]
    assert d["dispatch_summary"]["energy"]["idle"] == list(range(6))
    assert any("no member is sent" in r.getMessage() for r in caplog.records)


def test_a_dispatch_entry_is_one_type_written_and_read(aware):
    """Issue 21, defect 7: ``dispatch.Flight`` wrote a dispatch entry its own way and
    ``missionfile.DispatchRecord`` read back a part of it; the entry is one type now: a
    flight writes its :class:`~swarm.strategy.missionfile.DispatchRecord`, the reader returns one,
    and it writes back the entry it was read from, every key."""
    import json

    from swarm.strategy.missionfile import DispatchRecord

    sc, d = aware
    d = json.loads(json.dumps(d))  # as the file holds it
    m = MissionResult.from_dict(d)
    assert m.flights and all(isinstance(f, DispatchRecord) for f in m.flights)
    assert [f.to_dict() for f in m.flights] == d["dispatch"]
