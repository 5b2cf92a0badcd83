"""The planned-path model: :class:`PlannedPath`, what every planned path of a leg offers.

A leg's PSO plan (:class:`swarm.planning.planner.LegPlan`), a refiner's result
(:class:`trajopt.refinement.refine_result.RefineResult`) and a path read back from ``mission.json``
(:class:`swarm.strategy.missionfile.PathRecord`) are each a planned path: its ``path`` (a
:class:`trajopt.Path`, or the stored samples as one), dense ``samples (K, 3)``, the dense
check's ``report`` (at least ``feasible`` and ``min_clearance``), arc ``length``, the
``method`` that made it ("pso", "nlp", "scp") and that method's ``status``. Which of a leg's
paths is flown is one rule over this interface (:func:`swarm.planning.legs.flown`).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

__all__ = ["PlannedPath"]


@runtime_checkable
class PlannedPath(Protocol):
    """A planned path of a leg (module text)."""

    @property
    def path(self) -> Any: ...

    @property
    def samples(self) -> NDArray[np.float64]: ...

    @property
    def report(self) -> Any: ...

    @property
    def length(self) -> float: ...

    @property
    def method(self) -> str: ...

    @property
    def status(self) -> str: ...
