"""The robust engine's hot loops, compiled with numba (``@njit(cache=True)``).

Everything here is scalar loops over arrays prepared by :mod:`.rows`; the mathematics
is documented where the arrays are built (:mod:`.rows`, :mod:`.interior_point`,
:mod:`.warm_start`, :mod:`.lower_bound`) and in docs/design/robust-engine.md.

A *point* p carries three consecutive unknowns x[base[p]], x[base[p] + 1],
x[base[p] + 2] (slots outside 0..n-1 have zero coefficients), and

* ``B[p]``: b(u_p) = B[p] . x_slots;
* ``w[p]``: its weight in the time proxy T = sum_p w_p b_p^(-1/2);
* ``L[p, k]``, ``Jl[p, k]``: the jerk of axis k is sqrt(b_p) L[p, k] . x_slots, bounded
  by Jl[p, k] (inf: no row); written as the conservative tangent row
  +-L . x + tau B . x <= 1.5 Jl c^(-1/2), tau = 0.5 Jl c^(-3/2), c = b_p at the iterate;
* ``A[p, k]``, ``Al[p, k]``: |A[p, k] . x_slots| <= Al[p, k] (inf: no row);
* ``U[p]``: b_p <= U[p] (inf: no row).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _gather(x, i0, out):
    n = x.size
    for q in range(3):
        j = i0 + q
        out[q] = x[j] if 0 <= j < n else 0.0


@njit(cache=True)
def _add_outer(hl, a, c):
    for r in range(3):
        for s in range(r, 3):
            hl[r, s] += c * a[r] * a[s]


@njit(cache=True)
def assemble(x, base, B, w, L, Jl, A, Al, U, mu, g, H0, H1, H2):
    """Time proxy T(x), and the gradient g and banded Hessian (H0 diagonal, H1 and H2
    the first and second super-diagonals) of T - mu sum log(slack) with every jerk
    row linearised at x.  Returns inf if x is not strictly feasible."""
    n = x.size
    g[:] = 0.0
    H0[:] = 0.0
    H1[:] = 0.0
    H2[:] = 0.0
    xl = np.zeros(3)
    gl = np.zeros(3)
    hl = np.zeros((3, 3))
    ap = np.zeros(3)
    am = np.zeros(3)
    T = 0.0
    K = L.shape[1]
    for p in range(base.size):
        _gather(x, base[p], xl)
        c = B[p, 0] * xl[0] + B[p, 1] * xl[1] + B[p, 2] * xl[2]
        if not c > 0.0:
            return np.inf
        gl[:] = 0.0
        hl[:, :] = 0.0
        if w[p] > 0.0:
            f = 1.0 / np.sqrt(c)
            T += w[p] * f
            c1 = -0.5 * w[p] * f / c
            c2 = 0.75 * w[p] * f / (c * c)
            for q in range(3):
                gl[q] += c1 * B[p, q]
            _add_outer(hl, B[p], c2)
        for k in range(K):
            J = Jl[p, k]
            if J < np.inf:
                lv = L[p, k, 0] * xl[0] + L[p, k, 1] * xl[1] + L[p, k, 2] * xl[2]
                r = J / np.sqrt(c)
                sp = r - lv
                sm = r + lv
                if not (sp > 0.0 and sm > 0.0):
                    return np.inf
                tau = 0.5 * r / c
                for q in range(3):
                    ap[q] = L[p, k, q] + tau * B[p, q]
                    am[q] = -L[p, k, q] + tau * B[p, q]
                    gl[q] += mu * (ap[q] / sp + am[q] / sm)
                _add_outer(hl, ap, mu / (sp * sp))
                _add_outer(hl, am, mu / (sm * sm))
            Ak = Al[p, k]
            if Ak < np.inf:
                lv = A[p, k, 0] * xl[0] + A[p, k, 1] * xl[1] + A[p, k, 2] * xl[2]
                sp = Ak - lv
                sm = Ak + lv
                if not (sp > 0.0 and sm > 0.0):
                    return np.inf
                for q in range(3):
                    gl[q] += mu * A[p, k, q] * (1.0 / sp - 1.0 / sm)
                _add_outer(hl, A[p, k], mu * (1.0 / (sp * sp) + 1.0 / (sm * sm)))
        if U[p] < np.inf:
            s = U[p] - c
            if not s > 0.0:
                return np.inf
            for q in range(3):
                gl[q] += mu * B[p, q] / s
            _add_outer(hl, B[p], mu / (s * s))
        i0 = base[p]
        for r in range(3):
            i = i0 + r
            if i < 0 or i >= n:
                continue
            g[i] += gl[r]
            H0[i] += hl[r, r]
            if r + 1 < 3 and i + 1 < n:
                H1[i] += hl[r, r + 1]
            if r + 2 < 3 and i + 2 < n:
                H2[i] += hl[r, r + 2]
    return T


@njit(cache=True)
def line_terms(x, dx, alpha, base, B, w, L, Jl, A, Al, U, mu):
    """(phi'(alpha), phi''(alpha), alpha_max) of phi(alpha) = T(x + alpha dx) -
    mu sum log(slack) along dx, with the jerk rows linearised at x (a convex
    function of alpha); alpha_max: the first alpha at which a slack or a b_p
    reaches zero."""
    xl = np.zeros(3)
    dl = np.zeros(3)
    d1 = 0.0
    d2 = 0.0
    amax = np.inf
    K = L.shape[1]
    for p in range(base.size):
        _gather(x, base[p], xl)
        _gather(dx, base[p], dl)
        c = B[p, 0] * xl[0] + B[p, 1] * xl[1] + B[p, 2] * xl[2]
        dc = B[p, 0] * dl[0] + B[p, 1] * dl[1] + B[p, 2] * dl[2]
        ca = c + alpha * dc
        if dc < 0.0:
            amax = min(amax, -c / dc)
        if w[p] > 0.0 and ca > 0.0:
            f = 1.0 / np.sqrt(ca)
            d1 += -0.5 * w[p] * f / ca * dc
            d2 += 0.75 * w[p] * f / (ca * ca) * dc * dc
        for k in range(K):
            J = Jl[p, k]
            if J < np.inf:
                lv = L[p, k, 0] * xl[0] + L[p, k, 1] * xl[1] + L[p, k, 2] * xl[2]
                dlv = L[p, k, 0] * dl[0] + L[p, k, 1] * dl[1] + L[p, k, 2] * dl[2]
                r = J / np.sqrt(c)
                tau = 0.5 * r / c
                for sg in (1.0, -1.0):
                    s0 = r - sg * lv
                    de = sg * dlv + tau * dc
                    if de > 0.0:
                        amax = min(amax, s0 / de)
                    s = s0 - alpha * de
                    if s > 0.0:
                        d1 += mu * de / s
                        d2 += mu * de * de / (s * s)
            Ak = Al[p, k]
            if Ak < np.inf:
                lv = A[p, k, 0] * xl[0] + A[p, k, 1] * xl[1] + A[p, k, 2] * xl[2]
                dlv = A[p, k, 0] * dl[0] + A[p, k, 1] * dl[1] + A[p, k, 2] * dl[2]
                for sg in (1.0, -1.0):
                    s0 = Ak - sg * lv
                    de = sg * dlv
                    if de > 0.0:
                        amax = min(amax, s0 / de)
                    s = s0 - alpha * de
                    if s > 0.0:
                        d1 += mu * de / s
                        d2 += mu * de * de / (s * s)
        if U[p] < np.inf:
            s0 = U[p] - c
            if dc > 0.0:
                amax = min(amax, s0 / dc)
            s = s0 - alpha * dc
            if s > 0.0:
                d1 += mu * dc / s
                d2 += mu * dc * dc / (s * s)
    return d1, d2, amax


@njit(cache=True)
def solve_penta(H0, H1, H2, rhs, out):
    """Solve H out = rhs for the symmetric positive definite pentadiagonal H
    (LDL^T, O(n)).  A pivot that is not positive is lifted to a small multiple of
    the diagonal (the barrier Hessian is positive definite in exact arithmetic)."""
    n = H0.size
    d = np.empty(n)
    a = np.zeros(n)   # L[i, i-1]
    bb = np.zeros(n)  # L[i, i-2]
    for i in range(n):
        if i >= 2:
            bb[i] = H2[i - 2] / d[i - 2]
        if i >= 1:
            t = H1[i - 1]
            if i >= 2:
                t -= bb[i] * d[i - 2] * a[i - 1]
            a[i] = t / d[i - 1]
        di = H0[i]
        if i >= 1:
            di -= a[i] * a[i] * d[i - 1]
        if i >= 2:
            di -= bb[i] * bb[i] * d[i - 2]
        floor = 1e-14 * abs(H0[i]) + 1e-300
        d[i] = di if di > floor else floor
    z = np.empty(n)
    for i in range(n):
        t = rhs[i]
        if i >= 1:
            t -= a[i] * z[i - 1]
        if i >= 2:
            t -= bb[i] * z[i - 2]
        z[i] = t
    for i in range(n - 1, -1, -1):
        t = z[i] / d[i]
        if i + 1 < n:
            t -= a[i + 1] * out[i + 1]
        if i + 2 < n:
            t -= bb[i + 2] * out[i + 2]
        out[i] = t


@njit(cache=True)
def point_scale(x, base, B, L, Jl, A, Al, U):
    """Per point, the largest lam <= 1 such that lam x holds every row at that point
    (jerk scales with lam^1.5, acceleration and b with lam); 0 where b_p <= 0."""
    P = base.size
    out = np.ones(P)
    xl = np.zeros(3)
    K = L.shape[1]
    for p in range(P):
        _gather(x, base[p], xl)
        c = B[p, 0] * xl[0] + B[p, 1] * xl[1] + B[p, 2] * xl[2]
        if not c > 0.0:
            out[p] = 0.0
            continue
        lam = 1.0
        for k in range(K):
            if Jl[p, k] < np.inf:
                lv = abs(L[p, k, 0] * xl[0] + L[p, k, 1] * xl[1] + L[p, k, 2] * xl[2]) * np.sqrt(c)
                if lv > 0.0:
                    lam = min(lam, (Jl[p, k] / lv) ** (2.0 / 3.0))
            if Al[p, k] < np.inf:
                lv = abs(A[p, k, 0] * xl[0] + A[p, k, 1] * xl[1] + A[p, k, 2] * xl[2])
                if lv > 0.0:
                    lam = min(lam, Al[p, k] / lv)
        if U[p] < np.inf:
            lam = min(lam, U[p] / c)
        out[p] = lam
    return out


@njit(cache=True)
def node_pass(h, upper, fa, fb, fc, ba, bb, bc):
    """Forward/backward pass on node values b_0..b_N (b_0 = b_N = 0) of the
    acceleration-only problem (:mod:`.warm_start`): b_i <= upper_i; forward rows
    b_{i+1} <= fa_{i,r} + fb_{i,r} b_i (r over rows of interval i, fb >= 0) and
    backward rows b_i <= ba_{i,r} + bb_{i,r} b_{i+1}; fc/bc flag rows in use.
    Max-closed, so the pointwise largest feasible profile is returned."""
    N = h.size
    b = np.empty(N + 1)
    b[0] = 0.0
    R = fa.shape[1]
    for i in range(N):
        v = upper[i + 1]
        for r in range(R):
            if fc[i, r]:
                v = min(v, fa[i, r] + fb[i, r] * b[i])
        b[i + 1] = max(v, 0.0)
    b[N] = 0.0
    for i in range(N - 1, -1, -1):
        v = b[i]
        for r in range(R):
            if bc[i, r]:
                v = min(v, ba[i, r] + bb[i, r] * b[i + 1])
        b[i] = max(v, 0.0)
    return b


@njit(cache=True)
def envelope(h, box, slope_a, slope_c):
    """Certified upper bound per interval on any feasible b (:mod:`.lower_bound`):
    going forward from w_0 = 0,
    W_i = min(box_i, min_k (w_i + h_i slope_a[i, k]) / (1 - h_i slope_c[i, k])) over the
    axes k whose denominator is positive, and w_{i+1} = W_i."""
    N = h.size
    K = slope_a.shape[1]
    W = np.empty(N)
    wi = 0.0
    for i in range(N):
        v = box[i]
        for k in range(K):
            den = 1.0 - h[i] * slope_c[i, k]
            if den > 0.0 and slope_a[i, k] < np.inf:
                v = min(v, (wi + h[i] * slope_a[i, k]) / den)
        W[i] = v
        wi = v
    return W


@njit(cache=True)
def _within(t, w, i, j):
    return abs(t[j] - t[i]) <= min(w[i], w[j])


@njit(cache=True)
def open_in_time(t, b, w):
    """Erosion then mean over the symmetric windows |t_j - t_i| <= min(w_i, w_j),
    over the nodes 1..N-1 (b_0 = b_N = 0 stay).  j is in i's window iff i is in
    j's, so every eroded value in i's window is <= b_i and their mean never exceeds
    b (:mod:`.warm_start`).  The windows are contiguous with non-decreasing ends when
    w_i is min(c, g t_i, g (T - t_i)) with g < 1."""
    N = b.size - 1
    e = b.copy()
    dq = np.empty(N + 1, dtype=np.int64)
    head = 0
    tail = 0
    j = 1
    for i in range(1, N):
        while j < N and (j <= i or _within(t, w, i, j)):
            while tail > head and b[dq[tail - 1]] >= b[j]:
                tail -= 1
            dq[tail] = j
            tail += 1
            j += 1
        while dq[head] < i and not _within(t, w, i, dq[head]):
            head += 1
        e[i] = b[dq[head]]
    wt = np.zeros(N + 1)
    for i in range(1, N):
        wt[i] = 0.5 * (t[i + 1] - t[i - 1])
    cs = np.zeros(N + 2)
    cw = np.zeros(N + 2)
    for i in range(N + 1):
        cs[i + 1] = cs[i] + e[i] * wt[i]
        cw[i + 1] = cw[i] + wt[i]
    out = b.copy()
    lo = 1
    hi = 1
    for i in range(1, N):
        while lo < i and not _within(t, w, i, lo):
            lo += 1
        if hi < i:
            hi = i
        while hi + 1 < N and _within(t, w, i, hi + 1):
            hi += 1
        den = cw[hi + 1] - cw[lo]
        out[i] = (cs[hi + 1] - cs[lo]) / den if den > 0 else e[i]
    return out


@njit(cache=True)
def cone_min(t, s, kappa):
    """sigma_i = min_j s_j exp(kappa |t_i - t_j|) (s > 0): the largest function
    below s whose logarithm changes by at most kappa per unit of t, in two passes."""
    n = s.size
    m = np.log(s)
    for i in range(1, n):
        m[i] = min(m[i], m[i - 1] + kappa * (t[i] - t[i - 1]))
    for i in range(n - 2, -1, -1):
        m[i] = min(m[i], m[i + 1] + kappa * (t[i + 1] - t[i]))
    return np.exp(m)
