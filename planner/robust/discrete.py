"""The robust engine's fast path: a discrete greedy forward/backward pass on b = v^2.

On the grid of :mod:`jerkpost.planner.robust.grid`, with the PhaseTiming representation of
:mod:`jerkpost.planner.robust.phase_timing` (b piecewise quadratic, C1; constant-s start and end
pieces), the scalar loop of :mod:`jerkpost.planner.robust.discrete_pass` picks for each interval the
largest admissible b'' (greedy, as Dong and Stori 2007 / TOPP-RA reachability, with
the jerk rows exact at the interval's start node and, conservatively linearised in
sqrt(b), at its middle and end):

1. backward pass: the pass run on the reversed path from rest at u = 1, until it first
   reaches the static ceiling (velocity, feed, chord error): the final stop;
2. forward pass from rest at u = 0 with its own backtracking at every interior
   bottleneck, under the ceiling min(static, backward profile) on that final stop,
   where it lands exactly (two intervals, b and b' matched) on lam x the backward
   profile, lam <= 1, and follows it to rest at u = 1;
3. where the backtracking stalls or over-brakes into a dip, the same passes again
   under a ceiling lowered around that stretch only (:func:`local_ceiling`), and
   only as a last resort under a lowered ceiling everywhere (:func:`solve_discrete`).

This module prepares the per-interval arrays (path derivatives one-sided into each
interval at both of its ends, limits with the planning margin and the per-interval
tightening factors, upper bounds on b from velocity, feed and chord error) with numpy;
the loop itself is plain floats.  Cost: linear in the grid nodes plus a local cascade
at each bottleneck.  The result goes through the same dense verification, local
tightening and uniform scaling as the SLP (:mod:`jerkpost.planner.robust.engine`).
"""

from __future__ import annotations

import numpy as np

from .constraints import eval_on_piece, upper_bound_b
from .discrete_pass import Blocked, greedy_pass
from ..errors import PlanningError
from ..limits import AxisLimits, PathConstraints
from ..path import PiecewisePolyPath
from .phase_timing import PhaseTiming

#: bisection widths of the backtracking tried in turn (a coarser one gets through
#: some pinches where the finer one runs out of steps)
RETRY_BISECT_TOL = (1.0 / 64, 0.25)
#: if both fail: the ceiling is lowered to these fractions of the smooth static
#: ceiling (:func:`smooth_ceiling`) in turn, until the pass gets through
RETRY_CEILING = (0.85, 0.6, 0.3, 0.12, 0.04, 0.01, 1e-3)
#: how fast the smooth ceiling's path speed may rise and fall along the path, as
#: fractions of a jerk-limited (2.12 sqrt(J) per unit length in V^(3/2)) and an
#: acceleration-limited (2 A in V^2) start from rest: see :func:`smooth_ceiling`
CEILING_JERK = 1.0
CEILING_ACCEL = 0.5
#: plain passes that stall are retried with the ceiling lowered only around each
#: stall (:func:`_lower_around`), at most this many times, before the whole path is
#: put under a lowered ceiling
LOCAL_TRIES = 8
#: a node where a successful plain pass is below this fraction of the smooth static
#: ceiling is a dip: the pass is tried again with the ceiling lowered around it
DIP = 0.3
#: nodes added on both sides of a stalled stretch
STRETCH_PAD = 4
#: a re-run of the forward pass goes on from this many nodes before the first node
#: whose inputs changed (:func:`_resume_point`)
RESUME_BACK = 3
#: relative margin on the upper bounds of b (the quadratic may bulge between rows)
UPPER_MARGIN = 2e-4


def _node_arrays(path, limits, constraints, grid, factor, margin):
    """h, R (per interval: r', r'', r''' at both ends), J, A (per interval and axis),
    cap (per node), capmid (per interval), start and end bounds on b_1, b_{N-1}."""
    N = grid.size - 1
    h = np.diff(grid)
    umid = 0.5 * (grid[:-1] + grid[1:])
    piece = path.piece_index(umid)
    ua, ub = grid[:-1], grid[1:]
    ra = [eval_on_piece(path, ua, piece, nu) for nu in (1, 2, 3)]
    rb = [eval_on_piece(path, ub, piece, nu) for nu in (1, 2, 3)]
    rm = [eval_on_piece(path, umid, piece, nu) for nu in (1, 2, 3)]
    feed = constraints.feed_at(umid)
    f = factor
    J = (limits.jerk[None, :] * (1.0 - margin)) * f[:, None]
    A = (limits.acceleration[None, :] * (1.0 - margin)) * f[:, None]
    um = (1.0 - UPPER_MARGIN) * f**2
    up_a, _ = upper_bound_b(path, limits, constraints, ua, ra[0], ra[1], feed)
    up_b, _ = upper_bound_b(path, limits, constraints, ub, rb[0], rb[1], feed)
    up_m, _ = upper_bound_b(path, limits, constraints, umid, rm[0], rm[1], feed)
    # rows on b at rho = 1/4, 1/2, 3/4 of each interval (the bounds vary along it)
    ups = []
    for rho in (0.25, 0.75):
        uq = ua + rho * h
        rq = [eval_on_piece(path, uq, piece, nu) for nu in (1, 2)]
        ups.append(upper_bound_b(path, limits, constraints, uq, rq[0], rq[1], feed)[0])
    cap = np.full(N + 1, np.inf)
    cap[:-1] = np.minimum(cap[:-1], up_a * um)
    cap[1:] = np.minimum(cap[1:], up_b * um)
    capmid = np.stack([ups[0], up_m, ups[1]], axis=1) * um[:, None]
    # start piece: s = (2/9) K^(3/2), axis jerk r' s at u = 0; acceleration at node 1
    # with d_1 = 4 b_1 / (3 h_0)
    with np.errstate(divide="ignore"):
        r1s, r1e = np.abs(ra[0][0]), np.abs(rb[0][-1])
        Ks = np.min(np.where(r1s > 0, (4.5 * J[0] / r1s) ** (2 / 3), np.inf))
        Ke = np.min(np.where(r1e > 0, (4.5 * J[-1] / r1e) ** (2 / 3), np.inf))
        b1 = Ks * h[0] ** (4 / 3)
        bN = Ke * h[-1] ** (4 / 3)
        g1 = np.abs(rb[1][0] + rb[0][0] * 2 / (3 * h[0]))
        gN = np.abs(ra[1][-1] - ra[0][-1] * 2 / (3 * h[-1]))
        b1 = min(b1, float(np.min(np.where(g1 > 0, A[0] / g1, np.inf))))
        bN = min(bN, float(np.min(np.where(gN > 0, A[-1] / gN, np.inf))))
    # the start and end pieces themselves must stay under the upper bounds too
    b1 = min(b1, float(cap[1]), float(np.min(capmid[0])) * 2 ** (4 / 3))
    bN = min(bN, float(cap[N - 1]), float(np.min(capmid[-1])) * 2 ** (4 / 3))
    return h, ra, rb, rm, J, A, cap, capmid, float(b1), float(bN)


def smooth_ceiling(h, ra, rb, J, A, cap, b1, bN):
    """A ceiling on b at the nodes that a jerk-limited motion can follow.

    The static bounds at each node (b' = b'' = 0 in the rows of
    :mod:`jerkpost.planner.robust.constraints`: jerk |r3| b^(3/2) <= J, acceleration |r2| b <= A,
    with r2, r3 the second and third derivatives of the path, one-sided from both
    sides, and the upper bounds on b), then limited in how fast the path speed V
    may rise away from any node (:func:`_sweep`).  A low enough multiple of it is
    followed by the greedy pass without a block: at the scale lam the jerk of
    (b, b', b'') scales by lam^1.5 and the acceleration by lam (homogeneity)."""
    N = h.size
    stat = np.full(N + 1, np.inf)
    with np.errstate(divide="ignore"):
        for r, at in ((ra, slice(0, N)), (rb, slice(1, N + 1))):
            r2, r3 = np.abs(r[1]), np.abs(r[2])
            jb = np.min(np.where(r3 > 0, (J / np.maximum(r3, 1e-300)) ** (2 / 3), np.inf), axis=1)
            ab = np.min(np.where(r2 > 0, A / np.maximum(r2, 1e-300), np.inf), axis=1)
            stat[at] = np.minimum(stat[at], np.minimum(jb, ab))
    stat = np.minimum(stat, cap)
    stat[1] = min(stat[1], b1)
    stat[N - 1] = min(stat[N - 1], bN)
    return _sweep(h, ra, rb, J, A, stat)


def local_ceiling(h, ra, rb, J, A, ceiling, level):
    """``level`` x ``ceiling`` at the nodes where ``level`` is finite (the stretches
    where the pass stalled), rising away from them as fast as :func:`_sweep` allows:
    a ceiling that lowers the speed only around those stretches."""
    fin = np.isfinite(level)
    top = np.full(level.size, np.inf)
    top[fin] = level[fin] * ceiling[fin]
    return _sweep(h, ra, rb, J, A, top)


def _sweep(h, ra, rb, J, A, top):
    """The largest b <= ``top`` at the nodes whose path speed V rises and falls along
    the path length s no faster than

        V^(3/2) <= V_j^(3/2) + CEILING_JERK sqrt(J_min) |s - s_j|
        V^2     <= V_j^2     + CEILING_ACCEL 2 A_min |s - s_j|

    (from rest under a constant path jerk J, V = J t^2/2 and s = J t^3/6 give
    V^(3/2) = (3/sqrt(2)) sqrt(J) s = 2.12 sqrt(J) s; under a constant acceleration
    V^2 = 2 A s: so the ceiling rises and falls at about half of what the slowest
    axis could do alone).  Nodes 0 and N (rest) are 0."""
    N = h.size
    speed = np.empty(N + 1)
    speed[:N] = np.linalg.norm(ra[0], axis=1)
    speed[N] = np.linalg.norm(rb[0][-1])
    s = np.concatenate([[0.0], np.cumsum(0.5 * h * (speed[:-1] + np.linalg.norm(rb[0], axis=1)))])
    inner = slice(1, N)
    V = speed[inner] * np.sqrt(np.minimum(top[inner], 1e300))
    out = np.zeros(N + 1)
    # the slopes from the untightened limits (the largest over the intervals), so
    # that tightening a few intervals changes the ceiling only near them
    Jm = float(np.min(np.max(J, axis=0)))
    Am = float(np.min(np.max(A, axis=0)))
    for power, k in ((1.5, CEILING_JERK * np.sqrt(Jm)), (2.0, CEILING_ACCEL * 2.0 * Am)):
        if not np.isfinite(k):
            continue
        with np.errstate(over="ignore"):
            W = (V ** power).tolist()
        ds = np.diff(s[inner]).tolist()
        # running minimum of W_j + k |s_i - s_j|: forward, then backward
        for i in range(1, len(W)):
            W[i] = min(W[i], W[i - 1] + k * ds[i - 1])
        for i in range(len(W) - 2, -1, -1):
            W[i] = min(W[i], W[i + 1] + k * ds[i])
        V = np.asarray(W) ** (1.0 / power)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[inner] = np.where(speed[inner] > 0, (V / speed[inner]) ** 2, top[inner])
    return out


def solve_discrete(path: PiecewisePolyPath, limits: AxisLimits, constraints: PathConstraints,
                   grid: np.ndarray, factor: np.ndarray, margin: float, warm=None, hint=None):
    """b, d at every node of ``grid`` (b = 0 at both ends) and an info dict, as
    :func:`jerkpost.planner.robust.windowing.solve_windows` (``warm`` is accepted and unused).
    ``hint``: the info dict of an earlier solve of the same path (the robust
    engine's re-solves on a changed grid): the stretches where that one lowered the
    ceiling are lowered again from the start, and if it needed a lowered ceiling
    everywhere the tries start at its level, since the plain passes would stall
    again.

    Tries, in turn: the plain passes (bisection widths RETRY_BISECT_TOL); where the
    finest one stalls, the same with the ceiling lowered around that stretch only
    (:func:`local_ceiling`, up to LOCAL_TRIES times); then the whole path under
    RETRY_CEILING x :func:`smooth_ceiling`.  A plain pass that gets through but dips
    far below the ceiling is tried once more with the ceiling lowered around its
    dips (:func:`_dip_level`), and the shorter result kept.
    ``info["stretches"]`` lists the locally lowered stretches, ``info["ceiling"]``
    the level of the whole-path ceiling (None if not used), ``info["hits"]`` the
    blocks of the final passes at each node (forward and backward)."""
    N = grid.size - 1
    if N < 5:
        raise PlanningError("discrete pass: the grid needs at least 5 intervals")
    h, ra, rb, rm, J, A, cap, capmid, b1, bN = _node_arrays(path, limits, constraints, grid, factor, margin)
    if not (np.isfinite(b1) and np.isfinite(bN)) or b1 <= 0 or bN <= 0:
        raise PlanningError("discrete pass: no finite start/end state")
    # forward-frame per-interval rows
    R = np.concatenate(ra + rb + rm, axis=1)
    # reversed path r~(w) = r(1 - w): r' and r''' change sign, ends swap
    Rr = np.concatenate([-rb[0], rb[1], -rb[2], -ra[0], ra[1], -ra[2], -rm[0], rm[1], -rm[2]], axis=1)[::-1]
    big = 1e200
    capc = np.where(np.isfinite(cap), cap, big)
    capm = np.minimum(capmid, big)
    hl, Rl, Jl, Al = h.tolist(), R.tolist(), J.ravel().tolist(), A.ravel().tolist()
    hr, Rrl, Jr, Ar = h[::-1].tolist(), Rr.tolist(), J[::-1].ravel().tolist(), A[::-1].ravel().tolist()

    # the last forward pass (of this solve, or of the hint's): its inputs and state
    last = {"pass": hint.get("pass")} if hint else {}

    def attempt(tol, top):
        """Backward then forward pass under the caps and, if given, the ceiling
        ``top`` on b at the nodes; Blocked (with ``reversed`` set) if either stalls.
        The forward pass goes on from the last forward pass's state a few nodes
        before the first node where their inputs differ (:func:`_resume_point`)."""
        capc_now, cm = capc, capm
        if top is not None:
            low = np.where(top > 0, top, big)
            capc_now = np.minimum(capc, low)
            cm = np.minimum(capm, np.minimum(low[:-1], low[1:])[:, None])
        hits_b, hits_f = [0] * (N + 1), [0] * (N + 1)
        try:
            bR, dR, st_b, bl_b = greedy_pass(hr, Rrl, Jr, Ar, capc_now[::-1].tolist(), cm[::-1, ::-1].tolist(),
                                             bN, stop_at_cap=True, bisect_tol=tol, hits=hits_b)
        except Blocked as e:
            e.reversed = True
            raise
        B = np.asarray(bR[::-1])
        D = -np.asarray(dR[::-1])
        # the backward profile is the ceiling only on the final stop: from the last
        # node where it rides the static ceiling on (the forward pass brakes into
        # interior bottlenecks itself, where its own cascade is the better brake)
        riding = np.nonzero((B[1:-1] >= capc_now[1:-1] * (1 - 1e-3)))[0]
        tail = int(riding[-1]) + 1 if riding.size else 0
        capf = capc_now.copy()
        capf[tail:] = np.minimum(capc_now[tail:], np.where(B[tail:] > 0, B[tail:], big))
        inputs = {"grid": grid, "h": h, "R": R, "J": J, "A": A, "capf": capf, "cm": cm, "tail": tail,
                  "tol": tol, "b1": b1}
        resume = _resume_point(last.get("pass"), inputs)
        out = {}
        try:
            b, d, st_f, bl_f = greedy_pass(hl, Rl, Jl, Al, capf.tolist(), cm.tolist(), b1,
                                           target=(B.tolist(), D.tolist()), tail=tail, bisect_tol=tol,
                                           resume=resume, state_out=out, hits=hits_f)
        except Blocked as e:
            e.reversed = False
            raise
        finally:
            last["pass"] = {**inputs, **out}
        return b, d, st_b + st_f, bl_b + bl_f, np.asarray(hits_f) + np.asarray(hits_b[::-1])

    ceiling = None

    def smooth():
        """:func:`smooth_ceiling` of this grid, computed once when first needed."""
        nonlocal ceiling
        if ceiling is None:
            ceiling = smooth_ceiling(h, ra, rb, J, A, cap, b1, bN)
        return ceiling

    failure = None
    result = None
    coarse_tried = False  # the plain passes with the coarser bisections
    lam = None
    level = _level_from_stretches(grid, hint.get("stretches", ()) if hint else ())
    if hint is None or hint.get("ceiling") is None:
        # plain (the fine bisection, then the coarser ones), then lowered only around
        # each stretch where the fine pass stalls
        for _ in range(LOCAL_TRIES + 1):
            top = None
            plain = not np.any(np.isfinite(level))
            if not plain:
                top = local_ceiling(h, ra, rb, J, A, smooth(), level)
            try:
                result = attempt(RETRY_BISECT_TOL[0], top)
                break
            except Blocked as e:
                failure = e
            if plain and not coarse_tried:
                coarse_tried = True
                for tol in RETRY_BISECT_TOL[1:]:
                    try:
                        result = attempt(tol, None)
                        break
                    except Blocked:
                        pass
                if result is not None:
                    break
            if not _lower_around(level, failure, N):
                break
    if result is None:
        # the whole path under a lowered ceiling
        level[:] = np.inf
        tries = [(tol, None) for tol in RETRY_BISECT_TOL[1:] if not coarse_tried]
        tries += [(RETRY_BISECT_TOL[0], x) for x in RETRY_CEILING]
        if hint is not None and hint.get("ceiling") is not None:
            tries = [t for t in tries if t[1] is not None and t[1] <= hint["ceiling"]]
        for tol, lam in tries:
            top = None if lam is None else lam * smooth()
            try:
                result = attempt(tol, top)
                break
            except Blocked as e:
                failure = e
        else:
            raise PlanningError(str(failure)) from None
    if lam is None:
        # dips: a pass that over-braked into a pinch (its cascade falls far below
        # what the ceiling allows) is run again with the ceiling lowered around each
        # dip, so that it arrives slower and brakes less; the shorter plan is kept
        dips = _dip_level(level, np.asarray(result[0]), smooth())
        if dips is not None:
            try:
                again = attempt(RETRY_BISECT_TOL[0], local_ceiling(h, ra, rb, J, A, smooth(), dips))
            except Blocked:
                again = None
            if again is not None and _duration(grid, again) < _duration(grid, result):
                result, level = again, dips
    b, d, steps, blocks, hits = result
    b = np.asarray(b)
    d = np.asarray(d)
    if not (np.all(np.isfinite(b)) and np.all(np.isfinite(d)) and np.all(b[1:-1] > 0)):
        raise PlanningError("discrete pass: a node came out at rest or not finite")
    info = {"windows": 1, "lp_solves": 0, "converged": True, "steps": steps,
            "blocks": blocks, "ceiling": lam, "stretches": _stretches(grid, level), "pass": last["pass"],
            "hits": hits}
    return b, d, info


def _resume_point(rec, now):
    """(state, i0) for ``greedy_pass(resume=...)``: the earlier forward pass ``rec``
    (its inputs and ``state_out``) taken up to RESUME_BACK nodes before the first
    node where its inputs and ``now``'s differ (grid, interval rows, limits, caps,
    the landing range from ``tail``), and no further than where it ended; None when
    that is too near the start or the pass differs in its start state or bisection."""
    if rec is None or "state" not in rec or rec["tol"] != now["tol"] or rec["b1"] != now["b1"]:
        return None
    n = min(rec["h"].size, now["h"].size)
    differ = ((rec["grid"][1:n + 1] != now["grid"][1:n + 1]) | (rec["h"][:n] != now["h"][:n])
              | np.any(rec["R"][:n] != now["R"][:n], axis=1) | np.any(rec["J"][:n] != now["J"][:n], axis=1)
              | np.any(rec["A"][:n] != now["A"][:n], axis=1) | (rec["capf"][:n] != now["capf"][:n])
              | np.any(rec["cm"][:n] != now["cm"][:n], axis=1))
    first = int(np.argmax(differ)) if np.any(differ) else n
    i0 = min(first, rec["tail"] - 2, now["tail"] - 2, rec["i"]) - RESUME_BACK
    return (rec["state"], i0) if i0 >= 2 else None


def _lower_around(level, e: Blocked, N: int) -> bool:
    """Lower ``level`` (per node, inf = no ceiling) around the stretch where the pass
    ``e`` stalled (its nodes ``low`` .. ``furthest``, mapped from the reversed frame
    if needed), widened upstream by its own length (where the speed that cannot be
    braked in time builds up): to the next RETRY_CEILING value below the lowest
    level there.  False when there is no lower value."""
    lo, hi = (N - e.furthest, N - e.low) if e.reversed else (e.low, e.furthest)
    a, z = _widened(lo, hi, N, (hi - lo) // 2)
    now = float(np.min(level[a:z + 1]))
    lower = [x for x in RETRY_CEILING if x < now]
    if not lower:
        return False
    level[a:z + 1] = np.minimum(level[a:z + 1], lower[0])
    return True


def _dip_level(level, b, ceiling):
    """``level`` lowered to RETRY_CEILING[0] around each run of nodes where ``b``
    is below DIP x ``ceiling`` (widened upstream by the run's length and
    STRETCH_PAD, as :func:`_lower_around`), or None if there is no dip."""
    N = b.size - 1
    dip = np.zeros(N + 1, dtype=bool)
    dip[1:-1] = b[1:-1] < DIP * ceiling[1:-1]
    if not np.any(dip):
        return None
    out = level.copy()
    for lo, hi in zip(*runs(dip, dip)):
        a, z = _widened(lo, hi, N, 0)
        out[a:z + 1] = np.minimum(out[a:z + 1], RETRY_CEILING[0])
    return out


def _widened(lo, hi, N, after):
    """Nodes ``lo`` .. ``hi`` widened upstream by their own length and downstream by
    ``after``, plus STRETCH_PAD both ways, within the interior nodes 1 .. N-1."""
    return max(1, lo - (hi - lo) - STRETCH_PAD), min(N - 1, hi + after + STRETCH_PAD)


def runs(values, on):
    """(starts, ends), inclusive: the maximal runs of equal ``values`` over the
    nodes where ``on``."""
    same = values[1:] == values[:-1]
    same_prev = np.concatenate([[False], same & on[:-1]])
    same_next = np.concatenate([same & on[1:], [False]])
    return np.flatnonzero(on & ~same_prev), np.flatnonzero(on & ~same_next)


def _duration(grid, result):
    """Duration of a pass's result (b, d, ...) on ``grid``."""
    return PhaseTiming(grid, result[0], result[1]).duration


def _stretches(grid, level):
    """Runs of equal finite ``level`` as ``(u_start, u_end, level)`` tuples."""
    starts, ends = runs(level, np.isfinite(level))
    return [(float(grid[k]), float(grid[j]), float(level[k])) for k, j in zip(starts, ends)]


def _level_from_stretches(grid, stretches):
    """Per-node level on ``grid`` from :func:`_stretches` of an earlier grid."""
    level = np.full(grid.size, np.inf)
    for u0, u1, x in stretches:
        on = (grid >= u0) & (grid <= u1)
        level[on] = np.minimum(level[on], x)
    return level
