"""Batches of independent work run in this process, on joblib workers, or on a
dask.distributed scheduler: the one place the leg matrix (:mod:`swarm.planning.order`) and the
dispatch (:mod:`swarm.fleet.dispatch`) fan out their planning (docs/architecture.md).

Where a batch runs never changes what it returns: every batch is planned by the same
function from the same inputs (its own random streams), so the results are bit-identical
in this process, on joblib's workers and on a dask cluster (``tests/test_parallel.py``
runs a real ``dask scheduler`` and two ``dask worker`` processes)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

from trajopt.base.errors import InputError

__all__ = ["Call", "Pending", "SchedulerError", "PROBE_TIMEOUT", "POOL_WORTH", "check_scheduler",
           "map_batches", "n_workers", "start_batches"]

#: Seconds a dask scheduler has to answer :func:`check_scheduler` (and to accept the client).
PROBE_TIMEOUT = 5.0
#: Address schemes of dask.distributed other than tcp://, left to its client to connect to
#: (within :data:`PROBE_TIMEOUT`); ``inproc://`` is a LocalCluster in this process.
OTHER_SCHEMES = ("inproc", "tls", "ws", "wss", "ucx")
#: Largest first message a scheduler sends (its handshake is a few hundred bytes).
_HANDSHAKE_MAX = 1 << 20


class SchedulerError(InputError):
    """The ``--dask`` address is not a dask scheduler one can use (the message says why)."""

#: Seconds of work (estimated from the first batch) below which the rest of a joblib map
#: stays in this process: starting the workers (processes importing numpy, scipy, CasADi)
#: costs 2-8 s of wall time on a 2-core machine (measured: yan2024's five shared routes
#: took 0.6 s here and 8.4 s with the pool's start), and two workers only halve the work.
POOL_WORTH = 6.0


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
    dask scheduler at address ``dask`` (every batch), else on ``n_jobs`` joblib workers.
    With joblib the first batch runs in this process; the others follow it here too when
    they would take less than :data:`POOL_WORTH` seconds at its pace (one worker, one
    batch, or little work: the pool's start would cost more than it saves)."""
    batches = [b for b in batches if b]
    if not batches:
        return []
    if dask:
        try:
            from dask.distributed import Client
        except ImportError:
            raise SchedulerError("--dask: needs dask.distributed (pip install "
                                 "'dask[distributed]')"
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
    t0 = time.perf_counter()
    out = list(fn(batches[0]))
    rest = batches[1:]
    if workers == 1 or not rest or (time.perf_counter() - t0) * len(rest) < POOL_WORTH:
        return out + [r for b in rest for r in fn(b)]
    from joblib import Parallel, delayed

    return out + [r for res in Parallel(n_jobs=min(workers, len(rest)))(
        delayed(fn)(b) for b in rest) for r in res]


class Pending:
    """Batches started by :func:`start_batches`: :meth:`result` waits for them and returns
    what :func:`map_batches` would have (the same values, in batch order)."""

    def __init__(self, collect: Callable[[], list[Any]]) -> None:
        self._collect, self._out = collect, None

    def result(self) -> list[Any]:
        if self._out is None:
            self._out = self._collect()
        return self._out


def start_batches(fn: Callable[[Any], Sequence[Any]], batches: Sequence[Any],
                  n_jobs: int = -1, dask: str | None = None) -> Pending:
    """Start ``fn(batch)`` for every non-empty batch now, on the dask scheduler at ``dask``
    or on ``n_jobs`` joblib workers (joblib dispatches them from a thread of its own), and
    return at once: the caller goes on with other work meanwhile (the dispatch's shared
    routes while the locator's legs are planned). With one worker the batches wait and run
    here when the result is asked for."""
    batches = [b for b in batches if b]
    if not batches:
        return Pending(list)
    if dask:
        try:
            from dask.distributed import Client
        except ImportError:
            raise SchedulerError("--dask: needs dask.distributed (pip install "
                                 "'dask[distributed]')"
                             ) from None
        client = Client(dask)
        futures = [client.submit(fn, b, pure=False) for b in batches]

        def gather() -> list[Any]:
            try:
                return [r for f in futures for r in f.result()]
            finally:
                client.close()

        return Pending(gather)
    workers = n_workers(n_jobs)
    if workers == 1:
        return Pending(lambda: [r for b in batches for r in fn(b)])
    from joblib import Parallel, delayed

    gen = Parallel(n_jobs=min(workers, len(batches)), return_as="generator")(
        delayed(fn)(b) for b in batches)
    return Pending(lambda: [r for res in gen for r in res])
