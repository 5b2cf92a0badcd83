"""What a spread engine is given: the landscape (elevation and fuel on a regular grid in
local metres), the weather (a 10-m wind and the fuel moistures) and the error raised on
bad input.

Conventions shared by every engine: ``elevation[j, i]`` is the ground at ``(x[i], y[j])``,
the cell centres, both axes increasing and evenly spaced (south row first, as
:class:`trajopt.terrains.terrain.Heightmap` holds a DEM); directions are azimuths in degrees
clockwise from north; the wind is given where forecasts give it, 10 m above the ground,
and *comes from* ``wind_from``; times are seconds, lengths metres, speeds m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.errors import InputError

from .fuels import FUEL_MODELS, fuel_grid

__all__ = ["EngineUnavailable", "Landscape", "Moisture", "SpreadError", "Weather", "midflame_wind",
           "wind_adjustment_factor"]

Array = NDArray[np.float64]

#: 20-ft (6.1 m) wind over the 10-m wind (Turner & Lawson 1978, the "1.15" rule; the
#: factor pyretechnics uses).
TEN_METRE_TO_20FT = 0.87


class SpreadError(InputError):
    """Bad input to a spread model; the message names the field and the value."""


class EngineUnavailable(SpreadError):
    """The engine a model asks for is not installed (or not the release it drives); the
    message says what to install."""


def _finite(name: str, value: float, lo: float = -math.inf, hi: float = math.inf) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SpreadError(f"{name}: must be a number, got {value!r}") from None
    if not (math.isfinite(v) and lo <= v <= hi):
        raise SpreadError(f"{name}: must be a finite number in [{lo}, {hi}], got {value!r}")
    return v


@dataclass(frozen=True)
class Moisture:
    """Fuel moistures as fractions of oven-dry weight. The defaults are Scott & Burgan's
    (2005) scenario D2L2: low dead fuel moisture, two-thirds cured herbaceous fuel."""

    dead_1h: float = 0.06
    dead_10h: float = 0.07
    dead_100h: float = 0.08
    live_herbaceous: float = 0.60
    live_woody: float = 0.90

    def __post_init__(self) -> None:
        for name in ("dead_1h", "dead_10h", "dead_100h"):
            object.__setattr__(self, name, _finite(f"moisture.{name}", getattr(self, name),
                                                   0.01, 1.0))
        for name in ("live_herbaceous", "live_woody"):
            object.__setattr__(self, name, _finite(f"moisture.{name}", getattr(self, name),
                                                   0.01, 5.0))

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        return (self.dead_1h, self.dead_10h, self.dead_100h, self.live_herbaceous,
                self.live_woody)


@dataclass(frozen=True)
class Weather:
    """A steady 10-m wind (m/s, blowing *from* ``wind_from``, degrees clockwise from north)
    and the fuel moistures. ``wind_speed`` and ``wind_from`` are numbers or grids shaped like
    the landscape's elevation (checked when a model is built)."""

    wind_speed: float | Array
    wind_from: float | Array
    moisture: Moisture = field(default_factory=Moisture)

    def __post_init__(self) -> None:
        for name in ("wind_speed", "wind_from"):
            v = getattr(self, name)
            if np.ndim(v) == 0:
                lo = 0.0 if name == "wind_speed" else -720.0
                object.__setattr__(self, name, _finite(f"weather.{name}", v, lo, 720.0))
            else:
                a = np.array(v, dtype=float)
                if a.ndim != 2 or not np.all(np.isfinite(a)):
                    raise SpreadError(f"weather.{name}: a grid must be 2-D and finite, got "
                                      f"shape {a.shape}")
                if name == "wind_speed" and np.any(a < 0):
                    raise SpreadError(f"weather.wind_speed: must be >= 0, got {a.min()}")
                a.setflags(write=False)
                object.__setattr__(self, name, a)
        if not isinstance(self.moisture, Moisture):
            raise SpreadError(f"weather.moisture: must be a Moisture, got {self.moisture!r}")

    def grids(self, shape: tuple[int, int]) -> tuple[Array, Array]:
        """(speed m/s, from-azimuth deg) as ``shape`` grids; ``SpreadError`` on a mismatch."""
        out = []
        for name in ("wind_speed", "wind_from"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim == 2 and v.shape != shape:
                raise SpreadError(f"weather.{name}: grid shape {v.shape} does not match the "
                                  f"landscape's {shape}")
            out.append(np.broadcast_to(v, shape).astype(float))
        return out[0], out[1] % 360.0


def wind_adjustment_factor(depth_ft: ArrayLike) -> Array:
    """Midflame / 20-ft wind over an unsheltered fuel bed of that depth (ft): Albini &
    Baughman (1979) in the form of Andrews (2012) RMRS-GTR-266 Eq. 6 (flame height = fuel
    depth), 1.83 / ln((20 + 0.36 H) / (0.13 H)); 0 where nothing burns (H = 0)."""
    h = np.asarray(depth_ft, dtype=float)
    safe = np.where(h > 0, h, 1.0)
    return np.where(h > 0, 1.83 / np.log((20.0 + 0.36 * safe) / (0.13 * safe)), 0.0)


def midflame_wind(wind_10m: ArrayLike, fuel: ArrayLike) -> Array:
    """The midflame wind (m/s) the Rothermel model sees under a 10-m wind (m/s) over fuel
    models ``fuel`` (numbers): 10 m -> 20 ft by :data:`TEN_METRE_TO_20FT`, then the
    unsheltered wind adjustment factor of the fuel bed's depth. pyretechnics computes the
    same internally; the ForeFire adapter feeds ForeFire this value."""
    fuel = np.asarray(fuel)
    depth = np.vectorize(lambda n: FUEL_MODELS[int(n)].depth_ft, otypes=[float])(fuel)
    return np.asarray(wind_10m, dtype=float) * TEN_METRE_TO_20FT * wind_adjustment_factor(depth)


@dataclass(frozen=True)
class Landscape:
    """Elevation (m) and surface fuel on one regular grid in local metres.

    ``x`` (``nx``) and ``y`` (``ny``) are the cell centres, increasing and evenly spaced;
    ``elevation`` is ``(ny, nx)``; ``fuel`` is one fuel model (number or code, see
    :mod:`swarm.spread.fuels`) or an ``(ny, nx)`` grid of numbers. The grid covers
    ``extent`` = the cells' outer edges.
    """

    x: Array
    y: Array
    elevation: Array
    fuel: NDArray[np.int32] | int | str = 1

    def __post_init__(self) -> None:
        axes = []
        for name in ("x", "y"):
            a = np.array(getattr(self, name), dtype=float)
            if a.ndim != 1 or len(a) < 3 or not np.all(np.isfinite(a)):
                raise SpreadError(f"landscape.{name}: need a finite 1-D axis of at least 3 "
                                  f"cell centres, got shape {a.shape}")
            step = np.diff(a)
            if np.any(step <= 0) or np.ptp(step) > 1e-6 * step.mean():
                raise SpreadError(f"landscape.{name}: cell centres must be increasing and "
                                  f"evenly spaced (steps {step.min()}..{step.max()})")
            a.setflags(write=False)
            axes.append(a)
        z = np.array(self.elevation, dtype=float)
        shape = (len(axes[1]), len(axes[0]))
        if z.shape != shape:
            raise SpreadError(f"landscape.elevation: shape {z.shape} does not match "
                              f"(len(y), len(x)) = {shape}")
        if not np.all(np.isfinite(z)):
            raise SpreadError("landscape.elevation: values must be finite (fill nodata first)")
        z.setflags(write=False)
        try:
            fuel = fuel_grid(self.fuel, shape)
        except ValueError as err:
            raise SpreadError(f"landscape.{err}") from None
        fuel.setflags(write=False)
        object.__setattr__(self, "x", axes[0])
        object.__setattr__(self, "y", axes[1])
        object.__setattr__(self, "elevation", z)
        object.__setattr__(self, "fuel", fuel)

    @property
    def shape(self) -> tuple[int, int]:
        return self.elevation.shape  # type: ignore[return-value]

    @property
    def dx(self) -> float:
        return float(self.x[1] - self.x[0])

    @property
    def dy(self) -> float:
        return float(self.y[1] - self.y[0])

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(xmin, ymin, xmax, ymax) of the cells' outer edges."""
        return (float(self.x[0] - self.dx / 2), float(self.y[0] - self.dy / 2),
                float(self.x[-1] + self.dx / 2), float(self.y[-1] + self.dy / 2))

    @cached_property
    def gradient(self) -> tuple[Array, Array]:
        """(dz/dx, dz/dy), central differences inside, one-sided at the edges."""
        gy, gx = np.gradient(self.elevation, self.dy, self.dx)
        return gx, gy

    @cached_property
    def slope(self) -> Array:
        """Slope as rise over run (tan of the slope angle)."""
        gx, gy = self.gradient
        return np.hypot(gx, gy)

    @cached_property
    def aspect(self) -> Array:
        """The azimuth the slope faces (downhill), degrees clockwise from north; 0 on flats."""
        gx, gy = self.gradient
        return np.where(self.slope > 0, (np.degrees(np.arctan2(-gx, -gy))) % 360.0, 0.0)

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """The (row, column) of the cell holding (x, y); ``SpreadError`` outside the grid."""
        x0, y0, x1, y1 = self.extent
        if not (x0 <= x < x1 and y0 <= y < y1):
            raise SpreadError(f"ignition: point ({x}, {y}) is outside the landscape "
                              f"[{x0}, {x1}) x [{y0}, {y1})")
        i = min(int((x - x0) // self.dx), len(self.x) - 1)
        j = min(int((y - y0) // self.dy), len(self.y) - 1)
        return j, i
