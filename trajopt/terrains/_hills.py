"""Compiled evaluation of Eq. 1 (Gaussian hills) for the dense check and the clearance (numba).

:class:`trajopt.GaussianHills` evaluates ``Z = z0 + sum_i h_i exp(-q_i)``, ``q_i = u_i^2 +
v_i^2``, ``u_i = (x - x_i)/xs_i``, ``v_i = (y - y_i)/ys_i`` (Eq. 1 of Yan & Chen 2024), its
gradient and the local slope bound of the dense check (:meth:`GaussianHills.slope_bound_near`)
at many points: a few thousand per check, up to 10^5 for the refiner's verification. In
numpy that is a dozen array passes per hill. Here one compiled pass takes the points in
blocks of :data:`BLOCK` consecutive ones, and per block

- **skips the far hills.** A hill with ``q > Q_NEGLIGIBLE`` (40) at a point adds ``h e^{-q}
  < 4.3e-18 h`` there, below the round-off of the sum, and counts as 0 (the rule of
  :mod:`trajopt.cost.objective_kernel`). ``u`` is computed as ``x / xs - x_i / xs``, monotone in
  ``x`` also in floating point, so the ``q`` of the block's bounding box bounds every point's
  ``q`` from below *as computed*: a hill whose box ``q`` exceeds the threshold is skipped
  for the whole block, and the result is exactly the per-point rule (a point's value never
  depends on its neighbours). Consecutive samples of a path lie close together, so most
  hills drop out of most blocks;
- **evaluates the rest branch-free,** the exponential included (:func:`exp_neg`, a
  Cody-Waite reduction ``x = k ln 2 + r``, ``|r| <= ln 2 / 2``, and the degree-13 Taylor
  polynomial of ``e^r`` by Estrin's scheme, error ~1e-18 relative, scaled by ``2^k`` in the
  exponent bits), so LLVM vectorises the loop over the block's points.

Values equal the numpy form's to a few ulp of the terms (tests: 1e-12 relative plus 1e-15 of
``sum |h_i|``); no ``fastmath``, so results are deterministic. NaN inputs give NaN.

The slope bound stays a bound: where the disc is farther than ``sqrt(Q_NEGLIGIBLE)``
normalised units from hill i (``r_lo > sqrt(40)``), its term ``|h_i|/s_i 2 r e^{-r^2}`` is
replaced by its supremum there, ``|h_i|/s_i 2 FAR_BOUND`` (``r e^{-r^2}`` decreases beyond
``1/sqrt(2)``), never by 0.

numba compiles the kernels on first use (``cache=True``: once per machine, then loaded from
its on-disk cache); ``import trajopt`` does not import numba.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["hills_height", "hills_gradient", "hills_slope_near", "exp_neg_array",
           "Q_NEGLIGIBLE", "FAR_BOUND", "BLOCK"]

#: q above which a hill's term h exp(-q) (< 4.3e-18 h) counts as 0.
Q_NEGLIGIBLE = 40.0
#: sqrt(Q_NEGLIGIBLE): the normalised distance beyond which the slope bound uses FAR_BOUND.
R_FAR = math.sqrt(Q_NEGLIGIBLE)
#: An upper bound on r exp(-r^2) for r >= R_FAR (its value there is 2.687e-17).
FAR_BOUND = 2.7e-17
#: Points per block (the block's scratch stays in L1).
BLOCK = 64

_LOG2E = 1.4426950408889634
_LN2_HI = 6.93147180369123816490e-01  # fdlibm's split of ln 2: k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_SHIFT = 6755399441055744.0  # 1.5 * 2^52: x + _SHIFT - _SHIFT rounds x to an integer
_C = tuple(1.0 / math.factorial(i) for i in range(14))
_C0, _C1, _C2, _C3, _C4, _C5, _C6, _C7, _C8, _C9, _C10, _C11, _C12, _C13 = _C
_PEAK = 1.0 / math.sqrt(2.0)  # where r exp(-r^2) peaks


def exp_neg(q):  # pragma: no cover - compiled
    # (e^{-q} / 2^k, k) for 0 <= q <= 700: the caller adds k to the exponent bits
    x = -q
    k = (x * _LOG2E + _SHIFT) - _SHIFT
    r = x - k * _LN2_HI
    r = r - k * _LN2_LO
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    a = (_C0 + _C1 * r) + (_C2 + _C3 * r) * r2
    b = (_C4 + _C5 * r) + (_C6 + _C7 * r) * r2
    c = (_C8 + _C9 * r) + (_C10 + _C11 * r) * r2
    p = (a + b * r4) + (c + (_C12 + _C13 * r) * r4) * r8
    return p, k


def _exp_block(q, e, eb, kb, m):  # pragma: no cover - compiled
    # e[:m] = exp(-q[:m]) for q in [0, 700] (eb: e's bits as int64, kb: int64 scratch)
    for i in range(m):
        p, k = exp_neg(q[i])
        e[i] = p
        kb[i] = np.int64(k) << 52
    for i in range(m):
        eb[i] += kb[i]


def _exp_array(q, out):  # pragma: no cover - compiled
    n = q.shape[0]
    kb = np.empty(n, np.int64)
    ob = out.view(np.int64)
    qc = np.empty(n)
    for i in range(n):
        v = q[i]
        qc[i] = v if v <= 700.0 else 700.0
    _exp_block(qc, out, ob, kb, n)


def _box(x, y, s, m):  # pragma: no cover - compiled
    # bounding box of the block's points; NaN anywhere -> an infinite box (no hill skipped)
    x0 = x[s]
    x1 = x[s]
    y0 = y[s]
    y1 = y[s]
    bad = False
    for i in range(s, s + m):
        xi = x[i]
        yi = y[i]
        bad |= (xi != xi) | (yi != yi)
        x0 = min(x0, xi)
        x1 = max(x1, xi)
        y0 = min(y0, yi)
        y1 = max(y1, yi)
    if bad:
        return -np.inf, np.inf, -np.inf, np.inf
    return x0, x1, y0, y1


def _qmin(x0, x1, y0, y1, a0, b0, a1, b1):  # pragma: no cover - compiled
    # the least q = u^2 + v^2 over the box, with u, v computed as the points' are (monotone)
    ulo = x0 * a0 - b0
    uhi = x1 * a0 - b0
    vlo = y0 * a1 - b1
    vhi = y1 * a1 - b1
    u = ulo if ulo > 0.0 else (-uhi if uhi < 0.0 else 0.0)
    v = vlo if vlo > 0.0 else (-vhi if vhi < 0.0 else 0.0)
    return u * u + v * v


def _height(x, y, base, inv, off, h, out):  # pragma: no cover - compiled
    n = x.shape[0]
    nh = h.shape[0]
    q = np.empty(BLOCK)
    qc = np.empty(BLOCK)
    e = np.empty(BLOCK)
    eb = e.view(np.int64)
    kb = np.empty(BLOCK, np.int64)
    acc = np.empty(BLOCK)
    for s in range(0, n, BLOCK):
        m = min(BLOCK, n - s)
        x0, x1, y0, y1 = _box(x, y, s, m)
        for i in range(m):
            acc[i] = base
        for k in range(nh):
            a0 = inv[k, 0]
            b0 = off[k, 0]
            a1 = inv[k, 1]
            b1 = off[k, 1]
            if _qmin(x0, x1, y0, y1, a0, b0, a1, b1) > Q_NEGLIGIBLE:
                continue
            hk = h[k]
            for i in range(m):
                u = x[s + i] * a0 - b0
                v = y[s + i] * a1 - b1
                qq = u * u + v * v
                q[i] = qq
                qc[i] = qq if qq <= Q_NEGLIGIBLE else Q_NEGLIGIBLE
            _exp_block(qc, e, eb, kb, m)
            for i in range(m):
                qq = q[i]
                w = hk * e[i]
                w = 0.0 if qq > Q_NEGLIGIBLE else w
                acc[i] += w if qq == qq else qq
        for i in range(m):
            out[s + i] = acc[i]


def _gradient(x, y, inv, off, h, gx, gy):  # pragma: no cover - compiled
    n = x.shape[0]
    nh = h.shape[0]
    q = np.empty(BLOCK)
    qc = np.empty(BLOCK)
    us = np.empty(BLOCK)
    vs = np.empty(BLOCK)
    e = np.empty(BLOCK)
    eb = e.view(np.int64)
    kb = np.empty(BLOCK, np.int64)
    ax = np.empty(BLOCK)
    ay = np.empty(BLOCK)
    for s in range(0, n, BLOCK):
        m = min(BLOCK, n - s)
        x0, x1, y0, y1 = _box(x, y, s, m)
        for i in range(m):
            ax[i] = 0.0
            ay[i] = 0.0
        for k in range(nh):
            a0 = inv[k, 0]
            b0 = off[k, 0]
            a1 = inv[k, 1]
            b1 = off[k, 1]
            if _qmin(x0, x1, y0, y1, a0, b0, a1, b1) > Q_NEGLIGIBLE:
                continue
            hk = h[k]
            cx = 2.0 * a0
            cy = 2.0 * a1
            for i in range(m):
                u = x[s + i] * a0 - b0
                v = y[s + i] * a1 - b1
                qq = u * u + v * v
                us[i] = u
                vs[i] = v
                q[i] = qq
                qc[i] = qq if qq <= Q_NEGLIGIBLE else Q_NEGLIGIBLE
            _exp_block(qc, e, eb, kb, m)
            for i in range(m):
                qq = q[i]
                w = hk * e[i]
                w = 0.0 if qq > Q_NEGLIGIBLE else w
                w = w if qq == qq else qq
                ax[i] -= cx * w * us[i]
                ay[i] -= cy * w * vs[i]
        for i in range(m):
            gx[s + i] = ax[i]
            gy[s + i] = ay[i]


def _slope_near(x, y, rad, inv, off, h, smin, out):  # pragma: no cover - compiled
    # per hill: |h|/s 2 r e^{-r^2} at the r in [rq - rad/s, rq + rad/s] nearest 1/sqrt(2)
    n = x.shape[0]
    nh = h.shape[0]
    rr = np.empty(BLOCK)
    lo = np.empty(BLOCK)
    q = np.empty(BLOCK)
    e = np.empty(BLOCK)
    eb = e.view(np.int64)
    kb = np.empty(BLOCK, np.int64)
    acc = np.empty(BLOCK)
    for s in range(0, n, BLOCK):
        m = min(BLOCK, n - s)
        x0, x1, y0, y1 = _box(x, y, s, m)
        rmax = 0.0
        for i in range(s, s + m):
            ri = rad[i]
            rmax = max(rmax, ri if ri == ri else np.inf)
        for i in range(m):
            acc[i] = 0.0
        for k in range(nh):
            a0 = inv[k, 0]
            b0 = off[k, 0]
            a1 = inv[k, 1]
            b1 = off[k, 1]
            sk = smin[k]
            ck = abs(h[k]) / sk * 2.0
            # every point's r_lo is at least the box's (monotone, as computed)
            if math.sqrt(_qmin(x0, x1, y0, y1, a0, b0, a1, b1)) - rmax / sk > R_FAR:
                far = ck * FAR_BOUND
                for i in range(m):
                    acc[i] += far
                continue
            for i in range(m):
                u = x[s + i] * a0 - b0
                v = y[s + i] * a1 - b1
                rq = math.sqrt(u * u + v * v)
                a = rad[s + i] / sk
                lw = max(rq - a, 0.0)
                hi = rq + a
                r = hi if hi < _PEAK else (lw if lw > _PEAK else _PEAK)
                r = r if r <= R_FAR else R_FAR  # the far branch below replaces these
                rr[i] = r
                lo[i] = lw
                q[i] = r * r
            _exp_block(q, e, eb, kb, m)
            for i in range(m):
                w = ck * rr[i] * e[i]
                acc[i] += ck * FAR_BOUND if lo[i] > R_FAR else w
        for i in range(m):
            out[s + i] = acc[i]


_COMPILED = False


def _compile() -> None:
    """Compile the kernels with numba (module-level functions, so its disk cache works)."""
    global exp_neg, _exp_block, _exp_array, _box, _qmin, _height, _gradient, _slope_near
    global _COMPILED
    import numba

    inline = numba.njit(cache=True, nogil=True, error_model="numpy", inline="always")
    exp_neg = inline(exp_neg)
    _exp_block = inline(_exp_block)
    _box = inline(_box)
    _qmin = inline(_qmin)
    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    _exp_array = jit(_exp_array)
    _height = jit(_height)
    _gradient = jit(_gradient)
    _slope_near = jit(_slope_near)
    _COMPILED = True


def _flat(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).reshape(-1)


def hills_height(x: np.ndarray, y: np.ndarray, base: float, inv: np.ndarray, off: np.ndarray,
                 h: np.ndarray) -> np.ndarray:
    """Eq. 1 at the flat points ``(x, y)``: ``(n,)`` (``inv = 1 / spread``, ``off = centre /
    spread`` per hill, ``(H, 2)`` C-contiguous)."""
    if not _COMPILED:
        _compile()
    x, y = _flat(x), _flat(y)
    out = np.empty(x.shape[0])
    _height(x, y, float(base), inv, off, h, out)
    return out


def hills_gradient(x: np.ndarray, y: np.ndarray, inv: np.ndarray, off: np.ndarray,
                   h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(dZ/dx, dZ/dy) of Eq. 1 at the flat points: two ``(n,)``."""
    if not _COMPILED:
        _compile()
    x, y = _flat(x), _flat(y)
    gx, gy = np.empty(x.shape[0]), np.empty(x.shape[0])
    _gradient(x, y, inv, off, h, gx, gy)
    return gx, gy


def hills_slope_near(x: np.ndarray, y: np.ndarray, radius: np.ndarray, inv: np.ndarray,
                     off: np.ndarray, h: np.ndarray, smin: np.ndarray) -> np.ndarray:
    """The slope bound of :meth:`GaussianHills.slope_bound_near` at the flat points with
    radii ``radius (n,)``; ``smin`` the hills' narrower spreads ``(H,)``."""
    if not _COMPILED:
        _compile()
    x, y, radius = _flat(x), _flat(y), _flat(radius)
    out = np.empty(x.shape[0])
    _slope_near(x, y, radius, inv, off, h, smin, out)
    return out


def exp_neg_array(q: np.ndarray) -> np.ndarray:
    """``exp(-min(q, 700))`` for ``q >= 0`` by the kernels' exponential (for its tests)."""
    if not _COMPILED:
        _compile()
    q = _flat(q)
    out = np.empty(q.shape[0])
    _exp_array(q, out)
    return out
