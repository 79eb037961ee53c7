"""The planner's rows on b(u) = v^2, at points of the grid (see :mod:`.kernels` for
the array layout, :mod:`.profile` for the unknowns).

With v = sqrt(b), a = b'/2 and s = sqrt(b) b''/2, the axis quantities of paper eq. (5)
are, for each axis k,

    velocity       r_k' sqrt(b)                                       |.| <= V_k
    acceleration   r_k'' b + r_k' b' / 2                              |.| <= A_k   (linear)
    jerk           sqrt(b) (r_k''' b + 1.5 r_k'' b' + 0.5 r_k' b'')   |.| <= J_k

and the path constraints (boxes on b)

    feed           |r'| sqrt(b) <= F(u)             ->  b <= F^2 / |r'|^2
    chord error    |r'|^2 b Ts^2 kappa / 8 <= eps   ->  b <= 8 eps / (Ts^2 kappa |r'|^2)
    velocity       b <= (V_k / |r_k'|)^2

Points: on every interior interval j, the RHO with the path derivatives of the
interval's own polynomial piece (one-sided at knots: VSC2).  The jerk rows are
written at all of them (b'' jumps at nodes, so both sides of a node have one); the
acceleration rows and the boxes at rho = 0, 1/4, 1/2, 3/4 (and at rho = 1 on the
last interior interval), since b, b', r', r'' are continuous at nodes, the time
weights at rho = 0, 1/2; each box
with a tangent row b(rho) + b'(rho) h / 4 <= U (the least box over the stretch to the
next box point): with b(rho) <= U at both ends of a stretch, b <= U holds on the
whole stretch whether b is convex (below its chord) or concave (below its tangent).
An axis whose jerk and speed limits keep its acceleration below its limit anyway
(:func:`acceleration_free`) has no acceleration rows.  The time proxy is Simpson's rule for
integral du / sqrt(b) on each interior interval plus 3 h / sqrt(b_1) and
3 h / sqrt(b_{N-1}) for the start and end pieces (exact for b = K u^(4/3)).

The start piece b = b_1 rho^(4/3) (rho = u / u_1) gives exact boxes on b_1: with
h = u_1, jerk b_1^(3/2) (r''' rho^2 + 2 r'' rho / h + (2/9) r' / h^2), acceleration
b_1 (r'' rho^(4/3) + (2/3) r' rho^(1/3) / h), velocity sqrt(b_1) rho^(2/3) r'
(:func:`end_piece_cap`); the end piece is its mirror image.

Every limit is planned reduced by ``margin`` and multiplied by the interval's
tightening ``factor`` (:func:`.dense_check.tightened`): J and A by f (1 - margin),
boxes on b by f^2 (1 - BOX_MARGIN) (a box binds over long cruises at the feed, where
a margin costs its full share of the time; the dense check catches a box crossed
between the rows).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..limits import AxisLimits, PathConstraints
from . import kernels
from .profile import BProfile

#: samples of the start/end piece at which its boxes are taken
END_PIECE_SAMPLES = 17
#: points per interior interval: jerk rows at all five, acceleration rows and
#: boxes at 0, 1/4, 1/2, 3/4 (and 1 on the last interval).  Measured on
#: benchmarks/bench_robust.py: with boxes at 0 and 1/2 only, the feed was crossed
#: between them by up to 9e-4 in 2,892 of 4,306 intervals (2,000 spans); with jerk
#: rows at 0, 1/2, 1 only, the jerk by up to 2e-3 in 13 of 24,313 (12,000 spans),
#: 1e-4 in 2 with all five
RHO = np.array([0.0, 0.25, 0.5, 0.75, 1.0])
#: spacing of the box points in rho (:func:`_box_rows` takes the end of a box point's
#: stretch, rho + BOX_STEP, to be the next point of RHO)
BOX_STEP = 0.25
assert np.all(np.diff(RHO) == BOX_STEP)
#: relative margin of the boxes on b (velocity, feed, chord)
BOX_MARGIN = 5e-6
#: an axis's acceleration rows are left out where its jerk and speed bound its
#: acceleration to at most this share of its limit (:func:`acceleration_free`)
ACC_FREE = 0.9


@dataclass(frozen=True)
class Rows:
    """Arrays for :mod:`.kernels` (P points, K moving axes) and the profile."""

    profile: BProfile
    base: np.ndarray
    B: np.ndarray
    w: np.ndarray
    L: np.ndarray
    Jl: np.ndarray
    A: np.ndarray
    Al: np.ndarray
    U: np.ndarray
    T: np.ndarray
    Ut: np.ndarray
    interval: np.ndarray  # (P,) grid interval of each point
    rho: np.ndarray

    @property
    def args(self):
        return (self.base, self.B, self.w, self.L, self.Jl, self.A, self.Al, self.U, self.T, self.Ut)


def derivatives(path, u, piece):
    """r', r'', r''' of ``path`` at the points ``u``, each on its polynomial ``piece``:
    ``path(u, nu, piece=piece)`` for nu = 1, 2, 3, bit for bit, in one compiled pass
    (:func:`.kernels.path_jets`; the three numpy sweeps were the largest Python cost of
    the retime of flowsnake.ngc, 2.7 of 30 s under cProfile)."""
    j = kernels.path_jets(path.coeffs, path.breaks, np.asarray(piece, dtype=np.int64),
                          np.ascontiguousarray(u, dtype=float))
    return j[0], j[1], j[2]


def acceleration_free(limits: AxisLimits, constraints: PathConstraints, moving: np.ndarray) -> np.ndarray:
    """Per axis in ``moving``: whether its acceleration limit cannot bind in any motion
    that holds its jerk and speed limits from rest to rest, with the share ACC_FREE to
    spare; such an axis gets no acceleration rows (the rows that cannot be active
    only cost Newton-step time: 24 of the 63 rows per interval).

    Bound: an axis acceleration that reaches a* from a = 0 under |j| <= J, and goes
    back to 0 (it is 0 at both rests), changes the axis velocity by at least
    a*^2 / (2 J) on each side of its peak, so a*^2 / J <= 2 V with |v_k| <= V:

        a* <= sqrt(2 J V),   V = min(V_k, largest feed)   (|v_k| <= |v| <= F).

    The dense check still measures every acceleration (:mod:`.dense_check`)."""
    fmax = np.inf if constraints.feed is None else float(np.max(constraints.feed))
    J = limits.jerk[moving]
    A = limits.acceleration[moving]
    V = np.minimum(limits.velocity[moving], fmax)
    with np.errstate(invalid="ignore"):
        return np.isfinite(J) & np.isfinite(V) & (np.sqrt(2.0 * J * V) <= ACC_FREE * A)


def box_b(limits: AxisLimits, constraints: PathConstraints, r1, r2, feed):
    """Upper bound on b at points with path derivatives r1, r2 (velocity, feed and
    chord-error boxes); inf where none binds:

        min( min_k (V_k / |r_k'|)^2,  F^2 / |r'|^2,  8 eps / (Ts^2 kappa |r'|^2) ),
        kappa = |r' x r''| / |r'|^3

    (:func:`.kernels.boxes`)."""
    r1, r2 = np.ascontiguousarray(r1, dtype=float), np.ascontiguousarray(r2, dtype=float)
    feed = np.ascontiguousarray(np.broadcast_to(np.asarray(feed, dtype=float), r1.shape[:1]))
    return kernels.boxes(r1, r2, feed, *_box_constants(limits, constraints))


def _box_constants(limits, constraints):
    """(V per axis, 8 eps or inf, Ts^2) as :mod:`.kernels`' boxes take them."""
    V = np.ascontiguousarray(limits.velocity, dtype=float)
    if constraints.chord_error is None:
        return V, np.inf, 0.0
    return V, 8 * float(constraints.chord_error), float(constraints.period) ** 2


def _box_rows(path, limits, constraints, grid, j, rho, piece, feed, r1, r2):
    """The box of :func:`box_b` at each point, and its least value over the stretch
    [rho, rho + BOX_STEP] to the next box point (sampled at its ends and middle, each
    with the point's own feed).  ``r1``, ``r2``: the path's derivatives at the points;
    the points come RHO by RHO per interval, so the end rho + BOX_STEP of a stretch is
    the next point (at rho = 1, clipped to the point itself) and only the middles are
    evaluated here (:func:`.kernels.box_rows`)."""
    h = grid[j + 1] - grid[j]
    rr = np.clip(rho + 0.5 * BOX_STEP, 0.0, 1.0)
    u = np.where(rr == 1.0, grid[j + 1], grid[j] + rr * h)
    m1, m2, _ = derivatives(path, u, piece)
    return kernels.box_rows(r1, r2, m1, m2, rho < 1.0, np.ascontiguousarray(feed, dtype=float),
                            *_box_constants(limits, constraints))


def end_piece_cap(path, limits, constraints, h: float, at_end: bool, factor: float) -> float:
    """Largest b_1 (b_{N-1}) for which the start (end) piece of length h holds every
    limit at END_PIECE_SAMPLES points (limits times ``factor``)."""
    rho = np.linspace(0.0, 1.0, END_PIECE_SAMPLES)
    sg = -1.0 if at_end else 1.0
    u = 1.0 - rho * h if at_end else rho * h
    piece = path.piece_index(np.full(rho.shape, 1.0 - 0.5 * h if at_end else 0.5 * h))
    r1, r2, r3 = derivatives(path, u, piece)
    rr = rho[:, None]
    g = r3 * rr**2 + sg * 2.0 * r2 * rr / h + (2.0 / 9.0) * r1 / h**2
    acc = r2 * rr ** (4.0 / 3.0) + sg * (2.0 / 3.0) * r1 * np.cbrt(rr) / h
    with np.errstate(divide="ignore", invalid="ignore"):
        cap = np.min((factor * limits.jerk / np.abs(g)) ** (2.0 / 3.0))
        cap = min(cap, np.min(factor * limits.acceleration / np.abs(acc)))
        feed = constraints.feed_at(u, "left" if at_end else "right")
        box = box_b(limits, constraints, r1, r2, feed) * factor**2
        cap = min(cap, np.min(box[1:] / rho[1:] ** (4.0 / 3.0)))
    return float(cap) if np.isfinite(cap) and cap > 0 else np.inf


def build_rows(path, limits: AxisLimits, constraints: PathConstraints, grid: np.ndarray,
               factor: np.ndarray, margin: float) -> Rows:
    """Rows of the planner on ``grid`` (see the module docstring)."""
    prof = BProfile(grid)
    N = prof.N
    h = prof.h
    moving = np.nonzero(path.moving_axes() & np.isfinite(limits.jerk))[0]
    j = np.repeat(np.arange(1, N - 1), RHO.size)
    rho = np.tile(RHO, N - 2)
    basis = prof.basis(j, rho)
    u = np.where(rho == 1.0, grid[j + 1], grid[j] + rho * h[j])
    piece = path.piece_index(0.5 * (grid[j] + grid[j + 1]))
    r1, r2, r3 = derivatives(path, u, piece)
    r1m, r2m, r3m = r1[:, moving], r2[:, moving], r3[:, moving]
    box_only = (rho == 0.25) | (rho == 0.75)
    f = factor * (1.0 - margin)
    fb = factor * np.sqrt(1.0 - BOX_MARGIN)
    fb_node = np.where(rho == 0.0, np.minimum(fb[j - 1], fb[j]),
                       np.where(rho == 1.0, np.minimum(fb[j], fb[j + 1]), fb[j]))
    # node rows (acceleration, boxes) take the lower factor of the two intervals
    f_here = f[j]
    f_node = np.where(rho == 0.0, np.minimum(f[j - 1], f[j]), np.where(rho == 1.0, np.minimum(f[j], f[j + 1]), f[j]))
    L = (r3m[:, :, None] * basis.B[:, None, :] + 1.5 * r2m[:, :, None] * basis.D[:, None, :]
         + 0.5 * r1m[:, :, None] * basis.C[:, None, :])
    Jl = limits.jerk[moving][None, :] * f_here[:, None]
    Acc = r2m[:, :, None] * basis.B[:, None, :] + 0.5 * r1m[:, :, None] * basis.D[:, None, :]
    node_rows = ((rho < 1.0) | (j == N - 2)) & ~box_only
    Al = np.where((node_rows | box_only)[:, None], limits.acceleration[moving][None, :] * f_node[:, None], np.inf)
    Al = np.where((np.isfinite(limits.acceleration[moving]) & ~acceleration_free(limits, constraints, moving))[None, :],
                  Al, np.inf)
    feed = np.where(rho == 0.0,
                    np.minimum(constraints.feed_at(u, "left"), constraints.feed_at(u, "right")),
                    np.where(rho == 1.0, np.minimum(constraints.feed_at(u, "left"),
                                                    constraints.feed_at(u, "right")),
                             constraints.feed_at(u)))
    U, U_ahead = _box_rows(path, limits, constraints, grid, j, rho, piece, feed, r1, r2)
    boxed = node_rows | box_only
    U = np.where(boxed, U * fb_node**2, np.inf)
    # tangent rows: b + b' BOX_STEP h at each box point below rho = 1 (b <= U on the
    # stretch to the next box point, whether b is convex or concave there)
    T = basis.B + basis.D * (BOX_STEP * h[j])[:, None]
    Ut = np.where(boxed & (rho < 1.0), U_ahead * fb[j] ** 2, np.inf)
    first, last = 0, rho.size - 1
    U[first] = min(U[first], end_piece_cap(path, limits, constraints, h[0], False, f[0]))
    U[last] = min(U[last], end_piece_cap(path, limits, constraints, h[-1], True, f[-1]))
    w = np.where(rho == 0.5, 4.0 * h[j] / 6.0, np.where(node_rows, h[j] / 6.0, 0.0))
    w = np.where(rho == 0.0, w + np.where(j == 1, 3.0 * h[0], h[j - 1] / 6.0), w)
    w[last] += 3.0 * h[-1]
    return Rows(prof, basis.base.astype(np.int64), np.ascontiguousarray(basis.B), w,
                np.ascontiguousarray(L), np.ascontiguousarray(Jl), np.ascontiguousarray(Acc),
                np.ascontiguousarray(Al), np.ascontiguousarray(U), np.ascontiguousarray(T),
                np.ascontiguousarray(Ut), j, rho)
