"""Separation (swarm/fleet/deconflict.py): the independent check and the prioritised scheme
(reservation table, departures searched on its grid)."""

import math

import numpy as np
import pytest

from swarm.fleet.deconflict import SampledTrack, Track, prioritise, separation_check
from trajopt.motion.trajectory import Trajectory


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


def test_prioritised_scheme_delays_a_crossing_until_it_is_clear():
    # the mover would cross the locator's path as it passes (they would collide at t = 6
    # s): it waits on its pad until its whole flight is clear, and the check agrees
    loc = Track("locator", ((0.0, line([0, 20, 10], [60, 20, 10], 0, 12)),))
    mover = Track("m", ((0.0, line([30, -5, 10], [30, 45, 10], 0, 12)),))
    before = separation_check([loc, mover], 3.0, speed_bound=12.0)
    assert before.conflicts == 1 and before.min < 0.01
    (pl,) = prioritise([loc], [("m", [30, -5, 10], mover)], 3.0, speed=12.0)
    assert pl.flown and pl.delay > 0
    assert np.allclose(pl.track.position(0.0), [30, -5, 10])  # on its pad meanwhile
    after = separation_check([loc, pl.track], 3.0, speed_bound=12.0, t_end=60.0)
    assert after.conflicts == 0 and after.min >= 3.0


def test_a_latest_departure_the_crossing_needs_more_delay_than_keeps_the_mover_still():
    # the same crossing: the first clear departure is some seconds late; a mover that may
    # leave no later than half of that is not flown (it holds where it is, with the reason),
    # one allowed twice that leaves at the same first clear departure
    loc = Track("locator", ((0.0, line([0, 20, 10], [60, 20, 10], 0, 12)),))
    mover = Track("m", ((0.0, line([30, -5, 10], [30, 45, 10], 0, 12)),))
    (free,) = prioritise([loc], [("m", [30, -5, 10], mover)], 3.0, speed=12.0)
    assert free.flown and free.delay > 1.0
    (late,) = prioritise([loc], [("m", [30, -5, 10], mover)], 3.0, speed=12.0,
                         latest=[free.delay / 2])
    assert not late.flown and "no departure by" in late.reason
    (ok,) = prioritise([loc], [("m", [30, -5, 10], mover)], 3.0, speed=12.0,
                       latest=[2 * free.delay])
    assert ok.flown and ok.delay == pytest.approx(free.delay)
    with pytest.raises(Exception, match="latest: need one per mover"):
        prioritise([loc], [("m", [30, -5, 10], mover)], 3.0, speed=12.0, latest=[1.0, 2.0])


def test_a_uav_holding_still_in_the_way_grounds_the_mover_never_a_conflict():
    # a UAV hovers on the mover's path for the whole mission: no departure clears it, so
    # the mover stays on its pad (a reservation itself), with the reason
    hover = Track("h", ((0.0, line([30, 25, 10], [30, 25, 10.5], 0, 1)),))
    mover = Track("m", ((5.0, line([30, 0, 10], [30, 50, 10], 0, 14)),))
    (pl,) = prioritise([hover], [("m", [30, 0, 10], mover)], 3.0, speed=12.0)
    assert not pl.flown and "h (holding)" in pl.reason


def test_a_uav_that_leaves_is_waited_for():
    # the same hover, but it leaves at t = 40 s: the mover goes once it is out of the way
    hover = Track("h", ((40.0, line([30, 25, 10], [90, 25, 10], 0, 10)),))
    mover = Track("m", ((5.0, line([30, 0, 10], [30, 50, 10], 0, 14)),))
    (pl,) = prioritise([hover], [("m", [30, 0, 10], mover)], 3.0, speed=12.0)
    assert pl.flown and pl.delay > 30
    rep = separation_check([hover, pl.track], 3.0, speed_bound=13.0, t_end=120.0)
    assert rep.conflicts == 0


def test_movers_waiting_on_their_pads_are_reservations():
    # the first mover's route passes over the second's pad at 2 units: the second has not
    # left yet, so the first may not fly there; with it lifted to 4 units it may
    low = Track("a", ((0.0, line([0, 0, 2], [40, 0, 2], 0, 10)),))
    high = Track("a", ((0.0, line([0, 0, 4], [40, 0, 4], 0, 10)),))
    late = Track("b", ((100.0, line([20, 0, 0], [20, 30, 0], 0, 10)),))
    for first, flown in ((low, False), (high, True)):
        a, b = prioritise([], [("a", [0, 0, 2], first), ("b", [20, 0, 0], late)], 3.0,
                          speed=12.0)
        assert a.flown is flown and b.flown


@pytest.mark.parametrize("seed", range(4))
def test_the_tables_query_is_what_measuring_every_instant_says(seed):
    # random reservations (flights, holds, pads) and random motions at random starts: the
    # box-screened query answers what the distance at every instant, for ever, says
    from swarm.fleet.deconflict import Reservations

    rng = np.random.default_rng(seed)
    dt, need = 0.05, 3.0
    table = Reservations(dt, need, chunk=16)
    full = []  # each reservation's positions at every instant up to the horizon
    horizon = 800
    for k in range(8):
        a = rng.uniform(0, 30, 3)
        if k % 3 == 0:
            table.add_still(f"s{k}", a)
            full.append(np.broadcast_to(a, (horizon, 3)))
            continue
        s = int(rng.integers(0, 200))
        tr = line(a, rng.uniform(0, 30, 3), 0, float(rng.uniform(3, 12)))
        p = tr.position(np.arange(int(tr.duration / dt) + 1) * dt)
        table.add(f"m{k}", p, s)
        f = np.empty((horizon, 3))
        f[:s], f[s:s + len(p)], f[s + len(p):] = p[0], p, p[-1]
        full.append(f)
    for _ in range(25):
        tr = line(rng.uniform(0, 30, 3), rng.uniform(0, 30, 3), 0, float(rng.uniform(2, 10)))
        p = tr.position(np.arange(int(tr.duration / dt) + 1) * dt)
        s = int(rng.integers(0, 300))
        mine = np.empty((horizon, 3))
        mine[:s], mine[s:s + len(p)], mine[s + len(p):] = np.nan, p, p[-1]
        d = min(float(np.nanmin(np.linalg.norm(f - mine, axis=1))) for f in full)
        ok, md, _ = table.clear(p, s)
        assert ok == (d >= need)
        if not ok:  # it stops at the first conflict: a distance that is one
            assert d - 1e-12 <= md < need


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


def test_table_stores_holding_still_as_constants_losslessly():
    # the reservation table keeps a motion's samples only where it moves; what it reads
    # back is the given samples, bit for bit, and a UAV holding still costs no samples
    from swarm.fleet.deconflict import Reservations

    t = np.linspace(0.0, 60.0, 2401)
    dt = t[1]
    mover = Track("m", ((20.0, line([0, 0, 5], [30, 0, 5], 0, 10)),)).position(t)
    table = Reservations(dt, 3.0)
    j = table.add("m", mover)
    k = table.add_still("w", [15.0, 0.5, 5.0])
    assert table._seg[k].shape[0] == 0
    assert table._seg[j].shape[0] < t.size // 4 and table._a[j] * dt >= 20.0 - dt
    idx = np.arange(t.size + 500)
    back = table._gather(j, idx)
    assert np.array_equal(back[:t.size], mover) and np.all(back[t.size:] == mover[-1])
    assert np.all(table._gather(k, idx) == [15.0, 0.5, 5.0])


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


def test_the_checks_pair_screen_is_the_all_pairs_screen():
    # the sweep and prune over box x-extents finds exactly the pairs the all-pairs box test
    # finds (ties in x, boxes of no size, an unbounded reach), in the same pair order
    from swarm.fleet.deconflict import _near_pairs

    rng = np.random.default_rng(1)
    for n in (1, 2, 3, 40, 400):
        c = rng.uniform(0, 100, (n, 3))
        c[: n // 3, 0] = 7.0
        w = rng.uniform(0, 5, (n, 3)) * (rng.uniform(size=(n, 1)) < 0.7)
        lo, hi = c - w, c + w
        iu, ju = np.triu_indices(n, 1)
        for reach in (3.0, 0.0, np.inf):
            ref = np.maximum(lo[iu] - hi[ju], lo[ju] - hi[iu]).max(axis=1) <= reach
            assert np.array_equal(_near_pairs(lo, hi, reach), ref), (n, reach)
