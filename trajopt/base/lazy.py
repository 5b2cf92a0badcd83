"""The one mechanism behind the lazy package façades (``swarm`` and ``trajopt``).

A façade names its public objects and the module defining each; :func:`lazy_exports` gives it
the module ``__getattr__`` and ``__dir__`` of PEP 562, so that ``import swarm`` or
``import trajopt`` costs nothing until a name is used, and ``from trajopt import check`` loads
exactly the module that defines ``check``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, table: Mapping[str, str]
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: each name of ``table`` is loaded from its
    module (relative to the package, e.g. ``"terrains.terrain"``) on first use and kept on the
    package; any other name is an AttributeError naming it."""

    def __getattr__(name: str) -> Any:
        mod = table.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{mod}", package), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(table))

    return __getattr__, __dir__
