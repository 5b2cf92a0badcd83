"""Sequential convex programming (SCP) refinement: a convex QP per iteration, in cvxpy, by OSQP.

Same variables, objective and constraints as :mod:`trajopt.refinement.nlp` (see
:mod:`trajopt.refinement.refiner`): control points ``X (m - 2, 3)`` of a clamped cubic B-spline,
energy ``J(P)`` (a convex quadratic with the same minimiser as length, Eq. 4), clearance ``g_j(P) >=
beta_j`` at K samples (Eq. 7 with the margin) and the workspace box on the control points (Eqs.
5-7). Only ``g`` is non-convex; each iteration linearises it about the current path ``P^k``::

    g_j(P) ~ g_j(P^k) + grad g_j(p_j^k) . (p_j - p_j^k)
    grad g = (-Z_x - m_x, -Z_y - m_y, 1 - m_z)

(the terrain by its gradient, ``z_j >= Z(p_j^k) + grad Z(p_j^k) . (xy_j - xy_j^k) + m_j``, and
the margin's ramp branch by its gradient) and solves the convex QP

    minimise    J(P) + 1/2 sum_j mu_j d_j' [Hess Z(p_j^k)]^+ d_j + lambda * sum_j s_j
    subject to  g_lin_j(P) + s_j >= beta_j,  s >= 0,   lower <= X <= upper,
                |X - X^k|_inf <= Delta                                        (trust region)

with ``d_j = xy_j - xy_j^k``. The slacks ``s`` (SCvx's "virtual buffers") keep every QP
feasible, also from an infeasible seed, and make ``lambda * sum max(0, beta - g)`` an exact
penalty. The middle term is the convex part of the Lagrangian's curvature (``mu`` the
multipliers of the last QP, ``[.]^+`` the PSD part of the 2x2 terrain Hessian, by central
differences of the gradient): without it the iterates crawl along a curved active
constraint (every tangent step cuts a little into the hillside, the merit rejects it and
Delta collapses; measured: 60+ iterations instead of ~5). With it the QP is a convexified
SQP step (cf. Fletcher's Sl1QP); it stays a QP, and DPP. Its weight ``kappa`` adapts:
quartered when ``rho > 1.1`` (the PSD part over-damps the step where the terrain is
concave), raised back towards 1 when ``rho < rho1``. Along concave active constraints the
SCP still converges only linearly (the convexified model cannot see the negative
curvature an exact-Hessian NLP uses): measured on random scenarios it needs ~5x the
NLP's time per leg, at the NLP's length (median gap 1e-11).

Accept/reject and the trust region follow SCvx (Mao, Szmuk & Acikmese, "Successive
convexification of non-convex optimal control problems and its convergence properties",
CDC 2016), with TrajOpt's box trust region and l1 penalty (Schulman et al., "Motion
planning with sequential convex optimization and convex collision checking", IJRR 2014).
With the *true* merit ``phi(P) = J(P) + lambda * sum_j max(0, beta_j - g_j(P))`` and its
convex model ``phi_lin``, ``rho = (phi(P^k) - phi(P*)) / (phi(P^k) - phi_lin(P*))``:

* reject the step if ``rho < rho0 = 0`` (shrink ``Delta`` by 2);
* accept otherwise; shrink ``Delta`` by 2 if ``rho < rho1 = 0.25``, grow it by 2 (up to
  ``Delta_max``) if ``rho > rho2 = 0.7``;
* **converged** when the predicted decrease ``phi(P^k) - phi_lin(P*)`` is at most
  ``tol * phi(P^k)`` (default 1e-8) at an accepted point, i.e. a KKT point of the penalised
  problem; the refiner then also requires the sampled constraints met (no slack used).
  ``Delta < Delta_min`` or ``max_iter`` iterations end the loop without convergence.

The QP is built **once** per (environment, m, K) with ``cp.Parameter``s (DPP: asserted with
``problem.is_dpp()``) and re-solved by updating them; OSQP is warm-started from the last QP
within one ``solve`` and started cold at the first, so a result never depends on earlier
calls.
"""

from __future__ import annotations

import logging
import time
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base.errors import InputError
from ..base.status import Status
from ..feasibility.environment import Environment
from .casadi_model import evaluate, sample_function
from .discretisation import Discretisation, discretisation, energy, objective_scale
from .options import ScpOptions
from .refiner import Refiner, RoundOutcome

__all__ = ["SCPRefiner", "refine"]  # noqa: F822 (refine: lazy, see __getattr__)

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

_RHO0, _RHO1, _RHO2 = 0.0, 0.25, 0.7
_RHO_OVER, _KAPPA_MIN = 1.1, 1e-3


@dataclass
class _QP:
    problem: Any
    X: Any  # the step D of the free control points
    s: Any
    clearance: Any  # the linearised Eq. 7 constraint (its dual gives the multipliers)
    params: dict[str, Any]
    Bf: Array  # (K, m - 2) basis rows of the free control points
    build_s: float


class SCPRefiner(Refiner):
    """SCvx-style SCP refiner (module docstring); build once, ``solve(seed)`` for every leg.

    Options beyond :class:`trajopt.refinement.refiner.Refiner`'s: ``max_iter`` (SCP iterations per
    round, default 60), ``tol`` (relative predicted decrease at convergence, 1e-8),
    ``trust_radius`` (initial ``Delta``; default 2 % of the workspace span), ``penalty``
    (initial ``lambda`` on the scaled objective ``J / |b - a|^2``, default 0.1 per length
    unit: ~100 times the multipliers measured on the paper's legs; raised tenfold, up to
    ``penalty_max``, whenever the SCP converges with a sampled constraint still violated),
    ``osqp`` (extra OSQP settings; defaults ``eps_abs = eps_rel = 1e-5``, polishing on:
    measured 3-4x faster than 1e-7 at the same lengths, since the merit test, not the QP's
    accuracy, decides each step), ``slack_quad`` (a small quadratic on the slacks beside
    the l1 penalty, default 1: it conditions OSQP's ADMM without changing the exactness).
    """

    method = "scp"

    def __init__(
        self,
        env: Environment,
        n_points: int = ScpOptions.n_points,
        *,
        max_iter: int = ScpOptions.max_iter,
        tol: float = ScpOptions.tol,
        trust_radius: float | None = None,
        penalty: float = ScpOptions.penalty,
        penalty_max: float = ScpOptions.penalty_max,
        slack_quad: float = ScpOptions.slack_quad,
        osqp: dict[str, Any] | None = None,
        **common: Any,
    ) -> None:
        super().__init__(env, n_points, **common)
        if int(max_iter) < 1:
            raise InputError(f"max_iter: need at least 1, got {max_iter!r}")
        span = float(np.max(env.workspace.span))
        self.max_iter = int(max_iter)
        self.tol = float(tol)
        self.trust_radius = 0.02 * span if trust_radius is None else float(trust_radius)
        self.trust_max = 0.5 * span
        self.trust_min = 1e-7 * span
        self.penalty = float(penalty)
        self.penalty_max = max(float(penalty_max), self.penalty)
        self.slack_quad = float(slack_quad)
        for name in ("tol", "trust_radius", "penalty"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise InputError(f"{name}: must be a positive number, got {v!r}")
        self.osqp_options = {"eps_abs": 1e-5, "eps_rel": 1e-5, "max_iter": 20000,
                             "polishing": True, **(osqp or {})}
        self._qps: dict[int, _QP] = {}
        self._gfun: dict[int, Any] = {}  # CasADi g and its Jacobian, per K

    # -- the convex subproblem ----------------------------------------------------------------
    def build(self, n_samples: int) -> _QP:
        """The parametrised QP for K = ``n_samples`` constraint samples (built once, cached)."""
        qp = self._qps.get(n_samples)
        if qp is None:
            qp = self._build(discretisation(self.n_points, n_samples, self.objective_samples))
            self._qps[n_samples] = qp
        return qp

    def _build(self, disc: Discretisation) -> _QP:
        import cvxpy as cp

        t0 = time.perf_counter()
        nf, K = self.n_points - 2, disc.n_samples
        Bf = np.ascontiguousarray(disc.B[:, 1:-1])
        # J(P) = sum_k X_k' Qff X_k + 2 X_k' C_k + const, Qff = L' L (Cholesky)
        Qff = disc.Q[1:-1, 1:-1]
        L = np.linalg.cholesky(Qff).T
        # the QP is posed in the step D = X - X^k (well scaled: all its numbers are small)
        D = cp.Variable((nf, 3), name="D")  # step of the free control points
        s = cp.Variable(K, nonneg=True, name="s")  # virtual buffers (slack of Eq. 7)
        tick = cp.Variable(name="tick")  # see the OSQP work-around below
        par = {
            "scale": cp.Parameter(nonneg=True, name="scale"),  # 1 / |b - a|^2
            "G": cp.Parameter((nf, 3), name="G"),  # scaled gradient of J at X^k
            "gx": cp.Parameter(K, name="gx"),  # gradient of g at the samples p^k
            "gy": cp.Parameter(K, name="gy"),
            "gz": cp.Parameter(K, name="gz"),
            "rhs": cp.Parameter(K, name="rhs"),  # beta - g(p^k)
            "dlo": cp.Parameter((nf, 3), name="dlo"),  # max(lower - X^k, -Delta)
            "dhi": cp.Parameter((nf, 3), name="dhi"),  # min(upper - X^k, Delta)
            "lam": cp.Parameter(nonneg=True, name="lam"),  # penalty weight
            # curvature model: rows a_i = sqrt(mu_j lambda_i^+ / 2) v_i of the terrain Hessian
            "a1x": cp.Parameter(K, name="a1x"), "a1y": cp.Parameter(K, name="a1y"),
            "a2x": cp.Parameter(K, name="a2x"), "a2y": cp.Parameter(K, name="a2y"),
            "tick": cp.Parameter(name="tick"),
        }
        dx, dy, dz = Bf @ D[:, 0], Bf @ D[:, 1], Bf @ D[:, 2]  # steps of the samples
        constraints = [
            # Eq. 7 linearised: g(p^k) + grad g . dp + s >= beta
            cp.multiply(par["gx"], dx) + cp.multiply(par["gy"], dy) + cp.multiply(par["gz"], dz)
            + s >= par["rhs"],
            # Eqs. 5-7 on the control points (convex hull => on the whole curve), intersected
            # with the box trust region |D|_inf <= Delta
            D >= par["dlo"],
            D <= par["dhi"],
            # Work-around for cvxpy#2235 / osqp-python#119: when only the upper bounds of
            # OSQP's rows change (a rejected step shrinks Delta), cvxpy updates u alone and
            # OSQP checks it against its *scaled* l, fails, and returns the stale solution.
            # A tick that changes at every solve makes l and u always update together.
            tick == par["tick"],
        ]
        curvature = (
            cp.sum_squares(cp.multiply(par["a1x"], dx) + cp.multiply(par["a1y"], dy))
            + cp.sum_squares(cp.multiply(par["a2x"], dx) + cp.multiply(par["a2y"], dy))
        )
        # J(X^k + D) - J(X^k) = D' Qff D + 2 (Qff X^k + C)' D, scaled by 1 / |b - a|^2
        objective = (par["scale"] * cp.sum_squares(L @ D) + cp.sum(cp.multiply(par["G"], D))
                     + curvature + par["lam"] * cp.sum(s) + self.slack_quad * cp.sum_squares(s))
        problem = cp.Problem(cp.Minimize(objective), constraints)
        if not problem.is_dpp():  # pragma: no cover - a programming error, not data
            raise RuntimeError("scp: the QP is not DPP; it would be rebuilt per iteration")
        return _QP(problem, D, s, constraints[0], par, Bf, time.perf_counter() - t0)

    # -- the nonlinear pieces -------------------------------------------------------------------
    def _g_and_grad(
        self, disc: Discretisation, P: Array, w: Array
    ) -> tuple[Array, Array, Array]:
        """Samples ``(K, 3)``, ``g (K,)`` and its gradient in ``p_j (K, 3)`` at ``P (m, 3)``.

        Evaluated by CasADi from the same graph as the NLP's constraint
        (:func:`trajopt.refinement.casadi_model.sample_function`): one definition of the margin, and
        algorithmic differentiation instead of a hand-written gradient.
        """
        fn = self._gfun.get(disc.n_samples)
        if fn is None:
            fn = self._gfun[disc.n_samples] = sample_function(self.env, disc)
        p = disc.B @ P
        g, grad = evaluate(fn, p, P[0], P[-1], w)
        return p, g, grad

    def _terrain_curvature(self, p: Array) -> tuple[Array, Array]:
        """PSD part of the terrain Hessian at samples ``p (K, 3)``, as eigen-pairs.

        Returns ``lam (K, 2)`` (clipped at 0) and ``vec (K, 2, 2)`` (columns: eigenvectors),
        from central differences of the analytic gradient.
        """
        t = self.env.terrain
        h = 1e-4 * max(1.0, float(np.max(self.env.workspace.span)) / 100.0)
        x, y = p[:, 0], p[:, 1]
        gxp, gyp = t.gradient(x + h, y)
        gxm, gym = t.gradient(x - h, y)
        hxx = (gxp - gxm) / (2 * h)
        hxy1 = (gyp - gym) / (2 * h)
        gxp, gyp = t.gradient(x, y + h)
        gxm, gym = t.gradient(x, y - h)
        hyy = (gyp - gym) / (2 * h)
        hxy = 0.5 * (hxy1 + (gxp - gxm) / (2 * h))
        H = np.stack([np.stack([hxx, hxy], -1), np.stack([hxy, hyy], -1)], -2)
        lam, vec = np.linalg.eigh(np.nan_to_num(H))
        return np.maximum(lam, 0.0), vec

    def _max_violation(self, disc: Discretisation, P: Array, beta: Array, w: Array) -> float:
        _, g, _ = self._g_and_grad(disc, P, w)
        return float(np.max(beta - g, initial=0.0))

    def _merit(self, disc: Discretisation, P: Array, beta: Array, w: Array, lam: float
               ) -> tuple[float, float]:
        """``(phi, violation)``: true merit and summed violation ``sum max(0, beta - g)``."""
        _, g, _ = self._g_and_grad(disc, P, w)
        viol = float(np.maximum(beta - g, 0.0).sum())
        return energy(disc.Q, P) + lam * viol, viol

    # -- one round ------------------------------------------------------------------------------
    def _solve_round(
        self, disc: Discretisation, points: Array, beta: Array, w: Array,
        previous: RoundOutcome | None,
    ) -> RoundOutcome:
        import cvxpy as cp

        qp = self.build(disc.n_samples)
        par = qp.params
        P = points.copy()
        a, b = P[0], P[-1]
        scale = objective_scale(a, b, float(np.max(self.env.workspace.span)))
        Q = disc.Q
        C = Q[1:-1, 0:1] @ a[None, :] + Q[1:-1, -1:] @ b[None, :]  # J's linear term
        Qff = Q[1:-1, 1:-1]
        par["scale"].value = scale
        pen = self.penalty if previous is None or previous.state is None else (
            float(previous.state[1]))
        lam = pen / scale
        par["lam"].value = pen
        delta = self.trust_radius if previous is None or previous.state is None else (
            float(previous.state[0]))
        phi, viol = self._merit(disc, P, beta, w, lam)
        history = [energy(Q, P)]
        status, message = Status.SCP_MAX_ITERATIONS, f"SCP stopped after {self.max_iter} iterations"
        converged = False
        warm = False
        it = 0
        qp_fail = 0
        # multipliers of the linearised Eq. 7 (scaled QP units), kept from the last round
        mu: Array | None = None if previous is None or previous.state is None else (
            previous.state[2])
        relin = True  # the curvature model needs refreshing (new P^k or new multipliers)
        kappa = 1.0  # weight of the curvature term
        zeros = np.zeros(disc.n_samples)
        for k in ("a1x", "a1y", "a2x", "a2y"):
            par[k].value = zeros
        curv_rows: list[tuple[Array, Array]] = [(zeros, zeros), (zeros, zeros)]
        for it in range(1, self.max_iter + 1):
            p, g, grad = self._g_and_grad(disc, P, w)
            if not (np.all(np.isfinite(g)) and np.all(np.isfinite(grad))):
                return RoundOutcome(None, False, Status.INVALID_NUMBER,
                                    "non-finite terrain height or gradient at the samples",
                                    it, history)
            par["gx"].value = grad[:, 0]
            par["gy"].value = grad[:, 1]
            par["gz"].value = grad[:, 2]
            par["rhs"].value = beta - g
            Xk = P[1:-1]
            par["G"].value = 2.0 * scale * (Qff @ Xk + C)
            par["dlo"].value = np.maximum(self._lo - Xk, -delta)
            par["dhi"].value = np.minimum(self._hi - Xk, delta)
            # curvature of the active constraints (multipliers of the last QP at P^k): the
            # QP objective gains 1/2 sum_j mu_j d_j' [Hess Z_j]^+ d_j, d_j = xy_j - xy_j^k
            if mu is not None and relin:
                lam_h, vec = self._terrain_curvature(p)
                rt = np.sqrt(0.5 * kappa * mu[:, None] * lam_h)  # (K, 2)
                for i, (ax, ay) in enumerate((("a1x", "a1y"), ("a2x", "a2y"))):
                    par[ax].value = rt[:, i] * vec[:, 0, i]
                    par[ay].value = rt[:, i] * vec[:, 1, i]
                curv_rows = [(par[k].value, par[k2].value) for k, k2 in (("a1x", "a1y"),
                                                                         ("a2x", "a2y"))]
            relin = False
            par["tick"].value = float(it % 2)
            try:
                with warnings.catch_warnings():  # "inaccurate" is judged below, not printed
                    warnings.simplefilter("ignore", UserWarning)
                    qp.problem.solve(solver=cp.OSQP, warm_start=warm, **self.osqp_options)
                qstat = qp.problem.status
            except cp.error.SolverError as e:
                qstat = f"solver_error: {e}"
            warm = True
            Dn = qp.X.value
            Xn = None if Dn is None else P[1:-1] + Dn
            if qstat not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or Xn is None:
                qp_fail += 1
                if qp_fail >= 3:
                    return RoundOutcome(P, False, Status.QP_FAILED, f"OSQP: {qstat}", it, history)
                delta *= 0.5
                continue
            Pn = np.vstack([a, np.clip(Xn, self._lo, self._hi), b])
            # convex model of the merit at Pn (incl. the curvature term), and the true merit
            pn = disc.B @ Pn
            dp = pn - p
            g_lin = g + (grad * dp).sum(axis=1)
            curv = sum(float(((ax * dp[:, 0] + ay * dp[:, 1]) ** 2).sum()) for ax, ay in curv_rows)
            model = (energy(Q, Pn) + curv / scale
                     + lam * float(np.maximum(beta - g_lin, 0.0).sum()))
            pred = phi - model
            dual = qp.clearance.dual_value
            mu_new = None if dual is None else np.maximum(np.asarray(dual, float).ravel(), 0.0)
            if pred <= self.tol * max(abs(phi), 1e-12 / scale):
                if self._max_violation(disc, P, beta, w) <= 0.1 * self.safety:
                    converged = True
                    status, message = Status.CONVERGED, f"SCP converged in {it} iterations"
                    break
                if pen >= self.penalty_max:
                    converged = True  # a stationary point of the penalised problem only
                    break
                # the penalty is not exact yet (lambda below a multiplier): raise it
                pen = min(10.0 * pen, self.penalty_max)
                lam = pen / scale
                par["lam"].value = pen
                phi, viol = self._merit(disc, P, beta, w, lam)
                continue
            phi_n, viol_n = self._merit(disc, Pn, beta, w, lam)  # viol_n for the log
            rho = (phi - phi_n) / pred
            if log.isEnabledFor(logging.DEBUG):
                log.debug("scp it %d: phi %.9g pred %.3g rho %.3g delta %.3g viol %.3g",
                          it, phi, pred, rho, delta, viol_n)
            if mu is None and mu_new is not None:  # first multipliers: model curvature now
                mu, relin = mu_new, True
            # the curvature weight kappa follows how well the model predicted the merit:
            # rho > 1 means the curvature term over-damped the step (the PSD part of the
            # terrain Hessian over-estimates the Lagrangian's); rho < rho1, too little
            if rho > _RHO_OVER and kappa > _KAPPA_MIN:
                kappa, relin = max(0.25 * kappa, _KAPPA_MIN), True
            elif rho < _RHO1 and kappa < 1.0:
                kappa, relin = min(4.0 * kappa, 1.0), True
            if rho < _RHO0:
                delta *= 0.5
            else:
                P, phi = Pn, phi_n
                history.append(energy(Q, P))
                mu, relin = mu_new, True
                if rho < _RHO1:
                    delta *= 0.5
                elif rho > _RHO2:
                    delta = min(2.0 * delta, self.trust_max)
            if delta < self.trust_min:
                status, message = (Status.TRUST_REGION_COLLAPSED,
                                   f"trust radius below {self.trust_min:.2g} after {it} "
                                   "iterations")
                break
        worst = self._max_violation(disc, P, beta, w)
        ok = converged and worst <= 0.1 * self.safety
        if converged and not ok:
            status, message = Status.INFEASIBLE_POINT, (
                f"SCP stopped at a point violating a sampled constraint by {worst:.3g} "
                f"(penalty {pen:.3g})")
        return RoundOutcome(P, ok, status, message, it, history, objective=energy(Q, P),
                            state=(max(delta, 1e3 * self.trust_min), pen, mu))


    def _info(self, disc: Discretisation | None, last: RoundOutcome | None) -> dict[str, Any]:
        if last is None or last.state is None:
            return {}
        return {"trust_radius": float(last.state[0]), "penalty": float(last.state[1])}
