"""Batches of independent work run in this process, on joblib workers, or on a
dask.distributed scheduler: the one place the leg matrix (:mod:`swarm.order`) and the
dispatch (:mod:`swarm.dispatch`) fan out their planning (docs/architecture.md)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["Call", "SchedulerError", "PROBE_TIMEOUT", "check_scheduler", "map_batches",
           "n_workers"]

#: Seconds a dask scheduler has to answer :func:`check_scheduler` (and to accept the client).
PROBE_TIMEOUT = 5.0
#: Address schemes of dask.distributed other than tcp://, left to its client to connect to
#: (within :data:`PROBE_TIMEOUT`); ``inproc://`` is a LocalCluster in this process.
OTHER_SCHEMES = ("inproc", "tls", "ws", "wss", "ucx")
#: Largest first message a scheduler sends (its handshake is a few hundred bytes).
_HANDSHAKE_MAX = 1 << 20


class SchedulerError(ValueError):
    """The ``--dask`` address is not a dask scheduler one can use (the message says why)."""


class Call:
    """A picklable ``fn(scenario, batch, *args)`` closure for the workers."""

    def __init__(self, fn: Callable[..., Any], scenario: Any, *args: Any) -> None:
        self.fn, self.scenario, self.args = fn, scenario, args

    def __call__(self, batch: Any) -> Any:
        return self.fn(self.scenario, batch, *self.args)


def n_workers(n_jobs: int | None) -> int:
    """Workers for joblib's ``n_jobs``: None or -1 every core, else ``n_jobs`` but never more
    than the cores (each worker holds a copy of the scenario and its solvers: more workers
    than cores only add memory)."""
    from joblib import cpu_count

    cores = cpu_count()
    return cores if n_jobs in (None, -1) else max(1, min(int(n_jobs), cores))


def check_scheduler(address: str, timeout: float = PROBE_TIMEOUT, key: str = "--dask") -> str:
    """``address`` checked to be a dask.distributed scheduler within ``timeout`` seconds; the
    address as ``tcp://host:port``. A scheduler speaks first on a new connection (its
    handshake: an 8-byte frame length, then a small msgpack message naming ``compression``
    and ``python``); whatever does not (a closed port, a web server, a silent socket) is
    refused with :class:`SchedulerError` naming ``key`` before any work is sent. (Connected
    to directly, distributed would retry a closed port for 30 s and read a web server's
    ``HTTP/1.1`` as a frame length of 3 EiB.) The other schemes of :data:`OTHER_SCHEMES`
    (``inproc://``, ``tls://``, ...) are returned as given: :func:`map_batches` connects to
    them with the same timeout."""
    import socket
    import struct
    import time

    text = str(address).strip()
    rest = text[len("tcp://"):] if text.startswith("tcp://") else text
    scheme = rest.split("://", 1)[0] if "://" in rest else ""
    if scheme in OTHER_SCHEMES:  # probed by the client's own connection, within its timeout
        return text
    if scheme:
        raise SchedulerError(f"{key}: unknown scheduler address scheme {scheme!r} (use "
                             f"tcp://HOST:PORT), got {text!r}")
    host, sep, port = rest.rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise SchedulerError(f"{key}: need a scheduler address tcp://HOST:PORT, got {text!r}")
    url = f"tcp://{rest}"
    deadline = time.monotonic() + timeout

    def left() -> float:
        return max(deadline - time.monotonic(), 1e-3)

    try:
        with socket.create_connection((host, int(port)), timeout=left()) as sock:
            def read(n: int) -> bytes:
                buf = b""
                while len(buf) < n:
                    sock.settimeout(left())
                    chunk = sock.recv(n - len(buf))
                    if not chunk:
                        break
                    buf += chunk
                return buf

            head = read(8)
            if len(head) < 8:
                raise SchedulerError(f"{key}: {url} closed the connection without answering "
                                     "as a dask scheduler")
            (n,) = struct.unpack("<Q", head)
            if not 0 < n <= _HANDSHAKE_MAX:
                raise SchedulerError(f"{key}: {url} answered, but not as a dask scheduler "
                                     f"(it sent {head!r}); is it another service?")
            body = read(n)
    except TimeoutError:
        raise SchedulerError(f"{key}: {url} did not answer as a dask scheduler within "
                             f"{timeout:g} s (a scheduler speaks first; is it another "
                             "service, or none?)") from None
    except OSError as e:
        raise SchedulerError(f"{key}: no dask scheduler at {url}: "
                             f"{e.strerror or type(e).__name__}") from None
    if b"compression" not in body or b"python" not in body:
        raise SchedulerError(f"{key}: {url} answered, but not with a dask scheduler's "
                             "handshake")
    return url


def map_batches(fn: Callable[[Any], Sequence[Any]], batches: Sequence[Any], n_jobs: int = -1,
                dask: str | None = None) -> list[Any]:
    """``fn(batch)`` for every non-empty batch, results concatenated in batch order: on the
    dask scheduler at address ``dask``, else on ``n_jobs`` joblib workers (in this process
    when one worker or one batch)."""
    batches = [b for b in batches if b]
    if not batches:
        return []
    if dask:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError("--dask: needs dask.distributed (pip install 'dask[distributed]')"
                             ) from None

        address = check_scheduler(dask)
        try:
            client = Client(address, timeout=PROBE_TIMEOUT)
        except (OSError, TimeoutError) as e:  # the connection only: refused, timed out
            raise SchedulerError(f"--dask: cannot connect to the scheduler at {address}: "
                                 f"{str(e).splitlines()[0] if str(e) else type(e).__name__}"
                                 ) from None
        with client:
            return [r for f in [client.submit(fn, b, pure=False) for b in batches]
                    for r in f.result()]
    workers = n_workers(n_jobs)
    if workers == 1 or len(batches) == 1:
        return [r for b in batches for r in fn(b)]
    from joblib import Parallel, delayed

    return [r for res in Parallel(n_jobs=min(workers, len(batches)))(
        delayed(fn)(b) for b in batches) for r in res]
