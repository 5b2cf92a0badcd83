"""CasADi + IPOPT refinement of a seed path under the clearance and bound constraints (Eqs. 5-7).

The nonlinear programme, over the free control points ``X (m - 2, 3)`` of a clamped cubic
B-spline whose end rows are the leg's endpoints ``a``, ``b`` (see :mod:`trajopt.refine` for
why each piece is what it is)::

    P        = [a; X; b]                                      (m, 3)   Eqs. 8-10
    p_j      = B_j P,   j = 1..K                              (K, 3)   constraint samples
    minimise   J(P) = sum_k P[:, k]' Q P[:, k]                         energy ~ length^2 (Eq. 4)
    s.t.       z_j - Z(x_j, y_j) - m_j(P) >= beta_j                    Eq. 7 with the margin
               lower <= X <= upper                                     Eqs. 5-7 (convex hull)

``Z`` is the terrain's own CasADi expression (Eq. 1 for :class:`GaussianHills`, the bspline
interpolant for :class:`Heightmap`). The graph is built once per (environment, m, K) and
solved again and again through ``nlpsol`` parameters ``p = [a; b; w; s]`` (endpoints,
margin branches, objective scale), bounds ``lbg = beta`` (back-offs) and the initial point:
nothing is rebuilt per leg. We call ``nlpsol`` rather than ``Opti`` because the solver
object's ``stats()`` (return status, iterations, objective history) and per-call bounds are
what the rounds need; the expressions above read the same either way.

Symbolics: ``symbolic="auto"`` builds the graph in MX. SX (scalar expressions) solves
about 10 % faster on the paper's legs (17.7 against 19.8 ms median, both measured with
``experiments/bench_refine.py``) but its build grows with hills x constraint samples: 1.6-2.3 s
per sample count on 15-hill scenarios against 0.25-0.4 s for MX, which dominates a mission
on a new scenario. ``"SX"`` (falling back to MX if the terrain's expression cannot be built
in SX) and ``"MX-expand"`` are offered for reuse-heavy work. CasADi 3.8 evaluates the
Heightmap's bspline interpolant in SX graphs too.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from .environment import Environment, as_point
from .path import Path
from .refine import Discretisation, Refiner, RefineResult, RoundOutcome, lifted_line, make_refiner
from .result import SolverResult

__all__ = ["NLPRefiner", "MultiStartResult", "refine", "multistart", "SYMBOLICS"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

SYMBOLICS = ("auto", "SX", "MX", "MX-expand")
_IPOPT_OK = ("Solve_Succeeded", "Solved_To_Acceptable_Level")
_EPS2 = 1e-12  # smoothing of |p - e| at p = e (length units squared; keeps the margin >= exact)


@dataclass
class _Built:
    nlp: dict[str, Any]
    solver: Any  # cold start: IPOPT's default initialisation
    n_free: int
    symbolic: str
    build_s: float
    warm: Any = None  # warm start from the previous round's primal-dual point (lazy)


class NLPRefiner(Refiner):
    """CasADi/IPOPT refiner; build once per environment, ``solve(seed)`` for every leg.

    Options beyond :class:`trajopt.refine.Refiner`'s: ``symbolic`` (one of
    :data:`SYMBOLICS`), ``max_iter`` (IPOPT iterations per solve, default 300), ``tol``
    (IPOPT's, default 1e-9 on the scaled problem), ``ipopt`` (extra IPOPT options, dict),
    ``warm_start`` (default True: rounds after the first start from the previous round's
    primal-dual point with a small barrier parameter, through a second solver built lazily
    for that. Measured: fewer iterations per extra round, and no jump to another local
    optimum, which a cold restart's large initial barrier can cause; the price is a second
    build per K).
    IPOPT is silenced (``print_level 0``, ``sb yes``, no timing prints).
    """

    method = "nlp"

    def __init__(
        self,
        env: Environment,
        n_points: int = 24,
        *,
        symbolic: str = "auto",
        max_iter: int = 300,
        tol: float = 1e-9,
        ipopt: dict[str, Any] | None = None,
        warm_start: bool = True,
        **common: Any,
    ) -> None:
        super().__init__(env, n_points, **common)
        if symbolic not in SYMBOLICS:
            raise ValueError(f"symbolic: unknown {symbolic!r} (use one of {SYMBOLICS})")
        if int(max_iter) < 1:
            raise ValueError(f"max_iter: need at least 1, got {max_iter!r}")
        self.symbolic = symbolic
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.ipopt_options = dict(ipopt or {})
        self.warm_start = bool(warm_start)
        self._built: dict[int, _Built] = {}
        nf = self.n_points - 2
        self._lbx = np.repeat(self._lo, nf)  # vec(X) is column-major: all x, then y, then z
        self._ubx = np.repeat(self._hi, nf)

    # -- the graph --------------------------------------------------------------------------
    def build(self, n_samples: int) -> _Built:
        """The IPOPT solver for K = ``n_samples`` constraint samples (built once, cached)."""
        from .refine import discretisation

        b = self._built.get(n_samples)
        if b is None:
            disc = discretisation(self.n_points, n_samples, self.objective_samples)
            kinds = {"auto": ("MX",), "SX": ("SX", "MX")}.get(self.symbolic, (self.symbolic,))
            err: Exception | None = None
            for kind in kinds:
                try:
                    b = self._build(disc, kind)
                    break
                except Exception as e:  # e.g. a terrain expression SX cannot hold
                    log.debug("nlp: %s graph failed (%s); trying the next", kind, e)
                    err = e
            if b is None:
                assert err is not None
                raise err
            self._built[n_samples] = b
        return b

    def _build(self, disc: Discretisation, kind: str) -> _Built:
        import casadi as ca

        t0 = time.perf_counter()
        env = self.env
        Sym = ca.SX if kind == "SX" else ca.MX
        nf, K = self.n_points - 2, disc.n_samples
        X = Sym.sym("X", nf, 3)  # free control points T_1..T_{m-2}
        a = Sym.sym("a", 3)  # leg start S
        b = Sym.sym("b", 3)  # leg end E
        w = Sym.sym("w", K)  # margin branch per sample: 1 full clearance, 0 ramp
        s = Sym.sym("s")  # objective scale (conditioning only; same minimiser)
        P = ca.vertcat(a.T, X, b.T)  # (m, 3) all control points

        # Eqs. 8-10: samples are a fixed sparse linear map of the control points
        pts = ca.mtimes(ca.DM(sparse.csc_matrix(disc.B)), P)  # (K, 3)
        x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
        ground = env.terrain.casadi(x.T, y.T).T  # Eq. 1 (or the heightmap interpolant), (K, 1)

        # the endpoint-ramped margin, smooth and conservative (trajopt.refine docstring)
        side = disc.side.astype(float)[:, None]
        e = ca.mtimes(ca.DM(side), a.T) + ca.mtimes(ca.DM(1.0 - side), b.T)  # (K, 3)
        dist = ca.sqrt(ca.sum2((pts - e) ** 2) + _EPS2)
        margin = env.clearance * (w + (1.0 - w) * dist / env.ramp)

        g = z - ground - margin  # Eq. 7: z >= Z(x, y) + margin  (as g >= beta)
        if env.envelope is not None:  # a fixed wing's turn and climb limits (trajopt.envelope)
            from .envelope import casadi_constraints

            g = ca.vertcat(g, casadi_constraints(P, self.n_points, disc.t, env.envelope))
        J = ca.sum1(ca.sum2(P * ca.mtimes(ca.DM(disc.Q), P)))  # energy, same minimiser as Eq. 4

        nlp = {"x": ca.vec(X), "p": ca.vertcat(a, b, w, s), "f": s * J, "g": g}
        solver = self._nlpsol(nlp, kind, K, warm=False)
        return _Built(nlp, solver, nf, kind, time.perf_counter() - t0)

    def _nlpsol(self, nlp: dict[str, Any], kind: str, K: int, warm: bool) -> Any:
        import casadi as ca

        ipopt: dict[str, Any] = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": self.max_iter,
            "tol": self.tol,
            "acceptable_tol": 1e-6,
            "mu_strategy": "adaptive",
        }
        if warm:  # re-solve after a small change of the back-offs: start near the optimum
            ipopt.update({
                "warm_start_init_point": "yes",
                "mu_strategy": "monotone",
                "mu_init": 1e-6,
                "warm_start_bound_push": 1e-9,
                "warm_start_bound_frac": 1e-9,
                "warm_start_slack_bound_push": 1e-9,
                "warm_start_slack_bound_frac": 1e-9,
                "warm_start_mult_bound_push": 1e-9,
            })
        ipopt.update(self.ipopt_options)
        opts = {
            "print_time": False,
            "show_eval_warnings": False,  # NaN from a terrain is reported in the result
            "error_on_fail": False,
            "expand": kind == "MX-expand",
            "ipopt": ipopt,
        }
        name = f"refine_{self.n_points}_{K}" + ("_warm" if warm else "")
        return ca.nlpsol(name, "ipopt", nlp, opts)

    # -- one round --------------------------------------------------------------------------
    def _solve_round(
        self, disc: Discretisation, points: Array, beta: Array, w: Array,
        previous: RoundOutcome | None,
    ) -> RoundOutcome:
        built = self.build(disc.n_samples)
        a, b = points[0], points[-1]
        chord2 = float(np.sum((b - a) ** 2))
        scale = 1.0 / max(chord2, 1e-6 * float(np.max(self.env.workspace.span)) ** 2)
        p = np.concatenate([a, b, w, [scale]])
        x0 = points[1:-1].ravel(order="F")
        if self.env.envelope is not None:  # the envelope rows (3 per sample) are >= 0
            beta = np.concatenate([beta, np.zeros(3 * disc.n_samples)])
        args = {"x0": x0, "p": p, "lbx": self._lbx, "ubx": self._ubx, "lbg": beta,
                "ubg": np.inf}
        solver = built.solver
        if self.warm_start and previous is not None and previous.state is not None:
            if built.warm is None:
                built.warm = self._nlpsol(built.nlp, built.symbolic, disc.n_samples, warm=True)
            solver = built.warm
            args["lam_x0"], args["lam_g0"] = previous.state
        sol = solver(**args)
        stats = solver.stats()
        status = str(stats.get("return_status", "unknown"))
        its = stats.get("iterations", {})
        history = [float(v) / scale for v in its.get("obj", [])]
        xs = np.asarray(sol["x"], float).ravel()
        pts = np.vstack([a, xs.reshape(built.n_free, 3, order="F"), b])
        return RoundOutcome(
            points=pts if np.all(np.isfinite(pts)) else None,
            ok=status in _IPOPT_OK,
            status=status,
            message=f"IPOPT {status} after {int(stats.get('iter_count', 0))} iterations",
            iterations=int(stats.get("iter_count", 0)),
            history=history,
            objective=float(sol["f"]) / scale,
            state=(np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
            if status in _IPOPT_OK else None,
        )


    def _info(self, disc: Discretisation | None, last: RoundOutcome | None) -> dict[str, Any]:
        built = self._built.get(disc.n_samples) if disc is not None else None
        return {"symbolic": built.symbolic if built is not None else None}


def refine(env: Environment, seed: Path, **options: Any) -> RefineResult:
    """Refine ``seed`` with CasADi/IPOPT (a cached :class:`NLPRefiner` for ``env``/options)."""
    return make_refiner("nlp", env, **options).solve(seed)


# --------------------------------------------------------------------------------------------
# multi-start: the best-known reference


@dataclass(frozen=True, eq=False)
class MultiStartResult(SolverResult):
    """Best of several NLP refinements of one leg.

    ``best`` is the shortest result whose path passes the dense check (None if none does);
    ``results`` every refinement, in the order of ``starts`` (the initial paths used).
    ``success`` = some start gave a feasible path.
    """

    best: RefineResult | None
    results: tuple[RefineResult, ...]
    starts: tuple[Path, ...]
    labels: tuple[str, ...] = field(default=())

    @property
    def path(self) -> Path | None:
        return self.best.path if self.best is not None else None

    @property
    def length(self) -> float:
        return self.best.length if self.best is not None else float("inf")

    @property
    def feasible(self) -> bool:
        return self.best is not None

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
        }


#: Default lateral offsets (fractions of the leg's horizontal length) of the lifted lines.
DEFAULT_OFFSETS = (0.0, 0.1, -0.1, 0.2, -0.2, 0.35, -0.35, 0.5, -0.5)


def multistart(
    env: Environment,
    start: ArrayLike,
    end: ArrayLike,
    seeds: Iterable[Path] = (),
    offsets: Sequence[float] = DEFAULT_OFFSETS,
    **options: Any,
) -> MultiStartResult:
    """Refine the leg ``start -> end`` from many initial paths and keep the shortest feasible.

    Initial paths: every path in ``seeds`` (e.g. PSO plans from several random seeds), then
    :func:`trajopt.refine.lifted_line` with each lateral ``offset`` (fraction of the leg's
    horizontal length; 0 is the straight line lifted over the terrain, others detour to
    either side). All are solved by one cached :class:`NLPRefiner` (``options`` are its).
    Deterministic: no random numbers are drawn.
    """
    t0 = time.perf_counter()
    s = as_point(start, "start")
    e = as_point(end, "end")
    ref = make_refiner("nlp", env, **options)
    starts: list[Path] = []
    labels: list[str] = []
    for i, sd in enumerate(seeds):
        if not isinstance(sd, Path):
            raise ValueError(f"seeds[{i}]: need a trajopt.Path, got {type(sd).__name__}")
        if not (np.allclose(sd.start, s) and np.allclose(sd.end, e)):
            raise ValueError(f"seeds[{i}]: its endpoints differ from start/end")
        starts.append(sd)
        labels.append(f"seed[{i}]")
    for off in offsets:
        starts.append(lifted_line(env, s, e, ref.n_points, lateral=float(off)))
        labels.append(f"lifted[{float(off):+.2f}]")
    results = tuple(ref.solve(p) for p in starts)
    ok = [r for r in results if r.feasible]
    best = min(ok, key=lambda r: r.length) if ok else None
    iters = sum(r.iterations for r in results)
    if best is None:
        status, msg = "No_Feasible_Start", f"none of {len(starts)} starts gave a feasible path"
    else:
        status = "Solve_Succeeded"
        k = results.index(best)
        msg = f"best of {len(starts)} starts: {labels[k]} with length {best.length:.6g}"
    return MultiStartResult(
        success=best is not None, status=status, message=msg, iterations=iters,
        time_s=time.perf_counter() - t0, best=best, results=results, starts=tuple(starts),
        labels=tuple(labels),
    )
