"""Sequential linear programming on b(u) = v^2 for one window of the grid.

Unknowns b_0..b_{M-1}, d_0..d_{M-1} (d = b'); b_M = 0 (the window ends at rest).
Each LP maximises  sum_i w_i b_i  with w_i = (h_{i-1} + h_i) / 2 * bbar_i^(-3/2), the
negative gradient of the time T = integral du / sqrt(b) at the current point (frozen
after FREEZE_WEIGHTS_AFTER LPs), subject to the rows of :mod:`jerkpost.planner.robust.constraints`
and to C1 continuity of the piecewise quadratic b (:mod:`jerkpost.planner.robust.phase_timing`):

    b_{i+1} - b_i - h_i (d_i + d_{i+1}) / 2 = 0      (interior intervals)
    d_1 = 4 b_1 / (3 h_0)                            (start piece, when at rest)
    d_{M-1} = -4 b_{M-1} / (3 h_{M-1})               (end piece)

The jerk rows sqrt(b) L(b, b', b'') <= J are linearised at the current point bbar in
two stages:

1. far from the solution, sqrt(b) is fixed at sqrt(bbar) (the form the issue names)
   and the point moves geometrically, bbar <- b^(2/3) bbar^(1/3): for the pure
   scaling mode of the jerk rows (b ~ 1/sqrt(bbar)) this converges in one step, and
   it contracts from any start;
2. once b changes by less than TAYLOR_FROM, the first-order Taylor expansion
   sqrt(bbar) L(x) + L(xbar) / (2 sqrt(bbar)) (b - bbar), whose fixed point is a KKT
   point of the discretised time-optimal problem; points whose error changes sign
   between iterations (the LP cycling between near-equal vertices) are damped.

Rows are scaled by their right-hand side and the columns by the largest b, so that
HiGHS's absolute tolerances (1e-7) act as relative ones.  Solved with HiGHS through
``scipy.optimize.linprog``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from constraints import EvalPoints
#: (kept from the former discrete pass) b_{i+1} >= FLOOR b_i inside an interval
FLOOR = 0.05

B_FLOOR = 1e-300
TAYLOR = True
#: switch from the fixed-sqrt rows to the Taylor rows once b changes less than this
TAYLOR_FROM = 0.05
#: the objective weights stop following the iterate after this many LPs
FREEZE_WEIGHTS_AFTER = 3
#: convergence of the fixed-sqrt iteration (its jerk error is about half the change)
PLAN_TOL_FIXED = 2e-4
#: relative margin on the upper bounds of b (velocity, feed, chord): b between the
#: rows may bulge above them by a few 1e-7
UPPER_MARGIN = 1e-6
#: the HiGHS solver tried when the default one fails on an LP
FALLBACK_METHOD = "highs-ipm"


@dataclass
class WindowResult:
    b: np.ndarray      # (M,) node values b_0..b_{M-1}
    d: np.ndarray      # (M,)
    iterations: int
    converged: bool
    status: str


def _rows(cols, coef, bound, keep):
    """COO pieces of rows ``coef . x[cols] <= bound`` for the rows in ``keep``."""
    cols, coef = cols[keep], coef[keep]
    bound = np.broadcast_to(bound, keep.shape)[keep]
    # row scaling by the right-hand side: HiGHS's feasibility tolerance (1e-7,
    # absolute) then reads as relative to each limit
    # (rows with a zero right-hand side, by their largest coefficient)
    big = np.max(np.abs(coef), axis=1)
    scale = np.where(np.abs(bound) > 1e-12 * big, np.abs(bound), big)
    scale = np.where(scale > 0, scale, 1.0)
    coef, bound = coef / scale[:, None], bound / scale
    n = cols.shape[0]
    use = (cols >= 0) & (coef != 0)
    r = np.repeat(np.arange(n), 3).reshape(n, 3)
    return r[use], cols[use], coef[use], bound, n


def _at_points(ep: EvalPoints, x: np.ndarray):
    """(slot values, b) at the eval points from the column vector ``x``; at the start
    and end pieces b is b_node (their scale is sqrt(b_node)), and b >= 0."""
    xv = np.where(ep.cols >= 0, x[np.maximum(ep.cols, 0)], 0.0)
    b = np.where(ep.scale_node, xv[:, 0], np.sum(ep.B * xv, axis=1))
    return xv, np.maximum(b, 0.0)


def _column_scale(bb_node, h, end_state, per_node):
    """Scale of each column (b_0..b_{M-1}, d_0..d_{M-1}, then d_M, b_M).

    ``per_node`` (a window between two given states, linearised at a motion within
    the limits): b_i -> bbar_i and d_i -> bbar_i / h_i, so that HiGHS's absolute
    tolerances (1e-7) act relative to each node's own b.  One scale for all nodes
    left the slow nodes of such a window to rounding (measured: an LP "optimum" with
    b = 0 at 30 nodes next to a corner of the 100,000-block program).  Otherwise the
    largest bbar for every column: from a rough first estimate the per-node scales
    made HiGHS return b = 0 as the optimum (measured on the reference curves)."""
    fin = np.isfinite(bb_node) & (bb_node > 0)
    top = float(np.max(bb_node[fin])) if np.any(fin) else 1.0
    n = 2 * h.size + (0 if end_state is None else 2)
    if not per_node:
        return np.full(n, top)
    sb = np.where(fin, np.maximum(bb_node, 1e-9 * top), top)
    parts = [sb, sb / h]
    if end_state is not None:
        bM = max(float(end_state[0]), 1e-9 * top)
        parts.append(np.array([bM / h[-1], bM]))
    return np.concatenate(parts)


def solve_window(ep: EvalPoints, h: np.ndarray, jerk: np.ndarray, acc: np.ndarray,
                 factor: np.ndarray, bbar: np.ndarray, start_state=None,
                 tol: float = 3e-3, max_iter: int = 12, method: str = "highs",
                 end_state=None, x0=None) -> WindowResult:
    """Run the SLP on one window.

    Convergence: the largest relative change of b at the eval points is below
    ``tol``.  With the first-order Taylor expansion of sqrt(b) L the jerk rows err
    by O((change)^2) ~ 1e-5, well inside the planning margin, and the dense check in
    :mod:`jerkpost.planner.robust.engine` catches the rest.

    ep : evaluation points; h : (M,) interval widths; jerk, acc : per-axis limits
    (inf = none), already reduced by the planning margin; factor : (M,) per-interval
    tightening factors (1 = none) applied to every limit in that interval; bbar : (P,)
    initial b estimate at the eval points (the scale^2; None with ``x0``: b of x0);
    start_state : (b0, d0) fixed
    at node 0, or None to start at rest (node 0 at rest, interval 0 a start piece);
    end_state : (b_M, d_M) fixed at node M (``ep`` from ``eval_points(...,
    end_at_rest=False)``: columns 2M, 2M + 1 hold d_M, b_M), or None to end at rest;
    x0 : optional column vector of a motion that meets every limit, at which the
    first LP's jerk rows are taken to first order (Taylor) rather than with a fixed
    sqrt(bbar): with fixed states at both ends the fixed-sqrt rows at a point other
    than the solution can leave no feasible c next to them.
    """
    M = h.size
    n = 2 * M if end_state is None else 2 * M + 2
    P = ep.u.size
    f = factor[ep.interval]
    # ---- equality rows -------------------------------------------------------------
    er, ec, ev = [], [], []
    lo_i = 1 if start_state is None else 0
    ii = np.arange(lo_i, M - 1)
    k = ii.size
    rr = np.repeat(np.arange(k), 4)
    cc = np.stack([ii + 1, ii, M + ii, M + ii + 1], axis=1).ravel()
    vv = np.stack([np.ones(k), -np.ones(k), -h[ii] / 2, -h[ii] / 2], axis=1).ravel()
    er.append(rr); ec.append(cc); ev.append(vv)
    row = k
    if start_state is None:
        er.append(np.array([row, row])); ec.append(np.array([M + 1, 1]))
        ev.append(np.array([1.0, -4.0 / (3.0 * h[0])]))
        row += 1
    if end_state is None:
        # end piece: d_{M-1} = -4 b_{M-1} / (3 h_{M-1})
        er.append(np.array([row, row])); ec.append(np.array([2 * M - 1, M - 1]))
        ev.append(np.array([1.0, 4.0 / (3.0 * h[M - 1])]))
    else:
        # interval M-1 interior: b_M - b_{M-1} - h (d_{M-1} + d_M) / 2 = 0
        er.append(np.full(4, row)); ec.append(np.array([2 * M + 1, M - 1, 2 * M - 1, 2 * M]))
        ev.append(np.array([1.0, -1.0, -h[M - 1] / 2, -h[M - 1] / 2]))
    row += 1
    A_eq = sp.csr_matrix((np.concatenate(ev), (np.concatenate(er), np.concatenate(ec))), shape=(row, n))
    b_eq = np.zeros(row)
    # ---- bounds -------------------------------------------------------------------
    at_node = ep.rho == 0.0
    node_upper = np.full(M, np.inf)
    # upper bound on b at nodes from the eval points that sit on nodes
    up = ep.upper * f**2 * (1.0 - UPPER_MARGIN)
    np.minimum.at(node_upper, ep.interval[at_node], up[at_node])
    at_end = (ep.rho == 1.0) & (ep.interval + 1 < M)
    np.minimum.at(node_upper, ep.interval[at_end] + 1, up[at_end])
    bounds = np.empty((n, 2))
    bounds[:M, 0] = 0.0
    bounds[:M, 1] = node_upper
    bounds[M:, 0] = -np.inf
    bounds[M:, 1] = np.inf
    if start_state is None:
        bounds[0] = (0.0, 0.0)
        bounds[M] = (0.0, 0.0)
    else:
        b0, d0 = start_state
        bounds[0] = (b0, b0)
        bounds[M] = (d0, d0)
    bounds[:M, 1] = np.maximum(bounds[:M, 1], bounds[:M, 0])
    if end_state is not None:
        bM, dM = end_state
        bounds[2 * M] = (dM, dM)
        bounds[2 * M + 1] = (bM, bM)
    bounds = [(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None) for lo, hi in bounds]
    # ---- static rows: acceleration and mid-interval upper bounds on b -------------
    s_r, s_c, s_v, s_b = [], [], [], []
    nrow = 0

    def add(cols, coef, bound, keep):
        nonlocal nrow
        r, c, v, bd, cnt = _rows(cols, coef, bound, keep)
        s_r.append(r + nrow); s_c.append(c); s_v.append(v); s_b.append(bd)
        nrow += cnt

    # jerk and acceleration rows at rho = 0, 1/2, 1; upper bounds on b at every point
    main_pts = np.isin(ep.rho, (0.0, 0.5, 1.0))
    for ax in range(3):
        if np.isfinite(acc[ax]):
            coef = ep.Acc[:, ax, :]
            keep = np.any(coef != 0, axis=1) & main_pts
            add(ep.cols, coef, acc[ax] * f, keep)
            add(ep.cols, -coef, acc[ax] * f, keep)
    mid = (ep.rho > 0) & (ep.rho < 1) & np.isfinite(ep.upper)
    add(ep.cols, ep.B, ep.upper * f**2 * (1.0 - UPPER_MARGIN), mid)
    # b falls by at most the factor FLOOR over an interval and inside it (the discrete
    # pass's rule): b >= FLOOR b_i at its points and at its end node, so that b stays
    # positive from the start piece on.  Without, the LP stopped at an interior node
    # (b = 0: the time there diverges) or crossed b = 0 next to it (measured on a
    # 0.001 mm zigzag, whose timing law then jumped)
    own = np.zeros((ep.rho.size, 3))
    own[:, 0] = FLOOR
    add(ep.cols, own - ep.B, np.zeros(ep.rho.size), ~ep.scale_node & (ep.rho > 0))
    static_nrow = nrow
    # ---- objective weights ----------------------------------------------------------
    hw = np.zeros(M)
    hw[:] += 0.5 * h
    hw[1:] += 0.5 * h[:-1]
    x = None
    taylor = False
    if x0 is not None:
        # a motion that meets every limit (the discrete pass's): the Taylor rows at it
        # from the first LP on, which it meets, so that the first LP is feasible
        x = np.asarray(x0, dtype=float)
        xv, b_x0 = _at_points(ep, x)
        bbar = b_x0 if bbar is None else bbar
        taylor = True
    bbar = np.asarray(bbar, dtype=float)
    bbar = np.maximum(bbar, 1e-10 * max(float(np.max(bbar)), B_FLOOR))
    node_pts = np.nonzero(at_node)[0]
    # b at each eval point as a linear map of the slots (start/end pieces: b_node)
    bsl = np.where(ep.scale_node[:, None], np.array([1.0, 0, 0]), ep.B)
    status = "ok"
    converged = False
    prev_sign = np.zeros(P)
    it = 0
    for it in range(1, max_iter + 1):
        scale = np.sqrt(bbar)
        rows_taylor = taylor and x is not None
        j_r, j_c, j_v, j_b = list(s_r), list(s_c), list(s_v), list(s_b)
        nrow_j = static_nrow
        for ax in range(3):
            if not np.isfinite(jerk[ax]):
                continue
            coef = ep.Js[:, ax, :] * scale[:, None]
            keep = np.any(coef != 0, axis=1) & main_pts
            if taylor and x is not None:
                # first-order Taylor of sqrt(b) L: + L(xbar) / (2 sqrt(bbar)) (b - bbar)
                Lbar = np.sum(ep.Js[:, ax, :] * xv, axis=1)
                g = Lbar / (2 * scale)
                coef = coef + g[:, None] * bsl
                rhs_shift = g * bbar
            else:
                rhs_shift = 0.0
            for sgn in (1.0, -1.0):
                r, c, v, bd, cnt = _rows(ep.cols, sgn * coef, jerk[ax] * f + sgn * rhs_shift, keep)
                j_r.append(r + nrow_j); j_c.append(c); j_v.append(v); j_b.append(bd)
                nrow_j += cnt
        A_ub = sp.csr_matrix((np.concatenate(j_v), (np.concatenate(j_r), np.concatenate(j_c))),
                             shape=(nrow_j, n))
        b_ub = np.concatenate(j_b)
        bb_node = np.full(M, np.inf)
        bb_node[ep.interval[node_pts]] = bbar[node_pts]
        if it <= FREEZE_WEIGHTS_AFTER:
            # time gradient at the current point; frozen afterwards, because on
            # nearly flat stretches moving weights make the LP flip between
            # alternative optima
            wgt = hw / np.maximum(bb_node, B_FLOOR) ** 1.5
            wgt = wgt / np.max(wgt[np.isfinite(wgt)])
        c = np.zeros(n)
        c[:M] = -np.where(np.isfinite(wgt), wgt, 0.0)
        # column scaling x = scale * xhat (the row scaling above is by the right-hand side)
        col = _column_scale(bb_node, h, end_state, x0 is not None)
        A_ub_s, A_eq_s = A_ub @ sp.diags(col), A_eq @ sp.diags(col)
        # (the equality rows, all with a zero right-hand side, each by its largest
        # coefficient: HiGHS's absolute tolerance on them then stays that of the
        # unscaled rows; scaled with the columns, the C1 rows loosened by the scale of
        # b, and a circle's feed held to 1.4e-6 instead of 5.6e-7)
        A_eq_s = sp.diags(1.0 / abs(A_eq_s).max(axis=1).toarray().ravel()) @ A_eq_s
        sb = [(None if lo is None else lo / sc, None if hi is None else hi / sc) for (lo, hi), sc in zip(bounds, col)]
        res = linprog(c * col, A_ub=A_ub_s, b_ub=b_ub, A_eq=A_eq_s, b_eq=b_eq, bounds=sb, method=method)
        if res.status != 0 and method == "highs":
            # HiGHS's simplex can end with model status "unknown" (primal infeasible)
            # on an LP that is feasible (b = 0 meets every row): measured on the
            # ellipse of the reference set, where its interior-point solver succeeds
            res = linprog(c * col, A_ub=A_ub_s, b_ub=b_ub, A_eq=A_eq_s, b_eq=b_eq, bounds=sb,
                          method=FALLBACK_METHOD)
        if res.status == 0:
            res.x = res.x * col
        if res.status != 0:
            if x0 is not None and it > 1:
                # between two given states a later LP, linearised at the last
                # solution rather than at a motion within the limits, can leave no
                # feasible point: the last solution stands (the caller checks it)
                break
            status = f"LP status {res.status}: {res.message}"
            break
        x = res.x
        # b at the eval points from the solution
        xv, b_pts = _at_points(ep, x)
        ratio = b_pts / bbar
        pos = b_pts > 1e-14 * np.max(b_pts)
        change = np.max(np.abs(ratio[pos] - 1.0)) if np.any(pos) else 0.0
        if not taylor:
            # far from the solution: fixed-sqrt rows and the geometric update
            # bbar <- b^(2/3) bbar^(1/3) (one step for the pure scaling mode)
            bbar = np.maximum(b_pts, B_FLOOR) ** (2 / 3) * bbar ** (1 / 3)
            bbar = np.maximum(bbar, 1e-10 * float(np.max(bbar)))
            if change < TAYLOR_FROM:
                taylor = TAYLOR
        else:
            # a relative floor keeps the Taylor term L / (2 sqrt(bbar)) bounded;
            new = np.maximum(b_pts, 1e-10 * max(float(np.max(b_pts)), B_FLOOR))
            # damp (move half way, geometrically) only the points whose error
            # changed sign since the last iteration: those cycle
            sgn = np.sign(ratio - 1.0)
            osc = (sgn != prev_sign) & (prev_sign != 0)
            bbar = np.where(osc, np.sqrt(new * bbar), new)
            prev_sign = sgn
        # fixed-sqrt rows err by about change / 2 in jerk, Taylor rows by change^2
        if change < (tol if rows_taylor else 0.5 * PLAN_TOL_FIXED):
            converged = True
            break
    if x is None:
        return WindowResult(np.zeros(M), np.zeros(M), it, False, status)
    return WindowResult(x[:M].copy(), x[M:2 * M].copy(), it, converged, status)
