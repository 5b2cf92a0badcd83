"""The mission's options, once: :class:`MissionOptions`, a frozen, validated, hashable
dataclass that ``fireswarm mission`` builds from its arguments and
:func:`swarm.strategy.mission.plan_mission` reads (docs/architecture.md).

Every default is defined here or in :mod:`trajopt.base.defaults` (``pso_seeds``,
``refine_starts``); the refiner's own options are its method's options object
(:mod:`trajopt.refinement.options`, built by :func:`trajopt.refinement.registry.refiner_options`).
Light on purpose: importing this module loads no numpy (the command reads its defaults while
it parses its arguments).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from trajopt.base.defaults import PSO_SEEDS, REFINE_STARTS
from trajopt.base.errors import InputError
from trajopt.refinement.options import RefinerOptions, frozen
from trajopt.refinement.options import whole as _whole
from trajopt.refinement.registry import refiner_options

__all__ = ["MissionOptions"]


def _flag(value: Any, name: str) -> bool:
    if not isinstance(value, bool):
        raise InputError(f"{name}: need true or false, got {value!r}")
    return value


@dataclass(frozen=True)
class MissionOptions:
    """How :func:`swarm.strategy.mission.plan_mission` plans (see there for what each does).

    ``seed`` the random seed (each leg's stream is spawned from it); ``preset`` the PSO preset
    (``None``: the scenario's ``[planner] preset``); ``refine`` a registered refinement method
    (:data:`trajopt.refinement.registry.METHODS`) or ``"none"`` (``None`` is ``"none"``);
    ``refine_options`` that method's options (a dict or its options object; held as the
    object); ``refine_starts`` / ``pso_seeds`` where refinement starts; ``n_uavs`` the fleet
    (``None``: the scenario's ``[fleet] size``); ``min_per_fire`` the allocation's minimum;
    ``order`` the locator's visiting order; ``dispatch`` / ``energy`` the members' dispatch and
    whether it is under the battery; ``n_jobs`` / ``dask`` the parallel planning;
    ``tracking_margin`` / ``timing`` the planning environment and the legs' timing; ``pso`` the
    PSO's field overrides (:class:`swarm.optimisers.pso.PSOParams`: ``{"particles": 30}``),
    held as sorted pairs. A bad value -> :class:`trajopt.base.errors.InputError` naming it.
    """

    seed: int = 0
    preset: str | None = None
    refine: str = "none"
    refine_options: RefinerOptions | None = None
    refine_starts: tuple[str, ...] = REFINE_STARTS
    pso_seeds: int = PSO_SEEDS
    n_uavs: int | None = None
    min_per_fire: int = 0
    order: str = "given"
    dispatch: bool = False
    energy: bool = True
    n_jobs: int = -1
    dask: str | None = None
    tracking_margin: bool = True
    timing: bool = True
    pso: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        from ..optimisers.pso import PSOParams
        from ..planning.legs import _check_starts, _method
        from ..planning.order import ORDERS

        set_ = object.__setattr__
        method = _method(self.refine)
        set_(self, "refine", method)
        if self.n_uavs is not None:
            set_(self, "n_uavs", _whole(self.n_uavs, "uavs", 1))
        set_(self, "seed", _whole(self.seed, "seed", 0))
        if self.order not in ORDERS:
            raise InputError(f"order: unknown order {self.order!r} "
                             f"(use {' or '.join(ORDERS)})")
        if method == "none":
            if self.refine_options:
                raise InputError("refine_options: given, but refine is none")
            set_(self, "refine_options", None)
        else:
            set_(self, "refine_options", refiner_options(method, self.refine_options))
        if isinstance(self.refine_starts, str):
            raise InputError(f"refine_starts: need a list of starts, got {self.refine_starts!r}")
        set_(self, "refine_starts", tuple(self.refine_starts))
        _check_starts(self.refine_starts, method)
        set_(self, "pso_seeds", _whole(self.pso_seeds, "pso_seeds", 1))
        set_(self, "min_per_fire", _whole(self.min_per_fire, "min_per_fire", 0))
        n_jobs = _whole(self.n_jobs, "n_jobs", -1)
        if n_jobs == 0:
            raise InputError("n_jobs: need -1 (all cores) or a whole number >= 1, got 0")
        set_(self, "n_jobs", n_jobs)
        if self.dask is not None and not isinstance(self.dask, str):
            raise InputError(f"dask: need a scheduler address, got {self.dask!r}")
        if self.preset is not None and not isinstance(self.preset, str):
            raise InputError(f"preset: need a preset name, got {self.preset!r}")
        for name in ("dispatch", "energy", "tracking_margin", "timing"):
            _flag(getattr(self, name), name)
        pso = dict(self.pso.items() if isinstance(self.pso, Mapping) else self.pso)
        known = [f.name for f in fields(PSOParams) if f.name != "name"]
        for k, v in pso.items():
            if k not in known:
                raise InputError(f"pso option {k!r}: unknown (use one of {', '.join(known)})")
            frozen(v, f"pso option {k}")
        set_(self, "pso", tuple(sorted(pso.items())))

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> MissionOptions:
        """The options from keywords: this class's fields, and the PSO's fields
        (``particles=30``, ``iterations=...``) gathered into ``pso``. An unknown keyword ->
        :class:`trajopt.base.errors.InputError` naming it."""
        from ..optimisers.pso import PSOParams

        own = {f.name for f in fields(cls)}
        pso_keys = {f.name for f in fields(PSOParams)} - {"name"}
        given = {k: v for k, v in kwargs.items() if k in own}
        extra = {k: v for k, v in kwargs.items() if k not in own}
        for k in extra:
            if k not in pso_keys:
                raise InputError(f"mission option {k!r}: unknown (use one of "
                                 f"{', '.join(sorted(own | pso_keys))})")
        if extra:
            given["pso"] = {**dict(given.get("pso", ())), **extra}
        return cls(**given)

    def updated(self, **kwargs: Any) -> MissionOptions:
        """These options with the keywords changed (read as :meth:`from_kwargs` reads them;
        a new ``refine`` without ``refine_options`` starts from that method's defaults)."""
        if not kwargs:
            return self
        base: dict[str, Any] = {f.name: getattr(self, f.name) for f in fields(self)}
        base["pso"] = dict(self.pso)
        if "refine" in kwargs:
            base["refine_options"] = None
        return MissionOptions.from_kwargs(**{**base, **kwargs})
