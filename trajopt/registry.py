"""The refiners by name: :func:`make_refiner` (cached per environment and options) and
:func:`refine`. This module sits *above* the methods: it imports :mod:`trajopt.nlp` and
:mod:`trajopt.scp` (lazily, when a method is asked for); they never import it."""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any

from .environment import Environment
from .path import Path
from .refine_result import RefineResult
from .refiner import Refiner

__all__ = ["METHODS", "make_refiner", "refine"]

#: Refinement methods known to :func:`make_refiner`.
METHODS = ("nlp", "scp")


_CACHE: weakref.WeakKeyDictionary[Environment, dict[tuple[Any, ...], Refiner]] = (
    weakref.WeakKeyDictionary()
)


def make_refiner(method: str, env: Environment, **options: Any) -> Refiner:
    """A refiner for ``method`` (``"nlp"``: :class:`trajopt.nlp.NLPRefiner`, ``"scp"``:
    :class:`trajopt.scp.SCPRefiner`) on ``env``; ``.solve(seed) -> RefineResult``.

    Refiners are cached per environment and options, so calling this once per leg reuses
    the problems already built; on Gaussian hills the NLP's graphs and IPOPT solvers are
    shared further, by every environment with as many hills (:mod:`trajopt.casadi_model`),
    so a new scenario builds nothing its hill count has not built before. Unknown method ->
    ``ValueError`` naming it.
    """
    factories: dict[str, Callable[..., Refiner]] = {}
    if method == "nlp":
        from .nlp import NLPRefiner

        factories["nlp"] = NLPRefiner
    elif method == "scp":
        from .scp import SCPRefiner

        factories["scp"] = SCPRefiner
    else:
        raise ValueError(f"refine method: unknown method {method!r} (use one of {METHODS})")
    key = (method, tuple(sorted(options.items())))
    try:
        hash(key)
    except TypeError:
        return factories[method](env, **options)
    per_env = _CACHE.setdefault(env, {})
    ref = per_env.get(key)
    if ref is None:
        ref = factories[method](env, **options)
        per_env[key] = ref
    return ref


def refine(env: Environment, seed: Path, method: str = "nlp", **options: Any) -> RefineResult:
    """Refine ``seed`` with ``method`` (a cached refiner for ``env``/options)."""
    return make_refiner(method, env, **options).solve(seed)
