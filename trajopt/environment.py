"""The world a path lives in: workspace bounds (Eqs. 5-7), terrain and the clearance margin."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .terrain import GaussianHills, Heightmap, terrain_from_dict

__all__ = ["Workspace", "Environment"]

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
            raise ValueError("workspace.lower/upper: need three numbers each")
        if not all(math.isfinite(v) for v in lo + hi):
            raise ValueError(f"workspace: bounds must be finite, got {list(lo)}, {list(hi)}")
        if any(a >= b for a, b in zip(lo, hi)):
            raise ValueError(f"workspace: need lower < upper, got {list(lo)} and {list(hi)}")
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

        z >= Z(x, y) + margin(p),   margin(p) = clearance * min(1, min(|p - a|, |p - b|) / ramp)

    The margin ramps linearly from zero at the two endpoints (take-off from and arrival on
    the ground are allowed, see docs/architecture.md) to ``clearance`` at 3-D distance ``ramp`` from
    them. ``ramp`` defaults to ``max(4 * clearance, 1)`` units (2 for the paper's 0.5): a
    climb out of flat ground then meets the margin at any angle steeper than
    ``atan(clearance / ramp)`` (14 degrees), so a near-straight take-off is clear, while the
    full margin holds from 2 units out. (A 1-unit ramp makes the paper's start -> F1 leg
    0.015 % longer; 2 and 5 give the same lengths on all five legs.)
    """

    terrain: GaussianHills | Heightmap
    workspace: Workspace = Workspace()
    clearance: float = 0.5
    ramp: float | None = None
    #: a fixed wing's turn / climb limits (trajopt.envelope.FlightEnvelope) that refinement
    #: keeps and the dense check reports; None (a multirotor) for none
    envelope: Any = None

    def __post_init__(self) -> None:
        c = float(self.clearance)
        if not math.isfinite(c) or c < 0:
            raise ValueError(f"planner.clearance: must be a finite number >= 0, got {c}")
        object.__setattr__(self, "clearance", c)
        r = max(4.0 * c, 1.0) if self.ramp is None else float(self.ramp)
        if not math.isfinite(r) or r <= 0:
            raise ValueError(f"planner.clearance_ramp: must be a finite number > 0, got {r}")
        object.__setattr__(self, "ramp", r)

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        return self.terrain.height(x, y)

    def margin(self, points: ArrayLike, start: ArrayLike, end: ArrayLike) -> Array:
        """Required clearance above terrain at ``points (..., 3)`` of the leg start -> end."""
        p = np.asarray(points, float)
        d = np.minimum(
            np.linalg.norm(p - np.asarray(start, float), axis=-1),
            np.linalg.norm(p - np.asarray(end, float), axis=-1),
        )
        return self.clearance * np.minimum(1.0, d / self.ramp)

    def clearance_of(self, points: ArrayLike, start: ArrayLike, end: ArrayLike) -> Array:
        """Signed slack ``z - Z(x, y) - margin`` per point ``(..., 3)`` -> ``(...)``.

        Negative means the point is too low (inside the margin or under the ground).
        """
        p = np.asarray(points, float)
        return p[..., 2] - self.terrain.height(p[..., 0], p[..., 1]) - self.margin(p, start, end)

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
            clearance=d.get("clearance", 0.5),
            ramp=d.get("clearance_ramp"),
        )

    def with_clearance(self, clearance: float, ramp: float | None = None) -> Environment:
        return Environment(self.terrain, self.workspace, clearance, ramp, self.envelope)


def as_point(p: Sequence[float] | Array, name: str = "point") -> Array:
    """A finite 3-vector, or a ValueError naming ``name``."""
    a = np.asarray(p, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: need three finite numbers, got {p!r}")
    return a
