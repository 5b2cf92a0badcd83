"""The wind the vehicles fly in: a constant speed and direction with a profile over height.

A :class:`Wind` is the scenario's ``[wind]`` table (docs/vehicle-energy-wind.md). Its
``speed`` (m/s) is measured at ``reference_height`` metres above the ground, its ``direction``
is meteorological: the bearing the wind blows *from*, in degrees clockwise from north (a
``direction`` of 270 is a westerly, blowing towards +x = east). The local frame is x east, y
north, z up, as everywhere in the project. The wind is horizontal and steady; its speed varies
with the height above the ground ``h`` by one of three profiles:

- ``"constant"``: ``U(h) = speed`` at every height;
- ``"power"``: the power law ``U(h) = speed (h / h_ref)^alpha`` (Hellmann's exponent
  ``alpha``; 1/7 over open, level ground: Peterson & Hennessey, "On the use of power laws for
  estimates of wind power potential", J. Appl. Meteorol. 17(3), 1978);
- ``"log"``: the neutral logarithmic law ``U(h) = speed ln(h / z0) / ln(h_ref / z0)`` with
  roughness length ``z0`` (m; 0.03 for open grassland, the WMO's reference terrain; Stull, *An
  Introduction to Boundary Layer Meteorology*, 1988, Sec. 9.7), zero at and below ``z0``.

Both profiles give ``speed`` at ``h_ref`` and no wind at or below the ground (``h <= 0``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError

__all__ = ["Wind", "WindError", "WIND_PROFILES"]

Array = NDArray[np.float64]

#: The profiles ``[wind] profile`` accepts.
WIND_PROFILES = ("constant", "power", "log")


class WindError(InputError):
    """A wind table that cannot be used; the one-line message names ``wind.<key>`` and the
    value."""


def _fail(key: str, problem: str, value: Any = ...) -> WindError:
    got = "" if value is ... else f", got {value!r}"
    return WindError(f"wind.{key}: {problem}{got}")


@dataclass(frozen=True)
class Wind:
    """A steady horizontal wind (all SI).

    ``speed``             m/s at ``reference_height`` (>= 0).
    ``direction``         degrees, the bearing the wind blows from (clockwise from north).
    ``profile``           ``"constant"``, ``"power"`` or ``"log"`` (module docstring).
    ``exponent``          the power law's alpha (> 0; 1/7 over open, level ground).
    ``z0``                the log law's roughness length, m (> 0, below ``reference_height``).
    ``reference_height``  m above the ground where ``speed`` is measured (> 0; 10 m is the
                          WMO's standard anemometer height).
    """

    speed: float = 0.0
    direction: float = 0.0
    profile: str = "constant"
    exponent: float = 1.0 / 7.0
    z0: float = 0.03
    reference_height: float = 10.0

    def __post_init__(self) -> None:
        if not isinstance(self.profile, str) or self.profile not in WIND_PROFILES:
            raise _fail("profile", f"unknown profile (use {', '.join(WIND_PROFILES)})",
                        self.profile)
        for f in fields(self):
            if f.name == "profile":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise _fail(f.name, "must be a number", v)
            if not math.isfinite(float(v)):
                raise _fail(f.name, "must be finite", v)
            object.__setattr__(self, f.name, float(v))
        if self.speed < 0:
            raise _fail("speed", "must be >= 0", self.speed)
        for key in ("exponent", "z0", "reference_height"):
            if getattr(self, key) <= 0:
                raise _fail(key, "must be positive", getattr(self, key))
        if self.z0 >= self.reference_height:
            raise _fail("z0", f"must be below reference_height ({self.reference_height:g})",
                        self.z0)

    @property
    def calm(self) -> bool:
        """No wind anywhere."""
        return self.speed == 0.0

    @property
    def unit_vector(self) -> Array:
        """The direction the air moves *towards*, ``(3,)`` (x east, y north)."""
        th = math.radians(self.direction)
        return np.array([-math.sin(th), -math.cos(th), 0.0])

    def speed_at(self, height: ArrayLike) -> Array:
        """Wind speed (m/s) at heights above the ground ``height`` (m), any shape."""
        h = np.asarray(height, float)
        if self.profile == "constant":
            return np.full(h.shape, self.speed)
        if self.profile == "power":
            ratio = np.maximum(h, 0.0) / self.reference_height
            return self.speed * ratio**self.exponent
        f = np.log(np.maximum(h, self.z0) / self.z0) / math.log(self.reference_height / self.z0)
        return self.speed * f

    def velocity(self, points: ArrayLike, terrain_height: ArrayLike = 0.0,
                 scale: float = 1.0) -> Array:
        """Wind velocity (m/s) at ``points (..., 3)`` over ground at ``terrain_height (...)``
        (both in the same length units, ``scale`` metres per unit; the height above the
        ground is ``(z - terrain_height) * scale``): ``(..., 3)``, vertical component 0."""
        p = np.asarray(points, float)
        if p.shape[-1:] != (3,):
            raise WindError(f"points: need shape (..., 3), got {p.shape}")
        h = (p[..., 2] - np.asarray(terrain_height, float)) * float(scale)
        return self.speed_at(h)[..., None] * self.unit_vector

    def to_dict(self) -> dict[str, Any]:
        """The ``[wind]`` table, every key present (defaults filled in)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> Wind:
        """Validate a ``[wind]`` table (missing keys take the defaults: calm); raises
        :class:`WindError` naming ``wind.<key>`` for unknown keys or bad values."""
        if d is None:
            return cls()
        if not isinstance(d, Mapping):
            raise WindError(f"wind: must be a table, got {d!r}")
        names = [f.name for f in fields(cls)]
        for k in d:
            if k not in names:
                raise _fail(str(k), f"unknown key (allowed: {', '.join(names)})")
        return cls(**dict(d))
