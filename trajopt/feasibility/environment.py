"""The world a path lives in: workspace bounds (Eqs. 5-7), terrain and the clearance margin."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from dataclasses import replace as _replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.defaults import CLEARANCE
from ..base.errors import InputError
from ..terrains.geo import terrain_from_dict
from ..terrains.terrain import GaussianHills, Heightmap
from .margin import ClearanceMargin, default_ramp

__all__ = ["Workspace", "Environment", "checked_terrain"]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Workspace:
    """The flight box ``lower <= (x, y, z) <= upper`` (Eqs. 5-7: x, y in range, z <= zmax).

    Table 2 of the paper gives (0, 0, 0) .. (100, 100, 100); the ``1 <= x`` of Eqs. 5-6 is
    MATLAB's 1-based grid index, not a physical bound.
    """

    lower: tuple[float, float, float] = (0.0, 0.0, 0.0)
    upper: tuple[float, float, float] = (100.0, 100.0, 100.0)

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in self.lower)
        hi = tuple(float(v) for v in self.upper)
        if len(lo) != 3 or len(hi) != 3:
            raise InputError("workspace.lower/upper: need three numbers each")
        if not all(math.isfinite(v) for v in lo + hi):
            raise InputError(f"workspace: bounds must be finite, got {list(lo)}, {list(hi)}")
        if any(a >= b for a, b in zip(lo, hi)):
            raise InputError(f"workspace: need lower < upper, got {list(lo)} and {list(hi)}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @property
    def lo(self) -> Array:
        return np.asarray(self.lower)

    @property
    def hi(self) -> Array:
        return np.asarray(self.upper)

    @property
    def span(self) -> Array:
        return self.hi - self.lo

    def contains(self, points: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
        """Whether points ``(..., 3)`` lie in the box (within ``tol``); shape ``(...)``."""
        p = np.asarray(points, float)
        return np.all((p >= self.lo - tol) & (p <= self.hi + tol), axis=-1)

    def violation(self, points: ArrayLike) -> Array:
        """Distance outside the box per point ``(..., 3)`` -> ``(...)`` (0 inside), Eqs. 5-7."""
        p = np.asarray(points, float)
        return (np.maximum(self.lo - p, 0.0) + np.maximum(p - self.hi, 0.0)).sum(axis=-1)

    def to_dict(self) -> dict[str, Any]:
        return {"lower": list(self.lower), "upper": list(self.upper)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Workspace:
        return cls(lower=tuple(d["lower"]), upper=tuple(d["upper"]))


@dataclass(frozen=True, eq=False)
class Environment:
    """Terrain + workspace + the clearance margin: all that path optimisation knows of the world.

    A point ``p`` of a leg from ``a`` to ``b`` is clear when (Eq. 7, with a margin)::

        z >= Z(x, y) + margin(p),   margin(p) = clearance * min(1, d_h(p) / r)
        d_h(p) = min(|p - a|_h, |p - b|_h),   r = min(ramp, 0.25 * |b - a|_h)

    (``|.|_h`` horizontal distance). The margin, :class:`trajopt.feasibility.margin.ClearanceMargin`
    (its one definition), ramps linearly from zero over the endpoints (take-off from and arrival
    on the ground are allowed, docs/model.md) to ``clearance`` at horizontal distance ``r``
    from them. ``ramp`` defaults to ``max(4 * clearance, 1)`` units (2 for the paper's 0.5):
    a climb out of flat ground meets the margin at any angle steeper than
    ``atan(clearance / ramp)`` (14 degrees). The ramp is bounded by a quarter of the leg's
    horizontal chord, so it models take-off and arrival only: a short leg still asks the
    full clearance over its middle, and can always meet it by climbing first.

    A clearance that leaves no room under the ceiling anywhere (lowest ground of the
    workspace + clearance above ``upper[2]``) is refused with a ``ValueError`` naming
    ``planner.clearance``.
    """

    terrain: GaussianHills | Heightmap
    workspace: Workspace = Workspace()
    clearance: float = CLEARANCE
    ramp: float | None = None
    #: a fixed wing's turn / climb limits (trajopt.feasibility.envelope.FlightEnvelope) that
    # refinement : keeps and the dense check reports; None (a multirotor) for none
    envelope: Any = None

    def __post_init__(self) -> None:
        c = float(self.clearance)
        if not math.isfinite(c) or c < 0:
            raise InputError(f"planner.clearance: must be a finite number >= 0, got {c}")
        object.__setattr__(self, "clearance", c)
        r = default_ramp(c) if self.ramp is None else float(self.ramp)
        if not math.isfinite(r) or r <= 0:
            raise InputError(f"planner.clearance_ramp: must be a finite number > 0, got {r}")
        object.__setattr__(self, "ramp", r)
        object.__setattr__(self, "_margin", ClearanceMargin(c, r))
        if c > 0:
            lo, hi = self.workspace.lower, self.workspace.upper
            room = hi[2] - lo[2]
            if c >= room:
                raise InputError(f"planner.clearance: {c:g} does not fit under the ceiling "
                                 f"(the workspace is {room:g} high)")
            ground = self.lowest_ground()
            if math.isfinite(ground) and max(ground, lo[2]) + c > hi[2]:
                raise InputError(f"planner.clearance: {c:g} does not fit under the ceiling "
                                 f"z = {hi[2]:g} (the lowest ground is at {ground:.6g})")

    @property
    def margin_model(self) -> ClearanceMargin:
        """The one definition of the margin (numpy and CasADi forms)."""
        return self._margin  # type: ignore[attr-defined]

    def lowest_ground(self, n: int = 65) -> float:
        """Lowest terrain height over the workspace's (x, y) on an ``n x n`` grid."""
        lo, hi = self.workspace.lower, self.workspace.upper
        xx, yy = np.meshgrid(np.linspace(lo[0], hi[0], n), np.linspace(lo[1], hi[1], n))
        with np.errstate(invalid="ignore", over="ignore"):
            z = np.asarray(self.terrain.height(xx, yy), float)
        return float(np.nanmin(z)) if np.isfinite(z).any() else math.nan

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        return self.terrain.height(x, y)

    def ramp_length(self, start: ArrayLike, end: ArrayLike) -> float:
        """The leg's ramp length ``r = min(ramp, |end - start|_h / 4)`` (horizontal)."""
        return self.margin_model.ramp_length(np.asarray(start, float), np.asarray(end, float))

    def margin(self, points: ArrayLike, start: ArrayLike, end: ArrayLike) -> Array:
        """Required clearance above terrain at ``points (..., 3)`` of the leg start -> end."""
        return self.margin_model.exact(np.asarray(points, float), np.asarray(start, float),
                                       np.asarray(end, float))

    def clearance_of(self, points: ArrayLike, start: ArrayLike, end: ArrayLike) -> Array:
        """Signed slack ``z - Z(x, y) - margin`` per point ``(..., 3)`` -> ``(...)``, against
        the surface the optimisers plan on (``terrain.height``; on a DEM its upper spline,
        which is never below :attr:`checked_terrain`).

        Negative means the point is too low (inside the margin or under the ground).
        """
        p = np.asarray(points, float)
        return p[..., 2] - self.terrain.height(p[..., 0], p[..., 1]) - self.margin(p, start, end)

    @property
    def checked_terrain(self) -> Any:
        """What "clear" is judged against (:func:`trajopt.check` and every other verdict): a
        DEM's post envelope (the highest of the 4 posts around a point,
        :class:`trajopt.terrains.posts.PostEnvelope`), else the terrain itself."""
        return checked_terrain(self.terrain)

    def checked_slack(self, points: ArrayLike, start: ArrayLike, end: ArrayLike) -> Array:
        """Signed slack ``z - E(x, y) - margin`` per point ``(..., 3)`` -> ``(...)`` against
        :attr:`checked_terrain` (the verdicts' ground; :meth:`clearance_of` where the
        terrain is its own)."""
        p = np.asarray(points, float)
        g = self.checked_terrain
        return p[..., 2] - g.height(p[..., 0], p[..., 1]) - self.margin(p, start, end)

    def to_dict(self) -> dict[str, Any]:
        return {
            "workspace": self.workspace.to_dict(),
            "terrain": self.terrain.to_dict(),
            "clearance": self.clearance,
            "clearance_ramp": self.ramp,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Environment:
        return cls(
            terrain=terrain_from_dict(d["terrain"]),
            workspace=Workspace.from_dict(d["workspace"]),
            clearance=d.get("clearance", CLEARANCE),
            ramp=d.get("clearance_ramp"),
        )

    def replace(self, **changes: Any) -> Environment:
        """This environment with ``changes`` (field names: ``terrain``, ``workspace``,
        ``clearance``, ``ramp``, ``envelope``); every other field, ``envelope`` included, is
        kept. Validated like a new one. An unknown name -> ``TypeError`` naming it."""
        known = {f.name for f in fields(self)}
        bad = sorted(set(changes) - known)
        if bad:
            raise TypeError(f"Environment.replace: unknown field(s) {bad} "
                            f"(use {sorted(known)})")
        return _replace(self, **changes)


def checked_terrain(terrain: Any) -> Any:
    """The ground a terrain's verdicts are judged against: its ``envelope`` (a DEM's posts)
    when it has one, else the terrain itself."""
    env = terrain.envelope
    return terrain if env is None else env


def as_point(p: Sequence[float] | Array, name: str = "point") -> Array:
    """A finite 3-vector, or a ValueError naming ``name``."""
    a = np.asarray(p, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"{name}: need three finite numbers, got {p!r}")
    return a
