"""The default spread engine: pyretechnics (SIG / Pyregence, EPL-2.0), an Eulerian
level-set solver of Rothermel's (1972) surface fire with Albini's (1976) revisions,
elliptical spread after Anderson (1983) and Byram's fire-line intensity.

pyretechnics keeps its whole state in numpy arrays (the level-set field ``phi``, the time
of arrival, the fire-line intensity and rate of spread of each cell as the front crossed
it), so advancing is one call per interval, a copy is a copy of the arrays and a restart
from an observed perimeter is a new ``phi``: the signed distance to the perimeter in
cells, clipped to [-1, 1], negative inside (an observed burnt raster gives -1 / +1).

Supported release: 2024.11.7, the pure-Python wheel (installs with any numpy). 2026.8.10 is
compiled and ~700x faster but pins numpy ~= 1.26 and scipy ~= 1.12 (docs/spread.md);
2026.10.20 and later are licensed for non-commercial use only and must not be used.
"""

from __future__ import annotations

import logging

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon

from .base import GridFireModel, region_polygons
from .inputs import EngineUnavailable, Landscape, SpreadError, Weather

__all__ = ["PyretechnicsModel", "SUPPORTED_VERSION", "installed_version"]

log = logging.getLogger(__name__)

#: The pyretechnics release this adapter drives (its pure-Python API).
SUPPORTED_VERSION = "2024.11.7"
#: One band far longer than any fire: the inputs are steady between set_weather calls.
_BAND_MINUTES = 1.0e9
#: pyretechnics' own name for Anderson (1983)'s length-to-breadth ratio (BehavePlus's).
LW_MODELS = ("behave", "rothermel")


def installed_version() -> str | None:
    """The installed pyretechnics version, or None."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("pyretechnics")
    except PackageNotFoundError:
        return None


def _import():
    v = installed_version()
    if v is None:
        raise EngineUnavailable("engine: 'pyretechnics' is not installed; "
                                f"pip install 'pyretechnics=={SUPPORTED_VERSION}'")
    if v != SUPPORTED_VERSION:  # another API (2026.8.10) or another licence (>= 2026.10.20)
        raise EngineUnavailable(f"engine: pyretechnics {v} is installed; this adapter drives "
                                f"{SUPPORTED_VERSION} (pip install "
                                f"'pyretechnics=={SUPPORTED_VERSION}')")
    try:
        import pyretechnics.eulerian_level_set as els
        from pyretechnics.space_time_cube import SpaceTimeCube
    except ImportError as err:  # installed but broken
        raise EngineUnavailable(f"engine: pyretechnics {v} does not import: {err}") from None
    if not isinstance(els.fm, _Memo):
        els.fm = _Memo(els.fm, "moisturize")
        els.sf = _Memo(els.sf, "calc_surface_fire_behavior_no_wind_no_slope")
    return els, SpaceTimeCube


class _Memo:
    """A module seen through a memo of one of its pure functions, for pyretechnics' level
    set (its own "TODO: Memoize calc_surface_fire_behavior_no_wind_no_slope"): the level set
    moisturizes the fuel model and recomputes its no-wind, no-slope behaviour for every
    burning cell at every step, the same values wherever fuel and moistures are the same.
    The arguments are keyed by identity (the fuel table's models, the memo's own results)
    and value (moistures, adjustments); the results are the function's own objects, which
    the level set only reads. At most :attr:`SIZE` entries (then it starts again)."""

    SIZE = 4096

    def __init__(self, module, name: str):
        self._module, self._name, self._memo = module, name, {}
        self._f = getattr(module, name)

    def __getattr__(self, attr):
        if attr == self._name:
            return self._call
        return getattr(self._module, attr)

    def _call(self, obj, arg):
        key = (id(obj), tuple(arg) if isinstance(arg, list) else arg)
        hit = self._memo.get(key)
        if hit is not None and hit[0] is obj:
            return hit[1]
        if len(self._memo) >= self.SIZE:
            self._memo.clear()
        out = self._f(obj, arg)
        self._memo[key] = (obj, out)  # obj kept alive: its id stays its own
        return out


class PyretechnicsModel(GridFireModel):
    """A fire spread by pyretechnics (see the module docstring).

    ``lw_ratio`` is the length-to-breadth model of the spread ellipse: ``"behave"``,
    Anderson (1983) capped at 8 (BehavePlus's and the default), or ``"rothermel"``,
    1 + 0.25 U_eff (mph) from Rothermel (1991). ``wind_limit`` applies Rothermel's (1972)
    cap of the effective wind at 0.9 I_R ft/min. ``cfl`` is the most cells the front may
    cross in one internal step (pyretechnics' ``max_cells_per_timestep``).
    """

    engine = "pyretechnics"
    _mutable = GridFireModel._mutable + ("_out",)

    def __init__(self, landscape: Landscape, weather: Weather, *, start_time: float = 0.0,
                 lw_ratio: str = "behave", wind_limit: bool = True, cfl: float = 0.4):
        self._els, self._Cube = _import()
        if lw_ratio not in LW_MODELS:
            raise SpreadError(f"lw_ratio: must be one of {LW_MODELS}, got {lw_ratio!r}")
        if not (isinstance(cfl, (int, float)) and 0 < cfl <= 1):
            raise SpreadError(f"cfl: must be in (0, 1], got {cfl!r}")
        self.lw_ratio, self.wind_limit, self.cfl = lw_ratio, bool(wind_limit), float(cfl)
        super().__init__(landscape, weather, start_time=start_time)
        shape = landscape.shape
        self._out = {
            "phi": np.ones(shape),
            "fire_type": np.zeros(shape, dtype=np.uint8),
            "spread_rate": np.full(shape, np.nan),
            "spread_direction": np.full(shape, np.nan),
            "fireline_intensity": np.full(shape, np.nan),
            "flame_length": np.full(shape, np.nan),
            "time_of_arrival": np.full(shape, -1.0),
        }
        self._cubes = self._build_cubes()

    @classmethod
    def check_installed(cls) -> None:
        """``EngineUnavailable`` unless pyretechnics is installed in the supported release."""
        _import()

    def _build_cubes(self) -> dict:
        land, cube = self.landscape, self._Cube
        shape = (1, *land.shape)
        speed, wind_from = self.weather.grids(land.shape)
        m = self.weather.moisture

        def c(v):
            return cube(shape, v if np.ndim(v) == 0 else np.ascontiguousarray(v))

        return {
            "slope": c(land.slope),
            "aspect": c(land.aspect),
            "fuel_model": c(land.fuel.astype(np.int64)),
            "canopy_cover": c(0.0),
            "canopy_height": c(0.0),
            "canopy_base_height": c(0.0),
            "canopy_bulk_density": c(0.0),
            "wind_speed_10m": c(speed * 3.6),  # km/h
            "upwind_direction": c(wind_from),
            "fuel_moisture_dead_1hr": c(m.dead_1h),
            "fuel_moisture_dead_10hr": c(m.dead_10h),
            "fuel_moisture_dead_100hr": c(m.dead_100h),
            "fuel_moisture_live_herbaceous": c(m.live_herbaceous),
            "fuel_moisture_live_woody": c(m.live_woody),
            "foliar_moisture": c(1.0),
        }

    def _weather_changed(self) -> None:
        self._cubes = self._build_cubes()

    def _minutes(self, t: float) -> float:
        return (t - self.start_time) / 60.0

    def _run_to(self, t: float) -> None:
        land = self.landscape
        start, duration = self._minutes(self._time), (t - self._time) / 60.0
        result = self._els.spread_fire_with_phi_field(
            self._cubes, self._out, (_BAND_MINUTES, land.dy, land.dx), start, duration,
            use_wind_limit=self.wind_limit, surface_lw_ratio_model=self.lw_ratio,
            max_cells_per_timestep=self.cfl, buffer_width=3, spot_ignitions={},
            spot_config=None)
        self._out = result["output_matrices"]
        toa = self._out["time_of_arrival"]
        seconds = np.where(toa >= 0, self.start_time + 60.0 * toa, np.inf)
        self._record(seconds, self._out["spread_rate"] / 60.0, self._out["fireline_intensity"])

    def _ignite_cells(self, cells: list[tuple[int, int]]) -> None:
        for j, i in cells:
            self._out["phi"][j, i] = -1.0
            self._out["time_of_arrival"][j, i] = self._minutes(self._time)

    def _reset_to(self, mask: NDArray[np.bool_], geom: MultiPolygon, t: float) -> None:
        land = self.landscape
        if geom.is_empty:
            phi = np.where(mask, -1.0, 1.0)
        else:
            X, Y = np.meshgrid(land.x, land.y)
            dist = shapely.distance(geom.boundary, shapely.points(X, Y))
            phi = np.clip(np.where(mask, -dist, dist) / min(land.dx, land.dy), -1.0, 1.0)
            phi = np.where(mask, np.minimum(phi, -1e-6), np.maximum(phi, 1e-6))
        self._out["phi"] = phi
        toa = np.where(np.isfinite(self._toa), (self._toa - self.start_time) / 60.0, -1.0)
        self._out["time_of_arrival"] = toa
        for name in ("spread_rate", "spread_direction", "fireline_intensity", "flame_length"):
            self._out[name] = np.where(mask, self._out[name], np.nan)
        self._out["fire_type"] = np.where(mask, self._out["fire_type"], 0).astype(np.uint8)

    def _front(self) -> MultiPolygon:
        land = self.landscape
        return region_polygons(self._out["phi"], 0.0, land.x, land.y)
