"""Cubic B-spline smoothing of {S, T1..Tn, E} as a fixed linear basis (Eqs. 8-10).

Eqs. 8-10 write a smoothed path as ``X(t) = sum_i X_i F_{i,k}(t)`` (likewise Y, Z): a linear
combination of the points with B-spline basis functions. For fixed parameter values the
map from the ``m = n + 2`` points (start, n free points, end) to samples is therefore a
fixed matrix ``B`` of shape ``(S, m)``: ``samples = B @ points``. Building ``B`` once lets a
whole PSO swarm ``(P, m, 3)`` be smoothed in one ``matmul``, CasADi differentiate it exactly,
and the SCP linearise nothing but the terrain.

Two kinds of basis, both built with ``scipy.interpolate``:

``"interp"``  (the paper's "cubic B-spline interpolation") the cubic spline that passes
              *through* S, T1..Tn, E at uniform parameters ``t_i = i / (n + 1)``, with
              not-a-knot ends (``make_interp_spline``). Fewer than 4 points lower the degree.
``"bspline"`` a clamped uniform cubic B-spline whose m coefficients are *control points*
              (Eqs. 8-10 read literally); it passes through S and E only and lies in the
              convex hull of its control points. Used by the refiners with 8-30 points.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .errors import InputError

__all__ = ["SplineKind", "SplineBasis", "basis"]

Array = NDArray[np.float64]
SplineKind = Literal["interp", "bspline"]


@dataclass(frozen=True, eq=False)
class SplineBasis:
    """The cubic spline map from ``m`` points to a curve on t in [0, 1] (Eqs. 8-10).

    ``spline(t)`` gives the basis values ``(len(t), m)``; ``matrix(S)`` the cached matrix at
    ``S`` uniform parameters. Points are ``(..., m, 3)`` including both endpoints.
    """

    n_points: int
    kind: SplineKind = "interp"
    _spline: Any = field(init=False, repr=False)  # scipy.interpolate.BSpline

    def __post_init__(self) -> None:
        from scipy.interpolate import BSpline, make_interp_spline  # loaded on first use

        m = int(self.n_points)
        if m < 2:
            raise InputError(f"spline: need at least 2 points (start and end), got {m}")
        if self.kind == "interp":
            k = min(3, m - 1)
            t_nodes = np.linspace(0.0, 1.0, m)
            spl = make_interp_spline(t_nodes, np.eye(m), k=k)
        elif self.kind == "bspline":
            k = min(3, m - 1)
            inner = np.linspace(0.0, 1.0, m - k + 1)
            knots = np.concatenate([np.zeros(k), inner, np.ones(k)])
            spl = BSpline(knots, np.eye(m), k, extrapolate=False)
        else:
            raise InputError(f"spline.kind: unknown kind {self.kind!r} (use 'interp' or 'bspline')")
        object.__setattr__(self, "n_points", m)
        object.__setattr__(self, "_spline", spl)

    @property
    def degree(self) -> int:
        return int(self._spline.k)

    def at(self, t: ArrayLike) -> Array:
        """Basis values at parameters ``t`` (clipped to [0, 1]): shape ``(len(t), m)``."""
        t = np.clip(np.asarray(t, float).ravel(), 0.0, 1.0)
        b = np.asarray(self._spline(t))
        return np.nan_to_num(b, nan=0.0) if self.kind == "bspline" else b

    def derivative_at(self, t: ArrayLike, nu: int = 1) -> Array:
        """``nu``-th derivative of the basis in t: shape ``(len(t), m)``."""
        t = np.clip(np.asarray(t, float).ravel(), 0.0, 1.0)
        return np.nan_to_num(np.asarray(self._spline(t, nu=nu)), nan=0.0)

    def matrix(self, n_samples: int) -> Array:
        """The (read-only, cached) basis at ``n_samples`` uniform parameters: ``(S, m)``."""
        return _uniform_matrix(self, int(n_samples))

    def nodes(self) -> Array:
        """Parameters at which an ``interp`` spline passes through its points: ``(m,)``."""
        return np.linspace(0.0, 1.0, self.n_points)


@lru_cache(maxsize=128)
def basis(n_points: int, kind: SplineKind = "interp") -> SplineBasis:
    """A shared (cached) basis for ``n_points`` points of the given kind."""
    return SplineBasis(n_points, kind)


@lru_cache(maxsize=256)
def _uniform_matrix(b: SplineBasis, n_samples: int) -> Array:
    if n_samples < 2:
        raise InputError(f"spline: need at least 2 samples, got {n_samples}")
    m = b.at(np.linspace(0.0, 1.0, n_samples))
    m.setflags(write=False)
    return m
