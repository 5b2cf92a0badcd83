"""A dask.distributed cluster on this machine's loopback interface, started with the
``dask`` command of the installed ``distributed`` (a ``dask scheduler`` and ``dask worker``
subprocesses), for the tests and the benchmark of ``--dask`` (docs/swarm.md): what a user
does by hand, ``dask scheduler`` in one terminal and ``dask worker ADDRESS`` in others,
then ``fireswarm mission --dask ADDRESS``.

    with local_cluster(workers=2) as address:
        mission = plan_mission(scenario, dispatch=True, dask=address)
"""

from __future__ import annotations

import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

__all__ = ["local_cluster", "ClusterError"]


class ClusterError(RuntimeError):
    """The cluster did not come up (the message carries the processes' last words)."""


def _stop(procs: list[subprocess.Popen]) -> None:
    """End the processes this module started, by their handles: terminate, wait, kill."""
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=15)


@contextlib.contextmanager
def local_cluster(workers: int = 2, threads: int = 1, timeout: float = 120.0,
                  env: dict[str, str] | None = None) -> Iterator[str]:
    """Start ``python -m dask scheduler`` on 127.0.0.1 (a free port, no dashboard) and
    ``workers`` ``python -m dask worker`` processes of ``threads`` threads each (no nanny:
    one process per worker), wait until every worker has joined, and yield the
    scheduler's address (``tcp://127.0.0.1:PORT``); the processes are stopped on exit.
    They inherit this process's environment (``PYTHONPATH``: the same code), with ``env``
    on top and ``OMP_NUM_THREADS`` = ``threads`` unless given. Raises
    :class:`ClusterError` if the cluster is not up within ``timeout`` seconds, or if
    dask.distributed (the ``dask`` extra) is not installed."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ClusterError("local_cluster: needs dask.distributed (pip install "
                           "'dask[distributed]')") from None

    base = dict(os.environ)
    base.setdefault("OMP_NUM_THREADS", str(threads))
    base.update(env or {})
    procs: list[subprocess.Popen] = []
    with tempfile.TemporaryDirectory(prefix="fireswarm-dask-") as tmp:
        info = Path(tmp) / "scheduler.json"
        logs = [open(Path(tmp) / f"{k}.log", "w+") for k in range(workers + 1)]  # noqa: SIM115
        try:
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                 "--port", "0", "--no-dashboard", "--scheduler-file", str(info)],
                stdout=logs[0], stderr=subprocess.STDOUT, env=base, cwd=tmp))
            t_end = time.monotonic() + timeout
            while not (info.exists() and info.stat().st_size):
                if procs[0].poll() is not None or time.monotonic() > t_end:
                    raise ClusterError(_words("the dask scheduler did not start", logs))
                time.sleep(0.1)
            time.sleep(0.1)  # the file is written in one go, but let it be closed
            address = json.loads(info.read_text())["address"]
            for k in range(workers):
                procs.append(subprocess.Popen(
                    [sys.executable, "-m", "dask", "worker", address, "--host", "127.0.0.1",
                     "--nthreads", str(threads), "--nworkers", "1", "--no-nanny",
                     "--no-dashboard", "--local-directory", tmp, "--name", f"w{k}"],
                    stdout=logs[k + 1], stderr=subprocess.STDOUT, env=base, cwd=tmp))
            with Client(address, timeout=timeout) as client:
                try:
                    client.wait_for_workers(workers, timeout=max(t_end - time.monotonic(), 1))
                except TimeoutError:
                    raise ClusterError(_words(f"{workers} dask workers did not join",
                                              logs)) from None
            yield address
        finally:
            _stop(procs[::-1])
            for f in logs:
                f.close()


def _words(what: str, logs: list) -> str:
    """``what``, with the last line each process wrote."""
    last = []
    for f in logs:
        f.flush()
        f.seek(0)
        lines = [x.strip() for x in f.read().splitlines() if x.strip()]
        if lines:
            last.append(lines[-1])
    return what + (": " + " | ".join(last) if last else "")
