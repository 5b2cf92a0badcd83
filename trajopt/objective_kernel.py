"""The PSO leg objective fused into one compiled pass (numba), for Gaussian-hill terrains.

:meth:`trajopt.LegObjective.parts` computes, for a population of waypoint vectors, the
smoothed samples (Eqs. 8-10), their polyline length (Eq. 4) and the penalty of Eqs. 5-7 with
the clearance margin. In numpy that is a dozen array passes over ``(S, P)`` planes plus the
``(H, S P)`` terrain exponentials; here it is one loop over particles and samples that keeps
everything in registers: each sample is formed, measured, compared with the terrain and the
box, and forgotten. Same arithmetic as the numpy form (a test holds them equal to 1e-12);
no ``fastmath``, so results are deterministic and the same seed gives the same plan.

numba compiles the kernel on first use (``cache=True``: once per machine, then loaded from
numba's cache); ``import trajopt`` does not import numba.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["fused_parts", "available"]

_KERNEL: Any = None


def available() -> bool:
    """Whether numba can be imported (the fused kernel is used only then)."""
    try:
        import numba  # noqa: F401
    except ImportError:  # numba is optional (the `fast` extra)
        return False
    return True


def _build() -> Any:
    try:
        import numba
    except ImportError:
        raise ImportError("engine='numba' needs numba: pip install numba (the `fast` extra)"
                          ) from None

    @numba.njit(cache=True, nogil=True)
    def kernel(w, bf, off, hc, hinv, hh, base, c, cm, ramp, sx, sy, ex, ey, lo, hi, tol,
               length, depth, count):  # pragma: no cover - compiled
        n_p, n_w = w.shape[0], w.shape[1]
        n_s = bf.shape[0]
        n_h = hh.shape[0]
        for p in range(n_p):
            acc_len = 0.0
            acc_dep = 0.0
            acc_cnt = 0.0
            px = py = pz = 0.0
            for s in range(n_s):
                x = 0.0
                y = 0.0
                z = 0.0
                for k in range(n_w):
                    b = bf[s, k]
                    x += b * w[p, k, 0]
                    y += b * w[p, k, 1]
                    z += b * w[p, k, 2]
                x += off[s, 0]
                y += off[s, 1]
                z += off[s, 2]
                if s > 0:
                    dx = x - px
                    dy = y - py
                    dz = z - pz
                    acc_len += np.sqrt(dx * dx + dy * dy + dz * dz)
                px, py, pz = x, y, z
                # Eq. 1
                zg = base
                for i in range(n_h):
                    u = x * hinv[i, 0] - hc[i, 0]
                    v = y * hinv[i, 1] - hc[i, 1]
                    e = u * u + v * v
                    if e > 700.0:
                        e = 700.0
                    zg += hh[i] * np.exp(-e)
                below = zg + c - z
                if c > 0.0 and below > 0.0:
                    ds = (x - sx) * (x - sx) + (y - sy) * (y - sy)
                    de = (x - ex) * (x - ex) + (y - ey) * (y - ey)
                    d = np.sqrt(min(ds, de))
                    m = d / ramp
                    if m > 1.0:
                        m = 1.0
                    below -= c - cm * m
                if below < 0.0:
                    below = 0.0
                # Eqs. 5-7: distance out of the box
                if x < lo[0]:
                    below += lo[0] - x
                if x > hi[0]:
                    below += x - hi[0]
                if y < lo[1]:
                    below += lo[1] - y
                if y > hi[1]:
                    below += y - hi[1]
                if z < lo[2]:
                    below += lo[2] - z
                if z > hi[2]:
                    below += z - hi[2]
                acc_dep += below
                if below > tol:
                    acc_cnt += 1.0
            length[p] = acc_len
            depth[p] = acc_dep
            count[p] = acc_cnt

    return kernel


def fused_parts(obj: Any, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(length, depth, count)`` of :class:`trajopt.LegObjective` ``obj`` for ``w (P, n, 3)``
    (Gaussian-hill terrains only)."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = _build()
    from .constraints import TOL

    t = obj.env.terrain
    env = obj.env
    n = w.shape[0]
    length, depth, count = np.empty(n), np.empty(n), np.empty(n)
    c = env.clearance * (1.0 + obj.safety)
    _KERNEL(np.ascontiguousarray(w, dtype=np.float64), obj._b_free, obj._offset,
            t._off, t._inv, t._h, t.base, c, c, obj._ramp,
            obj.start[0], obj.start[1], obj.end[0], obj.end[1],
            np.asarray(obj._lo), np.asarray(obj._hi), TOL, length, depth, count)
    return length, depth, count
