"""Keeping every pair of UAVs ``separation`` apart at every instant: tracks, the independent
separation check, sequential convex programming and the prioritised scheme.

*Tracks.* A :class:`Track` is one UAV's motion over mission time (seconds from the
locator's take-off): it rests where its first piece starts, flies its timed pieces
(:class:`trajopt.trajectory.Trajectory`) in turn, holds each piece's end in between and
after, and may carry *overrides*, pieces that replace the motion over their own span (what
the deconfliction writes). :class:`SampledTrack` is the same read back from ``mission.json``
samples (linear interpolation).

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

*Sequential convex programming* (:func:`scp_separate`), after Augugliaro, Schoellig &
D'Andrea, "Generation of collision-free trajectories for a quadrocopter fleet: a sequential
convex programming approach", IROS 2012: the positions of the free UAVs at the instants
``t_k = t_a + k h`` of a window are the variables; the non-convex separation
``||p_i(t_k) - p_j(t_k)|| >= d`` is replaced by its linearisation about the previous iterate
``q``, ``n^T (p_i - p_j) >= d`` with ``n = (q_i - q_j) / ||q_i - q_j||`` (a half-space that
lies inside the feasible set: the linearised constraint is conservative), against other
free UAVs and against fixed ones (moving obstacles); the terrain clearance
``z >= Z(x, y) + c`` is linearised the same way, the workspace is a box, and the dynamics
are convex: speed ``||p_{k+1} - p_k|| <= v h`` and acceleration
``||p_{k+1} - 2 p_k + p_{k-1}|| <= a h^2`` (second-order cones), climb and descent rates
linear. The objective is the paper's acceleration energy ``sum ||p_{k+1} - 2 p_k +
p_{k-1}||^2`` plus a pull toward the nominal plan; the first and last two positions are
fixed (position, velocity and acceleration continue the nominal motion at both ends of the
window); a jerk bound keeps the acceleration smooth between the instants. Each
convex step is a second-order cone programme in cvxpy (Clarabel), in a trust region that
shrinks when a step does not help; iterations stop when the step's own dense sampling meets
the separation.

*The prioritised scheme* (:func:`prioritise`; Augugliaro et al.'s decoupled variant for
large fleets): UAVs are taken one by one in priority order (the locator first, then by
departure time); the UAVs already placed are moving obstacles. For each, the cheapest lever
is tried first, a *departure delay* (the smallest multiple of ``delay_step`` that clears
every placed track), and only if no delay up to ``max_delay`` does, the SCP reshapes the
flight inside windows around what is left. The planner's own test uses a grid of spacing
``plan_dt`` with the distance required raised by the same Lipschitz bound (``2 v plan_dt /
2``), so what it accepts is separated in continuous time; the verdict reported is still the
independent check's.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["Conflict", "SampledTrack", "SeparationReport", "Track", "ScpResult",
           "DeconflictError", "prioritise", "scp_separate", "separation_check"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]


class DeconflictError(ValueError):
    """Bad input to the separation tools; the one-line message names the argument."""


# --------------------------------------------------------------------------------------------
# tracks


@dataclass(frozen=True, eq=False)
class Track:
    """One UAV's motion over mission time (module text).

    ``pieces``: ``((t0, trajectory), ...)`` in time order, each trajectory flown over
    ``[t0, t0 + duration]`` (positions in scenario units, velocities SI);
    ``overrides``: ``((t0, trajectory), ...)`` that replace the motion over their spans,
    later ones winning; ``deltas``: smooth corrections added to the motion over their spans
    (the SCP's swerves: the planned motion is kept exactly and only the swerve is added).
    ``name`` labels the UAV in reports.
    """

    name: str
    pieces: tuple[tuple[float, Any], ...]
    overrides: tuple[tuple[float, Any], ...] = ()
    deltas: tuple[tuple[float, Any], ...] = ()

    def __post_init__(self) -> None:
        if not self.pieces:
            raise DeconflictError(f"track {self.name}: needs at least one piece")

    @property
    def start_time(self) -> float:
        return float(self.pieces[0][0])

    @property
    def end_time(self) -> float:
        """When the last motion (piece or override) ends; the UAV holds still after it."""
        return max(t0 + tr.duration for t0, tr in (*self.pieces, *self.overrides,
                                                   *self.deltas))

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
        for t0, tr in self.pieces:
            m = (flat >= t0) & (flat <= t0 + tr.duration)
            if m.any():
                out[m] = getattr(tr, what)(flat[m] - t0)
            if what == "position":  # it holds the piece's end after it (hours, on station)
                after = flat > t0 + tr.duration
                if after.any():
                    out[after] = tr.position(tr.duration)
        for t0, tr in self.overrides:
            m = (flat >= t0) & (flat <= t0 + tr.duration)
            if m.any():
                out[m] = getattr(tr, what)(flat[m] - t0)
        for t0, tr in self.deltas:  # smooth corrections added to the motion (the SCP's)
            m = (flat >= t0) & (flat <= t0 + tr.duration)
            if m.any():
                out[m] += getattr(tr, what)(flat[m] - t0)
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
        return replace(self, pieces=tuple((t0 + dt, tr) for t0, tr in self.pieces),
                       overrides=tuple((t0 + dt, tr) for t0, tr in self.overrides),
                       deltas=tuple((t0 + dt, tr) for t0, tr in self.deltas))

    def with_override(self, t0: float, trajectory: Any) -> Track:
        return replace(self, overrides=(*self.overrides, (float(t0), trajectory)))

    def with_delta(self, t0: float, trajectory: Any) -> Track:
        """This motion plus the correction ``trajectory`` (zero at its ends) from ``t0``."""
        return replace(self, deltas=(*self.deltas, (float(t0), trajectory)))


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
    block = chunk * 50
    bpos, bidx = np.zeros((n, 0, 3)), np.zeros(0, dtype=np.int64)
    for c0 in range(0, grid.size, chunk):
        tc = grid[c0:c0 + chunk]
        if c0 % block == 0:  # the coarse instants of the next chunks, every track at once
            b1 = min(c0 + block, grid.size)
            bidx = np.unique(np.concatenate([np.arange(c0, b1, coarse),
                                             np.arange(c0 + chunk - 1, b1, chunk), [b1 - 1]]))
            bpos = np.stack([_held(tr, grid[bidx], sp) for tr, sp in zip(tracks, spans)])
        # each track's box over the chunk from its coarse instants (every ``coarse``-th and
        # the chunk's ends), inflated by 1.1 x what it can fly from the nearest of them at
        # the speed bound; not at all if it holds still over the whole chunk (before its
        # first motion, after its last): a box it cannot leave
        sel = (bidx >= c0) & (bidx < c0 + tc.size)
        cpos = bpos[:, sel]
        still = [t_s > tc[-1] or t_e < tc[0] for t_s, t_e in spans]
        room = np.array([0.0 if h else 0.55 * speed_bound * step for h in still])[:, None]
        lo, hi = cpos.min(axis=1) - room, cpos.max(axis=1) + room
        gap = np.maximum(lo[iu] - hi[ju], lo[ju] - hi[iu]).max(axis=1)
        # pairs whose boxes stay apart by more than the separation cannot conflict; the
        # nearest of them still bounds the reported minimum from above
        near = gap <= max(separation, best[0])
        if not near.any():
            continue
        need = sorted(set(iu[near].tolist()) | set(ju[near].tolist()))
        # the dense grid, for the tracks that come near only (one instant of a track that
        # holds still over the whole chunk: the same position at every instant)
        dense = {j: _held(tracks[j], tc, spans[j]) for j in need}
        for a, b in zip(iu[near], ju[near]):
            if still[a] and still[b]:  # both hold still: one distance, at every instant
                d = np.full(tc.size, np.linalg.norm(dense[a][:1] - dense[b][:1], axis=1)[0])
            else:
                d = np.linalg.norm(dense[a] - dense[b], axis=1)
            m = int(np.argmin(d))
            if d[m] < best[0]:
                best = (float(d[m]), (names[a], names[b]), float(tc[m]))
            bad = d < separation
            if bad.any():
                w = found.setdefault((int(a), int(b)), [math.inf, -math.inf, 0.0, math.inf])
                tb = tc[bad]
                w[0] = min(w[0], float(tb[0]))
                w[1] = max(w[1], float(tb[-1]))
                if d[m] < w[3]:
                    w[2], w[3] = float(tc[m]), float(d[m])
    details = sorted((Conflict(names[a], names[b], w[0], w[1], w[2], w[3])
                      for (a, b), w in found.items()), key=lambda c: c.min_distance)
    return SeparationReport(float(separation), best[0], best[1], best[2], len(details),
                            tuple(details), float(dt_eff), float(speed_bound * dt_eff),
                            float(speed_bound), ts, te, n, int(grid.size),
                            time.perf_counter() - t0)


def _held(track: Any, t: Array, span: tuple[float, float]) -> Array:
    """``track``'s positions ``(len(t), 3)`` at the times ``t``; when they all lie before its
    first motion or after its last (``span``: its start and end times) it holds still
    there, so it is evaluated at ``t[0]`` only and that position repeated (read-only)."""
    if span[0] > t[-1] or span[1] < t[0]:
        p = np.asarray(track.position(t[:1]), float).reshape(1, 3)
        return np.broadcast_to(p, (t.size, 3))
    return np.asarray(track.position(t), float).reshape(t.size, 3)


# --------------------------------------------------------------------------------------------
# sequential convex programming (Augugliaro et al. 2012)


@dataclass(frozen=True)
class ScpResult:
    """Outcome of :func:`scp_separate`: ``positions (F, K, 3)`` of the free UAVs at the window
    instants, ``success`` (every sampled pair at least ``d`` apart, dynamics and bounds met
    within tolerance), ``iterations``, the sampled ``min_distance``, ``status`` and
    ``time_s``."""

    success: bool
    status: str
    message: str
    iterations: int
    time_s: float
    positions: Array
    min_distance: float


def _min_dist(free: Array, obstacles: Array) -> float:
    best = math.inf
    f = free.shape[0]
    for i in range(f):
        for j in range(i + 1, f):
            best = min(best, float(np.linalg.norm(free[i] - free[j], axis=1).min()))
        if obstacles.size:
            best = min(best, float(np.linalg.norm(obstacles - free[i][None], axis=2).min()))
    return best


def _normal(q: Array, o: Array, rel_v: Array, reach: float) -> Array:
    """Unit normals (K, 3) of the linearised separation of ``q`` from ``o`` over one
    encounter (its selected instants).

    Normally the direction ``q - o`` (the exact linearisation). But where the nominal
    passes *through* the other (closer than ``reach / 2`` while the component of ``q - o``
    along the mean relative velocity changes sign) that direction flips during the pass and
    the half-spaces before and after contradict each other; there, for the instants within
    ``reach`` of the crossing (along the relative motion), the normal is the miss vector:
    the component of ``q - o`` across the relative velocity, which keeps one side through
    the encounter, or, head-on (no miss vector), a fixed side, horizontal and across the
    relative motion. Every normal is a unit
    vector, so ``n^T (q - o) >= d`` implies ``|q - o| >= d``: conservative."""
    d = q - o
    n = np.linalg.norm(d, axis=1, keepdims=True)
    out = d / np.maximum(n, 1e-12)
    out[n[:, 0] < 1e-9] = (0.0, 0.0, 1.0)
    rv = rel_v.mean(axis=0)
    speed = float(np.linalg.norm(rv))
    if speed < 1e-6:
        return out
    u = rv / speed
    along = d @ u
    if not (along.min() < 0 < along.max()) or float(n.min()) > 0.5 * reach:
        return out  # not a pass through the other: the plain normals turn smoothly
    perp = d - along[:, None] * u[None]
    near = np.abs(along) < reach
    miss = perp[near].mean(axis=0) if near.any() else perp.mean(axis=0)
    if np.linalg.norm(miss) < 1e-6:
        side = np.array([-u[1], u[0], 0.0])
        miss = side if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0, 0.0])
    miss = miss / np.linalg.norm(miss)
    pn = np.linalg.norm(perp, axis=1, keepdims=True)
    across = np.where((pn > 1e-6) & ((perp @ miss)[:, None] > 0),
                      perp / np.maximum(pn, 1e-12), miss[None])
    out[near] = across[near]
    return out


def scp_separate(
    nominal: ArrayLike,
    obstacles: ArrayLike,
    h: float,
    separation: float,
    *,
    max_speed: float,
    max_accel: float,
    max_climb: float | None = None,
    max_descent: float | None = None,
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    ground: Callable[[Array, Array], Array] | None = None,
    ground_gradient: Callable[[Array, Array], tuple[Array, Array]] | None = None,
    clearance: float = 0.0,
    pull: float = 1e-2,
    max_iter: int = 20,
    trust: float | None = None,
    solver: str = "CLARABEL",
    start: ArrayLike | None = None,
    max_jerk: float | None = None,
) -> ScpResult:
    """Separate ``F`` free UAVs from each other and from ``M`` moving obstacles (module text).

    ``nominal (F, K, 3)``: the free UAVs' planned positions at instants ``h`` seconds apart
    (scenario units); ``obstacles (M, K, 3)`` the fixed UAVs at the same instants. Speeds
    and accelerations are in units/s and units/s^2 (convert SI with the scale first). The
    first three and last three positions of every free UAV are kept (the window joins the
    nominal motion with the same position, velocity and acceleration). ``ground(x, y)`` and its
    ``ground_gradient`` give the terrain for the clearance ``z >= Z + clearance``.
    ``start`` (same shape as ``nominal``) is the first iterate to linearise about (default:
    the nominal; the pull is always toward the nominal). Returns a :class:`ScpResult`;
    never raises on solver trouble.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    q = np.array(nominal, float)
    if q.ndim == 2:
        q = q[None]
    obs = np.asarray(obstacles, float).reshape(-1, q.shape[1], 3) if np.size(obstacles) \
        else np.zeros((0, q.shape[1], 3))
    f, k, _ = q.shape
    if k < 5:
        raise DeconflictError(f"nominal: need at least 5 instants per UAV, got {k}")
    if not (h > 0 and math.isfinite(h)):
        raise DeconflictError(f"h: must be a positive number of seconds, got {h!r}")
    nom = q.copy()
    if start is not None:
        q = np.array(start, float).reshape(q.shape)
        q[:, :3], q[:, -3:] = nom[:, :3], nom[:, -3:]
    d_need = float(separation)
    rho = float(trust) if trust is not None else max(2.0 * d_need, max_speed * h * 4)
    lo = None if lower is None else np.asarray(lower, float)
    hi = None if upper is None else np.asarray(upper, float)
    status, msg = "max_iter", f"no separated solution in {max_iter} iterations"
    best_md = _min_dist(q, obs)
    it = 0
    influence = 3.0 * d_need + 2.0 * max_speed * h
    # jerk bound (units/s^3): keeps the acceleration smooth between the instants (default
    # 10 x max_accel per second, about what the time-optimal profiles of trajopt.timing
    # show), so the interpolated trajectory keeps the acceleration limit
    jerk_max = 30.0 * max_accel if max_jerk is None else float(max_jerk)
    failed = 0
    need_clear = np.zeros((f, k))
    if ground is not None:  # near the ground (take-off) ask at most half the height it has
        for i in range(f):
            have = nom[i, :, 2] - ground(nom[i, :, 0], nom[i, :, 1])
            need_clear[i] = np.minimum(clearance, 0.5 * np.maximum(have, 0.0))
    for it in range(1, max_iter + 1):
        p = cp.Variable((f * k, 3))
        parts = [p[i * k:(i + 1) * k] for i in range(f)]
        cons = []
        obj = 0
        for i, pi in enumerate(parts):
            cons += [pi[:3] == nom[i, :3], pi[-3:] == nom[i, -3:]]
            acc = pi[2:] - 2 * pi[1:-1] + pi[:-2]
            vel = pi[1:] - pi[:-1]
            obj = obj + cp.sum_squares(acc) / h**4 + pull * cp.sum_squares(pi - nom[i])
            jerk = acc[1:] - acc[:-1]
            # each bound at least what the nominal itself does there (its take-off step in
            # acceleration, say), so the nominal motion is always feasible but for separation
            nv_ = np.linalg.norm(np.diff(nom[i], axis=0), axis=1)
            na_ = np.linalg.norm(np.diff(nom[i], 2, axis=0), axis=1)
            nj_ = np.linalg.norm(np.diff(nom[i], 3, axis=0), axis=1)
            cons += [cp.norm(vel, 2, axis=1) <= np.maximum(max_speed * h, nv_),
                     cp.norm(acc, 2, axis=1) <= np.maximum(max_accel * h * h, na_),
                     cp.norm(jerk, 2, axis=1) <= np.maximum(jerk_max * h**3, nj_),
                     cp.abs(pi - q[i]) <= rho]
            if max_climb is not None:
                cons.append(vel[:, 2] <= np.maximum(max_climb * h, np.diff(nom[i, :, 2])))
            if max_descent is not None:
                cons.append(vel[:, 2] >= np.minimum(-max_descent * h, np.diff(nom[i, :, 2])))
            if lo is not None:
                cons.append(pi >= lo)
            if hi is not None:
                cons.append(pi <= hi)
            if ground is not None and ground_gradient is not None:
                zx, zy = ground_gradient(q[i, :, 0], q[i, :, 1])
                z0 = ground(q[i, :, 0], q[i, :, 1])
                lin = z0 + cp.multiply(zx, pi[:, 0] - q[i, :, 0]) \
                    + cp.multiply(zy, pi[:, 1] - q[i, :, 1])
                cons.append(pi[3:-3, 2] >= lin[3:-3] + need_clear[i, 3:-3])
            vi = np.gradient(q[i], axis=0)
            for m in range(obs.shape[0]):
                dist = np.linalg.norm(q[i] - obs[m], axis=1)
                sel = np.nonzero(dist[3:-3] < influence)[0] + 3
                if sel.size:
                    nv = _normal(q[i, sel], obs[m, sel], vi[sel] - np.gradient(obs[m], axis=0)[sel],
                                 d_need)
                    cons.append(cp.sum(cp.multiply(nv, p[i * k + sel] - obs[m, sel]), axis=1)
                                >= d_need)
            for j in range(i + 1, f):
                dist = np.linalg.norm(q[i] - q[j], axis=1)
                sel = np.nonzero(dist[3:-3] < influence)[0] + 3
                if sel.size:
                    nv = _normal(q[i, sel], q[j, sel], vi[sel] - np.gradient(q[j], axis=0)[sel],
                                 d_need)
                    cons.append(cp.sum(cp.multiply(nv, p[i * k + sel] - p[j * k + sel]),
                                       axis=1) >= d_need)
        prob = cp.Problem(cp.Minimize(obj), cons)
        try:
            prob.solve(solver=solver, canon_backend=cp.SCIPY_CANON_BACKEND)
        except cp.SolverError as e:
            status, msg = "solver_error", str(e).splitlines()[0]
            break
        if p.value is None or prob.status not in ("optimal", "optimal_inaccurate"):
            rho *= 0.5  # the linearisation may be too far from the iterate: shrink and retry
            status, msg = str(prob.status), f"convex step {prob.status}"
            failed += 1
            if failed >= 3:
                break
            continue
        new = np.asarray(p.value).reshape(f, k, 3)
        md = _min_dist(new, obs)
        step = float(np.abs(new - q).max())
        q = new
        best_md = md
        if md >= d_need * (1 - 1e-6):
            status, msg = "separated", f"separated after {it} convex steps"
            break
        if step < 1e-6:
            status, msg = "stalled", f"steps stopped moving at min distance {md:.4g}"
            break
    ok = status == "separated"
    return ScpResult(ok, status, msg, it, time.perf_counter() - t0, q, float(best_md))


# --------------------------------------------------------------------------------------------
# the prioritised scheme


@dataclass
class _Grid:
    """The planner's own view: every placed track on a common grid, with chunk boxes.

    A track is stored as what it does: the samples over the span where it moves, and the
    position it holds before and after (a UAV waiting on its pad, on station, the locator
    after its last fire) as one constant each; lossless (the positions read back are the
    ones given, bit for bit), and a long mission's hours of holding still cost nothing.
    """

    t: Array
    chunk: int
    names: list[str] = field(default_factory=list)
    _seg: list[tuple[int, Array, Array, Array]] = field(default_factory=list)
    _lo: Array | None = None
    _hi: Array | None = None

    def boxes(self, p: Array) -> tuple[Array, Array]:
        """Per-chunk bounding boxes ``(C, 3)`` of positions ``p (K, 3)``."""
        starts = np.arange(0, p.shape[0], self.chunk)
        return np.minimum.reduceat(p, starts, axis=0), np.maximum.reduceat(p, starts, axis=0)

    @staticmethod
    def _compact(p: Array) -> tuple[int, Array, Array, Array]:
        """``(a, p[a:b], p[0], p[-1])``: the samples from the first that differs from
        ``p[0]`` to the last that differs from ``p[-1]``; outside them ``p`` is constant."""
        k = p.shape[0]
        first = np.any(p != p[0], axis=1)
        if not first.any():
            return k, np.zeros((0, 3)), p[0].copy(), p[0].copy()
        last = np.any(p != p[-1], axis=1)
        a = int(np.argmax(first))
        b = k - int(np.argmax(last[::-1]))
        return a, p[a:b].copy(), p[0].copy(), p[-1].copy()

    def gather(self, j: int, idx: Array) -> Array:
        """Track ``j``'s positions ``(len(idx), 3)`` at the grid instants ``idx``."""
        a, seg, p0, p1 = self._seg[j]
        idx = np.asarray(idx, dtype=np.int64)
        out = np.empty((idx.size, 3))
        before, after = idx < a, idx >= a + seg.shape[0]
        out[before] = p0
        out[after] = p1
        mid = ~(before | after)
        out[mid] = seg[idx[mid] - a]
        return out

    def span(self, j: int, i0: int, i1: int) -> Array:
        """Track ``j``'s positions at the grid instants ``i0 <= i < i1``."""
        return self.gather(j, np.arange(i0, i1))

    def add(self, name: str, p: Array) -> None:
        lo, hi = self.boxes(p)
        n = len(self.names)
        if self._lo is None or n >= self._lo.shape[0]:  # grow the stores geometrically
            cap = max(16, 2 * n)
            nlo, nhi = np.empty((cap,) + lo.shape), np.empty((cap,) + hi.shape)
            if n:
                nlo[:n], nhi[:n] = self._lo[:n], self._hi[:n]
            self._lo, self._hi = nlo, nhi
        self._lo[n], self._hi[n] = lo, hi
        self._seg.append(self._compact(p))
        self.names.append(name)

    def set(self, j: int, name: str, p: Array) -> None:
        """Replace track ``j`` (a reservation) by the placed motion ``p``."""
        lo, hi = self.boxes(p)
        self._lo[j], self._hi[j] = lo, hi
        self._seg[j] = self._compact(p)
        self.names[j] = name

    def conflicts(self, p: Array, need: float, stride: int = 1, skip: int = -1
                  ) -> tuple[float, Array, list[int]]:
        """(min distance, bool (K,) instants closer than ``need``, indices of tracks hit);
        ``stride > 1`` measures every ``stride``-th instant only (a quick screen: what it
        finds is a real conflict, what it passes still needs ``stride = 1``)."""
        k = p.shape[0]
        bad = np.zeros(k, dtype=bool)
        n = len(self.names)
        if not n:
            return math.inf, bad, []
        lo, hi = self.boxes(p)
        gap = np.maximum(self._lo[:n] - hi[None], lo[None] - self._hi[:n]).max(axis=2)
        if 0 <= skip < n:
            gap[skip] = np.inf  # the mover's own reservation
        jj, cc = np.nonzero(gap < need)
        if jj.size == 0:
            return math.inf, bad, []
        off = np.arange(0, self.chunk, stride)
        J = np.repeat(jj, off.size)
        S = (cc[:, None] * self.chunk + off[None]).ravel()
        keep = S < k
        J, S = J[keep], S[keep]
        q = np.empty((J.size, 3))
        for j in np.unique(J):
            m = J == j
            q[m] = self.gather(int(j), S[m])
        d = np.linalg.norm(q - p[S], axis=1)
        b = d < need
        bad[S[b]] = True
        return float(d.min()), bad, sorted(set(int(j) for j in np.unique(J[b])))


@dataclass(frozen=True)
class Placement:
    """How the prioritised scheme placed one UAV: its final ``track``, the departure
    ``delay`` it was given (s), ``scp`` windows reshaped (their :class:`ScpResult` s),
    ``min_distance`` to the tracks placed before it on the planner's grid, ``resolved``."""

    name: str
    track: Any
    delay: float
    scp: tuple[ScpResult, ...]
    min_distance: float
    resolved: bool


def _windows(bad: Array, t: Array, pad: float, lo_t: float) -> list[tuple[float, float]]:
    """Time windows around runs of conflicting instants, widened by ``pad``, merged."""
    idx = np.nonzero(bad)[0]
    if idx.size == 0:
        return []
    runs = np.split(idx, np.nonzero(np.diff(idx) > 1)[0] + 1)
    out: list[list[float]] = []
    for r in runs:
        a, b = max(float(t[r[0]]) - pad, lo_t), float(t[r[-1]]) + pad
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def prioritise(
    fixed: Sequence[Track],
    movers: Sequence[Track],
    separation: float,
    *,
    speed: float,
    max_accel: float,
    max_climb: float | None = None,
    max_descent: float | None = None,
    t_end: float,
    make_trajectory: Callable[[Array, Array, Array, Array], Any],
    lower: ArrayLike | None = None,
    upper: ArrayLike | None = None,
    ground: Callable[[Array, Array], Array] | None = None,
    ground_gradient: Callable[[Array, Array], tuple[Array, Array]] | None = None,
    clearance: float = 0.0,
    plan_dt: float | None = None,
    delay_step: float = 1.0,
    max_delay: float = 60.0,
    scp_h: float = 0.1,
    scp_pad: float = 3.0,
    margin: float = 0.02,
    flyable: Callable[[Track], bool] | None = None,
    retime: Callable[[Track], Track | None] | None = None,
) -> list[Placement]:
    """Place ``movers`` one by one (in the given priority order) among the ``fixed`` tracks
    and the movers placed before them (module text). Speeds/accelerations in units/s(^2).

    ``make_trajectory(times, positions, velocities, accelerations)`` builds a timed piece
    from SCP knots (times from 0; velocities/accelerations in units/s, units/s^2).
    ``t_end``: the mission time the check runs to (movers hold still after their motion).
    ``flyable(track)`` says whether a swerved track keeps the vehicle's limits;
    ``retime(track)`` flies a swerved track's path again under them (a new time
    parametrisation, None if it cannot). A swerve that is not flyable is never placed: its
    path is re-timed and given the departure delay that clears it; if none does, the
    re-timed flight is placed anyway and the conflict is left for the check to report.
    Returns one :class:`Placement` per mover, in the same order.
    """
    if plan_dt is None:
        plan_dt = min(0.05, 0.1 * separation / max(speed, 1e-9))
    need = separation * (1 + margin) + speed * plan_dt  # Lipschitz: 2 v * dt / 2
    n = int(math.ceil(t_end / plan_dt)) + 1
    grid = _Grid(np.linspace(0.0, (n - 1) * plan_dt, n), chunk=40)
    for tr in fixed:
        grid.add(tr.name, tr.position(grid.t))
    # every mover's pad is reserved until the mover itself is placed: a UAV placed earlier
    # must not fly through one that is still waiting on the ground
    slot = {}
    for tr in movers:
        slot[tr.name] = len(grid.names)
        grid.add(f"{tr.name} (waiting)", np.broadcast_to(tr.first, grid.t.shape + (3,)).copy())
    steps = max(1, int(round(delay_step / plan_dt)))
    out = []
    for tr in movers:
        own = slot[tr.name]
        p0 = tr.position(grid.t)
        chosen, best_try = _delay(grid, p0, need, own, steps, int(max_delay / plan_dt))

        scps: list[ScpResult] = []
        if chosen is not None:
            s, p = chosen
            track = tr.shifted(s * plan_dt) if s else tr
            md = grid.conflicts(p, need, skip=own)[0]
            resolved = True
        else:
            # no delay clears it: keep the delay with the fewest conflicting instants and
            # reshape the flight around them by SCP, windows against the placed tracks
            _, s, p, bad = best_try
            if log.isEnabledFor(logging.DEBUG):
                hits = grid.conflicts(p, need, skip=own)[2]
                log.debug("%s: no delay clears it (best %.2f s): in the way %s", tr.name,
                          s * plan_dt, ", ".join(f"{grid.names[j]} at "
                                                  f"{grid.t[np.nonzero(bad)[0][0]]:.1f} s"
                                                  for j in hits))
            track = tr.shifted(s * plan_dt) if s else tr
            # the SCP reshapes the flight from take-off on, never the wait on the pad
            for a, b in _windows(bad, grid.t, scp_pad, track.start_time):
                # a window too short leaves no room (a member braking at its acceleration
                # limit cannot also swerve): widen it, mostly forward in time, on failure
                for widen in (0.0, 1.0, 3.0, 7.0):
                    ok, track, res = _scp_window(
                        track, grid, need, max(a - widen * scp_pad / 2, track.start_time),
                        b + widen * scp_pad, scp_h, n, make_trajectory, separation,
                        # limits with a margin for the interpolation between instants
                        dict(max_speed=0.95 * speed, max_accel=0.92 * max_accel,
                             max_climb=None if max_climb is None else 0.95 * max_climb,
                             max_descent=None if max_descent is None else 0.95 * max_descent,
                             lower=lower, upper=upper, ground=ground,
                             ground_gradient=ground_gradient, clearance=clearance),
                        speed, max_accel, own)
                    scps.append(res)
                    if ok:
                        break
            p = track.position(grid.t)
            md, bad, _ = grid.conflicts(p, separation * (1 + margin), skip=own)
            resolved = not bad.any()
            if flyable is not None and not flyable(track):
                # the swerve asks more than the vehicle can: fly its path at a pace it can,
                # departing when that is clear of every placed UAV
                again = retime(track) if retime is not None else None
                if again is None:
                    log.warning("deconfliction: %s: the swerve exceeds the limits and cannot "
                                "be re-timed; its unswerved flight is kept", tr.name)
                    again = tr.shifted(s * plan_dt) if s else tr
                pr = again.position(grid.t)
                got, best2 = _delay(grid, pr, need, own, steps, int(max_delay / plan_dt))
                s2, p = got if got is not None else best2[1:3]
                track = again.shifted(s2 * plan_dt) if s2 else again
                s += s2
                md, bad, _ = grid.conflicts(p, separation * (1 + margin), skip=own)
                resolved = not bad.any()
                log.debug("%s: swerve re-timed under the limits, delay %.2f s more%s",
                          tr.name, s2 * plan_dt, "" if resolved else ", NOT clear")
            if not resolved:
                log.warning("deconfliction: %s still within %.3g of a placed UAV (min %.3g)",
                            tr.name, separation, md)
        grid.set(own, track.name, p)
        log.debug("placed %s: delay %.2f s, %d SCP windows (%s), min distance %.3g%s",
                  track.name, s * plan_dt, len(scps), ", ".join(r.status for r in scps), md,
                  "" if resolved else " UNRESOLVED")
        out.append(Placement(track.name, track, s * plan_dt, tuple(scps), md, resolved))
    return out


def _delay(grid: _Grid, p0: Array, need: float, own: int, step: int, last: int
           ) -> tuple[tuple[int, Array] | None, tuple[float, int, Array | None, Array | None]]:
    """The smallest departure delay (grid steps, :func:`_delay_steps`) that clears the
    motion ``p0`` (its positions on the grid) of every placed track: ``((steps, positions),
    best)``, or ``(None, best)`` with ``best = (conflicting instants, steps, positions,
    bad instants)`` the delay with the fewest conflicting instants. Stops early when only
    UAVs holding still are in the way (no delay moves them)."""
    best: tuple[float, int, Array | None, Array | None] = (math.inf, 0, None, None)
    for s in _delay_steps(step, last):
        p = p0 if s == 0 else np.concatenate([np.repeat(p0[:1], s, axis=0), p0[:-s]])
        if s and grid.conflicts(p, need, stride=5, skip=own)[1].any():
            continue  # a conflict already on the coarse screen
        _, bad, hits = grid.conflicts(p, need, skip=own)
        if not bad.any():
            return (s, p), best
        if bad.sum() < best[0]:
            best = (int(bad.sum()), s, p, bad)
        if s == 0 and not _moving(grid, hits, bad):
            break
    return None, best


def _scp_window(track: Track, grid: _Grid, need: float, a: float, b: float, h: float, n: int,
                make_trajectory: Callable[..., Any], separation: float,
                limits: dict[str, Any], speed_limit: float, accel_limit: float,
                own: int = -1) -> tuple[bool, Track, ScpResult]:
    """Reshape ``track`` over ``[a, b]`` by :func:`scp_separate` against the placed tracks it
    comes near; the SCP separates its own instants, the planner's grid judges between them
    and a shortfall there raises the distance asked (back-off, at most four solves)."""
    ia = min(int(np.searchsorted(grid.t, a)), n - 1)
    ib = min(int(np.searchsorted(grid.t, b)), n - 1)
    ta, tb = float(grid.t[ia]), float(grid.t[ib])
    if tb - ta < 6 * h:  # no room inside the planning horizon
        return False, track, ScpResult(False, "no_window", f"window {a:.2f}-{b:.2f} s has no "
                                       "room inside the planning horizon", 0, 0.0,
                                       np.zeros((1, 0, 3)), math.nan)
    kk = max(int(math.ceil((tb - ta) / h)), 5)
    tw = np.linspace(ta, tb, kk + 1)
    hw = (tb - ta) / kk
    nomw = track.position(tw)
    # obstacles: every placed track that comes within reach of the window (not only those
    # in conflict now: a swerve must not run into a neighbour)
    inside = (grid.t >= ta) & (grid.t <= tb)
    i0 = int(np.argmax(inside))
    i1 = i0 + int(inside.sum())
    pw_grid = track.position(grid.t[inside])
    reach = 3.0 * need + limits["max_speed"] * 1.0
    n_t = len(grid.names)
    near = []
    others = [j for j in range(n_t) if j != own]
    placed = {j: grid.span(j, i0, i1) for j in others}  # their positions over the window
    for j in others:
        d = np.linalg.norm(placed[j] - pw_grid, axis=1)
        if d.size and float(d.min()) < reach:
            near.append(j)
    obs = np.stack([np.stack([np.interp(tw, grid.t[i0:i1], placed[j][:, c])
                              for c in range(3)], axis=1) for j in near]) if near \
        else np.zeros((0, tw.size, 3))
    ask = need
    lim = dict(limits)
    res = None
    fallback: tuple[Track, ScpResult] | None = None
    for _ in range(5):
        res = scp_separate(nomw, obs, hw, ask, **lim)
        if not res.success and obs.size:
            # a crowd of UAVs on station at this height has no gap to slip through: start
            # the SCP from a hop over them (its linearisation then points up, consistently)
            hop = _hop(nomw, obs, ask, hw, lim)
            res = scp_separate(nomw, obs, hw, ask, start=hop, **lim)
            if not res.success:  # last resort: climb and sink as needed, flagged if over
                res = scp_separate(nomw, obs, hw, ask, start=hop,
                                   **{**lim, "max_climb": None, "max_descent": None})
        if not res.success:
            break
        # the swerve: SCP positions minus the nominal, zero (with its first derivatives) at
        # both ends; added to the planned motion, which is kept exactly
        dw = res.positions[0] - nomw
        dw[:3] = 0.0
        dw[-3:] = 0.0
        vw = np.gradient(dw, hw, axis=0, edge_order=2)
        aw = np.gradient(vw, hw, axis=0, edge_order=2)
        vw[[0, -1]] = 0.0
        aw[[0, -1]] = 0.0
        piece = make_trajectory(tw - ta, dw, vw, aw)
        cand = track.with_delta(ta, piece)
        # the corrected motion between the SCP's instants: its own finite-difference check
        tf = np.linspace(ta, tb, max(int((tb - ta) / 0.01), 4) + 1)
        pf = cand.position(tf)
        dtf = tf[1] - tf[0]
        acc_f = float(np.linalg.norm(np.diff(pf, 2, axis=0), axis=1).max()) / dtf**2
        spd_f = float(np.linalg.norm(np.diff(pf, axis=0), axis=1).max()) / dtf
        log.debug("SCP piece: acc %.3g (limit %.3g), speed %.3g (limit %.3g)", acc_f,
                  accel_limit, spd_f, speed_limit)
        # over the limit by more than the planned motion itself already is: tighten
        base_f = track.position(tf)
        acc_0 = float(np.linalg.norm(np.diff(base_f, 2, axis=0), axis=1).max()) / dtf**2
        over = acc_f > max(accel_limit, acc_0) * 1.02 or spd_f > speed_limit * (1 + 1e-3)
        pc = cand.position(grid.t[inside])
        md_in = min((float(np.linalg.norm(placed[j] - pc, axis=1).min())
                     for j in others), default=math.inf)
        if md_in >= need and not over:
            return True, cand, res
        if md_in >= need:  # separated, but the swerve asks more than the limits: tighten
            fallback = fallback or (cand, replace(
                res, status="separated_over_limits",
                message=f"separated; the swerve reaches {acc_f:.3g} units/s^2 against "
                        f"{accel_limit:.3g}"))
            lim["max_accel"] *= min(accel_limit / acc_f, 1.0) * 0.97
            lim["max_speed"] *= min(speed_limit / max(spd_f, 1e-9), 1.0) * 0.99
            continue
        ask += need - md_in + 0.01 * separation
    if fallback is not None:  # separation first: keep the separated swerve, say so
        log.info("SCP window %.1f-%.1f s: %s", ta, tb, fallback[1].message)
        return True, fallback[0], fallback[1]
    assert res is not None
    if res.success:
        res = replace(res, success=False, status="not_separated_between",
                      message="separated at the SCP instants, not between them (or over "
                              "the limits there)")
    return False, track, res


def _hop(nom: Array, obs: Array, need: float, h: float, limits: dict[str, Any]) -> Array:
    """A start for the SCP that climbs over the obstacles it passes beneath or beside:
    at each instant the lift that puts it ``need`` (x 1.05) from every obstacle within
    ``need`` horizontally, spread over the time a climb at the climb rate needs (running
    maximum, then a Gaussian), tapered to nothing at the window's ends."""
    from scipy.ndimage import gaussian_filter1d, maximum_filter1d

    dh = np.linalg.norm(obs[:, :, :2] - nom[None, :, :2], axis=2)  # (M, K)
    above = obs[:, :, 2] + np.sqrt(np.maximum(need * need - dh * dh, 0.0)) * 1.05
    lift = np.where(dh < need, above - nom[None, :, 2], 0.0).max(axis=0)
    lift = np.maximum(lift, 0.0)
    if not lift.any():
        return nom
    climb = limits.get("max_climb") or limits["max_speed"]
    w = max(int(float(lift.max()) / max(climb, 1e-9) / h), 2)
    smooth = gaussian_filter1d(maximum_filter1d(lift, 4 * w + 1, mode="nearest"), w,
                               mode="nearest")
    k = nom.shape[0]
    x = np.clip(np.minimum(np.arange(k), k - 1 - np.arange(k)) / max(2 * w, 1), 0.0, 1.0)
    out = nom.copy()
    out[:, 2] += smooth * x * x * (3 - 2 * x)
    if "upper" in limits and limits["upper"] is not None:
        out[:, 2] = np.minimum(out[:, 2], np.asarray(limits["upper"])[2])
    return out


def _moving(grid: _Grid, hits: list[int], bad: Array, tol: float = 0.05) -> bool:
    """Whether any of the placed tracks ``hits`` moves (by more than ``tol``) over the
    conflicting instants ``bad``."""
    idx = np.nonzero(bad)[0]
    for j in hits:
        q = grid.span(j, int(idx[0]), int(idx[-1]) + 1)
        if float(np.ptp(q, axis=0).max()) > tol:
            return True
    return False


def _delay_steps(step: int, last: int) -> list[int]:
    """Delays tried, in grid steps: every ``step`` for the first 40, then ever coarser."""
    out, s, k = [], 0, step
    while s <= last:
        out.append(s)
        if len(out) % 40 == 0:
            k *= 2
        s += k
    return out


def _vel(track: Track, t: float, side: int) -> Array:
    """Velocity in units/s at ``t`` by a one-sided difference (``side`` +1: after ``t``,
    -1: before), so a step in acceleration at ``t`` (a take-off) is not averaged."""
    e = 1e-4 * side
    return (track.position(t + e) - track.position(t)) / e


def _acc(track: Track, t: float, side: int) -> Array:
    e = 1e-3 * side
    return (track.position(t + 2 * e) - 2 * track.position(t + e) + track.position(t)) / (e * e)
