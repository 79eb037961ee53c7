"""The scalar per-node loop of the discrete greedy pass on b(u) = v^2 (plain floats).

State at node i: (b_i, d_i = b'(u_i)); the unknown of interval i is its constant
c_i = b'' (:mod:`jerkpost.planner.robust.phase_timing`), so that

    d_{i+1} = d_i + c_i h_i,     b_{i+1} = b_i + h_i d_i + c_i h_i^2 / 2.

Every row of :mod:`jerkpost.planner.robust.constraints` is, at fixed (b_i, d_i), a bound on c_i
(:func:`_interval`):

* axis jerk  sqrt(b) (r3 b + 1.5 r2 b' + 0.5 r1 b'')  at node i (exact), at the
  interval's middle and at node i+1 (sqrt(b) there taken at a linearisation point
  c_lin, moved to the fixed point in up to three evaluations; b there grows with c,
  so the rows hold exactly or conservatively for every c <= c_lin, and only those
  c are admitted);
* axis acceleration  r2 b + r1 b' / 2  at node i+1;
* b <= its ceiling (velocity, feed, chord error) at node i+1 and at 1/4, 1/2, 3/4 of
  the interval, and b_{i+2} <= ceiling with c_{i+1} = 0 (one interval of look-ahead:
  no overshoot when riding a ceiling);
* b_{i+1} >= FLOOR b_i, and no valley inside the interval below FLOOR b_i.

So the admissible c form an interval [c_lo, c_hi].  The pass takes
c = c_lo + theta_i (c_hi - c_lo) with theta_i = 1 (the greedy, largest admissible step:
Dong and Stori 2007, the discrete counterpart of the paper's greedy rule) until a block
(an empty interval at node i) lowers it.  Backtracking (the discrete latest switch):

* too fast at node i (the usual case): bisect theta of the latest upstream node that
  can still brake more (bracket [tlo, thi] per node, width BISECT_TOL); a node
  whose bracket is exhausted brakes fully (theta = 0, the J- arc) and the bisection
  moves one node further back;
* over-braked (falling, braking just upstream, and a larger d_i would shrink the
  gap): bisect the latest braking node's theta upwards (the second switch, J- to J+);
* nothing upstream can brake: the start state b_1 is lowered by 10 %.

The constraints are homogeneous (b, d, c -> lam b, lam d, lam c scales the jerk by
lam^1.5 and the acceleration by lam), so a lower state is never less feasible.

The forward pass joins the backward profile (B, D) -- the same pass run on the
reversed path from rest at u = 1 -- by an exact two-interval landing on lam (B, D),
lam <= 1 the largest feasible one tried (lam B is feasible on the tail by
homogeneity), and copies it to the end.
"""

from __future__ import annotations

import math

#: landing factors tried, largest first
LAMBDAS = (1.0, 0.999, 0.995, 0.98, 0.95, 0.9, 0.8, 0.65, 0.5, 0.3)

#: b may fall by at most this factor over one interval (a sharper fall is a block)
FLOOR = 0.05
#: steps per node (plus STEP_BASE) before a pass gives up (raises Blocked)
STEP_BUDGET = 20
STEP_BASE = 50_000
#: ... or after this many steps without reaching a node further than before (a stall:
#: the backtracking circles around one bottleneck)
STALL_STEPS = 20_000
#: bracket width at which the bisection on one node's braking amount stops
BISECT_TOL = 1.0 / 64


class Blocked(RuntimeError):
    """The pass did not finish within its step budget.  ``low`` .. ``furthest``: the
    nodes (in the pass's own frame) it went back and forth over since it last got
    further: where it is stuck."""

    def __init__(self, message, low=None, furthest=None):
        super().__init__(message)
        self.low = low
        self.furthest = furthest


def _clip(p, q, lim, lo, hi):
    """[lo, hi] narrowed to the c with |p c + q| <= lim (one row of an interval's
    bounds on c); None if no c meets it (p = 0 and |q| > lim)."""
    if p != 0.0:
        x1 = (-lim - q) / p
        x2 = (lim - q) / p
        if x1 > x2:
            x1, x2 = x2, x1
        return (x1 if x1 > lo else lo), (x2 if x2 < hi else hi)
    if abs(q) > lim:
        return None
    return lo, hi


def _interval(i, b, d, cprev, h, R, J, A, cap, capmid):
    """(c_lo, c_hi, hi_from_cap) of interval i from the state (b, d) at node i.

    R[i] holds the first, second and third derivative of r (3 axes each) at the
    interval's start, end and middle.  The sqrt(b) factor of the jerk rows at the
    middle and the end is linearised as described at :func:`_jerk_rows`' call."""
    if not b > 0.0:
        return 1.0, -1.0, False
    r = R[i]
    hh = h[i]
    h2 = 0.5 * hh * hh
    sb = math.sqrt(b)
    bl = b + hh * d          # b_{i+1} without the c term
    bm = b + 0.5 * hh * d    # b at the middle without the c term
    lo = -math.inf
    hi = math.inf
    for k in range(3):
        Jk = J[3 * i + k]
        p = 0.5 * r[k]
        q = r[6 + k] * b + 1.5 * r[3 + k] * d
        lim = Jk / sb
        w = _clip(p, q, lim, lo, hi)
        if w is None:
            return 1.0, -1.0, False
        lo, hi = w
        Ak = A[3 * i + k]
        if Ak != math.inf:
            # acceleration at node i+1
            p = r[12 + k] * h2 + 0.5 * r[9 + k] * hh
            q = r[12 + k] * bl + 0.5 * r[9 + k] * d
            w = _clip(p, q, Ak, lo, hi)
            if w is None:
                return 1.0, -1.0, False
            lo, hi = w
    capped = False
    x = (cap[i + 1] - bl) / h2
    if x < hi:
        hi = x; capped = True
    cq = capmid[i]
    x = (cq[1] - bm) / (0.25 * h2)
    if x < hi:
        hi = x; capped = True
    x = (cq[0] - b - 0.25 * hh * d) / (0.0625 * h2)
    if x < hi:
        hi = x; capped = True
    x = (cq[2] - b - 0.75 * hh * d) / (0.5625 * h2)
    if x < hi:
        hi = x; capped = True
    x = (FLOOR * b - bl) / h2
    if x > lo:
        lo = x
    if d < 0.0:
        # a valley inside the interval (at w = -d / c < h) must stay above FLOOR b:
        # c <= -d / h (b falls over the whole interval) or c >= d^2 / (2 (1 - FLOOR) b)
        g1 = -d / hh
        g2 = d * d / (2.0 * (1.0 - FLOOR) * b)
        if g1 < g2:
            if g1 < hi < g2:
                hi = g1
            if g1 < lo < g2:
                lo = g2
    if i + 2 < len(h) and lo <= hi:
        # look one interval ahead: with c = 0 on interval i+1 (no braking there)
        # must keep b_{i+2} under its cap (no overshoot when riding a cap)
        h1 = h[i + 1]
        x = (cap[i + 2] - bl - h1 * d) / (h2 + h1 * hh)
        if x < hi:
            hi = x if x >= lo else lo
            capped = True
    if lo > hi:
        return lo, hi, capped
    # jerk at the end and the middle, with sqrt(b) there taken at a linearisation
    # point c_lin.  b at the end and the middle grows with c, so rows taken at c_lin
    # hold (conservatively) for every c <= c_lin: only that part of the [lo2, hi2]
    # they give is kept.  hi2 = g(c_lin) falls as c_lin rises; c_lin goes to g's
    # fixed point: cprev, then g(cprev), then the fixed point of the secant of g
    c = cprev if lo <= cprev <= hi else hi
    best = None
    c_prev = g_prev = None
    for _ in range(3):
        w = _jerk_rows(i, c, b, d, bl, bm, sb, hh, h2, r, J, lo, hi)
        if w is None:
            break
        lo2, hi2 = w
        if lo2 > hi2:
            break
        top = hi2 if hi2 < c else c
        if lo2 <= top and (best is None or top > best[1]):
            best = (lo2, top)
        if abs(hi2 - c) <= 1e-9 * (abs(c) + 1e-300):
            break
        nxt = hi2
        if c_prev is not None and c != c_prev:
            slope = (hi2 - g_prev) / (c - c_prev)
            if slope < 1.0:
                nxt = c + (hi2 - c) / (1.0 - slope)
        c_prev, g_prev = c, hi2
        c = lo if nxt < lo else (hi if nxt > hi else nxt)
    if best is None:
        return 1.0, -1.0, capped
    return best[0], best[1], capped


def _jerk_rows(i, c, b, d, bl, bm, sb, hh, h2, r, J, lo, hi):
    """[lo, hi] narrowed by the axis jerk at the end and the middle of interval i,
    with sqrt(b) there taken at b'' = c (None: no c meets a row, or b there is not
    positive at c)."""
    be = bl + c * h2
    bme = bm + 0.25 * c * h2
    if not (be > 0.0 and bme > 0.0):
        return None
    sb1 = math.sqrt(be)
    sbm = math.sqrt(bme)
    for k in range(3):
        Jk = J[3 * i + k]
        # end: b = bl + c h^2/2, b' = d + c h
        p = r[15 + k] * h2 + 1.5 * r[12 + k] * hh + 0.5 * r[9 + k]
        q = r[15 + k] * bl + 1.5 * r[12 + k] * d
        w = _clip(p, q, Jk / sb1, lo, hi)
        if w is None:
            return None
        lo, hi = w
        # middle: b = bm + c h^2/8, b' = d + c h/2
        p = r[24 + k] * 0.25 * h2 + 0.75 * r[21 + k] * hh + 0.5 * r[18 + k]
        q = r[24 + k] * bm + 1.5 * r[21 + k] * d
        w = _clip(p, q, Jk / sbm, lo, hi)
        if w is None:
            return None
        lo, hi = w
    return lo, hi


def greedy_pass(h, R, J, A, cap, capmid, b1, target=None, max_steps=None, tail=0,
                stop_at_cap=False, bisect_tol=BISECT_TOL, resume=None, state_out=None, hits=None):
    """Nodes 0..N (N = len(h)) of b and d: rest at node 0 (interval 0 is the start
    piece, b_1 <= b1), greedy on intervals 1..N-2 with the backtracking of the
    module docstring.

    Without ``target`` the pass runs to node N-1 with no end condition (a backward
    profile, when the inputs are reversed), or with ``stop_at_cap`` only until b
    first reaches its ceiling (later nodes stay 0).  With ``target = (B, D)`` (node lists,
    B[N-1], D[N-1] consistent with the end piece) it lands on lam (B, D) and copies
    it; ``cap`` should then be <= B from node ``tail`` on, where landing is tried.
    ``state_out`` (a dict), if given, receives the pass's node lists as "state" and
    the node where it ended as "i".  ``resume = (state, i0)``: go on from node i0
    with the nodes before it as in ``state`` (of a pass that ended at or after i0,
    whose inputs were the same up to node i0 + 2: a retry with changes further on).
    ``hits`` (a list of N + 1 counts), if given, counts the blocks at each node.
    Returns (b, d, steps, blocks)."""
    N = len(h)
    if max_steps is None:
        max_steps = STEP_BUDGET * N + STEP_BASE
    if resume is None:
        b = [0.0] * (N + 1)
        d = [0.0] * (N + 1)
        cs = [0.0] * N
        theta = [1.0] * N
        tlo = [0.0] * N
        thi = [1.0] * N
        b1 = min(cap[1], b1)
        b[1] = b1
        d[1] = 4.0 * b1 / (3.0 * h[0])
        i = 1
    else:
        (b0, d0, cs0, th0, tl0, tu0, b1), i = resume
        # the nodes before i as they were (copies), the rest fresh (N may differ)
        b = b0[:i + 1] + [0.0] * (N - i)
        d = d0[:i + 1] + [0.0] * (N - i)
        cs = cs0[:i] + [0.0] * (N - i)
        theta = th0[:i] + [1.0] * (N - i)
        tlo = tl0[:i] + [0.0] * (N - i)
        thi = tu0[:i] + [1.0] * (N - i)
    steps = 0
    blocks = 0
    # the furthest node so far, the step it was reached at, the lowest node since
    reached, reached_at, low = i, 0, i
    try:
        while i < N - 1:
            steps += 1
            if steps > max_steps or steps - reached_at > STALL_STEPS:
                raise Blocked(f"discrete pass: no progress after {steps} steps (node {i} of {N}, "
                              f"furthest {reached})", low, reached)
            if i > reached:
                reached, reached_at, low = i, steps, i
            elif i < low:
                low = i
            bi, di = b[i], d[i]
            cprev = cs[i - 1] if i > 1 else 0.0
            lo, hi, capped = _interval(i, bi, di, cprev, h, R, J, A, cap, capmid)
            if target is not None and lo <= hi and (capped or i >= N - 3) and tail - 2 <= i <= N - 3:
                if _land(i, bi, di, lo, hi, h, R, J, A, cap, capmid, target, b, d, cs):
                    return b, d, steps, blocks
            if target is not None and i == N - 2:
                # last interior interval: c is fixed by the end piece,
                # d_{N-1} = -4 b_{N-1} / (3 h_{N-1})
                he = h[N - 1]; hh = h[i]
                c = -(di + 4.0 * (bi + hh * di) / (3.0 * he)) / (hh + 4.0 * hh * hh / (6.0 * he))
                if lo <= c <= hi:
                    cs[i] = c
                    d[i + 1] = di + c * hh
                    b[i + 1] = bi + hh * di + 0.5 * c * hh * hh
                    return b, d, steps, blocks
                lo, hi = 1.0, -1.0
            if lo <= hi:
                c = lo + theta[i] * (hi - lo)
                cs[i] = c
                hh = h[i]
                d[i + 1] = di + c * hh
                b[i + 1] = bi + hh * di + 0.5 * c * hh * hh
                i += 1
                if stop_at_cap and b[i] >= cap[i] * (1.0 - 1e-3):
                    # a backward profile is needed only up to where it meets the ceiling
                    return b, d, steps, blocks
                continue
            # blocked at node i.  Over-braked (falling, braking just upstream, a larger
            # d_i shrinks the gap) or too fast (otherwise)?
            blocks += 1
            if hits is not None:
                hits[i] += 1
            lower_side = False
            if i > 1 and di < 0.0 and theta[i - 1] < 1.0:
                eps = 1e-6 * (abs(di) + 1e-3 * abs(bi) / h[i] + 1e-300)
                l1, h1, _ = _interval(i, bi, di + eps, cs[i - 1] + eps / h[i - 1], h, R, J, A, cap, capmid)
                lower_side = (l1 - h1) < (lo - hi)
            j = -1
            if lower_side:
                # braked too hard: bisect the latest braking node's amount upwards
                j = i - 1
                while j >= 1 and theta[j] >= 1.0:
                    j -= 1
                if j >= 1 and thi[j] - theta[j] > bisect_tol:
                    tlo[j] = theta[j]
                    theta[j] = 0.5 * (tlo[j] + thi[j])
                    i = j
                    continue
                if j >= 1:
                    # no braking amount at j works: stop braking there, brake earlier
                    theta[j] = 1.0; tlo[j] = 0.0; thi[j] = 1.0
                else:
                    j = i
            else:
                j = i
            # too fast: bisect the latest node that can still brake more
            j -= 1
            while j >= 1 and theta[j] - tlo[j] <= bisect_tol:
                j -= 1
            if j < 1:
                # braking everywhere upstream is not enough: start slower, greedy again
                b1 *= 0.9
                b[1] = b1
                d[1] = 4.0 * b1 / (3.0 * h[0])
                for k in range(1, i + 1):
                    theta[k] = 1.0; tlo[k] = 0.0; thi[k] = 1.0
                i = 1
                continue
            thi[j] = theta[j]
            theta[j] = 0.5 * (tlo[j] + thi[j])
            if theta[j] - tlo[j] <= bisect_tol:
                theta[j] = tlo[j]
            i = j
        if target is None:
            return b, d, steps, blocks
        raise Blocked("discrete pass: reached the end without landing", max(1, tail - 2), N - 1)
    finally:
        if state_out is not None:
            # where the pass ended (stalled, landed or at the end) and its node lists
            state_out["state"] = (b, d, cs, theta, tlo, thi, b1)
            state_out["i"] = i


def _land(i, bi, di, lo0, hi0, h, R, J, A, cap, capmid, target, b, d, cs):
    """Two intervals i, i+1 onto lam (B, D) at node i+2 (largest feasible lam)."""
    B, D = target
    h0, h1 = h[i], h[i + 1]
    bB, dB = B[i + 2], D[i + 2]
    alpha = bB - 0.5 * dB * h1
    beta = bi + di * (h0 + 0.5 * h1)
    gamma = 0.5 * h0 * h0 + 0.5 * h0 * h1
    for lam in LAMBDAS:
        c0 = (lam * alpha - beta) / gamma
        if not (lo0 <= c0 <= hi0):
            continue
        b1 = bi + h0 * di + 0.5 * c0 * h0 * h0
        d1 = di + c0 * h0
        if b1 <= 0.0:
            continue
        c1 = (lam * dB - d1) / h1
        lo1, hi1, _ = _interval(i + 1, b1, d1, c0, h, R, J, A, cap, capmid)
        if lo1 <= c1 <= hi1 + 1e-9 * abs(hi1):
            cs[i] = c0; cs[i + 1] = c1
            b[i + 1], d[i + 1] = b1, d1
            n = len(b) - 1
            for j in range(i + 2, n):
                b[j] = lam * B[j]
                d[j] = lam * D[j]
            b[n] = d[n] = 0.0
            return True
    return False
