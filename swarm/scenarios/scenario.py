"""Scenarios: an Environment, the start, the fires and planner settings; TOML/JSON files, built-ins.

The file format is described in ``docs/scenario-format.md`` (TOML; JSON with the same keys
also loads)::

    name = "yan2024"
    units = "m"                 # optional
    scale = 1.0                 # optional, metres per unit
    [workspace]  lower = [0, 0, 0]  upper = [100, 100, 100]
    [terrain]    kind = "gaussian_hills"  base = 0.0
                 hills = [{ center = [25, 45], height = 67, spread = [7, 8] }, ...]
                 # or kind = "heightmap" with x = [...], y = [...], heights = [[...], ...]
                 # (heights[j][i] at (x[i], y[j])), or kind = "geotiff" with
                 # file = "dem.tif" (relative to the scenario file), optional band = 1,
                 # nodata = "fill" | "error", nodata_value, cell; a DEM with a CRS is warped
                 # into metres east/north of an origin and [workspace] becomes optional
                 # (docs/real-terrain.md, swarm/scenarios/georef.py)
    [start]      position = [0, 0, 0]    # or latlon = [lat, lon] + agl = metres (georeferenced)
    [[fires]]    name = "F1"  position = [44, 59, 30]  hill = 0   # hill optional
                 # or latlon/agl; optional perimeter_latlon | perimeter | area, severity
    [planner]    clearance = 0.5   # optional, and the other PlannerSettings keys
    [geo]        origin = [lat, lon, alt]   # optional: WGS84 degrees and metres of (0, 0, 0)
    [vehicle]    kind = "multirotor"  max_speed = 12.0 ...   # optional, SI units
                 (trajopt.motion.vehicle.Vehicle; docs/vehicle-and-trajectories.md)
    [fleet]      size = 20  base = [[0, 0, 0]]  separation = 3.0  assess_time = 30.0
                 # optional (docs/swarm.md); base_latlon = [[lat, lon], ...] instead of base
    [wind]       speed = 5.0  direction = 270  profile = "power"   # optional, calm default
                 (trajopt.motion.wind.Wind; docs/vehicle-energy-wind.md)
    [spread]     fuel = "GR2"  wind_speed = 6.0  wind_from = 225.0  horizon = 7200.0
                 replan_interval = 600.0   # optional: fires that spread (docs/monitor.md);
                 # engine, fuel_file, moisture = {...}, start_time, window, cell, truth = {...}
    [sensor]     fov = 60.0  altitude = 120.0   # optional: the members' footprint

Everything is validated when loaded; a bad file raises :class:`ScenarioError` (a
``ValueError``) whose one-line message names the key and the value.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from trajopt.base.defaults import CLEARANCE, N_UAVS, N_WAYPOINTS, PRESET, PSO_SAMPLES
from trajopt.feasibility.environment import Environment, Workspace
from trajopt.motion.vehicle import Vehicle, VehicleError
from trajopt.motion.wind import Wind, WindError
from trajopt.terrains.terrain import GaussianHills, Heightmap, Hill, is_dem, terrain_ground

from .errors import ScenarioError

__all__ = [
    "Fire",
    "Fleet",
    "PlannerSettings",
    "Scenario",
    "ScenarioError",
    "Sensor",
    "SpreadSettings",
    "builtin_names",
    "load_scenario",
    "random_scenario",
    "GROUND_TOL",
    "GROUND_RTOL",
    "LIMITS",
    "UNIT_METRES",
]

#: How far below the terrain a start or fire may sit and still be "on the ground": the
#: larger of GROUND_TOL (absolute, length units) and GROUND_RTOL x the workspace's height
#: (1 mm in the paper's 100 m box). A point that low is placed on the ground (its z lifted
#: to the terrain), so that the leg's own clearance check sees it on the surface; a
#: Gaussian hill's tail (1e-4 at a corner of an 8-hill scenario) is then no error.
GROUND_TOL = 1e-6
GROUND_RTOL = 1e-5

#: Sane bounds of the settings, named in the error when exceeded (memory and run time grow
#: with them: one PSO iteration holds particles x samples x 3 floats per leg).
LIMITS = {
    "coordinate": 1e9,          # |any length| in the file (workspace, positions, terrain)
    "fires": 100,               # fires per scenario (one leg each, and the dispatch's routes
    #                             to each: 100 fires plan in 55 s on flat ground, measured)
    "planner.waypoints": 50,
    "planner.particles": 10_000,
    "planner.iterations": 100_000,
    "planner.samples": 100_000,
    "particles x samples": 10_000_000,  # floats x 3 in one swarm evaluation (240 MB)
    # the PSO's path samples evaluated per leg (the paper's 50 x 100 x 100 = 500,000; up to
    # 9 x more when the dense check makes it retry): its time
    "particles x iterations x samples": 1_000_000_000,
}

#: Metres per unit of the unit names that mean a fixed length; ``scale`` must agree with
#: them (any other ``units`` name is a free label and ``scale`` says what it is).
UNIT_METRES = {"m": 1.0, "km": 1000.0, "ft": 0.3048}


# --------------------------------------------------------------------------------------------
# value types


@dataclass(frozen=True)
class Fire:
    """A fire point ``position = (x, y, z)``; ``hill`` indexes the terrain's hills (Table 3).

    A real fire may carry its outline, ``perimeter`` (local ``(x, y)`` vertices) or
    ``perimeter_latlon`` (WGS84 ``(lat, lon)``), or its ``area`` (m^2), and its ``severity``
    S_f: the assessment then uses them (:mod:`swarm.fires.fire`, docs/real-terrain.md).
    """

    name: str
    position: tuple[float, float, float]
    hill: int | None = None
    perimeter: tuple[tuple[float, float], ...] | None = None
    perimeter_latlon: tuple[tuple[float, float], ...] | None = None
    area: float | None = None
    severity: float | None = None
    ignition_time: float | None = None  # s on the [spread] clock: when a spreading fire starts

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"name": self.name, "position": list(self.position)}
        if self.hill is not None:
            d["hill"] = self.hill
        for k in ("perimeter", "perimeter_latlon"):
            if getattr(self, k) is not None:
                d[k] = [list(p) for p in getattr(self, k)]
        for k in ("area", "severity", "ignition_time"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        return d


@dataclass(frozen=True)
class PlannerSettings:
    """The ``[planner]`` table. Clearance is the margin above terrain between the endpoints;
    ``clearance_ramp`` the distance over which it ramps up from the endpoints (default
    ``max(4 * clearance, 1)``); ``waypoints`` the free points per PSO path (paper: 3);
    ``preset`` the PSO preset; ``particles``/``iterations`` override the preset's;
    ``samples`` the penalty samples per path."""

    clearance: float = CLEARANCE
    clearance_ramp: float | None = None
    waypoints: int = N_WAYPOINTS
    preset: str = PRESET
    particles: int | None = None
    iterations: int | None = None
    samples: int = PSO_SAMPLES

    def to_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if v is not None}


@dataclass(frozen=True)
class Fleet:
    """The ``[fleet]`` table (docs/swarm.md): the member UAVs that answer the fires.

    ``size`` is the fleet allocated over the fires (the ``--uavs`` default; the locating UAV
    flies besides them); ``base`` the points ``((x, y, z), ...)`` where members wait (empty:
    the scenario's start); ``separation`` the distance (scenario units) any two UAVs keep at
    every instant; ``assess_time`` the seconds the locator spends assessing a fire before
    its members are dispatched.
    """

    size: int = N_UAVS
    base: tuple[tuple[float, float, float], ...] = ()
    separation: float = 3.0
    assess_time: float = 30.0

    def __post_init__(self) -> None:
        if isinstance(self.size, bool) or not isinstance(self.size, (int, np.integer)) \
                or self.size < 1:
            raise ScenarioError(f"fleet.size: must be an integer >= 1, got {self.size!r}")
        sep = self.separation
        if isinstance(sep, bool) or not isinstance(sep, (int, float)) or not (
                math.isfinite(sep) and sep > 0):
            raise ScenarioError(f"fleet.separation: must be a positive number, got {sep!r}")
        at = self.assess_time
        if isinstance(at, bool) or not isinstance(at, (int, float)) or not (
                math.isfinite(at) and at >= 0):
            raise ScenarioError(f"fleet.assess_time: must be a number >= 0, got {at!r}")
        base = tuple(tuple(float(c) for c in b) for b in self.base)
        if any(len(b) != 3 or not all(math.isfinite(c) for c in b) for b in base):
            raise ScenarioError(f"fleet.base: need finite [x, y, z] points, got {self.base!r}")
        object.__setattr__(self, "size", int(self.size))
        object.__setattr__(self, "separation", float(sep))
        object.__setattr__(self, "assess_time", float(at))
        object.__setattr__(self, "base", base)

    def to_dict(self) -> dict[str, Any]:
        return {"size": self.size, "base": [list(b) for b in self.base],
                "separation": self.separation, "assess_time": self.assess_time}


MOISTURE_KEYS = ("dead_1h", "dead_10h", "dead_100h", "live_herbaceous", "live_woody")


@dataclass(frozen=True)
class SpreadSettings:
    """The ``[spread]`` table (docs/monitor.md): the fires spread over the terrain.

    ``engine`` (:data:`swarm.spread.ENGINES`); ``fuel`` one fuel model (number or code,
    :mod:`swarm.spread.fuels`) or ``fuel_file``, a GeoTIFF of fuel model numbers on the
    DEM's own grid; the 10-m wind ``wind_speed`` (m/s) coming from ``wind_from`` (degrees
    from north); ``moisture`` (fractions, :data:`MOISTURE_KEYS`, defaults D2L2); the clock:
    ``start_time``, ``horizon`` (s after the start) and ``replan_interval`` (s); the grid
    the fire burns on: ``window`` (m of margin around the fires, None: the whole terrain)
    and ``cell`` (m, None: the DEM's cell, or 1/100 of the workspace's side on analytic
    terrain); ``truth``: the twin experiment's "true" weather (``wind_speed``,
    ``wind_from``, ``moisture``), None to draw it from the seed."""

    fuel: int | str = "GR2"
    fuel_file: str | None = None
    engine: str = "pyretechnics"
    wind_speed: float = 5.0
    wind_from: float = 270.0
    moisture: tuple[tuple[str, float], ...] = ()
    start_time: float = 0.0
    horizon: float = 7200.0
    replan_interval: float = 600.0
    window: float | None = None
    cell: float | None = None
    truth: tuple[tuple[str, Any], ...] | None = None

    @property
    def cycles(self) -> int:
        """Replanning cycles over the horizon (the last may be shorter)."""
        return max(1, int(math.ceil(self.horizon / self.replan_interval - 1e-9)))

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {"engine": self.engine}
        if self.fuel_file is not None:
            d["fuel_file"] = self.fuel_file
        else:
            d["fuel"] = self.fuel
        d.update(wind_speed=self.wind_speed, wind_from=self.wind_from,
                 start_time=self.start_time, horizon=self.horizon,
                 replan_interval=self.replan_interval)
        if self.moisture:
            d["moisture"] = dict(self.moisture)
        for k in ("window", "cell"):
            if getattr(self, k) is not None:
                d[k] = getattr(self, k)
        if self.truth is not None:
            d["truth"] = {k: (dict(x) if k == "moisture" else x) for k, x in self.truth}
        return d


@dataclass(frozen=True)
class Sensor:
    """The ``[sensor]`` table: a downward camera of full cone angle ``fov`` (degrees) flown
    ``altitude`` metres above the ground. Its footprint on flat ground is a disc of radius
    :attr:`footprint` = altitude x tan(fov / 2) (m)."""

    fov: float = 60.0
    altitude: float = 120.0

    @property
    def footprint(self) -> float:
        return self.altitude * math.tan(math.radians(self.fov) / 2.0)

    def to_dict(self) -> dict[str, Any]:
        return {"fov": self.fov, "altitude": self.altitude}


@dataclass(frozen=True, eq=False)
class Scenario:
    """A complete problem: the world (:class:`Environment`), the start, the fires, settings.

    ``start`` and fire positions are 3-tuples in the scenario's length ``units``; ``scale``
    is metres per unit. Every length the library returns (path lengths, clearances,
    mission.json's coordinates) is in scenario units; :meth:`to_metres` converts, and
    :attr:`length_unit` is the label to show beside such a number (``docs/scenario-format.md``,
    "Units"). ``geo_origin`` = (latitude, longitude, altitude) in
    WGS84 degrees and metres of the local point (0, 0, 0), with x east, y north, z up.
    """

    name: str
    environment: Environment
    start: tuple[float, float, float]
    fires: tuple[Fire, ...]
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    units: str = "m"
    scale: float = 1.0
    geo_origin: tuple[float, float, float] | None = None
    vehicle: Vehicle = field(default_factory=Vehicle)
    fleet: Fleet = field(default_factory=Fleet)
    wind: Wind = field(default_factory=Wind)
    spread: SpreadSettings | None = None
    sensor: Sensor | None = None

    @property
    def terrain(self) -> GaussianHills | Heightmap:
        return self.environment.terrain

    @property
    def workspace(self) -> Workspace:
        return self.environment.workspace

    @property
    def length_unit(self) -> str:
        """The label of a length in scenario units: ``"m"`` when a unit is a metre, else the
        unit's name with its size, e.g. ``"unit (= 20 m)"`` for ``scale = 20``."""
        if self.units == "m" and self.scale == 1.0:
            return "m"
        return f"{self.units} (= {self.scale:g} m)"

    def to_metres(self, length: Any) -> Any:
        """A length (a number or an array) in scenario units converted to metres (x ``scale``)."""
        return np.asarray(length, float) * self.scale if not np.isscalar(length) else float(
            length) * self.scale

    @property
    def frame(self):
        """The :class:`trajopt.terrains.geo.LocalFrame` of the scenario (a DEM's own, else the ENU
        frame of ``[geo] origin``), or None without a georeference."""
        from .georef import scenario_frame

        return scenario_frame(self)

    def fire(self, name: str) -> Fire:
        for f in self.fires:
            if f.name == name:
                return f
        raise KeyError(name)

    def waypoints_sequence(self) -> list[tuple[str, np.ndarray]]:
        """The mission order: ``[("start", S), ("F1", F1), ...]`` (Fig. 6)."""
        return [("start", np.asarray(self.start))] + [
            (f.name, np.asarray(f.position)) for f in self.fires
        ]

    def to_dict(self) -> dict[str, Any]:
        """The scenario in file form (the keys of ``docs/scenario-format.md``)."""
        d = {
            "name": self.name,
            "units": self.units,
            "scale": self.scale,
            "workspace": self.workspace.to_dict(),
            "terrain": self.terrain.to_dict(),
            "start": {"position": list(self.start)},
            "fires": [f.to_dict() for f in self.fires],
            "planner": self.planner.to_dict(),
        }
        if self.geo_origin is not None:
            frame = self.frame
            d["geo"] = {"origin": list(self.geo_origin)} if frame is None else frame.to_dict()
        d["vehicle"] = self.vehicle.to_dict()
        d["fleet"] = self.fleet.to_dict()
        d["wind"] = self.wind.to_dict()
        if self.spread is not None:
            d["spread"] = self.spread.to_dict()
        if self.sensor is not None:
            d["sensor"] = self.sensor.to_dict()
        return d

    @property
    def in_wind(self) -> dict[str, Any]:
        """``{"wind": Wind, "terrain": height(x, y)}``, the keywords with which
        :func:`trajopt.motion.timing.time_parametrize`,
        :func:`trajopt.motion.trajectory.check_limits` and :func:`trajopt.motion.energy.energy_wh`
        see this scenario's wind over its terrain; ``{}`` when calm."""
        if self.wind.calm:
            return {}
        return {"wind": self.wind, "terrain": self.terrain.height}

    @property
    def wind_max(self) -> float:
        """The largest wind speed (m/s) inside the workspace: at its ceiling above the lowest
        ground (a profile's speed grows with height), 0 when calm."""
        if self.wind.calm:
            return 0.0
        ws = self.workspace
        return float(self.wind.speed_at((ws.hi[2] - ws.lo[2]) * self.scale))

    @property
    def ground_speed_max(self) -> float:
        """The largest ground speed (m/s) a UAV of this scenario reaches: the airspeed limit
        ``vehicle.max_speed`` in the strongest wind of the workspace (:attr:`wind_max`) blowing
        along its track, :func:`trajopt.motion.timing.ground_speed_bound` (``max_speed + wind_max``;
        ``max_speed`` when calm). Every speed bound of the separation scheme, the reservation
        table and the preflight estimates is this one (docs/vehicle-energy-wind.md)."""
        from trajopt.motion.timing import ground_speed_bound

        e = np.array([1.0, 0.0, 0.0])
        return float(ground_speed_bound(e, self.wind_max * e, self.vehicle.max_speed))

    def weather(self, moisture: Any = None) -> Any:
        """The scenario's ``[wind]`` as the spread engine's :class:`swarm.spread.inputs.Weather`:
        the wind's speed at the 10 m the fire models read (its profile evaluated there) and
        its direction, so the fire and the fleet feel the same wind (docs/spread.md).
        ``moisture`` is a :class:`swarm.spread.inputs.Moisture` (default: the engine's)."""
        from ..spread import Moisture, Weather

        return Weather(wind_speed=float(self.wind.speed_at(10.0)),
                       wind_from=self.wind.direction,
                       moisture=Moisture() if moisture is None else moisture)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], source: str = "scenario",
                  base_dir: str | FilePath | None = None) -> Scenario:
        """Validate and build (raises :class:`ScenarioError` naming the key); ``base_dir``
        resolves a GeoTIFF terrain's relative ``file``."""
        return _parse(d, source, base_dir)

    def to_toml(self) -> str:
        return _to_toml(self.to_dict())

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def replace(self, **changes: Any) -> Scenario:
        """A copy with fields changed (re-validated)."""
        return _parse(replace(self, **changes).to_dict(), self.name)


# --------------------------------------------------------------------------------------------
# loading


def builtin_names() -> list[str]:
    """Names of the scenarios shipped with the package (``yan2024``, ...)."""
    files = resources.files("swarm").joinpath("data")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml"))


def load_scenario(spec: str | FilePath | Mapping[str, Any] = "yan2024") -> Scenario:
    """A scenario from a built-in name, a ``.toml``/``.json`` file, or a mapping."""
    from ..runtime.fileio import MAX_DEPTH, MAX_SCENARIO_BYTES, nested_deeper_than, read_text

    if isinstance(spec, Mapping):
        if nested_deeper_than(dict(spec), MAX_DEPTH):
            raise ScenarioError(f"scenario: lists or tables nested deeper than {MAX_DEPTH} "
                                "levels (a scenario is a few levels deep)")
        return _parse(spec, "scenario")
    s = str(spec)
    if not s.strip():
        raise ScenarioError("scenario: empty name (give a built-in name such as 'yan2024' or "
                            "a .toml/.json file)")
    if s in builtin_names():
        data = resources.files("swarm").joinpath("data")
        text = data.joinpath(f"{s}.toml").read_text(encoding="utf-8")
        return _parse(_loads(text, "toml", s), s, FilePath(str(data)))
    p = FilePath(s)
    if not p.exists():
        raise ScenarioError(
            f"scenario: no file {s!r} and no built-in of that name (built-ins: "
            f"{', '.join(builtin_names())})"
        )
    if p.is_dir():
        raise ScenarioError(f"scenario: {s!r} is a folder, not a scenario file")
    text = read_text(p, p.name, MAX_SCENARIO_BYTES, ScenarioError)
    kind = "json" if p.suffix.lower() == ".json" else "toml"
    return _parse(_loads(text, kind, p.name), p.name, p.parent)


def _loads(text: str, kind: str, source: str) -> dict[str, Any]:
    """``text`` parsed (:func:`swarm.runtime.fileio.loads`: valid, not nested too deeply) as a
    table."""
    from ..runtime.fileio import loads

    d = loads(text, kind, source, ScenarioError)
    if not isinstance(d, dict):
        raise ScenarioError(f"{source}: the top level must be a table")
    return d


# --------------------------------------------------------------------------------------------
# validation


class _V:
    """Small validators that raise ScenarioError('<source>: <key>: <problem>, got <value>')."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, problem: str, value: Any = ...) -> ScenarioError:
        got = "" if value is ... else f", got {_show(value)}"
        return ScenarioError(f"{self.source}: {key}: {problem}{got}")

    def table(self, d: Any, key: str, allowed: Sequence[str], required: Sequence[str] = ()):
        if not isinstance(d, Mapping):
            raise self.fail(key or "top level", "must be a table", d)
        for k in d:
            if k not in allowed:
                where = f"{key}.{k}" if key else str(k)
                raise self.fail(where, f"unknown key (allowed: {', '.join(allowed)})")
        for k in required:
            if k not in d:
                raise self.fail(f"{key}.{k}" if key else k, "is required")
        return d

    def number(self, v: Any, key: str, *, positive: bool = False, nonneg: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(key, "must be a number", v)
        x = float(v)
        if not math.isfinite(x):
            raise self.fail(key, "must be finite", v)
        if abs(x) > LIMITS["coordinate"]:
            raise self.fail(key, f"must be at most {LIMITS['coordinate']:g} in magnitude", v)
        if positive and x <= 0:
            raise self.fail(key, "must be positive", v)
        if nonneg and x < 0:
            raise self.fail(key, "must be >= 0", v)
        return x

    def integer(self, v: Any, key: str, lo: int | None = None, hi: int | None = None) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.fail(key, "must be an integer", v)
        if lo is not None and v < lo:
            raise self.fail(key, f"must be >= {lo}", v)
        if hi is not None and v > hi:
            raise self.fail(key, f"must be <= {hi}", v)
        return int(v)

    def string(self, v: Any, key: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(key, "must be a non-empty string", v)
        return v

    def vector(self, v: Any, key: str, n: int, **kw: bool) -> tuple[float, ...]:
        if not isinstance(v, (list, tuple)) or len(v) != n:
            raise self.fail(key, f"must be a list of {n} numbers", v)
        return tuple(self.number(x, f"{key}[{i}]", **kw) for i, x in enumerate(v))

    def array(self, v: Any, key: str, ndim: int) -> np.ndarray:
        # numbers only: numpy would turn "1.5" into 1.5 and True into 1.0
        if isinstance(v, np.ndarray):
            if v.dtype.kind not in "iuf":
                raise self.fail(key, f"must be a {ndim}-D array of numbers (dtype {v.dtype})")
        else:
            bad = _non_number(v)
            if bad is not None:
                raise self.fail(key + bad[0], "must be a number", bad[1])
        try:
            a = np.asarray(v, dtype=float)
        except (TypeError, ValueError):
            raise self.fail(key, f"must be a {ndim}-D array of numbers") from None
        if a.ndim != ndim:
            raise self.fail(key, f"must be a {ndim}-D array of numbers (got {a.ndim}-D)")
        if not np.all(np.isfinite(a)):
            raise self.fail(key, "must hold finite numbers only (NaN/inf found)")
        if a.size and float(np.abs(a).max()) > LIMITS["coordinate"]:
            raise self.fail(key, f"values must be at most {LIMITS['coordinate']:g} in "
                            "magnitude", float(np.abs(a).max()))
        return a


def check_geo_origin(value: Any, key: str = "geo.origin", source: str = "scenario"
                     ) -> tuple[float, float, float]:
    """The ``[geo] origin`` rule: three finite numbers, latitude in [-90, 90] and longitude in
    [-180, 180] (degrees WGS84), altitude in metres; ScenarioError naming ``key`` otherwise.
    (Also what ``fireswarm export --origin`` is held to.)"""
    v = _V(source)
    geo = v.vector(value, key, 3)
    if not -90 <= geo[0] <= 90:
        raise v.fail(f"{key}[0]", "latitude must be in [-90, 90]", geo[0])
    if not -180 <= geo[1] <= 180:
        raise v.fail(f"{key}[1]", "longitude must be in [-180, 180]", geo[1])
    return geo  # type: ignore[return-value]


def _non_number(v: Any, where: str = "") -> tuple[str, Any] | None:
    """The first leaf of nested lists that is not an int/float (bools refused), or None."""
    if isinstance(v, (list, tuple)):
        for i, e in enumerate(v):
            if isinstance(e, (list, tuple)):
                bad = _non_number(e, f"{where}[{i}]")
                if bad is not None:
                    return bad
            elif isinstance(e, bool) or not isinstance(e, (int, float, np.integer, np.floating)):
                return f"{where}[{i}]", e
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        return where, v
    return None


def _show(v: Any) -> str:
    s = repr(v) if not isinstance(v, float) else str(v)
    return s if len(s) <= 60 else s[:57] + "..."


_TOP = ("name", "units", "scale", "workspace", "terrain", "start", "fires", "planner", "geo",
        "vehicle", "fleet", "wind", "spread", "sensor")
_SPREAD = ("engine", "fuel", "fuel_file", "wind_speed", "wind_from", "moisture", "start_time",
           "horizon", "replan_interval", "window", "cell", "truth")
_FLEET = ("size", "base", "base_latlon", "separation", "assess_time")
_PLANNER = tuple(f.name for f in fields(PlannerSettings))


def _parse(d: Mapping[str, Any], source: str, base_dir: str | FilePath | None = None) -> Scenario:
    from . import georef

    v = _V(source)
    dem = isinstance(d, Mapping) and isinstance(d.get("terrain"), Mapping) and (
        d["terrain"].get("kind") == "geotiff")
    v.table(d, "", _TOP, ("terrain", "start", "fires") if dem else
            ("workspace", "terrain", "start", "fires"))
    name = v.string(d.get("name", source), "name")
    scale = v.number(d.get("scale", 1.0), "scale", positive=True)
    if "units" in d:
        units = v.string(d["units"], "units")
        metres = UNIT_METRES.get(units)
        if metres is not None and "scale" not in d:
            scale = metres
        elif metres is not None and abs(scale - metres) > 1e-9 * metres:
            raise v.fail("units", f"{units!r} is {metres:g} m, but scale says 1 unit = "
                         f"{scale:g} m (name the unit another way, e.g. units = \"unit\", "
                         "or drop scale)", units)
    else:  # no name: metres when scale is 1, else an abstract unit of `scale` metres
        units = "m" if scale == 1.0 else "unit"
    if dem:  # the DEM, its frame, the crop; lat/lon points become positions
        dem_terrain, d = georef.load_dem_scenario(v, d, base_dir)

    ws_d = v.table(d["workspace"], "workspace", ("lower", "upper"), ("lower", "upper"))
    lo = v.vector(ws_d["lower"], "workspace.lower", 3)
    hi = v.vector(ws_d["upper"], "workspace.upper", 3)
    for i, axis in enumerate("xyz"):
        if lo[i] >= hi[i]:
            raise v.fail(f"workspace.upper[{i}]", f"must exceed workspace.lower[{i}] ({axis})",
                         hi[i])
    workspace = Workspace(lo, hi)

    if dem:
        terrain = dem_terrain
    else:
        terrain = _parse_terrain(v, d["terrain"], base_dir)
        origin = None
        if isinstance(d.get("geo"), Mapping) and "origin" in d["geo"]:
            origin = v.vector(d["geo"]["origin"], "geo.origin", 3)
            if not (-90 <= origin[0] <= 90 and -180 <= origin[1] <= 180):
                origin = None  # refused below with its own message
        d = georef.resolve_latlon(v, d, terrain, None if origin is None else
                                  georef.LocalFrame(origin, "enu"), scale)
    if is_dem(terrain):  # the grid must cover the workspace: no extrapolation
        gx, gy = terrain.x, terrain.y
        tol = 1e-9 * max(1.0, float(np.abs([gx[0], gx[-1], gy[0], gy[-1]]).max()))
        if (lo[0] < gx[0] - tol or lo[1] < gy[0] - tol or hi[0] > gx[-1] + tol
                or hi[1] > gy[-1] + tol):
            raise v.fail("workspace", f"extends beyond the heightmap's grid [{gx[0]:g}, "
                         f"{gx[-1]:g}] x [{gy[0]:g}, {gy[-1]:g}] (it would be extrapolated); "
                         "shrink the workspace or give a larger DEM",
                         [lo[0], lo[1], hi[0], hi[1]])

    pl_d = v.table(d.get("planner", {}), "planner", _PLANNER)
    pl = PlannerSettings(
        clearance=v.number(pl_d.get("clearance", CLEARANCE), "planner.clearance", nonneg=True),
        clearance_ramp=(
            None if "clearance_ramp" not in pl_d
            else v.number(pl_d["clearance_ramp"], "planner.clearance_ramp", positive=True)
        ),
        waypoints=v.integer(pl_d.get("waypoints", N_WAYPOINTS), "planner.waypoints", 1,
                            LIMITS["planner.waypoints"]),
        preset=v.string(pl_d.get("preset", PRESET), "planner.preset"),
        particles=(None if "particles" not in pl_d
                   else v.integer(pl_d["particles"], "planner.particles", 2,
                                  LIMITS["planner.particles"])),
        iterations=(None if "iterations" not in pl_d
                    else v.integer(pl_d["iterations"], "planner.iterations", 1,
                                   LIMITS["planner.iterations"])),
        samples=v.integer(pl_d.get("samples", PSO_SAMPLES), "planner.samples", 10,
                          LIMITS["planner.samples"]),
    )
    if (pl.particles or 0) * pl.samples > LIMITS["particles x samples"]:
        raise v.fail("planner.particles", f"x planner.samples = {pl.particles * pl.samples} "
                     f"exceeds {LIMITS['particles x samples']} (the swarm's points in memory)",
                     pl.particles)
    from ..optimisers.pso import PRESETS

    if pl.preset not in PRESETS:
        raise v.fail("planner.preset", f"unknown preset (choose from {', '.join(PRESETS)})",
                     pl.preset)
    pre = PRESETS[pl.preset]
    work = (pl.particles or pre.particles) * (pl.iterations or pre.iterations) * pl.samples
    if work > LIMITS["particles x iterations x samples"]:
        raise v.fail("planner.iterations", f"planner.particles x planner.iterations x "
                     f"planner.samples = {work:,} path samples evaluated per leg, more than "
                     f"{LIMITS['particles x iterations x samples']:,}",
                     pl.iterations or pre.iterations)
    try:  # e.g. a clearance that does not fit under the ceiling (names planner.clearance)
        env = Environment(terrain, workspace, pl.clearance, pl.clearance_ramp)
    except ValueError as e:
        raise ScenarioError(f"{source}: {e}") from None

    st_d = v.table(d["start"], "start", ("position", "latlon", "agl"), ("position",))
    start = v.vector(st_d["position"], "start.position", 3)
    start = _check_point(v, env, start, "start.position")

    fires_d = d["fires"]
    if not isinstance(fires_d, list):
        raise v.fail("fires", "must be a list of tables ([[fires]])", fires_d)
    if not fires_d:
        raise v.fail("fires", "needs at least one fire")
    if len(fires_d) > LIMITS["fires"]:
        raise v.fail("fires", f"at most {LIMITS['fires']} fires per scenario (one leg each)",
                     f"{len(fires_d)} fires")
    n_hills = len(terrain.hills) if isinstance(terrain, GaussianHills) else 0
    fires = []
    seen = set()
    for i, f in enumerate(fires_d):
        key = f"fires[{i}]"
        v.table(f, key, ("name", "position", "hill", "latlon", "agl", "perimeter",
                         "perimeter_latlon", "area", "severity", "ignition_time"), ("position",))
        fname = v.string(f.get("name", f"F{i + 1}"), f"{key}.name")
        if fname in seen:
            raise v.fail(f"{key}.name", "duplicate fire name", fname)
        seen.add(fname)
        pos = v.vector(f["position"], f"{key}.position", 3)
        pos = _check_point(v, env, pos, f"{key}.position")
        hill = None
        if "hill" in f:
            hill = v.integer(f["hill"], f"{key}.hill", 0)
            if hill >= n_hills:
                raise v.fail(f"{key}.hill", f"must index terrain.hills (0..{n_hills - 1})", hill)
        ign = None
        if "ignition_time" in f:
            if "spread" not in d:
                raise v.fail(f"{key}.ignition_time", "needs a [spread] table (the fire "
                             "spreads from then on)", f["ignition_time"])
            ign = v.number(f["ignition_time"], f"{key}.ignition_time", nonneg=True)
        fires.append(Fire(fname, pos, hill, *_outline(v, f, key), ignition_time=ign))
    geo, g = None, {}
    if "geo" in d:
        g = v.table(d["geo"], "geo", ("origin", "frame", "crs"), ("origin",))
        geo = check_geo_origin(g["origin"], "geo.origin", source)
    frame = terrain.frame
    if frame is not None:  # a DEM fixes the georeference
        geo = frame.origin
    elif geo is not None:
        frame = georef.LocalFrame(geo, "enu")
    _check_frame(v, g, frame)
    try:
        vehicle = Vehicle.from_dict(d.get("vehicle"))
    except VehicleError as e:
        raise ScenarioError(f"{source}: {e}") from None
    fleet = _parse_fleet(v, d.get("fleet", {}), env, start, frame, scale)
    try:
        wind = Wind.from_dict(d.get("wind"))
    except WindError as e:
        raise ScenarioError(f"{source}: {e}") from None
    spread = None if "spread" not in d else _parse_spread(
        v, d["spread"], terrain, base_dir, wind if "wind" in d else None)
    for i, fi in enumerate(fires):
        if spread is not None and fi.ignition_time is not None and not (
                spread.start_time <= fi.ignition_time < spread.start_time + spread.horizon):
            raise v.fail(f"fires[{i}].ignition_time", f"must lie in spread.start_time.."
                         f"start_time + horizon = [{spread.start_time:g}, "
                         f"{spread.start_time + spread.horizon:g})", fi.ignition_time)
    sensor = None
    if "sensor" in d:
        s_d = v.table(d["sensor"], "sensor", ("fov", "altitude"))
        fov = v.number(s_d.get("fov", 60.0), "sensor.fov", positive=True)
        if fov >= 170.0:
            raise v.fail("sensor.fov", "must be below 170 degrees (a downward camera's full "
                         "cone angle)", fov)
        sensor = Sensor(fov, v.number(s_d.get("altitude", 120.0), "sensor.altitude",
                                      positive=True))
    return Scenario(name, env, start, tuple(fires), pl, units, scale, geo, vehicle, fleet,
                    wind, spread, sensor)


def _parse_moisture(v: _V, m: Any, key: str) -> tuple[tuple[str, float], ...]:
    v.table(m, key, MOISTURE_KEYS)
    out = []
    for k in MOISTURE_KEYS:
        if k in m:
            x = v.number(m[k], f"{key}.{k}", positive=True)
            hi = 1.0 if k.startswith("dead") else 5.0
            if not 0.01 <= x <= hi:
                raise v.fail(f"{key}.{k}", f"must be a fraction in [0.01, {hi:g}] (of "
                             "oven-dry weight)", x)
            out.append((k, x))
    return tuple(out)


def _parse_spread(v: _V, s: Any, terrain: Any, base_dir: str | FilePath | None,
                  wind: Wind | None = None) -> SpreadSettings:
    """The ``[spread]`` table, validated (keys named in the errors). With a ``[wind]``
    table (``wind``, not calm) the fire feels the fleet's wind: its speed at 10 m and its
    direction (docs/spread.md); a ``spread.wind_speed``/``wind_from`` that differs is
    refused."""
    from ..spread import ENGINES
    from ..spread.fuels import fuel_number

    v.table(s, "spread", _SPREAD, ("horizon", "replan_interval"))
    engine = v.string(s.get("engine", "pyretechnics"), "spread.engine")
    if engine not in ENGINES:
        raise v.fail("spread.engine", f"unknown engine (use {' or '.join(sorted(ENGINES))})",
                     engine)
    if "fuel" in s and "fuel_file" in s:
        raise v.fail("spread.fuel_file", "give spread.fuel or spread.fuel_file, not both")
    fuel: int | str = "GR2"
    fuel_file = None
    if "fuel_file" in s:
        f = FilePath(v.string(s["fuel_file"], "spread.fuel_file"))
        if not f.is_absolute() and base_dir is not None:
            f = FilePath(base_dir) / f
        if not f.is_file():
            raise v.fail("spread.fuel_file", "no such file", str(f))
        src = getattr(terrain, "source", None) or {}
        if "file" not in src:
            raise v.fail("spread.fuel_file", "needs a GeoTIFF terrain (kind = \"geotiff\") "
                         "whose grid it shares; give spread.fuel instead", str(f))
        fuel_file = str(f)
        from .landscape import check_fuel_file

        try:
            check_fuel_file(fuel_file, src["file"])
        except ValueError as e:
            raise v.fail("spread.fuel_file", str(e), str(f)) from None
    elif "fuel" in s:
        raw = s["fuel"]
        if isinstance(raw, bool) or not isinstance(raw, (int, str)):
            raise v.fail("spread.fuel", "must be a fuel model number or code (102, \"GR2\")",
                         raw)
        try:
            fuel_number(raw)
        except ValueError:
            raise v.fail("spread.fuel", "unknown fuel model (Anderson 1-13 / FM1-FM13, Scott & "
                         "Burgan 101-204 / GR1-SB4)", raw) from None
        from ..spread.fuels import FUEL_MODELS

        if not FUEL_MODELS[fuel_number(raw)].burnable:
            raise v.fail("spread.fuel", "is a non-burnable class: nothing would spread", raw)
        fuel = raw
    if wind is not None and not wind.calm:
        own = {"wind_speed": float(wind.speed_at(10.0)), "wind_from": float(wind.direction)}
        for key, x in own.items():
            if key in s and not (isinstance(s[key], (int, float)) and abs(s[key] - x) <= 1e-9
                                 * max(1.0, abs(x))):
                raise v.fail(f"spread.{key}", f"differs from the [wind] table's {x:g} (the "
                             "fire and the fleet feel one wind); leave it out", s[key])
        s = {**s, **own}
    speed = v.number(s.get("wind_speed", 5.0), "spread.wind_speed", nonneg=True)
    if speed > 60.0:
        raise v.fail("spread.wind_speed", "must be at most 60 m/s (the 10-m wind)", speed)
    wfrom = v.number(s.get("wind_from", 270.0), "spread.wind_from")
    if not 0.0 <= wfrom <= 360.0:
        raise v.fail("spread.wind_from", "must be in [0, 360] degrees from north", wfrom)
    moist = _parse_moisture(v, s.get("moisture", {}), "spread.moisture")
    start = v.number(s.get("start_time", 0.0), "spread.start_time", nonneg=True)
    horizon = v.number(s["horizon"], "spread.horizon", positive=True)
    if horizon > 7 * 86400.0:
        raise v.fail("spread.horizon", "must be at most a week (604800 s)", horizon)
    every = v.number(s["replan_interval"], "spread.replan_interval", positive=True)
    if every < 10.0 or every > horizon:
        raise v.fail("spread.replan_interval", f"must be in [10, horizon = {horizon:g}] s",
                     every)
    if horizon / every > 1000:
        raise v.fail("spread.replan_interval", "gives more than 1000 cycles over the horizon",
                     every)
    window = None if "window" not in s else v.number(s["window"], "spread.window",
                                                     positive=True)
    cell = None if "cell" not in s else v.number(s["cell"], "spread.cell", positive=True)
    truth = None
    if "truth" in s:
        t = v.table(s["truth"], "spread.truth", ("wind_speed", "wind_from", "moisture"))
        items: list[tuple[str, Any]] = []
        if "wind_speed" in t:
            items.append(("wind_speed", v.number(t["wind_speed"], "spread.truth.wind_speed",
                                                 nonneg=True)))
        if "wind_from" in t:
            items.append(("wind_from", v.number(t["wind_from"], "spread.truth.wind_from")))
        if "moisture" in t:
            items.append(("moisture", _parse_moisture(v, t["moisture"],
                                                      "spread.truth.moisture")))
        truth = tuple(items)
    return SpreadSettings(fuel, fuel_file, engine, speed, wfrom, moist, start, horizon, every,
                          window, cell, truth)


def _check_frame(v: _V, g: Mapping[str, Any], frame: Any) -> None:
    """``[geo] frame`` and ``crs`` (written by fireswarm into mission.json) must name the frame
    the scenario has: the DEM's azimuthal-equidistant one, else the ENU frame of the origin."""
    if frame is None:
        return
    if "frame" in g and g["frame"] != frame.kind:
        why = "from its DEM" if frame.kind == "aeqd" else "the east-north-up frame of geo.origin"
        raise v.fail("geo.frame", f"the scenario's frame is {frame.kind!r} ({why}); drop the key "
                     "or give that", g["frame"])
    if "crs" in g and g["crs"] != frame.crs:
        raise v.fail("geo.crs", f"is not the scenario's frame {frame.crs!r}; drop the key",
                     g["crs"])


def _parse_fleet(v: _V, f: Any, env: Environment, start: tuple[float, ...],
                 frame: Any = None, scale: float = 1.0) -> Fleet:
    """The ``[fleet]`` table, defaults filled (base: the start); bases checked like the start.
    ``base_latlon`` goes through the scenario's :class:`trajopt.terrains.geo.LocalFrame` ``frame``
    (the one conversion the start and the fires use too)."""
    v.table(f, "fleet", _FLEET)
    if "base" in f and "base_latlon" in f:
        raise v.fail("fleet.base_latlon", "give either fleet.base or fleet.base_latlon, not both")
    size = v.integer(f.get("size", N_UAVS), "fleet.size", 1)
    sep = v.number(f.get("separation", 3.0), "fleet.separation", positive=True)
    at = v.number(f.get("assess_time", 30.0), "fleet.assess_time", nonneg=True)
    bases: list[tuple[float, ...]] = []
    if "base" in f:
        raw = f["base"]
        if not isinstance(raw, list) or not raw:
            raise v.fail("fleet.base", "must be a non-empty list of [x, y, z] points", raw)
        bases = [v.vector(b, f"fleet.base[{i}]", 3) for i, b in enumerate(raw)]
    elif "base_latlon" in f:
        raw = f["base_latlon"]
        if frame is None:
            raise v.fail("fleet.base_latlon", "needs a georeferenced scenario ([geo] origin); "
                         "give fleet.base in local units instead")
        if not isinstance(raw, list) or not raw:
            raise v.fail("fleet.base_latlon", "must be a non-empty list of [lat, lon] pairs", raw)
        for i, b in enumerate(raw):
            lat, lon = v.vector(b, f"fleet.base_latlon[{i}]", 2)
            if not -90 <= lat <= 90 or not -180 <= lon <= 180:
                raise v.fail(f"fleet.base_latlon[{i}]", "need latitude in [-90, 90] and "
                             "longitude in [-180, 180]", list(b))
            x, y = (float(c) / scale for c in frame.from_latlon(lat, lon, frame.origin[2])[:2])
            bases.append((x, y, float(terrain_ground(env.terrain, x, y))))  # on the ground
    else:
        bases = [tuple(start)]
    for i, b in enumerate(bases):
        key = f"fleet.base[{i}]" if "base_latlon" not in f else f"fleet.base_latlon[{i}]"
        bases[i] = _check_point(v, env, b, key)
    for i in range(len(bases)):
        for j in range(i):
            if math.dist(bases[i], bases[j]) < sep:
                raise v.fail(f"fleet.base[{i}]", f"is closer than fleet.separation={sep:g} to "
                             f"fleet.base[{j}]", list(bases[i]))
    return Fleet(size, tuple(bases), sep, at)


def _outline(v: _V, f: Mapping[str, Any], key: str) -> tuple[Any, Any, Any, Any]:
    """A fire's ``perimeter``, ``perimeter_latlon``, ``area`` and ``severity`` (validated)."""
    out: list[Any] = []
    for k in ("perimeter", "perimeter_latlon"):
        if k not in f:
            out.append(None)
            continue
        pts = f[k]
        if not isinstance(pts, list) or len(pts) < 3:
            raise v.fail(f"{key}.{k}", "must be a list of at least 3 [a, b] vertices", pts)
        poly = tuple(v.vector(p, f"{key}.{k}[{i}]", 2) for i, p in enumerate(pts))
        if k == "perimeter_latlon":
            for i, (la, lo) in enumerate(poly):
                if not (-90 <= la <= 90 and -180 <= lo <= 180):
                    raise v.fail(f"{key}.{k}[{i}]", "need [lat, lon] in degrees", [la, lo])
        from shapely.geometry import Polygon

        shape = Polygon(poly)
        if not shape.is_valid or shape.area <= 0:
            raise v.fail(f"{key}.{k}", "is not a simple polygon with an inside (self-crossing "
                         "or degenerate)", pts)
        out.append(poly)
    if out[0] is not None and out[1] is not None:
        raise v.fail(f"{key}.perimeter_latlon", "give `perimeter` or `perimeter_latlon`, not "
                     "both")
    out.append(None if "area" not in f else v.number(f["area"], f"{key}.area", positive=True))
    out.append(None if "severity" not in f
               else v.number(f["severity"], f"{key}.severity", positive=True))
    return tuple(out)  # type: ignore[return-value]


def _parse_terrain(v: _V, t: Any, base_dir: str | FilePath | None = None
                   ) -> GaussianHills | Heightmap:
    if not isinstance(t, Mapping):
        raise v.fail("terrain", "must be a table", t)
    kind = t.get("kind", "gaussian_hills")
    if kind == "gaussian_hills":
        v.table(t, "terrain", ("kind", "base", "hills"), ("hills",))
        base = v.number(t.get("base", 0.0), "terrain.base")
        hills_d = t["hills"]
        if not isinstance(hills_d, list):
            raise v.fail("terrain.hills", "must be a list of tables", hills_d)
        hills = []
        for i, h in enumerate(hills_d):
            key = f"terrain.hills[{i}]"
            v.table(h, key, ("center", "height", "spread"), ("center", "height", "spread"))
            hills.append(Hill(
                center=v.vector(h["center"], f"{key}.center", 2),
                height=v.number(h["height"], f"{key}.height", positive=True),
                spread=v.vector(h["spread"], f"{key}.spread", 2, positive=True),
            ))
        return GaussianHills(tuple(hills), base)
    if kind == "heightmap":
        v.table(t, "terrain", ("kind", "x", "y", "heights"), ("x", "y", "heights"))
        from trajopt.terrains.geo import MAX_CELLS

        x = v.array(t["x"], "terrain.x", 1)
        y = v.array(t["y"], "terrain.y", 1)
        if len(x) * len(y) > MAX_CELLS:
            raise v.fail("terrain.heights", f"at most {MAX_CELLS:,} cells (give a larger "
                         "terrain as a GeoTIFF: kind = \"geotiff\")",
                         f"{len(x):,} x {len(y):,}")
        z = v.array(t["heights"], "terrain.heights", 2)
        try:
            return Heightmap.of_posts(x, y, z)
        except ValueError as e:
            raise ScenarioError(f"{v.source}: {e}") from None
    raise v.fail("terrain.kind", "unknown kind (use 'gaussian_hills', 'heightmap' or 'geotiff')",
                 kind)


def ground_tolerance(workspace: Workspace) -> float:
    """How far below the ground an endpoint may be given and count as on it (length units):
    ``max(GROUND_TOL, GROUND_RTOL * workspace height)``."""
    return max(GROUND_TOL, GROUND_RTOL * float(workspace.span[2]))


def _check_point(v: _V, env: Environment, p: tuple[float, ...], key: str
                 ) -> tuple[float, float, float]:
    """``p`` checked (inside the workspace, not under the ground); a point on the ground
    within :func:`ground_tolerance` is returned on it. On a DEM the ground is the bilinear
    reading between its posts and the legs are planned on an upper surface above it
    (:meth:`trajopt.Heightmap.ground`, docs/real-terrain.md): a point below that surface is
    lifted onto it (its take-off or arrival column covers the rest)."""
    ws = env.workspace
    if not ws.contains(np.asarray(p)):
        raise v.fail(key, f"must lie inside the workspace {list(ws.lower)}..{list(ws.upper)}",
                     list(p))
    plan = float(env.terrain.height(p[0], p[1]))
    ground = float(terrain_ground(env.terrain, p[0], p[1]))
    tol = ground_tolerance(ws)
    if p[2] < ground - tol:
        raise v.fail(key, f"is under the terrain by {ground - p[2]:.6g} (ground there is "
                     f"{ground:.6g}; on the ground means within {tol:.3g})", list(p))
    if p[2] < plan - GROUND_TOL:  # on the ground, given a little low, or under a DEM's
        return (float(p[0]), float(p[1]), min(plan, float(ws.upper[2])))  # planning surface
    return (float(p[0]), float(p[1]), float(p[2]))


# --------------------------------------------------------------------------------------------
# writing TOML (the scenario's fixed structure; no dependency needed)


def _toml_value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return str(int(x)) if x.is_integer() and abs(x) < 1e15 else repr(x)
    if isinstance(x, str):
        # a TOML basic string: UTF-8 as is (json's surrogate-pair escapes of an emoji are not
        # TOML), control characters and DEL escaped
        return json.dumps(x, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(_toml_value(e) for e in x) + "]"
    if isinstance(x, Mapping):
        return "{ " + ", ".join(f"{k} = {_toml_value(e)}" for k, e in x.items()) + " }"
    raise TypeError(f"cannot write {type(x).__name__} to TOML")


def _to_toml(d: Mapping[str, Any]) -> str:
    lines = [f"{k} = {_toml_value(d[k])}" for k in ("name", "units", "scale") if k in d]
    for table in ("workspace", "terrain", "start", "planner", "geo", "vehicle", "fleet",
                  "wind", "spread", "sensor"):
        if table not in d or not d[table]:
            continue
        lines += ["", f"[{table}]"]
        for k, x in d[table].items():
            if k == "hills":
                lines.append("hills = [")
                lines += [f"  {_toml_value(h)}," for h in x]
                lines.append("]")
            elif k == "heights":
                lines.append("heights = [")
                lines += [f"  {_toml_value(row)}," for row in x]
                lines.append("]")
            else:
                lines.append(f"{k} = {_toml_value(x)}")
    for f in d.get("fires", []):
        lines += ["", "[[fires]]"] + [f"{k} = {_toml_value(x)}" for k, x in f.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------------------------
# random scenarios for experiments and property tests


def random_scenario(
    seed: int | np.random.Generator | None = 0,
    n_hills: int | tuple[int, int] = (3, 15),
    n_fires: int | tuple[int, int] = (2, 6),
    narrow: float = 0.3,
    blockers: float = 0.5,
    size: float = 100.0,
    clearance: float = CLEARANCE,
    name: str | None = None,
) -> Scenario:
    """A varied, valid scenario on a ``size``-square workspace (height ``size``).

    ``n_hills``/``n_fires`` are counts or inclusive ranges. A fraction ``narrow`` of hills
    are narrow steep peaks (spread 1-2.5, the kind a sparse penalty can tunnel through);
    a fraction ``blockers`` of hills is put on the straight line between consecutive mission
    points, so legs must climb over or detour around them. Fires sit on the terrain surface
    or up to 5 units above it (often on steep slopes); the start is on the ground at a corner.
    """
    rng = np.random.default_rng(seed)

    def pick(r: int | tuple[int, int]) -> int:
        return int(r) if np.isscalar(r) else int(rng.integers(r[0], r[1] + 1))

    nh, nf = pick(n_hills), pick(n_fires)
    L = float(size)
    fires_xy = rng.uniform(0.12 * L, 0.88 * L, size=(nf, 2))
    start_xy = np.array([0.0, 0.0]) if rng.random() < 0.5 else np.array([L, 0.0])
    route = np.vstack([start_xy, fires_xy])
    hills = []
    for _ in range(nh):
        if rng.random() < blockers and len(route) > 1:
            k = int(rng.integers(0, len(route) - 1))
            c = route[k] + rng.uniform(0.3, 0.7) * (route[k + 1] - route[k])
            c = c + rng.normal(0, 0.03 * L, 2)
        else:
            c = rng.uniform(0.05 * L, 0.95 * L, 2)
        if rng.random() < narrow:
            spread = rng.uniform(0.01, 0.025, 2) * L
            height = rng.uniform(0.4, 0.9) * L
        else:
            spread = rng.uniform(0.03, 0.12, 2) * L
            height = rng.uniform(0.2, 0.85) * L
        hills.append(Hill(tuple(np.clip(c, 0, L)), float(height), tuple(spread)))
    terrain = GaussianHills(tuple(hills), 0.0)
    zmax = L
    fires = []
    for i, (x, y) in enumerate(fires_xy):
        ground = float(terrain.height(x, y))
        z = min(ground + (0.0 if rng.random() < 0.3 else rng.uniform(0.0, 0.05 * L)),
                0.98 * zmax)
        if z < ground:  # a peak above the ceiling: move the fire to the peak's foot
            z = ground
        fires.append({"name": f"F{i + 1}", "position": [float(x), float(y), float(z)]})
    fires = [f for f in fires if f["position"][2] <= zmax]
    d = {
        "name": name or f"random-{seed}",
        "workspace": {"lower": [0.0, 0.0, 0.0], "upper": [L, L, zmax]},
        "terrain": terrain.to_dict(),
        "start": {"position": [*map(float, start_xy), float(terrain.height(*start_xy))]},
        "fires": fires or [{"name": "F1", "position": [L / 2, L / 2, zmax * 0.98]}],
        "planner": {"clearance": clearance},
    }
    return _parse(d, d["name"])
