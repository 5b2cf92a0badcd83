"""Files the user gives fireswarm and files it writes: read within bounds, written whole.

**Reading** (scenario files, ``mission.json``): :func:`read_text` reads at most a stated
number of bytes (a scenario is refused beyond :data:`MAX_SCENARIO_BYTES`, a mission beyond
:data:`MAX_MISSION_BYTES`: ``--scenario /dev/zero`` is one line, not an exhausted memory),
and :func:`loads` parses JSON or TOML and refuses anything nested deeper than
:data:`MAX_DEPTH` lists or tables inside one another before any code walks it (the parsers
and every recursive validator would otherwise die of ``RecursionError``). Each raises the
caller's input-error class (a ``ValueError`` subclass naming the file).

**Writing**: :func:`write_atomic` is the one way fireswarm writes a file the user named
(``mission.json``, the exports, the view, ``scenario export``): the bytes go to a uniquely
named temporary file in the target's folder (never a fixed name, so a symlink planted there
is never followed and two writers never share one), are flushed and ``fsync``-ed, get the
mode a plain ``open()`` would give (``0666`` less the umask), and replace the target in one
``os.replace``: a reader sees the old file or the new one, never half of one. On any error
(a full disk, an interrupt) the temporary is removed and the old file is left as it was;
an ``OSError`` becomes an :class:`OutputError`, one line naming the user's path and what to
do.

**Output folders**: :class:`OutputFolder` is a run's ``--out`` folder: checked and created
before any work (and removed again if the run fails before it publishes anything), a
private staging folder inside it whose files are published together
(:meth:`OutputFolder.publish`), outputs of an earlier run that this run owns but did not
rewrite removed (so the folder never mixes two runs), and staging folders left by killed
runs (``kill -9``) removed by the next run. See docs/architecture.md ("The command").
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path as FilePath
from typing import Any

__all__ = ["MAX_DEPTH", "MAX_MISSION_BYTES", "MAX_SCENARIO_BYTES", "OutputError",
           "OutputFolder", "loads", "read_text", "same_file", "save_figure", "write_atomic"]

#: Largest scenario file read (bytes). A DEM belongs in a GeoTIFF (``kind = "geotiff"``);
#: an inline ``heightmap`` this size is about 4 million cells.
MAX_SCENARIO_BYTES = 64 * 2 ** 20
#: Largest ``mission.json`` read (bytes): the 3601 x 3601 tile's with the dispatch of 20 UAVs
#: is 46 MB.
MAX_MISSION_BYTES = 512 * 2 ** 20
#: Deepest nesting of lists / tables accepted in a scenario or mission.json (theirs is 6).
MAX_DEPTH = 32
#: Prefix of a run's staging folder inside its ``--out`` folder.
STAGE_PREFIX = ".fireswarm-"
#: A staging folder of an older fireswarm (no owner in its name) is stale after this long.
LEGACY_STAGE_AGE_S = 24 * 3600.0


class OutputError(ValueError):
    """An output the user named cannot be written: the message names the option and the path
    and says what to do."""


def _mib(n: int) -> str:
    return f"{n / 2 ** 20:g} MiB"


# --------------------------------------------------------------------------------------------
# reading


def read_text(path: str | FilePath, source: str, limit: int,
              error: type[ValueError] = ValueError) -> str:
    """The UTF-8 text of ``path``, read in at most ``limit`` bytes; ``error(...)`` (naming
    ``source``) if it is larger, cannot be read or is not UTF-8 text."""
    p = FilePath(path)
    try:
        with open(p, "rb") as f:
            data = f.read(limit + 1)
    except OSError as e:
        raise error(f"{source}: cannot read {str(p)!r}: {e.strerror or e}") from None
    if len(data) > limit:
        raise error(f"{source}: larger than the {_mib(limit)} a file of this kind may be "
                    f"(is {str(p)!r} the right file?)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise error(f"{source}: not a UTF-8 text file (byte {e.start} is "
                    f"{data[e.start:e.start + 1]!r})") from None


def nested_deeper_than(obj: Any, limit: int) -> bool:
    """Whether lists / dicts nest deeper than ``limit`` in ``obj`` (iterative: no recursion)."""
    stack = [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if d > limit:
            return True
        for v in (o.values() if isinstance(o, dict) else o):
            if isinstance(v, (dict, list)):
                stack.append((v, d + 1))
    return False


def loads(text: str, kind: str, source: str, error: type[ValueError] = ValueError,
          max_depth: int = MAX_DEPTH) -> Any:
    """``text`` parsed as ``kind`` ("json" or "toml"); ``error(...)`` naming ``source`` when it
    is not valid or nests lists / tables deeper than ``max_depth``."""
    import tomllib

    deep = (f"{source}: lists or tables nested deeper than {max_depth} levels (a fireswarm "
            "file is a few levels deep)")
    try:
        obj = json.loads(text) if kind == "json" else tomllib.loads(text)
    except json.JSONDecodeError as e:
        raise error(f"{source}: not valid JSON: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{source}: not valid TOML: {e}") from None
    except RecursionError:  # the parsers recurse once per level
        raise error(deep) from None
    if isinstance(obj, (dict, list)) and nested_deeper_than(obj, max_depth):
        raise error(deep)
    return obj


# --------------------------------------------------------------------------------------------
# writing


def same_file(a: str | FilePath, b: str | FilePath) -> bool:
    """Whether paths ``a`` and ``b`` name one file (the same path, a link, a hard link)."""
    a, b = FilePath(a), FilePath(b)
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and a.samefile(b))
    except OSError:
        return False


def _umask() -> int:
    try:  # Linux: read it without changing it (os.umask would, for a moment, for every thread)
        for line in FilePath("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


_HINTS = {
    errno.ENOSPC: "no space left on the device; free some space or write elsewhere",
    errno.EDQUOT: "disk quota exceeded; free some space or write elsewhere",
    errno.EACCES: "permission denied; write elsewhere or change the folder's permissions",
    errno.EPERM: "not permitted; write elsewhere",
    errno.EROFS: "the file system is read-only; write elsewhere",
}


def _oserror(key: str, path: FilePath, e: OSError) -> OutputError:
    why = _HINTS.get(e.errno or 0, e.strerror or str(e))
    return OutputError(f"{key}: cannot write {str(path)!r}: {why} (nothing was changed)")


def check_target(path: str | FilePath, key: str = "--out",
                 inputs: Iterable[str | FilePath] = (), what: str = "input") -> FilePath:
    """``path`` checked as a file to write: not a folder, in a folder that exists, none of
    ``inputs`` (the files the command reads, ``what`` they are); :class:`OutputError`
    naming ``key`` otherwise."""
    p = FilePath(path)
    if not str(path).strip():
        raise OutputError(f"{key}: empty file name")
    if p.is_dir():
        raise OutputError(f"{key}: {str(p)!r} is a folder; give the file to write "
                          f"(e.g. {str(p / 'name')!r})")
    folder = p.parent
    if not folder.is_dir():
        raise OutputError(f"{key}: no folder {str(folder)!r} to write {p.name!r} in; create "
                          "it first or give another path")
    for src in inputs:
        if same_file(p, src):
            raise OutputError(f"{key}: {str(p)!r} is the {what} {FilePath(src).name!r}; "
                              "choose another file")
    return p


def write_atomic(path: str | FilePath, data: str | bytes, key: str = "--out",
                 inputs: Iterable[str | FilePath] = (), what: str = "input") -> FilePath:
    """Write ``data`` (text as UTF-8) to ``path`` whole or not at all (module text); returns
    the path. :class:`OutputError` naming ``key`` when it cannot be written (nothing is
    changed then) or when ``path`` is one of ``inputs`` (the ``what`` the command reads)."""
    if isinstance(data, str):
        raw = data.encode("utf-8")
    elif isinstance(data, (bytes, bytearray, memoryview)):
        raw = bytes(data)
    else:
        raise TypeError(f"write_atomic: need str or bytes, got {type(data).__name__}")
    p = check_target(path, key, inputs, what)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    except OSError as e:
        raise _oserror(key, p, e) from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(raw)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # as a plain open() would (mkstemp makes it 0600)
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise _oserror(key, p, e) from None
        raise
    with contextlib.suppress(OSError):  # the rename itself durable (best effort)
        dfd = os.open(p.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    return p


# --------------------------------------------------------------------------------------------
# output folders


def _start_time(pid: int) -> int:
    """The process's start time (clock ticks since boot, Linux /proc), 0 where unknown."""
    try:
        stat = FilePath(f"/proc/{pid}/stat").read_text()
        return int(stat.rsplit(")", 1)[1].split()[19])
    except (OSError, ValueError, IndexError):
        return 0


def _alive(pid: int, start: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        pass
    now = _start_time(pid)
    return start == 0 or now == 0 or now == start  # a reused pid started at another time


def stale_stages(folder: FilePath) -> list[FilePath]:
    """Staging folders in ``folder`` whose run is gone: named for a process that no longer
    exists (``.fireswarm-<pid>-<start>-...``), or of an older fireswarm (no owner in the
    name) and untouched for :data:`LEGACY_STAGE_AGE_S`."""
    out = []
    try:
        entries = list(folder.iterdir())
    except OSError:
        return out
    for p in entries:
        if not p.name.startswith(STAGE_PREFIX) or not p.is_dir() or p.is_symlink():
            continue
        parts = p.name[len(STAGE_PREFIX):].split("-")
        if len(parts) >= 3 and parts[0].isdigit() and parts[1].isdigit():
            if not _alive(int(parts[0]), int(parts[1])):
                out.append(p)
        else:
            with contextlib.suppress(OSError):
                if time.time() - p.stat().st_mtime > LEGACY_STAGE_AGE_S:
                    out.append(p)
    return out


@contextlib.contextmanager
def _locked(folder: FilePath) -> Iterator[None]:
    """An exclusive ``flock`` on the folder itself: publishers into one folder take turns."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


class OutputFolder:
    """A run's output folder ``out`` (``key``: the option that named it, for errors).

    Made at once (with its missing parents) and checked writable: a file where the folder
    should be, or a folder that cannot be written in, is an :class:`OutputError` before any
    work. :attr:`stage` is a private staging folder inside it; the run writes there and
    :meth:`publish` moves everything into ``out``. ``owns(name)`` says which names in
    ``out`` a run of this kind writes: those the published run did not write are removed
    (they belong to an earlier run). Leaving the ``with`` block without publishing (an
    error, Ctrl-C) removes the stage and the folders this object created, if they are
    still empty. Staging folders of killed runs are removed on entry (:func:`stale_stages`).
    """

    def __init__(self, out: str | FilePath, key: str = "--out",
                 owns: Callable[[str], bool] = lambda name: False) -> None:
        if not str(out).strip():
            raise OutputError(f"{key}: empty folder name")
        self.out = FilePath(out)
        self.key = key
        self.owns = owns
        self.published = False
        if self.out.exists() and not self.out.is_dir():
            raise OutputError(f"{key}: {str(out)!r} is a file, not a folder")
        missing = []
        p = self.out
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        self.created = missing  # deepest first
        try:
            self.out.mkdir(parents=True, exist_ok=True)
            for old in stale_stages(self.out):
                shutil.rmtree(old, ignore_errors=True)
            pid = os.getpid()
            self.stage = FilePath(tempfile.mkdtemp(
                prefix=f"{STAGE_PREFIX}{pid}-{_start_time(pid)}-", dir=self.out))
        except OSError as e:
            self._remove_created()
            raise OutputError(f"{key}: cannot write in {out}: {e.strerror or e}") from None

    def __enter__(self) -> OutputFolder:
        return self

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> None:
        self.close()
        if isinstance(exc, OutputError) and str(self.stage) in str(exc):
            # a write into the stage failed (a full disk): name the user's folder
            raise OutputError(str(exc).replace(str(self.stage), str(self.out))) from None

    def _remove_created(self) -> None:
        for d in self.created:  # deepest first; only if still empty
            with contextlib.suppress(OSError):
                d.rmdir()

    def close(self) -> None:
        """Remove the stage; when nothing was published, the folders made for this run too."""
        if self.stage.exists():
            shutil.rmtree(self.stage, ignore_errors=True)
        if not self.published:
            self._remove_created()

    def publish(self, last: str | None = None) -> list[FilePath]:
        """Move every file of the stage into the folder (one ``os.replace`` each; ``last``
        goes last, so that a reader who sees it sees the rest), remove what :attr:`owns`
        claims and this run did not write, remove the stage. Publishers into one folder
        take turns (a lock on the folder) and Ctrl-C is held back meanwhile: a run is
        published whole."""
        from .interrupt import sigint_deferred

        names = sorted(p.name for p in self.stage.iterdir())
        names.sort(key=lambda n: n == last)
        with _locked(self.out), sigint_deferred():
            for n in names:
                if n == last:
                    self._remove_stale(set(names))
                os.replace(self.stage / n, self.out / n)
            if last not in names:
                self._remove_stale(set(names))
            self.stage.rmdir()
            self.published = True
        return [self.out / n for n in names]

    def _remove_stale(self, written: set[str]) -> None:
        for p in self.out.iterdir():
            if p.name in written or not self.owns(p.name):
                continue
            if p.is_symlink() or p.is_file():
                with contextlib.suppress(OSError):
                    p.unlink()


def save_figure(fig: Any, path: str | FilePath, dpi: float) -> FilePath:
    """``fig`` written to ``path`` (its format from the suffix) whole or not at all, through
    the one atomic writer (:func:`swarm.runtime.fileio.write_atomic`)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format=FilePath(path).suffix[1:])
    return write_atomic(path, buf.getvalue(), "--out")
