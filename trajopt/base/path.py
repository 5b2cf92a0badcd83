"""Paths: free waypoints between two fixed endpoints, smoothed by a cubic B-spline (Eqs. 4, 8-10).

A :class:`Path` is the start ``S``, the end ``E`` and ``n`` free points ``T1..Tn`` plus the kind
of spline basis (:mod:`trajopt.base.spline`). Every method - PSO, CasADi NLP, SCP - and every
report measures length with the same function, :func:`polyline_length` (Eq. 4), on samples
of the same spline, so comparisons are like for like.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError
from .spline import SplineBasis, SplineKind, basis

__all__ = ["Path", "polyline_length", "export_samples", "DENSE_SPACING", "DENSE_MIN_POINTS",
           "EXPORT_MIN_POINTS", "EXPORT_MAX_POINTS"]

Array = NDArray[np.float64]

#: Default spacing of :meth:`Path.dense` samples (length units) and their minimum count.
DENSE_SPACING = 0.2
DENSE_MIN_POINTS = 1000
#: Bounds on the samples a leg exports to mission.json (:func:`export_samples`).
EXPORT_MIN_POINTS = 200
EXPORT_MAX_POINTS = 50_000
_FINE = 4001  # parameter samples used to invert s(t) before resampling at uniform arc length


@lru_cache(maxsize=128)
def _length_rule(b: SplineBasis) -> tuple[Array, Array]:
    """Quadrature for the arc length of any curve on basis ``b``: the derivative basis at the
    Gauss-Legendre nodes ``(N, m)`` and the weights ``(N,)`` (cached per basis)."""
    knots = np.unique(b._spline.t)
    knots = knots[(knots >= 0.0) & (knots <= 1.0)]
    edges = np.unique(np.concatenate(
        [np.linspace(lo, hi, 65) for lo, hi in zip(knots[:-1], knots[1:])]))
    x, wq = np.polynomial.legendre.leggauss(5)
    lo, hi = edges[:-1, None], edges[1:, None]
    t = (0.5 * (hi - lo) * x + 0.5 * (lo + hi)).ravel()
    w = ((0.5 * (hi - lo)) * wq).ravel()
    d = b.derivative_at(t)
    d.setflags(write=False)
    w.setflags(write=False)
    return d, w


def polyline_length(samples: ArrayLike) -> Array:
    """Eq. 4: ``sum_i |p_{i+1} - p_i|`` over axis -2 of ``samples (..., S, 3)`` -> ``(...)``."""
    p = np.asarray(samples, float)
    d = np.diff(p, axis=-2)
    return np.sqrt((d * d).sum(axis=-1)).sum(axis=-1)


def export_samples(path: Path, spacing: float) -> Array:
    """A leg's samples for ``mission.json`` at most ``spacing`` apart (the terrain's
    ``sample_spacing``: a quarter grid cell on a heightmap), but never fewer than
    :data:`EXPORT_MIN_POINTS` nor more than :data:`EXPORT_MAX_POINTS`."""
    n = int(math.ceil(path.length / spacing)) + 1 if path.length > 0 else 2
    n = min(max(n, EXPORT_MIN_POINTS), EXPORT_MAX_POINTS)
    return path.dense(path.length / (n - 1) if path.length > 0 else 1.0, n)


@dataclass(frozen=True, eq=False)
class Path:
    """A smoothed leg: ``start (3,)``, free ``waypoints (n, 3)``, ``end (3,)`` and a basis kind.

    ``kind="interp"`` passes through every point (the paper's PSO paths); ``kind="bspline"``
    treats the waypoints as control points (the refiners). See :mod:`trajopt.base.spline`.
    """

    start: Array
    end: Array
    waypoints: Array
    kind: SplineKind = "interp"

    def __post_init__(self) -> None:
        s = np.asarray(self.start, float).reshape(3).copy()
        e = np.asarray(self.end, float).reshape(3).copy()
        w = np.asarray(self.waypoints, float).reshape(-1, 3).copy()
        for a in (s, e, w):
            a.setflags(write=False)
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "end", e)
        object.__setattr__(self, "waypoints", w)

    # -- construction -----------------------------------------------------------------------
    @classmethod
    def straight(
        cls, start: ArrayLike, end: ArrayLike, n: int = 3, kind: SplineKind = "interp"
    ) -> Path:
        """The straight segment start -> end with ``n`` evenly spaced free points."""
        s, e = np.asarray(start, float), np.asarray(end, float)
        t = np.linspace(0.0, 1.0, n + 2)[1:-1, None]
        return cls(s, e, s + t * (e - s), kind)

    @classmethod
    def fit(
        cls,
        samples: ArrayLike,
        n: int,
        kind: SplineKind = "bspline",
        start: ArrayLike | None = None,
        end: ArrayLike | None = None,
    ) -> Path:
        """Least-squares fit of an ``n``-waypoint path to ``samples (K, 3)`` of another curve.

        The samples are taken at uniform arc length; the endpoints are kept exactly
        (``samples[0]`` and ``samples[-1]`` unless given).
        """
        q = np.asarray(samples, float)
        s = q[0] if start is None else np.asarray(start, float)
        e = q[-1] if end is None else np.asarray(end, float)
        seg = np.sqrt((np.diff(q, axis=0) ** 2).sum(axis=1))
        cum = np.concatenate([[0.0], np.cumsum(seg)])
        t = cum / cum[-1] if cum[-1] > 0 else np.linspace(0.0, 1.0, len(q))
        b = basis(n + 2, kind).at(t)
        rhs = q - np.outer(b[:, 0], s) - np.outer(b[:, -1], e)
        w, *_ = np.linalg.lstsq(b[:, 1:-1], rhs, rcond=None)
        return cls(s, e, w, kind)

    def with_waypoints(self, waypoints: ArrayLike) -> Path:
        return Path(self.start, self.end, waypoints, self.kind)

    # -- geometry ---------------------------------------------------------------------------
    @property
    def n_waypoints(self) -> int:
        return int(self.waypoints.shape[0])

    @cached_property
    def points(self) -> Array:
        """``{S, T1..Tn, E}`` stacked: ``(n + 2, 3)`` (read-only)."""
        p = np.vstack([self.start, self.waypoints, self.end])
        p.setflags(write=False)
        return p

    @property
    def basis(self) -> SplineBasis:
        return basis(self.n_waypoints + 2, self.kind)

    def at(self, t: ArrayLike) -> Array:
        """Points of the smoothed path at parameters ``t`` in [0, 1]: ``(len(t), 3)``."""
        return self.basis.at(t) @ self.points

    def sample(self, n: int) -> Array:
        """``n`` samples at uniform parameter: ``(n, 3)`` (the optimisers' view)."""
        return self.basis.matrix(n) @ self.points

    def _fine(self) -> tuple[Array, Array]:
        t = np.linspace(0.0, 1.0, _FINE)
        p = self.basis.matrix(_FINE) @ self.points
        d = np.diff(p, axis=0).T  # whole columns: (x^2 + y^2) + z^2 in the order of .sum(axis=1)
        seg = np.sqrt((d[0] * d[0] + d[1] * d[1]) + d[2] * d[2])
        return t, np.concatenate([[0.0], np.cumsum(seg)])

    @cached_property
    def length(self) -> float:
        """Arc length of the smoothed path: the integral of the speed |r'(t)| (Eq. 4 in the
        limit of dense points), by 5-point Gauss-Legendre on 64 pieces of each knot span."""
        d, w = _length_rule(self.basis)
        speed = np.sqrt(((d @ self.points) ** 2).sum(axis=1))
        return float(speed @ w)

    def dense(self, spacing: float = DENSE_SPACING, min_points: int = DENSE_MIN_POINTS) -> Array:
        """Samples at (nearly) uniform arc length, at most ~``spacing`` apart: ``(K, 3)``.

        ``K = max(min_points, ceil(length / spacing) + 1)``; these are what ``mission.json``
        exports and what the independent feasibility check reads.
        """
        return self.at(self.dense_params(spacing, min_points))

    def dense_params(self, spacing: float = DENSE_SPACING,
                     min_points: int = DENSE_MIN_POINTS, max_points: int | None = None) -> Array:
        """The parameters ``t (K,)`` of :meth:`dense` (increasing, from 0 to 1); ``max_points``
        caps ``K``."""
        if spacing <= 0 or not math.isfinite(spacing):
            raise InputError(f"spacing: must be a positive number, got {spacing}")
        t, cum = self._fine()
        total = cum[-1]
        k = max(int(min_points), int(math.ceil(total / spacing)) + 1, 2)
        if max_points is not None:
            k = min(k, max(int(max_points), 2))
        if total <= 0:
            return np.linspace(0.0, 1.0, k)
        # invert s(t) piecewise-linearly; strictly increasing cum is needed by np.interp
        keep = np.concatenate([[True], np.diff(cum) > 0])
        tt = np.interp(np.linspace(0.0, total, k), cum[keep], t[keep])
        tt[0], tt[-1] = 0.0, 1.0
        return tt

    def spans_inside(self, lower: Array, upper: Array, tol: float = 0.0) -> tuple[Array, Array]:
        """Whether each knot span of the curve provably lies in the box ``lower..upper``:
        ``(knots (J + 1,), inside (J,))``. A B-spline piece lies in the convex hull of the
        ``k + 1`` control points acting on its span, so the span is inside when they are."""
        spl = self.basis._spline
        T, k = np.asarray(spl.t, float), int(spl.k)
        ctrl = np.asarray(spl.c, float) @ self.points
        n = ctrl.shape[0]
        ok = np.all((ctrl >= np.asarray(lower) - tol) & (ctrl <= np.asarray(upper) + tol), axis=1)
        # span j = k..n-1 uses control points j-k..j
        inside = np.lib.stride_tricks.sliding_window_view(ok, k + 1).all(axis=1)
        return T[k:n + 1].copy(), inside

    def speed_bounds(self) -> tuple[Array, Array]:
        """Upper bounds of the speed ``|dr/dt|`` per knot span: ``(knots (J + 1,), bound (J,))``.

        The derivative of a B-spline is a B-spline of one degree less whose control points
        are ``k (c_{i+1} - c_i) / (t_{i+k+1} - t_{i+1})``; on each knot span the curve's
        derivative lies in the convex hull of the ``k`` of them that act there, so the
        largest of their norms bounds the speed (used to bound arc length between samples).
        """
        spl = self.basis._spline
        T, k = np.asarray(spl.t, float), int(spl.k)
        ctrl = np.asarray(spl.c, float) @ self.points  # (n_coef, 3)
        n = ctrl.shape[0]
        den = T[k + 1:n + k] - T[1:n]
        with np.errstate(divide="ignore", invalid="ignore"):
            d = k * np.diff(ctrl, axis=0) / den[:, None]
        dn = np.where(den > 0, np.linalg.norm(np.nan_to_num(d, nan=0.0, posinf=0.0), axis=1),
                      0.0)
        if not np.all(np.isfinite(ctrl)):
            dn = np.full_like(dn, np.inf)
        # span [T[j], T[j+1]) for j = k..n-1 uses derivative control points j-k..j-1
        bound = np.lib.stride_tricks.sliding_window_view(dn, k).max(axis=1)
        return T[k:n + 1].copy(), bound

    def turn_angles(self, n: int = 400) -> Array:
        """Turning angle (rad) between successive chords of ``n`` samples: ``(n - 2,)``."""
        d = np.diff(self.sample(n), axis=0)
        norms = np.linalg.norm(d, axis=1)
        a, b, na, nb = d[:-1], d[1:], norms[:-1], norms[1:]
        ok = (na > 1e-12) & (nb > 1e-12)
        cos = np.ones_like(na)
        cos[ok] = (a[ok] * b[ok]).sum(axis=1) / (na[ok] * nb[ok])
        return np.arccos(np.clip(cos, -1.0, 1.0))

    def max_curvature(self, n: int = 2001) -> float:
        """Largest curvature ``|r' x r''| / |r'|^3`` over ``n`` parameter samples (1/units)."""
        t = np.linspace(0.0, 1.0, n)
        d1 = self.basis.derivative_at(t, 1) @ self.points
        d2 = self.basis.derivative_at(t, 2) @ self.points
        speed = np.linalg.norm(d1, axis=1)
        cross = np.linalg.norm(np.cross(d1, d2), axis=1)
        ok = speed > 1e-9
        return float((cross[ok] / speed[ok] ** 3).max()) if ok.any() else 0.0

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "start": self.start.tolist(),
            "end": self.end.tolist(),
            "waypoints": self.waypoints.tolist(),
            "kind": self.kind,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Path:
        return cls(
            np.asarray(d["start"]),
            np.asarray(d["end"]),
            np.asarray(d["waypoints"]).reshape(-1, 3),
            d.get("kind", "interp"),
        )
