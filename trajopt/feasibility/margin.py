"""The clearance margin with its take-off and arrival ramp: one definition, numpy and CasADi forms.

A point ``p`` of a leg from ``a`` to ``b`` is clear when (Eq. 7 of Yan & Chen 2024, with a
safety margin above the terrain; see docs/model.md)::

    z >= Z(x, y) + margin(p),   margin(p) = c * min(1, min(|p - a|_h, |p - b|_h) / r(a, b))
    r(a, b) = min(ramp, LEG_FRACTION * |b - a|_h)

``|.|_h`` is the horizontal distance, ``c`` the clearance, ``ramp`` the take-off/arrival
distance (default ``max(4 c, 1)``). The margin is zero above the two endpoints (a take-off
from and a landing on the ground are allowed: the vertical column over an endpoint is its
take-off corridor), rises linearly over the first and last ``r`` of horizontal distance,
and is the full ``c`` everywhere else. Bounding ``r`` by a quarter of the leg's horizontal
chord makes the ramp model take-off and arrival only: every leg, however short, asks the
full clearance over (at least) the middle half of its horizontal extent, and the full
margin can always be met (climb, cruise at ``Z + c``, descend), since the ramp constrains
only horizontal distance. A leg whose endpoints are vertically aligned is all take-off.
(The paper's legs, 40-80 units across, keep the 2-unit ramp.)

The refiners need a smooth form. At constraint sample ``j`` they measure the distance to the
*endpoint on its side* ``e_j`` and pick one branch of the outer ``min`` per sample,
``w_j`` in {0, 1}::

    m_j = c * (w_j + (1 - w_j) * sqrt(|p_j - e_j|^2 + eps^2) / r)

Each branch is smooth and at least the exact margin (``min(u, v) <= u``): conservative,
never optimistic. The branch is re-chosen from the current path every round
(``w_j = 1`` iff ``|p_j - e_j| >= r``), see :mod:`trajopt.refinement.refiner`.

Both forms are written once, below, against a tiny operations namespace (:data:`NP` for
numpy arrays of points ``(..., 3)``, :data:`CA` for CasADi matrices ``(K, 3)``); the PSO
objective, the dense check, the start generators, the NLP graph and the SCP's CasADi
Jacobian all evaluate these same functions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..base.errors import InputError

__all__ = ["ClearanceMargin", "LEG_FRACTION", "EPS2", "NP", "CA", "default_ramp"]

#: The ramp is at most this fraction of the leg's horizontal chord |b - a|_h at each end.
LEG_FRACTION = 0.25

#: Smoothing of |p - e| at p = e in the refiners' branch form (length units squared).
EPS2 = 1e-12


def default_ramp(clearance: float) -> float:
    """Default take-off/arrival distance: ``max(4 * clearance, 1)`` (a 14 degree climb)."""
    return max(4.0 * float(clearance), 1.0)


class _Numpy:
    """Operations on numpy points ``(..., 3)`` (rows are points)."""

    @staticmethod
    def norm(v: Any) -> Any:
        v = np.asarray(v, float)
        return np.sqrt((v * v).sum(axis=-1))

    @staticmethod
    def norm_smooth(v: Any, eps2: float) -> Any:
        v = np.asarray(v, float)
        return np.sqrt((v * v).sum(axis=-1) + eps2)

    @staticmethod
    def hnorm(v: Any) -> Any:
        v = np.asarray(v, float)[..., :2]
        return np.sqrt((v * v).sum(axis=-1))

    @staticmethod
    def hnorm_smooth(v: Any, eps2: float) -> Any:
        v = np.asarray(v, float)[..., :2]
        return np.sqrt((v * v).sum(axis=-1) + eps2)

    fmin = staticmethod(np.minimum)
    fmax = staticmethod(np.maximum)

    @staticmethod
    def asarray(v: Any) -> Any:
        return np.asarray(v, float)

    @staticmethod
    def sub_point(p: Any, a: Any) -> Any:
        return np.asarray(p, float) - np.asarray(a, float)


class _Casadi:
    """Operations on CasADi matrices ``(K, 3)`` (rows are points) and 3-vectors."""

    @staticmethod
    def _rows(v: Any) -> Any:
        import casadi as ca

        return ca.sum2(v * v)

    @classmethod
    def norm(cls, v: Any) -> Any:
        import casadi as ca

        return ca.sqrt(cls._rows(v))

    @classmethod
    def norm_smooth(cls, v: Any, eps2: float) -> Any:
        import casadi as ca

        return ca.sqrt(cls._rows(v) + eps2)

    @classmethod
    def hnorm(cls, v: Any) -> Any:
        import casadi as ca

        return ca.sqrt(cls._rows(v[:, 0:2]))

    @classmethod
    def hnorm_smooth(cls, v: Any, eps2: float) -> Any:
        import casadi as ca

        return ca.sqrt(cls._rows(v[:, 0:2]) + eps2)

    @staticmethod
    def fmin(u: Any, v: Any) -> Any:
        import casadi as ca

        return ca.fmin(u, v)

    @staticmethod
    def fmax(u: Any, v: Any) -> Any:
        import casadi as ca

        return ca.fmax(u, v)

    @staticmethod
    def asarray(v: Any) -> Any:
        return v

    @staticmethod
    def sub_point(p: Any, a: Any) -> Any:
        """Rows of ``p (K, 3)`` minus the column 3-vector ``a``."""
        import casadi as ca

        return p - ca.repmat(ca.reshape(a, 1, 3), p.size1(), 1)


def _ca_row(v: Any) -> Any:
    import casadi as ca

    return ca.reshape(v, 1, 3)


NP = _Numpy()
CA = _Casadi()


@dataclass(frozen=True)
class ClearanceMargin:
    """``margin(p) = c * min(1, min(|p - a|, |p - b|) / r(a, b))`` (module docstring).

    ``clearance`` c >= 0 and ``ramp`` > 0 in length units; ``leg_fraction`` bounds the ramp
    by that fraction of the chord. Every method takes an operations namespace ``ops``
    (:data:`NP` or :data:`CA`) so that one expression serves both.
    """

    clearance: float
    ramp: float
    leg_fraction: float = LEG_FRACTION

    def __post_init__(self) -> None:
        c, r, f = float(self.clearance), float(self.ramp), float(self.leg_fraction)
        if not math.isfinite(c) or c < 0:
            raise InputError(f"planner.clearance: must be a finite number >= 0, got {c}")
        if not math.isfinite(r) or r <= 0:
            raise InputError(f"planner.clearance_ramp: must be a finite number > 0, got {r}")
        if not 0 < f <= 0.5:
            raise InputError(f"margin.leg_fraction: must be in (0, 0.5], got {f}")
        object.__setattr__(self, "clearance", c)
        object.__setattr__(self, "ramp", r)
        object.__setattr__(self, "leg_fraction", f)

    # -- the ramp length of a leg ----------------------------------------------------------
    def ramp_length(self, a: Any, b: Any, ops: Any = NP) -> Any:
        """``r(a, b) = min(ramp, leg_fraction * |b - a|_h)`` (``ramp`` when the endpoints
        are vertically aligned)."""
        if ops is NP:
            chord = float(NP.hnorm(np.asarray(b, float) - np.asarray(a, float)))
            return min(self.ramp, self.leg_fraction * chord) if chord > 0 else self.ramp
        chord = ops.hnorm(_ca_row(b) - _ca_row(a))
        import casadi as ca

        return ca.if_else(chord > 0, ops.fmin(self.ramp, self.leg_fraction * chord), self.ramp)

    def distance(self, p: Any, a: Any, b: Any, ops: Any = NP) -> Any:
        """Horizontal distance from points ``p`` to the nearer endpoint."""
        if ops is NP:  # the same expression, without temporaries of the z column
            p = np.asarray(p, float)
            x, y = p[..., 0], p[..., 1]
            return np.minimum(np.hypot(x - a[0], y - a[1]), np.hypot(x - b[0], y - b[1]))
        return ops.fmin(ops.hnorm(ops.sub_point(p, a)), ops.hnorm(ops.sub_point(p, b)))

    # -- the exact margin ------------------------------------------------------------------
    def exact(self, p: Any, a: Any, b: Any, ops: Any = NP, r: Any = None) -> Any:
        """The margin at points ``p`` (numpy ``(..., 3)`` -> ``(...)``; CasADi ``(K, 3)`` ->
        ``(K, 1)``) of the leg ``a -> b``; ``r`` = its ramp length if already known."""
        p = ops.asarray(p)
        r = self.ramp_length(a, b, ops) if r is None else r
        return self.clearance * ops.fmin(1.0, self.distance(p, a, b, ops) / r)

    def of_distance(self, d: Any, r: float) -> Any:
        """The margin at horizontal distance ``d`` from the nearer endpoint (numpy)."""
        return self.clearance * np.minimum(1.0, np.asarray(d, float) / r)

    # -- the refiners' smooth branch form ----------------------------------------------------
    def branch(self, p: Any, e: Any, w: Any, r: Any, ops: Any = NP, clearance: Any = None
               ) -> Any:
        """``c * (w + (1 - w) * sqrt(|p - e|_h^2 + eps^2) / r)`` at samples ``p`` with the
        endpoint on each one's side ``e`` (same shape as ``p``) and branches ``w``.
        ``clearance`` replaces ``c`` (e.g. by a CasADi parameter: the parametric NLP)."""
        dist = ops.hnorm_smooth(p - e, EPS2)
        c = self.clearance if clearance is None else clearance
        return c * (w + (1.0 - w) * dist / r)

    def branches(self, p: Any, e: Any, r: float) -> Any:
        """The exact branch at the current samples (numpy): 1.0 where the full margin
        applies (``|p - e| >= r``), else 0.0 (the ramp)."""
        return (NP.norm(np.asarray(p) - np.asarray(e)) >= r).astype(float)

    def lipschitz(self, r: float) -> float:
        """Bound on |d margin / d p| (per unit of distance moved) for ramp length ``r``."""
        return self.clearance / r if r > 0 else math.inf
