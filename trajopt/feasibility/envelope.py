"""A fixed wing's geometric flight envelope: turn radius and climb / descent angle of a path.

A fixed-wing aircraft cannot turn tighter than its ``min_turn_radius`` nor climb or sink
more steeply than its climb / descent rate allows at cruise speed (the flight-path angle
``gamma = asin(rate / cruise_speed)``). Both are properties of the path's geometry, so the
refinement keeps them (a curvature constraint in the NLP, as in Dubins-type planning with
smooth curves: ``kappa = |r' x r''| / |r'|^3 <= 1 / R_min``) and the dense check reports
them. In scenario units: ``kappa_max = scale / R_min`` per unit.

:class:`FlightEnvelope` holds the limits; :func:`casadi_constraints` builds the NLP rows
``g >= 0`` on the control points of a clamped B-spline (used by :mod:`trajopt.refinement.nlp` when
the environment carries an envelope); :func:`measure` is the independent check on dense samples
(Menger curvature of consecutive sample triples, slope of each chord).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["FlightEnvelope", "EnvelopeReport", "casadi_constraints", "measure"]

Array = NDArray[np.float64]

#: The NLP keeps this fraction of each limit (the check between its samples is the dense one).
NLP_BACKOFF = 0.98
_EPS = 1e-9


@dataclass(frozen=True)
class FlightEnvelope:
    """``max_curvature`` (1 / scenario units), ``max_climb_slope`` and ``max_descent_slope``
    (tan of the steepest flight-path angles, dimensionless)."""

    max_curvature: float
    max_climb_slope: float
    max_descent_slope: float

    @classmethod
    def from_vehicle(cls, vehicle: Any, scale: float = 1.0) -> FlightEnvelope | None:
        """The envelope of a :class:`trajopt.motion.vehicle.Vehicle` (None for a multirotor)."""
        if not getattr(vehicle, "fixed_wing", False):
            return None
        return cls(float(scale) / vehicle.min_turn_radius,
                   math.tan(vehicle.max_climb_angle), math.tan(vehicle.max_descent_angle))

    @property
    def min_turn_radius(self) -> float:
        """In scenario units."""
        return 1.0 / self.max_curvature

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class EnvelopeReport:
    """What :func:`measure` found: the largest curvature (1/units), climb and descent
    slopes, and how many samples exceed each limit (relative tolerance ``rtol``)."""

    max_curvature: float
    max_climb_slope: float
    max_descent_slope: float
    n_turn_violations: int
    n_climb_violations: int


def measure(samples: ArrayLike, envelope: FlightEnvelope, rtol: float = 1e-3) -> EnvelopeReport:
    """Curvature of every triple of consecutive ``samples (K, 3)`` (the circle through them,
    ``4 area / (|ab| |bc| |ca|)``) and the slope ``dz / |dxy|`` of every chord, against the
    envelope. Samples at uniform arc length (:meth:`trajopt.base.path.Path.dense`) are assumed."""
    p = np.asarray(samples, float)
    if len(p) < 3:
        return EnvelopeReport(0.0, 0.0, 0.0, 0, 0)
    a, b, c = p[:-2], p[1:-1], p[2:]
    ab, bc, ca = b - a, c - b, a - c
    area2 = np.linalg.norm(np.cross(ab, bc), axis=1)  # twice the triangle's area
    den = np.linalg.norm(ab, axis=1) * np.linalg.norm(bc, axis=1) * np.linalg.norm(ca, axis=1)
    kappa = np.where(den > _EPS, 2.0 * area2 / np.maximum(den, _EPS), 0.0)
    d = np.diff(p, axis=0)
    h = np.linalg.norm(d[:, :2], axis=1)
    vertical = np.where(np.abs(d[:, 2]) > _EPS, np.where(d[:, 2] > 0, np.inf, -np.inf), 0.0)
    slope = np.where(h > _EPS, d[:, 2] / np.maximum(h, _EPS), vertical)
    n_turn = int((kappa > envelope.max_curvature * (1 + rtol)).sum())
    n_climb = int(((slope > envelope.max_climb_slope * (1 + rtol))
                   | (-slope > envelope.max_descent_slope * (1 + rtol))).sum())
    return EnvelopeReport(float(kappa.max()), float(max(slope.max(), 0.0)),
                          float(max(-slope.min(), 0.0)), n_turn, n_climb)


def casadi_constraints(P: Any, n_points: int, t: ArrayLike, envelope: FlightEnvelope) -> Any:
    """NLP rows ``g >= 0`` for the clamped cubic B-spline with control points ``P (m, 3)``
    (a CasADi matrix) at parameters ``t (K,)``: per sample, the turn
    ``|r'|^6 - |r' x r''|^2 / k_max^2 >= 0`` (divided by the sixth power of the chord to
    keep it O(1)) and the climb and descent ``tan(gamma) |r'_xy| -/+ r'_z >= 0``,
    each at :data:`NLP_BACKOFF` of its limit. Returns a ``(3K, 1)`` expression."""
    import casadi as ca

    from ..base.spline import basis

    bas = basis(int(n_points), "bspline")
    tt = np.asarray(t, float)
    D1 = ca.DM(bas.derivative_at(tt, 1))
    D2 = ca.DM(bas.derivative_at(tt, 2))
    d1 = ca.mtimes(D1, P)  # (K, 3) r'(t)
    d2 = ca.mtimes(D2, P)  # (K, 3) r''(t)
    chord2 = ca.sumsqr(P[-1, :] - P[0, :]) + 1.0  # >= 1, a fixed-order scale
    sp2 = ca.sum2(d1 ** 2)  # |r'|^2
    cx = d1[:, 1] * d2[:, 2] - d1[:, 2] * d2[:, 1]
    cy = d1[:, 2] * d2[:, 0] - d1[:, 0] * d2[:, 2]
    cz = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    cross2 = cx ** 2 + cy ** 2 + cz ** 2
    k = NLP_BACKOFF * envelope.max_curvature
    turn = (sp2 ** 3 - cross2 / (k * k)) / chord2 ** 3
    hxy = ca.sqrt(d1[:, 0] ** 2 + d1[:, 1] ** 2 + _EPS)
    climb = (NLP_BACKOFF * envelope.max_climb_slope * hxy - d1[:, 2]) / ca.sqrt(chord2)
    descent = (NLP_BACKOFF * envelope.max_descent_slope * hxy + d1[:, 2]) / ca.sqrt(chord2)
    return ca.vertcat(turn, climb, descent)


def nlp_rows(env: Any, P: Any, disc: Any) -> tuple[Any, float, float]:
    """The envelope as a :class:`trajopt.refinement.nlp.NLPRefiner` path-constraint builder: the
    rows of :func:`casadi_constraints` at the discretisation's parameters, each ``>= 0``."""
    return casadi_constraints(P, int(P.size1()), disc.t, env.envelope), 0.0, np.inf
