"""Keeping every pair of UAVs ``separation`` apart at every instant: tracks, the independent
separation check, and the prioritised scheme that keeps it by construction.

*Tracks.* A :class:`Track` is one UAV's motion over mission time (seconds from the
locator's take-off): it rests where its first piece starts, flies its timed pieces
(:class:`trajopt.motion.trajectory.Trajectory`) in turn and holds each piece's end in between and
after. :class:`SampledTrack` is the same read back from ``mission.json`` samples (linear
interpolation).

*The independent check* (:func:`separation_check`) knows nothing of how the tracks were
made. It evaluates every track on one common grid of spacing ``dt`` over the whole mission
and measures every pair's distance. Between grid instants two UAVs close at most at their
relative speed, ``<= 2 v`` for a speed bound ``v``, and every instant lies within ``dt / 2``
of a grid point, so the true minimum over continuous time is at least the sampled minimum
minus ``bound = v dt``. The default ``dt`` makes that bound 1 % of the separation. Pairs
are screened per time chunk by their bounding boxes, from a coarse sampling inflated by
the distance a UAV can fly between two coarse instants at the speed bound (so no track
can leave its box), and only the pairs whose boxes come within the separation are
evaluated and measured at every instant; the screen can only drop pairs that are farther
apart than the separation throughout the chunk.

*The prioritised scheme* (:func:`prioritise`): prioritised planning against a space-time
reservation table (Erdmann & Lozano-Perez 1987; Silver, "Cooperative pathfinding", AIIDE
2005; the safe intervals of Phillips & Likhachev, "SIPP", ICRA 2011), with the one wait
that is always safe, on the ground before take-off. The UAVs of higher priority are
reservations: the locator's whole track first, then each placed member's whole track (on
its pad until it leaves, its flight, on station for ever after), and every member not yet
placed on its pad for ever. A member's flight is fixed in space (:mod:`swarm.fleet.dispatch`
makes it clear of every UAV that holds still); only its departure is searched, on the
table's grid of spacing ``plan_dt``: the earliest departure from its nominal one at which
its whole flight and its station for ever after keep ``separation (1 + margin) + v
plan_dt`` from every reservation at every grid instant (so, by the same Lipschitz bound as
the check's, ``separation`` in continuous time). Such a departure exists whenever the flight
keeps that distance from every point a reservation ends up holding (stations, pads, the
locator's last fire): once every reservation has stopped moving, only those are left. A
member for which the search finds none is not flown: it stays on its pad, a reservation
like any other, and says why. The verdict reported is still the independent check's.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.errors import InputError

__all__ = ["Conflict", "SampledTrack", "SeparationReport", "Track", "Placement",
           "Reservations", "DeconflictError", "prioritise", "separation_check"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]


class DeconflictError(InputError):
    """Bad input to the separation tools; the one-line message names the argument."""


# --------------------------------------------------------------------------------------------
# tracks


@dataclass(frozen=True, eq=False)
class Track:
    """One UAV's motion over mission time (module text).

    ``pieces``: ``((t0, trajectory), ...)`` in time order, each trajectory flown over
    ``[t0, t0 + duration]`` (positions in scenario units, velocities SI); before the first
    the UAV rests at its start, between and after them it holds the last piece's end.
    ``name`` labels the UAV in reports.
    """

    name: str
    pieces: tuple[tuple[float, Any], ...]

    def __post_init__(self) -> None:
        if not self.pieces:
            raise DeconflictError(f"track {self.name}: needs at least one piece")

    @property
    def start_time(self) -> float:
        return float(self.pieces[0][0])

    @property
    def end_time(self) -> float:
        """When the last piece ends; the UAV holds still after it."""
        return max(t0 + tr.duration for t0, tr in self.pieces)

    @property
    def first(self) -> Array:
        return np.asarray(self.pieces[0][1].position(0.0), float)

    @property
    def last(self) -> Array:
        t0, tr = self.pieces[-1]
        return np.asarray(tr.position(tr.duration), float)

    def _eval(self, t: ArrayLike, what: str) -> Array:
        tt = np.atleast_1d(np.asarray(t, float))
        flat = tt.reshape(-1)
        if what == "position":
            out = np.broadcast_to(self.first, (flat.size, 3)).copy()
        else:
            out = np.zeros((flat.size, 3))
        starts = [float(t0) for t0, _ in self.pieces]
        ends = [t0 + tr.duration for t0, tr in self.pieces]
        if all(starts[k + 1] >= ends[k] for k in range(len(starts) - 1)) and (
                flat.size < 2 or bool((flat[1:] >= flat[:-1]).all())):
            # times in order and pieces one after another (the tracks the dispatch makes,
            # the grids the checks ask): each piece's instants and the hold after it are
            # slices, found by bisection; the same values as the masks below
            for k, (t0, tr) in enumerate(self.pieces):
                i0 = int(np.searchsorted(flat, t0, side="left"))
                i1 = int(np.searchsorted(flat, ends[k], side="right"))
                if i1 > i0:
                    out[i0:i1] = getattr(tr, what)(flat[i0:i1] - t0)
                if what == "position":
                    i2 = int(np.searchsorted(flat, starts[k + 1], side="left")) \
                        if k + 1 < len(starts) else flat.size
                    if i2 > i1:
                        out[i1:i2] = tr.position(tr.duration)
            return out.reshape(np.shape(t) + (3,))
        for t0, tr in self.pieces:
            m = (flat >= t0) & (flat <= t0 + tr.duration)
            if m.any():
                out[m] = getattr(tr, what)(flat[m] - t0)
            if what == "position":  # it holds the piece's end after it (hours, on station)
                after = flat > t0 + tr.duration
                if after.any():
                    out[after] = tr.position(tr.duration)
        return out.reshape(np.shape(t) + (3,))

    def position(self, t: ArrayLike) -> Array:
        """Positions (scenario units) at mission times ``t``: ``(..., 3)``."""
        return self._eval(t, "position")

    def velocity(self, t: ArrayLike) -> Array:
        """Velocities (m/s) at mission times ``t``: ``(..., 3)`` (zero while holding)."""
        return self._eval(t, "velocity")

    def acceleration(self, t: ArrayLike) -> Array:
        """Accelerations (m/s^2) at mission times ``t``: ``(..., 3)``."""
        return self._eval(t, "acceleration")

    def shifted(self, dt: float) -> Track:
        """The same motion ``dt`` seconds later."""
        return replace(self, pieces=tuple((t0 + dt, tr) for t0, tr in self.pieces))


@dataclass(frozen=True, eq=False)
class SampledTrack:
    """A track given by samples ``t (K,)``, ``positions (K, 3)`` (e.g. from ``mission.json``),
    linearly interpolated, holding the first position before ``t[0]`` and the last after."""

    name: str
    t: Array
    positions: Array

    def position(self, t: ArrayLike) -> Array:
        tt = np.asarray(t, float)
        p = np.asarray(self.positions, float)
        ts = np.asarray(self.t, float)
        return np.stack([np.interp(tt, ts, p[:, k]) for k in range(3)], axis=-1)

    @property
    def start_time(self) -> float:
        return float(self.t[0])

    @property
    def end_time(self) -> float:
        return float(self.t[-1])

    def max_speed(self) -> float:
        """Largest chord speed of the samples (units/s): the interpolant's speed bound."""
        dt = np.diff(np.asarray(self.t, float))
        d = np.linalg.norm(np.diff(np.asarray(self.positions, float), axis=0), axis=1)
        ok = dt > 0
        return float((d[ok] / dt[ok]).max()) if ok.any() else 0.0


# --------------------------------------------------------------------------------------------
# the independent check


@dataclass(frozen=True)
class Conflict:
    """Two UAVs closer than the separation: over ``[t_first, t_last]`` (grid instants), at
    least ``min_distance`` apart at ``t_min``."""

    a: str
    b: str
    t_first: float
    t_last: float
    t_min: float
    min_distance: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class SeparationReport:
    """The independent check's verdict: ``required`` separation, the sampled ``min`` pairwise
    distance (``pair`` and ``t_min`` where), the grid ``dt`` and the continuous-time
    ``bound`` (true minimum >= min - bound), ``conflicts`` (pairs ever closer than
    ``required`` on the grid) with ``details``; ``uavs`` tracks over ``[t_start, t_end]``."""

    required: float
    min: float
    pair: tuple[str, str]
    t_min: float
    conflicts: int
    details: tuple[Conflict, ...]
    dt: float
    bound: float
    speed_bound: float
    t_start: float
    t_end: float
    uavs: int
    instants: int
    time_s: float

    @property
    def ok(self) -> bool:
        return self.conflicts == 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "required": self.required, "min": self.min, "conflicts": self.conflicts,
            "pair": list(self.pair), "t_min": self.t_min,
            "where": [c.to_dict() for c in self.details[:50]],
            "dt": self.dt, "bound": self.bound, "speed_bound": self.speed_bound,
            "t_start": self.t_start, "t_end": self.t_end, "uavs": self.uavs,
            "instants": self.instants, "time_s": self.time_s,
            "method": "dense common time grid; true minimum >= min - bound "
                      "(bound = speed_bound * dt)",
        }

    def summary(self) -> str:
        if self.ok:
            return (f"separation {self.required:g} kept: min {self.min:.3f} ({self.pair[0]}-"
                    f"{self.pair[1]} at {self.t_min:.2f} s), {self.uavs} UAVs, grid "
                    f"{self.dt * 1e3:.1f} ms (bound {self.bound:.3f})")
        worst = self.details[0]
        return (f"separation {self.required:g} BROKEN: {self.conflicts} pairs, worst "
                f"{worst.a}-{worst.b} {worst.min_distance:.3f} at {worst.t_min:.2f} s")


def separation_check(
    tracks: Sequence[Any],
    separation: float,
    speed_bound: float,
    t_start: float | None = None,
    t_end: float | None = None,
    dt: float | None = None,
    chunk: int = 2000,
    coarse: int = 10,
) -> SeparationReport:
    """Minimum pairwise distance of ``tracks`` over a dense common time grid (module text).

    ``tracks``: objects with ``name``, ``position(t) -> (..., 3)``, ``start_time``,
    ``end_time`` (:class:`Track`, :class:`SampledTrack`). ``speed_bound``: the largest speed
    any track reaches (scenario units per second). ``dt`` defaults to
    ``0.01 * separation / speed_bound`` (at most 0.05 s): bound = 1 % of the separation.
    The grid is taken in chunks of ``chunk`` instants; a pair is measured at every instant
    of a chunk unless the tracks' boxes over it (from every ``coarse``-th instant, inflated
    by 1.1 x what a track can fly at ``speed_bound`` from its nearest coarse instant, not
    at all while it holds still before its first or after its last motion) stay more than
    the separation apart.
    """
    t0 = time.perf_counter()
    if not (math.isfinite(separation) and separation > 0):
        raise DeconflictError(f"separation: must be a positive number, got {separation!r}")
    if not (math.isfinite(speed_bound) and speed_bound >= 0):
        raise DeconflictError(f"speed_bound: must be a number >= 0, got {speed_bound!r}")
    n = len(tracks)
    names = [str(getattr(tr, "name", i)) for i, tr in enumerate(tracks)]
    ts = min(tr.start_time for tr in tracks) if t_start is None else float(t_start)
    te = max(tr.end_time for tr in tracks) if t_end is None else float(t_end)
    te = max(te, ts)
    if dt is None:
        dt = min(0.05, 0.01 * separation / speed_bound) if speed_bound > 0 else 0.05
    k = max(int(math.ceil((te - ts) / dt)), 1)
    grid = np.linspace(ts, te, k + 1)
    dt_eff = (te - ts) / k if te > ts else 0.0
    best = (math.inf, ("-", "-"), ts)
    found: dict[tuple[int, int], list[float]] = {}
    iu, ju = np.triu_indices(n, 1)
    spans = [(float(tr.start_time), float(tr.end_time)) for tr in tracks]
    coarse = max(int(coarse), 1)
    step = coarse * dt_eff
    # the coarse positions of every track are taken a block of chunks at a time (at most
    # 50 chunks, and about 2 million positions: 48 MB), and the dense positions of a track
    # that moves near another over a window of 8 chunks at a time (one evaluation, not one
    # per chunk; the same numbers)
    block = chunk * max(1, min(50, int(2e6 * coarse / max(n * chunk, 1))))
    window = chunk * 8
    bpos, bidx = np.zeros((n, 0, 3)), np.zeros(0, dtype=np.int64)
    wpos: dict[int, tuple[int, Array]] = {}
    for c0 in range(0, grid.size, chunk):
        tc = grid[c0:c0 + chunk]
        if c0 % block == 0:  # the coarse instants of the next chunks, every track at once
            b1 = min(c0 + block, grid.size)
            bidx = np.unique(np.concatenate([np.arange(c0, b1, coarse),
                                             np.arange(c0 + chunk - 1, b1, chunk), [b1 - 1]]))
            bpos = np.stack([_held(tr, grid[bidx], sp) for tr, sp in zip(tracks, spans)])
        if c0 % window == 0:
            wpos.clear()
        # each track's box over the chunk from its coarse instants (every ``coarse``-th and
        # the chunk's ends), inflated by 1.1 x what it can fly from the nearest of them at
        # the speed bound; not at all if it holds still over the whole chunk (before its
        # first motion, after its last): a box it cannot leave
        sel = (bidx >= c0) & (bidx < c0 + tc.size)
        cpos = bpos[:, sel]
        still = [t_s > tc[-1] or t_e < tc[0] for t_s, t_e in spans]
        room = np.array([0.0 if h else 0.55 * speed_bound * step for h in still])[:, None]
        lo, hi = cpos.min(axis=1) - room, cpos.max(axis=1) + room
        # pairs whose boxes stay apart by more than the separation cannot conflict; the
        # nearest of them still bounds the reported minimum from above
        near = _near_pairs(lo, hi, max(separation, best[0]))
        if not near.any():
            continue
        need = sorted(set(iu[near].tolist()) | set(ju[near].tolist()))
        # the dense grid, for the tracks that come near only (one instant of a track that
        # holds still over the whole chunk: the same position at every instant)
        dense = {}
        for j in need:
            if still[j]:
                dense[j] = _held(tracks[j], tc, spans[j])
                continue
            if j not in wpos:
                w0 = c0 - c0 % window
                wpos[j] = (w0, np.asarray(tracks[j].position(grid[w0:w0 + window]),
                                          float).reshape(-1, 3))
            w0, wp = wpos[j]
            dense[j] = wp[c0 - w0:c0 - w0 + tc.size]
        A, B = iu[near], ju[near]
        # every near pair's distances at the chunk's instants, a group of pairs at a time
        # (two tracks holding still: one distance, the same at every instant)
        dmin = np.empty(A.size)
        kmin = np.zeros(A.size, dtype=np.int64)
        both = np.array([still[a] and still[b] for a, b in zip(A, B)], dtype=bool)
        if both.any():
            pa = np.stack([dense[a][0] for a in A[both]])
            pb = np.stack([dense[b][0] for b in B[both]])
            dmin[both] = np.linalg.norm(pa - pb, axis=1)
        moving = np.nonzero(~both)[0]
        first_bad = np.full(A.size, -1, dtype=np.int64)
        last_bad = np.full(A.size, -1, dtype=np.int64)
        group = max(1, 4_000_000 // max(tc.size, 1))
        for g0 in range(0, moving.size, group):
            sel = moving[g0:g0 + group]
            d = np.linalg.norm(np.stack([dense[a] for a in A[sel]])
                               - np.stack([dense[b] for b in B[sel]]), axis=2)
            k = np.argmin(d, axis=1)
            kmin[sel] = k
            dmin[sel] = d[np.arange(sel.size), k]
            bad = d < separation
            hit = bad.any(axis=1)
            first_bad[sel[hit]] = np.argmax(bad[hit], axis=1)
            last_bad[sel[hit]] = tc.size - 1 - np.argmax(bad[hit][:, ::-1], axis=1)
        first_bad[both & (dmin < separation)] = 0
        last_bad[both & (dmin < separation)] = tc.size - 1
        # the smallest distance of the chunk: the first pair (in pair order) that has it
        q = int(np.argmin(dmin))
        if dmin[q] < best[0]:
            best = (float(dmin[q]), (names[A[q]], names[B[q]]), float(tc[kmin[q]]))
        for r in np.nonzero(first_bad >= 0)[0]:
            w = found.setdefault((int(A[r]), int(B[r])), [math.inf, -math.inf, 0.0, math.inf])
            w[0] = min(w[0], float(tc[first_bad[r]]))
            w[1] = max(w[1], float(tc[last_bad[r]]))
            if dmin[r] < w[3]:
                w[2], w[3] = float(tc[kmin[r]]), float(dmin[r])
    details = sorted((Conflict(names[a], names[b], w[0], w[1], w[2], w[3])
                      for (a, b), w in found.items()), key=lambda c: c.min_distance)
    return SeparationReport(float(separation), best[0], best[1], best[2], len(details),
                            tuple(details), float(dt_eff), float(speed_bound * dt_eff),
                            float(speed_bound), ts, te, n, int(grid.size),
                            time.perf_counter() - t0)


def _near_pairs(lo: Array, hi: Array, reach: float) -> Array:
    """Which pairs ``i < j`` of the boxes ``lo, hi (n, 3)`` come within ``reach`` of each
    other (the largest of the per-axis gaps ``<= reach``), as a mask over the pairs in
    :func:`numpy.triu_indices` order. Sweep and prune: the boxes sorted by their low x, each
    is paired only with the boxes after it that start within ``reach`` of its high x
    (every pair that comes within ``reach`` is among them), and only those pairs are
    measured (for n = 1000 boxes spread over a mission's area a few thousand of the half
    million)."""
    n = lo.shape[0]
    near = np.zeros(n * (n - 1) // 2, dtype=bool)
    if n < 2:
        return near
    order = np.argsort(lo[:, 0], kind="stable")
    ends = np.searchsorted(lo[order, 0], hi[order, 0] + reach, side="right")
    cnt = np.maximum(ends - np.arange(n) - 1, 0)
    if not cnt.any():
        return near
    P = np.repeat(np.arange(n), cnt)
    Q = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt) + P + 1
    a, b = order[P], order[Q]
    i, j = np.minimum(a, b), np.maximum(a, b)
    gap = np.maximum(lo[i] - hi[j], lo[j] - hi[i]).max(axis=1)
    keep = gap <= reach
    i, j = i[keep], j[keep]
    near[i * n - i * (i + 1) // 2 + (j - i - 1)] = True
    return near


def _held(track: Any, t: Array, span: tuple[float, float]) -> Array:
    """``track``'s positions ``(len(t), 3)`` at the times ``t``; when they all lie before its
    first motion or after its last (``span``: its start and end times) it holds still
    there, so it is evaluated at ``t[0]`` only and that position repeated (read-only)."""
    if span[0] > t[-1] or span[1] < t[0]:
        p = np.asarray(track.position(t[:1]), float).reshape(1, 3)
        return np.broadcast_to(p, (t.size, 3))
    return np.asarray(track.position(t), float).reshape(t.size, 3)




# --------------------------------------------------------------------------------------------
# the prioritised scheme: a space-time reservation table, departures searched on its grid

#: Index that stands for "never" (a reservation with no motion yet holds still for ever).
_NEVER = np.iinfo(np.int64).max // 4


class Reservations:
    """The space-time reservation table of :func:`prioritise` (module text).

    Time is the grid ``t_i = i dt``, ``i >= 0``, without end. A reservation is what one UAV
    does: it holds ``p0`` for ``i < a``, flies its samples ``seg`` at ``a <= i < b`` and
    holds ``p1`` for ``i >= b``; one that has no motion yet (a member still on its pad)
    holds ``p0`` for ever. Motions are indexed by chunks of ``chunk`` instants: per
    reservation and chunk the box of its samples (empty where it does not fly there), so a
    query measures only the (reservation, chunk) pairs whose boxes come within ``need`` of
    its own. Positions are read back as they were given, bit for bit.
    """

    def __init__(self, dt: float, need: float, chunk: int = 64) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise DeconflictError(f"dt: must be a positive number of seconds, got {dt!r}")
        if not (math.isfinite(need) and need > 0):
            raise DeconflictError(f"need: must be a positive distance, got {need!r}")
        self.dt, self.need, self.chunk = float(dt), float(need), int(chunk)
        self.names: list[str] = []
        self._seg: list[Array] = []
        self._a = np.zeros(16, dtype=np.int64)
        self._b = np.zeros(16, dtype=np.int64)
        self._p0 = np.zeros((16, 3))
        self._p1 = np.zeros((16, 3))
        self._lo = np.full((16, 16, 3), np.inf)  # chunk boxes of the motions
        self._hi = np.full((16, 16, 3), -np.inf)
        self._blo = np.full((16, 3), np.inf)  # the box of each whole motion
        self._bhi = np.full((16, 3), -np.inf)

    def __len__(self) -> int:
        return len(self.names)

    # -- storing -------------------------------------------------------------------------
    def _room(self, n: int, c: int) -> None:
        rows, cols = self._lo.shape[:2]
        if n <= rows and c <= cols:
            return
        r2, c2 = max(rows, 2 * n if n > rows else rows), max(cols, 2 * c if c > cols else cols)
        lo, hi = np.full((r2, c2, 3), np.inf), np.full((r2, c2, 3), -np.inf)
        lo[:rows, :cols], hi[:rows, :cols] = self._lo, self._hi
        self._lo, self._hi = lo, hi
        old = self._a.size
        if r2 > old:
            for name in ("_a", "_b", "_p0", "_p1", "_blo", "_bhi"):
                v = getattr(self, name)
                w = np.zeros((r2,) + v.shape[1:], dtype=v.dtype)
                w[:old] = v
                setattr(self, name, w)
            self._blo[old:], self._bhi[old:] = np.inf, -np.inf

    def _store(self, j: int, name: str, p: Array, start: int) -> None:
        p = np.asarray(p, float).reshape(-1, 3)
        moves = np.any(p != p[0], axis=1)
        self._lo[j], self._hi[j] = np.inf, -np.inf
        self._blo[j], self._bhi[j] = np.inf, -np.inf
        if not moves.any():  # holds one point from ``start`` on (and before it)
            self._seg[j] = np.zeros((0, 3))
            self._a[j] = self._b[j] = start if start > 0 else 0
            self._p0[j] = self._p1[j] = p[0]
            self.names[j] = name
            return
        stays = np.any(p != p[-1], axis=1)
        a = int(np.argmax(moves))
        b = p.shape[0] - int(np.argmax(stays[::-1]))
        seg = p[a:b].copy()
        a += start
        b += start
        C = self.chunk
        c0, c1 = a // C, (b - 1) // C
        self._room(j + 1, c1 + 1)
        cuts = np.r_[0, np.arange((c0 + 1) * C - a, b - a, C)]
        self._lo[j, c0:c1 + 1] = np.minimum.reduceat(seg, cuts, axis=0)
        self._hi[j, c0:c1 + 1] = np.maximum.reduceat(seg, cuts, axis=0)
        self._seg[j] = seg
        self._blo[j], self._bhi[j] = seg.min(axis=0), seg.max(axis=0)
        self._a[j], self._b[j] = a, b
        self._p0[j], self._p1[j] = p[0], p[-1]
        self.names[j] = name

    def add(self, name: str, p: ArrayLike, start: int = 0) -> int:
        """Reserve the motion ``p (K, 3)`` at the instants ``start .. start + K - 1`` (held
        before and after); returns its index."""
        j = len(self.names)
        self._room(j + 1, 1)
        self.names.append(name)
        self._seg.append(np.zeros((0, 3)))
        self._store(j, name, np.asarray(p, float), int(start))
        return j

    def add_still(self, name: str, point: ArrayLike) -> int:
        """Reserve ``point`` for ever (a member on its pad, not yet placed)."""
        j = self.add(name, np.asarray(point, float).reshape(1, 3))
        self._a[j] = self._b[j] = _NEVER
        return j

    def set(self, j: int, name: str, p: ArrayLike, start: int) -> None:
        """Replace reservation ``j`` (a member on its pad) by its motion ``p`` from ``start``."""
        self._store(j, name, np.asarray(p, float), int(start))

    def quiet(self, skip: int = -1) -> int:
        """The first instant from which every reservation (but ``skip``) holds still."""
        n = len(self.names)
        b = self._b[:n].copy()
        if 0 <= skip < n:
            b[skip] = 0
        b = b[b < _NEVER]
        return int(b.max()) if b.size else 0

    def _gather(self, j: int, idx: Array) -> Array:
        """Reservation ``j``'s positions at the grid instants ``idx``."""
        a, b = int(self._a[j]), int(self._b[j])
        if idx.size and idx[0] >= a and idx[-1] < b:  # sorted, all in its motion
            return self._seg[j][idx - a]
        out = np.empty((idx.size, 3))
        before, after = idx < a, idx >= b
        out[before] = self._p0[j]
        out[after] = self._p1[j]
        mid = ~(before | after)
        out[mid] = self._seg[j][idx[mid] - a]
        return out

    # -- the query -----------------------------------------------------------------------
    def clear(self, p: ArrayLike, start: int, skip: int = -1,
              need: float | None = None) -> tuple[bool, float, str]:
        """Whether the motion ``p (K, 3)`` flown at the instants ``start .. start + K - 1``
        and holding ``p[-1]`` for ever after keeps ``need`` (default the table's) from every
        reservation but ``skip`` at every instant: ``(clear, smallest distance measured,
        what is in the way)``. Only (reservation, chunk) pairs whose boxes come within
        ``need`` are measured, so the distance is exact when it is below ``need``."""
        need = self.need if need is None else float(need)
        p = np.asarray(p, float).reshape(-1, 3)
        n, K, C = len(self.names), p.shape[0], self.chunk
        s, e = int(start), int(start) + p.shape[0]
        best, why = math.inf, ""
        if not n:
            return True, best, why
        c0, c1 = s // C, (e - 1) // C
        cuts = np.r_[0, np.arange((c0 + 1) * C - s, K, C)]
        mlo, mhi = np.minimum.reduceat(p, cuts, axis=0), np.maximum.reduceat(p, cuts, axis=0)
        bounds = np.r_[cuts, K]
        others = np.ones(n, dtype=bool)
        if 0 <= skip < n:
            others[skip] = False

        def span(sel: Array) -> Array:
            """The instants (relative to ``start``) of the motion's chunks ``sel``."""
            lo, ln = bounds[sel], bounds[sel + 1] - bounds[sel]
            return np.repeat(lo - np.r_[0, np.cumsum(ln)[:-1]], ln) + np.arange(ln.sum())

        def worse(d: Array, idx: Array, j: int, what: str) -> bool:
            nonlocal best, why
            k = int(np.argmin(d))
            if d[k] < best:
                best = float(d[k])
                why = f"{self.names[j]} ({what}) at {idx[k] * self.dt:.2f} s"
            return bool(d[k] < need)

        # the reservations whose whole motion's box, and the points they hold whose
        # distance to the whole motion's box, come within ``need`` (the only ones whose
        # chunk boxes can)
        Mlo, Mhi = p.min(axis=0), p.max(axis=0)

        def within(lo: Array, hi: Array) -> Array:
            return np.nonzero(others & (np.maximum(lo - Mhi, Mlo - hi).max(axis=1) < need))[0]

        # 1. the motion against the others' motions, chunk by chunk
        cols = min(c1 + 1, self._lo.shape[1])
        rows = within(self._blo[:n], self._bhi[:n])
        if cols > c0 and rows.size:
            L, H = self._lo[rows, c0:cols], self._hi[rows, c0:cols]
            gap = np.maximum(L - mhi[None, :cols - c0], mlo[None, :cols - c0] - H).max(axis=2)
            jj, cc = np.nonzero(gap < need)
            jj = rows[jj]
            for j in np.unique(jj):
                sel = cc[jj == j]
                idx = span(sel) + s
                idx = idx[(idx >= self._a[j]) & (idx < self._b[j])]
                if idx.size and worse(np.linalg.norm(self._gather(int(j), idx) - p[idx - s],
                                                     axis=1), idx, int(j), "flying"):
                    return False, best, why
        # 2. the motion against the points the others hold (before and after their motions)
        for pts, active in ((self._p0[:n], lambda j: (s, min(e, int(self._a[j])))),
                            (self._p1[:n], lambda j: (max(s, int(self._b[j])), e))):
            rows = within(pts, pts)
            if not rows.size:
                continue
            gap = np.maximum(pts[rows, None] - mhi[None], mlo[None] - pts[rows, None]
                             ).max(axis=2)
            jj, cc = np.nonzero(gap < need)
            jj = rows[jj]
            for j in np.unique(jj):
                i0, i1 = active(int(j))
                if i1 <= i0:
                    continue
                sel = cc[jj == j]
                idx = span(sel) + s
                idx = idx[(idx >= i0) & (idx < i1)]
                if idx.size and worse(np.linalg.norm(pts[j] - p[idx - s], axis=1), idx, int(j),
                                      "holding"):
                    return False, best, why
        # 3. its last point, held for ever after, against the others' motions after ``e``
        # and the points they hold then
        q = p[-1]
        later = others & (self._b[:n] > e) & (self._b[:n] < _NEVER)
        if later.any():  # only those whose whole motion's box comes within ``need`` of it
            box = np.maximum(self._blo[:n] - q, q - self._bhi[:n])
            later &= box.max(axis=1) < need
        for j in np.nonzero(later)[0]:
            a, b = max(int(self._a[j]), e), int(self._b[j])
            k0, k1 = a // C, min((b - 1) // C + 1, self._lo.shape[1])
            g = np.maximum(self._lo[j, k0:k1] - q, q - self._hi[j, k0:k1]).max(axis=1)
            for c in np.nonzero(g < need)[0] + k0:
                idx = np.arange(max(c * C, a), min((c + 1) * C, b))
                if idx.size and worse(np.linalg.norm(self._gather(int(j), idx) - q, axis=1),
                                      idx, int(j), "flying past its end"):
                    return False, best, why
        d0 = np.linalg.norm(self._p0[:n] - q, axis=1)
        d0[~others | (self._a[:n] <= e)] = np.inf  # they have left before it holds there
        d1 = np.linalg.norm(self._p1[:n] - q, axis=1)
        d1[~others | (self._b[:n] >= _NEVER)] = np.inf
        for d in (d0, d1):
            j = int(np.argmin(d))
            if d[j] < best:
                best, why = float(d[j]), f"{self.names[j]} (holding) beside its end"
            if d[j] < need:
                return False, best, why
        return True, best, why

    def earliest(self, p: ArrayLike, start: int, skip: int = -1, step: int = 1
                 ) -> tuple[int | None, float, str]:
        """The earliest start ``>= start`` (``start + k step``; every ``step`` for 40 tries,
        then ever coarser) at which the motion ``p`` is :meth:`clear`: ``(start, smallest
        distance, what was in the way)``. Once every reservation holds still the answer no
        longer changes, so the search ends there: ``None`` if even then it is not clear."""
        p = np.asarray(p, float).reshape(-1, 3)
        quiet = self.quiet(skip)
        s, k, tries = int(start), max(int(step), 1), 0
        while True:
            ok, md, why = self.clear(p, s, skip)
            if ok:
                return s, md, why
            if s >= quiet:
                return None, md, why
            tries += 1
            if tries % 40 == 0:
                k *= 2
            s = min(s + k, max(quiet, int(start)))


@dataclass(frozen=True)
class Placement:
    """How :func:`prioritise` placed one UAV: its final ``track`` (None: it stays on its
    pad, ``reason`` says why), the departure ``delay`` it was given (s), ``min_distance`` to
    the reservations on the planner's grid (what it measured; farther than the distance
    asked where nothing came near)."""

    name: str
    track: Any
    delay: float
    min_distance: float
    reason: str = ""

    @property
    def flown(self) -> bool:
        return self.track is not None


def prioritise(
    fixed: Sequence[Track],
    movers: Sequence[tuple[str, ArrayLike, Track | None]],
    separation: float,
    *,
    speed: float,
    plan_dt: float | None = None,
    delay_step: float = 1.0,
    margin: float = 0.02,
    latest: Sequence[float] | None = None,
) -> list[Placement]:
    """Place ``movers`` in the given priority order among the ``fixed`` tracks (the
    locator) and the movers placed before them (module text).

    ``movers``: ``(name, pad, track)``; the track (None: the member is not flown) starts
    at its nominal departure and flies take-off to station; the member waits on ``pad``
    until it leaves. ``speed`` bounds every UAV's speed (units/s). The table's grid is
    ``plan_dt`` (default ``0.1 separation / speed``, at most 0.05 s); departures are on it,
    ``delay_step`` apart in the search. ``latest`` (one per mover; inf: none) is the latest
    departure a mover may be given, on its track's clock: one that cannot leave by then clear
    of the others is not flown (``fireswarm monitor``: a member whose battery holds it only
    if it arrives in time). Returns one :class:`Placement` per mover, in order.
    """
    if not (math.isfinite(separation) and separation > 0):
        raise DeconflictError(f"separation: must be a positive number, got {separation!r}")
    if not (math.isfinite(speed) and speed > 0):
        raise DeconflictError(f"speed: must be a positive number, got {speed!r}")
    if plan_dt is None:
        plan_dt = min(0.05, 0.1 * separation / speed)
    dt = float(plan_dt)
    need = separation * (1 + margin) + speed * dt  # Lipschitz: 2 v * dt / 2
    table = Reservations(dt, need)
    for tr in fixed:
        k = int(math.ceil(tr.end_time / dt)) + 1
        table.add(tr.name, tr.position(np.arange(k) * dt))
    slot = []
    for name, pad, _ in movers:
        j = table.add_still(f"{name} (waiting)", pad)
        ok, md, why = table.clear(np.asarray(pad, float).reshape(1, 3), 0, j)
        if not ok:  # the pads are laid out clear of the locator's path: a bug if not
            raise DeconflictError(f"{name}: its pad is {md:.3g} from {why}, closer than "
                                  f"{need:.3g}")
        slot.append(j)
    steps = max(1, int(round(delay_step / dt)))
    out = []
    if latest is not None and len(latest) != len(movers):
        raise DeconflictError(f"latest: need one per mover ({len(movers)}), got {len(latest)}")
    last = [math.inf] * len(movers) if latest is None else [float(x) for x in latest]
    for ((name, _pad, tr), j), late in zip(zip(movers, slot), last):
        if tr is None:
            out.append(Placement(name, None, 0.0, math.inf, "not flown"))
            continue
        s0 = int(math.ceil(tr.start_time / dt - 1e-9))
        tr = tr.shifted(s0 * dt - tr.start_time)
        k = int(math.ceil((tr.end_time - tr.start_time) / dt)) + 1
        motion = tr.position(tr.start_time + np.arange(k) * dt)
        s, md, why = table.earliest(motion, s0, j, steps)
        if s is not None and s * dt > late + 1e-9:
            log.info("deconfliction: %s: no departure by %.1f s keeps it clear (the first is "
                     "at %.1f s); it stays", name, late, s * dt)
            out.append(Placement(name, None, 0.0, md, f"no departure by {late:.1f} s keeps "
                                                      "it clear"))
            continue
        if s is None:
            log.warning("deconfliction: %s: no departure keeps it clear (%.3g from %s); it "
                        "stays on its pad", name, md, why)
            out.append(Placement(name, None, 0.0, md, f"no departure keeps it clear: {why} "
                                                      f"comes within {md:.3g}"))
            continue
        track = tr.shifted((s - s0) * dt)
        table.set(j, name, motion, s)
        log.debug("placed %s: delay %.2f s, min distance %.3g", name, (s - s0) * dt, md)
        out.append(Placement(name, track, (s - s0) * dt, md))
    return out
