"""The paper's fire assessment (Eqs. 14-16) of a spreading fire at time t.

- **A_f(t)** is the area inside the engine's perimeter at t, in m^2 of the local frame (the
  mission converts a georeferenced perimeter to lat/lon and a geodesic area elsewhere).
- **S_f(t)** maps the fire's head fire-line intensity at t onto the paper's severity
  scale. The paper's S_f is the highest point of the fire's hill (37-80 in Table 3, in a
  0-100 box): a 0-100 scale on which larger means harder to control. The fire-line
  intensity I (Byram 1959, kW/m) is the measure fire behaviour analysts read for exactly
  that: the fire characteristics chart (Andrews & Rothermel 1982; Andrews, Heinsch &
  Schelvan 2011, RMRS-GTR-253) splits it at 346 kW/m (100 Btu/ft/s: hand crews can hold
  the head), 1730 kW/m (500: equipment needed), 3460 kW/m (1000: control problems,
  torching, spotting). :data:`INTENSITY_ANCHORS` puts those boundaries at 25, 50 and 75,
  and 100 at 10,000 kW/m (2,900 Btu/ft/s, an intensity only crown fires reach, so every
  surface fire lies on the scale), and interpolates linearly between them: monotone, 0
  for no fire, 100 from 10 MW/m on.
  I is the largest intensity recorded on the fire's front at t (the burnt cells next to
  unburnt ones), the analogue of Eq. 15's max over the fire's region.
- **F(t)** = A_f(t) x S_f(t) (Eq. 16).

This applies to spreading fires only: a static scenario's fires keep the grid, region or
outline methods of ``swarm.fires.fire`` and Table 3 stays exact.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from shapely.geometry import MultiPolygon, mapping

from trajopt.base.errors import InputError

from .base import FireModel

__all__ = ["INTENSITY_ANCHORS", "SpreadAssessment", "assess_spread", "front_cells",
           "severity_from_intensity"]

#: (fire-line intensity kW/m, S_f): the fire characteristics chart's class boundaries.
INTENSITY_ANCHORS: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (346.0, 25.0), (1730.0, 50.0), (3460.0, 75.0), (10000.0, 100.0))


def severity_from_intensity(intensity: ArrayLike) -> float | NDArray[np.float64]:
    """S_f on the paper's 0-100 scale for a fire-line intensity (kW/m); see the module
    docstring. NaN stays NaN; negative intensities are refused."""
    i = np.asarray(intensity, dtype=float)
    if np.any(i < 0):
        raise InputError(f"intensity: must be >= 0 kW/m, got {np.min(i)}")
    xs, ys = zip(*INTENSITY_ANCHORS)
    s = np.interp(i, xs, ys)
    s = np.where(np.isnan(i), np.nan, s)
    return float(s) if s.ndim == 0 else s


def front_cells(burnt: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """Burnt cells with an unburnt 4-neighbour inside the grid: where the front is."""
    b = np.asarray(burnt, dtype=bool)
    unburnt = ~b
    near = np.zeros_like(b)
    near[1:, :] |= unburnt[:-1, :]
    near[:-1, :] |= unburnt[1:, :]
    near[:, 1:] |= unburnt[:, :-1]
    near[:, :-1] |= unburnt[:, 1:]
    return b & near


@dataclass(frozen=True)
class SpreadAssessment:
    """One spreading fire at ``time`` (s): ``area`` A_f (m^2), ``severity`` S_f (0-100),
    ``control`` F = A_f x S_f, the head ``intensity`` (kW/m) and ``rate_of_spread`` (m/s)
    on the front that gave them, and the ``perimeter`` (local metres)."""

    time: float
    area: float
    severity: float
    control: float
    intensity: float
    rate_of_spread: float
    perimeter: MultiPolygon

    def to_dict(self) -> dict[str, Any]:
        """Plain values; the perimeter as a GeoJSON geometry in local metres."""
        return {"time": self.time, "area": self.area, "severity": self.severity,
                "control": self.control, "intensity": self.intensity,
                "rate_of_spread": self.rate_of_spread, "method": "spread",
                "perimeter": mapping(self.perimeter)}


def assess_spread(model: FireModel, t: float | None = None) -> SpreadAssessment:
    """A_f, S_f and F of the fire ``model`` at ``t`` (default: its current time)."""
    t = model.time if t is None else float(t)
    perimeter = model.perimeter(t)
    burnt = model.burnt(t)
    front = front_cells(burnt)
    intensity, ros = model.fireline_intensity(), model.rate_of_spread()
    for where in (front, burnt):  # the front, else (only ignitions there) any burnt cell
        known = where & np.isfinite(intensity)
        if known.any():
            i_max = float(intensity[known].max())
            r_max = float(np.nanmax(np.where(known, ros, np.nan)))
            break
    else:
        i_max = r_max = 0.0
    severity = float(severity_from_intensity(i_max))
    area = float(perimeter.area)
    return SpreadAssessment(time=t, area=area, severity=severity, control=area * severity,
                            intensity=i_max, rate_of_spread=r_max, perimeter=perimeter)
