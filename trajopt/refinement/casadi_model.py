"""The sampled clearance constraint as one CasADi graph, for both refiners.

At ``K`` constraint samples of the clamped cubic B-spline with control points
``P = [a; X; b] (m, 3)`` (Eqs. 8-10)::

    p_j = B_j P,     g_j = z_j - Z(x_j, y_j) - m_j(P)          (Eq. 7 with the margin)

with ``Z`` the terrain's own CasADi expression (Eq. 1, or the heightmap's bspline
interpolant) and ``m_j`` the smooth branch form of
:class:`trajopt.feasibility.margin.ClearanceMargin` (the same source as the numpy margin). The NLP
puts ``g >= beta`` into IPOPT; the SCP evaluates ``g`` and its Jacobian with respect to the samples
through :func:`sample_function` (CasADi's algorithmic differentiation instead of a hand gradient).

Two forms: :func:`sampled_constraint`, one graph per environment with the terrain's numbers
inside (any terrain), and :func:`parametric_nlp`, one graph per terrain *structure* (the
number of Gaussian hills) with the numbers as parameters and exact derivatives from a point
function (see the section below); the NLP uses the second where it applies.
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from ..feasibility.environment import Environment
from ..feasibility.margin import CA, ClearanceMargin
from .discretisation import Discretisation

__all__ = ["SampledConstraint", "sampled_constraint", "sample_function", "ParametricNLP",
           "parametric_nlp", "parametric_terrain", "parametric_values", "point_function"]


@dataclass
class SampledConstraint:
    """Symbols and expressions of one (environment, m, K) problem (all CasADi)."""

    X: Any  # (m - 2, 3) free control points
    a: Any  # (3, 1) leg start
    b: Any  # (3, 1) leg end
    w: Any  # (K, 1) margin branch per sample (1: full clearance, 0: ramp)
    P: Any  # (m, 3) all control points
    pts: Any  # (K, 3) constraint samples
    g: Any  # (K, 1) clearance slack z - Z - margin


def _samples_and_slack(env: Environment, disc: Discretisation, pts: Any, a: Any, b: Any,
                       w: Any) -> Any:
    """``g (K, 1)`` at samples ``pts (K, 3)`` with the terrain's numbers as constants (the
    per-environment graph; :func:`point_function` is the parametric one)."""
    import casadi as ca

    side = disc.side.astype(float)[:, None]
    e = ca.mtimes(ca.DM(side), ca.reshape(a, 1, 3)) + ca.mtimes(
        ca.DM(1.0 - side), ca.reshape(b, 1, 3))  # (K, 3): each sample's endpoint
    r = env.margin_model.ramp_length(a, b, CA)
    ground = env.terrain.casadi(pts[:, 0].T, pts[:, 1].T).T  # (K, 1)
    return pts[:, 2] - ground - env.margin_model.branch(pts, e, w, r, CA)



def sampled_constraint(env: Environment, disc: Discretisation, kind: str = "MX"
                       ) -> SampledConstraint:
    """Symbols ``X, a, b, w`` and ``g(X; a, b, w)`` for ``disc`` in ``kind`` ("SX"/"MX")."""
    import casadi as ca

    Sym = ca.SX if kind == "SX" else ca.MX
    nf, K = disc.n_points - 2, disc.n_samples
    X = Sym.sym("X", nf, 3)
    a = Sym.sym("a", 3)
    b = Sym.sym("b", 3)
    w = Sym.sym("w", K)
    P = ca.vertcat(a.T, X, b.T)
    pts = ca.mtimes(ca.DM(sparse.csc_matrix(disc.B)), P)  # Eqs. 8-10: a fixed linear map
    g = _samples_and_slack(env, disc, pts, a, b, w)
    return SampledConstraint(X, a, b, w, P, pts, g)


def sample_function(env: Environment, disc: Discretisation) -> Any:
    """``F(pts (K, 3), a, b, w) -> (g (K, 1), dg/dpts (K, 3))`` as a CasADi Function (SX).

    ``g_j`` depends on sample ``j`` only, so the rows of the gradient of ``sum(g)`` are the
    per-sample gradients: one reverse sweep gives them all.
    """
    import casadi as ca

    K = disc.n_samples
    try:
        Sym = ca.SX
        pts = Sym.sym("p", K, 3)
        a, b, w = Sym.sym("a", 3), Sym.sym("b", 3), Sym.sym("w", K)
        g = _samples_and_slack(env, disc, pts, a, b, w)
    except Exception:  # a terrain expression SX cannot hold: MX
        Sym = ca.MX
        pts = Sym.sym("p", K, 3)
        a, b, w = Sym.sym("a", 3), Sym.sym("b", 3), Sym.sym("w", K)
        g = _samples_and_slack(env, disc, pts, a, b, w)
    grad = ca.gradient(ca.sum1(g), pts)
    return ca.Function("clearance_samples", [pts, a, b, w], [g, grad])


def evaluate(fn: Any, pts: np.ndarray, a: np.ndarray, b: np.ndarray, w: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """``(g (K,), grad (K, 3))`` of :func:`sample_function`'s ``fn`` at numpy inputs."""
    g, grad = fn(pts, a, b, w)
    return np.asarray(g, float).ravel(), np.asarray(grad, float).reshape(pts.shape)


# -- the parametric NLP: one graph per terrain structure ------------------------------------
#
# The graph above bakes the terrain's numbers into an MX expression per environment: every
# new scenario rebuilds it (0.2-0.4 s per sample count), and IPOPT then spends most of its
# time in MX's algorithmic differentiation of that graph (measured: ~1 ms per Hessian of
# the Lagrangian on the paper's legs at K = 128, against 0.1 ms for the rest of an
# iteration's evaluations). The parametric form below uses the structure of the problem:
#
#   * g_j depends on the control points only through its sample p_j = B_j P (Eqs. 8-10),
#     and on the terrain only through the numbers T of Eq. 1 (``casadi_parameters``);
#   * so one SX *point function* ``g(p; e, w, r, c, T)`` with its gradient and Hessian in p
#     (a few dozen scalar operations per hill, built in milliseconds) and the fixed sparse
#     matrices of the discretisation give everything IPOPT asks for exactly:
#
#       jac_g     = [diag(dg/dx) Bf, diag(dg/dy) Bf, diag(dg/dz) Bf]
#       hess_lag  = lam_f * 2 s (I3 kron Qff) + sum_(c,d) Bf' diag(lam_g * d2g/dcdd) Bf
#
#     (Bf, Qff: the free columns of B and Q), written as CasADi functions and handed to
#     ``nlpsol`` (its ``grad_f`` / ``jac_g`` / ``hess_lag`` options) instead of letting it
#     differentiate the graph.
#
# The terrain's numbers, the leg's endpoints, the margin's branches, clearance and ramp
# length are all parameters, so one graph per (terrain kind, number of hills, m, K) serves
# every leg of every scenario in the process (:func:`parametric_nlp`, cached).

_PARAMETRIC_CACHE_SIZE = 64
_local = threading.local()  # CasADi functions keep per-call memory and stats: one per thread


def parametric_terrain(env: Environment) -> bool:
    """Whether ``env``'s terrain has the parametric CasADi form (the Gaussian hills of
    Eq. 1, with ``casadi`` not overridden by a subclass: then it could differ from the
    parametric one)."""
    from ..terrains.terrain import GaussianHills

    t = env.terrain
    return isinstance(t, GaussianHills) and type(t).casadi is GaussianHills.casadi


def point_function(n_terrain: int) -> tuple[Any, tuple[tuple[int, int], ...]]:
    """``(F, pairs)``: ``F(p (3), e (3), w, r, c, T) -> (g, dg/dp (3), hess)`` with ``hess``
    the upper entries ``pairs`` (row, column) of ``d2g/dp2`` that are not identically zero.

    ``g = z - Z(x, y; T) - m(p)`` at one point (Eq. 7): ``Z`` Eq. 1 with the terrain
    numbers ``T`` (``1 + 5 n`` values,
    :meth:`trajopt.terrains.terrain.GaussianHills.casadi_parameters`) and ``m`` the margin's smooth
    branch (:meth:`trajopt.feasibility.margin.ClearanceMargin.branch`) from endpoint ``e`` with
    branch ``w``, ramp length ``r`` and clearance ``c``. SX, built once.
    """
    import casadi as ca

    from ..terrains.terrain import GaussianHills

    p = ca.SX.sym("p", 3)
    e = ca.SX.sym("e", 3)
    w, r, c = ca.SX.sym("w"), ca.SX.sym("r"), ca.SX.sym("c")
    T = ca.SX.sym("T", n_terrain)
    row, erow = ca.reshape(p, 1, 3), ca.reshape(e, 1, 3)
    # the margin's formula is the model's; its numbers (c, r) are parameters here
    model = ClearanceMargin(1.0, 1.0)
    g = p[2] - GaussianHills.casadi_parametric(p[0], p[1], T) - model.branch(
        row, erow, w, r, CA, clearance=c)
    H, grad = ca.hessian(g, p)
    pairs = tuple((i, j) for i in range(3) for j in range(i, 3) if H[i, j].nnz()
                  and not H[i, j].is_zero())  # z enters linearly: xz, yz, zz vanish
    upper = ca.vertcat(*[H[i, j] for i, j in pairs])
    return ca.Function("clearance_point", [p, e, w, r, c, T], [g, grad, upper],
                       ["p", "e", "w", "r", "c", "T"], ["g", "grad", "hess"]), pairs


_PIECES: dict[int, tuple[Any, Any, Any, tuple[tuple[int, int], ...]]] = {}


def _point_pieces(n_terrain: int) -> tuple[Any, Any, Any, tuple[tuple[int, int], ...]]:
    """:func:`point_function` split into ``(g)``, ``(g, grad)`` and ``(hess)`` functions,
    each compiled to native code when a C compiler is available
    (:mod:`trajopt.refinement.casadi_jit`), and the Hessian's ``pairs``; cached per process."""
    hit = _PIECES.get(n_terrain)
    if hit is None:
        import casadi as ca

        from .casadi_jit import compiled

        F, pairs = point_function(n_terrain)
        ins = F.sx_in()
        g, grad, hess = F.call(ins)
        tag = f"clearance_point_{n_terrain}"
        hit = (compiled(ca.Function(f"{tag}_g", ins, [g]), derivatives=True),
               compiled(ca.Function(f"{tag}_jac", ins, [g, grad])),
               compiled(ca.Function(f"{tag}_hess", ins, [hess])), pairs)
        _PIECES[n_terrain] = hit
    return hit


@dataclass
class ParametricNLP:
    """One parametric problem: ``nlp`` (``x = vec(X)``, ``p``, ``f``, ``g``) and the exact
    derivative ``functions`` for ``nlpsol``'s options, for K samples and ``n_terrain``
    terrain numbers. Parameters ``p = [a (3); b (3); w (K); s; r; c; T]``."""

    nlp: dict[str, Any]
    functions: dict[str, Any]
    n_free: int
    n_samples: int
    n_terrain: int
    build_s: float
    solvers: dict[Any, Any]  # nlpsol objects by options key (filled by the NLP refiner)


def parametric_values(env: Environment, a: np.ndarray, b: np.ndarray, w: np.ndarray,
                      scale: float) -> np.ndarray:
    """The parameter vector ``p`` of :class:`ParametricNLP` for the leg ``a -> b``."""
    r = env.ramp_length(a, b)
    T = env.terrain.casadi_parameters()
    return np.concatenate([a, b, w, [scale, r, env.clearance], T])


def parametric_nlp(disc: Discretisation, n_terrain: int) -> ParametricNLP:
    """The cached :class:`ParametricNLP` for ``disc`` and ``n_terrain`` terrain numbers
    (one per thread and process; the least recently used beyond 64 are dropped)."""
    cache = getattr(_local, "cache", None)
    if cache is None:
        cache = _local.cache = OrderedDict()
    key = (disc.n_points, disc.n_samples, n_terrain, disc.Q.tobytes())
    hit = cache.get(key)
    if hit is not None:
        cache.move_to_end(key)
        return hit
    built = _build_parametric(disc, n_terrain)
    cache[key] = built
    while len(cache) > _PARAMETRIC_CACHE_SIZE:
        cache.popitem(last=False)
    return built


def _build_parametric(disc: Discretisation, n_terrain: int) -> ParametricNLP:
    import casadi as ca

    t0 = time.perf_counter()
    m, K = disc.n_points, disc.n_samples
    nf = m - 2
    Fg, Fjac, Fhess, pairs = _point_pieces(n_terrain)
    x = ca.MX.sym("x", 3 * nf)
    p = ca.MX.sym("p", 3 + 3 + K + 3 + n_terrain)
    a, b, w = p[0:3], p[3:6], p[6:6 + K]
    s, r, c, T = p[6 + K], p[7 + K], p[8 + K], p[9 + K:]
    X = ca.reshape(x, nf, 3)  # vec(X) column-major: all x, then y, then z
    B = sparse.csc_matrix(disc.B)
    Bf = ca.DM(B[:, 1:-1])
    BfT = ca.DM(B[:, 1:-1].T.tocsc())
    ba, bb = ca.DM(disc.B[:, 0][None, :]), ca.DM(disc.B[:, -1][None, :])
    side = disc.side.astype(float)[None, :]
    ptsT = ca.mtimes(X.T, BfT) + ca.mtimes(a, ba) + ca.mtimes(b, bb)  # (3, K): Eqs. 8-10
    eT = ca.mtimes(a, ca.DM(side)) + ca.mtimes(b, ca.DM(1.0 - side))  # each sample's endpoint
    args = (ptsT, eT, w.T, r, c, T)
    g = Fg.map(K)(*args).T  # IPOPT asks for g, its Jacobian and the Hessian separately:
    g_jac, grad = Fjac.map(K)(*args)  # each evaluates only what it needs
    hess = Fhess.map(K)(*args)
    Qs = sparse.csc_matrix(np.where(np.abs(disc.Q) > 0, disc.Q, 0.0))
    Q = ca.DM(Qs)
    P = ca.vertcat(a.T, X, b.T)
    QP = ca.mtimes(Q, P)
    f = s * ca.sum1(ca.sum2(P * QP))  # energy (same minimiser as Eq. 4), scaled
    grad_f = 2.0 * s * ca.vec(QP[1:-1, :])
    jac = ca.horzcat(*[ca.mtimes(ca.diag(grad[k, :].T), Bf) for k in range(3)])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", K)
    Qff = ca.DM(Qs[1:-1, 1:-1])
    zero = ca.MX(nf, nf)
    blocks = [[zero] * 3 for _ in range(3)]
    for i in range(3):
        blocks[i][i] = 2.0 * lam_f * s * Qff
    for k, (i, j) in enumerate(pairs):
        h = hess[k, :]
        Mij = ca.mtimes(BfT, ca.mtimes(ca.diag(lam_g * h.T), Bf))
        blocks[i][j] = blocks[i][j] + Mij
    H = ca.triu(ca.blockcat(blocks))
    nlp = {"x": x, "p": p, "f": f, "g": g}
    functions = {
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, grad_f], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g_jac.T, jac], ["x", "p"],
                             ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [H],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }
    return ParametricNLP(nlp, functions, nf, K, n_terrain, time.perf_counter() - t0, {})
