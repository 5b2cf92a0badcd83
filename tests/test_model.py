"""One model of the constraints (issue 12): the margin's numpy and CasADi forms agree, the SCP
differentiates the NLP's own graph, the modules do one job each and import without a cycle,
one status vocabulary, the fused PSO objective equals the numpy one, imports are lazy."""

import json
import subprocess
import sys

import numpy as np
import pytest

from trajopt import Environment, GaussianHills, Hill, LegObjective, Path, Status, Workspace
from trajopt.feasibility.margin import CA, ClearanceMargin

HILLS = GaussianHills((Hill((40, 50), 50, (6, 9)), Hill((70, 30), 30, (3, 4))))
ENV = Environment(HILLS, Workspace((0, 0, 0), (100, 100, 100)), clearance=0.5)


def test_margin_numpy_and_casadi_forms_are_one_definition():
    import casadi as ca
    rng = np.random.default_rng(3)
    m = ClearanceMargin(0.7, 2.5)
    p = rng.uniform(0, 10, (40, 3))
    a, b = rng.uniform(0, 10, 3), rng.uniform(0, 10, 3)
    P, A, B = ca.SX.sym("p", 40, 3), ca.SX.sym("a", 3), ca.SX.sym("b", 3)
    f = ca.Function("m", [P, A, B], [m.exact(P, A, B, CA), m.ramp_length(A, B, CA)])
    exact, r = f(p, a, b)
    np.testing.assert_allclose(np.asarray(exact).ravel(), m.exact(p, a, b), rtol=1e-14)
    assert float(r) == pytest.approx(m.ramp_length(a, b), rel=1e-14)
    # the smooth branch form is never below the exact margin (conservative)
    e = np.where(np.arange(40)[:, None] < 20, a, b)
    for w in (np.zeros(40), np.ones(40)):
        assert np.all(m.branch(p, e, w, m.ramp_length(a, b)) >= m.exact(p, a, b) - 1e-12)


def test_scp_uses_casadis_jacobian_of_the_nlps_constraint():
    from trajopt.refinement.discretisation import discretisation
    from trajopt.refinement.scp import SCPRefiner

    ref = SCPRefiner(ENV)
    disc = discretisation(24, 64)
    P = Path.straight([5, 5, 1], [95, 80, 20], 22, "bspline").points.copy()
    P[1:-1, 2] += 40
    w = np.zeros(64)
    p, g, grad = ref._g_and_grad(disc, P, w)
    assert np.all(g <= ENV.clearance_of(p, P[0], P[-1]) + 1e-9)  # conservative branch form
    from trajopt.refinement.casadi_model import evaluate

    fn = ref._gfun[64]
    h = 1e-6
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        fd = (evaluate(fn, p + d, P[0], P[-1], w)[0]
              - evaluate(fn, p - d, P[0], P[-1], w)[0]) / (2 * h)
        np.testing.assert_allclose(grad[:, k], fd, rtol=1e-5, atol=1e-6)
    # and the terrain part is the analytic gradient of Eq. 1
    zx, zy = HILLS.gradient(p[:, 0], p[:, 1])
    w1 = np.ones(64)
    _, _, g1 = ref._g_and_grad(disc, P, w1)
    np.testing.assert_allclose(g1[:, 0], -zx, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g1[:, 1], -zy, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(g1[:, 2], 1.0)


def test_refine_modules_import_without_the_registry():
    code = ("import sys, trajopt.refinement.nlp, trajopt.refinement.scp; "
            "print('trajopt.refinement.registry' in sys.modules, 'trajopt.refinement.restarts' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "False"]
    # the façade module's names stay importable (the methods' own compatibility names went:
    # they imported the registry back, the nlp/scp <-> registry circle of tests/test_layers.py)
    from trajopt.refinement.refine import (  # noqa: F401
        METHODS,
        RefineResult,
        lifted_line,
        make_refiner,
    )


def test_import_is_lazy():
    code = ("import sys, swarm, trajopt; "
            "print(any(m in sys.modules for m in ('casadi', 'cvxpy', 'matplotlib', 'numba')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


def test_one_status_vocabulary_string_compatible():
    from swarm.optimisers.pso import minimize

    r = minimize(lambda x: (x * x).sum(axis=1), np.zeros(2), np.ones(2), seed=0)
    assert isinstance(r.status, Status) and r.status == "max_iterations"
    assert json.dumps({"s": r.status}) == '{"s": "max_iterations"}'
    assert r.to_dict()["status"] == "max_iterations" and f"{r.status}" == "max_iterations"
    assert Status.of("Solve_Succeeded") is Status.SOLVE_SUCCEEDED
    assert Status.of("something new") == "something new"  # unknown words are kept


def test_defaults_are_defined_once():
    import inspect

    from swarm.strategy.mission import plan_mission
    from trajopt.base import defaults
    from trajopt.refinement.nlp import NLPRefiner
    from trajopt.refinement.starts import lifted_line

    # n_uavs=None: the scenario's [fleet] size, whose default is the one N_UAVS
    assert "options" in inspect.signature(plan_mission).parameters
    from dataclasses import fields

    from swarm.cli import _build_parser as build_parser
    from swarm.planning.legs import plan_one_leg
    from swarm.strategy.options import MissionOptions
    from trajopt.refinement.options import NlpOptions, RefinerOptions, ScpOptions
    from trajopt.refinement.refiner import Refiner
    from trajopt.refinement.scp import SCPRefiner

    o = MissionOptions()
    assert o.n_uavs is None
    assert (o.pso_seeds, o.refine_starts) == (defaults.PSO_SEEDS, defaults.REFINE_STARTS)
    leg = inspect.signature(plan_one_leg).parameters
    assert (leg["pso_seeds"].default, leg["refine_starts"].default) == (o.pso_seeds,
                                                                       o.refine_starts)
    # the command's defaults are the options' (its --refine default, nlp, is its own choice)
    args = build_parser().parse_args(["mission"])
    assert (args.seed, args.order, args.jobs, args.min_per_fire, args.no_dispatch) == (
        o.seed, o.order, o.n_jobs, o.min_per_fire, False)
    # each refiner's constructor defaults are its options class's
    for cls, opts in ((Refiner, RefinerOptions), (NLPRefiner, NlpOptions),
                      (SCPRefiner, ScpOptions)):
        sig = inspect.signature(cls).parameters
        for f in fields(opts):
            if f.name in sig and f.name not in opts.MAPPINGS + opts.SEQUENCES:
                assert sig[f.name].default == f.default, (cls.__name__, f.name)
    from swarm.scenarios.scenario import Fleet
    assert Fleet().size == defaults.N_UAVS
    assert inspect.signature(NLPRefiner).parameters["n_points"].default == defaults.N_POINTS
    assert inspect.signature(lifted_line).parameters["n_points"].default == defaults.N_POINTS


def test_a_changed_default_reaches_every_reader():
    """Issue 21, defect 9: ``defaults.CLEARANCE``/``PRESET`` were read by nothing while 0.5,
    3, "paper" and 100 were written again in scenario.py, environment.py and missionfile.py.
    With the defaults changed before anything imports them, every reader follows."""
    from pathlib import Path

    code = """
import sys, types
from pathlib import Path
d = types.ModuleType("trajopt.base.defaults")  # the defaults file, changed, read before trajopt
exec(Path("trajopt/base/defaults.py").read_text(), d.__dict__)
d.CLEARANCE, d.PRESET, d.N_WAYPOINTS, d.PSO_SAMPLES, d.N_UAVS = 0.7, "inertia", 4, 120, 9
sys.modules["trajopt.base.defaults"] = d
from swarm.scenarios.scenario import PlannerSettings, load_scenario
from swarm.strategy.missionfile import mission_from_dict
from swarm.optimisers.pso import preset
from trajopt import Environment, GaussianHills, Hill
sc = load_scenario({"workspace": {"lower": [0, 0, 0], "upper": [100, 100, 100]},
                    "terrain": {"hills": [{"center": [50, 50], "height": 20, "spread": [9, 9]}]},
                    "start": {"position": [5, 5, 5]},
                    "fires": [{"name": "F1", "position": [90, 90, 5]}]})
pl = sc.planner
assert (pl.clearance, pl.preset, pl.waypoints, pl.samples) == (0.7, "inertia", 4, 120), pl
assert PlannerSettings() == pl, PlannerSettings()
env = Environment(GaussianHills((Hill((50, 50), 20, (9, 9)),)))
assert env.clearance == 0.7 and Environment.from_dict(
    {k: v for k, v in env.to_dict().items() if k != "clearance"}).clearance == 0.7
assert preset(None).name == "inertia"
from swarm.strategy.mission import plan_mission
md = plan_mission(sc, timing=False, tracking_margin=False, particles=6, iterations=3).to_dict()
assert md["preset"] == "inertia"
m = mission_from_dict({k: v for k, v in md.items() if k not in ("preset", "uavs")})
assert (m.preset, m.uavs) == ("inertia", 9), (m.preset, m.uavs)
print("ok")
"""
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, cwd=Path(__file__).resolve().parents[1])
    assert r.returncode == 0 and r.stdout.strip() == "ok", r.stderr[-2000:]


def test_the_dead_code_is_gone():
    """Issue 21, defect 9 (the part outside dispatch/deconflict/export): nothing used these."""
    from swarm.strategy.missionfile import MissionResult
    from trajopt import Environment
    from trajopt.refinement.refine_result import RefineResult

    assert not hasattr(Environment, "with_clearance")
    assert not hasattr(RefineResult, "gap_to_seed")
    assert not hasattr(MissionResult, "flown_paths")


@pytest.mark.parametrize("seed", range(4))
def test_fused_objective_equals_the_numpy_one(seed):
    rng = np.random.default_rng(seed)
    hills = GaussianHills(tuple(Hill(tuple(rng.uniform(0, 100, 2)), rng.uniform(10, 80),
                                     tuple(rng.uniform(1, 12, 2))) for _ in range(5)))
    env = Environment(hills, Workspace((0, 0, 0), (100, 100, 100)), rng.uniform(0, 2))
    a, b = rng.uniform(0, 100, 3), rng.uniform(0, 100, 3)
    w = rng.uniform(-20, 120, (50, 9))
    fast = LegObjective(env, a, b, engine="numba").parts(w)
    ref = LegObjective(env, a, b, engine="numpy").parts(w)
    for u, v in zip(fast, ref):
        np.testing.assert_allclose(u, v, rtol=1e-12, atol=1e-9)


def test_extra_path_constraints_enter_the_nlp(paper):
    """The place for vehicle constraints: a builder's rows become NLP constraints."""
    from trajopt.refinement.nlp import NLPRefiner
    from trajopt.refinement.starts import lifted_line

    env = paper.environment
    seq = dict(paper.waypoints_sequence())
    cap = 40.0

    def ceiling(env, P, disc):  # every control point below z = cap
        return P[:, 2], -np.inf, cap

    seed = lifted_line(env, seq["F1"], seq["F2"])
    r = NLPRefiner(env, path_constraints=[ceiling]).solve(seed)
    assert r.success, r.message
    assert r.path.points[:, 2].max() <= cap + 1e-6
    with pytest.raises(ValueError, match="path_constraints"):
        NLPRefiner(env, path_constraints=[42])
