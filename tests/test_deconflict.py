"""Separation (swarm/deconflict.py): the independent check, the SCP, the prioritised scheme."""

import math

import numpy as np
import pytest

from swarm.deconflict import SampledTrack, Track, prioritise, scp_separate, separation_check
from trajopt.trajectory import Trajectory


def line(a, b, t0, duration, k=41):
    """A rest-to-rest straight flight a -> b over [t0, t0 + duration] (smoothstep in time)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    s = np.linspace(0, 1, k)
    w = s**3 * (10 - 15 * s + 6 * s * s)
    w1 = 30 * s**2 * (1 - s) ** 2 / duration
    w2 = 60 * s * (1 - s) * (1 - 2 * s) / duration**2
    tr = Trajectory(s * duration, a + w[:, None] * (b - a), w1[:, None] * (b - a),
                    w2[:, None] * (b - a))
    return tr


def test_check_measures_a_known_crossing():
    # two UAVs cross at right angles; the closest approach is analytic
    a = Track("a", ((0.0, line([0, 0, 10], [40, 0, 10], 0, 10)),))
    b = Track("b", ((0.0, line([20, -20, 12], [20, 20, 12], 0, 10)),))
    rep = separation_check([a, b], 3.0, speed_bound=8.0)
    t = np.linspace(0, 10, 200001)
    exact = float(np.linalg.norm(a.position(t) - b.position(t), axis=1).min())
    assert exact == pytest.approx(2.0, abs=1e-6)  # they meet at (20, 0) two units apart
    assert rep.min - rep.bound <= exact <= rep.min
    assert rep.conflicts == 1 and rep.details[0].min_distance == pytest.approx(exact, abs=rep.bound)
    c = rep.details[0]
    assert c.t_first < 5.0 < c.t_last and {c.a, c.b} == {"a", "b"}
    assert rep.bound == pytest.approx(rep.speed_bound * rep.dt)


def test_check_reads_samples_and_tracks_alike():
    a = Track("a", ((2.0, line([0, 0, 5], [30, 0, 5], 0, 8)),))
    b = Track("b", ((0.0, line([30, 4, 5], [0, 4, 5], 0, 8)),))
    t = np.linspace(0, 12, 1201)
    sa, sb = SampledTrack("a", t, a.position(t)), SampledTrack("b", t, b.position(t))
    r1 = separation_check([a, b], 3.0, speed_bound=10.0)
    r2 = separation_check([sa, sb], 3.0, speed_bound=max(sa.max_speed(), sb.max_speed()))
    assert r1.conflicts == r2.conflicts == 0
    assert r1.min == pytest.approx(4.0, abs=0.01) and r2.min == pytest.approx(4.0, abs=0.01)


def test_track_holds_before_and_after_its_pieces():
    tr = line([0, 0, 0], [0, 0, 6], 0, 3)
    a = Track("a", ((5.0, tr),))
    assert np.allclose(a.position(0.0), [0, 0, 0]) and np.allclose(a.position(100.0), [0, 0, 6])
    assert np.allclose(a.velocity(1.0), 0) and a.end_time == 8.0
    assert np.allclose(a.shifted(2.0).position(7.0), a.position(5.0))


def test_scp_separates_a_head_on_pair():
    # forced conflict: two UAVs fly the same line in opposite directions at the same time
    h = 0.1
    t = np.arange(0, 10 + 1e-9, h)
    s = (t / 10) ** 3 * (10 - 15 * t / 10 + 6 * (t / 10) ** 2)
    a = np.stack([50 * s, 0 * t, 10 + 0 * t], 1)
    b = np.stack([50 - 50 * s, 0 * t, 10 + 0 * t], 1)
    assert np.linalg.norm(a - b, axis=1).min() < 1e-9
    r = scp_separate(np.stack([a, b]), [], h, 3.3, max_speed=12.0, max_accel=3.0,
                     max_climb=4.0, max_descent=3.0)
    assert r.success, r.message
    p = r.positions
    assert np.linalg.norm(p[0] - p[1], axis=1).min() >= 3.3 - 1e-6
    for q, nom in zip(p, (a, b)):
        assert np.allclose(q[:2], nom[:2]) and np.allclose(q[-2:], nom[-2:])
        assert (np.linalg.norm(np.diff(q, axis=0), axis=1) / h).max() <= 12.0 + 1e-6
        assert (np.linalg.norm(np.diff(q, 2, axis=0), axis=1) / h**2).max() <= 3.0 + 1e-6
        assert (np.diff(q[:, 2]) / h).max() <= 4.0 + 1e-6


def test_prioritised_scheme_resolves_a_forced_conflict():
    # the second UAV crosses the first's path at the same moment: a delay (or the SCP)
    # must clear it, and the independent check must agree
    loc = Track("locator", ((0.0, line([0, 20, 10], [60, 20, 10], 0, 12)),))
    mover = Track("m", ((0.0, line([30, -5, 10], [30, 45, 10], 0, 12)),))
    before = separation_check([loc, mover], 3.0, speed_bound=12.0)
    assert before.conflicts == 1 and before.min < 0.01  # they would collide at t = 6 s

    def make(t, p, v, a):
        return Trajectory(t, p, v, a)

    placed = prioritise([loc], [mover], 3.0, speed=12.0, max_accel=3.0, max_climb=4.0,
                        max_descent=3.0, t_end=60.0, make_trajectory=make)
    assert placed[0].resolved
    after = separation_check([loc, placed[0].track], 3.0, speed_bound=12.0, t_end=60.0)
    assert after.conflicts == 0 and after.min >= 3.0


def test_prioritised_scheme_swerves_when_no_delay_can_help():
    # the obstacle hovers on the mover's path for the whole mission: only the SCP helps
    hover = Track("h", ((0.0, line([30, 25, 10], [30, 25, 10.0001], 0, 1)),))
    mover = Track("m", ((5.0, line([30, 0, 10], [30, 50, 10], 0, 14)),))
    placed = prioritise([hover], [mover], 3.0, speed=12.0, max_accel=3.0, max_climb=4.0,
                        max_descent=3.0, t_end=40.0, max_delay=5.0,
                        make_trajectory=lambda t, p, v, a: Trajectory(t, p, v, a))
    pl = placed[0]
    assert pl.resolved and pl.scp and pl.scp[-1].success
    rep = separation_check([hover, pl.track], 3.0, speed_bound=13.0, t_end=40.0)
    assert rep.conflicts == 0
    # the swerve keeps the ends: it still starts and ends where it was planned
    assert np.allclose(pl.track.position(0.0), [30, 0, 10])
    assert np.allclose(pl.track.position(40.0), [30, 50, 10], atol=1e-6)


def test_bad_inputs_are_refused():
    a = Track("a", ((0.0, line([0, 0, 0], [1, 0, 0], 0, 1)),))
    with pytest.raises(ValueError, match="separation"):
        separation_check([a, a], -1.0, speed_bound=1.0)
    with pytest.raises(ValueError, match="speed_bound"):
        separation_check([a, a], 1.0, speed_bound=math.nan)
    with pytest.raises(ValueError, match="at least one piece"):
        Track("x", ())


def test_the_checks_coarse_screen_changes_nothing():
    # a crowd of crossing, holding and passing tracks: the screened check (boxes from a
    # coarse sampling, inflated by the speed bound) reports what measuring every pair does
    rng = np.random.default_rng(3)
    tracks = []
    for i in range(12):
        a, b = rng.uniform(0, 40, 3), rng.uniform(0, 40, 3)
        tracks.append(Track(f"u{i}", ((float(rng.uniform(0, 5)), line(a, b, 0, 12.0)),)))  # at most 10.9 m/s
    full = separation_check(tracks, 3.0, speed_bound=12.0, coarse=1, chunk=100000)
    screened = separation_check(tracks, 3.0, speed_bound=12.0)
    assert full.conflicts == screened.conflicts and full.conflicts > 0
    assert screened.min == full.min and screened.pair == full.pair
    assert [(c.a, c.b, c.t_first, c.t_last) for c in full.details] == \
        [(c.a, c.b, c.t_first, c.t_last) for c in screened.details]


def test_grid_stores_holding_still_as_constants_losslessly():
    # the planner's grid keeps a track's samples only where it moves; what it reads back,
    # and the conflicts it finds, are those of the full sampled arrays, bit for bit
    from swarm.deconflict import _Grid

    t = np.linspace(0.0, 60.0, 2401)
    mover = Track("m", ((20.0, line([0, 0, 5], [30, 0, 5], 0, 10)),))
    crosser = Track("c", ((24.0, line([15, -12, 5], [15, 12, 5], 0, 4)),))
    waiting = np.broadcast_to(np.array([15.0, 0.5, 5.0]), t.shape + (3,)).copy()
    full = [mover.position(t), crosser.position(t), waiting]
    g = _Grid(t, chunk=40)
    for i, p in enumerate(full):
        g.add(f"t{i}", p)
    assert g._seg[2][1].shape[0] == 0  # holding still throughout: no samples at all
    a, seg, _, _ = g._seg[0]
    assert seg.shape[0] < t.size // 4 and t[a] >= 20.0  # only the ten seconds it flies
    for j, p in enumerate(full):
        assert np.array_equal(g.span(j, 0, t.size), p)
    probe = Track("p", ((22.0, line([15, 10, 5], [15, -10, 5], 0, 6)),)).position(t)
    for need in (1.0, 3.0, 6.0):
        md, bad, hits = g.conflicts(probe, need)
        d = np.stack([np.linalg.norm(p - probe, axis=1) for p in full])
        assert np.array_equal(bad, (d < need).any(axis=0))
        assert hits == sorted(j for j in range(3) if (d[j] < need).any())
        if bad.any():
            assert md == float(d.min())


def test_track_holds_a_pieces_end_exactly():
    # after its last piece a track holds the piece's end: the same value the piece gives
    tr = line([0, 0, 5], [30, 0, 5], 0, 10)
    track = Track("a", ((3.0, tr),))
    after = track.position(np.array([13.0, 14.0, 1e4]))
    assert np.array_equal(after, np.broadcast_to(tr.position(np.array([1e4]))[0], (3, 3)))


def test_check_reads_a_track_holding_still_once_per_chunk_same_verdict():
    # before its first motion and after its last a track holds still: the check reads it
    # once per chunk there; told it moves all along, the verdict is the same, bit for bit
    class Always:
        def __init__(self, tr, t0, t1):
            self.tr, self.name, self.start_time, self.end_time = tr, tr.name, t0, t1

        def position(self, t):
            return self.tr.position(t)

    a = Track("a", ((30.0, line([0, 0, 10], [40, 0, 10], 0, 10)),))
    b = Track("b", ((31.0, line([20, -20, 12], [20, 20, 12], 0, 10)),))
    c = Track("c", ((0.0, line([21, 21, 12], [21, 21.5, 12], 0, 2)),))  # then holds
    d = Track("d", ((90.0, line([22, 23.5, 12], [0, 0, 12], 0, 5)),))  # waits near c
    tracks = [a, b, c, d]
    fast = separation_check(tracks, 3.0, speed_bound=8.0, t_start=0.0, t_end=120.0)
    slow = separation_check([Always(tr, 0.0, 120.0) for tr in tracks], 3.0, speed_bound=8.0,
                            t_start=0.0, t_end=120.0)
    assert fast.conflicts == slow.conflicts >= 2  # a-b crossing, c-d waiting 2.6 apart
    assert (fast.min, fast.pair, fast.t_min) == (slow.min, slow.pair, slow.t_min)
    assert fast.details == slow.details
