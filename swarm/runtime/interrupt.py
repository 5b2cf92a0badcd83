"""Ctrl-C that is never lost: SIGINT recorded while a native solver runs, raised after it.

CasADi's IPOPT interface polls Python for signals during a solve; a Ctrl-C then raises
inside the solver, which turns it into a failed solve (``NonIpopt_Exception_Thrown``), the
refiner's next round starts afresh, and the interrupt is gone: an interrupted ``fireswarm
mission`` used to finish with exit 0 and overwrite the previous outputs. Inside
:func:`sigint_deferred` SIGINT only sets a flag (our handler, which the solver's polling
runs without an error to swallow) and is blocked in the calling thread (so no native handler
of the solver sees it either; it stays pending and is recorded when the block ends); on
leaving the block a recorded interrupt is raised as :class:`KeyboardInterrupt`. A Ctrl-C is
thus answered after the solve in progress (milliseconds to seconds), never swallowed.
Several Ctrl-C during one block are one interrupt.

Where ``signal.pthread_sigmask`` does not exist (Windows) only the flag is used; outside the
main thread (where Python runs no signal handlers) the block does nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

__all__ = ["sigint_deferred", "deferring_solves"]


@contextlib.contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold SIGINT back for the ``with`` block; a Ctrl-C during it is raised right after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if signal.getsignal(signal.SIGINT) in (signal.SIG_IGN, None):
        yield  # SIGINT ignored (e.g. a background job of a shell): leave it so
        return
    hits: list[int] = []

    def record(signum: int, frame: object) -> None:
        hits.append(signum)

    previous = signal.signal(signal.SIGINT, record)
    mask = getattr(signal, "pthread_sigmask", None)
    old = mask(signal.SIG_BLOCK, {signal.SIGINT}) if mask is not None else None
    try:
        yield
    finally:
        if mask is not None:
            if signal.SIGINT in signal.sigpending():
                hits.append(signal.SIGINT)
            mask(signal.SIG_SETMASK, old)  # a pending SIGINT is delivered now
        signal.signal(signal.SIGINT, previous)
    if hits:
        raise KeyboardInterrupt


class deferring_solves:  # noqa: N801 - a thin wrapper, named for what it does
    """``refiner`` with every call that runs a native solve (:data:`SOLVING`: ``solve`` and
    ``polish``, one more round of it) inside :func:`sigint_deferred`; all other attributes
    are the refiner's own. Every leg's refiner is wrapped in it
    (:func:`swarm.planning.legs.solving_refiner`), so whichever code drives the solves (the
    mission, the order's leg matrix, the dispatch, the multi-start driver), a Ctrl-C during
    one is raised after it."""

    #: The refiner's methods that run a solver.
    SOLVING = ("solve", "polish")

    def __init__(self, refiner: object) -> None:
        self._refiner = refiner

    def __getattr__(self, name: str) -> object:
        attr = getattr(self._refiner, name)
        if name not in self.SOLVING:
            return attr

        def deferred(*args: object, **kwargs: object) -> object:
            with sigint_deferred():
                return attr(*args, **kwargs)  # type: ignore[operator]

        return deferred
