"""Constraint rows of the robust engine, on b(u) = v^2 (see :mod:`jerkpost.planner.robust.phase_timing`).

With v = sqrt(b), a = b'/2 and s = sqrt(b) b''/2, the axis quantities of paper eq. (5)
become, for each axis k,

    velocity       r_k' sqrt(b)                                   |.| <= V_k
    acceleration   r_k'' b + r_k' b' / 2                          |.| <= A_k   (linear)
    jerk           sqrt(b) (r_k''' b + 1.5 r_k'' b' + 0.5 r_k' b'')  |.| <= J_k

and the path constraints

    feed           |r'| sqrt(b) <= F(u)        ->  b <= F^2 / |r'|^2
    chord error    |r'|^2 b Ts^2 kappa / 8 <= eps  ->  b <= 8 eps / (Ts^2 kappa |r'|^2)
    velocity       b <= (V_k / |r_k'|)^2

The jerk row is linear in (b, b', b'') once sqrt(b) is fixed from the previous
iterate (the "scale"); every other row is linear as it stands.

On an interval the values (b, b', b'') at a point are linear in at most three
unknowns (b_i, d_i, d_{i+1}) -- the "slots" -- with the basis given by
:func:`point_basis`.  A window of the grid has unknowns b_0..b_{M-1}, d_0..d_{M-1}
(columns 0..M-1 and M..2M-1); b_M = 0 (the window ends at rest), or, for a window
between two given states, d_M and b_M in columns 2M and 2M + 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jerkpost.planner.limits import AxisLimits, PathConstraints
from jerkpost.planner.path import PiecewisePolyPath

INTERIOR, START, END = 0, 1, 2


@dataclass(frozen=True)
class EvalPoints:
    """Points (interval, rho in [0, 1]) at which the rows are written, with the linear
    maps from the slots to (b, b', b'') and the path derivatives there."""

    interval: np.ndarray   # (P,) local interval index
    rho: np.ndarray        # (P,) position in the interval, 0..1
    u: np.ndarray          # (P,) global parameter
    cols: np.ndarray       # (P, 3) column of each slot (-1: unused)
    B: np.ndarray          # (P, 3) b = B . x[cols]
    D: np.ndarray          # (P, 3) b' = D . x[cols]
    Js: np.ndarray         # (P, 3, 3) jerk / scale = Js[:, k] . x[cols]  (axis k)
    Acc: np.ndarray        # (P, 3, 3) acceleration = Acc[:, k] . x[cols]
    scale_node: np.ndarray  # (P,) True where the scale is sqrt(b_node) (start/end pieces)
    upper: np.ndarray      # (P,) upper bound on b (velocity, feed, chord), may be inf
    upper_kind: np.ndarray  # (P,) code of the binding upper bound: 0 none 1 vel 2 feed 3 chord


def point_basis(kind, h, rho):
    """(B, D, C, Bs, Ds, Cs) of shape (P, 3) for points of the given interval kinds.

    interior: slots (b_i, d_i, d_{i+1}), w = rho h:
        b = b_i + d_i w + (d_{i+1} - d_i) w^2 / (2h),  b' = d_i + (d_{i+1} - d_i) w / h,
        b'' = (d_{i+1} - d_i) / h.  The jerk uses (B, D, C) times sqrt(b(w)).
    start: slot (b_1), b = b_1 rho^(4/3); the jerk is written with the factor
        rho^(2/3) of sqrt(b) moved into the basis (Bs = rho^2, Ds = 4 rho / (3h),
        Cs = 4 / (9 h^2)) and the scale sqrt(b_1), so it stays finite at rho = 0.
    end: slot (b_{M-1}), rho measured from the far end, b' with the opposite sign.
    """
    P = rho.size
    B = np.zeros((P, 3)); D = np.zeros((P, 3)); C = np.zeros((P, 3))
    Bs = np.zeros((P, 3)); Ds = np.zeros((P, 3)); Cs = np.zeros((P, 3))
    m = kind == INTERIOR
    w, hh = rho[m] * h[m], h[m]
    B[m] = np.stack([np.ones_like(w), w - w**2 / (2 * hh), w**2 / (2 * hh)], axis=1)
    D[m] = np.stack([np.zeros_like(w), 1 - w / hh, w / hh], axis=1)
    C[m] = np.stack([np.zeros_like(w), -1 / hh, 1 / hh], axis=1)
    Bs[m], Ds[m], Cs[m] = B[m], D[m], C[m]
    for kd, sgn in ((START, 1.0), (END, -1.0)):
        m = kind == kd
        r, hh = rho[m], h[m]
        B[m, 0] = r ** (4 / 3)
        D[m, 0] = sgn * (4 / 3) * np.cbrt(r) / hh
        Bs[m, 0] = r**2
        Ds[m, 0] = sgn * (4 / 3) * r / hh
        Cs[m, 0] = (4 / 9) / hh**2
    return B, D, C, Bs, Ds, Cs


def upper_bound_b(path: PiecewisePolyPath, limits: AxisLimits, constraints: PathConstraints,
                  u, r1, r2, feed):
    """Upper bound on b at points u (velocity, feed, chord error rows) and which one
    binds (1 velocity, 2 feed, 3 chord, 0 none)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        vel = np.min(np.where(np.abs(r1) > 0, (limits.velocity / np.abs(r1)) ** 2, np.inf), axis=1)
        speed2 = np.sum(r1**2, axis=1)
        fe = np.where(speed2 > 0, feed**2 / speed2, np.inf)
        if constraints.chord_error is not None:
            cr = np.linalg.norm(np.cross(r1, r2), axis=1)
            kappa = cr / speed2**1.5
            ch = np.where(kappa > 0, 8 * constraints.chord_error / (constraints.period**2 * kappa * speed2), np.inf)
        else:
            ch = np.full(u.shape, np.inf)
    allb = np.stack([np.full(u.shape, np.inf), vel, fe, ch], axis=1)
    kind = np.argmin(allb, axis=1)
    return allb[np.arange(u.size), kind], kind


def eval_points(path: PiecewisePolyPath, limits: AxisLimits, constraints: PathConstraints,
                unodes: np.ndarray, start_at_rest: bool, rhos=tuple(np.linspace(0.0, 1.0, 9)),
                end_at_rest: bool = True) -> EvalPoints:
    """Evaluation points of a window with nodes ``unodes`` (M + 1 values).

    Interval 0 is a start piece when ``start_at_rest``; interval M - 1 is an end piece
    when ``end_at_rest`` (the window ends at rest), else an interior interval whose
    third slot d_M is column 2M (and b_M column 2M + 1: a window between two given
    states, :func:`jerkpost.planner.robust.slp.solve_window`'s ``end_state``).  Path derivatives are
    one-sided towards the interval, so at a knot each side's r''' is used (VSC2)."""
    M = unodes.size - 1
    h = np.diff(unodes)
    kind_iv = np.full(M, INTERIOR)
    if start_at_rest:
        kind_iv[0] = START
    if end_at_rest:
        kind_iv[-1] = END
    rho1 = np.asarray(rhos, dtype=float)
    iv = np.repeat(np.arange(M), rho1.size)
    rho = np.tile(rho1, M)
    kind = kind_iv[iv]
    hh = h[iv]
    u = unodes[iv] + rho * hh
    u = np.where(rho == 1.0, unodes[iv + 1], u)
    # END pieces measure rho from the far end
    rho_b = np.where(kind == END, 1.0 - rho, rho)
    B, D, C, Bs, Ds, Cs = point_basis(kind, hh, rho_b)
    cols = np.full((iv.size, 3), -1)
    mi = kind == INTERIOR
    cols[mi, 0] = iv[mi]
    cols[mi, 1] = M + iv[mi]
    cols[mi, 2] = M + iv[mi] + 1
    cols[kind == START, 0] = 1
    cols[kind == END, 0] = M - 1
    # path derivatives, one-sided into the interval
    umid = 0.5 * (unodes[iv] + unodes[iv + 1])
    piece = path.piece_index(umid)
    r = [eval_on_piece(path, u, piece, nu) for nu in (1, 2, 3)]
    r1, r2, r3 = r
    Js = r3[:, :, None] * Bs[:, None, :] + 1.5 * r2[:, :, None] * Ds[:, None, :] \
        + 0.5 * r1[:, :, None] * Cs[:, None, :]
    Acc = r2[:, :, None] * B[:, None, :] + 0.5 * r1[:, :, None] * D[:, None, :]
    feed = constraints.feed_at(umid)
    upper, ukind = upper_bound_b(path, limits, constraints, u, r1, r2, feed)
    return EvalPoints(iv, rho, u, cols, B, D, Js, Acc, kind != INTERIOR, upper, ukind)


def tightened(factor: np.ndarray, ratio: np.ndarray, margin: float) -> np.ndarray:
    """Per-interval limit factors after a dense check found ``ratio`` > 1 (the
    intervals' worst |quantity| / limit): those intervals' factors divided by their
    ratio, with the planning ``margin`` below it, or just below the limit where the
    excess is smaller than the margin (a bound met at the rows and crossed between)."""
    bad = ratio > 1.0
    out = np.array(factor, dtype=float)
    out[bad] *= np.where(ratio[bad] - 1.0 < margin, 1.0 - 1e-7, 1.0 - margin) / ratio[bad]
    return out


def eval_on_piece(path: PiecewisePolyPath, u, piece, nu):
    """d^nu r / du^nu at u evaluated with the polynomial of ``piece`` (one-sided)."""
    return path(u, nu, piece=piece)
