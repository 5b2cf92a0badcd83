"""CasADi + IPOPT refinement of a seed path under the clearance and bound constraints (Eqs. 5-7).

The nonlinear programme, over the free control points ``X (m - 2, 3)`` of a clamped cubic
B-spline whose end rows are the leg's endpoints ``a``, ``b`` (see :mod:`trajopt.refinement.refiner`
for why each piece is what it is)::

    P        = [a; X; b]                                      (m, 3)   Eqs. 8-10
    p_j      = B_j P,   j = 1..K                              (K, 3)   constraint samples
    minimise   J(P) = sum_k P[:, k]' Q P[:, k]                         energy ~ length^2 (Eq. 4)
    s.t.       z_j - Z(x_j, y_j) - m_j(P) >= beta_j                    Eq. 7 with the margin
               lower <= X <= upper                                     Eqs. 5-7 (convex hull)

``Z`` is the terrain's own CasADi expression (Eq. 1 for :class:`GaussianHills`, the bspline
interpolant for :class:`Heightmap`). The problem is solved again and again through
``nlpsol`` parameters (endpoints, margin branches, objective scale), bounds ``lbg = beta``
(back-offs) and the initial point: nothing is rebuilt per leg. We call ``nlpsol`` rather
than ``Opti`` because the solver object's ``stats()`` (return status, iterations, objective
history) and per-call bounds are what the rounds need; the expressions read the same
either way.

Symbolics. ``symbolic="auto"`` (the default) uses the *parametric* graph of
:mod:`trajopt.refinement.casadi_model` on Gaussian hills: the hills' numbers, the clearance and the
ramp length are parameters too, so one graph per (number of hills, m, K) serves every leg
of every scenario in the process, and IPOPT gets exact derivatives assembled from an SX
point function (compiled with the machine's C compiler when there is one,
:mod:`trajopt.refinement.casadi_jit`) instead of CasADi's differentiation of an MX graph. Measured
on the paper's leg start -> F1 (K = 128, 11 IPOPT iterations): 11 ms per solve against 16-21
ms for the per-environment MX graph, whose Hessian alone cost 0.5-1 ms per iteration; a
build is 10 ms against 0.2-0.4 s per sample count (and none at all for a second scenario
with as many hills). Heightmaps, terrains whose ``casadi`` differs from Eq. 1 and extra path
constraints (the fixed wing's envelope) use the per-environment graph: ``"MX"`` (what
``"auto"`` falls back to), ``"SX"`` (falling back to MX if the terrain's expression cannot
be built in SX) or ``"MX-expand"``. CasADi 3.8 evaluates the Heightmap's bspline
interpolant in SX graphs too. IPOPT's own work (MUMPS factorisations, the adaptive barrier
update) is now most of a solve: about 1 ms per iteration at K = 128 and 1.5-2 ms at K = 256
on this machine.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base.errors import InputError
from ..base.status import Status
from ..feasibility.environment import Environment
from .casadi_model import parametric_nlp, parametric_terrain, parametric_values, sampled_constraint
from .discretisation import Discretisation, discretisation, objective_scale
from .options import NlpOptions
from .refiner import PathConstraint, Refiner, RoundOutcome

__all__ = ["NLPRefiner", "MultiStartResult", "refine", "multistart", "SYMBOLICS",  # noqa: F822
           "DEFAULT_OFFSETS"]  # (MultiStartResult, refine, multistart: lazy, see __getattr__)

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: ``"parametric"`` is ``"auto"`` (the name says what it asks for).
SYMBOLICS = ("auto", "parametric", "SX", "MX", "MX-expand")
_IPOPT_OK = (Status.SOLVE_SUCCEEDED, Status.SOLVED_TO_ACCEPTABLE_LEVEL)


@dataclass
class _Built:
    nlp: dict[str, Any]
    solver: Any  # cold start: IPOPT's default initialisation
    n_free: int
    symbolic: str
    build_s: float
    warm: Any = None  # warm start from the previous round's primal-dual point (lazy)
    lbg_extra: Any = None  # bounds of the extra path constraints (after the K clearances)
    ubg_extra: Any = None
    functions: Any = None  # the parametric NLP's exact derivatives (nlpsol options)
    solvers: Any = None  # the parametric NLP's solvers by options (shared by all refiners)


class NLPRefiner(Refiner):
    """CasADi/IPOPT refiner; build once (per process on Gaussian hills, else per
    environment), ``solve(seed)`` for every leg.

    Options beyond :class:`trajopt.refinement.refiner.Refiner`'s: ``symbolic`` (one of
    :data:`SYMBOLICS`), ``max_iter`` (IPOPT iterations per solve, default 300), ``tol``
    (IPOPT's, default 1e-9 on the scaled problem), ``ipopt`` (extra IPOPT options, dict),
    ``warm_start`` (default True: rounds after the first start from the previous round's
    primal-dual point with a small barrier parameter, through a second solver built lazily
    for that. Measured: fewer iterations per extra round, and no jump to another local
    optimum, which a cold restart's large initial barrier can cause; the price is a second
    build per K); ``path_constraints`` (a sequence of builders
    ``builder(env, P, disc) -> (g, lower, upper)`` adding ``lower <= g <= upper`` to the
    graph, see :mod:`trajopt.refinement.refiner`: the place for vehicle constraints such as a
    fixed-wing curvature bound).
    IPOPT is silenced (``print_level 0``, ``sb yes``, no timing prints).
    """

    method = "nlp"

    def __init__(
        self,
        env: Environment,
        n_points: int = NlpOptions.n_points,
        *,
        symbolic: str = NlpOptions.symbolic,
        path_constraints: Sequence[PathConstraint] = (),
        max_iter: int = NlpOptions.max_iter,
        tol: float = NlpOptions.tol,
        ipopt: dict[str, Any] | None = None,
        warm_start: bool = NlpOptions.warm_start,
        **common: Any,
    ) -> None:
        super().__init__(env, n_points, **common)
        if symbolic not in SYMBOLICS:
            raise InputError(f"symbolic: unknown {symbolic!r} (use one of {SYMBOLICS})")
        if int(max_iter) < 1:
            raise InputError(f"max_iter: need at least 1, got {max_iter!r}")
        self.symbolic = symbolic
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.ipopt_options = dict(ipopt or {})
        self.warm_start = bool(warm_start)
        self.path_constraints = tuple(path_constraints)
        if env.envelope is not None:  # a fixed wing's turn and climb limits
            from ..feasibility.envelope import nlp_rows

            self.path_constraints += (nlp_rows,)
        for i, c in enumerate(self.path_constraints):
            if not callable(c):
                raise InputError(f"path_constraints[{i}]: need a callable builder, got {c!r}")
        self._built: dict[int, _Built] = {}
        self._parametric = (symbolic in ("auto", "parametric") and not self.path_constraints
                            and parametric_terrain(env))
        self._n_terrain = len(env.terrain.casadi_parameters()) if self._parametric else 0
        try:  # the key under which the parametric NLP's solvers are shared
            self._options_key: Any = (self.max_iter, self.tol,
                                      tuple(sorted(self.ipopt_options.items())))
            hash(self._options_key)
        except TypeError:
            self._options_key = None
        nf = self.n_points - 2
        self._lbx = np.repeat(self._lo, nf)  # vec(X) is column-major: all x, then y, then z
        self._ubx = np.repeat(self._hi, nf)

    # -- the graph --------------------------------------------------------------------------
    def build(self, n_samples: int) -> _Built:
        """The IPOPT solver for K = ``n_samples`` constraint samples (built once, cached)."""
        b = self._built.get(n_samples)
        if b is None:
            disc = discretisation(self.n_points, n_samples, self.objective_samples)
            kinds = {"auto": ("MX",), "parametric": ("MX",), "SX": ("SX", "MX")}.get(
                self.symbolic, (self.symbolic,))
            if self._parametric:
                kinds = ("parametric", *kinds)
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
        if kind == "parametric":  # one graph per (hills, m, K) in the process, reused
            pn = parametric_nlp(disc, self._n_terrain)
            built = _Built(pn.nlp, None, pn.n_free, kind, 0.0, functions=pn.functions,
                           solvers=pn.solvers)
            built.solver = self._nlpsol(built, disc.n_samples, warm=False)
            built.build_s = time.perf_counter() - t0
            return built
        sc = sampled_constraint(self.env, disc, kind)  # Eqs. 7-10, the margin (one source)
        P = sc.P
        s = (ca.SX if kind == "SX" else ca.MX).sym("s")  # objective scale (conditioning only)
        J = ca.sum1(ca.sum2(P * ca.mtimes(ca.DM(disc.Q), P)))  # energy, same minimiser as Eq. 4
        g, lbg, ubg = [sc.g], [np.full(disc.n_samples, np.nan)], [np.full(disc.n_samples, np.inf)]
        for builder in self.path_constraints:  # extra path constraints (e.g. the vehicle's)
            gi, lo, hi = builder(self.env, P, disc)
            n = int(gi.numel())
            g.append(ca.vec(gi))
            lbg.append(np.broadcast_to(np.asarray(lo, float), (n,)).copy())
            ubg.append(np.broadcast_to(np.asarray(hi, float), (n,)).copy())
        X, a, b, w = sc.X, sc.a, sc.b, sc.w
        nf = self.n_points - 2
        nlp = {"x": ca.vec(X), "p": ca.vertcat(a, b, w, s), "f": s * J, "g": ca.vertcat(*g)}
        built = _Built(nlp, None, nf, kind, 0.0,
                       lbg_extra=np.concatenate(lbg[1:]) if len(lbg) > 1 else np.zeros(0),
                       ubg_extra=np.concatenate(ubg[1:]) if len(ubg) > 1 else np.zeros(0))
        built.solver = self._nlpsol(built, disc.n_samples, warm=False)
        built.build_s = time.perf_counter() - t0
        return built

    def _nlpsol(self, built: _Built, K: int, warm: bool) -> Any:
        """The IPOPT solver of ``built`` (cold or ``warm``); the parametric NLP's are
        shared by every refiner with the same IPOPT options (built once per process)."""
        key = (self._options_key, warm)
        if built.solvers is not None and key[0] is not None and key in built.solvers:
            return built.solvers[key]
        solver = self._new_nlpsol(built, K, warm)
        if built.solvers is not None and key[0] is not None:
            built.solvers[key] = solver
        return solver

    def _new_nlpsol(self, built: _Built, K: int, warm: bool) -> Any:
        import casadi as ca

        kind = built.symbolic

        ipopt: dict[str, Any] = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": self.max_iter,
            "tol": self.tol,
            "acceptable_tol": 1e-6,
            "mu_strategy": "adaptive",
            # MUMPS's approximate minimum degree ordering instead of its automatic choice:
            # the same iterations, ~20 % less time per solve on these small KKT systems
            # (measured on 43 random legs, docs/model.md "Speed")
            "mumps_pivot_order": 0,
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
            "calc_lam_p": False,  # the parameters' multipliers are never used (0.3 ms a solve)
            "expand": kind == "MX-expand",
            "ipopt": ipopt,
        }
        if built.functions is not None:
            opts.update(built.functions)
        name = f"refine_{self.n_points}_{K}" + ("_warm" if warm else "")
        return ca.nlpsol(name, "ipopt", built.nlp, opts)

    # -- one round --------------------------------------------------------------------------
    def _solve_round(
        self, disc: Discretisation, points: Array, beta: Array, w: Array,
        previous: RoundOutcome | None,
    ) -> RoundOutcome:
        built = self.build(disc.n_samples)
        a, b = points[0], points[-1]
        scale = objective_scale(a, b, float(np.max(self.env.workspace.span)))
        if built.symbolic == "parametric":
            p = parametric_values(self.env, a, b, w, scale)
        else:
            p = np.concatenate([a, b, w, [scale]])
        x0 = points[1:-1].ravel(order="F")
        lbg, ubg = beta, np.inf
        if built.lbg_extra is not None and built.lbg_extra.size:
            lbg = np.concatenate([beta, built.lbg_extra])
            ubg = np.concatenate([np.full(beta.size, np.inf), built.ubg_extra])
        args = {"x0": x0, "p": p, "lbx": self._lbx, "ubx": self._ubx, "lbg": lbg,
                "ubg": ubg}
        solver = built.solver
        if self.warm_start and previous is not None and previous.state is not None:
            if built.warm is None:
                built.warm = self._nlpsol(built, disc.n_samples, warm=True)
            solver = built.warm
            args["lam_x0"], args["lam_g0"] = previous.state
        sol = solver(**args)
        stats = solver.stats()
        status = Status.of(stats.get("return_status", "unknown"))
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


    def _resampled(self, last: RoundOutcome, old: Discretisation, new: Discretisation
                   ) -> RoundOutcome | None:
        """Warm start after the samples are doubled: the clearance multipliers interpolated
        onto the new samples and halved (twice the samples share the same force), the bound
        multipliers kept. Measured on the paper's legs: 8-11 IPOPT iterations instead of
        30-40 for the denser round."""
        if not self.warm_start or last.state is None or self.path_constraints:
            return None
        lam_x, lam_g = last.state
        K = old.n_samples
        lam = 0.5 * np.interp(new.t, old.t, lam_g[:K])
        return replace(last, state=(lam_x, lam))

    def _info(self, disc: Discretisation | None, last: RoundOutcome | None) -> dict[str, Any]:
        built = self._built.get(disc.n_samples) if disc is not None else None
        return {"symbolic": built.symbolic if built is not None else None}


#: Default lateral offsets of the lifted lines of :func:`trajopt.refinement.restarts.multistart`.
from ..base.defaults import MULTISTART_OFFSETS as DEFAULT_OFFSETS  # noqa: E402
