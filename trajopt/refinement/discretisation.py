"""The fixed matrices of one refinement problem and the objective's scaling, defined once.

For ``m`` control points of a clamped uniform cubic B-spline (Eqs. 8-10) and ``K``
constraint samples: the samples' basis rows ``B (K, m)``, the side of each sample (for the
margin's endpoint), and the Hessian ``Q`` of the energy ``J(P) = sum_k P[:, k]' Q P[:, k]``
(the discrete ``(S - 1) sum_i |p_{i+1} - p_i|^2``, ``~ int |r'|^2``: same minimiser as
length, Eq. 4; see :mod:`trajopt.refinement.refiner`). :func:`objective_scale` is the one
conditioning factor both refiners multiply ``J`` by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..base.spline import basis

__all__ = ["Discretisation", "discretisation", "energy", "objective_scale", "fine_matrix",
           "deriv_matrix", "SAMPLE_LADDER"]

Array = NDArray[np.float64]

#: Ladder of constraint-sample counts K (graphs are built once per rung and cached). IPOPT's
#: time per iteration grows about linearly with K, so the rungs are at most 1.5x apart
#: (measured on 43 random legs: 15 % less CPU per leg than powers of two, same lengths).
SAMPLE_LADDER = (64, 96, 128, 160, 192, 256, 320, 384, 512, 768, 1024, 1536, 2048)


@dataclass(frozen=True, eq=False)
class Discretisation:
    """Fixed matrices of one (m control points, K constraint samples) problem.

    ``t`` constraint-sample parameters ``(K,)`` (uniform, interior: ``j / (K + 1)``);
    ``B`` their basis rows ``(K, m)``; ``side`` True where a sample's margin is measured from
    the start (``t < 1/2``), ``(K,)``; ``Q`` the objective's Hessian ``(m, m)``:
    ``J(P) = sum_k P[:, k] @ Q @ P[:, k]``.
    """

    n_points: int
    n_samples: int
    t: Array
    B: Array
    side: NDArray[np.bool_]
    Q: Array


@lru_cache(maxsize=64)
def discretisation(n_points: int, n_samples: int, objective_samples: int = 512) -> Discretisation:
    """The (cached) :class:`Discretisation` for ``n_points`` control points and K samples."""
    bas = basis(n_points, "bspline")
    t = np.arange(1, n_samples + 1) / (n_samples + 1.0)
    B = bas.at(t)
    S = int(objective_samples)
    DB = np.diff(bas.matrix(S), axis=0)
    Q = (S - 1) * (DB.T @ DB)
    for a in (t, B, Q):
        a.setflags(write=False)
    side = t < 0.5
    side.setflags(write=False)
    return Discretisation(n_points, n_samples, t, B, side, Q)


def energy(Q: Array, points: Array) -> float:
    """``J(P) = sum_k P[:, k] @ Q @ P[:, k]`` for control points ``(m, 3)``."""
    return float(np.einsum("ik,ij,jk->", points, Q, points))


def objective_scale(a: Array, b: Array, span: float) -> float:
    """The factor ``1 / |b - a|^2`` (floored at ``1e-6 span^2``) the refiners multiply ``J``
    by: it makes the scaled energy of a straight leg 1 whatever the leg's size, so the
    solvers' tolerances mean the same on every leg. Same minimiser."""
    chord2 = float(np.sum((np.asarray(b, float) - np.asarray(a, float)) ** 2))
    return 1.0 / max(chord2, 1e-6 * float(span) ** 2)


def round_up(n: int, q: int = 1024) -> int:
    return int(q * math.ceil(n / q))


@lru_cache(maxsize=6)
def fine_matrix(m: int, n: int) -> Array:
    a = basis(m, "bspline").at(np.linspace(0.0, 1.0, n))
    a.setflags(write=False)
    return a


@lru_cache(maxsize=16)
def deriv_matrix(m: int, n: int = 257) -> Array:
    a = basis(m, "bspline").derivative_at(np.linspace(0.0, 1.0, n), 1)
    a.setflags(write=False)
    return a
