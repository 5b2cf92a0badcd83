"""The parametric NLP graph (trajopt.refinement.casadi_model) and its compiled point functions
(trajopt.refinement.casadi_jit): the same g, Jacobian and Hessian as the per-environment graph, one
graph per hill count reused across scenarios, and the interpreted fallback without a C
compiler."""

import os
import subprocess
import sys

import casadi as ca
import numpy as np
import pytest

import swarm
from trajopt.refinement import casadi_jit, casadi_model
from trajopt.refinement.discretisation import discretisation, objective_scale
from trajopt.refinement.nlp import NLPRefiner
from trajopt.refinement.starts import lifted_line


def _point(env, disc, seed):
    ref = NLPRefiner(env, symbolic="MX")
    pts = ref.initial_points(seed)
    return ref, pts, ref._branches(disc, pts)


@pytest.mark.parametrize("K", [64, 160])
def test_parametric_graph_equals_the_per_environment_one(paper, K):
    env = paper.environment
    seq = paper.waypoints_sequence()
    a, b = seq[1][1], seq[2][1]
    disc = discretisation(24, K, 512)
    ref, pts, w = _point(env, disc, lifted_line(env, a, b, 24, lateral=0.1))
    rng = np.random.default_rng(4)
    x = pts[1:-1].ravel(order="F") + rng.normal(0, 0.5, 66)
    s = objective_scale(a, b, 100.0)
    lam = rng.normal(size=K)
    old = ref.build(K).nlp
    L = 0.7 * old["f"] + ca.dot(ca.DM(lam), old["g"])
    fo = ca.Function("o", [old["x"], old["p"]], [old["f"], old["g"],
                                                 ca.jacobian(old["g"], old["x"]),
                                                 ca.triu(ca.hessian(L, old["x"])[0])])
    f1, g1, J1, H1 = (np.asarray(v, float) for v in fo(x, np.concatenate([a, b, w, [s]])))
    pn = casadi_model.parametric_nlp(disc, len(env.terrain.casadi_parameters()))
    pv = casadi_model.parametric_values(env, a, b, w, s)
    f2, _ = pn.functions["grad_f"](x, pv)
    g2, J2 = pn.functions["jac_g"](x, pv)
    H2 = pn.functions["hess_lag"](x, pv, 0.7, lam)
    g3 = ca.Function("g", [pn.nlp["x"], pn.nlp["p"]], [pn.nlp["g"]])(x, pv)
    assert float(f2) == pytest.approx(f1.item(), rel=1e-13)
    for new, ref_ in ((g2, g1), (g3, g1), (J2, J1), (H2, H1)):
        np.testing.assert_allclose(np.asarray(ca.densify(new), float), ref_, rtol=1e-10,
                                   atol=1e-12 * max(1.0, float(np.abs(ref_).max())))


def test_one_graph_per_hill_count_reused_across_scenarios():
    sc = [swarm.random_scenario(k, n_hills=7) for k in (31, 32)]
    assert sc[0].terrain.hills != sc[1].terrain.hills
    refs = [NLPRefiner(s.environment) for s in sc]
    built = [r.build(96) for r in refs]
    assert built[0].symbolic == built[1].symbolic == "parametric"
    assert built[0].nlp is built[1].nlp and built[0].solver is built[1].solver
    # ... and each environment still gets its own constraint (the hills are parameters)
    a, b = np.array([5.0, 5.0, 1.0]), np.array([90.0, 80.0, 2.0])
    x = np.random.default_rng(2).uniform(10, 90, 66)
    w = np.ones(96)
    gfun = ca.Function("g", [built[0].nlp["x"], built[0].nlp["p"]], [built[0].nlp["g"]])
    gs = []
    for s in sc:
        env = s.environment
        g = np.asarray(gfun(x, casadi_model.parametric_values(env, a, b, w, 1.0))).ravel()
        mx = NLPRefiner(env, symbolic="MX").build(96).nlp
        g_mx = ca.Function("g", [mx["x"], mx["p"]], [mx["g"]])(
            x, np.concatenate([a, b, w, [1.0]]))
        np.testing.assert_allclose(g, np.asarray(g_mx).ravel(), rtol=1e-12, atol=1e-12)
        gs.append(g)
    assert np.abs(gs[0] - gs[1]).max() > 1e-3


def test_parametric_matches_the_mx_graph_on_a_paper_leg(paper):
    env = paper.environment
    seq = paper.waypoints_sequence()
    seed = lifted_line(env, seq[2][1], seq[3][1], lateral=-0.1)
    p = NLPRefiner(env, n_samples=96).solve(seed)
    m = NLPRefiner(env, n_samples=96, symbolic="MX").solve(seed)
    assert p.info["symbolic"] == "parametric" and m.info["symbolic"] == "MX"
    assert p.success and m.success
    assert p.length == pytest.approx(m.length, rel=1e-7)


def test_overridden_casadi_terrain_is_not_parametric(paper):
    from trajopt import Environment, GaussianHills

    class Capped(GaussianHills):
        def casadi(self, x, y):
            return ca.fmin(super().casadi(x, y), 10.0)

    env = paper.environment
    capped = Environment(Capped(env.terrain.hills), env.workspace, env.clearance)
    assert casadi_model.parametric_terrain(env)
    assert not casadi_model.parametric_terrain(capped)
    assert NLPRefiner(capped).build(64).symbolic == "MX"


def test_compiled_point_function_is_cached_on_disk(tmp_path, monkeypatch):
    if casadi_jit.compiler() is None:
        pytest.skip("no C compiler on this machine (the fallback is tested below)")
    monkeypatch.setenv("FIRESWARM_CACHE", str(tmp_path))
    monkeypatch.setattr(casadi_jit, "_LOADED", {})
    F, _ = casadi_model.point_function(11)
    ins = F.sx_in()
    fn = ca.Function("test_point_g", ins, [F.call(ins)[0]])
    c1 = casadi_jit.compiled(fn)
    assert c1 is not fn and c1.class_name() == "External"
    libs = list((tmp_path / "casadi").glob("test_point_g_*.so"))
    assert len(libs) == 1
    stamp = libs[0].stat().st_mtime_ns
    monkeypatch.setattr(casadi_jit, "_LOADED", {})
    c2 = casadi_jit.compiled(fn)  # a new process would do this: load, no compile
    assert libs[0].stat().st_mtime_ns == stamp
    rng = np.random.default_rng(1)
    args = [rng.uniform(0, 50, 3), rng.uniform(0, 50, 3), 0.3, 2.0, 0.5,
            np.concatenate([[1.0], rng.uniform(0.1, 50, 10)])]
    assert float(c1(*args)) == float(c2(*args))
    assert float(c1(*args)) == pytest.approx(float(fn(*args)), rel=1e-14)


def test_without_a_compiler_the_interpreted_function_is_used(monkeypatch):
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.delenv("CC", raising=False)
    assert casadi_jit.compiler() is None
    x = ca.SX.sym("x", 2)
    fn = ca.Function("f", [x], [ca.exp(x[0]) * x[1]])
    assert casadi_jit.compiled(fn) is fn
    monkeypatch.setenv("PATH", os.environ["PATH"])
    monkeypatch.setenv("FIRESWARM_JIT", "0")
    assert casadi_jit.compiler() is None


def test_a_failing_compiler_falls_back(tmp_path, monkeypatch):
    bad = tmp_path / "cc"
    bad.write_text("#!/bin/sh\necho broken >&2\nexit 1\n")
    bad.chmod(0o755)
    monkeypatch.setenv("CC", str(bad))
    monkeypatch.setenv("FIRESWARM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(casadi_jit, "_LOADED", {})
    x = ca.SX.sym("x", 2)
    fn = ca.Function("f_broken_cc", [x], [ca.exp(x[0]) * x[1]])
    assert casadi_jit.compiled(fn) is fn


@pytest.mark.slow
def test_mission_without_compiler_gives_the_same_paths(tmp_path):
    """The whole paper mission in a process without a C compiler (the CI machine may have
    none): the same refined lengths as with compiled point functions, to rounding."""
    code = ("import json, swarm; from swarm.strategy.mission import plan_mission; "
            "m = plan_mission(swarm.load_scenario('yan2024'), seed=0, refine='nlp', "
            "tracking_margin=False, timing=False); "
            "print(json.dumps([leg.refined.length for leg in m.legs]))")
    out = {}
    for jit in ("0", "1"):
        env = dict(os.environ, FIRESWARM_JIT=jit, FIRESWARM_CACHE=str(tmp_path))
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env=env, check=True)
        out[jit] = [float(v) for v in res.stdout.strip().splitlines()[-1][1:-1].split(",")]
    np.testing.assert_allclose(out["0"], out["1"], rtol=1e-8)
