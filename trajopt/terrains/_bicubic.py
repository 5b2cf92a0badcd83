"""A fast evaluator of the heightmap's bicubic tensor-product B-spline (numba, else FITPACK).

:class:`trajopt.Heightmap` interpolates its grid with scipy's ``RectBivariateSpline``
(FITPACK, kx = ky = 3, s = 0). FITPACK's ``bispev`` evaluates that spline at about 120 ns a
point here, which made the heightmap the largest cost of planning on a DEM (the PSO
evaluates ~10^5 points per swarm step). This module evaluates the *same* spline (the knots
``tx, ty`` and coefficients ``c`` of its ``tck``) with a compiled loop: per point, the knot
span by binary search and the four non-zero cubic basis functions per axis by the Cox-de Boor
recursion (Piegl & Tiller, The NURBS Book, Algorithm A2.2), then the 4 x 4 weighted sum.
Values agree with FITPACK to round-off; first derivatives use the derivative of the basis
(degree-2 functions, A2.3), second derivatives the derivative of those (for the NLP's exact
Hessian, :class:`trajopt.terrains.terrain.Heightmap`'s CasADi form). Inputs outside the knot range
are clamped by the caller.

Without numba the FITPACK spline itself is used.
"""

from __future__ import annotations

import importlib.util

import numpy as np

#: numba is there (imported and compiled on the first evaluation, cached on disk).
HAVE_NUMBA = importlib.util.find_spec("numba") is not None

__all__ = ["HAVE_NUMBA", "bicubic_eval"]


def span(t, n, x):
    # the index i with t[i] <= x < t[i + 1], among i in 3 .. n - 1 (n = len(t) - 4)
    if x >= t[n]:
        return n - 1
    lo, hi = 3, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x < t[mid]:
            hi = mid
        else:
            lo = mid
    return lo

def basis(t, i, u):
    # cubic basis N0..N3 of span i and their derivatives (A2.2 unrolled; A2.3)
    left1 = u - t[i]
    left2 = u - t[i - 1]
    left3 = u - t[i - 2]
    right1 = t[i + 1] - u
    right2 = t[i + 2] - u
    right3 = t[i + 3] - u
    # degree 1
    tmp = 1.0 / (right1 + left1)
    n0 = right1 * tmp
    n1 = left1 * tmp
    # degree 2
    tmp = n0 / (right1 + left2)
    m0 = right1 * tmp
    saved = left2 * tmp
    tmp = n1 / (right2 + left1)
    m1 = saved + right2 * tmp
    m2 = left1 * tmp
    # degree 3
    tmp = m0 / (right1 + left3)
    b0 = right1 * tmp
    saved = left3 * tmp
    tmp = m1 / (right2 + left2)
    b1 = saved + right2 * tmp
    saved = left2 * tmp
    tmp = m2 / (right3 + left1)
    b2 = saved + right3 * tmp
    b3 = left1 * tmp
    # derivatives: N'_{k,3} = 3 (N_{k,2} / (t_{k+3} - t_k) - N_{k+1,2} / (t_{k+4} - t_{k+1}))
    e0 = m0 / (t[i + 1] - t[i - 2])
    e1 = m1 / (t[i + 2] - t[i - 1])
    e2 = m2 / (t[i + 3] - t[i])
    return b0, b1, b2, b3, -3.0 * e0, 3.0 * (e0 - e1), 3.0 * (e1 - e2), 3.0 * e2

def ev(tx, ty, c, x, y, out, dx, dy, want):
    nx = len(tx) - 4
    ny = len(ty) - 4
    for p in range(len(x)):
        i = span(tx, nx, x[p])
        j = span(ty, ny, y[p])
        bx0, bx1, bx2, bx3, dx0, dx1, dx2, dx3 = basis(tx, i, x[p])
        by0, by1, by2, by3, dy0, dy1, dy2, dy3 = basis(ty, j, y[p])
        z = 0.0
        gx = 0.0
        gy = 0.0
        for a in range(4):
            row = (i - 3 + a) * ny + (j - 3)
            c0, c1, c2, c3 = c[row], c[row + 1], c[row + 2], c[row + 3]
            s = by0 * c0 + by1 * c1 + by2 * c2 + by3 * c3
            if a == 0:
                wa, da = bx0, dx0
            elif a == 1:
                wa, da = bx1, dx1
            elif a == 2:
                wa, da = bx2, dx2
            else:
                wa, da = bx3, dx3
            z += wa * s
            if want:
                gx += da * s
                gy += wa * (dy0 * c0 + dy1 * c1 + dy2 * c2 + dy3 * c3)
        out[p] = z
        if want:
            dx[p] = gx
            dy[p] = gy


def basis2(t, i, u):
    # second derivatives of the cubic basis N0..N3 of span i: N''_{k,3} from the degree-2
    # derivatives N'_{k,2} = 2 (N_{k,1} / (t_{k+2} - t_k) - N_{k+1,1} / (t_{k+3} - t_{k+1}))
    # (Piegl & Tiller A2.3 to the second order); the degree-1 functions of span i
    left1 = u - t[i]
    right1 = t[i + 1] - u
    tmp = 1.0 / (right1 + left1)
    n0 = right1 * tmp
    n1 = left1 * tmp
    f0 = n0 / (t[i + 1] - t[i - 1])
    f1 = n1 / (t[i + 2] - t[i])
    dm0 = -2.0 * f0
    dm1 = 2.0 * (f0 - f1)
    dm2 = 2.0 * f1
    g0 = dm0 / (t[i + 1] - t[i - 2])
    g1 = dm1 / (t[i + 2] - t[i - 1])
    g2 = dm2 / (t[i + 3] - t[i])
    return -3.0 * g0, 3.0 * (g0 - g1), 3.0 * (g1 - g2), 3.0 * g2


def ev2(tx, ty, c, x, y, out):
    # value, first and second derivatives: out (6, n) = z, zx, zy, zxx, zxy, zyy
    nx = len(tx) - 4
    ny = len(ty) - 4
    bx = np.empty(4)
    dx = np.empty(4)
    hx = np.empty(4)
    by = np.empty(4)
    dy = np.empty(4)
    hy = np.empty(4)
    for p in range(len(x)):
        i = span(tx, nx, x[p])
        j = span(ty, ny, y[p])
        bx[0], bx[1], bx[2], bx[3], dx[0], dx[1], dx[2], dx[3] = basis(tx, i, x[p])
        by[0], by[1], by[2], by[3], dy[0], dy[1], dy[2], dy[3] = basis(ty, j, y[p])
        hx[0], hx[1], hx[2], hx[3] = basis2(tx, i, x[p])
        hy[0], hy[1], hy[2], hy[3] = basis2(ty, j, y[p])
        z = 0.0
        zx = 0.0
        zy = 0.0
        zxx = 0.0
        zxy = 0.0
        zyy = 0.0
        for a in range(4):
            row = (i - 3 + a) * ny + (j - 3)
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            for q in range(4):
                cq = c[row + q]
                s0 += by[q] * cq
                s1 += dy[q] * cq
                s2 += hy[q] * cq
            z += bx[a] * s0
            zx += dx[a] * s0
            zy += bx[a] * s1
            zxx += hx[a] * s0
            zxy += dx[a] * s1
            zyy += bx[a] * s2
        out[0, p] = z
        out[1, p] = zx
        out[2, p] = zy
        out[3, p] = zxx
        out[4, p] = zxy
        out[5, p] = zyy


_COMPILED = False


def _compile() -> None:
    """Compile the kernels with numba (module-level functions, so its disk cache works)."""
    global span, basis, basis2, ev, ev2, _COMPILED
    try:
        import numba
    except ImportError:  # callers check HAVE_NUMBA first; without it the kernels run as Python
        _COMPILED = True
        return

    span = numba.njit(cache=True, inline="always")(span)
    basis = numba.njit(cache=True, inline="always")(basis)
    basis2 = numba.njit(cache=True, inline="always")(basis2)
    ev = numba.njit(cache=True)(ev)
    ev2 = numba.njit(cache=True)(ev2)
    _COMPILED = True


def bicubic_eval(tck, x: np.ndarray, y: np.ndarray, gradient: bool = False,
                 hessian: bool = False):
    """The spline ``tck = (tx, ty, c)`` at flat float64 ``x, y`` (already clamped):
    values ``(n,)``, or ``(values, d/dx, d/dy)`` with ``gradient=True``, or with
    ``hessian=True`` one ``(6, n)`` array of z, z_x, z_y, z_xx, z_xy, z_yy."""
    if not _COMPILED:
        _compile()
    tx, ty, c = tck
    n = len(x)
    if hessian:
        out6 = np.empty((6, n))
        ev2(tx, ty, c, x, y, out6)
        return out6
    out = np.empty(n)
    if gradient:
        dx, dy = np.empty(n), np.empty(n)
        ev(tx, ty, c, x, y, out, dx, dy, True)
        return out, dx, dy
    ev(tx, ty, c, x, y, out, out, out, False)
    return out
