"""Small CasADi functions compiled to native code with the machine's C compiler, cached on disk.

:func:`compiled` takes an SX :class:`casadi.Function`, generates its C source
(:class:`casadi.CodeGenerator`), compiles it once into a shared library in the user's cache
folder and loads it with :func:`casadi.external`. The library's name carries a hash of the
generated source, the CasADi version and the compiler flags (like numba's ``cache=True``):
a second process, or a second terrain with the same structure, loads it in milliseconds;
a changed function gets a new file (the hash also covers the operating system, the machine
architecture and the compiler's path, so a home folder shared between machines is safe).
The refiners' point functions (:func:`trajopt.refinement.casadi_model.point_function`) are a few
hundred scalar operations, evaluated K times per IPOPT iteration: compiled, they run about
3x faster than CasADi's SX virtual machine (measured: 0.18 against 0.54 ms per mapped call
at K = 256, 15 hills).

Without a compiler (``cc``/``gcc`` not on ``PATH``, or ``$CC`` unusable), when compilation
fails, or when ``FIRESWARM_JIT=0``, the interpreted function is returned unchanged: the
same numbers up to floating-point rounding, only slower. The folder is
``$FIRESWARM_CACHE`` or ``$XDG_CACHE_HOME/fireswarm`` (default ``~/.cache/fireswarm``),
subfolder ``casadi``.
"""

from __future__ import annotations

import hashlib
import logging
import os
import platform
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import Any

__all__ = ["compiled", "compiler", "cache_dir", "FLAGS"]

log = logging.getLogger(__name__)

#: Compiler flags: optimised, position-independent, no fused multiply-add contraction (the
#: compiled function rounds like the interpreted one, operation by operation).
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")

_LOADED: dict[str, Any] = {}


def cache_dir() -> Path:
    """Where the compiled libraries live (module docstring)."""
    root = os.environ.get("FIRESWARM_CACHE")
    if not root:
        xdg = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        root = os.path.join(xdg, "fireswarm")
    return Path(root) / "casadi"


def compiler() -> str | None:
    """The C compiler to use (``$CC``, else ``cc``, else ``gcc``), or None: no compilation
    (also when ``FIRESWARM_JIT=0``)."""
    if os.environ.get("FIRESWARM_JIT", "1").strip() in ("0", "no", "false", "off"):
        return None
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name:
            found = shutil.which(name)
            if found:
                return found
    return None


def compiled(fn: Any, derivatives: bool = False) -> Any:
    """``fn`` (a CasADi SX Function) as a loaded native library, or ``fn`` itself when no
    compiler is available or compilation fails (module docstring). Same signature.

    ``derivatives=True`` compiles its first-order forward and reverse derivatives into the
    same library (CasADi finds them by name), for graphs that CasADi differentiates
    further (the compiled function alone has no derivatives)."""
    cc = compiler()
    if cc is None:
        return fn
    import casadi as ca

    name = fn.name()
    try:
        cg = ca.CodeGenerator(name + ".c", {"with_header": False})
        cg.add(fn)
        if derivatives:
            cg.add(fn.forward(1))
            cg.add(fn.reverse(1))
        source = cg.dump()
    except Exception as e:  # pragma: no cover - a function CasADi cannot generate
        log.debug("casadi_jit: no C code for %s (%s); interpreted", name, e)
        return fn
    tag = [ca.__version__, platform.system(), platform.machine(), cc, " ".join(FLAGS), source]
    digest = hashlib.sha256("\n".join(tag).encode()).hexdigest()[:20]
    lib = cache_dir() / f"{name}_{digest}.so"
    key = str(lib)
    hit = _LOADED.get(key)
    if hit is not None:
        return hit
    try:
        if not lib.exists():
            _build(cc, source, lib)
        out = ca.external(name, key)
    except Exception as e:  # no writable cache, a broken compiler, a library that won't load
        log.info("casadi_jit: compiling %s failed (%s); using the interpreted function",
                 name, e)
        return fn
    _LOADED[key] = out
    return out


def _build(cc: str, source: str, lib: Path) -> None:
    """Compile ``source`` into ``lib`` through a temporary folder and one atomic rename (two
    processes compiling at once each write their own file; the last rename wins)."""
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        c_file = Path(tmp) / "f.c"
        so_file = Path(tmp) / "f.so"
        c_file.write_text(source)
        res = subprocess.run([cc, *FLAGS, "-o", str(so_file), str(c_file), "-lm"],
                             capture_output=True, text=True, timeout=120)
        if res.returncode != 0 or not so_file.exists():
            raise RuntimeError(f"{cc} exited {res.returncode}: {res.stderr.strip()[:200]}")
        os.replace(so_file, lib)
