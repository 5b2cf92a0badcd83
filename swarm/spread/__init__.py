"""Fire that moves: surface fire spread over a DEM through one :class:`FireModel`
interface, an adapter per engine, and the paper's assessment (Eqs. 14-16) of a spreading
fire.

Engines (``docs/spread.md``): ``pyretechnics`` (EPL-2.0, the default, a core dependency)
and ``forefire`` (GPL-3.0-or-later, the cross-check, ``pip install
'fireswarm[forefire]'``). Neither is imported until a model asks for it.

    from swarm.spread import Landscape, Weather, make_model
    land = Landscape(x, y, elevation, fuel="GR2")
    fire = make_model(land, Weather(wind_speed=6.0, wind_from=270.0))
    fire.ignite(1500.0, 1500.0)
    fire.advance(3600.0)
    fire.perimeter()            # shapely MultiPolygon, local metres

This package takes plain numpy inputs and imports nothing from the rest of ``swarm`` or
``trajopt``.
"""

from __future__ import annotations

from typing import Any

from .assessment import (
    INTENSITY_ANCHORS,
    SpreadAssessment,
    assess_spread,
    severity_from_intensity,
)
from .base import FireModel, GridFireModel, burnt_mask, rate_from_arrival, region_polygons
from .fuels import FUEL_MODELS, FuelModel, fuel_number
from .inputs import (
    EngineUnavailable,
    Landscape,
    Moisture,
    SpreadError,
    Weather,
    midflame_wind,
    wind_adjustment_factor,
)

__all__ = [
    "DEFAULT_ENGINE", "ENGINES", "EngineUnavailable", "FUEL_MODELS", "FireModel", "FuelModel",
    "GridFireModel", "INTENSITY_ANCHORS", "Landscape", "Moisture", "SpreadAssessment",
    "SpreadError", "Weather", "assess_spread", "burnt_mask", "engine_available",
    "fuel_number", "make_model", "midflame_wind", "rate_from_arrival", "region_polygons",
    "severity_from_intensity", "wind_adjustment_factor",
]

#: The engines by name, with the extra that installs each.
ENGINES = {"pyretechnics": "spread", "forefire": "forefire"}
#: The engine a model uses unless told otherwise.
DEFAULT_ENGINE = "pyretechnics"


def _engine_class(engine: str) -> type[GridFireModel]:
    if engine == "pyretechnics":
        from .pyretechnics_engine import PyretechnicsModel

        return PyretechnicsModel
    if engine == "forefire":
        from .forefire_engine import ForeFireModel

        return ForeFireModel
    raise SpreadError(f"engine: must be one of {sorted(ENGINES)}, got {engine!r}")


def make_model(landscape: Landscape, weather: Weather, engine: str = DEFAULT_ENGINE,
               **options: Any) -> GridFireModel:
    """A :class:`FireModel` on ``engine`` (``EngineUnavailable`` if it is not installed);
    ``options`` go to the adapter (``start_time`` and the engine's own settings)."""
    return _engine_class(engine)(landscape, weather, **options)


def engine_available(engine: str) -> bool:
    """Whether ``engine`` is installed in the release its adapter drives."""
    cls = _engine_class(engine)
    try:
        cls.check_installed()
    except EngineUnavailable:
        return False
    return True
