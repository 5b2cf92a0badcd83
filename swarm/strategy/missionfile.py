"""The mission document: :class:`MissionResult` (what :func:`swarm.strategy.mission.plan_mission`
gives), written to ``mission.json`` and read back by the versioned schema, validated field by
field.

``MissionResult.from_dict`` lands in :func:`mission_from_dict`. Every field the readers use
(the export, viewers) is checked before anything is computed from it, and a bad one is
refused with one line naming its path and value, e.g.::

    mission.json: legs[2].pso.samples: expected a list of [x, y, z], got [[1, 2], ...]

Schema versions (the ``"schema"`` key; docs/exports.md, "Reading mission.json"):

* 1 - files without the key (fireswarm before the flyable/swarm work): scenario, seed, legs
  with ``pso`` and optional ``refined`` blocks, fires, uavs.
* 2 - adds ``schema``, optional ``legs[i].trajectory`` (``t``, ``position`` and optionally
  ``velocity``), ``dispatch`` (one entry per member UAV) and ``order``.
* 3 - adds the optional ``cycles`` (``fireswarm monitor``'s replanning cycles: ``time``,
  ``perimeters`` as GeoJSON MultiPolygons, ``assessments``, ``allocation``, ``flights``) and
  ``monitor`` (its metrics and checks); a schema-2 file is a schema-3 file without them.

Beyond types, what makes a mission one route is checked too: the first leg starts at the
scenario's start, each leg starts where the previous one ended and ends at its fire, and its
samples run from its ``from`` to its ``to`` (a truncated or reordered leg is refused). Whether
a path is *clear* is never read from the file: :meth:`swarm.planning.legs.Leg.flown_path` judges it
again against the scenario's terrain.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import NDArray

from trajopt.base.defaults import N_UAVS, PRESET
from trajopt.base.errors import InputError
from trajopt.terrains.terrain import sample_spacing

from ..fleet.records import DispatchRecord, TimedPath
from ..planning.legs import Leg, export_dt, flown_clear
from ..scenarios.scenario import Scenario

__all__ = ["CycleFlight", "DispatchRecord", "MISSION_SCHEMA", "MissionResult", "json_text",
           "SCHEMAS", "MissionFormatError", "PathRecord", "SampledPath", "StoredVerdict",
           "TimedPath", "mission_from_dict", "read_mission_file"]

Array = NDArray[np.float64]

#: The schema this fireswarm writes (its one definition; 2 adds the timed trajectories and
#: the mission duration, 3 the energies and the replanning cycles of ``fireswarm monitor``),
#: and the ones it reads.
MISSION_SCHEMA = 3
SCHEMAS = (1, 2, 3)
#: Relative tolerance (of the workspace's largest side) for "the same point".
POINT_TOL = 1e-6


class MissionFormatError(InputError):
    """A ``mission.json`` that cannot be read; the message names the field path and value."""


@dataclass(frozen=True, eq=False)
class SampledPath:
    """A path known by its samples only ``(K, 3)``: what :attr:`PathRecord.path` gives, so
    that code written for planned paths (``leg.best_path.length``, ``.dense()``) reads a
    loaded mission too."""

    samples: Array

    @property
    def start(self) -> Array:
        return self.samples[0]

    @property
    def end(self) -> Array:
        return self.samples[-1]

    @property
    def length(self) -> float:
        """Arc length of the polyline through the samples."""
        return float(np.linalg.norm(np.diff(self.samples, axis=0), axis=1).sum())

    def dense(self, *_args: Any, **_kw: Any) -> Array:
        """The stored samples (they are the path's dense form)."""
        return self.samples


@dataclass(frozen=True)
class StoredVerdict:
    """The check verdict as written in ``mission.json`` (``feasible``, ``min_clearance``)."""

    feasible: bool
    min_clearance: float


@dataclass(frozen=True, eq=False)
class PathRecord:
    """A path as ``mission.json`` holds it: ``samples (K, 3)`` (scenario units), the stored
    ``length``, ``feasible`` verdict and ``min_clearance`` (as written; not trusted by the
    export), ``method`` ("pso", "nlp", "scp") and ``status``. ``path`` and ``report`` give
    the planned-path interface (:class:`SampledPath`, the stored verdict)."""

    samples: Array
    method: str = "pso"
    length: float = float("nan")
    feasible: bool = False
    min_clearance: float = float("nan")
    status: str = ""

    @property
    def path(self) -> SampledPath:
        return SampledPath(self.samples)

    @property
    def report(self) -> StoredVerdict:
        return StoredVerdict(self.feasible, self.min_clearance)


# --------------------------------------------------------------------------------------------
# field validators: each raises MissionFormatError("<source>: <path>: <problem>, got <value>")


def _show(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


class _R:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, problem: str, value: Any = ...) -> MissionFormatError:
        got = "" if value is ... else f", got {_show(value)}"
        where = f"{path}: " if path else ""
        return MissionFormatError(f"{self.source}: {where}{problem}{got}")

    def table(self, d: Any, path: str, required: Sequence[str] = ()) -> Mapping[str, Any]:
        if not isinstance(d, Mapping):
            raise self.fail(path, "expected an object", d)
        for k in required:
            if k not in d:
                raise self.fail(f"{path}.{k}" if path else k, "is required")
        return d

    def number(self, v: Any, path: str, lo: float | None = None) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(path, "expected a number", v)
        x = float(v)
        if not math.isfinite(x):
            raise self.fail(path, "expected a finite number", v)
        if lo is not None and x < lo:
            raise self.fail(path, f"expected a number >= {lo:g}", v)
        return x

    def integer(self, v: Any, path: str, lo: int = 0) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise self.fail(path, f"expected a whole number >= {lo}", v)
        return int(v)

    def string(self, v: Any, path: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(path, "expected a non-empty string", v)
        return v

    def boolean(self, v: Any, path: str) -> bool:
        if not isinstance(v, bool):
            raise self.fail(path, "expected true or false", v)
        return v

    def point(self, v: Any, path: str) -> tuple[float, float, float]:
        if not isinstance(v, (list, tuple)) or len(v) != 3:
            raise self.fail(path, "expected [x, y, z]", v)
        return tuple(self.number(x, f"{path}[{i}]") for i, x in enumerate(v))  # type: ignore

    def points(self, v: Any, path: str, lo: Array, hi: Array, min_len: int = 2) -> Array:
        """A list of >= ``min_len`` finite [x, y, z] within the workspace enlarged by its
        size on every side (anything farther is no path of this scenario)."""
        if not isinstance(v, list):
            raise self.fail(path, f"expected a list of at least {min_len} [x, y, z]", v)
        if len(v) < min_len:
            raise self.fail(path, f"expected a list of at least {min_len} [x, y, z], got "
                            f"{len(v)} points")
        bad = next((i for i, p in enumerate(v) if not isinstance(p, (list, tuple))
                    or len(p) != 3 or any(isinstance(c, bool) or not isinstance(c, (int, float))
                                          for c in p)), None)
        if bad is not None:
            raise self.fail(f"{path}[{bad}]",
                            "expected [x, y, z] (samples are a list of [x, y, z])", v[bad])
        a = np.asarray(v, dtype=float)
        fin = np.isfinite(a).all(axis=1)
        if not fin.all():
            i = int(np.argmin(fin))
            raise self.fail(f"{path}[{i}]", "expected finite numbers", v[i])
        span = hi - lo
        out = ((a < lo - span) | (a > hi + span)).any(axis=1)
        if out.any():
            i = int(np.argmax(out))
            raise self.fail(f"{path}[{i}]", "lies far outside the workspace", v[i])
        return a

    def same(self, a: Any, b: Any, tol: float, path: str, what: str) -> None:
        if float(np.linalg.norm(np.subtract(a, b))) > tol:
            raise self.fail(path, f"{what} {list(map(float, b))}", list(map(float, a)))


def _timed(r: _R, d: Any, path: str, lo: Array, hi: Array) -> TimedPath:
    d = r.table(d, path, ("t", "position"))
    t = d["t"]
    if not isinstance(t, list) or len(t) < 2:
        raise r.fail(f"{path}.t", "expected a list of at least 2 times", t)
    tt = np.array([r.number(x, f"{path}.t[{i}]") for i, x in enumerate(t)])
    if np.any(np.diff(tt) < 0):
        i = int(np.argmax(np.diff(tt) < 0)) + 1
        raise r.fail(f"{path}.t[{i}]", "times must not decrease", t[i])
    pos = r.points(d["position"], f"{path}.position", lo, hi)
    if len(pos) != len(tt):
        raise r.fail(f"{path}.position", f"expected {len(tt)} points (one per time)",
                     f"{len(pos)} points")
    vel = None
    if d.get("velocity") is not None:
        v = d["velocity"]
        if not isinstance(v, list) or len(v) != len(tt):
            raise r.fail(f"{path}.velocity", f"expected {len(tt)} [vx, vy, vz]", _show(v))
        vel = np.array([r.point(x, f"{path}.velocity[{i}]") for i, x in enumerate(v)])
    return TimedPath(tt, pos, vel)


def _path(r: _R, d: Any, path: str, lo: Array, hi: Array, method: str) -> PathRecord | None:
    d = r.table(d, path)
    if d.get("samples") is None:
        return None
    s = r.points(d["samples"], f"{path}.samples", lo, hi)
    feas = r.boolean(d["feasible"], f"{path}.feasible") if "feasible" in d else False
    length = r.number(d["length"], f"{path}.length", 0) if "length" in d else float("nan")
    mc = d.get("min_clearance")
    mcl = float(mc) if isinstance(mc, (int, float)) and not isinstance(mc, bool) else math.nan
    m = d.get("method", method)
    st = d.get("status", "")
    return PathRecord(s, m if isinstance(m, str) else method, length, feas, mcl,
                      st if isinstance(st, str) else "")


def _scenario(r: _R, d: Any, base_dir: Any = None) -> tuple[Any, Mapping[str, Any]]:
    """The mission's scenario, validated by the scenario loader; keys this version's
    :class:`Scenario` does not hold yet (``vehicle``, ``fleet``) are set aside."""
    from ..scenarios.scenario import Scenario, ScenarioError

    sd = r.table(d, "scenario")
    known = {f.name for f in fields(Scenario)}
    aside = {k: sd[k] for k in ("vehicle", "fleet") if k in sd and k not in known}
    try:
        sc = Scenario.from_dict({k: v for k, v in sd.items() if k not in aside}, "scenario",
                                base_dir)
    except ScenarioError as e:
        msg = str(e)
        raise MissionFormatError(f"{r.source}: scenario: "
                                 f"{msg.split(': ', 1)[1] if ': ' in msg else msg}") from None
    return sc, aside


def read_mission_file(path: Any) -> Any:
    """The JSON object of the ``mission.json`` file ``path``, read within bounds
    (:func:`swarm.runtime.fileio.read_text`: at most :data:`swarm.runtime.fileio.MAX_MISSION_BYTES`,
    nesting at most :data:`swarm.runtime.fileio.MAX_DEPTH` deep); :class:`MissionFormatError` naming
    the file otherwise. Validate it with :func:`mission_from_dict`."""
    from pathlib import Path

    from ..runtime.fileio import MAX_MISSION_BYTES, loads, read_text

    p = Path(path)
    if not p.exists():
        raise MissionFormatError(f"mission: no such file {str(p)!r}")
    if p.is_dir():
        raise MissionFormatError(f"mission: {str(p)!r} is a folder, not a mission.json")
    return loads(read_text(p, p.name, MAX_MISSION_BYTES, MissionFormatError), "json", p.name,
                 MissionFormatError)


@dataclass(frozen=True, eq=False)
class CycleFlight:
    """One move of a replanning cycle (``cycles[k].flights[j]``): ``uav`` (``"locator"`` or
    ``"uavN"``), the ``fire`` it serves, ``start`` / ``end`` (scenario units), ``depart`` /
    ``arrive`` (mission time, s), in files written since the view and the per-cycle
    export fly them, its ``trajectory`` on the mission clock (None in older files), and its
    ``kind`` (``move``, ``relief``, ``return``, ``locate``; "" in older files)."""

    uav: str
    fire: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    depart: float
    arrive: float
    trajectory: TimedPath | None = None
    kind: str = ""

    @property
    def member(self) -> int | None:
        """The member's number (``"uav7"`` -> 7), None for the locator."""
        return None if self.uav == "locator" else int(self.uav[3:])


def _cycles(r: Any, cl: Any, lo: Array, hi: Array, tol: float) -> tuple[dict[str, Any], ...]:
    """Schema 3's ``cycles``: a list of tables, ``time`` increasing, ``perimeters`` GeoJSON
    MultiPolygons by fire, ``flights`` a list of tables with ``uav`` (``locator`` or
    ``uavN``), ``from``, ``to``, ``depart`` and ``arrive``, and optionally a ``trajectory``
    from ``from`` to ``to``. Each cycle is kept as read, its ``flights`` as
    :class:`CycleFlight` records."""
    if not isinstance(cl, list):
        raise r.fail("cycles", "expected a list of replanning cycles", cl)
    out, prev = [], -math.inf
    for i, c in enumerate(cl):
        p = f"cycles[{i}]"
        c = r.table(c, p, ("time", "perimeters", "assessments", "allocation", "flights"))
        t = r.number(c["time"], f"{p}.time")
        if t <= prev:
            raise r.fail(f"{p}.time", f"must increase (the cycle before is at {prev:g})", t)
        prev = t
        if c.get("mission_time") is not None:
            r.number(c["mission_time"], f"{p}.mission_time")
        per = r.table(c["perimeters"], f"{p}.perimeters")
        for name, g in per.items():
            g = r.table(g, f"{p}.perimeters.{name}", ("type", "coordinates"))
            if g["type"] != "MultiPolygon" or not isinstance(g["coordinates"], list):
                raise r.fail(f"{p}.perimeters.{name}", "expected a GeoJSON MultiPolygon",
                             g["type"])
        fl = c["flights"]
        if not isinstance(fl, list):
            raise r.fail(f"{p}.flights", "expected a list of flights", fl)
        flights = []
        for j, e in enumerate(fl):
            q = f"{p}.flights[{j}]"
            e = r.table(e, q, ("uav", "from", "to", "depart", "arrive"))
            uav = e["uav"]
            if not isinstance(uav, str) or not (uav == "locator" or (
                    uav.startswith("uav") and uav[3:].isdigit())):
                raise r.fail(f"{q}.uav", "expected 'locator' or 'uavN'", uav)
            fire = e.get("fire", "")
            a, b = r.point(e["from"], f"{q}.from"), r.point(e["to"], f"{q}.to")
            dep = r.number(e["depart"], f"{q}.depart", 0)
            arr = r.number(e["arrive"], f"{q}.arrive", dep)
            tr = None
            if e.get("trajectory") is not None:
                tr = _timed(r, e["trajectory"], f"{q}.trajectory", lo, hi)
                r.same(tr.position[0], a, tol, f"{q}.trajectory.position[0]",
                       "does not start at from")
                r.same(tr.position[-1], b, tol, f"{q}.trajectory.position[-1]",
                       "does not end at to")
            kind = "" if e.get("kind") is None else r.string(e["kind"], f"{q}.kind")
            flights.append(CycleFlight(uav, fire if isinstance(fire, str) else "", a, b, dep,
                                       arr, tr, kind))
        out.append({**c, "flights": tuple(flights)})
    return tuple(out)


#: The keys of a ``dispatch`` entry other than its energy figures (those are the rest).
_DISPATCH_KEYS = frozenset({"uav", "fire", "base", "base_index", "station", "depart",
                            "arrive", "delay", "route", "hop", "length", "scp_windows",
                            "limits", "trajectory"})


def mission_from_dict(d: Any, source: str = "mission.json", base_dir: Any = None) -> Any:
    """A :class:`swarm.strategy.missionfile.MissionResult` from a ``mission.json`` object (schema
    1-3), every used field validated (:class:`MissionFormatError` naming its path otherwise).
    ``base_dir`` (the mission file's folder) resolves a DEM file named relatively."""
    r = _R(source)
    d = r.table(d, "", ("scenario", "legs"))
    schema = d.get("schema", 1)
    if isinstance(schema, bool) or schema not in SCHEMAS:
        raise r.fail("schema", f"unsupported version (this fireswarm reads "
                     f"{', '.join(map(str, SCHEMAS))})", schema)
    sc, _ = _scenario(r, d["scenario"], base_dir)
    if d.get("geo") is not None and sc.geo_origin is None:
        # the mission's own georeference (``geo.origin``) for a scenario without one
        g = r.table(d["geo"], "geo")
        if g.get("origin") is not None:
            from dataclasses import replace

            from ..scenarios.scenario import ScenarioError, check_geo_origin

            try:
                sc = replace(sc, geo_origin=check_geo_origin(g["origin"], "geo.origin"))
            except ScenarioError as e:
                raise MissionFormatError(f"{source}: {str(e).split(': ', 1)[1]}") from None
    ws = sc.workspace
    lo, hi = np.asarray(ws.lower, float), np.asarray(ws.upper, float)
    tol = POINT_TOL * max(1.0, float(np.max(hi - lo)))
    fires = {f.name: f for f in sc.fires}
    legs_d = d["legs"]
    if not isinstance(legs_d, list) or not legs_d:
        raise r.fail("legs", "expected a non-empty list of legs", legs_d)
    legs = []
    prev = ("start", tuple(map(float, sc.start)))
    for i, ld in enumerate(legs_d):
        p = f"legs[{i}]"
        ld = r.table(ld, p, ("from", "to", "target", "pso"))
        a, b = r.point(ld["from"], f"{p}.from"), r.point(ld["to"], f"{p}.to")
        target = r.string(ld["target"], f"{p}.target")
        if target not in fires:
            raise r.fail(f"{p}.target", f"no such fire in the scenario (fires: "
                         f"{', '.join(fires)})", target)
        r.same(a, prev[1], tol, f"{p}.from", f"does not meet where the mission is ({prev[0]}) at")
        r.same(b, fires[target].position, tol, f"{p}.to", f"is not fire {target}'s position")
        pso = _path(r, ld["pso"], f"{p}.pso", lo, hi, "pso")
        if pso is None:
            raise r.fail(f"{p}.pso.samples", "is required (write the mission with samples)")
        refined = None
        if ld.get("refined") is not None:
            rd = r.table(ld["refined"], f"{p}.refined")
            refined = _path(r, rd, f"{p}.refined", lo, hi, str(rd.get("method", "refined")))
        for name, rec in (("pso", pso), ("refined", refined)):
            if rec is not None:
                r.same(rec.samples[0], a, tol, f"{p}.{name}.samples[0]", "does not start at from")
                r.same(rec.samples[-1], b, tol, f"{p}.{name}.samples[{len(rec.samples) - 1}]",
                       f"does not end at its fire {target}")
        traj = None
        if ld.get("trajectory") is not None:
            traj = _timed(r, ld["trajectory"], f"{p}.trajectory", lo, hi)
        src = ld.get("source", prev[0])
        rf = ld.get("refined", {}) or {}
        # energy_wh: written since the battery was modelled (an older file has none)
        e_wh = None if ld.get("energy_wh") is None else r.number(ld["energy_wh"],
                                                                 f"{p}.energy_wh", 0)
        legs.append(Leg(src if isinstance(src, str) else prev[0], target, a, b, pso, refined,
                        str(rf.get("start", "pso")) if isinstance(rf, Mapping) else "pso",
                        trajectory=traj, energy_wh=e_wh))
        prev = (target, b)
    order = d.get("order")
    if order is not None and (not isinstance(order, list)
                              or list(order) != [leg.target for leg in legs]):
        raise r.fail("order", f"does not match the legs' targets "
                     f"{[leg.target for leg in legs]}", order)
    dispatch = []
    if d.get("dispatch") is not None:
        dl = d["dispatch"]
        if not isinstance(dl, list):
            raise r.fail("dispatch", "expected a list of UAV flights", dl)
        seen: set[int] = set()
        for k, e in enumerate(dl):
            p = f"dispatch[{k}]"
            e = r.table(e, p, ("uav", "fire", "base", "station", "depart", "arrive",
                               "trajectory"))
            uav = r.integer(e["uav"], f"{p}.uav")
            if uav in seen:
                raise r.fail(f"{p}.uav", "appears twice", uav)
            seen.add(uav)
            fire = r.string(e["fire"], f"{p}.fire")
            if fire not in fires:
                raise r.fail(f"{p}.fire", "no such fire in the scenario", fire)
            base, station = r.point(e["base"], f"{p}.base"), r.point(e["station"], f"{p}.station")
            dep = r.number(e["depart"], f"{p}.depart", 0)
            arr = r.number(e["arrive"], f"{p}.arrive", dep)
            tr = _timed(r, e["trajectory"], f"{p}.trajectory", lo, hi)
            r.same(tr.position[0], base, tol, f"{p}.trajectory.position[0]",
                   "does not start at base")
            r.same(tr.position[-1], station, tol, f"{p}.trajectory.position[-1]",
                   "does not end at station")
            energy = None
            if e.get("energy_wh") is not None:
                r.number(e["energy_wh"], f"{p}.energy_wh", 0)
                energy = {k: e[k] for k in e if k not in _DISPATCH_KEYS}
            lim = None if e.get("limits") is None else r.table(e["limits"], f"{p}.limits")
            dispatch.append(DispatchRecord(
                uav, fire, base, station, dep, arr, tr,
                base_index=r.integer(e.get("base_index", 0), f"{p}.base_index"),
                delay=r.number(e.get("delay", 0.0), f"{p}.delay", 0),
                route="" if e.get("route") is None else r.string(e["route"], f"{p}.route"),
                hop=r.boolean(e.get("hop", False), f"{p}.hop"),
                length=float("nan") if e.get("length") is None
                else r.number(e["length"], f"{p}.length", 0),
                scp_windows=r.integer(e.get("scp_windows", 0), f"{p}.scp_windows"),
                limits=lim, energy=energy))
    cycles = () if d.get("cycles") is None else _cycles(r, d["cycles"], lo, hi, tol)
    seed = d.get("seed", 0)
    uavs = d.get("uavs", N_UAVS)
    return MissionResult(
        sc, seed if isinstance(seed, int) and not isinstance(seed, bool) else 0, tuple(legs),
        None, uavs if isinstance(uavs, int) and not isinstance(uavs, bool) else N_UAVS,
        str(d.get("preset", PRESET)), str(d.get("refine", "none")),
        float(d["time_s"]) if isinstance(d.get("time_s"), (int, float)) else 0.0,
        flights=tuple(dispatch), schema=int(schema), cycles=cycles)


@dataclass(frozen=True, eq=False)
class MissionResult:
    """The planned mission: legs in order, fire assessments/allocations, settings used."""

    scenario: Scenario
    seed: int
    legs: tuple[Leg, ...]
    table: Any = None  # swarm.fires.allocation.FireTable: assessments and both allocations
    uavs: int = N_UAVS
    preset: str = "paper"
    refine: str = "none"
    time_s: float = 0.0
    planning_clearance: float | None = None  # clearance the legs were planned with (units)
    flights: tuple[Any, ...] = ()  # read back: mission.json's dispatch entries
    #                                (swarm.strategy.missionfile.DispatchRecord)
    schema: int = MISSION_SCHEMA  # the schema it was written in (read back: 1, 2 or 3)
    min_per_fire: int = 0
    order: Any = None  # swarm.planning.order.Order: the locator's visiting order
    dispatch: Any = None  # swarm.fleet.dispatch.Dispatch: the members' flights, deconflicted
    cycles: tuple[dict[str, Any], ...] = ()  # read back (schema 3): mission.json's cycles

    @property
    def duration(self) -> float:
        """Seconds from the locator's take-off to its arrival at the last fire (Fig. 6): its
        legs' flight times plus, at every fire before the last, the ``[fleet] assess_time``
        it spends assessing that fire before it flies on (the dispatch's locator timeline
        is the same clock; docs/swarm.md)."""
        if not self.legs:
            return 0.0
        return self.leg_starts[-1] + self.legs[-1].duration

    @property
    def leg_starts(self) -> list[float]:
        """Seconds from the locator's take-off at which each leg starts (the mission clock):
        the legs before it flown, and the ``[fleet] assess_time`` hover at each fire they
        reached. The dispatch's tracks and ``locator`` in mission.json keep this clock."""
        at = self.scenario.fleet.assess_time
        out, t = [], 0.0
        for leg in self.legs:
            out.append(t)
            t += leg.duration + at
        return out

    @classmethod
    def from_dict(cls, d: Any, source: str = "mission.json",
                  base_dir: Any = None) -> MissionResult:
        """A mission from ``mission.json``'s object (schema 1, 2 or 3), every field it uses
        validated: :class:`swarm.strategy.missionfile.MissionFormatError` (a ValueError) names the
        field path and value otherwise. Loaded legs hold
        :class:`swarm.strategy.missionfile.PathRecord` paths (samples and stored verdicts); ask
        :meth:`Leg.flown_path` for the flown path. ``table`` is not rebuilt (None);
        ``base_dir`` (the file's folder) resolves a DEM file the scenario names relatively."""
        return mission_from_dict(d, source, base_dir)

    not_assessed: str | None = None  # why the fires could not be assessed (a DEM fire
    # without outline): mission.json then marks every fire "assessed": false


    @property
    def fires(self) -> list[dict[str, Any]]:
        """``mission.json``'s ``fires`` list: A_f, S_f, F, probability, both UAV counts."""
        if self.table is None and self.not_assessed is not None:
            return [{"name": f.name, "assessed": False, "reason": self.not_assessed}
                    for f in self.scenario.fires]
        return [] if self.table is None else self.table.to_dict()

    @property
    def feasible(self) -> bool:
        """Every leg's flown path (refined if clear, else PSO) passes the dense check."""
        return all(flown_clear(leg) for leg in self.legs)

    @property
    def length(self) -> float:
        """Total length of the flown paths."""
        return float(sum(leg.best_path.length for leg in self.legs))

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        """``mission.json`` (``docs/mission-json.md``: scenario, seed, legs, fires, uavs) plus
        settings."""
        frame = self.scenario.frame
        d = {
            "schema": MISSION_SCHEMA,
            "scenario": self.scenario.to_dict(),
            **({} if frame is None else {"geo": frame.to_dict()}),
            "seed": self.seed,
            "preset": self.preset,
            "refine": self.refine,
            "uavs": self.uavs,
            "min_per_fire": self.min_per_fire,
            "feasible": self.feasible,
            "length": self.length,
            "time_s": self.time_s,
            "legs": self._legs_dict(samples),
            "fires": self.fires,
            **self._swarm_dict(),
        }
        if any(leg.trajectory is not None for leg in self.legs):
            d["duration"] = self.duration
        if any(leg.energy_wh is not None for leg in self.legs):
            from ..planning.endurance import locator_energy

            d["energy"] = {"locator": locator_energy(self)[1]}
        if self.planning_clearance is not None:
            d["planning"] = {"clearance": self.planning_clearance,
                             "nominal_clearance": self.scenario.environment.clearance,
                             "tracking_margin_m": self.scenario.vehicle.tracking_margin}
        return d

    def _legs_dict(self, samples: bool) -> list[dict[str, Any]]:
        """``legs``, each with its ``energy_wh`` and the locator's ``battery_arrive`` (the
        state of charge on arrival at its fire, docs/mission-json.md) when timed."""
        out = [leg.to_dict(samples, sample_spacing(self.scenario.terrain)) for leg in self.legs]
        if any(leg.energy_wh is not None for leg in self.legs):
            from ..planning.endurance import locator_energy

            for d, e in zip(out, locator_energy(self)[0]):
                d.update(e)
        return out

    def _swarm_dict(self) -> dict[str, Any]:
        """``order``, ``order_detail`` and, when dispatched, ``dispatch``, ``covered``,
        ``locator``, ``separation`` (docs/swarm.md)."""
        names = [leg.target for leg in self.legs]
        d: dict[str, Any] = {"order": names}
        if self.order is not None:
            d["order_detail"] = self.order.to_dict()
        if self.dispatch is not None:
            d.update(self.dispatch.to_dict(export_dt(self.scenario)))
        return d

    def to_json(self, samples: bool = True) -> str:
        return json_text(self.to_dict(samples))

    def save(self, out_dir: str | FilePath, name: str = "mission.json") -> FilePath:
        """Write ``out_dir/mission.json`` atomically; returns its path.

        The text goes to a temporary file of a unique name in the same folder, which then
        replaces the target in one step (``os.replace``): a reader sees the old file or the
        new one, never half of one; two runs writing at once each replace it whole; an
        interrupt leaves the old file and no temporary behind."""
        from ..runtime.fileio import write_atomic

        out = FilePath(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return write_atomic(out / name, self.to_json())


def _leaf(x: Any) -> bool:
    """A number, string, bool or None, or a list of them: written on one line."""
    if isinstance(x, (list, tuple)):
        return all(not isinstance(y, (dict, list, tuple)) for y in x)
    return not isinstance(x, dict)


def json_text(obj: Any, level: int = 0) -> str:
    """``obj`` as JSON text, indented one space per level like ``json.dumps(obj, indent=1)``
    except that a list of numbers, or of short lists of numbers (a point, a track of
    samples), is one line. The same values, written with the same ``repr`` of each float
    (NaN and infinities as ``json`` writes them); those lines go through ``json``'s C
    encoder, which an ``indent`` turns off: a paper mission's ``mission.json`` is 1.7 MB
    instead of 2.5 and takes 90 ms to write instead of 145 (measured)."""
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        pad = "\n" + " " * (level + 1)
        body = ("," + pad).join(
            # a key as json writes it (a number or None becomes a string)
            f"{json.dumps(k) if isinstance(k, str) else json.dumps({k: 0})[1:-4]}: "
            f"{json_text(v, level + 1)}" for k, v in obj.items())
        return "{" + pad + body + "\n" + " " * level + "}"
    if isinstance(obj, (list, tuple)):
        if not obj:
            return "[]"
        if all(_leaf(x) for x in obj):
            return json.dumps(obj)
        pad = "\n" + " " * (level + 1)
        return "[" + pad + ("," + pad).join(json_text(v, level + 1) for v in obj) + "\n" + \
            " " * level + "]"
    return json.dumps(obj)
