"""The robust engine's hot loops, compiled with numba (``@njit(cache=True, nogil=True)``).
``nogil``: with ``--jobs`` the pool's threads (which submit the next task when a worker
is free and receive the results) run while the main process is in a kernel.

Everything here is scalar loops over arrays prepared by :mod:`.rows`; the mathematics
is documented where the arrays are built (:mod:`.rows`, :mod:`.interior_point`,
:mod:`.warm_start`, :mod:`.lower_bound`) and in docs/design/robust-engine.md.  The
timing law's closed forms (:mod:`.phase_timing`'s module docstring) are written here
only: the time-domain state and the interval-time solve (the "timing law" section).

A *point* p carries three consecutive unknowns x[base[p]], x[base[p] + 1],
x[base[p] + 2] (slots outside 0..n-1 have zero coefficients), and

* ``B[p]``: b(u_p) = B[p] . x_slots;
* ``w[p]``: its weight in the time proxy T = sum_p w_p b_p^(-1/2);
* ``L[p, k]``, ``Jl[p, k]``: the jerk of axis k is sqrt(b_p) L[p, k] . x_slots, bounded
  by Jl[p, k] (inf: no row); written as the conservative tangent row
  +-L . x + tau B . x <= 1.5 Jl c^(-1/2), tau = 0.5 Jl c^(-3/2), c = b_p at the iterate;
* ``A[p, k]``, ``Al[p, k]``: |A[p, k] . x_slots| <= Al[p, k] (inf: no row);
* ``U[p]``: b_p <= U[p] (inf: no row);
* ``T[p]``, ``Ut[p]``: T[p] . x_slots <= Ut[p] (inf: no row), the tangent form of a
  box (:mod:`.rows`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: Every row has the same barrier weight mu, boxes too.  Measured on a feed-bound
#: circle and benchmarks/bench_robust.py's 2,000-span case (cruise speed below the
#: feed; Newton steps cold / restart) with the boxes weighted apart: weight 1 and gap
#: 1e-4: 1e-5, 32 / 11; 0.3 and 1e-5: 1.1e-6, 43 / 17; 0.1 and 1e-4: 1.4e-6, 44 / 16;
#: 0.01 and 1e-4: < 1e-6, 101 / 28.  The time lost at weight 1 is about 1e-5 of T:
#: kept for the speed.


#: floating-point licences of the hot loops: contraction into FMA, reassociation,
#: reciprocals; not "nnan"/"ninf" (the feasibility tests rely on NaN and inf)
_FAST = {"contract", "arcp", "afn", "reassoc", "nsz"}


@njit(inline="always", fastmath=_FAST)
def _rank_one(q0, q1, q2, h00, h01, h02, h11, h12, h22, gv, hv, a0, a1, a2):
    """A row's share of a point's gradient and Hessian: q += gv a, h += hv a a^T (the
    upper triangle), for the row's coefficients a on the point's three unknowns."""
    return (q0 + gv * a0, q1 + gv * a1, q2 + gv * a2, h00 + hv * a0 * a0, h01 + hv * a0 * a1,
            h02 + hv * a0 * a2, h11 + hv * a1 * a1, h12 + hv * a1 * a2, h22 + hv * a2 * a2)


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def assemble(x, base, B, w, L, Jl, A, Al, U, T_, Ut, mu, g, H0, H1, H2):
    """Time proxy T(x), and the gradient g and banded Hessian (H0 diagonal, H1 and H2
    the first and second super-diagonals) of T - mu sum log(slack) with every jerk
    row linearised at x.  Returns inf if x is not strictly feasible.

    Both rows of a pair +-q <= r share one division (1/s+ = s- / (s+ s-)), and the
    per-point sums stay in registers until the point's three slots are written.  The
    coefficient rows x_i > 0 (:func:`_coefficient_rows`) come last."""
    n = x.size
    mub = mu
    g[:] = 0.0
    H0[:] = 0.0
    H1[:] = 0.0
    H2[:] = 0.0
    T = 0.0
    K = L.shape[1]
    for p in range(base.size):
        i0 = base[p]
        x0 = x[i0] if 0 <= i0 < n else 0.0
        x1 = x[i0 + 1] if 0 <= i0 + 1 < n else 0.0
        x2 = x[i0 + 2] if 0 <= i0 + 2 < n else 0.0
        b0 = B[p, 0]
        b1 = B[p, 1]
        b2 = B[p, 2]
        c = b0 * x0 + b1 * x1 + b2 * x2
        if not c > 0.0:
            return np.inf
        ic = 1.0 / c
        f = np.sqrt(ic)
        # gradient g = gb B + sum (...), Hessian h = hb B B^T + sum (...)
        gb = 0.0
        hb = 0.0
        q0 = 0.0
        q1 = 0.0
        q2 = 0.0
        h00 = 0.0
        h01 = 0.0
        h02 = 0.0
        h11 = 0.0
        h12 = 0.0
        h22 = 0.0
        if w[p] > 0.0:
            T += w[p] * f
            gb += -0.5 * w[p] * f * ic
            hb += 0.75 * w[p] * f * ic * ic
        for k in range(K):
            J = Jl[p, k]
            if J < np.inf:
                l0 = L[p, k, 0]
                l1 = L[p, k, 1]
                l2 = L[p, k, 2]
                lv = l0 * x0 + l1 * x1 + l2 * x2
                r = J * f
                sp = r - lv
                sm = r + lv
                if not (sp > 0.0 and sm > 0.0):
                    return np.inf
                tau = 0.5 * r * ic
                inv = 1.0 / (sp * sm)
                ip_ = sm * inv
                im_ = sp * inv
                # rows a+- = +-L + tau B: gradient mu (a+/s+ + a-/s-), Hessian
                # mu (a+ a+^T / s+^2 + a- a-^T / s-^2)
                gl = mu * (ip_ - im_)
                gb += mu * tau * (ip_ + im_)
                ws = mu * (ip_ * ip_ + im_ * im_)
                wd = mu * (ip_ * ip_ - im_ * im_) * tau
                hb += ws * tau * tau
                q0 += gl * l0
                q1 += gl * l1
                q2 += gl * l2
                h00 += ws * l0 * l0 + 2.0 * wd * l0 * b0
                h01 += ws * l0 * l1 + wd * (l0 * b1 + b0 * l1)
                h02 += ws * l0 * l2 + wd * (l0 * b2 + b0 * l2)
                h11 += ws * l1 * l1 + 2.0 * wd * l1 * b1
                h12 += ws * l1 * l2 + wd * (l1 * b2 + b1 * l2)
                h22 += ws * l2 * l2 + 2.0 * wd * l2 * b2
            Ak = Al[p, k]
            if Ak < np.inf:
                a0 = A[p, k, 0]
                a1 = A[p, k, 1]
                a2 = A[p, k, 2]
                lv = a0 * x0 + a1 * x1 + a2 * x2
                sp = Ak - lv
                sm = Ak + lv
                if not (sp > 0.0 and sm > 0.0):
                    return np.inf
                inv = 1.0 / (sp * sm)
                ip_ = sm * inv
                im_ = sp * inv
                q0, q1, q2, h00, h01, h02, h11, h12, h22 = _rank_one(
                    q0, q1, q2, h00, h01, h02, h11, h12, h22, mu * (ip_ - im_), mu * (ip_ * ip_ + im_ * im_),
                    a0, a1, a2)
        if U[p] < np.inf:
            s = U[p] - c
            if not s > 0.0:
                return np.inf
            i_s = 1.0 / s
            gb += mub * i_s
            hb += mub * i_s * i_s
        if Ut[p] < np.inf:
            t0 = T_[p, 0]
            t1 = T_[p, 1]
            t2 = T_[p, 2]
            s = Ut[p] - (t0 * x0 + t1 * x1 + t2 * x2)
            if not s > 0.0:
                return np.inf
            i_s = 1.0 / s
            q0, q1, q2, h00, h01, h02, h11, h12, h22 = _rank_one(
                q0, q1, q2, h00, h01, h02, h11, h12, h22, mub * i_s, mub * i_s * i_s, t0, t1, t2)
        q0, q1, q2, h00, h01, h02, h11, h12, h22 = _rank_one(
            q0, q1, q2, h00, h01, h02, h11, h12, h22, gb, hb, b0, b1, b2)
        if 0 <= i0 < n:
            g[i0] += q0
            H0[i0] += h00
            if i0 + 1 < n:
                H1[i0] += h01
            if i0 + 2 < n:
                H2[i0] += h02
        if 0 <= i0 + 1 < n:
            g[i0 + 1] += q1
            H0[i0 + 1] += h11
            if i0 + 2 < n:
                H1[i0 + 1] += h12
        if 0 <= i0 + 2 < n:
            g[i0 + 2] += q2
            H0[i0 + 2] += h22
    if not _coefficient_rows(x, mu, g, H0):
        return np.inf
    return T


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def _coefficient_rows(x, mu, g, H0):
    """The rows x_i > 0 (every B-spline coefficient of b positive, so b > 0 on the
    whole of (0, 1) by the convex hull, :mod:`.profile`) into the gradient and the
    diagonal of the Hessian; False if one is not met.  Without them b can dip to 0
    between the points of an interval where every row is slack (b ~ 0 makes the jerk
    rows loose, and the time proxy only sees rho = 0, 1/2, 1): a dip below 0 makes the
    timing law infinite, a dip onto a point makes the iterate leave the rows."""
    for i in range(x.size):
        xi = x[i]
        if not xi > 0.0:
            return False
        ix = 1.0 / xi
        g[i] -= mu * ix
        H0[i] += mu * ix * ix
    return True


@njit(cache=True, nogil=True, error_model="numpy", fastmath=_FAST)
def line_rows(x, dx, base, B, L, Jl, A, Al, U, T_, Ut, s0, de, c, dc, roff, store):
    """Along dx from x, with every jerk row linearised at x: the slack s0[r] and its
    rate de[r] of every row (slack(alpha) = s0 - alpha de; written only if
    ``store``; point p's rows are roff[p] .. roff[p + 1] - 1, the coefficient rows
    x_i > 0 follow from roff[P]), b_p = c[p] and its
    rate dc[p] at every point; returns the number of rows and alpha_max, the first
    alpha at which a slack or a b_p reaches zero."""
    n = x.size
    amax = np.inf
    K = L.shape[1]
    r = 0
    for p in range(base.size):
        roff[p] = r
        i0 = base[p]
        x0 = x[i0] if 0 <= i0 < n else 0.0
        x1 = x[i0 + 1] if 0 <= i0 + 1 < n else 0.0
        x2 = x[i0 + 2] if 0 <= i0 + 2 < n else 0.0
        d0 = dx[i0] if 0 <= i0 < n else 0.0
        d1 = dx[i0 + 1] if 0 <= i0 + 1 < n else 0.0
        d2 = dx[i0 + 2] if 0 <= i0 + 2 < n else 0.0
        cp = B[p, 0] * x0 + B[p, 1] * x1 + B[p, 2] * x2
        dcp = B[p, 0] * d0 + B[p, 1] * d1 + B[p, 2] * d2
        c[p] = cp
        dc[p] = dcp
        # alpha_max: a ratio s / e is divided out only where it beats the least so far
        if dcp < 0.0 and cp < -amax * dcp:
            amax = -cp / dcp
        ic = 1.0 / cp
        f = np.sqrt(ic)
        hc = 0.5 * dcp * ic
        for k in range(K):
            J = Jl[p, k]
            if J < np.inf:
                lv = L[p, k, 0] * x0 + L[p, k, 1] * x1 + L[p, k, 2] * x2
                dlv = L[p, k, 0] * d0 + L[p, k, 1] * d1 + L[p, k, 2] * d2
                rr = J * f
                tdc = rr * hc
                sp = rr - lv
                sm = rr + lv
                ep = dlv + tdc
                em = tdc - dlv
                if ep > 0.0 and sp < amax * ep:
                    amax = sp / ep
                if em > 0.0 and sm < amax * em:
                    amax = sm / em
                if store:
                    s0[r] = sp
                    de[r] = ep
                    s0[r + 1] = sm
                    de[r + 1] = em
                r += 2
            Ak = Al[p, k]
            if Ak < np.inf:
                lv = A[p, k, 0] * x0 + A[p, k, 1] * x1 + A[p, k, 2] * x2
                dlv = A[p, k, 0] * d0 + A[p, k, 1] * d1 + A[p, k, 2] * d2
                sp = Ak - lv
                sm = Ak + lv
                if dlv > 0.0 and sp < amax * dlv:
                    amax = sp / dlv
                elif dlv < 0.0 and sm < -amax * dlv:
                    amax = -sm / dlv
                if store:
                    s0[r] = sp
                    de[r] = dlv
                    s0[r + 1] = sm
                    de[r + 1] = -dlv
                r += 2
        if U[p] < np.inf:
            s = U[p] - cp
            if dcp > 0.0 and s < amax * dcp:
                amax = s / dcp
            if store:
                s0[r] = s
                de[r] = dcp
            r += 1
        if Ut[p] < np.inf:
            s = Ut[p] - (T_[p, 0] * x0 + T_[p, 1] * x1 + T_[p, 2] * x2)
            e = T_[p, 0] * d0 + T_[p, 1] * d1 + T_[p, 2] * d2
            if e > 0.0 and s < amax * e:
                amax = s / e
            if store:
                s0[r] = s
                de[r] = e
            r += 1
    roff[base.size] = r
    # the coefficient rows x_i > 0 (:func:`_coefficient_rows`)
    for i in range(n):
        if dx[i] < 0.0 and x[i] < -amax * dx[i]:
            amax = -x[i] / dx[i]
        if store:
            s0[r] = x[i]
            de[r] = -dx[i]
        r += 1
    return r, amax


@njit(cache=True, nogil=True, fastmath=True)
def _row_derivs(alpha, nr, s0, de):
    d1 = 0.0
    d2 = 0.0
    for q in range(nr):
        t = de[q] / (s0[q] - alpha * de[q])
        d1 += t
        d2 += t * t
    return d1, d2


@njit(cache=True, nogil=True, error_model="numpy")
def line_derivs(alpha, nr, s0, de, w, c, dc, mu):
    """phi'(alpha) and phi''(alpha) from the arrays of :func:`line_rows` (phi is
    convex along the line; every row has the barrier weight mu)."""
    d1 = 0.0
    d2 = 0.0
    for p in range(c.size):
        if w[p] > 0.0:
            ca = c[p] + alpha * dc[p]
            f = 1.0 / np.sqrt(ca)
            d1 -= 0.5 * w[p] * f / ca * dc[p]
            d2 += 0.75 * w[p] * f / (ca * ca) * dc[p] * dc[p]
    r1, r2 = _row_derivs(alpha, nr, s0, de)
    return d1 + mu * r1, d2 + mu * r2


@njit(cache=True, nogil=True, error_model="numpy")
def solve_penta(H0, H1, H2, rhs, out):
    """Solve H out = rhs for the symmetric positive definite pentadiagonal H
    (LDL^T, O(n)).  A pivot that is not positive is lifted to a small multiple of
    the diagonal (the barrier Hessian is positive definite in exact arithmetic)."""
    n = H0.size
    d = np.empty(n)
    a = np.empty(n)   # L[i, i-1]
    bb = np.empty(n)  # L[i, i-2]
    _penta(H0, H1, H2, rhs, out, d, a, bb)


@njit(cache=True, nogil=True, error_model="numpy")
def _penta(H0, H1, H2, rhs, out, d, a, bb):
    """:func:`solve_penta` with its work arrays given; ``out`` may be ``rhs``."""
    n = H0.size
    for i in range(n):
        bi = H2[i - 2] / d[i - 2] if i >= 2 else 0.0
        ai = 0.0
        if i >= 1:
            t = H1[i - 1]
            if i >= 2:
                t -= bi * d[i - 2] * a[i - 1]
            ai = t / d[i - 1]
        di = H0[i]
        if i >= 1:
            di -= ai * ai * d[i - 1]
        if i >= 2:
            di -= bi * bi * d[i - 2]
        floor = 1e-14 * abs(H0[i]) + 1e-300
        d[i] = di if di > floor else floor
        a[i] = ai
        bb[i] = bi
    # forward (unit lower), then diagonal and backward; z is kept in out
    for i in range(n):
        t = rhs[i]
        if i >= 1:
            t -= a[i] * out[i - 1]
        if i >= 2:
            t -= bb[i] * out[i - 2]
        out[i] = t
    for i in range(n - 1, -1, -1):
        t = out[i] / d[i]
        if i + 1 < n:
            t -= a[i + 1] * out[i + 1]
        if i + 2 < n:
            t -= bb[i + 2] * out[i + 2]
        out[i] = t


@njit(cache=True, nogil=True, error_model="numpy")
def _newton_direction(g, H0, H1, H2, dx, d, a, bb):
    """dx = -H^-1 g and the decrement -g.dx.  Near the end of a solve H can be
    positive definite in exact arithmetic but not in the LDL^T's rounding (rows with
    slacks ~1e-8 of their neighbours' put 1e15 between diagonal entries; measured on
    a blur_torus segment at mu = 6e-10: 82 pivots at the floor and the solve overflowed
    to NaN); then the step is taken with H + delta diag(H), delta = DAMPING_START
    grown by DAMPING_GROWTH until the direction is finite (a positive definite
    matrix: still a descent direction, the line search sizes it).  NaN if none is."""
    n = g.size
    delta = 0.0
    for _ in range(DAMPING_TRIES):
        if delta > 0.0:
            for i in range(n):
                H0[i] *= 1.0 + delta
        for i in range(n):
            dx[i] = -g[i]
        _penta(H0, H1, H2, dx, dx, d, a, bb)
        dec = 0.0
        for i in range(n):
            dec -= g[i] * dx[i]
        if np.isfinite(dec) and dec >= 0.0:
            return dec
        delta = DAMPING_START if delta == 0.0 else delta * DAMPING_GROWTH
    return np.nan


#: the damping of :func:`_newton_direction`: first delta, its growth, tries at most
DAMPING_START = 1e-10
DAMPING_GROWTH = 100.0
DAMPING_TRIES = 6


@njit(cache=True, nogil=True, error_model="numpy")
def _line_search(x, dx, base, B, w, L, Jl, A, Al, U, T_, Ut, mu, step_back, s0, de, c, dc, roff):
    """alpha in (0, 1]: the minimiser of phi along dx within step_back of the
    boundary (phi' is increasing: phi is convex along a line), by safeguarded Newton
    on phi'."""
    nr, amax = line_rows(x, dx, base, B, L, Jl, A, Al, U, T_, Ut, s0, de, c, dc, roff, True)
    hi = min(1.0, step_back * amax)
    d1, d2 = line_derivs(hi, nr, s0, de, w, c, dc, mu)
    if d1 <= 0.0:
        return hi
    lo = 0.0
    a = hi
    for _ in range(30):
        # Newton on phi' from the side where phi' > 0, bisection as the safeguard
        nxt = a - d1 / d2 if d2 > 0 else 0.5 * (lo + hi)
        if d1 > 0:
            hi = a
        else:
            lo = a
        a = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        d1, d2 = line_derivs(a, nr, s0, de, w, c, dc, mu)
        if abs(d1) * a <= 1e-3 * mu or hi - lo <= 1e-6 * hi:
            break
    return a if d1 <= 0 or lo == 0.0 else lo


@njit(cache=True, nogil=True, error_model="numpy")
def barrier_solve(x, base, B, w, L, Jl, A, Al, U, T_, Ut, m, mu0, gap, max_steps, centred, mu_factor,
                  step_back):
    """The path-following barrier method of :mod:`.interior_point`, every step in
    here (assemble, pentadiagonal solve, line search, barrier update, predictor);
    ``x`` (strictly feasible) is overwritten with the result.  ``mu0``: the initial
    barrier weight (absolute).  Returns (status, T, steps, mu): status 1 converged,
    0 step limit reached, -1 an iterate is not strictly feasible, -2 no Newton
    direction (:func:`_newton_direction`)."""
    n = x.size
    P = base.size
    g = np.empty(n)
    H0 = np.empty(n)
    H1 = np.empty(n)
    H2 = np.empty(n)
    dx = np.empty(n)
    pd = np.empty(n)
    pa = np.empty(n)
    pb = np.empty(n)
    s0 = np.empty(m)
    de = np.empty(m)
    c = np.empty(P)
    dc = np.empty(P)
    roff = np.empty(P + 1, dtype=np.int64)
    centre = np.empty(n)
    before = np.empty(n)
    have_centre = False
    mu = mu0
    steps = 0
    while steps < max_steps:
        T = assemble(x, base, B, w, L, Jl, A, Al, U, T_, Ut, mu, g, H0, H1, H2)
        if not T < np.inf:
            return -1, T, steps, mu
        dec = _newton_direction(g, H0, H1, H2, dx, pd, pa, pb)
        if not dec >= 0.0:
            return -2, T, steps, mu
        if dec / mu < centred:
            if mu * m <= gap * T:
                return 1, T, steps, mu
            if have_centre:
                before[:] = centre
            centre[:] = x
            if have_centre:
                # the next centre extrapolated from the last two, x(mu / f) - x(mu) ~
                # (x(mu) - x(f mu)) / f, cut back to step_back of the boundary
                for i in range(n):
                    dx[i] = (x[i] - before[i]) / mu_factor
                _, amax = line_rows(x, dx, base, B, L, Jl, A, Al, U, T_, Ut, s0, de, c, dc, roff, False)
                a = min(1.0, step_back * amax)
                for i in range(n):
                    x[i] += a * dx[i]
            have_centre = True
            mu /= mu_factor
            continue
        a = _line_search(x, dx, base, B, w, L, Jl, A, Al, U, T_, Ut, mu, step_back, s0, de, c, dc, roff)
        for i in range(n):
            x[i] += a * dx[i]
        steps += 1
    T = assemble(x, base, B, w, L, Jl, A, Al, U, T_, Ut, mu, g, H0, H1, H2)
    return 0, T, steps, mu


# --------------------------------------------------------------------- timing law
#: |z| below which S(z) and C(z) are summed as power series (:func:`_stumpff`)
SERIES_Z = 0.05


@njit(inline="always")
def _stumpff(z):
    """S(z) = sinh(sqrt z)/sqrt z, C(z) = (cosh(sqrt z) - 1)/z, Ch(z) = cosh(sqrt z)
    (their trigonometric continuations for z < 0, Taylor series S = sum z^n/(2n+1)!,
    C = sum z^n/(2n+2)! for |z| < SERIES_Z): the functions of the interior intervals'
    closed form, :mod:`.phase_timing`'s module docstring.  Not fastmath: the same
    operations, in the same order, as written."""
    if abs(z) < SERIES_Z:
        S = 1 + z / 6 * (1 + z / 20 * (1 + z / 42 * (1 + z / 72 * (1 + z / 110))))
        C = 0.5 * (1 + z / 12 * (1 + z / 30 * (1 + z / 56 * (1 + z / 90 * (1 + z / 132)))))
    elif z > 0:
        q = np.sqrt(z)
        S = np.sinh(q) / q
        C = (np.cosh(q) - 1) / z
    else:
        q = np.sqrt(-z)
        S = np.sin(q) / q
        C = (1 - np.cos(q)) / -z
    return S, C, 1 + z * C


@njit(inline="always")
def _interior(v0, a0, k, tau):
    """(w, v, a, s) at time tau into an interior interval from its start state (v0,
    a0) with k = b''/2: w = v0 tau S + a0 tau^2 C, v = v0 Ch + a0 tau S,
    a = a0 Ch + k v0 tau S, s = k v (:mod:`.phase_timing`'s module docstring)."""
    S, C, Ch = _stumpff(k * tau**2)
    v = v0 * Ch + a0 * tau * S
    return v0 * tau * S + a0 * tau**2 * C, v, a0 * Ch + k * v0 * tau * S, k * v


@njit(cache=True, nogil=True, error_model="numpy")
def interior_states(v0, a0, k, tau):
    """:func:`_interior` of every element of the 1-D arrays v0, a0, k, tau."""
    n = tau.size
    w = np.empty(n)
    v = np.empty(n)
    a = np.empty(n)
    s = np.empty(n)
    for j in range(n):
        w[j], v[j], a[j], s[j] = _interior(v0[j], a0[j], k[j], tau[j])
    return w, v, a, s


@njit(inline="always", error_model="numpy")
def _time_integral(b0, d0, k, bw, dw, w):
    """integral_0^w du / sqrt(b), b = b0 + d0 x + k x^2 > 0 on [0, w], in closed form
    (bw = b(w), dw = b'(w) = d0 + 2 k w); NaN or inf where b is not > 0 throughout or
    k = 0 (the caller falls back).  Forms without cancellation:

    * k > 0: ln(X(w) / X(0)) / sqrt(k) with X = 2 sqrt(k b) + b' (d ln X / dx =
      sqrt(k / b)); for b' < 0, X = q / (2 sqrt(k b) - b'), q = 4 k b - b'^2 (the same
      at every x), so a near-stop (X(0) ~ 0) is not lost to rounding;
    * k < 0: (theta(w) - theta(0)) / sqrt(-k) with theta = atan2(-b', 2 sqrt(-k b)).
    """
    if not w > 0:
        return 0.0
    r = np.sqrt(np.abs(k))
    if k > 0:
        p0 = 2.0 * np.sqrt(k * b0) + np.abs(d0)
        pw = 2.0 * np.sqrt(k * bw) + np.abs(dw)
        if d0 >= 0:  # both b' >= 0
            ratio = pw / p0
        elif dw < 0:  # both b' < 0
            ratio = p0 / pw
        else:  # b' changes sign
            ratio = pw * p0 / (4.0 * k * b0 - d0 * d0)
        return np.log(ratio) / r
    if k < 0:
        km = -k
        return (np.arctan2(-dw, 2.0 * np.sqrt(km * bw)) - np.arctan2(-d0, 2.0 * np.sqrt(km * b0))) / r
    return np.nan


@njit(cache=True, nogil=True, error_model="numpy")
def interval_times(b0, d0, k, v0, a0, w_target, iterations, unbracketed_iterations, settled_rtol, landing):
    """tau with w(tau) = w_target on interior intervals with start state (b0, d0 = b',
    v0 = sqrt(b0), a0 = d0 / 2) and k = b''/2, one element of the 1-D arrays each: the
    solve of :meth:`.phase_timing.PhaseTiming._interval_time` (see there), its
    constants given (``iterations``, ``unbracketed_iterations``, ``settled_rtol``,
    ``landing``).  Started from :func:`_time_integral`, polished by safeguarded Newton
    (rtsafe) on the closed form :func:`_interior`; inf for a time not found."""
    n = w_target.size
    out = np.empty(n)
    for j in range(n):
        W = w_target[j]
        B0 = b0[j]
        D0 = d0[j]
        K = k[j]
        bw = _most(B0 + D0 * W + K * W**2, 0.0)
        dw = D0 + 2.0 * K * W
        # least b on [0, W]: an end, or the vertex of the parabola inside
        wv = -D0 / (2.0 * K)
        bmin = _least(B0, bw)
        if K > 0 and wv > 0 and wv < W:
            bmin = _least(bmin, B0 - D0 * D0 / (4.0 * K))
        # an interval where b reaches 0 (one that starts and ends at rest, say) has no
        # bracket; one never crossed gets inf, which the planner refuses
        lo = 0.0
        bracketed = bmin > 0 and W > 0
        hi = W / np.sqrt(_most(bmin, 1e-300)) if bracketed else np.inf
        if K < 0:
            # b'' < 0: the closed form oscillates (period 2 pi / sqrt(-k)) and comes back
            # below W with v > 0 a period later; the crossing lies within half a period,
            # where every point past it has w > W or v <= 0
            hi = _least(hi, np.pi / np.sqrt(_most(-K, 1e-300)))
        linear = 2.0 * W / (np.sqrt(B0) + np.sqrt(bw))
        exact = _time_integral(B0, D0, K, bw, dw, W)
        if bracketed and np.isfinite(exact) and exact > lo and exact < hi:
            tau = exact
        elif bracketed:
            tau = _least(_most(linear, lo), hi)
        else:
            tau = linear
        if not W > 0:
            tau = 0.0
        done = not W > 0
        last = hi - lo  # length of the step before (rtsafe's dxold)
        for it in range(iterations):
            if it == unbracketed_iterations and not bracketed:
                done = True
            if done or not np.isfinite(tau):
                break
            w, v, _, _ = _interior(v0[j], a0[j], K, tau)
            f = w - W
            # before the first crossing v > 0; beyond it the closed form may turn
            # (v < 0) and come back below W: that is "beyond", not "before"
            if f < 0 and v > 0:
                lo = _most(lo, tau)
            else:
                hi = _least(hi, tau)
            step = f / _most(v, 1e-300)
            newton = tau - step
            inside = newton > lo and newton < hi
            # converged: the miss, or Newton's next correction, is below settled_rtol of
            # the interval (the closed form's own rounding can be a few ulps of W: a
            # tighter test would never settle and would bisect away from the root); the
            # last step is taken if it stays in the bracket
            settled = v > 0 and (np.abs(f) <= settled_rtol * W or np.abs(step) <= settled_rtol * tau)
            bis = bracketed and not settled and (not inside or np.abs(step) > 0.5 * last)
            if settled:
                new = newton if inside or not bracketed else tau
            else:
                new = 0.5 * (lo + hi) if bis else newton
            last = 0.5 * (hi - lo) if bis else np.abs(step)
            # also converged: a bracket collapsed to the rounding of its ends, or (no
            # bracket) a step at the rounding of tau
            done = (settled or (bracketed and hi - lo <= 4e-16 * hi)
                    or (not bracketed and np.abs(new - tau) <= 1e-15 * _most(tau, 1e-300)))
            tau = new
        # the time law must land on the node it was solved for (a miss is a jump of u)
        w, _, _, _ = _interior(v0[j], a0[j], K, tau)
        miss = bracketed and not (np.abs(w - W) <= landing * W)
        out[j] = tau if np.isfinite(tau) and not miss else np.inf
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def time_states(t, i, t_node, u_node, v_node, a_node, k, sigma0, sigma1):
    """(u, v, a, s) at times t (within [0, T], T = t_node[-1]), each in its interval i
    (0 .. n - 1 of the n = t_node.size - 1): the start piece u = sigma0 t^3 / 6 from
    rest, the interior closed form (:func:`_interior`) from the interval's start node,
    the end piece mirrored (:mod:`.phase_timing`'s module docstring); u clipped to
    [0, 1] (u(T) = 1 exactly)."""
    n = t_node.size - 1
    T = t_node[n]
    m = t.size
    u = np.empty(m)
    v = np.empty(m)
    a = np.empty(m)
    s = np.empty(m)
    for j in range(m):
        p = i[j]
        if p == 0:
            x = t[j]
            uj, v[j], a[j], s[j] = sigma0 * x**3.0 / 6, sigma0 * x**2 / 2, sigma0 * x, sigma0
        elif p == n - 1:
            x = T - t[j]
            uj, v[j], a[j], s[j] = 1.0 - sigma1 * x**3.0 / 6, sigma1 * x**2 / 2, -sigma1 * x, sigma1
        else:
            w, v[j], a[j], s[j] = _interior(v_node[p], a_node[p], k[p], t[j] - t_node[p])
            uj = u_node[p] + w
        if uj < 0.0:
            uj = 0.0
        elif uj > 1.0:
            uj = 1.0
        u[j] = uj
    return u, v, a, s


@njit(cache=True, nogil=True, error_model="numpy")
def _gather(x, i0, out):
    n = x.size
    for q in range(3):
        j = i0 + q
        out[q] = x[j] if 0 <= j < n else 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def point_scale(x, base, B, L, Jl, A, Al, U, T_, Ut):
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
        if Ut[p] < np.inf:
            tv = T_[p, 0] * xl[0] + T_[p, 1] * xl[1] + T_[p, 2] * xl[2]
            if tv > 0.0:
                lam = min(lam, Ut[p] / tv)
        out[p] = lam
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def touching_min(base, B, lam, n):
    """Per unknown i < n, the least lam[p] over the points p whose coefficient on it
    is not zero (B[p, q] != 0 for i = base[p] + q); 1 where none is below 1
    (:func:`.warm_start.warm_start`)."""
    out = np.ones(n)
    for p in range(base.size):
        for q in range(3):
            i = base[p] + q
            if 0 <= i < n and B[p, q] != 0.0 and lam[p] < out[i]:
                out[i] = lam[p]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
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


@njit(cache=True, nogil=True, error_model="numpy")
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


@njit(cache=True, nogil=True, error_model="numpy")
def jerk_envelope(t, v, J, A):
    """Speeds at most ``v`` (path speeds at the times ``t``, both ends at rest) that
    leave every dip, forward in time and backward, no faster than an S-curve from
    a = 0: a forward pass, and the same backward, carry a speed and an acceleration
    a >= 0 from node to node,

        a' = min(A_i, a + J_i dt),   v' = v + (a + a') dt / 2

    (exact for jerk J up to acceleration A, then A: the S-curve's speed gain), and
    take the profile's speed wherever it is lower, with the acceleration it rose by
    there (at most the jerk-limited one; 0 where it falls).  The least of the two
    passes: where they meet, at a crest, the acceleration reverses at once (the
    warm start's local scaling takes the jerk there).  J, A: the jerk and
    acceleration along the path at each node."""
    N = v.size
    out = v.copy()
    run = np.empty(N)
    for forward in (True, False):
        run[:] = v
        a = 0.0
        for q in range(1, N):
            i = q if forward else N - 1 - q
            prev = i - 1 if forward else i + 1
            dt = abs(t[i] - t[prev])
            a1 = min(A[i], a + J[i] * dt)
            gain = run[prev] + 0.5 * (a + a1) * dt
            if gain < v[i]:
                run[i] = gain
                a = a1
            else:
                a = min(a1, max(0.0, (v[i] - run[prev]) / dt)) if dt > 0.0 else 0.0
        for i in range(N):
            if run[i] < out[i]:
                out[i] = run[i]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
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


# -- the boxes on b (:mod:`.rows`) ----------------------------------------------------
@njit(inline="always")
def _least(a, b):
    """min(a, b), NaN if either is NaN (as np.minimum)."""
    if a != a or b != b:
        return np.nan
    return b if b < a else a


@njit(inline="always")
def _most(a, b):
    """max(a, b), NaN if either is NaN (as np.maximum)."""
    if a != a or b != b:
        return np.nan
    return b if b > a else a


@njit(cache=True, nogil=True, error_model="numpy")
def _box_at(r1, r2, i, feed, V, chord8, Ts2):
    """:func:`.rows.box_b` at point i with feed ``feed``: min over the axes of
    (V_k / |r_k'|)^2, F^2 / |r'|^2 and, if ``chord8`` (8 eps) is finite,
    8 eps / (Ts^2 kappa |r'|^2); inf where none binds (also where numpy's would be NaN)."""
    out = np.inf
    for k in range(3):
        a = abs(r1[i, k])
        if a > 0:
            q = V[k] / a
            out = _least(out, q * q)
    speed2 = r1[i, 0] ** 2 + r1[i, 1] ** 2 + r1[i, 2] ** 2
    out = _least(out, feed * feed / speed2 if speed2 > 0 else np.inf)
    if chord8 < np.inf:
        cx = r1[i, 1] * r2[i, 2] - r1[i, 2] * r2[i, 1]
        cy = r1[i, 2] * r2[i, 0] - r1[i, 0] * r2[i, 2]
        cz = r1[i, 0] * r2[i, 1] - r1[i, 1] * r2[i, 0]
        kappa = np.sqrt(cx * cx + cy * cy + cz * cz) / speed2 ** 1.5
        out = _least(out, chord8 / (Ts2 * kappa * speed2) if kappa > 0 else np.inf)
    return np.inf if out != out else out


@njit(cache=True, nogil=True, error_model="numpy")
def boxes(r1, r2, feed, V, chord8, Ts2):
    """:func:`_box_at` at every point (``feed`` per point)."""
    n = r1.shape[0]
    out = np.empty(n)
    for i in range(n):
        out[i] = _box_at(r1, r2, i, feed[i], V, chord8, Ts2)
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def box_rows(r1, r2, m1, m2, inside, feed, V, chord8, Ts2):
    """:func:`.rows._box_rows` in one pass: the box at each point, and the least of the
    boxes at the point, at its stretch's middle (derivatives ``m1``, ``m2``) and at the
    next point (where ``inside``; the point itself where not), each with the point's feed."""
    n = r1.shape[0]
    at = np.empty(n)
    ahead = np.empty(n)
    for i in range(n):
        a = _box_at(r1, r2, i, feed[i], V, chord8, Ts2)
        m = _box_at(m1, m2, i, feed[i], V, chord8, Ts2)
        e = _box_at(r1, r2, i + 1 if inside[i] and i + 1 < n else i, feed[i], V, chord8, Ts2)
        at[i] = a
        ahead[i] = min(a, m, e)
    return at, ahead


# -- the dense check (:mod:`.dense_check`) ------------------------------------------
@njit(cache=True, nogil=True, error_model="numpy")
def _path_jet(coeffs, breaks, piece, u, r1, r2, r3):
    """r', r'', r''' at u on polynomial ``piece`` (ascending powers of u - breaks[piece])."""
    w = u - breaks[piece]
    deg = coeffs.shape[1] - 1
    for k in range(3):
        d1 = 0.0
        d2 = 0.0
        d3 = 0.0
        for p in range(deg, 0, -1):
            c = coeffs[piece, p, k]
            d1 = d1 * w + p * c
            if p >= 2:
                d2 = d2 * w + p * (p - 1) * c
            if p >= 3:
                d3 = d3 * w + p * (p - 1) * (p - 2) * c
        r1[k] = d1
        r2[k] = d2
        r3[k] = d3


@njit(cache=True, nogil=True, error_model="numpy")
def span_taylor(t, c, k, spans):
    """``planner.path._span_taylor(t, c, k, spans)`` bit for bit (its derivative control
    points and de Boor's recursion, the same operations in the same order; the
    recursion's simultaneous update done high index first), in one compiled pass: the
    numpy form costs 0.2-0.3 ms a call whatever the size, and the fit converts its curve
    every round (flowsnake.ngc: thousands of curves of a few spans)."""
    S = spans.size
    A = c.shape[1]
    out = np.empty((S, k + 1, A))
    d = np.empty((k + 1, A))
    e = np.empty((k + 1, A))
    for q in range(S):
        i = spans[q]
        x = t[i]
        for m in range(k + 1):
            for a in range(A):
                d[m, a] = c[i - k + m, a]
        fact = 1.0
        for p in range(k + 1):
            if p:
                fact *= p
                for m in range(k + 1 - p):
                    j = i - k + p + m
                    dt = t[j + k - p + 1] - t[j]
                    for a in range(A):
                        d[m, a] = (k - p + 1) * (d[m + 1, a] - d[m, a]) / dt
            deg = k - p
            for m in range(deg + 1):
                for a in range(A):
                    e[m, a] = d[m, a]
            for r in range(1, deg + 1):
                for m in range(deg, r - 1, -1):
                    jj = i - deg + m
                    alpha = (x - t[jj]) / (t[jj + deg + 1 - r] - t[jj])
                    for a in range(A):
                        e[m, a] = (1.0 - alpha) * e[m - 1, a] + alpha * e[m, a]
            for a in range(A):
                out[q, p, a] = e[deg, a] / fact
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def path_points(coeffs, breaks, u):
    """r(u) at every u: ``PiecewisePolyPath.__call__(u)`` bit for bit (its piece,
    searchsorted(breaks, u, 'right') - 1 clipped to the pieces, found from the previous
    point's first; the same Horner sum in the same order), in one pass instead of a
    gather of the coefficients and a sweep per power (the self-check samples 524,000
    points of the 100,000-block program)."""
    n = u.size
    m = coeffs.shape[0]
    deg = coeffs.shape[1] - 1
    out = np.empty((n, 3))
    i = 0
    for j in range(n):
        x = u[j]
        if not (breaks[i] <= x and (i == m - 1 or x < breaks[i + 1])):
            # the last break <= x (side "right"; 0 below the first), at most m - 1
            lo = 0
            hi = m + 1
            while hi - lo > 1:
                mid = (lo + hi) >> 1
                if breaks[mid] <= x:
                    lo = mid
                else:
                    hi = mid
            i = min(lo, m - 1)
        w = x - breaks[i]
        for k in range(3):
            v = coeffs[i, deg, k]
            for p in range(deg - 1, -1, -1):
                v = v * w + coeffs[i, p, k]
            out[j, k] = v
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def path_jets(coeffs, breaks, piece, u):
    """r', r'', r''' at every u (each on its polynomial ``piece``): shape (3, n, 3), the
    values of ``PiecewisePolyPath.__call__(u, nu, piece=piece)`` for nu = 1, 2, 3 bit
    for bit (the same Horner sums in the same order), in one pass instead of three
    sweeps of gathers over the coefficients of the pieces."""
    n = u.size
    out = np.empty((3, n, 3))
    r1 = np.empty(3)
    r2 = np.empty(3)
    r3 = np.empty(3)
    for i in range(n):
        _path_jet(coeffs, breaks, piece[i], u[i], r1, r2, r3)
        for k in range(3):
            out[0, i, k] = r1[k]
            out[1, i, k] = r2[k]
            out[2, i, k] = r3[k]
    return out


@njit(cache=True, nogil=True, error_model="numpy")
def _ratios_at(coeffs, breaks, piece, i, N, u, ui, bi, di, ki, K0, K1, s0, s1, iJ, iA, iV, iF, eps, Ts, out,
               r1, r2, r3):
    """Worst |quantity| / limit of each kind (jerk, acceleration, velocity, feed,
    chord) at u in interval i, into out[0:5] (r1, r2, r3: work arrays of 3); the
    state from the u-domain b-form of :class:`.phase_timing.PhaseTiming`.  ``iJ``,
    ``iA``, ``iV``, ``iF``: the reciprocals of the limits and of the interval's feed (0
    where there is none): products instead of ten divisions a sample (the coarse
    samples 27 % faster; the ratios change by at most an ulp)."""
    _path_jet(coeffs, breaks, piece, u, r1, r2, r3)
    if i == 0:
        x = max(u, 0.0)
        b = K0 * x ** (4.0 / 3.0)
        db = (4.0 / 3.0) * K0 * np.cbrt(x)
        s = s0
    elif i == N - 1:
        x = max(1.0 - u, 0.0)
        b = K1 * x ** (4.0 / 3.0)
        db = -(4.0 / 3.0) * K1 * np.cbrt(x)
        s = s1
    else:
        w = u - ui
        b = bi + di * w + ki * w * w
        db = di + 2.0 * ki * w
        s = np.nan
    if b < 0.0:
        for q in range(5):
            out[q] = np.inf
        return
    v = np.sqrt(b)
    a = 0.5 * db
    if i != 0 and i != N - 1:
        s = v * ki  # s = sqrt(b) b'' / 2, b'' = 2 k
    jr = 0.0
    ar = 0.0
    vr = 0.0
    sp2 = 0.0
    for k in range(3):
        jr = max(jr, abs(r3[k] * v**3 + 3.0 * r2[k] * v * a + r1[k] * s) * iJ[k])
        ar = max(ar, abs(r2[k] * v * v + r1[k] * a) * iA[k])
        vr = max(vr, abs(r1[k] * v) * iV[k])
        sp2 += r1[k] * r1[k]
    out[0] = jr
    out[1] = ar
    out[2] = vr
    out[3] = np.sqrt(sp2) * v * iF
    if eps < np.inf and sp2 > 0.0:
        cx = r1[1] * r2[2] - r1[2] * r2[1]
        cy = r1[2] * r2[0] - r1[0] * r2[2]
        cz = r1[0] * r2[1] - r1[1] * r2[0]
        kappa = np.sqrt(cx * cx + cy * cy + cz * cz) / sp2**1.5
        out[4] = sp2 * b * Ts * Ts * kappa / 8.0 / eps
    else:
        out[4] = 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def dense_ratios(coeffs, breaks, pieces, ivs, u, b, d, k, K0, K1, s0, s1, iJ, iA, iV, iF, eps, Ts,
                 points, zoom_from, zooms):
    """Per interval in ``ivs``, the worst ratio of each kind (shape (len(ivs), 5)) over
    ``points`` even samples, then around every local maximum of a kind's samples
    that reaches ``zoom_from``, ``zooms`` times over 9 samples (each time 4x closer)
    around the best of the previous ones.  (Zooming around the worst sample alone
    missed a peak 3e-5 above the limit between two samples that were both at the
    rows' 1 - 2e-4, because another sample of the interval was 1e-7 higher.)

    Three of each zoom's 9 samples, its centre and the two at +-step, are samples of
    the level before (the coarse samples m - 1, m, m + 1; then the best one of the
    previous 9 and its neighbours): their values are taken from there, not computed
    again (a third of the zooms' work).  With 17 points every rho is a dyadic fraction,
    so they are the same points to the bit; the coarse sample at rho = 1, taken at the
    next node itself, is not reused."""
    N = u.size - 1
    out = np.zeros((ivs.size, 5))
    tmp = np.empty(5)
    r1 = np.empty(3)
    r2 = np.empty(3)
    r3 = np.empty(3)
    coarse = np.empty((points, 5))
    vals = np.empty(9)
    rhos = np.empty(9)
    for q in range(ivs.size):
        i = ivs[q]
        h = u[i + 1] - u[i]
        for m in range(points):
            rho = m / (points - 1)
            uu = u[i + 1] if m == points - 1 else u[i] + rho * h
            _ratios_at(coeffs, breaks, pieces[i], i, N, uu, u[i], b[i], d[i], k[i], K0, K1, s0, s1,
                       iJ, iA, iV, iF[i], eps, Ts, tmp, r1, r2, r3)
            for c in range(5):
                coarse[m, c] = tmp[c]
                out[q, c] = max(out[q, c], tmp[c])
        for c in range(5):
            if out[q, c] < zoom_from:
                continue
            for m in range(points):
                v = coarse[m, c]
                if v < zoom_from or (m > 0 and coarse[m - 1, c] > v) or (m < points - 1 and coarse[m + 1, c] > v):
                    continue
                step = 1.0 / (points - 1)
                centre = m / (points - 1)
                # the known values at centre - step, centre, centre + step (NaN: compute),
                # and where they were taken (a sample clamped to rho = 0 or 1 is not the
                # one the next level needs beside it)
                known_l = coarse[m - 1, c] if m >= 1 else np.nan
                known_c = v if m < points - 1 else np.nan
                known_r = coarse[m + 1, c] if m + 1 < points - 1 else np.nan
                rho_l = (m - 1) / (points - 1)
                rho_r = (m + 1) / (points - 1)
                for z in range(zooms):
                    best = -1.0
                    bc = centre
                    bi = 4
                    for mm in range(9):
                        rho = min(max(centre + step * (mm - 4) / 4.0, 0.0), 1.0)
                        rhos[mm] = rho
                        if mm == 0 and known_l == known_l and rho == rho_l:
                            val = known_l
                        elif mm == 4 and known_c == known_c:
                            val = known_c
                        elif mm == 8 and known_r == known_r and rho == rho_r:
                            val = known_r
                        else:
                            _ratios_at(coeffs, breaks, pieces[i], i, N, u[i] + rho * h, u[i], b[i], d[i], k[i],
                                       K0, K1, s0, s1, iJ, iA, iV, iF[i], eps, Ts, tmp, r1, r2, r3)
                            for cc in range(5):
                                out[q, cc] = max(out[q, cc], tmp[cc])
                            val = tmp[c]
                        vals[mm] = val
                        if val > best:
                            best = val
                            bc = rho
                            bi = mm
                    # the next level's centre is sample bi of this one, its +-step the
                    # samples beside it
                    known_c = vals[bi]
                    known_l = vals[bi - 1] if bi >= 1 else np.nan
                    known_r = vals[bi + 1] if bi <= 7 else np.nan
                    rho_l = rhos[bi - 1] if bi >= 1 else np.nan
                    rho_r = rhos[bi + 1] if bi <= 7 else np.nan
                    centre = bc
                    step /= 4.0
    return out


# -- the refinement indicator (:mod:`.refinement`) ----------------------------------
@njit(cache=True, nogil=True, error_model="numpy")
def utilisation(coeffs, breaks, pieces, u, b, d, k, K0, K1, s0, s1, iJ, iA, iV, iF, eps, Ts, points, power, out):
    """Per interval i, out[i] = (largest, mean) over ``points`` even samples of the
    utilisation of the point: the largest over the kinds c of ratio_c^(1 / power_c),
    at most 1 (1: some limit is active there; scaling b by 1 / utilisation would make
    one active)."""
    N = u.size - 1
    tmp = np.empty(5)
    r1 = np.empty(3)
    r2 = np.empty(3)
    r3 = np.empty(3)
    for i in range(N):
        h = u[i + 1] - u[i]
        top = 0.0
        tot = 0.0
        for m in range(points):
            rho = m / (points - 1)
            uu = u[i + 1] if m == points - 1 else u[i] + rho * h
            _ratios_at(coeffs, breaks, pieces[i], i, N, uu, u[i], b[i], d[i], k[i], K0, K1, s0, s1,
                       iJ, iA, iV, iF[i], eps, Ts, tmp, r1, r2, r3)
            v = 0.0
            for c in range(5):
                if tmp[c] > 0.0:
                    v = max(v, tmp[c] ** (1.0 / power[c]))
            v = min(v, 1.0)
            top = max(top, v)
            tot += v
        out[i, 0] = top
        out[i, 1] = tot / points
