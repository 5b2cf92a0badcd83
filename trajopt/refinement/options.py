"""Each refiner's options as a frozen, hashable, validated dataclass (after
:func:`scipy.optimize.minimize`'s per-method ``options``): :class:`NlpOptions` for
:class:`trajopt.refinement.nlp.NLPRefiner`, :class:`ScpOptions` for
:class:`trajopt.refinement.scp.SCPRefiner`, both carrying the shared driver's
:class:`RefinerOptions` (:class:`trajopt.refinement.refiner.Refiner`).

Built from a user's dict by :meth:`RefinerOptions.from_dict`: an unknown key, or a value that
is not of the option's kind, is an :class:`trajopt.base.errors.InputError` naming it. Solver
option dicts (``ipopt``, ``osqp``) are held as sorted ``(key, value)`` pairs, lists as tuples,
so equal input gives equal, equally hashed options and the refiner cache
(:func:`trajopt.refinement.registry.make_refiner`) keys on the object itself. The refiners'
own constructors keep the finer checks (ranges that depend on the environment). Pure Python:
importing this module loads no numpy (the command's ``--help`` reads the registry).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar

from ..base.defaults import N_POINTS
from ..base.errors import InputError

__all__ = ["RefinerOptions", "NlpOptions", "ScpOptions", "frozen"]


def frozen(value: Any, name: str = "value") -> Any:
    """``value`` as a hashable key that is equal for equal values: dicts (tagged, items
    sorted by key), lists, tuples and sets frozen element by element, numpy arrays by
    dtype, shape and bytes; any other hashable value (a number, a string, a function) as
    itself. A value that is none of these -> ``InputError`` naming ``name``."""
    if isinstance(value, dict):
        return ("dict", tuple(sorted(((k, frozen(v, f"{name}.{k}")) for k, v in value.items()),
                                     key=lambda kv: repr(kv[0]))))
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(frozen(v, f"{name}[{i}]")
                                            for i, v in enumerate(value)))
    if isinstance(value, (set, frozenset)):
        return ("set", frozenset(frozen(v, name) for v in value))
    if type(value).__module__ == "numpy" and type(value).__name__ == "ndarray":
        return ("ndarray", value.dtype.str, value.shape, value.tobytes())
    try:
        hash(value)
    except TypeError:
        raise InputError(f"{name}: a {type(value).__name__} cannot be a refiner option "
                         "(use numbers, strings, functions, or lists/dicts of them)") from None
    return value


def _pairs(value: Any, name: str) -> tuple[tuple[str, Any], ...]:
    """A solver's option dict (or pairs) as sorted ``(key, value)`` pairs of hashable values."""
    if value is None:
        return ()
    if not isinstance(value, Mapping):
        try:
            value = dict(value)
        except (TypeError, ValueError):
            raise InputError(f"refine option {name}: need a table of solver options, "
                             f"got {value!r}") from None
    for k, v in value.items():
        if not isinstance(k, str):
            raise InputError(f"refine option {name}: keys must be strings, got {k!r}")
        frozen(v, f"refine option {name}.{k}")
    return tuple(sorted(value.items()))


def whole(v: Any, label: str, least: int) -> int:
    """``v`` as a whole number >= ``least`` (not a bool), else an InputError naming
    ``label``: the one check of a whole-number option (the refiners' and the mission's)."""
    try:
        n = None if isinstance(v, bool) else operator.index(v)
    except TypeError:
        n = None
    if n is None or n < least:
        raise InputError(f"{label}: need a whole number >= {least}, got {v!r}")
    return int(n)


def _whole(v: Any, name: str, least: int) -> int:
    return whole(v, f"refine option {name}", least)


def _real(v: Any, name: str, positive: bool = True) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        x = float("nan")
    if isinstance(v, bool) or not math.isfinite(x) or (positive and x <= 0):
        kind = "a positive number" if positive else "a finite number"
        raise InputError(f"refine option {name}: need {kind}, got {v!r}")
    return x


@dataclass(frozen=True)
class RefinerOptions:
    """The shared driver's options (:class:`trajopt.refinement.refiner.Refiner`): control
    points, constraint samples and their spacing, rounds, the DEM's fine spacing, the
    objective's samples and the final polish. ``None`` means the refiner's own rule."""

    n_points: int = N_POINTS
    n_samples: int | None = None
    constraint_spacing: float | None = None
    max_rounds: int = 6
    max_samples: int = 2048
    safety: float | None = None
    fine_spacing: float | None = None
    densify_above: float | None = None
    objective_samples: int = 512
    polish: bool = True

    #: Fields held as sorted (key, value) pairs / tuples, handed to the refiner as dict / list.
    MAPPINGS: ClassVar[tuple[str, ...]] = ()
    SEQUENCES: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("n_points", "max_rounds", "max_samples", "objective_samples"):
            set_(self, name, _whole(getattr(self, name), name, 1))
        if self.n_samples is not None:
            set_(self, "n_samples", _whole(self.n_samples, "n_samples", 1))
        for name in ("constraint_spacing", "fine_spacing", "densify_above"):
            if getattr(self, name) is not None:
                set_(self, name, _real(getattr(self, name), name))
        if self.safety is not None:
            set_(self, "safety", _real(self.safety, "safety", positive=False))
        if not isinstance(self.polish, bool):
            raise InputError(f"refine option polish: need true or false, got {self.polish!r}")
        for name in self.MAPPINGS:
            set_(self, name, _pairs(getattr(self, name), name))
        for name in self.SEQUENCES:
            v = getattr(self, name)
            v = (v,) if callable(v) or isinstance(v, str) else tuple(v)
            for i, c in enumerate(v):
                if not callable(c):
                    raise InputError(f"refine option {name}[{i}]: need a callable, got {c!r}")
            set_(self, name, v)

    @classmethod
    def from_dict(cls, options: Mapping[str, Any] | RefinerOptions | None,
                  method: str = "") -> RefinerOptions:
        """The options from a user's dict (``None``: the defaults; an instance of this class
        as itself). An unknown key -> ``InputError`` naming it and the known ones."""
        if isinstance(options, cls):
            return options
        if isinstance(options, RefinerOptions):
            raise InputError(f"refine options: {type(options).__name__} given to the "
                             f"{method or cls.__name__} refiner")
        options = dict(options or {})
        known = [f.name for f in fields(cls)]
        for k in options:
            if k not in known:
                raise InputError(f"refine option {k!r}: unknown for {method or cls.__name__} "
                                 f"(use one of {', '.join(known)})")
        return cls(**options)

    def kwargs(self) -> dict[str, Any]:
        """The keyword arguments of the refiner's constructor (pairs back to dicts)."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        for name in self.MAPPINGS:
            out[name] = dict(out[name])
        return out


@dataclass(frozen=True)
class NlpOptions(RefinerOptions):
    """:class:`trajopt.refinement.nlp.NLPRefiner`'s options: the symbolic model, extra path
    constraints (builders), IPOPT's iterations and tolerance, further ``ipopt`` options and
    the warm start."""

    symbolic: str = "auto"
    path_constraints: tuple[Callable[..., Any], ...] = ()
    max_iter: int = 300
    tol: float = 1e-9
    ipopt: tuple[tuple[str, Any], ...] = ()
    warm_start: bool = True

    MAPPINGS: ClassVar[tuple[str, ...]] = ("ipopt",)
    SEQUENCES: ClassVar[tuple[str, ...]] = ("path_constraints",)

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "max_iter", _whole(self.max_iter, "max_iter", 1))
        object.__setattr__(self, "tol", _real(self.tol, "tol"))
        if not isinstance(self.symbolic, str):
            raise InputError(f"refine option symbolic: need a name, got {self.symbolic!r}")
        if not isinstance(self.warm_start, bool):
            raise InputError(f"refine option warm_start: need true or false, "
                             f"got {self.warm_start!r}")


@dataclass(frozen=True)
class ScpOptions(RefinerOptions):
    """:class:`trajopt.refinement.scp.SCPRefiner`'s options: iterations, tolerance, the trust
    region's first radius (``None``: 2 % of the workspace span), the constraint penalty, its
    ceiling, the slack's quadratic weight and further ``osqp`` options."""

    max_iter: int = 60
    tol: float = 1e-8
    trust_radius: float | None = None
    penalty: float = 0.1
    penalty_max: float = 1e4
    slack_quad: float = 1.0
    osqp: tuple[tuple[str, Any], ...] = ()

    MAPPINGS: ClassVar[tuple[str, ...]] = ("osqp",)

    def __post_init__(self) -> None:
        super().__post_init__()
        set_ = object.__setattr__
        set_(self, "max_iter", _whole(self.max_iter, "max_iter", 1))
        for name in ("tol", "penalty", "penalty_max"):
            set_(self, name, _real(getattr(self, name), name))
        set_(self, "slack_quad", _real(self.slack_quad, "slack_quad", positive=False))
        if self.trust_radius is not None:
            set_(self, "trust_radius", _real(self.trust_radius, "trust_radius"))
