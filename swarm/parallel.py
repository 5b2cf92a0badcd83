"""Batches of independent work run in this process, on joblib workers, or on a
dask.distributed scheduler: the one place the leg matrix (:mod:`swarm.order`) and the
dispatch (:mod:`swarm.dispatch`) fan out their planning (docs/architecture.md)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

__all__ = ["Call", "map_batches", "n_workers"]


class Call:
    """A picklable ``fn(scenario, batch, *args)`` closure for the workers."""

    def __init__(self, fn: Callable[..., Any], scenario: Any, *args: Any) -> None:
        self.fn, self.scenario, self.args = fn, scenario, args

    def __call__(self, batch: Any) -> Any:
        return self.fn(self.scenario, batch, *self.args)


def n_workers(n_jobs: int | None) -> int:
    """Workers for joblib's ``n_jobs`` (None or -1: every core)."""
    from joblib import cpu_count

    return cpu_count() if n_jobs in (None, -1) else max(1, int(n_jobs))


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

        with Client(dask) as client:
            return [r for f in [client.submit(fn, b, pure=False) for b in batches]
                    for r in f.result()]
    workers = n_workers(n_jobs)
    if workers == 1 or len(batches) == 1:
        return [r for b in batches for r in fn(b)]
    from joblib import Parallel, delayed

    return [r for res in Parallel(n_jobs=min(workers, len(batches)))(
        delayed(fn)(b) for b in batches) for r in res]
