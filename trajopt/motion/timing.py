"""Minimum-time speed profile along a fixed path, as a convex programme in b(s) = sdot^2.

The geometric path ``P(s)`` is fixed; only the timing ``s(t)`` is free. Writing
``b(s) = sdot^2`` and ``a(s) = sddot = b'(s) / 2`` (Verscheure, Demeulenaere, Swevers,
De Schutter & Diehl, "Time-optimal path tracking for robots: a convex optimization
approach", IEEE TAC 54(10), 2009; Lipp & Boyd, "Minimum-time speed optimisation over a fixed
path", Int. J. Control 87(6), 2014) turns velocity and acceleration into linear functions of
``(a, b)``::

    v = P'(s) sqrt(b)          a_vec = P'(s) a + P''(s) b

so every limit of :class:`trajopt.motion.vehicle.Vehicle` is convex in ``(a, b)``:

- speed        ``|P'|^2 b <= v_max^2`` (and ``>= v_min^2`` for a fixed wing),
- climb        ``P'_z^2 b <= climb^2`` where ``P'_z > 0``, descent likewise where ``P'_z < 0``,
- acceleration ``|| P'(s) a + P''(s) b || <= a_max``: one second-order cone per point; it
  bounds the tangential and the normal (centripetal, ``|v|^2 kappa``) parts together,

and the travel time ``T = int ds / sqrt(b)`` is a convex function of ``b``. The programme is
discretised on ``K`` spans of the path parameter with ``a`` continuous and piecewise linear
(``b`` piecewise quadratic, ``b_{k+1} = b_k + du (a_k + a_{k+1})``), the limits imposed at
the span nodes and midpoints, and the time by Verscheure's ``sum 2 du / (sqrt b_k + sqrt
b_{k+1})`` (second-order cones for ``c_k <= sqrt b_k`` and ``d_k >= 1 / (c_k + c_{k+1})``).
A continuous ``a`` makes ``s(t)`` C^2 and so the trajectory C^2 in position, unlike the
piecewise-constant ``a`` of the classical discretisation.

The problem is posed to Clarabel directly in its conic form (:class:`_Programme`: the
sparsity built once per ``K``, the path entering only as values; no cvxpy import or
canonicalisation per solve); ``experiments/bench_trajectory.py`` measures it
against toppra (Pham & Pham, IEEE T-RO 34(3), 2018) on the same path.

**Wind** (:class:`trajopt.motion.wind.Wind`, steady and horizontal, known along the path before the
solve). The speed limit bounds the *airspeed*: with the ground velocity ``P' sqrt(b)`` and the
wind ``w(s)`` at the point, ``|P' c - w| <= V`` for ``c = sqrt(b) >= 0`` is the quadratic
``|P'|^2 c^2 - 2 (P'.w) c + |w|^2 - V^2 <= 0``; while ``|w| < V`` its lower root is negative,
so it is exactly the upper bound ``c <= c_hi = ((P'.w) + sqrt((P'.w)^2 - |P'|^2 (|w|^2 -
V^2))) / |P'|^2`` (:func:`ground_speed_bound`; with ``|P'| = 1`` the ground speed ``w_t +
sqrt(V^2 - w_c^2)`` of a tailwind ``w_t`` and crosswind ``w_c``), i.e. ``b <= c_hi^2``, a
per-point bound like the still-air one, which it equals for ``w = 0``. A fixed wing's stall
margin ``|P' c - w| >= v_min`` keeps the upper of its two intervals, ``c >= c_hi(v_min)``
(convex and conservative). Climb, descent and acceleration are unchanged (the wind is
horizontal and steady, so the inertial acceleration is ``P' a + P'' b`` still). A wind at or
above the airspeed limit anywhere along the path makes the profile infeasible, reported in
the result. The post-solve repairs and the uniform slow-down measure the airspeed too.

Boundary conditions: a multirotor starts and ends at rest (``b = 0``; the acceleration may
step at the two ends, from and to hover). A fixed wing is airborne at both ends of a leg,
flying through at ``cruise_speed`` (take-off and landing are the autopilot's, see
docs/vehicle-and-trajectories.md).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import make_interp_spline

from ..base.errors import InputError
from ..base.result import SolverResult
from .trajectory import Trajectory
from .vehicle import Vehicle

__all__ = ["time_parametrize", "TimingResult", "TimingError", "path_spline", "SPANS",
           "PLAN_FACTOR", "ground_speed_bound"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Default number of spans of the speed-profile programme (nodes = spans + 1): SPANS for
#: legs up to SPAN_LENGTH * SPANS metres, more for longer legs (in steps of 20, at most
#: MAX_SPANS), so that a span stays about SPAN_LENGTH long.
SPANS = 60
SPAN_LENGTH = 1.5
MAX_SPANS = 240
#: Passes that move nodes to where a limit was exceeded between them (an excess below
#: ``REPAIR_ABOVE`` is removed by the uniform slow-down instead, costing at most its root).
REPAIRS = 3
REPAIR_ABOVE = 1.003
#: Clarabel's tolerances: 1e-6 is ample for a speed profile whose discretisation error is
#: ~1e-3 (measured on yan2024: the same durations to 1e-4 as at 1e-7, about 10 % fewer
#: interior-point iterations; the 1e-8 default takes more still).
#: Iterative refinement of the KKT solves off: the same iterations and durations (to 1e-5 on
#: yan2024's legs) in ~35 % less time; a solve that ends inaccurate is in the status.
CLARABEL_OPTIONS = {"tol_gap_abs": 1e-6, "tol_gap_rel": 1e-6, "tol_feas": 1e-6,
                    "iterative_refinement_enable": False}
#: The programme plans at this fraction of each limit, so the limits hold also between the
#: points where they are imposed (measured by :func:`trajopt.motion.trajectory.check_limits`).
PLAN_FACTOR = 0.998
#: Default largest time step between trajectory knots (s): mission.json's 0.5 s
#: (docs/mission-json.md).
MAX_DT = 0.5
#: Largest change of acceleration between knots, as a fraction of ``max_accel``.
KNOT_DA = 0.05

_GAUSS = np.polynomial.legendre.leggauss(10)


class TimingError(InputError):
    """Input that cannot be time-parametrised; the message names the argument and value."""


@dataclass(frozen=True)
class TimingResult(SolverResult):
    """The speed-profile programme's outcome: ``duration`` (s), ``spans``, the solver's
    ``solve_time_s`` (inside Clarabel) beside the total ``time_s``, ``length_m`` of the path,
    the speed ceiling ``speed`` (m/s; an airspeed in wind) and the boundary speeds (m/s, over
    the ground); ``wind_speed`` the largest wind speed (m/s) along the path (0: still air)."""

    duration: float = 0.0
    spans: int = 0
    solve_time_s: float = 0.0
    length_m: float = 0.0
    speed: float = 0.0
    start_speed: float = 0.0
    end_speed: float = 0.0
    wind_speed: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """Every field but the solver-internal clock (``time_s`` is the wall clock)."""
        d = super().to_dict()
        d.pop("solve_time_s")
        return d


def path_spline(samples: ArrayLike, scale: float = 1.0):
    """A C^2 cubic spline ``P(s)`` in metres through ``samples (N, 3)`` (scenario units),
    parametrised by chord length ``s`` in metres; returns ``(spline, length_m)``. Repeated
    consecutive samples are dropped."""
    q = np.asarray(samples, float).reshape(-1, 3) * float(scale)
    if len(q) == 0 or not np.all(np.isfinite(q)):
        raise TimingError("samples: need finite (N, 3) points")
    seg = np.linalg.norm(np.diff(q, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9 * max(1.0, float(seg.sum()))])
    q = q[keep]
    if len(q) < 2:
        return None, 0.0
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    spl = make_interp_spline(s, q, k=min(3, len(q) - 1))
    return spl, float(s[-1])


class _Programme:
    """The programme with ``K`` spans in Clarabel's conic form ``min q'x  s.t.  A x + s = h,
    s in Z x R+ x SOC...``, its sparsity fixed per ``K`` (built once; only values change).

    Variables ``x = [b (K+1), a (K+1), c (M), B (M), d (2K)]`` with ``M = 2K + 1``
    collocation points (nodes 2k, midpoints 2k+1), ``B`` = b at the points and ``d_j >=
    1 / (c_j + c_{j+1})`` the time of half-span j (Verscheure's discretisation, module
    docstring). Rows, in cone order:

    - zero: ``b_{k+1} - b_k - du_k (a_k + a_{k+1})``; ``B_2k - b_k``; ``B_{2k+1} - b_k - du_k
      (3 a_k + a_{k+1}) / 4``; ``b_0 - b0``; ``b_K - bK``;
    - non-negative: ``ub - B``, ``B - lb``, ``c``; per span ``b_k + du_k a_k`` (the middle
      Bernstein coefficient of the quadratic b: b >= 0 on the whole span, not only at its
      points);
    - second-order, per point: ``||P1 A + P2 B|| <= amax`` (``A`` = a at the point),
      ``||(2 c, B - 1)|| <= B + 1`` (``c^2 <= B``); per half-span ``||(2, d - y)|| <= d + y``
      with ``y = c_j + c_{j+1}`` (``d y >= 1``);

    and ``q`` puts ``du_k`` on ``d_2k`` and ``d_{2k+1}`` (``T = sum 2 du/2 / (sqrt b + sqrt
    b')``). Posed directly, without cvxpy's canonicalisation on every solve.
    """

    def __init__(self, K: int) -> None:
        self.K = K
        M = self.M = 2 * K + 1
        k = np.arange(K)
        m = np.arange(M)
        ib, ia = np.arange(K + 1), K + 1 + np.arange(K + 1)
        ic, iB = 2 * (K + 1) + m, 2 * (K + 1) + M + m
        idd = 2 * (K + 1) + 2 * M + np.arange(2 * K)
        self.n = int(idd[-1] + 1)
        self.ib, self.ia = ib, ia
        r, c, tag = [], [], []  # COO rows, columns and what each value is (see values())
        row = 0

        def put(rows, cols, what):
            r.append(np.broadcast_to(rows, np.shape(cols)).ravel())
            c.append(np.asarray(cols).ravel())
            tag.append(np.broadcast_to(what, np.shape(cols)).ravel())

        ONE, MONE, MDU1, MDU, MDU34, MDU14 = 0, 1, 2, 3, 4, 5
        # zero cone: continuity of b, B at the points, the boundary values
        put(row + k, ib[k + 1], ONE)
        put(row + k, ib[k], MONE)
        put(row + k, ia[k], MDU)
        put(row + k, ia[k + 1], MDU)
        row += K
        ev, od = 2 * np.arange(K + 1), 2 * k + 1
        put(row + ev, iB[ev], ONE)
        put(row + ev, ib, MONE)
        put(row + od, iB[od], ONE)
        put(row + od, ib[k], MONE)
        put(row + od, ia[k], MDU34)
        put(row + od, ia[k + 1], MDU14)
        row += M
        put(row, ib[0], ONE)
        put(row + 1, ib[K], ONE)
        row += 2
        self.n_zero = row
        # non-negative: ub - B, B - lb, c, and per span the middle Bernstein coefficient of
        # b, b_k + du_k a_k (b is quadratic on a span: with b_k, b_k+1 and this >= 0 it is
        # >= 0 all over the span, not only at the points)
        put(row + m, iB, ONE)
        put(row + M + m, iB, MONE)
        put(row + 2 * M + m, ic, MONE)
        put(row + 3 * M + k, ib[k], MONE)
        put(row + 3 * M + k, ia[k], MDU1)
        row += 3 * M + K
        self.n_nonneg = row - self.n_zero
        # SOC (4) per point: (amax, P1 A + P2 B); A_2k = a_k, A_2k+1 = (a_k + a_k+1) / 2
        self.r_acc = row + 4 * m  # the amax rows
        P1, P2, HALF1 = 6, 7, 8
        for j in range(3):
            rr = row + 4 * m + 1 + j
            put(rr[ev], ia, P1 + 10 * j)                  # -P1_j a_k at nodes
            put(rr[od], ia[k], HALF1 + 10 * j)            # -P1_j a_k / 2 at midpoints
            put(rr[od], ia[k + 1], HALF1 + 10 * j)
            put(rr, iB, P2 + 10 * j)                      # -P2_j B
        row += 4 * M
        # SOC (3) per point: (B + 1, B - 1, 2 c)
        self.r_sq = row + 3 * m
        put(row + 3 * m, iB, MONE)
        put(row + 3 * m + 1, iB, MONE)
        put(row + 3 * m + 2, ic, 9)  # -2
        row += 3 * M
        # SOC (3) per half-span: (d + y, d - y, 2), y = c_j + c_j+1
        h = np.arange(2 * K)
        self.r_inv = row + 3 * h
        put(row + 3 * h, idd, MONE)
        put(row + 3 * h, ic[h], MONE)
        put(row + 3 * h, ic[h + 1], MONE)
        put(row + 3 * h + 1, idd, MONE)
        put(row + 3 * h + 1, ic[h], ONE)
        put(row + 3 * h + 1, ic[h + 1], ONE)
        row += 6 * K
        self.m_rows = row
        self.rows = np.concatenate(r)
        self.cols = np.concatenate(c)
        self.tag = np.concatenate(tag)
        # the entries' positions after the COO -> CSC sort (the pattern is fixed per K)
        order = np.lexsort((self.rows, self.cols))
        self.order = order
        self.indices = self.rows[order].astype(np.int64)
        self.indptr = np.searchsorted(self.cols[order], np.arange(self.n + 1)).astype(np.int64)
        self.cones = None

    def matrix(self, du: Array, P1: Array, P2: Array):
        """``A`` (CSC) for span lengths ``du (K,)`` and derivatives ``P1, P2 (M, 3)``."""
        import scipy.sparse as sp

        K = self.K
        k = np.arange(K)
        v = np.empty(self.tag.size)
        t = self.tag
        v[t == 0] = 1.0
        v[t == 1] = -1.0
        v[t == 9] = -2.0
        # MDU entries: the b-continuity rows (row k, two per row, a_k then a_k+1)
        v[t == 2] = -du  # the Bernstein rows, one per span
        v[t == 3] = -np.concatenate([du, du])
        v[t == 4] = -0.75 * du
        v[t == 5] = -0.25 * du
        ev, od = 2 * np.arange(K + 1), 2 * k + 1
        for j in range(3):
            v[t == 6 + 10 * j] = -P1[ev, j]
            v[t == 8 + 10 * j] = -0.5 * np.concatenate([P1[od, j], P1[od, j]])
            v[t == 7 + 10 * j] = -P2[:, j]
        return sp.csc_matrix((v[self.order], self.indices, self.indptr),
                             shape=(self.m_rows, self.n))

    def solve(self, du: Array, P1: Array, P2: Array, ub: Array, lb: Array, amax: Array,
              b0: float, bK: float) -> tuple[str, Array | None, Array | None, int, float]:
        """One solve: ``(status, b, a, iterations, solve_time_s)`` in cvxpy's status words
        (``optimal``, ``optimal_inaccurate``, ``infeasible``, ..., ``solver_error``)."""
        import clarabel
        import scipy.sparse as sp

        K, M = self.K, self.M
        if self.cones is None:
            self.cones = ([clarabel.ZeroConeT(self.n_zero), clarabel.NonnegativeConeT(3 * M + K)]
                          + [clarabel.SecondOrderConeT(4)] * M
                          + [clarabel.SecondOrderConeT(3)] * (M + 2 * K))
        h = np.zeros(self.m_rows)
        h[K + M] = b0
        h[K + M + 1] = bK
        z = self.n_zero
        h[z:z + M] = ub
        h[z + M:z + 2 * M] = -lb
        h[self.r_acc] = amax
        h[self.r_sq] = 1.0
        h[self.r_sq + 1] = -1.0
        h[self.r_inv + 2] = 2.0
        q = np.zeros(self.n)
        d0 = 2 * (K + 1) + 2 * M
        q[d0:d0 + 2 * K:2] = du
        q[d0 + 1:d0 + 2 * K:2] = du
        st = clarabel.DefaultSettings()
        st.verbose = False
        for key, val in CLARABEL_OPTIONS.items():
            setattr(st, key, val)
        solver = clarabel.DefaultSolver(sp.csc_matrix((self.n, self.n)), q,
                                        self.matrix(du, P1, P2), h, self.cones, st)
        sol = solver.solve()
        status = _CLARABEL_STATUS.get(str(sol.status), "solver_error")
        x = np.asarray(sol.x, float)
        b = x[self.ib] if status in ("optimal", "optimal_inaccurate") else None
        a = x[self.ia] if b is not None else None
        return status, b, a, int(sol.iterations), float(sol.solve_time)


#: Clarabel's statuses in cvxpy's words (as cvxpy's Clarabel interface maps them).
_CLARABEL_STATUS = {
    "Solved": "optimal", "AlmostSolved": "optimal_inaccurate",
    "PrimalInfeasible": "infeasible", "AlmostPrimalInfeasible": "infeasible_inaccurate",
    "DualInfeasible": "unbounded", "AlmostDualInfeasible": "unbounded_inaccurate",
    "MaxIterations": "user_limit", "MaxTime": "user_limit",
}


@lru_cache(maxsize=16)
def _programme(K: int) -> _Programme:
    """The programme with ``K`` spans (its sparsity built once per K)."""
    return _Programme(K)


def ground_speed_bound(P1: ArrayLike, w: ArrayLike, V: float) -> Array:
    """The largest ``c >= 0`` with ``|P1 c - w| <= V``: the path speed ``sdot`` at which the
    airspeed is exactly ``V`` flying along the tangent ``P1 (..., 3)`` in the wind ``w (...,
    3)`` (any consistent units). Exact, the upper root of ``|P1|^2 c^2 - 2 (P1.w) c + |w|^2 -
    V^2``; where ``|w| >= V`` and no ``c`` meets it, 0. ``V / |P1|`` for ``w = 0``."""
    P1 = np.asarray(P1, float)
    w = np.asarray(w, float)
    n2 = np.maximum((P1 * P1).sum(axis=-1), 1e-24)
    pw = (P1 * w).sum(axis=-1)
    disc = pw * pw - n2 * ((w * w).sum(axis=-1) - V * V)
    return np.maximum((pw + np.sqrt(np.maximum(disc, 0.0))) / n2, 0.0)


def _ub(P1: Array, vmax: float, climb: float, descent: float, w: Array | None = None) -> Array:
    """Upper bounds on b (normalised) from the airspeed (ground speed in still air, ``w``
    None; else :func:`ground_speed_bound` with the normalised wind ``w``), climb and
    descent at the points."""
    n2 = np.maximum((P1 * P1).sum(axis=1), 1e-12)
    ub = vmax**2 / n2 if w is None else ground_speed_bound(P1, w, vmax) ** 2
    z2 = P1[:, 2] ** 2
    up, down = P1[:, 2] > 0, P1[:, 2] < 0
    ub[up] = np.minimum(ub[up], climb**2 / z2[up])
    ub[down] = np.minimum(ub[down], descent**2 / z2[down])
    return ub


def _span_times(bk: Array, bk1: Array, ak: Array, ak1: Array, h: Array) -> Array:
    """Exact-to-quadrature time ``int_0^h du / sqrt(b(u))`` over spans with ``b`` quadratic,
    ``b(0) = bk``, ``b'(u) = 2 (ak + (ak1 - ak) u / h)``. Substitutes ``u = h w^2`` from the end
    with the smaller ``b`` so that a zero there (rest) is integrated accurately."""
    x, w = _GAUSS
    wq = 0.5 * (x + 1.0)  # Gauss nodes on [0, 1]
    ww = 0.5 * w
    flip = bk1 < bk
    # from the small end: b(sigma) for sigma measured from that end
    b_from = np.where(flip, bk1, bk)
    slope = np.where(flip, -2.0 * ak1, 2.0 * ak)        # db/dsigma at the small end
    curv = np.where(flip, (ak1 - ak) / h, (ak1 - ak) / h)  # b'' / 2 (same either way)
    sig = h[:, None] * wq[None, :] ** 2
    bval = b_from[:, None] + slope[:, None] * sig + curv[:, None] * sig**2
    bval = np.maximum(bval, 1e-300)
    integrand = 2.0 * h[:, None] * wq[None, :] / np.sqrt(bval)
    return (integrand * ww[None, :]).sum(axis=1)


def time_parametrize(
    samples: ArrayLike,
    vehicle: Vehicle | None = None,
    scale: float = 1.0,
    speed: float | None = None,
    spans: int | None = None,
    max_dt: float = MAX_DT,
    max_step: float | None = None,
    plan_factor: float = PLAN_FACTOR,
    wind: Any = None,
    terrain: Any = None,
) -> Trajectory:
    """The minimum-time trajectory along the path through ``samples (N, 3)`` (scenario units).

    ``vehicle`` gives the limits (default :class:`Vehicle`), ``scale`` metres per unit.
    ``speed`` is the ceiling of the speed profile (default ``vehicle.cruise_speed``; at most
    ``max_speed``). The path is the C^2 cubic spline through the samples (give them dense,
    e.g. a leg's ``Path.dense()``). The returned :class:`Trajectory` has knots at most
    ``max_dt`` seconds and ``max_step`` units (default: the largest sample spacing) apart,
    and carries the programme's :class:`TimingResult` as ``solver``. A programme that
    fails (e.g. a fixed wing on a curve tighter than its limits allow) is reported there
    (``success = False``) with the most cautious profile it has, never silently.

    ``wind`` (a :class:`trajopt.motion.wind.Wind`) makes ``speed`` and ``max_speed`` airspeed
    limits, ground velocity = air velocity + wind (module text); ``terrain(x, y)`` gives the
    ground height (scenario units) under a wind profile (None: z = 0).
    """
    t0 = time.perf_counter()
    veh = Vehicle() if vehicle is None else vehicle
    if not isinstance(veh, Vehicle):
        raise TimingError("vehicle: need a trajopt.motion.vehicle.Vehicle, got "
                          f"{type(veh).__name__}")
    scale = float(scale)
    if not (math.isfinite(scale) and scale > 0):
        raise TimingError(f"scale: must be a positive number, got {scale!r}")
    vcap = veh.cruise_speed if speed is None else float(speed)
    if not (math.isfinite(vcap) and 0 < vcap <= veh.max_speed * (1 + 1e-12)):
        raise TimingError(f"speed: must be in (0, max_speed = {veh.max_speed:g}], got {speed!r}")
    if veh.fixed_wing and vcap < veh.min_speed:
        raise TimingError(f"speed: must be at least min_speed = {veh.min_speed:g}, got {vcap!r}")
    if spans is not None and (isinstance(spans, bool) or not isinstance(spans, int)
                              or spans < 4):
        raise TimingError(f"spans: need a whole number >= 4, got {spans!r}")
    q = np.asarray(samples, float)
    if q.ndim != 2 or q.shape[1] != 3 or len(q) < 1:
        raise TimingError(f"samples: need an (N, 3) array, got shape {q.shape}")
    spl, L = path_spline(q, scale)
    if spl is None:  # a point leg: nothing to fly
        res = TimingResult(True, "trivial", "zero-length path", 0, time.perf_counter() - t0,
                           0.0, 0, 0.0, 0.0, vcap, 0.0, 0.0)
        z = np.zeros((1, 3))
        return Trajectory(np.zeros(1), q[:1], z, z, scale, res)
    if max_step is None:
        max_step = float(np.linalg.norm(np.diff(q, axis=0), axis=1).max())
    step_m = max(float(max_step) * scale, 1e-9)
    air = _air(wind, terrain, scale)

    K = spans if spans is not None else \
        int(min(MAX_SPANS, max(SPANS, 20 * math.ceil(L / SPAN_LENGTH / 20))))
    # normalised units: length L, time T0 = L / vn, so b ~ 1 at the path's typical speed
    vn = _reference_speed(spl, L, veh, vcap)
    T0 = L / vn
    extra = np.zeros((0, 2))
    tight = None  # per-point factors on the limits, < 1 where a pass exceeded them
    iters = 0
    solve_s = 0.0
    un = _nodes(spl, L, K, None, veh, vcap)
    wmax = 0.0
    for attempt in range(REPAIRS + 1):
        bn, an, status, message, st, wmax = _solve(spl, L, un, veh, vcap, vn,
                                                   float(plan_factor), tight, air,
                                                   scale)
        iters += st[0]
        solve_s += st[1]
        traj = _build(spl, L, T0, vn, un, bn, an, scale, step_m, float(max_dt),
                      KNOT_DA * veh.max_accel)
        where, ratio = _excess(traj, veh, vcap, air)
        if status not in ("optimal", "optimal_inaccurate") or where.size == 0 \
                or ratio.max() <= REPAIR_ABOVE:
            break
        # a limit is exceeded between the points where it was imposed. First pass: move
        # nodes there (a cluster per span holding violations, a quarter-span wide); later
        # passes: tighten the limits at the points of those spans and their neighbours
        k = np.unique(_span_of(un, where / L))
        if attempt == 0:
            extra = np.c_[0.5 * (un[k] + un[k + 1]) * L, 0.25 * (un[k + 1] - un[k]) * L]
            un = _nodes(spl, L, K, extra, veh, vcap)
            tight = None
        else:
            if tight is None:
                tight = np.ones(2 * K + 1)
            kk = _span_of(un, where / L)
            for j in np.unique(kk):
                r = float(ratio[kk == j].max())
                lo, hi = max(0, 2 * j - 2), min(2 * K, 2 * j + 4)
                tight[lo:hi + 1] = np.minimum(tight[lo:hi + 1], tight[lo:hi + 1] / r)
        log.debug("timing: pass %d exceeds a limit at s = %s m; repairing", attempt, where)
    traj, slowed = _slow_down(traj, veh, vcap, air)
    if slowed > 0:
        message += f"; slowed down uniformly by {100 * slowed:.2f} % to meet the limits"
    ok = status in ("optimal", "optimal_inaccurate")
    res = TimingResult(
        success=bool(ok), status=status, message=message,
        iterations=iters, time_s=time.perf_counter() - t0, duration=traj.duration, spans=K,
        solve_time_s=solve_s, length_m=L, speed=vcap,
        start_speed=float(np.linalg.norm(traj.velocities[0])),
        end_speed=float(np.linalg.norm(traj.velocities[-1])), wind_speed=wmax,
    )
    return Trajectory(traj.times, traj.positions, traj.velocities, traj.accelerations, scale,
                      res)


def _air(wind: Any, terrain: Any, scale: float):
    """``air(points)``: the wind (m/s, ``(..., 3)``) at points in scenario units over the
    ground ``terrain(x, y)`` (None: z = 0); None in still air."""
    if wind is None or wind.calm:
        return None

    def air(p: Array) -> Array:
        p = np.asarray(p, float)
        ground = 0.0 if terrain is None else np.asarray(terrain(p[..., 0], p[..., 1]), float)
        return wind.velocity(p, ground, scale)

    return air


def _solve(spl: Any, L: float, un: Array, veh: Vehicle, vcap: float, vn: float, f: float,
           tight: Array | None = None, air: Any = None, scale: float = 1.0):
    """One solve of the programme on nodes ``un``: ``(b, a, status, message, (iters, s),
    wind_max)``, ``b`` in units of ``vn^2`` (the reference speed). ``tight`` (2K + 1,)
    scales the limits at each point (repairs), default 1; ``air`` (:func:`_air`) the wind
    (m/s), whose largest speed along the path is ``wind_max``."""
    K = len(un) - 1
    prog = _programme(K)
    u = np.empty(2 * K + 1)
    u[0::2] = un
    u[1::2] = 0.5 * (un[:-1] + un[1:])
    s = u * L
    P1 = spl(s, 1)                  # dP/ds (~unit) = d(P/L)/du
    P2 = spl(s, 2) * L              # L d2P/ds2 = d2(P/L)/du2
    n2 = np.maximum((P1 * P1).sum(axis=1), 1e-12)
    wn = None if air is None else air(spl(s) / scale) / vn  # normalised wind at the points
    wmax = 0.0 if wn is None else float(np.linalg.norm(wn, axis=1).max() * vn)
    ub = _ub(P1, f * vcap / vn, f * veh.max_climb_rate / vn, f * veh.max_descent_rate / vn, wn)
    if veh.fixed_wing:
        if wn is None:
            lb = (veh.min_speed / vn) ** 2 / n2
            ends = (veh.cruise_speed / vn) ** 2
            b0, bK = ends / n2[0], ends / n2[-1]
        else:  # the upper of the stall margin's two intervals; the ends at cruise airspeed
            lb = ground_speed_bound(P1, wn, veh.min_speed / vn) ** 2
            cr = ground_speed_bound(P1[[0, -1]], wn[[0, -1]], veh.cruise_speed / vn) ** 2
            b0, bK = float(cr[0]), float(cr[1])
        ub = np.maximum(ub, lb)
    else:
        lb = np.zeros_like(ub)
        b0 = bK = 0.0
    ub_prog = ub
    g = np.ones(2 * K + 1) if tight is None else np.asarray(tight, float)
    ub = np.maximum(ub * g * g, lb)
    amax = g * (f * veh.max_accel * L / vn**2)
    b0, bK = min(b0, ub[0]), min(bK, ub[-1])
    status, message, stats = "optimal", "minimum-time profile found", (0, 0.0)
    bn = an = None
    strong = None if wn is None else np.linalg.norm(wn, axis=1) >= f * vcap / vn
    if strong is not None and strong.any():  # no airspeed within the limit holds station
        j = int(np.argmax(strong))
        status = "infeasible"
        message = (f"wind {wmax:.3g} m/s exceeds the airspeed limit {f * vcap:.3g} m/s at "
                   f"s = {s[j]:.1f} m")
    else:
        try:
            status, bn, an, it, st = prog.solve(np.diff(un), P1, P2, ub_prog, lb, amax, b0,
                                                bK)
            stats = (it, st)
            if status == "solver_error":
                message = "Clarabel stopped on a numerical error"
        except Exception as e:  # a solver failure is data in the result
            status, message = "solver_error", f"{type(e).__name__}: {e}".splitlines()[0]
    if status in ("optimal", "optimal_inaccurate") and bn is not None:
        bn = np.maximum(bn, 0.0)
        bn[0], bn[-1] = b0, bK
        if status != "optimal":
            message = "solved to reduced accuracy"
    else:
        if status != "solver_error" and (strong is None or not strong.any()):
            message = (f"the speed-profile programme is {status}: the path asks more than the "
                       f"vehicle's limits allow")
        bn, an = _fallback(ub, lb, K)
        return bn, an, status, message, stats, wmax
    an = _consistent(un, bn, an)
    if not _positive(un, bn, an, veh.fixed_wing):
        # b touches zero inside the path (to the solver's tolerance): the C^2 profile would
        # take an infinite time to get there (a path turning back on itself)
        status, message = "degenerate", ("the speed profile stops inside the path (does it "
                                         "turn back on itself?)")
        bn, an = _fallback(ub, lb, K)
    return bn, an, status, message, stats, wmax


def _positive(un: Array, bn: Array, an: Array, fixed_wing: bool) -> bool:
    """Whether ``b`` (quadratic on each span, ``a`` continuous) is positive everywhere but at
    the ends of a rest-to-rest profile, where it must rise from zero (``a_0 > 0``, ``a_K <
    0``): otherwise the time to reach a zero of ``b`` is infinite, the trajectory is not."""
    if not (np.all(np.isfinite(bn)) and np.all(np.isfinite(an))):
        return False
    h = np.diff(un)
    slope = np.diff(an) / h
    inner = bn[1:-1]
    if inner.size and float(inner.min()) <= 0.0:
        return False
    if not fixed_wing and not (an[0] > 0 and an[-1] < 0):
        return False
    if fixed_wing and min(bn[0], bn[-1]) <= 0.0:
        return False
    # the vertex of each span's parabola, where it lies inside the span
    with np.errstate(divide="ignore", invalid="ignore"):
        vx = np.where(slope > 0, -an[:-1] / slope, -1.0)
    inside = (vx > 0) & (vx < h)
    low = bn[:-1][inside] - an[:-1][inside] ** 2 / slope[inside]
    return not (low.size and float(low.min()) <= 0.0)


def _ratios(v: Array, a: Array, veh: Vehicle, vcap: float, w: Array | None = None
            ) -> tuple[Array, Array]:
    """Per-sample ratios to the limits: speed-like (the ground speed over the speed the
    airspeed limit allows along the sample's own direction in the wind ``w`` (m/s; None:
    still air), climb, descent) and acceleration. A uniform slow-down by the speed ratio
    brings the airspeed within its limit (the ground speed then is at most that speed)."""
    sp = np.linalg.norm(v, axis=1)
    if w is None:
        rs = sp / vcap
    else:
        d = v / np.maximum(sp, 1e-300)[:, None]
        rs = sp / np.maximum(ground_speed_bound(d, w, vcap), 1e-300)
    rv = np.maximum.reduce([rs, v[:, 2] / veh.max_climb_rate, -v[:, 2] / veh.max_descent_rate])
    return rv, np.linalg.norm(a, axis=1) / veh.max_accel


def _excess(traj: Trajectory, veh: Vehicle, vcap: float, air: Any = None
            ) -> tuple[Array, Array]:
    """Arc lengths (m) of the knots where the trajectory exceeds a limit by more than 1e-4,
    and by how much (the factor the limit there must shrink by)."""
    w = None if air is None else air(traj.positions)
    rv, ra = _ratios(traj.velocities, traj.accelerations, veh, vcap, w)
    r = np.maximum(rv, ra)
    over = r > 1 + 1e-4
    seg = np.linalg.norm(np.diff(traj.positions, axis=0), axis=1) * traj.scale
    s = np.concatenate([[0.0], np.cumsum(seg)])
    return s[over], r[over]


def _slow_down(traj: Trajectory, veh: Vehicle, vcap: float, air: Any = None
               ) -> tuple[Trajectory, float]:
    """The last resort: stretch time by the factor that brings every limit within 1 on a
    fine resampling of the curve (speeds scale by 1/lambda, accelerations by 1/lambda^2; in
    wind the airspeed by the ground speed the limit allows along each sample's direction,
    :func:`_ratios`). Returns the trajectory and ``lambda - 1`` (0 if nothing was needed).
    The resampling takes 15 instants inside every knot interval: the quintic between two
    knots may bulge beyond both (measured: 3.0038 m/s^2 at 0.75 of a 0.28 s interval whose
    knots have 2.89 and 2.93, which four instants inside missed)."""
    if traj.duration <= 0:
        return traj, 0.0
    tk = traj.times
    t = np.concatenate([tk, (tk[:-1, None] + np.diff(tk)[:, None] * np.linspace(0, 1, 17)[1:-1]
                             ).ravel()])
    w = None if air is None else air(traj.position(t))
    rv, ra = _ratios(traj.velocity(t), traj.acceleration(t), veh, vcap, w)
    lam = max(1.0, float(rv.max()), float(np.sqrt(ra.max())))
    if lam <= 1.0 + 1e-6:
        return traj, 0.0
    if not lam < 1e3:  # no slow-down meets the limit (a wind at the airspeed limit): the
        return traj, 0.0  # failed programme says so
    lam *= 1.0 + 1e-6
    return Trajectory(traj.times * lam, traj.positions, traj.velocities / lam,
                      traj.accelerations / lam**2, traj.scale), lam - 1.0


def _speed_estimate(spl: Any, L: float, veh: Vehicle, vcap: float, n: int
                    ) -> tuple[Array, Array, Array]:
    """``(s (n + 1,), v, kappa)``: arc lengths (m) along the path, the speed each limit alone
    allows there (the ceiling, ``sqrt(a_max / kappa)`` in turns, the climb and descent
    rates, ``sqrt(2 a_max d)`` at distance d from a stop; an upper bound of the optimal
    profile's speed) and the curvature (1/m; finite: a point where the spline's derivative
    vanishes counts as a turn on the spot)."""
    s = np.linspace(0.0, L, n + 1)
    d1, d2 = spl(s, 1), spl(s, 2)
    sp1 = np.maximum(np.linalg.norm(d1, axis=1), 1e-12)
    with np.errstate(over="ignore", invalid="ignore"):
        kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / sp1**3
    kappa = np.nan_to_num(kappa, nan=1e12, posinf=1e12)
    v = np.full_like(s, vcap)
    v = np.minimum(v, np.sqrt(veh.max_accel / np.maximum(kappa, 1e-12)))
    tz = d1[:, 2] / sp1
    v = np.where(tz > 1e-9, np.minimum(v, veh.max_climb_rate / np.maximum(tz, 1e-9)), v)
    v = np.where(tz < -1e-9, np.minimum(v, veh.max_descent_rate / np.maximum(-tz, 1e-9)), v)
    if not veh.fixed_wing:
        d_end = np.minimum(s, L - s)
        v = np.minimum(v, np.sqrt(2.0 * veh.max_accel * d_end) + 1e-3 * vcap)
    return s, np.maximum(v, 1e-9 * vcap), kappa


def _reference_speed(spl: Any, L: float, veh: Vehicle, vcap: float) -> float:
    """The speed (m/s) the programme is normalised by: the mean speed of
    :func:`_speed_estimate` (its length over its time), at most the ceiling. With the
    ceiling itself, a path that allows only a small fraction of it everywhere (a tight,
    short wiggle) has ``b`` below the solver's tolerance, and the profile it returns can
    touch zero inside the path (an infinite time)."""
    s, v, _ = _speed_estimate(spl, L, veh, vcap, 2048)
    vm = 0.5 * (v[:-1] + v[1:])
    return float(min(vcap, max(L / float((np.diff(s) / vm).sum()), 1e-9 * vcap)))


def _nodes(spl: Any, L: float, K: int, extra: Array | None = None,
           veh: Vehicle | None = None, vcap: float = 1.0) -> Array:
    """Span nodes ``u_0 = 0 < ... < u_K = 1``: half of them uniform in an estimate of the
    time (:func:`_speed_estimate`), half uniform in turning angle. Transitions of the
    optimal profile (where the acceleration switches) take a span each, so spans are made
    short where they take the time, and tight turns get the points their fast-changing
    normal acceleration needs. ``extra`` rows ``(s, width)`` (m; where a previous pass
    exceeded a limit) each draw a further share."""
    veh = Vehicle() if veh is None else veh
    s, v, kappa = _speed_estimate(spl, L, veh, vcap, 32 * K)
    seg = np.diff(s)
    km = 0.5 * (kappa[:-1] + kappa[1:])
    theta = float((km * seg).sum())
    vm = 0.5 * (v[:-1] + v[1:])
    wt = 1.0 / vm
    wt = wt / float((wt * seg).sum())
    w = 0.5 * wt + (0.5 * km / theta if theta > 1e-9 else 0.5 * wt)
    if extra is not None and len(extra):
        sm = 0.5 * (s[:-1] + s[1:])
        bump = np.zeros_like(sm)
        for s0, width in np.asarray(extra).reshape(-1, 2):
            g = np.exp(-(((sm - s0) / max(width, 1e-9)) ** 2))
            mass = float((g * seg).sum())
            if mass > 0:
                bump += g / mass
        w = w + 0.25 * bump / max(len(extra), 1)
    cum = np.concatenate([[0.0], np.cumsum(w * seg)])
    un = np.interp(np.linspace(0.0, cum[-1], K + 1), cum, s) / L
    un[0], un[-1] = 0.0, 1.0
    return un


def _fallback(ub: Array, lb: Array, K: int) -> tuple[Array, Array]:
    """A constant-b profile at the smallest upper bound (clipped to the lower ones)."""
    level = float(max(min(ub.min(), 0.01), lb.max()))
    if level <= 0:  # a wind at the airspeed limit leaves no speed: creep (flagged failed)
        level = 0.01
    bn = np.full(K + 1, level)
    return bn, np.zeros(K + 1)


def _consistent(un: Array, bn: Array, an: Array) -> Array:
    """The smallest change to ``a`` that makes ``b_{k+1} = b_k + du_k (a_k + a_{k+1})`` hold
    exactly for the solver's ``b`` (it meets it to its tolerance, ~1e-8): the minimum-norm
    ``delta`` of ``A delta = r`` for the bidiagonal ``A`` (``du_k`` at ``(k, k)`` and ``(k,
    k + 1)``), ``delta = A^T y`` with the tridiagonal ``A A^T y = r`` solved in O(K)."""
    from scipy.linalg import solveh_banded

    du = np.diff(un)
    r = np.diff(bn) - du * (an[:-1] + an[1:])
    ab = np.zeros((2, du.size))
    ab[0, 1:] = du[:-1] * du[1:]  # the super-diagonal of A A^T (upper form)
    ab[1] = 2.0 * du * du
    y = solveh_banded(ab, r)
    delta = np.zeros(du.size + 1)
    delta[:-1] += du * y
    delta[1:] += du * y
    return an + delta


def _span_of(un: Array, u: Array) -> Array:
    return np.clip(np.searchsorted(un, u, side="right") - 1, 0, len(un) - 2)


def _eval_profile(uf: Array, un: Array, bn: Array, an: Array) -> tuple[Array, Array]:
    """b and a at parameters ``uf`` (b quadratic, a linear on each span of nodes ``un``)."""
    k = _span_of(un, uf)
    h = un[k + 1] - un[k]
    sig = uf - un[k]
    slope = (an[k + 1] - an[k]) / h
    af = an[k] + slope * sig
    bf = np.maximum(bn[k] + 2.0 * an[k] * sig + slope * sig**2, 0.0)
    return bf, af


def _interval_times(uf: Array, un: Array, bn: Array, an: Array) -> Array:
    """Normalised time between consecutive parameters ``uf`` (each pair inside one span)."""
    k = _span_of(un, 0.5 * (uf[:-1] + uf[1:]))
    slope = (an[k + 1] - an[k]) / (un[k + 1] - un[k])
    s0 = uf[:-1] - un[k]
    h = np.diff(uf)
    a0 = an[k] + slope * s0
    a1 = a0 + slope * h
    b0 = np.maximum(bn[k] + 2.0 * an[k] * s0 + slope * s0**2, 0.0)
    b1 = np.maximum(b0 + 2.0 * a0 * h + slope * h**2, 0.0)
    return _span_times(b0, b1, a0, a1, h)


def _build(spl: Any, L: float, T0: float, vn: float, un: Array, bn: Array, an: Array,
           scale: float, step_m: float, max_dt: float, max_da: float) -> Trajectory:
    """Knots of the trajectory: a fine grid in u at which position, velocity and acceleration
    are evaluated exactly from P(s) and b(u); spacing <= step, time gaps <= max_dt, and the
    acceleration changing by at most ``max_da`` (m/s^2) from knot to knot, so that the
    quintic between the knots follows the exact curve (refined by bisection)."""
    per = np.maximum(1, np.ceil(np.diff(un) * L / step_m).astype(int))
    at = np.repeat(np.arange(per.size), per)  # per[k] points evenly on span k (vectorised)
    frac = (np.arange(at.size) - np.repeat(np.cumsum(per) - per, per)) / per[at]
    uf = np.concatenate([un[at] + frac * np.diff(un)[at], [1.0]])

    def states(uf: Array):
        bf, af = _eval_profile(uf, un, bn, an)
        s = uf * L
        sdot = vn * np.sqrt(bf)                    # ds/dt (m/s)
        sddot = vn**2 / L * af                     # d2s/dt2 (m/s^2)
        d1 = spl(s, 1)
        vel = d1 * sdot[:, None]
        acc = d1 * sddot[:, None] + spl(s, 2) * (sdot**2)[:, None]
        return s, vel, acc

    for _ in range(40):
        dt = _interval_times(uf, un, bn, an) * T0
        s, vel, acc = states(uf)
        da = np.linalg.norm(np.diff(acc, axis=0), axis=1)
        # the exact acceleration at the interval midpoints against the knots' mean: where
        # the curve bends between two knots, the knots are too far apart
        _, _, acc_m = states(0.5 * (uf[:-1] + uf[1:]))
        dev = np.linalg.norm(acc_m - 0.5 * (acc[:-1] + acc[1:]), axis=1)
        n_t = np.ceil(dt / max_dt)
        n_a = np.maximum(np.ceil(da / max_da), np.where(dev > 0.1 * max_da, 2, 1))
        # (capped: a profile that passed _positive has finite times; the cap only keeps a
        # bad one from asking for an array of absurd size)
        n = np.nan_to_num(np.maximum(n_t, np.minimum(n_a, 8)), nan=1.0, posinf=64.0)
        n = np.clip(n, 1, 64).astype(int)
        n[np.diff(uf) < 1e-9] = 1
        bad = np.flatnonzero(n > 1)
        if bad.size == 0 or len(uf) > 200_000:
            break
        # n[i] - 1 points evenly inside each interval i of ``bad`` (vectorised)
        reps = n[bad] - 1
        at = np.repeat(bad, reps)
        frac = (np.arange(at.size) - np.repeat(np.cumsum(reps) - reps, reps) + 1) \
            / np.repeat(n[bad], reps)
        uf = np.unique(np.concatenate([uf, uf[at] + frac * (uf[at + 1] - uf[at])]))
    else:
        log.warning("timing: knot refinement stopped before meeting its spacing rules")
    t = np.concatenate([[0.0], np.cumsum(dt)])
    P = spl(s)
    keep = np.concatenate([[True], np.diff(t) > 1e-12])
    return Trajectory(t[keep], P[keep] / scale, vel[keep], acc[keep], scale)


def _sphere_directions(n: int) -> Array:
    """``n`` unit vectors spread evenly over the sphere (Fibonacci lattice): ``(n, 3)``."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = np.pi * (1.0 + 5**0.5) * i
    return np.c_[r * np.cos(phi), r * np.sin(phi), z]


def toppra_reference(
    samples: ArrayLike, vehicle: Vehicle | None = None, scale: float = 1.0,
    speed: float | None = None, gridpoints: int = 1000, directions: int = 400,
) -> dict[str, Any]:
    """The same minimum-time problem solved by toppra (Pham & Pham 2018), for cross-checks.

    Same path (:func:`path_spline` of the samples), same limits: speed and acceleration
    norms as toppra second-order constraints (the ball ``|a| <= a_max`` as the polytope of
    ``directions`` tangent planes, an outer approximation within ``1 / cos`` of its covering
    angle, about 0.1 % for 400), climb and descent as joint-velocity bounds; ``gridpoints``
    uniform stations. Returns ``{"duration", "time_s", "gridpoints", "sd"}``. Needs the
    ``toppra`` package (the ``test`` extra). Fixed-wing boundary speeds follow
    :func:`time_parametrize`.
    """
    try:
        import toppra as ta
        import toppra.algorithm as algo
        import toppra.constraint as constraint
    except ImportError as e:  # pragma: no cover - the test extra installs it
        raise ImportError("toppra_reference needs toppra (pip install toppra)") from e
    veh = Vehicle() if vehicle is None else vehicle
    vcap = veh.cruise_speed if speed is None else float(speed)
    spl, L = path_spline(samples, scale)
    if spl is None:
        return {"duration": 0.0, "time_s": 0.0, "gridpoints": 0, "sd": []}

    class _Path(ta.interpolator.AbstractGeometricPath):
        def __call__(self, s, order=0):
            return spl(s, order)

        @property
        def dof(self):
            return 3

        @property
        def path_interval(self):
            return np.array([0.0, L])

    D = _sphere_directions(int(directions))
    F = np.zeros((len(D) + 1, 4))
    F[:-1, :3] = D
    F[-1, 3] = 1.0
    g = np.r_[np.full(len(D), veh.max_accel), vcap**2]

    def inv_dyn(q, qd, qdd):
        return np.r_[qdd, qd @ qd]

    acc = constraint.SecondOrderConstraint(inv_dyn, lambda q: F, lambda q: g, dof=3,
                                           discretization_scheme=1)
    big = 1e6
    vel = constraint.JointVelocityConstraint(
        np.array([[-big, big], [-big, big], [-veh.max_descent_rate, veh.max_climb_rate]]))
    grid = np.linspace(0.0, L, int(gridpoints) + 1)
    t0 = time.perf_counter()
    inst = algo.TOPPRA([vel, acc], _Path(), gridpoints=grid, parametrizer="ParametrizeConstAccel")
    sd0 = sd1 = 0.0
    if veh.fixed_wing:
        sd0 = sd1 = veh.cruise_speed / float(np.linalg.norm(spl(0.0, 1)))
    sdd, sd, _ = inst.compute_parameterization(sd0, sd1)
    el = time.perf_counter() - t0
    if sd is None:
        return {"duration": float("nan"), "time_s": el, "gridpoints": len(grid), "sd": []}
    sd = np.asarray(sd, float)
    dur = float((2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], 1e-300)).sum())
    return {"duration": dur, "time_s": el, "gridpoints": len(grid), "sd": sd.tolist()}
