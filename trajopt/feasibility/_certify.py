"""The interval bookkeeping of the dense check's certificate, compiled (numba).

:func:`trajopt.feasibility.constraints.check` proves the slack between its samples interval by
interval and splits the intervals it cannot yet prove (module docstring there). Each round is a few
array expressions over the open intervals; on a path that grazes the margin there are ten
rounds or more, some over a handful of intervals and one over tens of thousands, so the
numpy form spent most of the check in call overhead and in boolean-mask scatters. These
kernels do the same arithmetic, in the same floating-point order, one loop per step:

- :func:`arc_box`: per interval, the bound on its arc length from the knot spans' speed
  bounds, whether the convex hull of its spans proves it inside the box, and whether the
  global Lipschitz bound leaves it unproven (``hard``: the caller asks the terrain for a
  local bound there);
- :func:`triage`: with the interval's Lipschitz bound, the open intervals (slack or box not
  proven) and how many pieces each is split into;
- :func:`subdivide`: the new parameters, ``n - 1`` interior points per open interval;
- :func:`children`: the pieces as intervals, with the values at both ends and the first
  point of each (where the next round's local slope bound is taken);
- :func:`slack_box`: per sample, the height above the terrain, the slack and the distances
  inside and outside the workspace box, from the terrain's height and the margin (one pass
  instead of a dozen array expressions);
- :func:`summary`: the report's counts and extremes over all samples in one pass;
- :func:`curve_at`: the path's points at parameters, by the Cox-de Boor recursion (Piegl &
  Tiller, The NURBS Book, Algorithm A2.2) on the curve's own ``(n, 3)`` coefficients (the
  basis of :meth:`trajopt.Path.at` folded into its points); equal to it to round-off.

numba compiles them on first use (``cache=True``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["arc_box", "triage", "subdivide", "children", "curve_at", "slack_box", "summary"]

#: Bounds on the pieces one open interval is split into per round.
MIN_PIECES = 2
MAX_PIECES = 4096


def _bisect(a, v, right):  # pragma: no cover - compiled
    # np.searchsorted(a, v, side="right" if right else "left")
    lo, hi = 0, a.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v or (right and a[mid] == v):
            lo = mid + 1
        else:
            hi = mid
    return lo


def _arc_box(t0, t1, f0, f1, knots, vmax, span_in, lam_global, tol, ell, ok, hard
             ):  # pragma: no cover - compiled
    last = vmax.shape[0] - 1
    vtop = vmax.max()
    all_in = True
    for j in range(span_in.shape[0]):
        all_in &= span_in[j]
    n_hard = 0
    for i in range(t0.shape[0]):
        j0 = min(max(_bisect(knots, t0[i], True) - 1, 0), last)
        j1 = min(max(_bisect(knots, t1[i], False) - 1, 0), last)
        if j1 - j0 > 1:
            v = vtop
            b = all_in
        else:
            v = max(vmax[j0], vmax[j1])
            b = span_in[j0] & span_in[j1]
        e = v * (t1[i] - t0[i])
        ell[i] = e
        ok[i] = b
        h = lam_global * e - (f0[i] + f1[i]) - 2 * tol > 0
        hard[i] = h
        n_hard += h
    return n_hard


def _triage(f0, f1, b0, b1, ell, lam, ok, tol, idx, n):  # pragma: no cover - compiled
    # the open intervals' indices and pieces; returns (count, all pieces finite)
    m = 0
    finite = True
    for i in range(f0.shape[0]):
        need_f = lam[i] * ell[i] - (f0[i] + f1[i]) - 2 * tol
        need_b = -np.inf if ok[i] else ell[i] - (b0[i] + b1[i]) - 2 * tol
        if not (need_f > 0 or need_b > 0):
            continue
        # split each open interval as finely as a constant slack of its mean would need
        margin_f = max(0.5 * (f0[i] + f1[i]) + tol, 1e-300)
        pieces = lam[i] * ell[i] / (2 * margin_f)
        if not ok[i]:
            margin_b = max(0.5 * (b0[i] + b1[i]) + tol, 1e-300)
            pb = ell[i] / (2 * margin_b)
            pieces = pb if (pb > pieces or pb != pb) else pieces  # np.maximum: NaN wins
        if not np.isfinite(pieces):
            finite = False
            pieces = MAX_PIECES
        idx[m] = i
        n[m] = int(min(max(np.ceil(1.25 * pieces), MIN_PIECES), MAX_PIECES))
        m += 1
    return m, finite


def _subdivide(idx, n, t0, t1, tn):  # pragma: no cover - compiled
    k = 0
    for a in range(idx.shape[0]):
        i = idx[a]
        d = t1[i] - t0[i]
        for j in range(1, n[a]):
            tn[k] = t0[i] + (j / n[a]) * d
            k += 1


def _children(idx, n, t0, t1, f0, f1, b0, b1, q0, tn, fn, bn, pn,
              T0, T1, F0, F1, B0, B1, Q0):  # pragma: no cover - compiled
    # interval idx[a] becomes n[a] pieces [t0, new..., t1]
    k = 0
    m = 0
    for a in range(idx.shape[0]):
        i = idx[a]
        na = n[a]
        for j in range(na):
            if j == 0:
                T0[m] = t0[i]
                F0[m] = f0[i]
                B0[m] = b0[i]
                for c in range(3):
                    Q0[m, c] = q0[i, c]
            else:
                T0[m] = tn[k + j - 1]
                F0[m] = fn[k + j - 1]
                B0[m] = bn[k + j - 1]
                for c in range(3):
                    Q0[m, c] = pn[k + j - 1, c]
            if j == na - 1:
                T1[m] = t1[i]
                F1[m] = f1[i]
                B1[m] = b1[i]
            else:
                T1[m] = tn[k + j]
                F1[m] = fn[k + j]
                B1[m] = bn[k + j]
            m += 1
        k += na - 1


def _curve(T, C, k, t, out):  # pragma: no cover - compiled
    # out[i] = sum_j N_{l-k+j,k}(u) C[l-k+j], u = t[i] clipped to [0, 1], T[l] <= u < T[l+1]
    n = C.shape[0]
    left = np.empty(k + 1)
    right = np.empty(k + 1)
    N = np.empty(k + 1)
    for i in range(t.shape[0]):
        u = min(max(t[i], 0.0), 1.0)
        span = min(max(_bisect(T, u, True) - 1, k), n - 1)
        N[0] = 1.0
        for j in range(1, k + 1):
            left[j] = u - T[span + 1 - j]
            right[j] = T[span + j] - u
            saved = 0.0
            for r in range(j):
                tmp = N[r] / (right[r + 1] + left[j - r])
                N[r] = saved + right[r + 1] * tmp
                saved = left[j - r] * tmp
            N[j] = saved
        x = 0.0
        y = 0.0
        z = 0.0
        for j in range(k + 1):
            w = N[j]
            x += w * C[span - k + j, 0]
            y += w * C[span - k + j, 1]
            z += w * C[span - k + j, 2]
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


def _slack_box(p, ground, margin, lo, hi, above, slack, inside, out):  # pragma: no cover
    # above = z - Z, slack = above - margin; inside = min over the axes of the distance to
    # the nearer wall (negative outside), out = sum over the axes of the distance outside
    for i in range(p.shape[0]):
        a = p[i, 2] - ground[i]
        above[i] = a
        slack[i] = a - margin[i]
        m = np.inf
        o = 0.0
        nan = False
        for c in range(3):
            d = min(p[i, c] - lo[c], hi[c] - p[i, c])
            nan |= d != d
            m = min(m, d)
            o += max(-d, 0.0)
        inside[i] = np.nan if nan else m  # NaN propagates, as in numpy
        out[i] = np.nan if nan else o


def _summary(p, above, slack, out, d_end, thr, tol, mins, counts):  # pragma: no cover
    # mins: least `above` where d_end >= thr, where d_end > tol, everywhere (NaN if a NaN is
    # among them, as ndarray.min), and the largest `out` (NaN likewise); counts: samples in
    # the first two sets, argmin of slack ignoring NaN (np.nanargmin; 0 if no slack is
    # finite), below the margin (or not finite), out of bounds, under the terrain, and
    # whether every point and slack is finite
    m_full = np.inf
    m_away = np.inf
    m_all = np.inf
    nan_full = False
    nan_away = False
    nan_all = False
    o_max = -np.inf
    nan_out = False
    n_full = 0
    n_away = 0
    best = np.inf
    i_best = -1
    any_finite = False
    n_below = 0
    n_out = 0
    n_under = 0
    finite = True
    for i in range(slack.shape[0]):
        a = above[i]
        f = slack[i]
        o = out[i]
        d = d_end[i]
        isnan = a != a
        if d >= thr:
            n_full += 1
            nan_full |= isnan
            m_full = min(m_full, a)
        if d > tol:
            n_away += 1
            nan_away |= isnan
            m_away = min(m_away, a)
        nan_all |= isnan
        m_all = min(m_all, a)
        if o != o:
            nan_out = True
        else:
            o_max = max(o_max, o)
        f_finite = np.isfinite(f)
        any_finite |= f_finite
        if f == f and (i_best < 0 or f < best):
            best = f
            i_best = i
        n_below += (f < -tol) | (not f_finite)
        n_out += o > tol
        n_under += a < -tol
        finite &= f_finite & np.isfinite(p[i, 0]) & np.isfinite(p[i, 1]) & np.isfinite(p[i, 2])
    mins[0] = np.nan if nan_full else m_full
    mins[1] = np.nan if nan_away else m_away
    mins[2] = np.nan if nan_all else m_all
    mins[3] = np.nan if nan_out else o_max
    counts[0] = n_full
    counts[1] = n_away
    counts[2] = i_best if any_finite else 0
    counts[3] = n_below
    counts[4] = n_out
    counts[5] = n_under
    counts[6] = finite


_COMPILED = False


def _compile() -> None:
    """Compile the kernels with numba (module-level functions, so its disk cache works)."""
    global _bisect, _arc_box, _triage, _subdivide, _children, _curve, _slack_box, _summary
    global _COMPILED
    import numba

    _bisect = numba.njit(cache=True, nogil=True, inline="always")(_bisect)
    jit = numba.njit(cache=True, nogil=True, error_model="numpy")
    _arc_box = jit(_arc_box)
    _triage = jit(_triage)
    _subdivide = jit(_subdivide)
    _children = jit(_children)
    _curve = jit(_curve)
    _slack_box = jit(_slack_box)
    _summary = jit(_summary)
    _COMPILED = True


def arc_box(t0: np.ndarray, t1: np.ndarray, f0: np.ndarray, f1: np.ndarray, knots: np.ndarray,
            vmax: np.ndarray, span_in: np.ndarray, lam_global: float, tol: float
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """``(ell, box_ok, hard, n_hard)`` per interval ``[t0, t1]`` with end slacks ``f0, f1``:
    the arc-length bound, the convex-hull proof of the box, and ``lam_global * ell - (f0 +
    f1) - 2 tol > 0`` (not proven by the global Lipschitz bound)."""
    if not _COMPILED:
        _compile()
    k = t0.shape[0]
    ell, ok, hard = np.empty(k), np.empty(k, np.bool_), np.empty(k, np.bool_)
    n_hard = _arc_box(t0, t1, f0, f1, knots, vmax, span_in, float(lam_global), float(tol),
                      ell, ok, hard)
    return ell, ok, hard, int(n_hard)


def triage(f0: np.ndarray, f1: np.ndarray, b0: np.ndarray, b1: np.ndarray, ell: np.ndarray,
           lam: np.ndarray, box_ok: np.ndarray, tol: float
           ) -> tuple[np.ndarray, np.ndarray, bool]:
    """``(idx, n, finite)``: the open intervals (slack ``lam * ell > f0 + f1 - 2 tol`` or the
    box not proven), the pieces each is split into, and whether every count was finite."""
    if not _COMPILED:
        _compile()
    k = f0.shape[0]
    idx, n = np.empty(k, np.intp), np.empty(k, np.intp)
    m, finite = _triage(f0, f1, b0, b1, ell, lam, box_ok, float(tol), idx, n)
    return idx[:m], n[:m], bool(finite)


def subdivide(idx: np.ndarray, n: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
    """The ``sum(n - 1)`` new parameters ``t0 + (j / n) (t1 - t0)``, ``j = 1 .. n - 1``, of the
    intervals ``idx`` in order."""
    if not _COMPILED:
        _compile()
    tn = np.empty(int(n.sum()) - len(n))
    _subdivide(idx, n, t0, t1, tn)
    return tn


def children(idx: np.ndarray, n: np.ndarray, ends: tuple, new: tuple) -> tuple:
    """The pieces of the intervals ``idx``: ``ends = (t0, t1, f0, f1, b0, b1, q0)`` of every
    interval, ``new = (tn, fn, bn, pn)`` at the new parameters -> the same seven arrays for
    the ``sum(n)`` pieces."""
    if not _COMPILED:
        _compile()
    m = int(n.sum())
    out = tuple(np.empty(m) for _ in range(6)) + (np.empty((m, 3)),)
    _children(idx, n, *ends, *new, *out)
    return out


def curve_at(knots: np.ndarray, coef: np.ndarray, k: int, t: np.ndarray) -> np.ndarray:
    """The points ``(len(t), 3)`` at parameters ``t`` (clipped to [0, 1]) of the degree-``k``
    B-spline curve with ``knots`` (clamped on [0, 1]) and coefficients ``coef (n, 3)``."""
    if not _COMPILED:
        _compile()
    out = np.empty((t.shape[0], 3))
    _curve(knots, coef, int(k), np.ascontiguousarray(t, dtype=np.float64), out)
    return out


def slack_box(p: np.ndarray, ground: np.ndarray, margin: np.ndarray, lo: np.ndarray,
              hi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(above, slack, inside, out)`` of the samples ``p (K, 3)`` with terrain heights
    ``ground`` and margins ``margin``: ``z - Z``, ``z - Z - margin``, the least distance to a
    wall of the box ``lo..hi`` (negative outside) and the summed distance outside it."""
    if not _COMPILED:
        _compile()
    k = p.shape[0]
    above, slack, inside, out = np.empty(k), np.empty(k), np.empty(k), np.empty(k)
    _slack_box(np.ascontiguousarray(p, dtype=np.float64),
               np.ascontiguousarray(ground, dtype=np.float64),
               np.ascontiguousarray(margin, dtype=np.float64),
               np.asarray(lo, np.float64), np.asarray(hi, np.float64), above, slack, inside, out)
    return above, slack, inside, out


def summary(p: np.ndarray, above: np.ndarray, slack: np.ndarray, out: np.ndarray,
            d_end: np.ndarray, thr: float, tol: float) -> dict:
    """The report's numbers over samples ``p (K, 3)`` (``K >= 1``) in one pass (see
    :func:`trajopt.feasibility.constraints._report`): the least height above the terrain where the
    full margin applies (``d_end >= thr``; else where ``d_end > tol``; else anywhere), the sample
    of the least slack, the counts below the margin, out of bounds and under the terrain, the
    largest bound violation and whether everything is finite."""
    if not _COMPILED:
        _compile()
    mins, counts = np.empty(4), np.empty(7, np.int64)
    _summary(np.ascontiguousarray(p, dtype=np.float64), above, slack, out, d_end, float(thr),
             float(tol), mins, counts)
    if counts[0]:
        min_clear = mins[0]
    elif counts[1]:
        min_clear = mins[1]
    else:
        min_clear = mins[2]
    return dict(min_clearance=float(min_clear), argmin=int(counts[2]),
                n_below_margin=int(counts[3]), n_out_of_bounds=int(counts[4]),
                n_under_terrain=int(counts[5]), finite=bool(counts[6]),
                max_bound_violation=float(mins[3]))
