"""Sequential overlapping windows over the grid (cost linear in the path length).

A window covers nodes [s, e] and is planned by :func:`jerkpost.planner.robust.slp.solve_window` from
the committed state (b_s, d_s) -- or from rest at s = 0 -- to rest at e.  Only its
first part, up to node c, is committed; the next window starts at c.  Ending every
window at rest keeps each committed part followed by a feasible continuation (the
rest of the window), so the next window's LP is feasible; the look-ahead e - c is
chosen so that the stopping distance from the fastest speed the limits allow in the
window fits twice into it, so the rest condition does not slow the committed part.
Memory is that of one window.
"""

from __future__ import annotations

import numpy as np

from constraints import eval_points
from jerkpost.planner.errors import PlanningError
from jerkpost.planner.limits import AxisLimits, PathConstraints
from jerkpost.planner.path import PiecewisePolyPath
from jerkpost.planner.scurve import SCurve
from slp import solve_window

#: nodes committed per window (at least)
COMMIT = 300
#: smallest look-ahead in nodes
MIN_LOOKAHEAD = 100
#: a path with at most this many intervals is solved in one window
SINGLE_WINDOW = 700


def _interval_lengths(path: PiecewisePolyPath, grid: np.ndarray) -> np.ndarray:
    """Arc length of each interval (3-point Gauss-Legendre: enough for sizing)."""
    xg, wg = np.polynomial.legendre.leggauss(3)
    a, c = grid[:-1], grid[1:]
    half = 0.5 * (c - a)
    uu = (0.5 * (a + c))[:, None] + half[:, None] * xg[None, :]
    piece = path.piece_index(0.5 * (a + c))
    from constraints import eval_on_piece
    r1 = eval_on_piece(path, uu.ravel(), np.repeat(piece, 3), 1).reshape(uu.shape + (3,))
    return np.sum(half[:, None] * wg[None, :] * np.linalg.norm(r1, axis=-1), axis=1)


def solve_windows(path: PiecewisePolyPath, limits: AxisLimits, constraints: PathConstraints,
                  grid: np.ndarray, factor: np.ndarray, margin: float, warm=None, size: int = 1):
    """b, d at every node of ``grid`` (b = 0 at both ends), and an info dict.

    ``warm`` (optional) is a previous :class:`jerkpost.planner.robust.phase_timing.PhaseTiming` of the
    same path: its b seeds the SLP (re-solves after local tightening).  ``size``
    multiplies the window sizes (a retry after a :class:`PlanningError`)."""
    commit, min_la, single = COMMIT * size, MIN_LOOKAHEAD * size, SINGLE_WINDOW * size
    N = grid.size - 1
    jerk = limits.jerk * (1.0 - margin)
    acc = limits.acceleration * (1.0 - margin)
    lengths = _interval_lengths(path, grid)
    total = float(np.sum(lengths))
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    # speed scale for the first estimate and the look-ahead
    Jp, Ap, Vp = float(np.min(limits.jerk)), float(np.min(limits.acceleration)), float(np.min(limits.velocity))
    if constraints.feed is not None:
        Vp = min(Vp, float(np.max(constraints.feed)))
    peak = SCurve.plan(max(total, 1e-12), Vp, Ap, Jp).peak
    b = np.zeros(N + 1)
    d = np.zeros(N + 1)
    info = {"windows": 0, "lp_solves": 0, "converged": True}
    s = 0
    prev = None  # (global node indices, b, d) of the previous window's uncommitted part
    extend = 1  # look-ahead multiplier, raised when a window's LP fails
    while True:
        if N <= single:
            e = N
        else:
            c_guess = min(s + commit, N)
            # look-ahead: twice the stopping distance from the peak speed
            stop = SCurve.plan(1e9, Vp if np.isfinite(Vp) else peak, Ap, Jp)
            d_stop = stop.distance / 2 - stop.peak * stop.phases[3] / 2 if np.isfinite(Vp) else 0.5 * total
            d_stop = min(d_stop, total)
            need = cum[c_guess] + 2.0 * extend * d_stop
            e = int(np.searchsorted(cum, need))
            e = min(max(e, c_guess + extend * min_la), N)
            if N - e < min_la:
                e = N
        unodes = grid[s:e + 1]
        ep = eval_points(path, limits, constraints, unodes, start_at_rest=(s == 0))
        # first estimate of b at the eval points
        r1n = np.linalg.norm(path(ep.u, 1), axis=-1)
        # speed guess: the peak, and near the ends the jerk-limited start from rest
        # v = (J/2) (6 s / J)^(2/3) at distance s from the end
        gi_ = s + ep.interval
        pos_ = cum[gi_] + ep.rho * lengths[gi_]
        dist = np.minimum(pos_, total - pos_)
        v_guess = np.minimum(peak, 0.5 * Jp * np.cbrt(6 * np.maximum(dist, 0) / Jp) ** 2)
        with np.errstate(divide="ignore"):
            guess = np.where(r1n > 0, (v_guess / np.maximum(r1n, 1e-300)) ** 2, np.inf)
        bbar = np.minimum(guess, ep.upper)
        if warm is not None:
            at = np.where(ep.scale_node, np.where(ep.interval == 0, unodes[min(1, unodes.size - 1)],
                                                  unodes[-2]), ep.u)
            wb = warm.b_form(at)[0]
            bbar = np.where(np.isfinite(wb) & (wb > 0), wb, bbar)
        if prev is not None:
            gi, pb, pd = prev
            # warm start from the previous window where it overlaps
            nodes = s + ep.interval + np.where(ep.rho == 1.0, 1, 0)
            inside = np.isin(nodes, gi) & ((ep.rho == 0.0) | (ep.rho == 1.0))
            lookup = np.full(N + 1, np.nan)
            lookup[gi] = pb
            overlap = lookup[nodes]
            ok = inside & np.isfinite(overlap) & (overlap > 0)
            bbar = np.where(ok, overlap, bbar)
            # midpoints: geometric mean of the neighbours' warm values when both known
            mid = (ep.rho > 0) & (ep.rho < 1)
            l0, l1 = lookup[s + ep.interval], lookup[s + ep.interval + 1]
            okm = mid & np.isfinite(l0) & np.isfinite(l1) & (l0 > 0) & (l1 > 0)
            bbar = np.where(okm, np.sqrt(np.abs(l0 * l1)), bbar)
        bbar = np.where(np.isfinite(bbar), bbar, 1.0)
        start_state = None if s == 0 else (b[s], d[s])
        res = solve_window(ep, np.diff(unodes), jerk, acc, factor[s:e], bbar, start_state)
        info["windows"] += 1
        info["lp_solves"] += res.iterations
        info["converged"] &= res.converged
        if res.status != "ok":
            if e < N and extend < 8:
                # the committed state has no continuation inside this window under
                # the linearised rows: look further ahead and try again
                extend *= 2
                info["retries"] = info.get("retries", 0) + 1
                continue
            raise PlanningError(f"robust planner: window u = {grid[s]:.6g} .. {grid[e]:.6g}: {res.status}")
        extend = 1
        M = e - s
        if e == N:
            b[s:N] = res.b
            d[s:N] = res.d
            b[N] = d[N] = 0.0
            break
        c = min(s + commit, e - 1)
        b[s:c + 1] = res.b[:c - s + 1]
        d[s:c + 1] = res.d[:c - s + 1]
        prev = (np.arange(c, e), res.b[c - s:M], res.d[c - s:M])
        s = c
    return b, d, info
