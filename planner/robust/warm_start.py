"""A strictly feasible start for the interior point, in O(N).

1. The acceleration-only profile on the grid nodes (:func:`node_profile`): b linear
   between nodes (constant parametric acceleration), the acceleration rows of axis k
   at both ends of each interval,

       r_k''(u_p) b_p + r_k'(u_p) (b_{i+1} - b_i) / (2 h) in [-A_k, A_k],   p = i, i+1,

   the boxes of :func:`.rows.box_b` and the static jerk ceiling
   b <= (J_k / |r_k'''|)^(2/3) (the jerk at a = s = 0).  A row whose coefficients of
   b_i and b_{i+1} have opposite signs bounds b_{i+1} by b_i (forward) or b_i by
   b_{i+1} (backward): max-closed, solved by one forward and one backward pass
   (:func:`.kernels.node_pass`).  A row whose coefficients have the same sign (pure
   centripetal, r_k' near 0) is not max-closed (fast-planner.md: in a pass it zeroed
   nodes) and is replaced by the two boxes it implies with the other node at 0.
   Axes without an acceleration limit use WARM_ACCEL_SHARE of the peak
   acceleration of the jerk-only S-curve over the whole path length.  Then its
   speeds are lowered to rises and falls that an S-curve along the tangent can make
   (:func:`jerk_limited`, :func:`.kernels.jerk_envelope`: from every node the speed
   grows at most as from a = 0 with jerk J_t up to acceleration A_t, forward and
   backward, in the node profile's own times).  This replaced an opening in time
   (erosion, then the mean, over windows of A / J): on blur_torus's rasters, whose
   node profile dips at nearly every few nodes, the erosion held a dip's speed over
   the whole window, and its b was 0.125 of the solution's (median coefficient);
   the envelope's is 0.94.  The first solve of the 7,203-interval raster took 259 ->
   132 Newton steps, blur_torus's 97 curved segments 9,327 -> 8,967 steps; the
   reference rows, bench_robust's 12,000-span jerk case (40 steps) and the
   100,000-block program (441 -> 412 steps) plan within 1e-5 of T as before
   (docs/results/planner.md).
2. Its control polygon (:meth:`.profile.BProfile.from_nodes`), scaled down where a
   row fails, LOCAL_ROUNDS times, each unknown by the smallest feasible scale of the
   points it touches (:func:`.kernels.point_scale`), floored at FLOOR of the largest.
   The scale is spread as a cone (:func:`.kernels.cone_min`): its logarithm changes
   by at most CONE per local window w(t) = min(A / J, EDGE_SHARE min(t, T - t))
   (:func:`_window_clock`).  Near the ends
   w shrinks with the time to rest, so there the cone is one in log t: a scale that
   varies as a power of t keeps the profile's power law from rest.  Measured (the
   solve to the first round's gap from this start): with the cone in plain time
   (log-slope CONE / window), the rows next to the start and end pieces (lam 0.07 on
   a flowsnake.ngc arc) pulled the whole of a segment shorter than the window down,
   the start 3.7 times slower than the solution (median of 40 flowsnake arcs), 21.2
   Newton steps; in window units 1.36 times, 16.2 steps; the 12,000-span case of
   benchmarks/bench_robust.py (jerk) 33 -> 22 steps; blur_torus's rasters unchanged
   (their start is slow in the middle, not at the ends: docs/design/robust-engine.md).
3. A uniform scale lam < 1 with margin START_MARGIN: every row is homogeneous in b
   (jerk ~ lam^1.5, acceleration and boxes ~ lam), so the result is strictly feasible
   (no collapsed nodes: the tangent jerk rows let b grow at most 3x per step where
   b is near 0, fast-planner.md).
"""

from __future__ import annotations

import numpy as np

from . import kernels
from .rows import Rows, box_b

WARM_ACCEL_SHARE = 0.5
LOCAL_ROUNDS = 3
#: near the ends the cone's window shrinks to this share of the time to the end
EDGE_SHARE = 0.5
#: log-slope of the local scale per window (:func:`.kernels.cone_min`, :func:`_window_clock`)
CONE = 0.5
FLOOR = 1e-9
START_MARGIN = 0.9
#: the same for a restart from an earlier solution (:func:`from_timing`)
RESTART_MARGIN = 0.99


def _pseudo_accel(path, limits, moving):
    A = limits.acceleration[moving].copy()
    J = limits.jerk[moving]
    L = max(path.length(), 1e-12)
    pseudo = WARM_ACCEL_SHARE * J ** (2.0 / 3.0) * (32.0 * L) ** (1.0 / 3.0) / 4.0
    return np.where(np.isfinite(A), A, pseudo)


def _rows_of(alpha, beta, A):
    """Forward, backward and box parts of rows alpha b_i + beta b_{i+1} <= A (A > 0),
    arrays (intervals, rows)."""
    fwd = (beta > 0) & (alpha <= 0)
    bwd = (alpha > 0) & (beta <= 0)
    same = (alpha > 0) & (beta > 0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        fa = np.where(fwd, A / beta, 0.0); fb = np.where(fwd, -alpha / beta, 0.0)
        ba = np.where(bwd, A / alpha, 0.0); bb = np.where(bwd, -beta / alpha, 0.0)
        box_i = np.min(np.where(same, A / alpha, np.inf), axis=1)
        box_j = np.min(np.where(same, A / beta, np.inf), axis=1)
    return fa, fb, fwd, ba, bb, bwd, box_i, box_j


def node_profile(path, limits, constraints, grid, factor, moving, A, speed, Jt):
    """Acceleration-only node profile b_0..b_N on ``grid`` (module docstring, step 1):
    ``A`` the acceleration limits of the ``moving`` axes (:func:`_pseudo_accel`),
    ``speed`` and ``Jt`` |r'| and the jerk along the tangent at the nodes
    (:func:`along_tangent`)."""
    h = np.diff(grid)
    N = h.size
    pl = path.piece_index(0.5 * (grid[:-1] + grid[1:]))
    d = {}
    for side, uu in (("l", grid[:-1]), ("r", grid[1:])):
        d[side] = [path(uu, nu, piece=pl)[:, moving] for nu in (1, 2, 3)]
    f = factor[:, None]
    alphas, betas, As = [], [], []
    hh = h[:, None]
    (r1l, r2l, _), (r1r, r2r, _) = d["l"], d["r"]
    for sg in (1.0, -1.0):
        alphas += [sg * (r2l - r1l / (2 * hh)), sg * (-r1r / (2 * hh))]
        betas += [sg * (r1l / (2 * hh)), sg * (r2r + r1r / (2 * hh))]
        As += [A[None, :] * f, A[None, :] * f]
    alpha, beta, Am = (np.concatenate(v, axis=1) for v in (alphas, betas, As))
    fa, fb, fc, ba, bb, bc, box_i, box_j = _rows_of(alpha, beta, Am)
    upper = np.full(N + 1, np.inf)
    r3n = np.concatenate([d["l"][2], d["r"][2][-1:]])
    full1 = np.concatenate([path(grid[:-1], 1, piece=pl), path(grid[-1:], 1, piece=pl[-1:])])
    full2 = np.concatenate([path(grid[:-1], 2, piece=pl), path(grid[-1:], 2, piece=pl[-1:])])
    feed = np.minimum(constraints.feed_at(grid, "left"), constraints.feed_at(grid, "right"))
    fn = np.concatenate([factor[:1], np.minimum(factor[:-1], factor[1:]), factor[-1:]])
    upper = np.minimum(upper, box_b(limits, constraints, full1, full2, feed) * fn**2)
    with np.errstate(divide="ignore", over="ignore"):
        jc = np.min((limits.jerk[moving] * fn[:, None] / np.abs(r3n)) ** (2.0 / 3.0), axis=1)
    upper = np.minimum(upper, jc)
    upper = np.minimum(upper, from_rest_cap(grid, speed, Jt))
    upper[:-1] = np.minimum(upper[:-1], box_i)
    upper[1:] = np.minimum(upper[1:], box_j)
    return kernels.node_pass(h, upper, fa, fb, fc, ba, bb, bc)


def along_tangent(path, grid, moving, *per_axis):
    """|r'| at ``grid`` and, for each array of per-axis limits X_k (the moving axes),
    the limit along the unit tangent t there: min_k X_k / |t_k| (inf where |r'| = 0)."""
    r1 = path(grid, 1)[:, moving]
    speed = np.linalg.norm(r1, axis=1)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        tk = np.abs(r1) / speed[:, None]
        return speed, tuple(np.min(np.where(tk > 0, X / tk, np.inf), axis=1) for X in per_axis)


def from_rest_cap(grid, speed, Jt):
    """b of a jerk-limited start from rest along the local tangent, from both ends:
    v = J_t t^2 / 2 after s = J_t t^3 / 6, i.e. speed^2 = J_t^(2/3) (6 s)^(4/3) / 4 with
    J_t = min_k J_k / |t_k| (the warm start's shape near the ends, b ~ u^(4/3));
    ``speed`` |r'| at the nodes ``grid``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
        s_end = s[-1] - s
        cap = Jt ** (2.0 / 3.0) * (6.0 * np.minimum(s, s_end)) ** (4.0 / 3.0) / 4.0 / speed**2
    return np.where(np.isnan(cap), np.inf, cap)


def start_point(path, limits, constraints, grid, factor, rows: Rows):
    """The interior point's start on ``grid`` (module docstring)."""
    moving = np.nonzero(path.moving_axes() & np.isfinite(limits.jerk))[0]
    accel = _pseudo_accel(path, limits, moving)
    speed, (Jt, At) = along_tangent(path, grid, moving, limits.jerk[moving], accel)
    b_node = node_profile(path, limits, constraints, grid, factor, moving, accel, speed, Jt)
    t_node = _node_times(grid, b_node)
    window = float(np.max(accel / limits.jerk[moving]))
    if np.all(np.isfinite(t_node)):
        b_node = jerk_limited(b_node, t_node, speed, Jt, At)
    return warm_start(rows, b_node, t_node, window)


def jerk_limited(b_node, t_node, speed, Jt, At):
    """``b_node`` (at the times ``t_node``) lowered to the speeds of
    :func:`.kernels.jerk_envelope` along the path: jerk J_t = min_k J_k / |t_k| and
    acceleration A_t = min_k accel_k / |t_k| along the unit tangent t (module
    docstring, step 1; :func:`along_tangent`, ``speed`` = |r'|)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        v = kernels.jerk_envelope(t_node, speed * np.sqrt(np.maximum(b_node, 0.0)), Jt, At)
        return np.where(speed > 0, np.minimum((v / speed) ** 2, b_node), b_node)


def _node_times(grid, b_node):
    with np.errstate(divide="ignore"):
        dt = 2.0 * np.diff(grid) / (np.sqrt(b_node[1:]) + np.sqrt(b_node[:-1]))
    return np.concatenate([[0.0], np.cumsum(dt)])


def warm_start(rows: Rows, b_node: np.ndarray, t_node: np.ndarray, window: float) -> np.ndarray:
    """Strictly feasible unknowns x from a node profile (module docstring, steps 2-3)."""
    prof = rows.profile
    x = prof.from_nodes(b_node)
    x = np.where(np.isfinite(x) & (x > 0), x, 0.0)
    x = np.maximum(x, FLOOR * max(float(np.max(x)), 1e-300))
    n = x.size
    # times of the unknowns (the midpoints of the interior intervals), in windows
    t_x = 0.5 * (t_node[1:-2] + t_node[2:-1])
    if np.all(np.isfinite(t_x)):
        clock = _window_clock(t_x, t_node[-1], window)
    else:
        clock = np.arange(n, dtype=float) / max(n / 50.0, 1.0)
    for _ in range(LOCAL_ROUNDS):
        lam = kernels.point_scale(x, *_scale_args(rows))
        if np.all(lam >= 1.0):
            break
        per = kernels.touching_min(rows.base, rows.B, lam, n)
        x = x * kernels.cone_min(clock, np.maximum(per, 1e-12), CONE)
    lam = float(np.min(kernels.point_scale(x, *_scale_args(rows))))
    if not lam > 0:
        raise ValueError("warm start: a point with b <= 0")
    return x * (START_MARGIN * min(lam, 1.0))


def _window_clock(t: np.ndarray, T: float, window: float) -> np.ndarray:
    """Time counted in local windows (module docstring, step 2): the running sum of
    dt / w over the sorted times ``t`` (w at the middle of each step), from 0."""
    w = np.minimum(window, EDGE_SHARE * np.minimum(t, T - t))
    mid = np.maximum(0.5 * (w[1:] + w[:-1]), 1e-300)
    return np.concatenate([[0.0], np.cumsum(np.diff(t) / mid)])


def _scale_args(rows: Rows):
    return rows.base, rows.B, rows.L, rows.Jl, rows.A, rows.Al, rows.U, rows.T, rows.Ut


def from_timing(rows: Rows, timing) -> np.ndarray:
    """Strictly feasible unknowns on ``rows``' grid from an earlier solution
    ``timing`` (a :class:`.phase_timing.PhaseTiming`), scaled uniformly into the rows
    with RESTART_MARGIN.  Where the new grid refines the old one (the tightening
    splits intervals) this is exact knot insertion: the old b is a C1 quadratic
    spline on the new grid too, and its coefficients there are
    e_j = b(u_j) + b'(u_j) g_j / 2 (:mod:`.profile`), so the rows see the same
    motion."""
    prof = rows.profile
    g = prof.grid
    b, db, _ = timing.b_form(g[1:-2])
    x = b + 0.5 * db * prof.g[1:-1]
    x = np.maximum(x, FLOOR * max(float(np.max(x)), 1e-300))
    lam = float(np.min(kernels.point_scale(x, *_scale_args(rows))))
    if not lam > 0:
        raise ValueError("warm start: a point with b <= 0")
    return x * (RESTART_MARGIN * min(lam, 1.0))
