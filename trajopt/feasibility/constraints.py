"""Constraints of Eqs. 5-7: a penalty for the optimisers and an independent dense check.

Eqs. 5-7 ask ``x, y`` inside the flight area and ``Z(x, y) < z <= zmax``. Here a point of a leg
is *clear* when it is inside the workspace box and ``z >= Z(x, y) + margin`` with the
endpoint-ramped margin of :class:`trajopt.feasibility.environment.Environment`; on a DEM ``Z`` is
the highest of the 4 posts of the DEM around the point (docs/model.md, "Clear on a DEM").

The optimisers see the constraints on a few samples (cheap, and cheatable: a path can tunnel
through a narrow peak between samples). What a method reports as ``feasible`` is only ever
the verdict of :func:`check`, which knows nothing of how the path was made and is *certain*
for any terrain:

1. it samples the smoothed path at uniform arc length, at most ``spacing`` apart, where the
   spacing follows the terrain: ``min(0.05 units per 100 of workspace, feature_size / 8)``
   (an eighth of the narrowest hill's spread; a quarter of a heightmap's cell);
2. between two samples it proves the constraint with a Lipschitz bound: along arc length
   the slack ``f = z - Z - margin`` changes at most at ``lam = sqrt(1 + L^2) + c / r`` per
   unit (``L`` = :attr:`Terrain.slope_bound`, ``c / r`` the margin's slope), so on an
   interval of arc length at most ``l`` (bounded through the spline's derivative control
   points, :meth:`Path.speed_bounds`) with end values ``f0, f1`` the slack is at least
   ``(f0 + f1 - lam * l) / 2``. On a DEM the ground is its posts' envelope
   (:attr:`Environment.checked_terrain`, the highest of the 4 posts around a point: not
   smooth) and a stretch is bounded by the posts under its bounding box instead
   (:func:`stretch_lower`). The workspace box is proven per knot span by the convex
   hull of the span's control points (a path may run along a wall), else by the same
   bound on the distance to the walls (slope 1);
3. an interval that the bound does not prove is split (as finely as the bound asks) and
   checked again, up to a budget; one that is still not proven counts as *not clear*
   (``n_uncertain``). So "clear" is a proof, never a sampling accident.

The arithmetic of steps 1-3 runs compiled (:mod:`trajopt.feasibility._certify`; on Gaussian hills
the terrain too, :mod:`trajopt.terrains._hills`), each sample's terrain is evaluated once, and the
report is made from the values of every round (docs/model.md).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.path import Path
from . import _certify
from .environment import Environment

__all__ = ["FeasibilityReport", "check", "check_samples", "check_spacing", "violations",
           "CHECK_SPACING"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Largest spacing of the dense check per 100 units of workspace (length units); the
#: terrain's feature size makes it finer (:func:`check_spacing`). And the tolerance it allows.
CHECK_SPACING = 0.05
CHECK_MIN_POINTS = 2000
#: Samples per terrain feature size (8: a quarter of a heightmap cell, whose feature size is
#: two cells) and the cap on the first pass (the certificate covers what the cap leaves out).
CHECK_PER_FEATURE = 8.0
CHECK_MAX_POINTS = 400_000
#: Extra evaluations the certificate may spend splitting unproven intervals.
CERTIFY_BUDGET = 2_000_000
TOL = 1e-6


_ENVELOPE_FIELDS = ("max_curvature", "max_climb_slope", "max_descent_slope",
                    "n_turn_violations", "n_climb_violations")


@dataclass(frozen=True)
class FeasibilityReport:
    """Verdict of the dense check on one path.

    ``min_clearance``   lowest height above the terrain, over the points where the full
                        margin applies (at least ``ramp`` from both endpoints; all interior
                        points when the leg is shorter than that);
    ``min_slack``       lowest ``z - Z - margin`` over all samples (>= -tol iff clear);
    ``where``           the sample (x, y, z) at which ``min_slack`` occurs;
    ``n_below_margin``  samples with ``z < Z + margin - tol``; ``n_under_terrain`` with ``z < Z``;
    ``n_out_of_bounds`` samples outside the workspace; ``max_bound_violation`` how far out.

    With a fixed wing's envelope on the environment (:mod:`trajopt.feasibility.envelope`) also:
    ``max_curvature`` (1/units), ``max_climb_slope`` / ``max_descent_slope`` (tan of the
    flight-path angle) measured on the samples, and ``n_turn_violations`` /
    ``n_climb_violations``, the samples beyond the limits (any makes ``feasible`` False).
    Without an envelope these are NaN and 0.
    ``n_out_of_bounds`` samples outside the workspace; ``max_bound_violation`` how far out;
    ``n_uncertain``     intervals between samples that the Lipschitz bound could not prove
                        within the budget (each makes the path *not* clear).
    """

    feasible: bool
    min_clearance: float
    min_slack: float
    where: tuple[float, float, float]
    n_samples: int
    n_below_margin: int
    n_under_terrain: int
    n_out_of_bounds: int
    max_bound_violation: float
    max_curvature: float = float("nan")
    max_climb_slope: float = float("nan")
    max_descent_slope: float = float("nan")
    n_turn_violations: int = 0
    n_climb_violations: int = 0
    n_uncertain: int = 0

    def to_dict(self) -> dict[str, Any]:
        d = dict(self.__dict__)
        d["where"] = list(self.where)
        if not np.isfinite(self.max_curvature):  # no envelope: the fields say nothing
            for k in _ENVELOPE_FIELDS:
                d.pop(k)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FeasibilityReport:
        return cls(**{**d, "where": tuple(d["where"])})

    def summary(self) -> str:
        if self.feasible:
            return f"clear (min clearance {self.min_clearance:.3f})"
        if self.n_turn_violations or self.n_climb_violations:
            return (f"NOT flyable: {self.n_turn_violations} samples turn tighter than the "
                    f"envelope (max curvature {self.max_curvature:.4g}), "
                    f"{self.n_climb_violations} climb or sink too steeply (slopes "
                    f"{self.max_climb_slope:.3f} / {self.max_descent_slope:.3f}); "
                    f"{self.n_below_margin} samples below the margin")
        if self.n_uncertain and not (self.n_below_margin or self.n_out_of_bounds):
            return (f"NOT clear: {self.n_uncertain} stretches could not be proven clear "
                    f"(worst slack {self.min_slack:.3g} at {np.round(self.where, 2).tolist()})")
        return (
            f"NOT clear: {self.n_below_margin} samples below the margin "
            f"({self.n_under_terrain} under the terrain), {self.n_out_of_bounds} out of bounds; "
            f"worst slack {self.min_slack:.3f} at {np.round(self.where, 2).tolist()}"
        )


def violations(
    env: Environment, samples: ArrayLike, start: ArrayLike, end: ArrayLike
) -> tuple[Array, Array]:
    """Penalty terms for samples ``(..., S, 3)`` of legs start -> end.

    Returns ``(depth, count)``, each shaped ``(...)``: the summed depth below the margin plus
    the summed distance outside the workspace, and the number of samples violating either.
    Vectorised: one array expression for a whole population.
    """
    p = np.asarray(samples, float)
    slack = env.clearance_of(p, start, end)
    below = np.maximum(-slack, 0.0)
    out = env.workspace.violation(p)
    bad = (below > TOL) | (out > TOL)
    return (below + out).sum(axis=-1), bad.sum(axis=-1).astype(float)


def check_samples(
    env: Environment, samples: ArrayLike, start: ArrayLike | None = None,
    end: ArrayLike | None = None, tol: float = TOL,
) -> FeasibilityReport:
    """Check given samples ``(K, 3)`` of a leg (first and last are its endpoints by default)."""
    return _check_samples(env, samples, start, end, tol)[0]


def _check_samples(
    env: Environment, samples: ArrayLike, start: ArrayLike | None, end: ArrayLike | None,
    tol: float,
) -> tuple[FeasibilityReport, Array, Array]:
    """:func:`check_samples` and the per-sample slack and distance inside the box."""
    p = np.asarray(samples, float)
    s = p[0] if start is None else np.asarray(start, float)
    e = p[-1] if end is None else np.asarray(end, float)
    ev = _Evaluated.at(env, p, s, e)
    return _report(env, ev, s, e, tol, envelope=True), ev.slack, ev.inside


@dataclass
class _Evaluated:
    """What the report needs of each sample: the points ``(K, 3)``, their height above the
    terrain, slack ``z - Z - margin``, distance inside the box (negative: outside), distance
    outside it summed over the axes, and horizontal distance to the nearer endpoint."""

    p: Array
    above: Array
    slack: Array
    inside: Array
    out: Array
    d_end: Array

    @classmethod
    def at(cls, env: Environment, p: Array, s: Array, e: Array) -> _Evaluated:
        ground = env.checked_terrain.height(p[:, 0], p[:, 1])
        mm = env.margin_model
        d_end = mm.distance(p, s, e)
        margin = mm.of_distance(d_end, mm.ramp_length(s, e))
        ws = env.workspace
        above, slack, inside, out = _certify.slack_box(p, ground, margin, ws.lo, ws.hi)
        return cls(p, above, slack, inside, out, d_end)

    @classmethod
    def concat(cls, parts: list[_Evaluated]) -> _Evaluated:
        if len(parts) == 1:
            return parts[0]
        return cls(*(np.concatenate([getattr(x, f) for x in parts])
                     for f in ("p", "above", "slack", "inside", "out", "d_end")))


def _report(env: Environment, ev: _Evaluated, s: Array, e: Array, tol: float,
            envelope: bool) -> FeasibilityReport:
    """The report on evaluated samples (the envelope measured on them if ``envelope``:
    they must then be the path's samples in order)."""
    p, slack = ev.p, ev.slack
    st = _certify.summary(p, ev.above, slack, ev.out, ev.d_end,
                          env.ramp_length(s, e) * (1 - 1e-12), tol)
    i, n_below, n_out, finite = st["argmin"], st["n_below_margin"], st["n_out_of_bounds"], (
        st["finite"])
    extra: dict = {}
    if envelope and env.envelope is not None and finite:
        from .envelope import measure

        er = measure(p, env.envelope)
        extra = dict(max_curvature=er.max_curvature, max_climb_slope=er.max_climb_slope,
                     max_descent_slope=er.max_descent_slope,
                     n_turn_violations=er.n_turn_violations,
                     n_climb_violations=er.n_climb_violations)
    flyable = not extra or (extra["n_turn_violations"] == 0 and extra["n_climb_violations"] == 0)
    return FeasibilityReport(
        feasible=bool(n_below == 0 and n_out == 0 and finite and flyable),
        min_clearance=st["min_clearance"],
        min_slack=float(slack[i]),
        where=tuple(float(v) for v in p[i]),
        n_samples=int(len(p)),
        n_below_margin=n_below,
        n_under_terrain=st["n_under_terrain"],
        n_out_of_bounds=n_out,
        max_bound_violation=st["max_bound_violation"],
        **extra,
    )


def check_spacing(env: Environment) -> float:
    """The dense check's first-pass spacing: ``min(0.05 per 100 units of workspace,
    feature_size / 8)`` (see the module docstring)."""
    base = CHECK_SPACING * float(np.max(env.workspace.span)) / 100.0
    fs = float(env.terrain.feature_size)
    if math.isfinite(fs) and fs > 0:
        base = min(base, fs / CHECK_PER_FEATURE)
    asked = env.terrain.check_spacing  # a grid: a quarter cell
    if asked is not None:
        base = min(base, float(asked))
    return base


def check(
    env: Environment, path: Path, spacing: float | None = None,
    min_points: int = CHECK_MIN_POINTS, tol: float = TOL,
    budget: int = CERTIFY_BUDGET,
) -> FeasibilityReport:
    """The independent dense check of a smoothed path (Eqs. 5-7 with the clearance margin).

    Samples the spline at uniform arc length, ``spacing`` apart (default
    :func:`check_spacing`: it follows the terrain's narrowest feature; at least 2,000
    samples), tests every sample, and proves the stretches between samples with the
    Lipschitz bound of the module docstring, splitting those it cannot yet prove (at most
    ``budget`` more evaluations). ``feasible`` is this check's answer only, and it is
    certain: a path reported clear is clear everywhere, up to ``tol``.
    On a heightmap the first pass is also at most the terrain's ``check_spacing``, a
    quarter of a grid cell (docs/real-terrain.md).
    """
    if not (np.all(np.isfinite(path.points))):
        nan = float("nan")
        return FeasibilityReport(False, nan, nan, (nan, nan, nan), 0, 0, 0, 0, nan)
    h = check_spacing(env) if spacing is None else float(spacing)
    tt = path.dense_params(h, min_points, CHECK_MAX_POINTS)
    s, e = path.start, path.end
    at = _curve(path)
    first = _Evaluated.at(env, at(tt), s, e)
    rep = _report(env, first, s, e, tol, envelope=True)
    if not rep.feasible:
        return rep
    # -- the certificate between samples ----------------------------------------------------
    r = env.ramp_length(s, e)
    mm = env.margin_model
    mslope = mm.lipschitz(r)
    ground = env.checked_terrain
    box_max = getattr(ground, "box_max", None)  # a DEM's posts: bounding boxes
    if box_max is not None:
        lam_global = math.inf  # every stretch is bounded by the posts under its box
    else:
        lam_global = math.hypot(1.0, float(ground.slope_bound)) + mslope
    near = None if box_max is not None else ground.slope_bound_near

    def lipschitz(t0: Array, t1: Array, f0: Array, f1: Array, q: Array, ell: Array) -> Array:
        """Per-interval bound on the slack's slope from the interval's first point ``q``:
        local where the terrain offers one. On a DEM's posts, the slope that makes the
        Lipschitz form give the stretch's bound from its bounding box
        (:func:`stretch_lower`)."""
        if box_max is not None:
            q1 = at(t1)
            m0 = mm.of_distance(mm.distance(q, s, e), r)
            m1 = mm.of_distance(mm.distance(q1, s, e), r)
            low = stretch_lower(box_max, q, q1, ell, m0, m1, mslope, env.clearance)
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                lam = (f0 + f1 - 2.0 * low) / np.maximum(ell, 1e-300)
            return np.where(np.isfinite(lam), lam, np.inf)
        if near is None:
            return np.full(len(q), lam_global)
        loc = np.asarray(near(q[:, 0], q[:, 1], ell), float)
        return np.minimum(np.hypot(1.0, loc) + mslope, lam_global)

    knots, vmax = path.speed_bounds()
    lo, hi = env.workspace.lo, env.workspace.hi
    _, span_in = path.spans_inside(lo, hi, tol)  # convex hull: these spans need no bound

    # the intervals between samples: parameters, slacks and distances inside the box at both
    # ends, and the first point (where the local slope bound is taken)
    ends = (tt[:-1], tt[1:], first.slack[:-1], first.slack[1:], first.inside[:-1],
            first.inside[1:], first.p[:-1])
    spent = 0
    extra: list[_Evaluated] = []
    n_uncertain = 0
    while True:
        t0, t1, f0, f1, b0, b1, q0 = ends
        # arc-length bound per interval, the box proven by the convex hull, and the
        # intervals the global bound leaves open (their local bound is asked for)
        ell, box_ok, hard, n_hard = _certify.arc_box(t0, t1, f0, f1, knots, vmax, span_in,
                                                     lam_global, tol)
        lam = np.full(t0.shape, lam_global)
        if n_hard:
            lam[hard] = lipschitz(t0[hard], t1[hard], f0[hard], f1[hard], q0[hard], ell[hard])
        # open: not proven; each is split as finely as a constant slack of its mean needs
        idx, n, finite = _certify.triage(f0, f1, b0, b1, ell, lam, box_ok, tol)
        if not len(idx):
            break
        total = int(n.sum())
        if spent + total > budget or not finite:
            n_uncertain = int(len(idx))
            break
        spent += total
        tn = _certify.subdivide(idx, n, t0, t1)  # n - 1 interior points per interval
        new = _Evaluated.at(env, at(tn), s, e)
        extra.append(new)
        if ((new.slack < -tol) | (new.inside < -tol) | ~np.isfinite(new.slack)).any():
            break
        # interval i becomes n_i pieces [t0_i, new..., t1_i]
        ends = _certify.children(idx, n, ends, (tn, new.slack, new.inside, new.p))
    if not extra and not n_uncertain:
        return rep
    # the clearance of every point, in no particular order: the envelope (a fixed wing's
    # curvature and slopes, measured along the path) was judged on the ordered first pass
    full = _report(env, _Evaluated.concat([first, *extra]), s, e, tol, envelope=False)
    if n_uncertain:
        log.info("check: %d stretches not proven clear within the budget", n_uncertain)
    return replace(
        full, feasible=full.feasible and n_uncertain == 0, n_uncertain=n_uncertain,
        max_curvature=rep.max_curvature, max_climb_slope=rep.max_climb_slope,
        max_descent_slope=rep.max_descent_slope, n_turn_violations=rep.n_turn_violations,
        n_climb_violations=rep.n_climb_violations)


def stretch_lower(box_max: Callable[..., Array], q0: Array, q1: Array, ell: Array, m0: Array,
                  m1: Array, mslope: float, clearance: float) -> Array:
    """A lower bound of the slack ``z - E - margin`` over each stretch of a curve from
    ``q0`` to ``q1 (n, 3)`` of arc length at most ``ell``, against a ground known only
    through ``box_max(xlo, ylo, xhi, yhi)`` (an upper bound over boxes: a DEM's posts).

    Every point ``q`` of the stretch has ``|q - q0| + |q - q1| <= ell``: it lies in the
    spheroid with foci ``q0, q1`` and major axis ``ell``, whose extent along each axis is
    ``sqrt(a^2 u_k^2 + b^2 (1 - u_k^2))`` about the midpoint (``a = ell / 2``, ``b^2 = a^2 -
    |q1 - q0|^2 / 4``, ``u`` the unit chord). So ``z >= z_mid - w_z``, the ground is at most
    ``box_max`` of the horizontal extent, and the margin (``mslope``-Lipschitz, at most
    ``clearance``) at most ``(m0 + m1) / 2 + mslope * a``."""
    d = q1 - q0
    dn = np.linalg.norm(d, axis=1)
    a = 0.5 * np.maximum(ell, dn)
    b2 = np.maximum(a * a - 0.25 * dn * dn, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where(dn[:, None] > 0, d / np.where(dn > 0, dn, 1.0)[:, None], 0.0)
    u2 = u * u
    w = np.sqrt(a[:, None] ** 2 * u2 + b2[:, None] * (1.0 - u2))
    w = np.where(dn[:, None] > 0, w, a[:, None])
    c = 0.5 * (q0 + q1)
    top = box_max(c[:, 0] - w[:, 0], c[:, 1] - w[:, 1], c[:, 0] + w[:, 0], c[:, 1] + w[:, 1])
    mmax = np.minimum(0.5 * (m0 + m1) + mslope * a, clearance)
    return c[:, 2] - w[:, 2] - top - mmax


def _curve(path: Path) -> Callable[[Array], Array]:
    """The points of ``path`` at parameters ``t`` (clipped to [0, 1]), as :meth:`Path.at`
    but with the basis folded into the curve: the B-spline with the ``(n_coef, 3)``
    coefficients ``c @ points`` (:func:`trajopt.feasibility._certify.curve_at`; equal to
    :meth:`Path.at` to round-off)."""
    spl = path.basis._spline
    knots = np.ascontiguousarray(spl.t, dtype=float)
    coef = np.ascontiguousarray(np.asarray(spl.c, float) @ path.points)
    k = int(spl.k)
    return lambda t: _certify.curve_at(knots, coef, k, t)
