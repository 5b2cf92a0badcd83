"""The refinement's rules for rough ground (issue 18), as general mechanisms: a solved path
that misses by centimetres is lifted clear and checked again; back-offs grow while a miss
repeats; a fallback start is tried whenever no start gave a verified optimum; on a DEM the
kept path is finished along its leg on a finer surface, proven against the same posts."""

from dataclasses import dataclass, field

import numpy as np
import pytest

import trajopt
from trajopt import Environment, Heightmap, Path, Workspace, check, make_refiner
from trajopt.refinement.alongtrack import LocalView, refine_along
from trajopt.refinement.discretisation import discretisation
from trajopt.refinement.restarts import refine_starts


def test_a_path_short_by_centimetres_is_lifted_clear(paper):
    """A refined paper leg lowered by 3 cm cuts the margin; the repair lifts the control
    points acting there, by the miss and a little, and the dense check passes again."""
    env = paper.environment
    seq = paper.waypoints_sequence()
    a, b = seq[0][1], seq[1][1]
    ref = make_refiner("nlp", env)
    r = ref.solve(trajopt.lifted_line(env, a, b, ref.n_points))
    assert r.success
    pts = r.path.points.copy()
    pts[1:-1, 2] -= 0.03
    low = Path(r.path.start, r.path.end, pts[1:-1], "bspline")
    assert not check(env, low).feasible
    fixed = ref._repair(low, pts)
    assert fixed is not None and fixed[1].feasible
    lift = fixed[0][:, 2] - pts[:, 2]
    assert lift[[0, -1]].tolist() == [0.0, 0.0] and 0 < lift.max() < 0.5


def test_back_offs_grow_while_a_miss_repeats(paper):
    env = paper.environment
    ref = make_refiner("nlp", env)
    disc = discretisation(ref.n_points, 64, 128)
    seq = paper.waypoints_sequence()
    pts = ref.initial_points(Path.straight(seq[0][1], seq[1][1], ref.n_points - 2, "bspline")
                             .with_waypoints(Path.straight(seq[0][1], seq[1][1],
                                                           ref.n_points - 2).waypoints))
    beta = np.full(64, ref.safety)
    deficits = np.zeros(65)
    deficits[20] = 0.01  # a dip between samples 19 and 20
    b1, h1 = ref._back_off(disc, pts, beta, np.zeros(64, int), deficits)
    step1 = b1 - beta
    assert step1[19] == pytest.approx(1.5 * 0.01 + 0.1 * ref.safety)
    assert step1[20] == pytest.approx(step1[19]) and step1[:19].max() == 0.0
    # the same miss again: from where the path is (its slack there, if above the back-off),
    # by twice as much
    b2, h2 = ref._back_off(disc, pts, b1, h1, deficits)
    g = env.clearance_of(disc.B @ pts, pts[0], pts[-1])
    assert h2[19] == 2
    assert b2[19] == pytest.approx(max(b1[19], g[19]) + 3.0 * 0.01 + 0.1 * ref.safety)


@dataclass(frozen=True)
class _Report:
    feasible: bool


@dataclass(frozen=True)
class _Result:
    success: bool
    length: float
    report: _Report
    path: object = None
    kept_seed: bool = False
    candidate: object = None
    status: str = ""
    iterations: int = 0
    info: dict = field(default_factory=dict)
    _resume: object = None

    @property
    def feasible(self):
        return self.report.feasible


class _Refiner:
    """Refines the first start into a failure that keeps its (clear) seed, anything else
    into a verified optimum."""

    auto_polish = False

    def __init__(self, env):
        self.env = env
        self.seen = []

    def solve(self, p, seed_report=None, beat=None, polish=None):
        self.seen.append(p)
        ok = len(self.seen) > 1
        return _Result(ok, 90.0 if ok else 100.0, _Report(True), p, not ok)

    def polish(self, r):
        return r


def test_a_fallback_start_is_tried_when_no_start_is_a_verified_optimum(paper):
    env = paper.environment
    seq = paper.waypoints_sequence()
    a, b = seq[0][1], seq[1][1]
    first = ("pso", trajopt.lifted_line(env, a, b, 8))
    spare = ("line", trajopt.lifted_line(env, a, b, 8, lateral=0.1))
    ref = _Refiner(env)
    ms = refine_starts(ref, [first], fallback=[spare])
    assert len(ref.seen) == 2 and ms.best_label == "line" and ms.best.length == 90.0
    # once a start is a verified optimum, the fallback is not refined
    ref2 = _Refiner(env)
    ref2.seen.append(None)  # its next refinement succeeds
    refine_starts(ref2, [first], fallback=[spare])
    assert len(ref2.seen) == 2


def _ridge_dem():
    x = 50.0 * np.arange(41)
    y = 50.0 * np.arange(31)
    X, Y = np.meshgrid(x, y)
    z = 200.0 + 400.0 * np.exp(-((X - 1000.0 - 0.4 * (Y - 750.0)) / 120.0) ** 2)
    return Heightmap.of_posts(x, y, z)


def test_the_local_view_of_the_posts_bounds_them_in_its_own_frame():
    hm = _ridge_dem()
    ang = np.radians(35.0)
    view = LocalView(hm.envelope, (400.0, 300.0), (float(np.cos(ang)), float(np.sin(ang))))
    rng = np.random.default_rng(2)
    lx, ly = rng.uniform(0, 900, 2000), rng.uniform(-200, 300, 2000)
    bx, by = view.to_base(lx, ly)
    np.testing.assert_array_equal(view.height(lx, ly), hm.envelope.height(bx, by))
    lo = np.column_stack([lx, ly])
    top = view.box_max(lo[:, 0], lo[:, 1], lo[:, 0] + 40, lo[:, 1] + 25)
    for k in range(0, 2000, 50):
        px, py = rng.uniform(lx[k], lx[k] + 40, 200), rng.uniform(ly[k], ly[k] + 25, 200)
        assert hm.envelope.height(*view.to_base(px, py)).max() <= top[k]


def test_refining_along_the_leg_is_shorter_and_proven_on_the_posts():
    hm = _ridge_dem()
    env = Environment(hm, Workspace((0, 0, 0), (2000, 1500, 1500)), clearance=40.0)
    a, b = np.array([200.0, 300.0, 260.0]), np.array([1800.0, 1100.0, 260.0])
    ref = make_refiner("nlp", env)
    r = ref.solve(trajopt.lifted_line(env, a, b, ref.n_points))
    assert r.success and r.feasible
    out = refine_along(env, r)
    assert out.feasible and check(env, out.path).feasible
    assert out.info["along"] and out.length < r.length
    np.testing.assert_array_equal(out.path.start, a)
    np.testing.assert_array_equal(out.path.end, b)


def test_a_multistarts_status_is_its_own_word_for_every_method(paper):
    """Issue 21, defect 11: refine_starts reported IPOPT's "Solve_Succeeded" for an SCP
    multi-start too, and patched its message with str.replace."""
    from trajopt.base.status import SUCCESS, Status
    from trajopt.refinement.restarts import multistart

    seq = dict(paper.waypoints_sequence())
    ms = multistart(paper.environment, seq["F2"], seq["F3"], offsets=(0.0,), method="scp")
    assert ms.success and ms.status is Status.BEST_OF_STARTS and ms.status in SUCCESS
    assert ms.message.startswith("best of 1 starts (0 not clear, skipped): line+0.00")
    assert ms.to_dict()["status"] == "Best_Of_Starts"
