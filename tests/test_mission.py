"""swarm.strategy.mission: the Fig. 6 strategy and the mission.json contract of docs/mission-json.md."""

import json
import re

import numpy as np
import pytest

from swarm import random_scenario
from swarm.strategy.mission import plan_mission
from trajopt import check_samples, polyline_length


@pytest.fixture(scope="module")
def mission(paper):
    return plan_mission(paper, seed=0)


def test_mission_json_contract(mission, paper, tmp_path):
    path = mission.save(tmp_path)
    d = json.loads(path.read_text())
    assert d["seed"] == 0 and d["uavs"] == 20
    assert d["scenario"]["name"] == "yan2024"
    assert [leg["target"] for leg in d["legs"]] == ["F1", "F2", "F3", "F4", "F5"]
    assert d["legs"][0]["from"] == [0, 0, 0] and d["legs"][0]["to"] == [44, 59, 30]
    for a, b in zip(d["legs"][:-1], d["legs"][1:]):
        assert a["to"] == b["from"]
    for leg in d["legs"]:
        p = leg["pso"]
        for key in ("waypoints", "length", "time_s", "iterations", "converged_at", "history",
                    "feasible", "min_clearance", "samples"):
            assert key in p, key
        assert len(p["waypoints"]) == 3 and len(p["history"]) == p["iterations"]
        s = np.asarray(p["samples"])
        assert s.shape[0] >= 1000 and s.shape[1] == 3
        assert np.linalg.norm(np.diff(s, axis=0), axis=1).max() < 0.25
        np.testing.assert_allclose(s[0], leg["from"], atol=1e-9)
        np.testing.assert_allclose(s[-1], leg["to"], atol=1e-9)
        # (2e-4: the seed-0 PSO path F4 -> F5 planned with the tracking margin has a hairpin
        # of ~3 cm radius, which chords 0.06 apart cut by ~6 mm)
        assert polyline_length(s) == pytest.approx(p["length"], rel=2e-4)
        # feasible is true only if an independent check of the exported samples agrees
        rep = check_samples(paper.environment, s)
        assert (not p["feasible"]) or rep.feasible


def _without_times(d):
    if isinstance(d, dict):
        return {k: _without_times(v) for k, v in d.items() if k != "time_s"}
    if isinstance(d, list):
        return [_without_times(v) for v in d]
    return d


def test_fires_block_is_table_3_with_both_allocations(mission):
    d = mission.to_dict(samples=False)
    table3 = {"F1": (11787, 67, 789729), "F2": (6692, 71, 475132), "F3": (7323, 37, 270951),
              "F4": (2121, 75, 159075), "F5": (20207, 80, 1616560)}
    assert [f["name"] for f in d["fires"]] == list(table3)
    for f in d["fires"]:
        assert (f["area"], f["severity"], f["control"]) == table3[f["name"]]
        assert f["hill"] == int(f["name"][1]) - 1
        assert f["uavs"]["proportional"] == f["uavs"]["milp"]
    assert sum(f["uavs"]["proportional"] for f in d["fires"]) == 20
    assert sum(f["probability"] for f in d["fires"]) == pytest.approx(1.0)
    assert [f["uavs"]["proportional"] for f in d["fires"]] == [5, 3, 1, 1, 10]


def test_same_seed_same_mission(paper, mission):
    """Bit-identical: everything in mission.json but the wall-clock times."""
    again = plan_mission(paper, seed=0)
    assert _without_times(again.to_dict()) == _without_times(mission.to_dict())
    other = plan_mission(paper, seed=1)
    assert not np.array_equal(other.legs[0].pso.path.waypoints, mission.legs[0].pso.path.waypoints)


def test_random_scenario_mission_is_honest():
    sc = random_scenario(3, n_fires=3)
    m = plan_mission(sc, seed=2, preset="constriction", iterations=40)
    assert len(m.legs) == len(sc.fires)
    for leg in m.legs:
        assert leg.pso.feasible == check_samples(sc.environment, leg.pso.path.dense(0.05)).feasible


def test_bad_arguments(paper):
    with pytest.raises(ValueError, match="refine"):
        plan_mission(paper, refine="magic")
    with pytest.raises(ValueError, match="uavs"):
        plan_mission(paper, n_uavs=0)


BEST_KNOWN = [79.53, 39.37, 52.63, 62.49, 54.28]  # the measured best-known lengths


@pytest.mark.parametrize("method", ["nlp", "scp"])
def test_refined_mission_meets_the_paper_target_and_the_contract(paper, method):
    # the paper's geometry: planned at the paper's clearance, without the vehicle's margin
    m = plan_mission(paper, seed=0, refine=method, tracking_margin=False)
    d = m.to_dict()
    assert d["refine"] == method
    for leg, best, obj in zip(d["legs"], BEST_KNOWN, m.legs):
        r = leg["refined"]
        for key in ("method", "status", "length", "time_s", "feasible", "min_clearance",
                    "samples", "start", "attempts"):
            assert key in r, key
        assert r["method"] == method and r["feasible"] is True
        assert r["length"] <= leg["pso"]["length"] + 1e-9
        assert abs(r["length"] / best - 1) < 5e-4, (leg["target"], r["length"])
        s = np.asarray(r["samples"])
        assert len(s) >= 1000 and np.linalg.norm(np.diff(s, axis=0), axis=1).max() < 0.25
        assert polyline_length(s) == pytest.approx(r["length"], rel=1e-5)
        assert check_samples(paper.environment, s).feasible
        assert obj.best_path is obj.refined.path
        # the refinement's time is the whole of it: every start built, checked and refined
        assert r["time_s"] == obj.refine_seconds >= sum(a["time_s"] for a in r["attempts"])
    assert m.length < sum(leg.pso.length for leg in m.legs)


def test_refine_starts_validation(paper):
    with pytest.raises(ValueError, match="refine_starts"):
        plan_mission(paper, refine="nlp", refine_starts=("lines",))
    m = plan_mission(paper, seed=0, refine="nlp", refine_starts=("pso",), pso_seeds=1)
    assert all(leg.refined_from == "pso" and len(leg.attempts) == 1 for leg in m.legs)


def test_repeated_fire_positions_give_zero_length_legs(paper):
    d = paper.to_dict()
    d["fires"] = [{"name": "A", "position": [0, 0, 0]}, {"name": "B", "position": [30, 80, 10]},
                  {"name": "C", "position": [30, 80, 10]}]
    from swarm import load_scenario

    m = plan_mission(load_scenario(d), seed=0, refine="nlp")
    a, b, c = m.legs
    assert a.pso.length == 0 and c.pso.length == 0
    assert a.refined.success and c.refined.success and b.refined.feasible
    assert m.to_dict()["legs"][2]["refined"]["length"] == pytest.approx(0, abs=1e-9)


def test_long_detour_round_a_wall_above_the_ceiling():
    """A ridge of 150-high peaks under a 100 ceiling, open only at the far end: the lifted
    lines cannot clear it (and are not tried); the PSO seeds find the way round."""
    from swarm import load_scenario

    hills = [{"center": [50, float(y)], "height": 150, "spread": [3, 3]}
             for y in np.arange(0, 76, 2.5)]
    sc = load_scenario({"name": "detour", "workspace": {"lower": [0, 0, 0],
                                                        "upper": [100, 100, 100]},
                        "terrain": {"hills": hills}, "start": {"position": [10, 10, 0]},
                        "fires": [{"name": "F1", "position": [90, 10, 0]}]})
    m = plan_mission(sc, seed=0, refine="nlp")
    leg = m.legs[0]
    assert leg.pso.feasible and leg.refined.feasible
    assert leg.refined.length <= leg.pso.length
    assert leg.refined.path.dense()[:, 1].max() > 80  # round the open end of the ridge
    assert all(name.startswith("pso") for name, _ in leg.attempts)
    assert check_samples(sc.environment, leg.refined.path.dense(0.05)).feasible


# -- issue 8: progress, min_per_fire, the assessment first, Ctrl-C ---------------------------


def test_progress_reports_the_assessment_then_every_leg(paper):
    seen = []
    m = plan_mission(paper, seed=1, progress=seen.append, min_per_fire=2)
    assert seen[0] == "assessed 5 fires, allocated 20 UAVs"
    assert [s.split(":")[0] for s in seen[1:]] == [
        "leg 1/5 start -> F1", "leg 2/5 F1 -> F2", "leg 3/5 F2 -> F3", "leg 4/5 F3 -> F4",
        "leg 5/5 F4 -> F5"]
    assert all(re.search(r", clear \(\d+\.\d\d s\)$", s) for s in seen[1:]), seen
    assert m.min_per_fire == 2 and min(m.table.milp.counts) >= 2
    assert m.to_dict()["min_per_fire"] == 2


def test_unallocatable_fires_fail_before_any_leg_is_planned(monkeypatch):
    import swarm.planning.legs
    from swarm import load_scenario
    from swarm.fires.fire import FireError

    def boom(*a, **k):
        raise AssertionError("a leg was planned")

    monkeypatch.setattr(swarm.planning.legs, "plan_leg", boom)
    flat = load_scenario({"workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
                          "terrain": {"hills": []}, "start": {"position": [0, 0, 0]},
                          "fires": [{"position": [50, 50, 0]}, {"position": [20, 70, 0]}]})
    with pytest.raises(FireError, match=r"fires: F_contrl = A_f x S_f is 0 for all 2 fires"):
        plan_mission(flat)


@pytest.fixture()
def sigint_default():
    """SIGINT handled as Python does from a terminal (KeyboardInterrupt), whatever the suite
    was started with: under nohup or as a shell's background job it is ignored (issue 20:
    these tests then failed with "DID NOT RAISE KeyboardInterrupt")."""
    import signal

    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


def test_sigint_during_a_deferred_block_is_raised_after_it(sigint_default):
    import os
    import signal

    from swarm.runtime.interrupt import sigint_deferred

    steps = []
    with pytest.raises(KeyboardInterrupt):
        with sigint_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            os.kill(os.getpid(), signal.SIGINT)  # several Ctrl-C are one interrupt
            steps.append("the solve went on")
    assert steps == ["the solve went on"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with sigint_deferred():  # no signal: nothing raised
        steps.append("quiet")
    assert steps[-1] == "quiet"


def test_sigint_polled_by_a_native_solver_is_not_lost(sigint_default):
    # CasADi polls Python's signal handlers during an IPOPT solve (PyErr_CheckSignals); a
    # handler that raised there was turned into a failed solve and forgotten
    import signal

    from swarm.runtime.interrupt import sigint_deferred

    with pytest.raises(KeyboardInterrupt):
        with sigint_deferred():
            signal.raise_signal(signal.SIGINT)  # blocked: stays pending ...
            handler = signal.getsignal(signal.SIGINT)
            handler(signal.SIGINT, None)  # ... or run by the solver's polling: recorded


def test_an_ignored_sigint_stays_ignored(sigint_default):
    import os
    import signal

    from swarm.runtime.interrupt import sigint_deferred

    old = signal.signal(signal.SIGINT, signal.SIG_IGN)  # as for a shell's background job
    try:
        with sigint_deferred():
            os.kill(os.getpid(), signal.SIGINT)
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)


def test_the_missions_refiner_defers_sigint_around_each_solve(sigint_default):
    import os
    import signal

    from swarm.runtime.interrupt import deferring_solves

    class Slow:
        n_points = 24

        def solve(self, seed):
            os.kill(os.getpid(), signal.SIGINT)  # arrives during the solve ...
            return seed * 2  # ... which still finishes

    r = deferring_solves(Slow())
    assert r.n_points == 24
    with pytest.raises(KeyboardInterrupt):
        r.solve(3)


def test_a_polish_is_deferred_like_a_solve(sigint_default):
    """Issue 21, defect 4: the multi-start driver polishes the kept result through the
    wrapper (``refiner.polish``), which went to the bare refiner: not deferred."""
    import os
    import signal

    from swarm.runtime.interrupt import deferring_solves

    done = []

    class Slow:
        def polish(self, result):
            os.kill(os.getpid(), signal.SIGINT)  # arrives during the polish's solve ...
            done.append(result)                  # ... which still finishes
            return result

    with pytest.raises(KeyboardInterrupt):
        deferring_solves(Slow()).polish(3)
    assert done == [3]


@pytest.mark.parametrize("large", [False, True])
def test_every_legs_refiner_defers_its_solves(monkeypatch, paper, large):
    """Issue 21, defect 4: the refiners :func:`plan_one_leg` built (for the order's leg
    matrix and the dispatch), and the corridor refiner of a large DEM, were not wrapped."""
    import swarm.planning.legs as legs
    from swarm.planning import coarse
    from swarm.runtime.interrupt import deferring_solves

    used = []

    def spy(leg, refiner, *a, **k):
        used.append(refiner)
        return leg

    monkeypatch.setattr(legs, "_refine", spy)
    if large:
        monkeypatch.setattr(coarse, "is_large", lambda env: True)
        monkeypatch.setattr(coarse, "pso_environment", lambda env: env)
        monkeypatch.setattr(coarse, "corridor_environment", lambda env, paths: env)
        monkeypatch.setattr(coarse, "recheck", lambda env, r: r)
    seq = paper.waypoints_sequence()
    legs.plan_one_leg(paper, "start", seq[0][1], "F1", seq[1][1], refine="nlp",
                      particles=6, iterations=3)
    assert len(used) == 1 and isinstance(used[0], deferring_solves)


def test_mission_json_text_is_json_with_one_line_arrays(mission):
    """swarm.strategy.missionfile.json_text: the same values as json.dumps (floats by repr, NaN and
    infinities as json writes them, non-string keys as strings), nested objects indented,
    arrays of numbers and of points on one line."""
    import json

    from swarm.strategy.missionfile import json_text

    d = mission.to_dict(True)
    text = json_text(d)
    assert json.loads(text) == json.loads(json.dumps(d))
    odd = {"a": [1.5, float("inf"), None, True, "s"], 2: {"b": [[1, 2], [3, 4]]}, None: [],
           "e": {}, "l": [{"x": 0.1 + 0.2}, [1, [2]]]}
    assert json.dumps(json.loads(json_text(odd))) == json.dumps(json.loads(json.dumps(odd)))
    assert '"b": [[1, 2], [3, 4]]' in json_text(odd) and "0.30000000000000004" in json_text(odd)
    samples = text.split('"samples": [[', 1)[1]  # a leg's samples: one line of points
    assert "\n" not in samples.split("]]", 1)[0]


@pytest.mark.slow
def test_the_ctrl_c_tests_pass_when_the_suite_is_started_with_sigint_ignored():
    """Under nohup, or as a shell's background job, the suite inherits SIGINT ignored: the
    Ctrl-C tests failed then with "DID NOT RAISE KeyboardInterrupt" (issue 20). They set the
    default handling themselves."""
    import signal
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                        "tests/test_mission.py", "tests/test_cli.py", "-k",
                        "(sigint or ctrl_c) and not started_with"], cwd=root,
                       capture_output=True, text=True, timeout=600,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    assert r.returncode == 0, r.stdout[-3000:]
    assert "5 passed" in r.stdout


def test_the_mission_schema_is_defined_once(mission):
    """Issue 21, defect 7: ``swarm.strategy.mission.SCHEMA`` and ``missionfile.MISSION_SCHEMA`` were two
    constants for one version; the writer and the reader now share the reader's."""
    import swarm.strategy.mission as sm
    from swarm.strategy import missionfile

    assert not hasattr(sm, "SCHEMA")
    assert mission.to_dict(False)["schema"] == mission.schema == missionfile.MISSION_SCHEMA
    assert missionfile.MISSION_SCHEMA == max(missionfile.SCHEMAS)


def test_one_flown_rule_for_every_reader(mission, paper):
    """Issue 21, defect 8: "which path is flown" was written again in Leg.best_path,
    MissionResult.feasible, the leg summary, the command's not-clear list and the order's
    leg costs. A leg whose refined path is not clear flies its PSO path by every reader."""
    from dataclasses import replace

    import swarm.planning.legs as sm
    from trajopt.feasibility.constraints import FeasibilityReport

    seq = paper.waypoints_sequence()
    leg = sm.plan_one_leg(paper, "start", seq[0][1], "F1", seq[1][1], refine="nlp",
                          particles=10, iterations=10)
    assert leg.refined is not None and leg.refined.report.feasible
    assert sm.flown(leg) == "refined" and leg.best_path is leg.refined.path
    bad = replace(leg.refined.report, feasible=False)
    assert isinstance(bad, FeasibilityReport)
    unclear = replace(leg, refined=replace(leg.refined, report=bad))
    assert sm.flown(unclear) == unclear.flown == "pso"
    assert unclear.best_path is leg.pso.path and sm.flown_plan(unclear) is leg.pso
    assert sm.flown_clear(unclear) == leg.pso.report.feasible
    assert unclear.flown_path().kind == "pso"
    m2 = replace(mission, legs=(unclear,))
    assert m2.feasible == leg.pso.report.feasible
    assert m2.length == pytest.approx(leg.pso.path.length)


def test_every_planned_path_is_a_planned_path_and_flown_is_not_derived_again(mission, paper):
    """Issue 21, "one planned-path model": the PSO plan, the refine result and the path read
    back from mission.json each offer ``path``, ``samples``, ``report``, ``length``,
    ``method``, ``status`` (:class:`trajopt.base.planned.PlannedPath`), so the flown rule reads
    them without probing; and no module outside swarm/strategy/mission.py derives "which path is
    flown" again from ``refined.report.feasible`` (the dispatch's route costs and the
    figures did)."""
    import re
    from dataclasses import replace
    from pathlib import Path

    import swarm.strategy.mission as sm
    from trajopt.base.planned import PlannedPath

    seq = paper.waypoints_sequence()
    leg = sm.plan_one_leg(paper, "start", seq[0][1], "F1", seq[1][1], refine="nlp",
                          particles=10, iterations=10)
    one = replace(mission, legs=(leg,), order=None)
    back = sm.MissionResult.from_dict(json.loads(one.to_json())).legs[0]
    for p in (leg.pso, leg.refined, back.pso, back.refined):
        assert isinstance(p, PlannedPath), type(p)
        assert p.samples.ndim == 2 and p.samples.shape[1] == 3
        assert p.method in ("pso", "nlp", "scp") and isinstance(p.status, str)
        assert p.length > 0 and isinstance(bool(p.report.feasible), bool)
    assert leg.pso.method == back.pso.method == "pso"
    assert leg.refined.method == back.refined.method
    np.testing.assert_allclose(leg.pso.samples, leg.pso.path.dense())
    root = Path(__file__).resolve().parents[1]
    again = re.compile(r"refined\.report\.feasible|refined\.feasible")
    bad = [f"{p.relative_to(root)}: {m.group(0)}"
           for d in ("swarm", "trajopt") for p in sorted((root / d).rglob("*.py"))
           if p.name != "mission.py"
           for m in again.finditer(p.read_text(encoding="utf-8"))]
    assert not bad, bad
