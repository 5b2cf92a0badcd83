"""Constraints of Eqs. 5-7: a penalty for the optimisers and an independent dense check.

Eqs. 5-7 ask ``x, y`` inside the flight area and ``Z(x, y) < z <= zmax``. Here a point of a leg
is *clear* when it is inside the workspace box and ``z >= Z(x, y) + margin`` with the
endpoint-ramped margin of :class:`trajopt.environment.Environment`.

The optimisers see the constraints on a few samples (cheap, and cheatable: a path can tunnel
through a narrow peak between samples). What a method reports as ``feasible`` is only ever
the verdict of :func:`check`, which re-samples the smoothed path densely at uniform arc
length and knows nothing of how the path was made.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .environment import Environment
from .path import Path

__all__ = ["FeasibilityReport", "check", "check_samples", "violations", "CHECK_SPACING"]

Array = NDArray[np.float64]

#: Spacing (length units) of the independent dense check, and the tolerance it allows.
CHECK_SPACING = 0.05
CHECK_MIN_POINTS = 2000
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

    With a fixed wing's envelope on the environment (:mod:`trajopt.envelope`) also:
    ``max_curvature`` (1/units), ``max_climb_slope`` / ``max_descent_slope`` (tan of the
    flight-path angle) measured on the samples, and ``n_turn_violations`` /
    ``n_climb_violations``, the samples beyond the limits (any makes ``feasible`` False).
    Without an envelope these are NaN and 0.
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
    p = np.asarray(samples, float)
    s = p[0] if start is None else np.asarray(start, float)
    e = p[-1] if end is None else np.asarray(end, float)
    ground = env.terrain.height(p[:, 0], p[:, 1])
    above = p[:, 2] - ground
    slack = above - env.margin(p, s, e)
    out = env.workspace.violation(p)
    d_end = np.minimum(np.linalg.norm(p - s, axis=1), np.linalg.norm(p - e, axis=1))
    full = d_end >= env.ramp
    if not full.any():
        full = d_end > tol
    min_clear = float(above[full].min()) if full.any() else float(above.min())
    i = int(np.nanargmin(slack)) if np.isfinite(slack).any() else 0
    n_below = int(((slack < -tol) | ~np.isfinite(slack)).sum())
    n_out = int((out > tol).sum())
    finite = bool(np.all(np.isfinite(p)) and np.all(np.isfinite(slack)))
    extra: dict = {}
    if getattr(env, "envelope", None) is not None and finite:
        from .envelope import measure

        er = measure(p, env.envelope)
        extra = dict(max_curvature=er.max_curvature, max_climb_slope=er.max_climb_slope,
                     max_descent_slope=er.max_descent_slope,
                     n_turn_violations=er.n_turn_violations,
                     n_climb_violations=er.n_climb_violations)
    flyable = not extra or (extra["n_turn_violations"] == 0 and extra["n_climb_violations"] == 0)
    return FeasibilityReport(
        feasible=bool(n_below == 0 and n_out == 0 and finite and flyable),
        min_clearance=min_clear,
        min_slack=float(slack[i]),
        where=tuple(float(v) for v in p[i]),
        n_samples=int(len(p)),
        n_below_margin=n_below,
        n_under_terrain=int((above < -tol).sum()),
        n_out_of_bounds=n_out,
        max_bound_violation=float(out.max()),
        **extra,
    )


def check(
    env: Environment, path: Path, spacing: float | None = None,
    min_points: int = CHECK_MIN_POINTS, tol: float = TOL,
) -> FeasibilityReport:
    """The independent dense check of a smoothed path (Eqs. 5-7 with the clearance margin).

    Samples the spline at uniform arc length, ``spacing`` apart (default 0.05 units, at
    least 2,000 samples), and tests every sample. ``feasible`` is this check's answer only.
    On a heightmap the default spacing is the terrain's ``check_spacing``, a quarter of a
    grid cell (docs/real-terrain.md): 0.05 units would be 260,000 samples on a 13 km leg.
    """
    if spacing is None:
        spacing = getattr(env.terrain, "check_spacing", CHECK_SPACING)
    if not (np.all(np.isfinite(path.points))):
        nan = float("nan")
        return FeasibilityReport(False, nan, nan, (nan, nan, nan), 0, 0, 0, 0, nan)
    return check_samples(env, path.dense(spacing, min_points), path.start, path.end, tol)
