"""The PSO leg objective fused into one compiled pass (numba), for Gaussian-hill terrains.

:meth:`trajopt.LegObjective.parts` computes, for a population of waypoint vectors, the
smoothed samples (Eqs. 8-10), their polyline length (Eq. 4) and the penalty of Eqs. 5-7 with
the clearance margin. In numpy that is a dozen array passes over ``(S, P)`` planes plus the
``(H, S P)`` terrain exponentials. Here it is one loop over the samples whose inner loops
run over the particles (contiguous, so LLVM vectorises them), with two exact short cuts:

- **A ceiling on the terrain.** Before the planning starts, the workspace's ground rectangle
  is cut into ``GRID x GRID`` cells and each cell gets ``z0 + sum_i max(h_i, 0)
  exp(-min q_i)``, the minimum of hill i's ``q_i = ((x - x_i)/xs_i)^2 + ((y - y_i)/ys_i)^2``
  taken over the cell (widened by a relative 1e-9): an upper bound on Eq. 1 anywhere in it.
  A sample whose height is above its cell's ceiling plus the margin ``c`` (with a relative
  slack far above round-off) has no terrain penalty whatever the exponentials say, so they
  are not evaluated: its penalty is exactly the 0 the full evaluation gives. On the
  paper's legs this leaves the exponentials at 8-13 % of the samples the swarm visits.
- **Negligible hills.** Where a sample needs the exact height, a hill with ``q > 40``
  contributes ``h e^{-q} < 4.3e-18 h``, below the round-off of the sum, and is skipped.

The numbers equal the numpy form's to round-off (tests hold them to 1e-12 on random
populations, samples far from, near and on top of hills). No ``fastmath``: the results are
deterministic, and the same seed gives the same plan.

numba compiles the kernel on first use (``cache=True``: once per machine, then loaded from
numba's on-disk cache); ``import trajopt`` does not import numba.
"""

from __future__ import annotations

import importlib.util
from typing import Any

import numpy as np

__all__ = ["available", "fused_parts", "fitness_kernel", "kernel_data"]

#: q above which a hill's term h exp(-q) (< 4.3e-18 h) is below the round-off of the sum.
Q_NEGLIGIBLE = 40.0
#: Cells per side of the terrain's ceiling grid (128 x 128 doubles: 128 KB, cache-resident).
GRID = 128
#: Relative slack of the bound test: far above the round-off of the bound and of the sum.
BOUND_SLACK = 1e-9

_COMPILED = False


def available() -> bool:
    """Whether numba can be imported (the fused kernel is used only then)."""
    return importlib.util.find_spec("numba") is not None


def _parts(W, bt, off, hinv, hoff, hh, gtop, g0x, g0y, gsx, gsy, base, c, ramp, sx, sy, ex, ey,
           lo, hi, tol, length, depth, count):  # pragma: no cover - compiled
    # W (3n, P): waypoint coordinates, particle-contiguous; bt (n, S) the free part of the
    # spline basis, off (3, S) the endpoints' part. Outputs (P,). The loops over particles
    # have no branches (LLVM vectorises them); the samples that need the exact terrain are
    # gathered into ``need`` and evaluated together.
    n_w = bt.shape[0]
    n_s = bt.shape[1]
    n_p = W.shape[1]
    n_h = hh.shape[0]
    n_g = int(np.sqrt(gtop.shape[0]) + 0.5)
    x = np.empty(n_p)
    y = np.empty(n_p)
    z = np.empty(n_p)
    px = np.empty(n_p)
    py = np.empty(n_p)
    pz = np.empty(n_p)
    top = np.empty(n_p)
    terr = np.empty(n_p)
    need = np.empty(n_p, np.intp)
    qs = np.empty(n_p * n_h)
    for p in range(n_p):
        length[p] = 0.0
        depth[p] = 0.0
        count[p] = 0.0
    for s in range(n_s):
        # Eqs. 8-10: the sample of every path at parameter s
        b = bt[0, s]
        ox = off[0, s]
        oy = off[1, s]
        oz = off[2, s]
        for p in range(n_p):
            x[p] = ox + b * W[0, p]
            y[p] = oy + b * W[1, p]
            z[p] = oz + b * W[2, p]
        for k in range(1, n_w):
            b = bt[k, s]
            for p in range(n_p):
                x[p] += b * W[3 * k, p]
                y[p] += b * W[3 * k + 1, p]
                z[p] += b * W[3 * k + 2, p]
        # Eq. 4: polyline length
        if s > 0:
            for p in range(n_p):
                dx = x[p] - px[p]
                dy = y[p] - py[p]
                dz = z[p] - pz[p]
                length[p] += np.sqrt(dx * dx + dy * dy + dz * dz)
                px[p] = x[p]
                py[p] = y[p]
                pz[p] = z[p]
        else:
            for p in range(n_p):
                px[p] = x[p]
                py[p] = y[p]
                pz[p] = z[p]
        # the upper bound on the terrain (module docstring): its cell's ceiling, no exp
        for p in range(n_p):
            terr[p] = 0.0
            gx = (x[p] - g0x) * gsx
            gy = (y[p] - g0y) * gsy
            inside = (gx >= 0.0) & (gx < n_g) & (gy >= 0.0) & (gy < n_g)
            ix = int(min(max(gx, 0.0), n_g - 0.5))
            iy = int(min(max(gy, 0.0), n_g - 0.5))
            t = gtop[ix * n_g + iy]
            top[p] = t if inside else np.inf
        m = 0
        for p in range(n_p):
            t = top[p]
            if z[p] - c <= t + BOUND_SLACK * (1.0 + abs(t) + abs(z[p]) + c):
                need[m] = p
                m += 1
        if m > 0:
            # Eq. 1, exactly, at the gathered samples (hills with q > Q_NEGLIGIBLE add 0)
            for j in range(m):
                p = need[j]
                for i in range(n_h):
                    u = x[p] * hinv[i, 0] - hoff[i, 0]
                    v = y[p] * hinv[i, 1] - hoff[i, 1]
                    qs[j * n_h + i] = u * u + v * v
            for j in range(m * n_h):
                q = qs[j]
                qs[j] = np.exp(-q) if q <= Q_NEGLIGIBLE else 0.0
            for j in range(m):
                p = need[j]
                zg = base
                for i in range(n_h):
                    zg += hh[i] * qs[j * n_h + i]
                below = zg + c - z[p]
                if c > 0.0 and below > 0.0:  # the margin ramps down at the endpoints
                    xp = x[p]
                    yp = y[p]
                    ds = (xp - sx) * (xp - sx) + (yp - sy) * (yp - sy)
                    de = (xp - ex) * (xp - ex) + (yp - ey) * (yp - ey)
                    r = np.sqrt(min(ds, de)) / ramp
                    if r > 1.0:
                        r = 1.0
                    below -= c - c * r
                terr[p] = max(below, 0.0)
        # Eqs. 5-7: plus the distance out of the box; the depth and the violation count
        lx, ly, lz, hx, hy, hz = lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
        for p in range(n_p):
            below = terr[p]
            below += max(lx - x[p], 0.0)
            below += max(x[p] - hx, 0.0)
            below += max(ly - y[p], 0.0)
            below += max(y[p] - hy, 0.0)
            below += max(lz - z[p], 0.0)
            below += max(z[p] - hz, 0.0)
            depth[p] += below
            count[p] += 1.0 if below > tol else 0.0


def _fitness(X, W, bt, off, hinv, hoff, hh, gtop, g0x, g0y, gsx, gsy, base, c, ramp, sx, sy, ex,
             ey, lo, hi, tol, dw, cw, length, depth, count, out):  # pragma: no cover - compiled
    # X (P, 3n) as the swarm holds it -> W (3n, P), then f = length + dw depth + cw count
    for p in range(X.shape[0]):
        for j in range(X.shape[1]):
            W[j, p] = X[p, j]
    _parts(W, bt, off, hinv, hoff, hh, gtop, g0x, g0y, gsx, gsy, base, c, ramp, sx, sy, ex, ey, lo,
           hi, tol, length, depth, count)
    for p in range(X.shape[0]):
        out[p] = length[p] + dw * depth[p] + cw * count[p]


def _compile() -> None:
    """Compile the kernels with numba (module-level functions, so its disk cache works)."""
    global _parts, _fitness, _COMPILED
    try:
        import numba
    except ImportError:
        raise ImportError("engine='numba' needs numba: pip install numba") from None
    _parts = numba.njit(cache=True, nogil=True, error_model="numpy")(_parts)
    _fitness = numba.njit(cache=True, nogil=True, error_model="numpy")(_fitness)
    _COMPILED = True


def _ceiling(t: Any, ws: Any, n: int = GRID) -> tuple:
    """The terrain's ceiling on an ``n x n`` grid of cells over the workspace's ground
    rectangle: ``z0 + sum_i max(h_i, 0) exp(-min q_i over the cell)`` (each cell widened by
    a relative 1e-9, so a sample rounded into the neighbouring cell is still covered), with
    the grid's origin and cells per unit: ``(top (n*n,), x0, y0, sx, sy)``."""
    lo, hi = np.asarray(ws.lo, float), np.asarray(ws.hi, float)
    pad = 1e-9 * (hi - lo)
    e = [np.linspace(lo[k], hi[k], n + 1) for k in range(2)]
    top = np.full((n, n), float(t.base))
    for (cx, cy), (sx, sy), h in zip(t._c, t._s, t._h):
        if h <= 0:
            continue
        dx = np.maximum(np.maximum(e[0][:-1] - pad[0] - cx, cx - e[0][1:] - pad[0]), 0.0) / sx
        dy = np.maximum(np.maximum(e[1][:-1] - pad[1] - cy, cy - e[1][1:] - pad[1]), 0.0) / sy
        top += h * np.exp(-(dx[:, None] ** 2 + dy[None, :] ** 2))
    span = hi - lo
    return (np.ascontiguousarray(top.ravel()), float(lo[0]), float(lo[1]),
            float(n / span[0]), float(n / span[1]))


def _data(obj: Any) -> tuple:
    """The kernel's arguments for :class:`trajopt.LegObjective` ``obj`` (after the buffers)."""
    from ..feasibility.constraints import TOL

    t = obj.env.terrain
    c = obj.env.clearance * (1.0 + obj.safety)
    return (np.ascontiguousarray(obj._b_free.T), np.ascontiguousarray(obj._offset.T),
            np.ascontiguousarray(t._inv), np.ascontiguousarray(t._off), t._h,
            *_ceiling(t, obj.env.workspace), float(t.base), float(c), float(obj._ramp),
            float(obj.start[0]), float(obj.start[1]), float(obj.end[0]), float(obj.end[1]),
            np.asarray(obj._lo, float), np.asarray(obj._hi, float), float(TOL))


def kernel_data(obj: Any) -> tuple:
    """The kernel's arguments for ``obj`` (computed once per objective: the ceiling grid)."""
    d = obj._fast.get("data")
    if d is None:
        d = obj._fast["data"] = _data(obj)
    return d


def fused_parts(obj: Any, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(length, depth, count)`` of :class:`trajopt.LegObjective` ``obj`` for ``w (P, n, 3)``
    (Gaussian-hill terrains only)."""
    if not _COMPILED:
        _compile()
    n = w.shape[0]
    W = np.ascontiguousarray(np.asarray(w, np.float64).reshape(n, -1).T)
    length, depth, count = np.empty(n), np.empty(n), np.empty(n)
    _parts(W, *kernel_data(obj), length, depth, count)
    return length, depth, count


def fitness_kernel(obj: Any):
    """``f(X, out)``: writes the fitness of the rows of ``X (P, 3n)`` (C-contiguous float64)
    into ``out (P,)``, compiled, with no allocation per call (buffers per population size;
    not thread-safe, like the objective)."""
    if not _COMPILED:
        _compile()
    data = kernel_data(obj)
    bufs: dict[int, tuple] = {}
    dw, cw = float(obj.depth_weight), float(obj.count_weight)
    fit = _fitness

    def f(X: np.ndarray, out: np.ndarray) -> None:
        b = bufs.get(X.shape[0])
        if b is None:
            p = X.shape[0]
            b = bufs[p] = (np.empty((X.shape[1], p)), np.empty(p), np.empty(p), np.empty(p))
        W, length, depth, count = b
        fit(X, W, *data, dw, cw, length, depth, count, out)

    return f
