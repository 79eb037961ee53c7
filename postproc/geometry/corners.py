"""Corners between blocks: which ones a segment rounds, which ones stop the machine.

At a joint the programmed path turns by the angle theta between the incoming block's
end tangent a and the outgoing block's start tangent b (0: tangent, pi: reversal).

Rounding.  The corner is replaced by a blend of the shape ``SHAPE_BY_ANGLE`` gives for
its turn (``jerkpost.postproc.geometry.blends``: tangent to both legs at T1 = V - L a and
T2 = V + L b, zero curvature there, cutting the corner by its depth d = L
depth_ratio(theta)).  At each turn angle the shape is the one of least corner time
measured through the planner (docs/results/corners.md, benchmarks/bench_corners.py).

The depth is the corner's share of the tolerance: ``STRAIGHT_SHARE`` between two straight
legs (lines are exact pieces of the curve, the fit has only the blend itself to follow),
``CURVED_BLEND_SHARE`` where a leg is curved (the fit then also follows the arc's
curvature beside the blend).  The segment lowers a corner's share (``SHARE_STEPS``) where
its fit misses the tolerance near that corner (``toolpath``).

The blend may use at most half of each adjacent block (so neighbouring blends never
overlap): L <= min(len_a, len_b) / 2, and d shrinks with L where that binds.  The blend
is built on the tangent lines at the corner; a block of curvature kappa leaves its
tangent line by about kappa L^2 / 2 within L of the corner, so on curved blocks L is
also capped at sqrt(2 CURVED_SHARE tol / kappa), and that offset is added to the
blend's deviation from the program.

Stopping.  Measured through the planner (docs/results/corners.md): a blend within the
tolerance is faster than a stop up to a turn that grows with the tolerance (the blend's
radius grows with its depth), and slower beyond, up to a reversal.  ``stop_angle`` blends
corners between straight legs up to the measured crossing (``STOP_ANGLES``), corners with
a curved leg up to ``CURVED_STOP_ANGLE``; reversals always stop.

Joints that turn by less than ``BLEND_MIN_ANGLE`` are left to the least-squares fit (a
polyline over a smooth surface turns by a fraction of a degree per vertex); joints that
turn by less than ``TANGENT_ANGLE`` count as tangent (the exact-path mode G61 / G61.1 as
the reader maps it stops at every other joint).
"""

from __future__ import annotations

import numpy as np

from .blends import SHAPE as _SHAPES
from .blends import blend_points as _shape_points

#: The blend shape by turn angle (module docstring): (largest turn in degrees, shape).
SHAPE_BY_ANGLE = ((15.0, "clothoid"), (180.0, "bezier"))


def shapes_for(theta) -> list:
    """The blend shape of each corner (SHAPE_BY_ANGLE)."""
    deg = np.degrees(np.atleast_1d(np.asarray(theta, dtype=float)))
    limits = np.array([a for a, _ in SHAPE_BY_ANGLE])
    k = np.minimum(np.searchsorted(limits, deg, side="left"), limits.size - 1)
    return [_SHAPES[SHAPE_BY_ANGLE[i][1]] for i in k]


def depth_ratios(theta) -> np.ndarray:
    """d / L of each corner's blend shape."""
    th = np.atleast_1d(np.asarray(theta, dtype=float))
    return np.array([float(sh.depth_ratio(t)) for sh, t in zip(shapes_for(th), th)])
#: Share of the tolerance a blend between two straight legs may cut.
STRAIGHT_SHARE = 0.95
#: Share of the tolerance a blend may cut where a leg is curved (the fit gets the rest).
CURVED_BLEND_SHARE = 0.6
#: Lower shares tried, in turn, at a corner whose fit misses the tolerance.
SHARE_STEPS = (0.45, 0.25, 0.1)
#: Corners turning more than this (rad) always stop the machine: reversals.
REVERSAL_ANGLE = float(np.radians(179.5))
#: Measured blend-or-stop rule (module docstring): (tolerance in mm, largest turn in
#: degrees that is blended), in increasing tolerance; between two rows the angle is
#: interpolated in log(tolerance), beyond the first and last row it is theirs.
STOP_ANGLES = ((0.01, 68.0), (0.1, 125.0))
#: Corners with a curved leg stop above this (rad) at any tolerance: their blend gets a
#: smaller share of the tolerance (CURVED_BLEND_SHARE) and is shorter on the curve
#: (measured on LinuxCNC's arc_parabolic: its two 93.5 degree line-to-arc corners
#: blended gave 1.148 s, stopped 0.977 s).
CURVED_STOP_ANGLE = float(np.radians(90.0))


def stop_angle(tol) -> np.ndarray:
    """The turn (rad) above which a corner at tolerance ``tol`` (mm) stops (STOP_ANGLES),
    vectorised; never above REVERSAL_ANGLE."""
    t = np.log(np.array([r[0] for r in STOP_ANGLES]))
    a = np.radians([r[1] for r in STOP_ANGLES])
    x = np.log(np.maximum(np.asarray(tol, dtype=float), 1e-300))
    return np.minimum(np.interp(x, t, a), REVERSAL_ANGLE)
#: Joints turning less than this (rad) are left to the fit, no explicit blend.
BLEND_MIN_ANGLE = np.radians(3.0)
#: Joints turning less than this (rad) are tangent.
TANGENT_ANGLE = 1e-3
#: Share of the tolerance a curved block may leave its tangent line within a blend.
CURVED_SHARE = 0.05
#: Blends cutting the corner by at least this share of the blend depth get knots at
#: evenly spaced points (smaller ones, e.g. at the vertices of a polyline over a
#: smooth surface, are left to the fit).
KNOT_DEPTH = 0.2
#: Knots per blend that gets knots: evenly spaced from T1 to T2 (in the blend's s).
BLEND_KNOTS = 25
#: Angle step (rad) between the sample points of a blend, and the fewest chords of a
#: blend: the fit follows a blend to a few hundredths of the tolerance, so its polygon
#: must be far closer than that to it (measured: a 5 degree blend of 4 chords, 0.9 um
#: from its clothoid at 0.01 mm, made the fit follow the polygon's vertices, with
#: curvature 35 x the clothoid's there and the corner planned 0.4 s slower than a stop).
BLEND_STEP = 0.02
BLEND_MIN_CHORDS = 32


def turn_angles(t_out_prev: np.ndarray, t_in_next: np.ndarray) -> np.ndarray:
    """Angle (rad) between unit tangents, rows of (n, 3) arrays, robust near 0 and pi
    (atan2 of |a x b| and a . b rather than acos)."""
    cross = np.linalg.norm(np.cross(t_out_prev, t_in_next), axis=-1)
    dot = np.einsum("ij,ij->i", t_out_prev, t_in_next)
    return np.arctan2(cross, dot)


def blend_geometry(theta, depth, len_prev, len_next, kappa, curved_offset):
    """Tangent length L of the blends and their deviation from the program, with L
    capped at half of each adjacent block and, where the blocks are curved (larger end
    curvature ``kappa``), at sqrt(2 curved_offset / kappa).  Vectorised over corners."""
    ratio = depth_ratios(theta)
    l_tol = depth / ratio
    l_cap = 0.5 * np.minimum(len_prev, len_next)
    l_curv = np.where(kappa > 0, np.sqrt(2.0 * curved_offset / np.maximum(kappa, 1e-300)), np.inf)
    length = np.minimum(np.minimum(l_tol, l_cap), l_curv)
    deviation = ratio * length + 0.5 * kappa * length**2
    return length, deviation


def blend_points(vertex, t_in, t_out, theta, length):
    """Sample points of each blend, tangent point to tangent point.

    Returns (points (K, M, 3), phase (K, M) in [0, 1], the chord-length fraction along
    the blend), M the same for all corners (set by the sharpest).
    """
    m = max(BLEND_MIN_CHORDS, int(np.ceil(float(np.max(theta)) / BLEND_STEP))) + 1
    return _shape_points(shapes_for(theta), vertex, t_in, t_out, theta, length, m)


def _smootherstep(x):
    """x^3 (10 - 15 x + 6 x^2): 0 at 0, 1 at 1, first and second derivative 0 at both."""
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def _leg_offsets(points, s, vertex, sc, t_in, t_out, bs, length):
    """How far the programmed legs lie from their tangent lines at the blend points'
    arc length bs, faded in from the vertex to the blend's ends by smootherstep of
    |s - s_c| / L: added to a blend built on the tangent lines, it makes the blend meet
    a curved leg with its position, tangent and curvature (the offset is about
    kappa (s - s_c)^2 / 2, and faded by the cube of the distance it is nil at the
    middle, where the blend cuts the corner)."""
    prog = np.stack([np.interp(bs, s, points[:, k]) for k in range(3)], axis=-1)
    d = (bs - sc[:, None])[..., None]
    tangent = np.where(d < 0, t_in[:, None, :], t_out[:, None, :])
    line = vertex[:, None, :] + d * tangent
    x = np.clip(np.abs(d[..., 0]) / np.maximum(length[:, None], 1e-300), 0.0, 1.0)
    return _smootherstep(x)[..., None] * (prog - line)


def round_corners(points, s, corner_index, t_in, t_out, theta, depth, len_prev, len_next, kappa, curved_offset):
    """Replace the polyline around each corner by its blend.

    points (N, 3), s (N,) increasing arc-length position of each point; corner_index:
    indices into points of the corner vertices; t_in / t_out: unit tangents arriving at
    and leaving each corner; theta: their turn angles; depth: the blend depth d (mm);
    len_prev / len_next: lengths of the blocks either side; kappa: the larger of their
    curvatures at the corner; curved_offset: the CURVED_SHARE of the tolerance (mm).

    Returns (points', s', excess', spans, length): excess' is, per new point, how far it may
    lie from the programmed path (the blend's deviation for blend points, 0 elsewhere);
    spans (K, BLEND_KNOTS) holds s at evenly spaced points of each blend, T1 to T2, for the blends
    that cut the corner by at least ``KNOT_DEPTH`` of ``depth`` (the fit puts knots
    there: a cubic span wider than the blend would ring beside it), empty otherwise;
    length (K,) the blends' tangent lengths L (mm).
    """
    n = points.shape[0]
    if corner_index.size == 0:
        return points, s, np.zeros(n), np.zeros((0, BLEND_KNOTS)), np.zeros(0)
    length, actual = blend_geometry(theta, depth, len_prev, len_next, kappa, curved_offset)
    vertex = points[corner_index]
    sc = s[corner_index]
    lo, hi = sc - length, sc + length
    eps = 1e-12 * max(1.0, float(s[-1]))
    j = np.searchsorted(lo - eps, s, side="right") - 1
    inside = (j >= 0) & (s < hi[np.maximum(j, 0)] + eps)
    bp, phi = blend_points(vertex, t_in, t_out, theta, length)
    bs = lo[:, None] + phi * (hi - lo)[:, None]
    if np.any(kappa > 0):
        bp = bp + _leg_offsets(points, s, vertex, sc, t_in, t_out, bs, length) * (kappa > 0)[:, None, None]
    be = np.broadcast_to(actual[:, None], phi.shape)
    keep = ~inside
    all_p = np.concatenate([points[keep], bp.reshape(-1, 3)])
    all_s = np.concatenate([s[keep], bs.reshape(-1)])
    all_e = np.concatenate([np.zeros(int(keep.sum())), be.reshape(-1)])
    order = np.argsort(all_s, kind="stable")
    big = actual >= KNOT_DEPTH * depth
    q = np.linspace(0.0, 1.0, BLEND_KNOTS)
    spans = lo[big, None] + q[None, :] * (hi - lo)[big, None]
    return all_p[order], all_s[order], all_e[order], spans, length
