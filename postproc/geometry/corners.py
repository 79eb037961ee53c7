"""Corners between blocks: which ones a segment rounds, which ones stop the machine.

At a joint the programmed path turns by the angle theta between the incoming block's
end tangent a and the outgoing block's start tangent b (0: tangent, pi: reversal).

Rounding.  The corner is replaced by the cubic Bezier blend with control points

    T1 = V - L a,   V,   V,   T2 = V + L b                                        (C1)

(V the vertex).  Its curvature is zero at both ends (P0, P1, P2 are collinear there:
the curvature of a cubic Bezier at its start is (2/3) |(P1 - P0) x (P2 - P1)| / |P1 - P0|^3),
so it joins the straight legs with continuous curvature, and a cubic spline fitted to
it does not overshoot (a circular blend's curvature jump makes the least-squares spline
ring: its curvature changes sign beside the corner).  Its middle, B(1/2) =
(T1 + T2) / 8 + 3 V / 4, cuts the corner by

    d = L |b - a| / 8 = L sin(theta / 2) / 4,   so   L = 4 d / sin(theta / 2).      (C2)

The blend may use at most half of each adjacent block (so neighbouring blends never
overlap): L <= min(len_a, len_b) / 2, and d shrinks with L where that binds.  The blend
is built on the tangent lines at the corner; a block of curvature kappa leaves its
tangent line by about kappa L^2 / 2 within L of the corner, so on curved blocks L is
also capped at sqrt(2 CURVED_SHARE tol / kappa), and that offset is added to the
blend's deviation from the program.

Splitting.  A corner "sharper than the tolerance allows to round" is one whose
circular blend within the tolerance would have a radius below the tolerance itself
(``MIN_RADIUS`` tolerances): a circle tangent to both legs that cuts the corner by d has
radius R = d cos(theta/2) / (1 - cos(theta/2)) (its centre lies on the bisector at
R / cos(theta/2) from the vertex); with d = BLEND_SHARE * tol and R = MIN_RADIUS * tol,
cos(theta/2) = MIN_RADIUS / (MIN_RADIUS + BLEND_SHARE), i.e. ``SPLIT_ANGLE`` = 92.8
degrees with the defaults, independent of the tolerance's size.  The segment splits
there: the machine stops at the corner, which it would all but do on such a blend anyway.

Joints that turn by less than ``BLEND_MIN_ANGLE`` are left to the least-squares fit (a
polyline over a smooth surface turns by a fraction of a degree per vertex); joints that
turn by less than ``TANGENT_ANGLE`` count as tangent (the exact-path mode G61 / G61.1 as
the reader maps it stops at every other joint).
"""

from __future__ import annotations

import numpy as np

#: Share of the tolerance a corner blend may cut; the fit gets the rest.
BLEND_SHARE = 0.45
#: Smallest blend radius worth rounding a corner with, in tolerances.
MIN_RADIUS = 1.0
#: Corners turning more than this (rad) split the segment (see the module docstring).
SPLIT_ANGLE = 2.0 * float(np.arccos(MIN_RADIUS / (MIN_RADIUS + BLEND_SHARE)))
#: Joints turning less than this (rad) are left to the fit, no explicit blend.
BLEND_MIN_ANGLE = np.radians(3.0)
#: Joints turning less than this (rad) are tangent.
TANGENT_ANGLE = 1e-3
#: Share of the tolerance a curved block may leave its tangent line within a blend.
CURVED_SHARE = 0.05
#: Blends cutting the corner by at least this share of the blend depth get knots at
#: their ends and middle (smaller ones, e.g. at the vertices of a polyline over a
#: smooth surface, are left to the fit).
KNOT_DEPTH = 0.2
#: Knots per blend that gets knots: evenly spaced from T1 to T2 (in the blend's s).
BLEND_KNOTS = 3
#: Angle step (rad) between the sample points of a blend.
BLEND_STEP = 0.05


def turn_angles(t_out_prev: np.ndarray, t_in_next: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit tangents, rows of (n, 3) arrays, robust near 0 and pi
    (atan2 of |a x b| and a . b rather than acos)."""
    cross = np.linalg.norm(np.cross(t_out_prev, t_in_next), axis=-1)
    dot = np.einsum("ij,ij->i", t_out_prev, t_in_next)
    return np.arctan2(cross, dot)


def blend_geometry(theta, depth, len_prev, len_next, kappa, curved_offset):
    """Tangent length L of the blends (C2) and their deviation from the program, with L
    capped at half of each adjacent block and, where the blocks are curved (larger end
    curvature ``kappa``), at sqrt(2 curved_offset / kappa).  Vectorised over corners."""
    sin_half = np.sin(0.5 * theta)
    l_tol = 4.0 * depth / sin_half
    l_cap = 0.5 * np.minimum(len_prev, len_next)
    l_curv = np.where(kappa > 0, np.sqrt(2.0 * curved_offset / np.maximum(kappa, 1e-300)), np.inf)
    length = np.minimum(np.minimum(l_tol, l_cap), l_curv)
    deviation = 0.25 * length * sin_half + 0.5 * kappa * length**2
    return length, deviation


def blend_points(vertex, t_in, t_out, theta, length):
    """Sample points of each blend (C1), tangent point to tangent point.

    Returns (points (K, M, 3), phase (K, M) in [0, 1], the chord-length fraction along
    the blend), M the same for all corners (set by the sharpest), the Bezier parameter
    spaced uniformly.
    """
    m = max(4, int(np.ceil(float(np.max(theta)) / BLEND_STEP))) + 1
    s = np.linspace(0.0, 1.0, m)[None, :, None]
    t1 = (vertex - length[:, None] * t_in)[:, None, :]
    t2 = (vertex + length[:, None] * t_out)[:, None, :]
    v = vertex[:, None, :]
    pts = (1 - s) ** 3 * t1 + 3 * (1 - s) * s * v + s**3 * t2  # 3(1-s)^2 s + 3(1-s)s^2 = 3(1-s)s
    chord = np.linalg.norm(np.diff(pts, axis=1), axis=2)
    cum = np.concatenate([np.zeros((pts.shape[0], 1)), np.cumsum(chord, axis=1)], axis=1)
    return pts, cum / cum[:, -1:]


def round_corners(points, s, corner_index, t_in, t_out, theta, depth, len_prev, len_next, kappa, curved_offset):
    """Replace the polyline around each corner by its blend.

    points (N, 3), s (N,) increasing arc-length position of each point; corner_index:
    indices into points of the corner vertices; t_in / t_out: unit tangents arriving at
    and leaving each corner; theta: their turn angles; depth: the blend depth d (mm);
    len_prev / len_next: lengths of the blocks either side; kappa: the larger of their
    curvatures at the corner; curved_offset: the CURVED_SHARE of the tolerance (mm).

    Returns (points', s', excess', spans): excess' is, per new point, how far it may
    lie from the programmed path (the blend's deviation for blend points, 0 elsewhere);
    spans (K, BLEND_KNOTS) holds s at evenly spaced points of each blend, T1 to T2, for the blends
    that cut the corner by at least ``KNOT_DEPTH`` of ``depth`` (the fit puts knots
    there: a cubic span wider than the blend would ring beside it), empty otherwise.
    """
    n = points.shape[0]
    if corner_index.size == 0:
        return points, s, np.zeros(n), np.zeros((0, 3))
    length, actual = blend_geometry(theta, depth, len_prev, len_next, kappa, curved_offset)
    vertex = points[corner_index]
    sc = s[corner_index]
    lo, hi = sc - length, sc + length
    eps = 1e-12 * max(1.0, float(s[-1]))
    j = np.searchsorted(lo - eps, s, side="right") - 1
    inside = (j >= 0) & (s < hi[np.maximum(j, 0)] + eps)
    bp, phi = blend_points(vertex, t_in, t_out, theta, length)
    bs = lo[:, None] + phi * (hi - lo)[:, None]
    be = np.broadcast_to(actual[:, None], phi.shape)
    keep = ~inside
    all_p = np.concatenate([points[keep], bp.reshape(-1, 3)])
    all_s = np.concatenate([s[keep], bs.reshape(-1)])
    all_e = np.concatenate([np.zeros(int(keep.sum())), be.reshape(-1)])
    order = np.argsort(all_s, kind="stable")
    big = actual >= KNOT_DEPTH * depth
    q = np.linspace(0.0, 1.0, BLEND_KNOTS)
    spans = lo[big, None] + q[None, :] * (hi - lo)[big, None]
    return all_p[order], all_s[order], all_e[order], spans
