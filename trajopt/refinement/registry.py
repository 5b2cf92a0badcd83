"""The refiners by name, registered as data: :func:`register_refiner` (a name, the refiner
class, its options class of :mod:`trajopt.refinement.options`) builds :data:`METHODS`, which
the mission and the command's ``--refine`` choices read; :func:`make_refiner` (cached per
environment and options object) and :func:`refine`. This module sits *above* the methods: it
imports :mod:`trajopt.refinement.nlp` and :mod:`trajopt.refinement.scp` (lazily, when a method
is first asked for); they never import it."""

from __future__ import annotations

import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..base.errors import InputError
from .options import NlpOptions, RefinerOptions, ScpOptions, frozen

if TYPE_CHECKING:
    from ..base.path import Path
    from ..feasibility.environment import Environment
    from .refine_result import RefineResult
    from .refiner import Refiner

__all__ = ["METHODS", "register_refiner", "refiner_options", "make_refiner", "refine", "frozen"]


@dataclass(frozen=True)
class _Method:
    """A registered method: its refiner class (or a function returning it, called on first
    use) and its options class."""

    cls: Any
    options_cls: type[RefinerOptions]

    def refiner_class(self) -> type[Refiner]:
        return self.cls if isinstance(self.cls, type) else self.cls()


_REGISTRY: dict[str, _Method] = {}


class _Methods(Sequence[str]):
    """The registered names, read live from the registry (a module that imported
    :data:`METHODS` sees a method registered later); compares equal to the tuple of them."""

    def __getitem__(self, i):  # type: ignore[override]
        return tuple(_REGISTRY)[i]

    def __len__(self) -> int:
        return len(_REGISTRY)

    def __eq__(self, other: object) -> bool:
        return tuple(self) == (tuple(other) if isinstance(other, Sequence) else other)

    def __hash__(self) -> int:
        return hash(tuple(self))

    def __repr__(self) -> str:
        return repr(tuple(self))


#: Refinement methods known to :func:`make_refiner`, in registration order (the command's
#: ``--refine`` choices and the mission's methods read it; :func:`register_refiner` extends it).
METHODS: Sequence[str] = _Methods()


def register_refiner(name: str, cls: Any, options_cls: type[RefinerOptions]) -> None:
    """Register the refinement method ``name``: ``cls(env, **options.kwargs())`` builds its
    refiner (a :class:`trajopt.refinement.refiner.Refiner` subclass, or a function of no
    arguments returning it, called when the method is first asked for, so the registry loads
    no solver), ``options_cls`` (a frozen
    :class:`trajopt.refinement.options.RefinerOptions` subclass) its options. Registering a
    name again replaces it."""
    if not (isinstance(name, str) and name.isidentifier()) or name == "none":
        raise InputError(f"refine method: need a name other than 'none', got {name!r}")
    if not (isinstance(options_cls, type) and issubclass(options_cls, RefinerOptions)):
        raise InputError(f"refine method {name}: options_cls must be a RefinerOptions "
                         f"subclass, got {options_cls!r}")
    _REGISTRY[name] = _Method(cls, options_cls)


def _nlp() -> type[Refiner]:
    from .nlp import NLPRefiner

    return NLPRefiner


def _scp() -> type[Refiner]:
    from .scp import SCPRefiner

    return SCPRefiner


register_refiner("nlp", _nlp, NlpOptions)
register_refiner("scp", _scp, ScpOptions)


def _entry(method: str) -> _Method:
    entry = _REGISTRY.get(method)
    if entry is None:
        raise InputError(f"refine method: unknown method {method!r} (use one of {tuple(METHODS)})")
    return entry


def refiner_options(method: str, options: Mapping[str, Any] | RefinerOptions | None = None
                    ) -> RefinerOptions:
    """``method``'s options object from a user's dict (``None``: the defaults; an options
    object of the method's class as itself): unknown method or key -> ``InputError``."""
    return _entry(method).options_cls.from_dict(options, method)


_CACHE: weakref.WeakKeyDictionary[Environment, dict[tuple[str, RefinerOptions], Refiner]] = (
    weakref.WeakKeyDictionary()
)


def make_refiner(method: str, env: Environment,
                 options: Mapping[str, Any] | RefinerOptions | None = None,
                 **kwargs: Any) -> Refiner:
    """A refiner for ``method`` (``"nlp"``: :class:`trajopt.refinement.nlp.NLPRefiner`, ``"scp"``:
    :class:`trajopt.refinement.scp.SCPRefiner`, or any :func:`register_refiner` added) on
    ``env``; ``.solve(seed) -> RefineResult``. Its options are ``options`` (the method's
    options object, or a dict) or the keywords (:func:`refiner_options`).

    Refiners are cached per environment and options object, so calling this once per leg
    reuses the problems already built; on Gaussian hills the NLP's graphs and IPOPT solvers are
    shared further, by every environment with as many hills
    (:mod:`trajopt.refinement.casadi_model`), so a new scenario builds nothing its hill count has
    not built before. The options are frozen and hashable (an ``ipopt`` dict as sorted pairs, a
    ``path_constraints`` list as a tuple), so equal options always share one refiner. Unknown
    method, key, or an option value that cannot be made hashable -> ``InputError`` naming it.
    """
    if options is not None and kwargs:
        raise InputError("refine options: give an options object/dict or keywords, not both")
    entry = _entry(method)
    opts = entry.options_cls.from_dict(kwargs if options is None else options, method)
    per_env = _CACHE.setdefault(env, {})
    key = (method, opts)
    ref = per_env.get(key)
    if ref is None:
        ref = entry.refiner_class()(env, **opts.kwargs())
        per_env[key] = ref
    return ref


def refine(env: Environment, seed: Path, method: str = "nlp", **options: Any) -> RefineResult:
    """Refine ``seed`` with ``method`` (a cached refiner for ``env``/options)."""
    return make_refiner(method, env, **options).solve(seed)
