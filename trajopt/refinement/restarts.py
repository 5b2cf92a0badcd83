"""One multi-start driver: refine a leg from several initial paths and keep the best clear one.

Both users of multi-start go through :func:`refine_starts`:

* the mission (:func:`swarm.strategy.mission.plan_mission`) with the PSO's seeds and a few lifted
  lines, preferring the PSO's own path unless another start is clear and shorter by more
  than ``prefer_first`` (relative, default 1e-7: a tie is not worth a different route);
* :func:`multistart`, the best-known reference of the experiments, with more lines and no
  preference (the shortest clear result wins).

The rules, written once:

1. the first start is always refined, even when not clear (a repair attempt);
2. any other start is refined only when the dense check finds it clear: a start that cannot
   clear the terrain under the ceiling (a ridge above ``zmax``) sends IPOPT grinding to its
   iteration limit (measured: minutes on a 31-peak wall), and the clear starts are what
   find the ways round;
3. with ``distinct=True`` (the mission's default), a start is also skipped when it goes the
   same way round every hill (:func:`trajopt.refinement.starts.homotopy_signature`) as a class
   already searched: the class where an earlier refinement *successfully* ended, and that
   refinement's start class when its result was competitive (within ``COMPETITIVE``, 1 %,
   of the best clear length so far): a local refiner from there would, as a rule, land in
   that basin again. A failed refinement leaves both classes open, and one that drifted
   into a worse basin leaves its start's class open. This is the "one refinement per
   homotopy class" front end of issue 12. Measured on 119 legs of random scenarios
   7000-7029 against the multistart reference (``experiments/benchmark.py``'s gap): 4.9
   refinements per leg instead of 6.1 (marking result classes only), 118 legs within
   0.5 % (one at 2.6 %); marking every start's class regardless of its result saved 0.1
   more refinements but missed two legs, one by 22.6 % (a start that drifted into a worse
   basin closed the class holding the best path);
4. the kept result is the first start's, replaced by another's only when that one is clear
   and (the kept one is not clear, or it is shorter by more than ``prefer_first``);
5. (``prune=True``, the default) a start after the first is refined against the best clear
   length so far (:meth:`trajopt.refinement.refiner.Refiner.solve`'s ``beat``): once a round's path
   is no shorter, later rounds could only lengthen it, so it stops there (status
   ``Not_Competitive``) without further rounds or its dense check. Its round's path counts
   for rule 3 like a result. Measured on the paper mission: 0.76 s of CPU instead of 1.03
   s, the same lengths; on 119 random legs the same quality (below).
6. ``fallback`` starts (the mission's lifted lines on a heightmap, where each costs a
   full NLP on rough ground) are refined only when no start before them gave a verified
   optimum (a refinement that succeeded and is clear: a clear seed kept because its
   refinement failed is not one), after the others and by the same rules;
7. the kept result is polished (:meth:`trajopt.refinement.refiner.Refiner.polish`: one more round at
   twice its samples with the back-offs cut to a quarter, warm-started, where its back-offs
   grew), the others are not: one polish per leg at most.

Deterministic: no random numbers are drawn; the same starts give the same result.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..base.defaults import MULTISTART_OFFSETS
from ..base.errors import InputError
from ..base.path import Path
from ..base.result import SolverResult
from ..base.status import Status
from ..feasibility.constraints import check
from ..feasibility.environment import Environment, as_point
from .refine_result import RefineResult
from .refiner import Refiner
from .registry import make_refiner
from .starts import homotopy_signature, lifted_line

__all__ = ["MultiStartResult", "multistart", "refine_starts", "line_starts"]

#: Relative length gain under which the mission keeps the first (PSO) start's result.
PREFER_FIRST = 1e-7
#: A refinement within this fraction of the best clear length so far also marks its
#: start's homotopy class as searched (rule 3).
COMPETITIVE = 0.01


@dataclass(frozen=True, eq=False)
class MultiStartResult(SolverResult):
    """Best of several refinements of one leg.

    ``best`` is the kept result (rule 3 of the module docstring; None if nothing was
    refined); ``results`` every refinement, in the order of ``starts`` (the initial paths
    refined) with their ``labels``; ``skipped`` the labels of starts not refined (rule 2).
    ``success`` = the kept result's path passes the dense check.
    """

    best: RefineResult | None
    results: tuple[RefineResult, ...]
    starts: tuple[Path, ...]
    labels: tuple[str, ...] = field(default=())
    skipped: tuple[str, ...] = field(default=())

    @property
    def best_label(self) -> str | None:
        if self.best is None:
            return None
        return self.labels[self.results.index(self.best)]

    @property
    def path(self) -> Path | None:
        return self.best.path if self.feasible else None

    @property
    def length(self) -> float:
        return self.best.length if self.feasible else float("inf")

    @property
    def feasible(self) -> bool:
        return self.best is not None and self.best.feasible

    @property
    def attempts(self) -> tuple[tuple[str, RefineResult], ...]:
        return tuple(zip(self.labels, self.results))

    def to_dict(self, samples: bool = False) -> dict[str, Any]:
        return {
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "time_s": self.time_s,
            "length": self.length,
            "best": None if self.best is None else self.best.to_dict(samples),
            "starts": [
                {"label": lab, "length": r.length, "feasible": r.feasible, "status": r.status}
                for lab, r in zip(self.labels, self.results)
            ],
            "skipped": list(self.skipped),
        }


def line_starts(env: Environment, start: ArrayLike, end: ArrayLike, n_points: int,
                offsets: Sequence[float]) -> list[tuple[str, Path]]:
    """Lifted lines (:func:`trajopt.refinement.starts.lifted_line`) with labels ``line+0.10``
    etc."""
    return [(f"line{float(off):+.2f}", lifted_line(env, start, end, n_points,
                                                   lateral=float(off)))
            for off in offsets]


def refine_starts(
    refiner: Refiner,
    starts: Iterable[tuple[str, Path]],
    prefer_first: float = PREFER_FIRST,
    distinct: bool = False,
    prune: bool = True,
    fallback: Iterable[tuple[str, Path]] = (),
    polish: bool = True,
) -> MultiStartResult:
    """Refine labelled ``starts`` by the module docstring's rules and keep the best.

    ``prune`` (rule 5): a start after the first stops as soon as a round shows it cannot
    beat the best clear length so far (:meth:`trajopt.refinement.refiner.Refiner.solve`'s ``beat``).
    ``fallback`` (rule 6): further labelled starts, refined after ``starts`` by the same
    rules only when none of those gave a verified optimum (an iterable: it is not consumed
    otherwise, so the caller can pass a generator that builds them lazily).
    ``polish`` (rule 7, with the refiner's ``polish`` option): polish the kept result; a
    caller that refines it further passes False.
    """
    t0 = time.perf_counter()
    env = refiner.env
    results: list[RefineResult] = []
    paths: list[Path] = []
    labels: list[str] = []
    skipped: list[str] = []
    seen: set[tuple[str, ...]] = set()
    best_len = float("inf")

    def _then_fallback() -> Iterator[tuple[str, Path]]:
        yield from starts
        if not any(r.success and r.report.feasible for r in results):  # rule 6: no verified
            yield from fallback                                           # optimum yet

    for i, (label, p) in enumerate(_then_fallback()):
        if distinct and i > 0:
            sig = homotopy_signature(env, p)
            if sig in seen:
                skipped.append(label)
                continue
        rep = check(env, p)
        if i > 0 and not rep.feasible:
            skipped.append(label)
            continue
        # checked once; a later start only has to beat the best clear length so far
        r = refiner.solve(p, seed_report=rep, beat=best_len if i > 0 and prune else None,
                          polish=False)
        results.append(r)
        paths.append(p)
        labels.append(label)
        if r.report.feasible:
            best_len = min(best_len, r.length)
        ended = r.path if r.success and not r.kept_seed else (
            r.candidate if r.status == Status.NOT_COMPETITIVE else None)
        if distinct and ended is not None:
            # the class where a successful refinement ended has been searched; so has its
            # start's when the result is competitive (another start there would follow
            # it); a start that drifted into a worse basin leaves its own class open
            seen.add(homotopy_signature(env, ended))
            if ended.length <= best_len * (1 + COMPETITIVE):
                seen.add(sig if i > 0 else homotopy_signature(env, p))
    k = 0
    for i, r in enumerate(results):
        kept = results[k]
        if r.report.feasible and (not kept.report.feasible
                                  or r.length < kept.length * (1 - prefer_first)):
            k = i
    if results:
        # rule 7: only the kept result is polished; the others' resume state is dropped
        results = [refiner.polish(r) if j == k and refiner.auto_polish and polish
                   else replace(r, _resume=None) for j, r in enumerate(results)]
    best = results[k] if results else None
    iters = sum(r.iterations for r in results)
    if best is None or not best.feasible:
        status = Status.NO_FEASIBLE_START
        msg = f"none of {len(results)} refined starts gave a clear path"
    else:
        status = Status.BEST_OF_STARTS
        why = "not clear or already searched" if distinct else "not clear"
        msg = (f"best of {len(results)} starts ({len(skipped)} {why}, skipped): "
               f"{labels[k]} with length {best.length:.6g}")
    return MultiStartResult(
        success=best is not None and best.feasible, status=status, message=msg,
        iterations=iters, time_s=time.perf_counter() - t0, best=best, results=tuple(results),
        starts=tuple(paths), labels=tuple(labels), skipped=tuple(skipped))


def multistart(
    env: Environment,
    start: ArrayLike,
    end: ArrayLike,
    seeds: Iterable[Path] = (),
    offsets: Sequence[float] = MULTISTART_OFFSETS,
    method: str = "nlp",
    **options: Any,
) -> MultiStartResult:
    """The best-known reference of a leg: refine every path in ``seeds`` (e.g. PSO plans from
    several random seeds) and lifted lines at each lateral ``offset`` (fractions of the
    leg's horizontal length), keep the shortest clear result (:func:`refine_starts` with no
    preference). One cached refiner (``options`` are its) solves them all."""
    s = as_point(start, "start")
    e = as_point(end, "end")
    ref = make_refiner(method, env, **options)
    labelled: list[tuple[str, Path]] = []
    for i, sd in enumerate(seeds):
        if not isinstance(sd, Path):
            raise InputError(f"seeds[{i}]: need a trajopt.Path, got {type(sd).__name__}")
        if not (np.allclose(sd.start, s) and np.allclose(sd.end, e)):
            raise InputError(f"seeds[{i}]: its endpoints differ from start/end")
        labelled.append((f"seed[{i}]", sd))
    labelled += line_starts(env, s, e, ref.n_points, offsets)
    return refine_starts(ref, labelled, prefer_first=0.0)
