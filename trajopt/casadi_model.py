"""The sampled clearance constraint as one CasADi graph, for both refiners.

At ``K`` constraint samples of the clamped cubic B-spline with control points
``P = [a; X; b] (m, 3)`` (Eqs. 8-10)::

    p_j = B_j P,     g_j = z_j - Z(x_j, y_j) - m_j(P)          (Eq. 7 with the margin)

with ``Z`` the terrain's own CasADi expression (Eq. 1, or the heightmap's bspline
interpolant) and ``m_j`` the smooth branch form of :class:`trajopt.margin.ClearanceMargin`
(the same source as the numpy margin). The NLP puts ``g >= beta`` into IPOPT; the SCP
evaluates ``g`` and its Jacobian with respect to the samples through
:func:`sample_function` (CasADi's algorithmic differentiation instead of a hand gradient).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import sparse

from .discretisation import Discretisation
from .environment import Environment
from .margin import CA

__all__ = ["SampledConstraint", "sampled_constraint", "sample_function"]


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
    """``g (K, 1)`` at samples ``pts (K, 3)``: the one expression both refiners use, the
    point function mapped over the K samples (one compact graph whatever K and the number
    of hills)."""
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
