"""The records of the fleet's flights as ``mission.json`` holds them (docs/mission-json.md):
:class:`TimedPath`, a timed trajectory, and :class:`DispatchRecord`, one member's flight,
the one type the dispatch writes (:meth:`swarm.fleet.dispatch.Flight.record`) and the
mission file's reader (:mod:`swarm.strategy.missionfile`) returns."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["DispatchRecord", "TimedPath"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class TimedPath:
    """A timed trajectory as ``mission.json`` holds it: times ``t (N,)`` (s, non-decreasing),
    ``position (N, 3)`` (scenario units) and, when given, ``velocity (N, 3)`` (m/s)."""

    t: Array
    position: Array
    velocity: Array | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])


@dataclass(frozen=True, eq=False)
class DispatchRecord:
    """One member UAV's flight, the one type of ``mission.json``'s ``dispatch`` entries: the
    planner writes :meth:`swarm.fleet.dispatch.Flight.record` through :meth:`to_dict` and the
    reader returns it. ``uav`` number, the ``fire`` it serves, its ``base`` (the pad) and
    ``station`` (scenario units), ``depart`` / ``arrive`` (s from the locator's take-off),
    its ``trajectory``; ``base_index``, ``delay`` (s the reservation table held it),
    ``route`` ("shared", "shared-lifted" or "own"), ``hop``, ``length`` (units),
    ``scp_windows``, ``limits`` (the limit report's fields) and ``energy`` (the endurance
    figures, :func:`swarm.planning.endurance.flight_energy`), each as written (absent in older
    files: the defaults)."""

    uav: int
    fire: str
    base: tuple[float, float, float]
    station: tuple[float, float, float]
    depart: float
    arrive: float
    trajectory: TimedPath
    base_index: int = 0
    delay: float = 0.0
    route: str = ""
    hop: bool = False
    length: float = float("nan")
    scp_windows: int = 0
    limits: Mapping[str, Any] | None = None
    energy: Mapping[str, Any] | None = None

    @property
    def energy_wh(self) -> float | None:
        """Wh from take-off to on station (None when the file has no energy figures)."""
        e = (self.energy or {}).get("energy_wh")
        return None if e is None else float(e)

    def to_dict(self) -> dict[str, Any]:
        """``mission.json``'s ``dispatch[i]`` (docs/mission-json.md)."""
        tr = self.trajectory
        return {"uav": self.uav, "fire": self.fire, "base": list(self.base),
                "base_index": self.base_index, "station": list(self.station),
                "depart": self.depart, "arrive": self.arrive, "delay": self.delay,
                "route": self.route, "hop": self.hop, "length": self.length,
                "scp_windows": self.scp_windows,
                "limits": None if self.limits is None else dict(self.limits),
                **(self.energy or {}),
                "trajectory": {"t": np.asarray(tr.t, float).tolist(),
                               "position": np.asarray(tr.position, float).tolist()}}
