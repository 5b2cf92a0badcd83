"""swarm.planning.coarse and the one leg pipeline on large DEMs (docs/real-terrain.md): the decimated
and corridor environments keep every field of the full one (a fixed wing's envelope
included), the recheck's verdict agrees with its report, and every leg planner
(:func:`swarm.planning.legs.plan_one_leg`, which the mission, the order and the dispatch call)
plans coarse-to-fine. ``trajopt.terrains.terrain.LARGE`` is lowered so that a small grid counts as large."""

from dataclasses import replace

import numpy as np
import pytest

import swarm.planning.legs as legs
import trajopt.terrains.terrain
from swarm import load_scenario
from swarm.planning import coarse
from trajopt import Environment, Heightmap, Path, Workspace, check
from trajopt.base.status import Status
from trajopt.feasibility.envelope import FlightEnvelope

ENVELOPE = FlightEnvelope(1 / 60, 0.2, 0.2)


def _grid_env(n=121, envelope=ENVELOPE):
    """A ridge across a 120 x 120 grid of 1-unit cells (not any tuned world)."""
    x = np.linspace(0.0, 120.0, n)
    y = np.linspace(0.0, 120.0, n)
    xx, yy = np.meshgrid(x, y)
    z = 8.0 * np.exp(-((xx - 60.0) / 12.0) ** 2) + 0.5 * np.sin(yy / 9.0) + 1.0
    return Environment(Heightmap.of_posts(x, y, z), Workspace((0, 0, 0), (120, 120, 60)),
                       1.0, None, envelope)


def test_replace_keeps_every_field_the_envelope_included():
    env = _grid_env()
    ws = Workspace((10, 10, 0), (90, 90, 50))
    for changed, value in (("clearance", 2.0), ("workspace", ws), ("ramp", 3.0)):
        new = env.replace(**{changed: value})
        assert getattr(new, changed) == value
        for name in ("terrain", "workspace", "clearance", "ramp", "envelope"):
            if name != changed:
                assert getattr(new, name) == getattr(env, name), (changed, name)
    with pytest.raises(ValueError, match="planner.clearance"):
        env.replace(clearance=-1.0)  # validated like a new one
    with pytest.raises(TypeError, match="envelop"):
        env.replace(envelop=None)


def test_the_coarse_and_corridor_environments_keep_the_envelope(monkeypatch):
    """Issue 21, defect 1: both were rebuilt without ``envelope``, so the PSO and the
    corridor NLP of a fixed wing on a large DEM ignored its turn and climb limits."""
    monkeypatch.setattr(trajopt.terrains.terrain, "LARGE", 1000)
    monkeypatch.setattr(coarse, "COARSE_SIDE", 40)
    env = _grid_env()
    assert coarse.is_large(env)
    pe = coarse.pso_environment(env)
    assert pe.terrain.heights.size < env.terrain.heights.size  # decimated
    p = Path.straight((5, 5, 20), (115, 110, 20), 4, kind="bspline")
    ce = coarse.corridor_environment(env, [p])
    for e in (pe, ce):
        assert e.envelope is ENVELOPE
        assert (e.clearance, e.ramp) == (env.clearance, env.ramp)
    assert coarse.pso_environment(env) is pe  # cached ...
    assert "_coarse" not in vars(env)          # ... without mutating the frozen environment


def test_recheck_makes_the_verdict_agree_with_the_full_grid(monkeypatch, paper):
    """Issue 21, defect 2: ``recheck`` replaced the report but left ``success``/``status``,
    so a refinement could say success with an infeasible report."""
    from trajopt import make_refiner

    env = paper.environment
    seq = paper.waypoints_sequence()
    a, b = seq[0][1], seq[1][1]
    r = make_refiner("nlp", env).solve(Path.straight(a, b, 10, kind="bspline").with_waypoints(
        Path.straight(a, b, 10, kind="bspline").waypoints + [0.0, 0.0, 30.0]))
    assert r.success and r.report.feasible
    under = replace(r, path=Path(r.path.start, r.path.end,
                                 r.path.waypoints - [0.0, 0.0, 80.0], r.path.kind))
    assert not check(env, under.path).feasible
    out = coarse.recheck(env, under)
    assert not out.report.feasible
    assert not out.success and out.status == Status.DENSE_CHECK_FAILED
    assert "full grid" in out.message
    assert coarse.recheck(env, r).success  # a clear result keeps its verdict


def _dem_scenario(tmp_path):
    """The small projected GeoTIFF of tests/dem_scene.py, with a small swarm."""
    import dem_scene

    scen = load_scenario(dem_scene.write_dem_scenario(tmp_path))
    return replace(scen, planner=replace(scen.planner, particles=8, iterations=4))


def test_plan_one_leg_plans_coarse_to_fine_on_a_large_dem(monkeypatch, tmp_path):
    """Issue 21, defect 3: ``plan_one_leg`` (the order's and the dispatch's leg planner)
    ran the PSO on the full grid of a large DEM; it now plans as the mission does."""
    scen = _dem_scenario(tmp_path)
    env = legs.planning_environment(scen)
    monkeypatch.setattr(trajopt.terrains.terrain, "LARGE", env.terrain.heights.size // 4)
    monkeypatch.setattr(coarse, "COARSE_SIDE", 30)
    assert coarse.is_large(env)
    seen = []
    real = legs.plan_leg

    def spy(e, *a, **k):
        seen.append(e.terrain.heights.size)
        return real(e, *a, **k)

    monkeypatch.setattr(legs, "plan_leg", spy)
    seq = scen.waypoints_sequence()
    leg = legs.plan_one_leg(scen, "start", seq[0][1], "F1", seq[1][1], seed=0, env=env)
    assert seen and seen[0] < env.terrain.heights.size  # the PSO ran on the decimated grid
    full = check(env, leg.pso.path)  # judged on the full grid
    assert (leg.pso.report.feasible, leg.pso.report.n_samples) == (full.feasible,
                                                                    full.n_samples)
