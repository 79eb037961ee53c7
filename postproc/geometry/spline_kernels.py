"""The curve fit's hot loops, compiled with numba (``@njit(cache=True, nogil=True)``).
``nogil``: with ``--jobs`` the pool's threads (which submit the next task when a worker
is free and receive the results) run while the main process is in a kernel.

The mathematics is the fit's (:mod:`jerkpost.postproc.geometry.fit`, steps 2 and 3);
here it is written as one scalar loop per point so that a point's span is found once
and nothing of size (points, 4, 3) is materialised.  The least squares (step 2:
``normal_equations``, ``polyline_normal_equations``) work on the B-spline basis of a
clamped cubic given by its knots ``t`` (n + 4), its basis functions computed once per
point.  Everything that evaluates the curve (``evaluate``, ``project``, both halves of
the deviation) works on its pieces in ascending powers, breaks ``b`` (m + 1) and
coefficients ``a`` (m, 4, 3): ``PiecewisePolyPath.from_bspline``'s form, the path the
planner is given, so the curve measured is the one planned.  Horner on a piece costs
a fraction of de Boor's triangle: the 100,000-block program's projections and
program -> curve half 3.5x faster (``Curve.pieces``, docs/results/geometry.md).

Against the numpy/scipy version they replace (``benchmarks/compare_fits.py``,
docs/results/geometry.md): the same knots on every program measured, control points equal
to round-off, the fit of the 100,000-block program and of the corpus faster (figures
there).
"""

from __future__ import annotations

import numpy as np
from numba import njit

K = 3  # cubic


@njit(cache=True, nogil=True)
def _interval(a, first, last, x, hint):
    """i in [first, last] with a[i] <= x < a[i + 1] (``last`` for x >= a[last], ``first``
    below a[first + 1]), like ``clip(searchsorted(a, x, 'right') - 1, first, last)`` on
    increasing ``a``: ``hint`` (the previous point's) first, then bisection (the points
    come nearly sorted).  The knot span of a B-spline (t, first K, last n - 1) and the
    piece of a piecewise polynomial (breaks b, 0 .. m - 1)."""
    if x >= a[last]:
        return last
    if a[hint] <= x < a[hint + 1]:
        return hint
    if hint + 1 <= last and a[hint + 1] <= x < a[hint + 2]:
        return hint + 1
    lo = first
    hi = last + 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if a[mid] <= x:
            lo = mid
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def _span(t, n, x, hint):
    """The knot span i in [K, n - 1] of x on the knots t (n control points)."""
    return _interval(t, K, n - 1, x, hint)


@njit(cache=True, nogil=True)
def _triangle(t, i, x, ndu, left, right):
    """ndu[r, j] = B_{i-j+r, j}(x), the non-zero B-splines of every degree j <= K on the
    knots t at x in span i, r = 0..j: the Cox-de Boor triangle (The NURBS Book, Piegl
    and Tiller, 2nd ed., algorithm A2.3, its first part; de Boor's BSPLVB).  The knot
    differences it divides by are those around the non-empty span i, never zero."""
    ndu[0, 0] = 1.0
    for j in range(1, K + 1):
        left[j] = x - t[i + 1 - j]
        right[j] = t[i + j] - x
        saved = 0.0
        for r in range(j):
            temp = ndu[r, j - 1] / (right[r + 1] + left[j - r])
            ndu[r, j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j, j] = saved


@njit(cache=True, nogil=True)
def _scratch():
    """Work arrays of :func:`_triangle`: the triangle, and the knot distances left and
    right of x."""
    return np.empty((K + 1, K + 1)), np.empty(K + 1), np.empty(K + 1)


@njit(cache=True, nogil=True)
def _piece(b, x, hint):
    """The piece i in [0, m - 1] of x on the m pieces of the breaks b."""
    return _interval(b, 0, b.size - 2, x, hint)


@njit(cache=True, nogil=True)
def evaluate(b, a, u, nu):
    """The nu-th derivative (0, 1 or 2) of the curve at every u: (m, 3).  Piece i is
    sum_p a[i, p] w^p, w = u - b[i] (Horner)."""
    out = np.empty((u.size, 3))
    i = 0
    for m in range(u.size):
        x = u[m]
        i = _piece(b, x, i)
        w = x - b[i]
        for d in range(3):
            if nu == 0:
                out[m, d] = ((a[i, 3, d] * w + a[i, 2, d]) * w + a[i, 1, d]) * w + a[i, 0, d]
            elif nu == 1:
                out[m, d] = (3.0 * a[i, 3, d] * w + 2.0 * a[i, 2, d]) * w + a[i, 1, d]
            else:
                out[m, d] = 6.0 * a[i, 3, d] * w + 2.0 * a[i, 2, d]
    return out


@njit(cache=True, nogil=True)
def _newton_step(b, a, x, i, p0, p1, p2):
    """One Newton step towards the foot of the point p on the curve, from u = x (its
    piece ``i`` the hint): on f(u) = (r(u) - p) . r'(u), f' = |r'|^2 + (r - p) . r''
    (|r'|^2 where that is not positive), clamped to [0, 1] (fit.project).  Returns
    (u, the piece of the x it started from)."""
    i = _piece(b, x, i)
    w = x - b[i]
    f = 0.0
    dd = 0.0
    rd2 = 0.0
    for d in range(3):
        c0 = a[i, 0, d]
        c1 = a[i, 1, d]
        c2 = a[i, 2, d]
        c3 = a[i, 3, d]
        e0 = ((c3 * w + c2) * w + c1) * w + c0 - (p0 if d == 0 else (p1 if d == 1 else p2))
        e1 = (3.0 * c3 * w + 2.0 * c2) * w + c1
        e2 = 6.0 * c3 * w + 2.0 * c2
        f += e0 * e1
        dd += e1 * e1
        rd2 += e0 * e2
    fp = dd + rd2
    if not fp > 0.0:
        fp = dd
    x = x - f / max(fp, 1e-300)
    return min(max(x, 0.0), 1.0), i


@njit(cache=True, nogil=True)
def _point(b, a, x, i):
    """r(x) = (x0, x1, x2) and x's piece (``i`` the hint)."""
    i = _piece(b, x, i)
    w = x - b[i]
    x0 = ((a[i, 3, 0] * w + a[i, 2, 0]) * w + a[i, 1, 0]) * w + a[i, 0, 0]
    x1 = ((a[i, 3, 1] * w + a[i, 2, 1]) * w + a[i, 1, 1]) * w + a[i, 0, 1]
    x2 = ((a[i, 3, 2] * w + a[i, 2, 2]) * w + a[i, 1, 2]) * w + a[i, 0, 2]
    return x0, x1, x2, i


@njit(cache=True, nogil=True)
def project(b, a, p, u0, steps):
    """Feet of the points p on the curve: ``steps`` Newton steps (_newton_step) from u0."""
    out = np.empty(u0.size)
    i = 0
    for m in range(u0.size):
        x = u0[m]
        for _ in range(steps):
            x, i = _newton_step(b, a, x, i, p[m, 0], p[m, 1], p[m, 2])
        out[m] = x
    return out


@njit(cache=True, nogil=True)
def program_to_curve(b, a, ref, feet, dense, bound):
    """The program -> curve half of fit.deviation: every chord ref[k]..ref[k + 1] cut
    into max(1, ceil(length / dense)) equal pieces, each point started at the linear
    interpolation of its chord's feet, one Newton step, and its distance to that point
    of the curve (an upper bound of its distance to the curve); the last point of ref
    at its own foot.  Returns (largest distance, the curve parameters where it exceeds
    ``bound``)."""
    bad = []
    best = 0.0
    i = 0
    m = ref.shape[0]
    for k in range(m):
        if k == m - 1:
            pieces = 1
        else:
            dx = ref[k + 1, 0] - ref[k, 0]
            dy = ref[k + 1, 1] - ref[k, 1]
            dz = ref[k + 1, 2] - ref[k, 2]
            pieces = max(1, int(np.ceil(np.sqrt(dx * dx + dy * dy + dz * dz) / dense)))
        for j in range(pieces):
            if k == m - 1:
                p0, p1, p2, x = ref[k, 0], ref[k, 1], ref[k, 2], feet[k]
            else:
                f = j / pieces
                p0 = ref[k, 0] + f * (ref[k + 1, 0] - ref[k, 0])
                p1 = ref[k, 1] + f * (ref[k + 1, 1] - ref[k, 1])
                p2 = ref[k, 2] + f * (ref[k + 1, 2] - ref[k, 2])
                x = feet[k] + f * (feet[k + 1] - feet[k])
            x, i = _newton_step(b, a, x, i, p0, p1, p2)
            x0, x1, x2, i = _point(b, a, x, i)
            d = np.sqrt((x0 - p0) ** 2 + (x1 - p1) ** 2 + (x2 - p2) ** 2)
            if d > best:
                best = d
            if d > bound:
                bad.append(x)
    return best, np.array(bad, dtype=np.float64)


@njit(cache=True, nogil=True)
def _to_chord(x0, x1, x2, ref, k):
    """Distance from the point x to the chord ref[k]..ref[k + 1] (ref[k] alone for the
    last point)."""
    k1 = min(k + 1, ref.shape[0] - 1)
    a0 = ref[k1, 0] - ref[k, 0]
    a1 = ref[k1, 1] - ref[k, 1]
    a2 = ref[k1, 2] - ref[k, 2]
    b0 = x0 - ref[k, 0]
    b1 = x1 - ref[k, 1]
    b2 = x2 - ref[k, 2]
    den = max(a0 * a0 + a1 * a1 + a2 * a2, 1e-300)
    w = min(max((b0 * a0 + b1 * a1 + b2 * a2) / den, 0.0), 1.0)
    o0 = b0 - w * a0
    o1 = b1 - w * a1
    o2 = b2 - w * a2
    return np.sqrt(o0 * o0 + o1 * o1 + o2 * o2)


@njit(cache=True, nogil=True)
def curve_to_program(b, a, us, feet, ref, bound, window):
    """The curve -> program half of fit.deviation: each curve sample's distance to the
    chord of ref whose end points' feet (non-decreasing) bracket it, and where that is
    beyond ``bound``, the least over ``window`` chords either side too (each an upper
    bound of the distance to the program).  Returns (largest distance, the samples
    where it exceeds ``bound``)."""
    last = max(ref.shape[0] - 2, 0)
    chord = np.clip(np.searchsorted(feet, us, side="right") - 1, 0, last)
    bad = []
    best = 0.0
    i = 0
    for m in range(us.size):
        x = us[m]
        x0, x1, x2, i = _point(b, a, x, i)
        k = chord[m]
        d = _to_chord(x0, x1, x2, ref, k)
        if d > bound:
            for o in range(-window, window + 1):
                kk = min(max(k + o, 0), last)
                d = min(d, _to_chord(x0, x1, x2, ref, kk))
        if d > best:
            best = d
        if d > bound:
            bad.append(x)
    return best, np.array(bad, dtype=np.float64)


@njit(cache=True, nogil=True)
def _accumulate(ab, rhs, i, ndu, w, p0, p1, p2):
    """One node's share of the banded normal equations B^T W B c = B^T W p (fit step 2):
    ab[K + r - c, c] += w B_r B_c (upper band), rhs[r] += w B_r p, rows r, c in
    i - K .. i, the B_r = ndu[r, K] of :func:`_triangle`."""
    for a_ in range(K + 1):
        wa = w * ndu[a_, K]
        r = i - K + a_
        rhs[r, 0] += wa * p0
        rhs[r, 1] += wa * p1
        rhs[r, 2] += wa * p2
        for b_ in range(a_, K + 1):
            ab[K - (b_ - a_), i - K + b_] += wa * ndu[b_, K]


@njit(cache=True, nogil=True)
def normal_equations(t, u, w, p):
    """The banded normal equations of the weighted least squares at nodes u (any order),
    weights w, values p (m, 3): (ab (K + 1, n), rhs (n, 3)) as fit.lsq_spline solves them."""
    n = t.size - K - 1
    ab = np.zeros((K + 1, n))
    rhs = np.zeros((n, 3))
    ndu, left, right = _scratch()
    i = K
    for m in range(u.size):
        x = u[m]
        i = _span(t, n, x, i)
        _triangle(t, i, x, ndu, left, right)
        _accumulate(ab, rhs, i, ndu, w[m], p[m, 0], p[m, 1], p[m, 2])
    return ab, rhs


@njit(cache=True, nogil=True)
def polyline_normal_equations(t, data_u, data, xg, wg):
    """The normal equations of the continuous least squares of fit step 2, integrated
    by the Gauss-Legendre rule (xg, wg on [-1, 1]) on every interval between the sorted,
    distinct union of data_u and t (fit.polyline_quadrature: on each the polyline is
    linear and the spline a cubic), without forming the nodes."""
    n = t.size - K - 1
    N = data_u.size
    ab = np.zeros((K + 1, n))
    rhs = np.zeros((n, 3))
    ndu, left, right = _scratch()
    # walk the union: ia into data_u, it into t; lo the last breakpoint
    ia = 0
    it = 0
    lo = min(data_u[0], t[0])
    while ia < N and data_u[ia] <= lo:
        ia += 1
    while it < t.size and t[it] <= lo:
        it += 1
    k = 0  # polyline interval: data_u[k] <= node < data_u[k + 1]
    i = K
    while ia < N or it < t.size:
        if it >= t.size or (ia < N and data_u[ia] <= t[it]):
            hi = data_u[ia]
        else:
            hi = t[it]
        while ia < N and data_u[ia] <= hi:
            ia += 1
        while it < t.size and t[it] <= hi:
            it += 1
        half = 0.5 * (hi - lo)
        mid = 0.5 * (lo + hi)
        while k < N - 2 and data_u[k + 1] <= mid:
            k += 1
        i = _span(t, n, mid, i)
        du = data_u[k + 1] - data_u[k]
        for q in range(xg.size):
            x = mid + half * xg[q]
            f = (x - data_u[k]) / du
            p0 = data[k, 0] + f * (data[k + 1, 0] - data[k, 0])
            p1 = data[k, 1] + f * (data[k + 1, 1] - data[k, 1])
            p2 = data[k, 2] + f * (data[k + 1, 2] - data[k, 2])
            _triangle(t, i, x, ndu, left, right)
            _accumulate(ab, rhs, i, ndu, half * wg[q], p0, p1, p2)
        lo = hi
    return ab, rhs


@njit(cache=True, nogil=True)
def solve_banded_spd(ab, rhs):
    """x with A x = rhs for A symmetric positive definite of half bandwidth K, given by
    its upper band ab (K + 1, n) as scipy.linalg.solveh_banded takes it
    (A[i, j] = ab[K + i - j, j], i <= j), rhs (n, d): the Cholesky factor U^T U = A by
    columns (U[i, j] = (A[i, j] - sum_{k < i} U[k, i] U[k, j]) / U[i, i], k and i within
    K of j), then U^T y = rhs and U x = y (Golub and Van Loan, Matrix Computations,
    4th ed., algorithm 4.3.5, band Cholesky).  O(n K^2); ``ab`` and ``rhs`` are left as
    they were.  A pivot that is not positive (A not positive definite in rounding)
    gives NaN, which the fit's checks reject."""
    n = ab.shape[1]
    u = np.zeros((K + 1, n))  # U[i, j] = u[K + i - j, j]
    for j in range(n):
        lo = max(0, j - K)
        for i in range(lo, j + 1):
            v = ab[K + i - j, j]
            for k in range(max(lo, i - K), i):
                v -= u[K + k - i, i] * u[K + k - j, j]
            if i < j:
                u[K + i - j, j] = v / u[K, i]
            else:
                u[K, j] = np.sqrt(v) if v > 0.0 else np.nan
    d = rhs.shape[1]
    x = np.empty((n, d))
    for j in range(n):  # U^T y = rhs: y_j = (rhs_j - sum_{i < j} U[i, j] y_i) / U[j, j]
        for c in range(d):
            v = rhs[j, c]
            for i in range(max(0, j - K), j):
                v -= u[K + i - j, j] * x[i, c]
            x[j, c] = v / u[K, j]
    for j in range(n - 1, -1, -1):  # U x = y: x_j = (y_j - sum_{i > j} U[j, i] x_i) / U[j, j]
        for c in range(d):
            v = x[j, c]
            for i in range(j + 1, min(n, j + K + 1)):
                v -= u[K + j - i, i] * x[i, c]
            x[j, c] = v / u[K, j]
    return x


@njit(cache=True, nogil=True)
def fresnel_series(x, c_series, s_series):
    """(S(x), C(x), every |x| <= 1) at every x: the Fresnel integrals' power series of
    :func:`jerkpost.postproc.geometry.blends._fresnel` (its coefficients ``c_series``,
    ``s_series``, highest power last) by Horner in t = (pi/2)^2 x^4.  One compiled
    loop: the blends call it once or twice per corner on a handful of points, where
    numpy's per-call costs took 55 us a call (circle_small_segments_ncd.ngc: 18,348
    calls, 1.5 s)."""
    n = x.size
    s = np.empty(n)
    c = np.empty(n)
    ok = True
    h = 0.5 * np.pi
    for i in range(n):
        v = x[i]
        if abs(v) > 1.0:
            ok = False
        v2 = v * v
        t = h * h * (v2 * v2)
        a = 0.0
        b = 0.0
        for k in range(c_series.size - 1, -1, -1):
            a = a * t + c_series[k]
            b = b * t + s_series[k]
        s[i] = h * (v2 * v) * b
        c[i] = v * a
    return s, c, ok

