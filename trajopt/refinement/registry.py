"""The refiners by name: :func:`make_refiner` (cached per environment and options) and
:func:`refine`. This module sits *above* the methods: it imports :mod:`trajopt.refinement.nlp` and
:mod:`trajopt.refinement.scp` (lazily, when a method is asked for); they never import it."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any

from ..base.errors import InputError
from ..base.path import Path
from ..feasibility.environment import Environment
from .refine_result import RefineResult
from .refiner import Refiner

__all__ = ["METHODS", "make_refiner", "refine", "frozen"]

#: Refinement methods known to :func:`make_refiner`.
METHODS = ("nlp", "scp")


_CACHE: weakref.WeakKeyDictionary[Environment, dict[tuple[Any, ...], Refiner]] = (
    weakref.WeakKeyDictionary()
)


def make_refiner(method: str, env: Environment, **options: Any) -> Refiner:
    """A refiner for ``method`` (``"nlp"``: :class:`trajopt.refinement.nlp.NLPRefiner`, ``"scp"``:
    :class:`trajopt.refinement.scp.SCPRefiner`) on ``env``; ``.solve(seed) -> RefineResult``.

    Refiners are cached per environment and options, so calling this once per leg reuses
    the problems already built; on Gaussian hills the NLP's graphs and IPOPT solvers are
    shared further, by every environment with as many hills
    (:mod:`trajopt.refinement.casadi_model`), so a new scenario builds nothing its hill count has
    not built before. The cache key is the options made hashable (:func:`frozen`: an ``ipopt`` dict,
    a ``path_constraints`` list), so equal options always share one refiner. Unknown method, or an
    option value that cannot be made hashable -> ``ValueError`` naming it.
    """
    factories: dict[str, Callable[..., Refiner]] = {}
    if method == "nlp":
        from .nlp import NLPRefiner

        factories["nlp"] = NLPRefiner
    elif method == "scp":
        from .scp import SCPRefiner

        factories["scp"] = SCPRefiner
    else:
        raise InputError(f"refine method: unknown method {method!r} (use one of {METHODS})")
    key = (method, tuple(sorted((k, frozen(v, f"refine option {k}"))
                                for k, v in options.items())))
    per_env = _CACHE.setdefault(env, {})
    ref = per_env.get(key)
    if ref is None:
        ref = factories[method](env, **options)
        per_env[key] = ref
    return ref


def frozen(value: Any, name: str = "value") -> Any:
    """``value`` as a hashable key that is equal for equal values: dicts (tagged, items
    sorted by key), lists, tuples and sets frozen element by element, numpy arrays by
    dtype, shape and bytes; any other hashable value (a number, a string, a function) as
    itself. A value that is none of these -> ``ValueError`` naming ``name``."""
    import numpy as np

    if isinstance(value, dict):
        return ("dict", tuple(sorted(((k, frozen(v, f"{name}.{k}")) for k, v in value.items()),
                                     key=lambda kv: repr(kv[0]))))
    if isinstance(value, (list, tuple)):
        return (type(value).__name__, tuple(frozen(v, f"{name}[{i}]")
                                            for i, v in enumerate(value)))
    if isinstance(value, (set, frozenset)):
        return ("set", frozenset(frozen(v, name) for v in value))
    if isinstance(value, np.ndarray):
        return ("ndarray", value.dtype.str, value.shape, value.tobytes())
    try:
        hash(value)
    except TypeError:
        raise InputError(f"{name}: a {type(value).__name__} cannot be a refiner option "
                         "(use numbers, strings, functions, or lists/dicts of them)") from None
    return value


def refine(env: Environment, seed: Path, method: str = "nlp", **options: Any) -> RefineResult:
    """Refine ``seed`` with ``method`` (a cached refiner for ``env``/options)."""
    return make_refiner(method, env, **options).solve(seed)
