"""A certified lower bound on the time of any plan that holds the limits.

Two bounds, each valid for every motion along the path that starts and ends at rest
and holds the limits everywhere (the returned plan is one of them, so T >= T_lower;
docs/design/robust-engine.md gives the argument in full):

* ``T_axes`` (:func:`axis_bound`): each axis alone.  Split x_k(u) at the zeros of
  r_k' where it changes sign.  On each monotone piece the axis covers D = |dx_k|
  with axis velocity 0 at both ends (r_k' = 0 there, or the path end), and the
  pieces are traversed in disjoint time intervals.  A 1-D motion with |x'''| <= J
  that covers D in time tau with x' = 0 at both ends has x'' free at an interior
  extremum; max D is c J tau^3 with c = 1/12 (both accelerations free: x' <=
  J t (tau - t) / 2 by comparison), c = C_ONE_FREE (one end at rest, x'' = 0 there;
  one switch of the jerk), 1/32 (both at rest: the S-curve).  With acceleration and
  velocity limits also tau >= 2 sqrt(D / A) and tau >= D / V; a piece from rest to
  rest gets the exact S-curve time.  T_axes = max over axes of the sum over pieces.
  An axis moves no faster than the path, so the largest feed caps V_k too.  An affine
  line is 1-D under the path limits: its S-curve time is the bound (and the plan).
* ``T_accel`` (:func:`envelope_bound`): the acceleration, velocity and feed rows
  without jerk.  On each grid interval, interval bounds of r_k' and r_k'' (Taylor
  at the midpoint with every higher term bounded) give an upper bound W_i on
  sup b over the interval of any feasible b: the velocity and feed boxes
  (b <= V_k^2 / min r_k'^2, b <= F^2 / min |r'|^2), and where r_k' keeps its sign,
  the acceleration row bounds the growth of b, b' <= 2 (A_k + c_k W) / m_k
  (m_k = min |r_k'|, c_k from the range of r_k''), forward from rest at u = 0 and
  backward from rest at u = 1 (:func:`.kernels.envelope`).  Then
  T >= sum_i h_i / sqrt(W_i).  The chord-error box b <= 8 eps |r'| / (Ts^2 |r' x r''|)
  enters the same way, bounded over each interval by interval arithmetic
  (:func:`_chord_box`; without it a spiral at --chord-error 1e-9 read a gap of 121).
  It tends to the acceleration-only optimum's tangential part as the grid is refined;
  it omits the centripetal coupling (a relaxation: still a bound).

T_lower = max(T_axes, T_accel).  Floating-point rounding is the only approximation.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import factorial

import numpy as np

from ..scurve import SCurve, line_limits
from ..tolerances import STILL_VELOCITY_RTOL
from .grid import even_points

#: max of integral x' over [0, 1] with x'(0) = x''(0) = 0, x'(1) = 0, |x'''| <= 1:
#: jerk +1 until t1 = 1 - 1/sqrt(2), then -1 (checked against an LP: 0.0488155)
_T1 = 1.0 - 2.0**-0.5
C_ONE_FREE = _T1**3 / 6 + (1 - _T1) * _T1**2 / 2 + _T1 * (1 - _T1) ** 2 / 2 - (1 - _T1) ** 3 / 6
C_BOTH_FREE = 1.0 / 12.0


@dataclass(frozen=True)
class LowerBound:
    """T_lower = max(T_axes, T_accel) (module docstring)."""

    T_axes: float
    T_accel: float

    @property
    def T_lower(self) -> float:
        return max(self.T_axes, self.T_accel)


#: the bound's grid: these many even intervals, and geometric ladders of END_LADDER
#: points from 1e-10 to END_REACH at both ends (where b -> 0 and the per-interval
#: bound is loosest: on a line with A and V, 4,096 even intervals give 0.986 of the
#: acceleration-only time, with the ladders 0.998)
EVEN_INTERVALS = 4096
END_LADDER = 400
END_REACH = 0.05
#: each span between two given nodes is split in this many parts (the interval
#: bounds of r' and r'' tighten with the width; with the knots alone, the
#: 100,000-block program's bound fell from 7,189 to 7,180 s)
NODE_PARTS = 2


def bound_grid(nodes=None) -> np.ndarray:
    """The grid of :func:`lower_bound`: ``nodes`` (e.g. the knots) and the midpoint
    between each two of them (NODE_PARTS), even intervals and the end ladders."""
    e = np.geomspace(1e-10, END_REACH, END_LADDER)
    parts = [np.linspace(0.0, 1.0, EVEN_INTERVALS + 1), e, 1.0 - e]
    if nodes is not None:
        n = np.unique(np.asarray(nodes, dtype=float))
        parts.append(n)
        parts.append(even_points(n[:-1], n[1:], np.full(n.size - 1, NODE_PARTS)))
    return np.unique(np.clip(np.concatenate(parts), 0.0, 1.0))


def lower_bound(path, limits, constraints, grid, line_direction=None) -> LowerBound:
    """Both bounds on ``grid``.  For an affine line (``line_direction`` = p1 - p0, one
    feed) the motion is 1-D under the path limits of :func:`.scurve.line_limits`,
    whose time-optimal rest-to-rest motion is the S-curve: T_axes is its time."""
    if line_direction is not None:
        feed = float(np.max(constraints.feed)) if constraints.feed is not None else np.inf
        V, A, J = line_limits(line_direction, limits.velocity, limits.acceleration, limits.jerk, feed)
        return LowerBound(SCurve.plan(float(np.linalg.norm(line_direction)), V, A, J).duration, 0.0)
    return LowerBound(axis_bound(path, limits, constraints), envelope_bound(path, limits, constraints, grid))


# -- each axis alone -------------------------------------------------------------------
def _roots_in_pieces(path, k):
    """u of the roots of r_k' in the pieces (0 <= w <= width), unsorted: the
    quadratic formula on every piece at once for degree <= 3, numpy.roots per piece
    for higher degrees."""
    c = path.coeffs[:, :, k]
    deg = c.shape[1] - 1
    lo, width = path.breaks[:-1], np.diff(path.breaks)
    if deg <= 1:
        return np.zeros(0)
    dc = c[:, 1:] * np.arange(1, deg + 1)  # r_k' in the local variable, ascending powers
    if deg <= 3:
        c0, c1 = dc[:, 0], dc[:, 1]
        c2 = dc[:, 2] if deg == 3 else np.zeros_like(c0)
        out = []
        lin = c2 == 0
        with np.errstate(divide="ignore", invalid="ignore"):
            out.append(np.where(lin & (c1 != 0), lo - c0 / c1, np.nan))
            disc = c1 * c1 - 4.0 * c2 * c0
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            # the stable pair of roots: q = -(c1 + sign(c1) sq) / 2, w = q / c2, c0 / q
            q = -0.5 * (c1 + np.where(c1 >= 0, 1.0, -1.0) * sq)
            out.append(np.where(~lin, lo + q / c2, np.nan))
            out.append(np.where(~lin & (q != 0), lo + c0 / q, np.nan))
        w = np.stack(out, axis=1) - lo[:, None]
        ok = np.isfinite(w) & (w >= 0) & (w <= width[:, None])
        return (lo[:, None] + w)[ok]
    roots = []
    for i in np.nonzero(np.any(dc != 0, axis=1))[0]:
        for r in np.roots(dc[i, ::-1]):
            if abs(r.imag) < 1e-12 and 0 <= r.real <= width[i]:
                roots.append(lo[i] + r.real)
    return np.array(roots)


def _extrema(path, k):
    """u of the sign changes of r_k' (the interior extrema of x_k), sorted.  The
    candidates are the roots in the pieces and the breaks (closer ones than 1e-12
    merged); the sign of r_k' is taken at the middle of every stretch between
    candidates, and a candidate is an extremum where the last nonzero signs on its two
    sides differ.  A stretch where |r_k'| is below STILL_VELOCITY_RTOL of its largest over the stretches
    counts as still (sign 0): rounding noise there does not split the axis.  Leaving
    out an extremum only weakens the bound (the pieces on its two sides are then one,
    which covers at least their net distance), so it stays a bound."""
    # the interior breaks too: a root of r_k' at a break (an axis reversing at a knot,
    # as at a raster's turns) lies on the edge of both pieces, and rounding can put it
    # just outside both (found in neither: two of blur_torus.ngc's Z reversals, 18 mm of
    # travel, were lost so in one build and found in another); the sign test below keeps
    # a break only where r_k' changes sign across it
    cand = np.unique(np.concatenate([_roots_in_pieces(path, k), path.breaks[1:-1]]))
    cand = cand[(cand > 0.0) & (cand < 1.0)]
    if cand.size == 0:
        return cand
    cand = cand[np.concatenate([[True], np.diff(cand) > 1e-12])]
    edges = np.concatenate([[0.0], cand, [1.0]])
    vel = path(0.5 * (edges[:-1] + edges[1:]), 1)[:, k]
    sign = np.sign(np.where(np.abs(vel) > STILL_VELOCITY_RTOL * np.max(np.abs(vel)), vel, 0.0))
    # carry the last nonzero sign forward over stretches where the axis stands still
    idx = np.where(sign != 0, np.arange(sign.size), 0)
    np.maximum.accumulate(idx, out=idx)
    carried = sign[idx]
    return cand[carried[:-1] * sign[1:] < 0]


def _piece_times(D, J, A, V) -> np.ndarray:
    """Least time of each monotone piece (module docstring, T_axes): the first starts
    from rest, the last ends at rest (a single piece from rest to rest: the S-curve)."""
    n = D.size
    if n == 1:
        return np.array([SCurve.plan(D[0], V, A, J).duration if D[0] > 0 else 0.0])
    c = np.full(n, C_BOTH_FREE)
    c[0] = c[-1] = C_ONE_FREE
    t = (D / (c * J)) ** (1.0 / 3.0)
    if np.isfinite(A):
        t = np.maximum(t, 2.0 * np.sqrt(D / A))
    if np.isfinite(V):
        t = np.maximum(t, D / V)
    return np.where(D > 0, t, 0.0)


def axis_bound(path, limits, constraints) -> float:
    """T_axes of the module docstring; an axis moves no faster than the path, so the
    largest programmed feed caps every axis velocity too."""
    fmax = float(np.max(constraints.feed)) if constraints.feed is not None else np.inf
    best = 0.0
    for k in np.nonzero(path.moving_axes() & np.isfinite(limits.jerk))[0]:
        e = np.concatenate([[0.0], _extrema(path, k), [1.0]])
        x = path(e)[:, k]
        D = np.abs(np.diff(x))
        V = min(float(limits.velocity[k]), fmax)
        # summed in order, one piece after the other (not numpy's pairwise sum)
        T = sum(_piece_times(D, limits.jerk[k], limits.acceleration[k], V).tolist())
        best = max(best, T)
    return float(best)


# -- acceleration, velocity and feed rows ----------------------------------------------
def _ranges(path, grid, orders=(1, 2)):
    """For each nu of ``orders``, per interval and axis, (lower, upper) bounds of
    d^nu r / du^nu over the interval and its value at the midpoint: Taylor at the
    midpoint, every higher term bounded by its magnitude (each derivative evaluated
    once for all of them)."""
    mid = 0.5 * (grid[:-1] + grid[1:])
    half = 0.5 * np.diff(grid)
    piece = path.piece_index(mid)
    from .rows import derivatives  # numba, on first use (a straight line never gets here)

    d = dict(zip((1, 2, 3), derivatives(path, mid, piece)))  # one compiled pass, bit for bit
    d.update({nu: path(mid, nu, piece=piece) for nu in range(min(orders), max(path.degree, max(orders)) + 1)
              if nu not in d})
    out = []
    for nu in orders:
        centre = d[nu]
        slack = np.zeros_like(centre)
        for p in range(1, path.degree - nu + 1):
            slack += np.abs(d[nu + p]) * (half[:, None] ** p / factorial(p))
        out.append((centre - slack, centre + slack, centre))
    return out


def _interval_product(alo, ahi, blo, bhi):
    """Bounds of a b over a in [alo, ahi], b in [blo, bhi]."""
    c = np.stack([alo * blo, alo * bhi, ahi * blo, ahi * bhi])
    return c.min(axis=0), c.max(axis=0)


def _chord_box(lo1, hi1, lo2, hi2, constraints):
    """Per interval, an upper bound on the chord-error box b <= 8 eps |r'| / (Ts^2
    |r' x r''|) (kappa |r'|^2 = |r' x r''| / |r'|) over the interval: |r'| at most the
    norm of the components' largest magnitudes, |r' x r''| at least the norm of each
    cross component's distance from 0 (interval arithmetic on the component ranges);
    inf where that can be 0."""
    r1max = np.sqrt(np.sum(np.maximum(np.abs(lo1), np.abs(hi1)) ** 2, axis=1))
    dist2 = np.zeros(lo1.shape[0])
    for i, j in ((1, 2), (2, 0), (0, 1)):  # (r' x r'')_k = r'_i r''_j - r'_j r''_i
        plo, phi = _interval_product(lo1[:, i], hi1[:, i], lo2[:, j], hi2[:, j])
        qlo, qhi = _interval_product(lo1[:, j], hi1[:, j], lo2[:, i], hi2[:, i])
        lo, hi = plo - qhi, phi - qlo
        dist2 += np.maximum(0.0, np.maximum(lo, -hi)) ** 2
    cross = np.sqrt(dist2)
    ts2 = float(constraints.period) ** 2
    return np.where(cross > 0, 8.0 * float(constraints.chord_error) * r1max / (ts2 * cross), np.inf)


def envelope_bound(path, limits, constraints, grid) -> float:
    """T_accel of the module docstring on ``grid``."""
    grid = np.asarray(grid, dtype=float)
    h = np.diff(grid)
    (lo1, hi1, c1), (lo2, hi2, _) = _ranges(path, grid)
    m = np.where(lo1 * hi1 > 0, np.minimum(np.abs(lo1), np.abs(hi1)), 0.0)  # min |r_k'|
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        box = np.min(np.where(m > 0, (limits.velocity / m) ** 2, np.inf), axis=1)
        speed2 = np.sum(m**2, axis=1)
        feed = constraints.feed_at(0.5 * (grid[:-1] + grid[1:]))
        box = np.minimum(box, np.where(speed2 > 0, feed**2 / speed2, np.inf))
        if constraints.chord_error is not None:
            box = np.minimum(box, _chord_box(lo1, hi1, lo2, hi2, constraints))
        A = limits.acceleration[None, :]
        ok = (m > 0) & np.isfinite(A)
        slope_a = np.where(ok, 2.0 * A / m, np.inf)
        fwd_c = np.where(ok, 2.0 * np.where(c1 > 0, np.maximum(0.0, -lo2), np.maximum(0.0, hi2)) / m, 0.0)
        bwd_c = np.where(ok, 2.0 * np.where(c1 < 0, np.maximum(0.0, -lo2), np.maximum(0.0, hi2)) / m, 0.0)
    box = np.where(np.isnan(box), np.inf, box)
    W = box.copy()
    if np.any(np.isfinite(slope_a)):
        from . import kernels  # numba, on first use

        W = np.minimum(W, kernels.envelope(h, box, slope_a, fwd_c))
        W = np.minimum(W, kernels.envelope(h[::-1].copy(), box[::-1].copy(), slope_a[::-1].copy(),
                                           bwd_c[::-1].copy())[::-1])
    with np.errstate(divide="ignore"):
        return float(np.sum(h / np.sqrt(W)))
