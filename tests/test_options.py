"""Issue 21: refiners registered as data with typed options, and one MissionOptions that the
command and ``plan_mission`` share (docs/architecture.md)."""

import re

import pytest

from swarm.cli import _build_parser, main
from swarm.strategy.options import MissionOptions
from trajopt.base.errors import InputError
from trajopt.refinement import registry
from trajopt.refinement.options import NlpOptions, ScpOptions
from trajopt.refinement.registry import METHODS, make_refiner, refiner_options


def _choices(parser, sub, dest):
    action = next(a for a in parser._subparsers._group_actions[0].choices[sub]._actions
                  if a.dest == dest)
    return tuple(action.choices)


def test_the_methods_and_the_command_choices_come_from_the_registry():
    assert METHODS == tuple(registry._REGISTRY) == ("nlp", "scp")
    assert _choices(_build_parser(), "mission", "refine") == (*METHODS, "none")


def test_a_registered_refiner_reaches_the_methods_the_command_and_make_refiner(paper):
    from trajopt.refinement.nlp import NLPRefiner

    class Mine(NLPRefiner):
        pass

    saved = dict(registry._REGISTRY)
    try:
        registry.register_refiner("mine", Mine, NlpOptions)
        assert METHODS == ("nlp", "scp", "mine")  # the name imported before, live
        assert MissionOptions(refine="mine").refine_options == NlpOptions()
        assert "mine" in _choices(_build_parser(), "mission", "refine")
        ref = make_refiner("mine", paper.environment, max_iter=50)
        assert isinstance(ref, Mine) and ref.max_iter == 50
        assert make_refiner("mine", paper.environment, {"max_iter": 50}) is ref
        with pytest.raises(InputError, match="options_cls"):
            registry.register_refiner("bad", Mine, dict)
    finally:
        registry._REGISTRY.clear()
        registry._REGISTRY.update(saved)


def test_options_are_hashable_and_equal_for_equal_input():
    a = NlpOptions.from_dict({"max_iter": 50, "ipopt": {"print_level": 0, "mu_strategy": "adaptive"}})
    b = refiner_options("nlp", {"ipopt": {"mu_strategy": "adaptive", "print_level": 0},
                                "max_iter": 50})
    assert a == b and hash(a) == hash(b) and a is not b
    assert a.ipopt == (("mu_strategy", "adaptive"), ("print_level", 0))
    assert a.kwargs()["ipopt"] == {"mu_strategy": "adaptive", "print_level": 0}
    assert a != NlpOptions(max_iter=51)
    assert refiner_options("scp") == ScpOptions() and hash(ScpOptions(osqp={"eps_abs": 1e-6}))
    assert refiner_options("nlp", a) is a
    with pytest.raises(InputError, match="ScpOptions given to the nlp"):
        refiner_options("nlp", ScpOptions())


@pytest.mark.parametrize("method, options, match", [
    ("nlp", {"max_iters": 5}, r"refine option 'max_iters': unknown for nlp \(use one of .*max_iter"),
    ("nlp", {"max_iter": 0}, "refine option max_iter: need a whole number >= 1, got 0"),
    ("nlp", {"tol": "small"}, "refine option tol: need a positive number, got 'small'"),
    ("nlp", {"ipopt": 3}, "refine option ipopt: need a table of solver options"),
    ("nlp", {"path_constraints": ["x"]}, r"refine option path_constraints\[0\]: need a callable"),
    ("scp", {"osqp": {"x": bytearray(b"1")}}, "refine option osqp.x"),
    ("scp", {"penalty": -1}, "refine option penalty: need a positive number"),
    ("scp", {"warm_start": True}, "refine option 'warm_start': unknown for scp"),
    ("ipopt", {}, "refine method: unknown method 'ipopt'"),
])
def test_a_bad_option_is_one_input_error_naming_it(method, options, match):
    with pytest.raises(InputError, match=match):
        refiner_options(method, options)


def test_the_cache_keys_on_the_options_object(paper):
    env = paper.environment
    a = make_refiner("nlp", env, NlpOptions(max_iter=40, ipopt={"print_level": 0}))
    assert make_refiner("nlp", env, max_iter=40, ipopt={"print_level": 0}) is a
    assert make_refiner("nlp", env, {"max_iter": 40, "ipopt": [("print_level", 0)]}) is a
    assert make_refiner("nlp", env) is make_refiner("nlp", env, NlpOptions())


def test_mission_options_validate_and_freeze():
    o = MissionOptions(refine="nlp", refine_options={"max_iter": 40}, pso={"particles": 30})
    assert o.refine_options == NlpOptions(max_iter=40) and o.pso == (("particles", 30),)
    assert hash(o) == hash(MissionOptions(refine="nlp", refine_options=NlpOptions(max_iter=40),
                                          pso=(("particles", 30),)))
    assert MissionOptions(refine=None).refine == "none" and MissionOptions().refine_options is None
    assert MissionOptions.from_kwargs(seed=2, particles=30, iterations=5).pso == (
        ("iterations", 5), ("particles", 30))
    assert o.updated(refine="scp").refine_options == ScpOptions()
    for kwargs, match in [({"seed": -1}, "seed: need a whole number >= 0"),
                          ({"n_uavs": 0}, "uavs: need a whole number >= 1"),
                          ({"order": "random"}, "order: unknown order 'random'"),
                          ({"refine": "ipopt"}, "refine: unknown method 'ipopt'"),
                          ({"refine_options": {"tol": 1}}, "refine_options: given, but refine "
                                                           "is none"),
                          ({"refine": "nlp", "refine_options": {"x": 1}}, "refine option 'x'"),
                          ({"n_jobs": 0}, "n_jobs: need -1"),
                          ({"dispatch": "yes"}, "dispatch: need true or false"),
                          ({"pso": {"swarm": 3}}, "pso option 'swarm': unknown")]:
        with pytest.raises(InputError, match=match):
            MissionOptions(**kwargs)
    with pytest.raises(InputError, match="mission option 'sed': unknown"):
        MissionOptions.from_kwargs(sed=1)


def test_plan_mission_names_an_unknown_keyword(paper):
    from swarm.strategy.mission import plan_mission

    with pytest.raises(InputError, match="mission option 'refin': unknown"):
        plan_mission(paper, refin="nlp")


def test_plan_mission_reads_the_options_as_the_keywords(paper):
    from swarm.strategy.mission import plan_mission

    kw = dict(seed=1, refine=None, timing=False, particles=10, iterations=5)
    a = plan_mission(paper, **kw).to_dict()
    b = plan_mission(paper, MissionOptions.from_kwargs(**kw)).to_dict()
    c = plan_mission(paper, MissionOptions(seed=5), seed=1, refine=None, timing=False,
                     pso={"particles": 10, "iterations": 5}).to_dict()
    assert _untimed(a) == _untimed(b) == _untimed(c)


def _untimed(d):
    """A mission dict without its wall-clock fields (``time_s``, ``timings_s``)."""
    if isinstance(d, dict):
        return {k: _untimed(v) for k, v in d.items() if k not in ("time_s", "timings_s")}
    if isinstance(d, list):
        return [_untimed(v) for v in d]
    return d


@pytest.mark.parametrize("option, match", [
    ("max_iters=5", "refine option 'max_iters': unknown for nlp"),
    ("max_iter=0", "refine option max_iter: need a whole number >= 1, got 0"),
    ("polish=maybe", "refine option polish: need true or false, got .maybe."),
    ("max_iter", "--refine-option: need KEY=VALUE, got 'max_iter'"),
])
def test_a_bad_refine_option_exits_2_with_one_line(tmp_path, capsys, option, match):
    out = tmp_path / "out"
    code = main(["-q", "mission", "--no-figures", "--out", str(out), "--refine-option", option])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1, err
    assert re.search(match, err), err
    assert not out.exists()


def test_a_refine_option_reaches_the_refiner(tmp_path, capsys):
    """``--refine-option`` builds the method's options: a cap of one IPOPT iteration shows in
    every refined leg's status (it stops at the cap)."""
    import json

    assert main(["-q", "mission", "--no-figures", "--no-dispatch", "--out", str(tmp_path),
                 "--refine-option", "max_iter=1", "--refine-option", "max_rounds=1"]) in (0, 3)
    legs = json.loads((tmp_path / "mission.json").read_text())["legs"]
    assert {leg["refined"]["status"] for leg in legs} == {"Maximum_Iterations_Exceeded"}
