"""The locator's visiting order: the fires in file order (the paper's), or the shortest open path.

Fig. 6 of the paper flies start -> F1 -> ... -> Fn in the order the fires are listed. With
``how="shortest"`` the order is the open travelling-salesman path from the start over all
fires that minimises the **total planned flight length** (the sum of the refined legs'
arc lengths, Eq. 4), not straight-line distances: every directed leg start -> Fi and
Fi -> Fj is planned by the mission's own leg planner (:func:`swarm.planning.legs.plan_one_leg`,
PSO + refinement, judged by the dense check), n^2 legs for n fires, in parallel (joblib, or
a dask scheduler). A leg that cannot be made clear costs ``inf`` (a route through it is never
chosen while another exists).

The path problem is solved exactly by Held-Karp dynamic programming (:func:`held_karp`,
O(2^n n^2)) up to :data:`EXACT_MAX` fires, and beyond that by LKH-3 through ``elkai``
(:func:`lkh`; the open path as an asymmetric tour whose returns to the start cost 0), whose
answer is then improved by 2-opt/or-opt moves on the true (asymmetric) costs and never
accepted longer than the given order. What is optimised is length; time to cover every
fire is reported beside it (docs/swarm.md), not optimised.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.errors import InputError

from ..runtime.parallel import Call, map_batches, n_workers
from ..scenarios.scenario import Scenario

__all__ = ["ORDERS", "EXACT_MAX", "LegMatrix", "Order", "OrderError", "brute_force",
           "held_karp", "leg_matrix", "lkh", "path_length", "plan_order", "shortest_path"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Values of ``plan_mission(order=...)`` and ``fireswarm mission --order``.
ORDERS = ("given", "shortest")
#: Largest number of fires solved exactly (Held-Karp: 2^12 x 12^2 ~ 600k steps).
EXACT_MAX = 12


class OrderError(InputError):
    """Bad input to the order solvers; the one-line message names the argument and value."""


# --------------------------------------------------------------------------------------------
# the open path problem on a cost matrix (node 0 = the start, nodes 1..n = the fires)


def _matrix(d: ArrayLike) -> Array:
    c = np.asarray(d, float)
    if c.ndim != 2 or c.shape[0] != c.shape[1] or c.shape[0] < 1:
        raise OrderError(f"costs: need a square (n+1, n+1) matrix, got shape {c.shape}")
    off = ~np.eye(c.shape[0], dtype=bool)
    if np.any(np.isnan(c[off])) or np.any(c[off] < 0):
        raise OrderError("costs: off-diagonal values must be >= 0 (inf: no leg), got NaN or "
                         "a negative value")
    return c


def path_length(d: ArrayLike, order: Sequence[int]) -> float:
    """Cost of the open path ``0 -> order[0] -> order[1] -> ...`` on matrix ``d``."""
    c = np.asarray(d, float)
    nodes = [0, *order]
    return float(sum(c[a, b] for a, b in zip(nodes[:-1], nodes[1:])))


def held_karp(d: ArrayLike) -> tuple[tuple[int, ...], float]:
    """Exact shortest open path from node 0 through all other nodes (Held-Karp DP).

    ``d (n+1, n+1)`` directed costs (``inf`` = no leg). Returns ``(order, cost)``: the
    fires' node indices (1..n) in visiting order. ``C[S, j]`` = cheapest path from 0 over
    the set ``S`` ending at ``j``; vectorised over ``j`` for each subset.
    """
    c = _matrix(d)
    n = c.shape[0] - 1
    if n == 0:
        return (), 0.0
    if n > 20:
        raise OrderError(f"held_karp: {n} fires is too many for the exact DP (at most 20)")
    full = 1 << n
    cost = np.full((full, n), np.inf)
    parent = np.full((full, n), -1, dtype=np.int64)
    w = c[1:, 1:]  # fire -> fire
    for j in range(n):
        cost[1 << j, j] = c[0, j + 1]
    bits = np.arange(n)
    for s in range(1, full):
        members = (s >> bits) & 1 == 1
        if members.sum() < 2:
            continue
        for j in np.nonzero(members)[0]:
            prev = s & ~(1 << j)
            cand = cost[prev] + w[:, j]
            cand[~((prev >> bits) & 1 == 1)] = np.inf
            k = int(np.argmin(cand))
            cost[s, j] = cand[k]
            parent[s, j] = k
    last = int(np.argmin(cost[full - 1]))
    best = float(cost[full - 1, last])
    order = []
    s, j = full - 1, last
    while j >= 0:
        order.append(j + 1)
        s, j = s & ~(1 << j), int(parent[s, j])
    return tuple(reversed(order)), best


def brute_force(d: ArrayLike) -> tuple[tuple[int, ...], float]:
    """The shortest open path by trying every permutation (for tests; n <= 9)."""
    c = _matrix(d)
    n = c.shape[0] - 1
    if n > 9:
        raise OrderError(f"brute_force: {n} fires means {math.factorial(n)} permutations")
    best, arg = math.inf, tuple(range(1, n + 1))
    for p in itertools.permutations(range(1, n + 1)):
        v = path_length(c, p)
        if v < best:
            best, arg = v, p
    return arg, best


def _improve(c: Array, order: list[int]) -> list[int]:
    """Local search on the true directed costs: segment reversal (2-opt) and moving one fire
    (or-opt), first improvement, until no move helps."""
    best = path_length(c, order)
    improved = True
    while improved:
        improved = False
        n = len(order)
        for i in range(n - 1):
            for k in range(i + 1, n):
                cand = order[:i] + order[i:k + 1][::-1] + order[k + 1:]
                v = path_length(c, cand)
                if v < best - 1e-12:
                    order, best, improved = cand, v, True
        for i in range(n):
            for k in range(n):
                if i == k:
                    continue
                rest = order[:i] + order[i + 1:]
                cand = rest[:k] + [order[i]] + rest[k:]
                v = path_length(c, cand)
                if v < best - 1e-12:
                    order, best, improved = cand, v, True
    return order


def lkh(d: ArrayLike, runs: int = 10) -> tuple[tuple[int, ...], float]:
    """A heuristic shortest open path: LKH-3 (``elkai``) on the asymmetric tour whose returns
    to the start cost 0, then :func:`_improve`. Not proven optimal; see :func:`shortest_path`."""
    import elkai

    c = _matrix(d)
    n = c.shape[0] - 1
    if n <= 2:
        return held_karp(c)
    finite = c[np.isfinite(c)]
    big = 10.0 * (float(finite.max()) if finite.size else 1.0) * (n + 1)
    m = np.where(np.isfinite(c), c, big)
    m[:, 0] = 0.0  # the path is open: closing the tour back to the start is free
    np.fill_diagonal(m, 0.0)
    # LKH reads integer weights: scale so the largest is ~1e7 (7 significant digits)
    k = 1e7 / max(float(m.max()), 1e-300)
    mi = np.rint(m * k).astype(np.int64)
    tour = elkai.DistanceMatrix(mi.tolist()).solve_tsp(runs=int(runs))
    tour = [int(v) for v in tour]
    i0 = tour.index(0)
    seq = [v for v in tour[i0 + 1:] + tour[:i0] if v != 0]
    seq = _improve(c, seq)
    return tuple(seq), path_length(c, seq)


def shortest_path(d: ArrayLike) -> tuple[tuple[int, ...], float, str]:
    """``(order, cost, solver)``: Held-Karp (exact) up to :data:`EXACT_MAX` fires, else LKH."""
    c = _matrix(d)
    n = c.shape[0] - 1
    if n <= EXACT_MAX:
        o, v = held_karp(c)
        return o, v, "held-karp"
    o, v = lkh(c)
    return o, v, "lkh"


# --------------------------------------------------------------------------------------------
# the planned leg matrix


@dataclass(frozen=True, eq=False)
class LegMatrix:
    """Every directed leg between the start (node 0) and the fires (nodes 1..n), planned.

    ``names`` ("start", fire names...); ``legs[(i, j)]`` the :class:`swarm.planning.legs.Leg`;
    ``lengths (n+1, n+1)`` the flown path's arc length, ``inf`` on the diagonal, into the
    start, and where the flown path is not clear; ``time_s`` wall time of the planning."""

    names: tuple[str, ...]
    legs: dict[tuple[int, int], Any]
    lengths: Array
    time_s: float


def _leg_seed(seed: int, i: int, j: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), 7919, i, j])


def _plan_batch(scenario: Scenario, jobs: list[tuple[int, int]], points: list[Any],
                names: tuple[str, ...], seed: int, kw: dict[str, Any]) -> list[Any]:
    from .legs import plan_one_leg

    out = []
    for i, j in jobs:
        out.append(((i, j), plan_one_leg(scenario, names[i], points[i], names[j], points[j],
                                         seed=_leg_seed(seed, i, j), **kw)))
    return out


def leg_matrix(scenario: Scenario, seed: int = 0, *, n_jobs: int = -1,
               dask: str | None = None, **plan_kw: Any) -> LegMatrix:
    """Plan all n^2 directed legs (start -> Fi, Fi -> Fj) with
    :func:`swarm.planning.legs.plan_one_leg` (``plan_kw``: ``preset``, ``refine``, ...), split
    into one batch per worker (``n_jobs``; each builds its refiner once) on joblib, or on
    the dask.distributed scheduler at address ``dask`` (:func:`swarm.runtime.parallel.map_batches`).
    Leg (i, j) draws its own random stream from ``seed``, so the matrix does not depend on
    the number of workers."""
    from .legs import flown_clear  # the one flown-path rule (swarm.planning.legs.flown)

    t0 = time.perf_counter()
    seq = scenario.waypoints_sequence()
    names = tuple(n for n, _ in seq)
    points = [p for _, p in seq]
    n = len(seq) - 1
    jobs = [(i, j) for i in range(n + 1) for j in range(1, n + 1) if i != j]
    # one batch per worker, so each worker builds its refiner once
    k = max(1, min(n_workers(n_jobs), len(jobs)))
    chunks = [jobs[i::k] for i in range(k)]
    results = map_batches(Call(_plan_batch, scenario, points, names, seed, plan_kw), chunks,
                          n_jobs, dask)
    legs = dict(results)
    d = np.full((n + 1, n + 1), np.inf)
    for (i, j), leg in legs.items():
        if flown_clear(leg):
            d[i, j] = leg.best_path.length
    return LegMatrix(names, legs, d, time.perf_counter() - t0)


@dataclass(frozen=True)
class Order:
    """The locator's visiting order: ``how`` ("given" or "shortest"), the fire ``names`` in
    order, ``length`` (total planned length), ``given_length`` (the file order on the same
    legs), ``saving`` = given - length, ``solver`` ("file", "held-karp", "lkh"),
    ``optimal`` (proven: exact solver), ``lengths`` the leg matrix (empty for given)."""

    how: str
    names: tuple[str, ...]
    length: float = math.nan
    given_length: float = math.nan
    solver: str = "file"
    optimal: bool = False
    time_s: float = 0.0
    lengths: tuple[tuple[float, ...], ...] = field(default=())

    @property
    def saving(self) -> float:
        return self.given_length - self.length

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"how": self.how, "names": list(self.names), "solver": self.solver}
        if self.how != "given":
            d.update({"length": self.length, "given_length": self.given_length,
                      "saving": self.saving, "optimal": self.optimal, "time_s": self.time_s,
                      "objective": "total planned leg length (scenario units)",
                      "lengths": [[v if math.isfinite(v) else None for v in row]
                                  for row in self.lengths]})
        return d


def plan_order(scenario: Scenario, how: str = "given", seed: int = 0, *,
               n_jobs: int = -1, dask: str | None = None, **plan_kw: Any
               ) -> tuple[Order, LegMatrix | None]:
    """The visiting order ``how`` ("given" or "shortest") and, for "shortest", the planned
    :class:`LegMatrix` (whose legs the mission then flies, so lengths agree). The shortest
    order is never longer than the given one on the same matrix: if a heuristic answer
    were, the given order is kept."""
    if how not in ORDERS:
        raise OrderError(f"order: unknown order {how!r} (use given or shortest)")
    names = tuple(f.name for f in scenario.fires)
    if how == "given":
        return Order("given", names), None
    t0 = time.perf_counter()
    mat = leg_matrix(scenario, seed, n_jobs=n_jobs, dask=dask, **plan_kw)
    given = tuple(range(1, len(names) + 1))
    given_len = path_length(mat.lengths, given)
    order, length, solver = shortest_path(mat.lengths)
    if not length <= given_len:  # a heuristic (or an all-inf matrix) did no better
        order, length = given, given_len
    return Order("shortest", tuple(names[i - 1] for i in order), float(length),
                 float(given_len), solver, solver == "held-karp",
                 time.perf_counter() - t0,
                 tuple(tuple(float(v) for v in row) for row in mat.lengths)), mat
