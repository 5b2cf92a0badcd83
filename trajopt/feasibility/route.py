"""Straight-segment routes: thinning a dense path to waypoints, and checking the segments.

A ground station and an autopilot fly straight lines between waypoints, so the route that is
handed out must itself keep the clearance margin, not only the dense path it came from
(docs/exports.md). This module does three things:

* :func:`rdp` - 3-D Ramer-Douglas-Peucker (Ramer 1972; Douglas & Peucker 1973): the fewest
  samples such that every dropped sample lies within ``tolerance`` of its segment.
* :func:`check_polyline` - the dense check of the straight segments between given points, at
  a spacing that follows the terrain (:func:`segment_spacing`: a fraction of the narrowest
  relief feature, never a fixed number), each point judged against the leg's endpoint-ramped
  margin (:meth:`trajopt.feasibility.environment.Environment.margin`) exactly as
  :func:`trajopt.check_samples` judges a path, against the same ground (a DEM's posts,
  :attr:`trajopt.Environment.checked_terrain`); the gaps between check points are closed by
  a Lipschitz bound of the slack on Gaussian hills (:func:`slope_bound`) and by the posts
  under each gap's box on a DEM, bisecting where the bound does not yet prove the margin, so
  the verdict holds between the points too.
* :func:`thin_with_repair` - RDP, then every segment whose straight line cuts the margin is
  split at the path sample nearest to its worst violation, until every segment is clear. If
  the polyline through the samples themselves is clear, this always ends clear (at worst it
  keeps every sample); the check is never relaxed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError
from .constraints import CHECK_SPACING, TOL, FeasibilityReport, check_samples
from .environment import Environment

__all__ = ["SegmentCheck", "check_polyline", "rdp", "segment_clear", "segment_spacing",
           "slope_bound",
           "thin_with_repair", "SPACING_PER_FEATURE", "CERTIFY_MAX_POINTS"]

Array = NDArray[np.float64]

#: Check points per narrowest terrain feature (a Gaussian hill's smallest spread, or two grid
#: cells of a heightmap): the segment check's spacing is ``feature_size / 20`` (capped at the
#: dense check's 0.05 units), so a needle peak of spread 0.01 is sampled every 0.0005 units.
SPACING_PER_FEATURE = 20
#: Points handled per batch by :func:`check_polyline` (bounds memory on very fine spacings).
_CHUNK = 200_000
#: Share of the planned path's reserve above the margin (up to ``keep``) that
#: :func:`thin_with_repair` keeps on the straight segments.
KEEP_FRACTION = 0.5
#: Most extra points the Lipschitz certification (:func:`_certify`) evaluates per batch; a
#: route that needs more (one that runs along the margin within ~1e-6 for a long way) is
#: not certified, so not called clear.
CERTIFY_MAX_POINTS = 4_000_000


def segment_spacing(env: Environment) -> float:
    """Spacing (length units) of the segment check on ``env``: ``min(0.05, feature / 20)``."""
    fs = float(env.terrain.feature_size)
    if not math.isfinite(fs) or fs <= 0:
        return CHECK_SPACING
    return min(CHECK_SPACING, fs / SPACING_PER_FEATURE)


def slope_bound(env: Environment) -> float | None:
    """An upper bound on how fast the clearance slack ``z - Z(x, y) - margin`` changes per
    unit of 3-D distance, or None when the terrain gives no analytic bound (a heightmap).

    For Gaussian hills (Eq. 1) a term ``h exp(-(u/a)^2 - (v/b)^2)`` has a gradient of norm at
    most ``|h| sqrt(2/e) / min(a, b)``, so ``|grad Z| <= G``, the sum over the hills; along a
    unit direction ``(dxy, dz)`` the slack then changes by at most ``sqrt(1 + G^2)``, plus
    ``clearance / ramp`` for the ramped margin.
    """
    hills = getattr(env.terrain, "hills", None)
    if hills is None:
        return None
    g = sum(abs(float(h.height)) * math.sqrt(2.0 / math.e) / min(map(float, h.spread))
            for h in hills)
    return math.sqrt(1.0 + g * g) + env.clearance / env.ramp


def _certify(env: Environment, q: Array, slack: Array, pair: NDArray[np.bool_], s0: Array,
             e0: Array, tol: float, rounds: int = 64) -> tuple[Array, bool]:
    """Close the gaps between check points: on Gaussian hills with the Lipschitz bound of
    :func:`slope_bound`, on a DEM's posts with the posts under each gap.

    Between consecutive check points ``q[k], q[k + 1]`` (where ``pair[k]``: the same
    segment) at distance ``h``, the slack is at least ``(s_k + s_k+1 - L h) / 2`` (hills);
    on a DEM (:attr:`Environment.checked_terrain` with ``box_max``) the straight gap lies in
    the box of its ends, its z is at least the lower end's, its ground at most the highest
    post of every cell that box can be over and its margin at most ``(m_k + m_k+1 + c h /
    r) / 2``. Intervals where that bound is below ``-tol`` are bisected (vectorised,
    ``rounds`` times at most) until each is certified or a point below the margin is found.
    Returns the points found below the margin ``(V, 3)`` and whether every interval was
    settled."""
    L = slope_bound(env)
    box_max = getattr(env.checked_terrain, "box_max", None)
    if (L is None and box_max is None) or len(q) < 2:
        return np.empty((0, 3)), True
    mm = env.margin_model
    r = env.ramp_length(s0, e0)
    mslope = mm.lipschitz(r)

    def lower(a: Array, b: Array, sa: Array, sb: Array) -> Array:
        h = np.linalg.norm(b - a, axis=1)
        if box_max is None:
            return (sa + sb - L * h) / 2.0
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        top = box_max(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
        ma = mm.of_distance(mm.distance(a, s0, e0), r)
        mb = mm.of_distance(mm.distance(b, s0, e0), r)
        return lo[:, 2] - top - np.minimum(0.5 * (ma + mb + mslope * h), env.clearance)

    a, b = q[:-1][pair], q[1:][pair]
    sa, sb = slack[:-1][pair], slack[1:][pair]
    found = []
    spent = 0
    for _ in range(rounds):
        open_ = (sa >= -tol) & (sb >= -tol)
        if open_.any():
            open_[open_] = lower(a[open_], b[open_], sa[open_], sb[open_]) < -tol
        if not open_.any():
            return (np.vstack(found) if found else np.empty((0, 3))), True
        spent += int(open_.sum())
        if spent > CERTIFY_MAX_POINTS:
            break
        a, b, sa, sb = a[open_], b[open_], sa[open_], sb[open_]
        m = 0.5 * (a + b)
        sm = env.checked_slack(m, s0, e0)
        bad = ~(sm >= -tol)
        if bad.any():
            found.append(m[bad])
        keep = ~bad
        a, b, sa, sb, m, sm = a[keep], b[keep], sa[keep], sb[keep], m[keep], sm[keep]
        a, b = np.vstack([a, m]), np.vstack([m, b])
        sa, sb = np.concatenate([sa, sm]), np.concatenate([sm, sb])
    return (np.vstack(found) if found else np.empty((0, 3))), False


def rdp(points: ArrayLike, tolerance: float) -> NDArray[np.intp]:
    """Ramer-Douglas-Peucker in 3-D: indices of ``points (K, 3)`` kept so that every dropped
    point lies within ``tolerance`` of the segment between the kept points around it.

    Iterative (no recursion limit); the first and last points are always kept.
    """
    p = np.asarray(points, float)
    n = len(p)
    if n <= 2:
        return np.arange(n)
    keep = np.zeros(n, bool)
    keep[0] = keep[-1] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        a, b = p[i], p[j]
        seg = b - a
        L2 = float(seg @ seg)
        q = p[i + 1 : j] - a
        if L2 == 0.0:
            d = np.linalg.norm(q, axis=1)
        else:
            t = np.clip(q @ seg / L2, 0.0, 1.0)
            d = np.linalg.norm(q - t[:, None] * seg, axis=1)
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    return np.nonzero(keep)[0]


@dataclass(frozen=True)
class SegmentCheck:
    """The check of one straight segment ``a -> b``: its :class:`FeasibilityReport` (``where``
    is the check point of least slack; ``min_clearance`` is over the points where the full
    margin applies, +inf if there are none) and the spacing used."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    report: FeasibilityReport
    spacing: float

    @property
    def clear(self) -> bool:
        return self.report.feasible


def _segment_points(a: Array, b: Array, spacing: float) -> Array:
    n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / spacing)))
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return a + t * (b - a)


def check_segment(env: Environment, a: ArrayLike, b: ArrayLike, start: ArrayLike,
                  end: ArrayLike, spacing: float | None = None, tol: float = TOL
                  ) -> SegmentCheck:
    """Dense check of the straight segment ``a -> b`` of the leg ``start -> end``."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    h = segment_spacing(env) if spacing is None else float(spacing)
    pts = _segment_points(a, b, h)
    s0, e0 = np.asarray(start, float), np.asarray(end, float)
    worst = None
    for i in range(0, len(pts), _CHUNK):
        worst = _merge(worst, _check_points(env, pts[i:i + _CHUNK + 1], s0, e0, tol))
    assert worst is not None
    return SegmentCheck(tuple(map(float, a)), tuple(map(float, b)), worst, h)


def segment_clear(env: Environment, a: ArrayLike, b: ArrayLike, start: ArrayLike,
                  end: ArrayLike, spacing: float | None = None, tol: float = TOL) -> bool:
    """Whether the straight segment ``a -> b`` of the leg ``start -> end`` is clear: the
    verdict of :func:`check_segment` (check points every ``spacing``, the gaps between them
    proven), without its report; for a planner's motion checks."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    s0, e0 = np.asarray(start, float), np.asarray(end, float)
    q = _segment_points(a, b, segment_spacing(env) if spacing is None else float(spacing))
    if not env.workspace.contains(q, tol).all():
        return False
    slack = env.checked_slack(q, s0, e0)
    if not np.all(slack >= -tol):
        return False
    found, settled = _certify(env, q, slack, np.ones(len(q) - 1, bool), s0, e0, tol)
    return bool(settled and not len(found))


def _rank(rep: FeasibilityReport) -> float:
    return rep.min_slack if math.isfinite(rep.min_slack) else -math.inf


def _merge(best: FeasibilityReport | None, other: FeasibilityReport) -> FeasibilityReport:
    """One report for two chunks: the worst slack's point, counts summed."""
    if best is None:
        return other
    lo, hi = (best, other) if _rank(best) <= _rank(other) else (other, best)
    return FeasibilityReport(
        feasible=best.feasible and other.feasible,
        min_clearance=min(best.min_clearance, other.min_clearance),
        min_slack=lo.min_slack, where=lo.where,
        n_samples=best.n_samples + other.n_samples,
        n_below_margin=best.n_below_margin + other.n_below_margin,
        n_under_terrain=best.n_under_terrain + other.n_under_terrain,
        n_out_of_bounds=best.n_out_of_bounds + other.n_out_of_bounds,
        max_bound_violation=max(hi.max_bound_violation, lo.max_bound_violation),
    )


def _check_points(env: Environment, q: Array, s0: Array, e0: Array, tol: float,
                  pair: NDArray[np.bool_] | None = None) -> FeasibilityReport:
    """:func:`check_samples` of points ``q`` of the leg ``s0 -> e0``, with ``min_clearance``
    over the points where the full margin applies (as the dense check counts them: the
    leg's ramp length from both endpoints, horizontally; +inf if none), and the
    gaps between consecutive points (``pair[k]``: ``q[k]`` and ``q[k + 1]`` are on one
    straight segment; default all) closed by the Lipschitz bound (:func:`_certify`)."""
    if pair is None:
        pair = np.ones(max(len(q) - 1, 0), bool)
    slack = env.checked_slack(q, s0, e0)
    found, settled = _certify(env, q, slack, pair, s0, e0, tol)
    if len(found):
        q = np.vstack([q, found])
    rep = check_samples(env, q, s0, e0, tol)
    if not settled:
        rep = replace(rep, feasible=False)
    # the full margin applies where the margin rule says so (horizontal distance from the
    # nearer endpoint at least the leg's ramp length), not by a distance of its own: a point
    # 3-D far from an endpoint but horizontally near it is on the ramp (issue 20: such points
    # made a clear route's reserve negative)
    c = env.clearance
    full = env.margin(q, s0, e0) >= c * (1.0 - 1e-12) if c > 0 else np.ones(len(q), bool)
    above = q[:, 2] - env.checked_terrain.height(q[:, 0], q[:, 1])
    mc = float(above[full].min()) if full.any() else math.inf
    return replace(rep, min_clearance=mc)


def check_polyline(env: Environment, points: ArrayLike, start: ArrayLike | None = None,
                   end: ArrayLike | None = None, spacing: float | None = None,
                   tol: float = TOL) -> tuple[FeasibilityReport, NDArray[np.intp]]:
    """Check the straight segments through ``points (W, 3)`` of the leg ``start -> end``
    (default: the first and last point), every segment densified at ``spacing`` (default
    :func:`segment_spacing`). Returns the whole route's report (the worst point and slack,
    counts summed) and the indices of the segments that are not clear. Vectorised over
    segments, in batches of about 200,000 check points."""
    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise InputError(f"points: need an array (W >= 2, 3), got shape {p.shape}")
    s0 = p[0] if start is None else np.asarray(start, float)
    e0 = p[-1] if end is None else np.asarray(end, float)
    h = segment_spacing(env) if spacing is None else float(spacing)
    a, b = p[:-1], p[1:]
    n = np.maximum(1, np.ceil(np.linalg.norm(b - a, axis=1) / h)).astype(np.intp)
    rep: FeasibilityReport | None = None
    bad: list[int] = []
    i = 0
    while i < len(n):
        j = i + 1
        while j < len(n) and n[i:j + 1].sum() <= _CHUNK:
            j += 1
        if j == i + 1 and n[i] > _CHUNK:  # one long segment: checked in chunks
            c = check_segment(env, a[i], b[i], s0, e0, h, tol).report
            rep = _merge(rep, c)
            if not c.feasible:
                bad.append(i)
            i = j
            continue
        seg = np.repeat(np.arange(i, j), n[i:j] + 1)
        t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in n[i:j]])[:, None]
        q = a[seg] + t * (b[seg] - a[seg])
        pair = seg[:-1] == seg[1:]
        r = _check_points(env, q, s0, e0, tol, pair)
        rep = _merge(rep, r)
        if not r.feasible:  # which segments: checked one by one (rare: a failing route)
            bad += [k for k in range(i, j)
                    if not check_segment(env, a[k], b[k], s0, e0, h, tol).clear]
        i = j
    assert rep is not None
    return rep, np.asarray(bad, np.intp)


@dataclass(frozen=True)
class Thinned:
    """A thinned leg: ``indices`` into the dense samples, the ``waypoints (W, 3)`` they are,
    the route's :class:`FeasibilityReport`, how many segments repair split (``splits``) and
    how many consecutive waypoints ended closer than the merge distance (``close``)."""

    indices: NDArray[np.intp]
    waypoints: Array
    report: FeasibilityReport
    segments: tuple[SegmentCheck, ...]
    splits: int
    close: int

    @property
    def clear(self) -> bool:
        return self.report.feasible


def _merge_close(p: Array, idx: list[int], min_gap: float) -> list[int]:
    """Drop interior waypoints closer than ``min_gap`` to the last one kept (the last point,
    the leg's end, is never dropped: the interior point before it goes instead)."""
    if min_gap <= 0 or len(idx) <= 2:
        return idx
    out = [idx[0]]
    for k in idx[1:-1]:
        if np.linalg.norm(p[k] - p[out[-1]]) >= min_gap:
            out.append(k)
    while len(out) > 1 and np.linalg.norm(p[idx[-1]] - p[out[-1]]) < min_gap:
        out.pop()
    return out + [idx[-1]]


def thin_with_repair(env: Environment, samples: ArrayLike, tolerance: float,
                     start: ArrayLike | None = None, end: ArrayLike | None = None,
                     min_gap: float = 0.0, spacing: float | None = None,
                     tol: float = TOL, keep: float = 0.0) -> Thinned:
    """Thin ``samples (K, 3)`` of a leg to waypoints whose straight segments keep the margin.

    RDP within ``tolerance``; waypoints closer than ``min_gap`` merged; then each segment
    that the dense check (:func:`check_segment`) finds below the margin is split at the
    sample nearest to its point of worst slack, and the new segments checked again, until
    every segment is clear or a failing segment joins two consecutive samples (the samples'
    own polyline is not clear: the result says so, ``clear = False``).

    ``keep`` (length units, e.g. the vehicle's tracking margin) also splits a segment that
    is clear but keeps less than ``KEEP_FRACTION`` of ``min(keep, s)`` above the margin,
    ``s`` the least slack of the samples it replaces: the route then gives up at most that
    share of the reserve the planned path had (never required of a segment between two
    consecutive samples, nor where it would put waypoints closer than ``min_gap``; the
    clearance check itself stays as it is).
    """
    p = np.asarray(samples, float)
    s = p[0] if start is None else np.asarray(start, float)
    e = p[-1] if end is None else np.asarray(end, float)
    h = segment_spacing(env) if spacing is None else float(spacing)
    idx = _merge_close(p, [int(i) for i in rdp(p, tolerance)], min_gap)
    own = env.checked_slack(p, s, e) if keep > 0 else None

    def short(i: int, j: int, c: SegmentCheck) -> bool:
        """A clear segment that gives away more of the planned reserve than allowed."""
        if own is None or j <= i + 1:
            return False
        want = KEEP_FRACTION * min(keep, float(own[i:j + 1].min()))
        if c.report.min_slack >= want - tol:
            return False
        if min_gap > 0:  # the reserve never puts waypoints closer than min_gap (clearance may)
            q = p[i + 1:j]
            return bool(((np.linalg.norm(q - p[i], axis=1) >= min_gap)
                         & (np.linalg.norm(q - p[j], axis=1) >= min_gap)).any())
        return True
    cache: dict[tuple[int, int], SegmentCheck] = {}

    def seg(i: int, j: int) -> SegmentCheck:
        if (i, j) not in cache:
            cache[(i, j)] = check_segment(env, p[i], p[j], s, e, h, tol)
        return cache[(i, j)]

    splits = 0
    while True:
        new = [idx[0]]
        changed = False
        for i, j in zip(idx[:-1], idx[1:]):
            c = seg(i, j)
            if (not c.clear or short(i, j, c)) and j > i + 1:
                w = np.asarray(c.report.where)
                d = np.linalg.norm(p[i + 1:j] - w, axis=1)
                if min_gap > 0:  # prefer samples at least min_gap from both ends
                    far = ((np.linalg.norm(p[i + 1:j] - p[i], axis=1) >= min_gap)
                           & (np.linalg.norm(p[i + 1:j] - p[j], axis=1) >= min_gap))
                    if far.any():
                        d = np.where(far, d, np.inf)
                k = i + 1 + int(np.argmin(d))
                new.append(k)
                splits += 1
                changed = True
            new.append(j)
        idx = new
        if not changed:
            break
    segs = tuple(seg(i, j) for i, j in zip(idx[:-1], idx[1:]))
    rep = None
    for c in segs:
        rep = _merge(rep, c.report)
    assert rep is not None
    wp = p[idx]
    close = int((np.linalg.norm(np.diff(wp, axis=0), axis=1) < min_gap).sum()) if min_gap else 0
    return Thinned(np.asarray(idx, np.intp), wp, rep, segs, splits, close)
