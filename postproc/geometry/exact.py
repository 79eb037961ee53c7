"""Exact pieces: where the fitted cubic B-spline must equal a programmed polynomial.

G1 lines, G5 cubic Beziers and G5.1 quadratic Beziers are polynomials of degree at most
3 in their own parameter; with the segment's parameter u affine in that parameter they
are cubics in u, and a cubic B-spline represents them with no error at all.  An
:class:`ExactPiece` is such a polynomial on an interval [lo, hi] of u, in powers of the
local variable w = (u - origin) / scale.

Control points (de Boor, "B(asic)-spline basics", the blossom / polar form): a cubic
B-spline with knots t equals the cubic p on the knot span [t_i, t_{i+1}] exactly when
its control points c_{i-3} .. c_i are the blossom values

    c_j = P(t_{j+1}, t_{j+2}, t_{j+3}),                                           (B1)

P the symmetric multi-affine form of p with P(x, x, x) = p(x): for
p(w) = a0 + a1 w + a2 w^2 + a3 w^3,

    P(w1, w2, w3) = a0 + a1 (w1 + w2 + w3) / 3 + a2 (w1 w2 + w1 w3 + w2 w3) / 3 + a3 w1 w2 w3.  (B2)

So for every knot span inside a piece, :func:`control_points` holds those four control
points at (B1); the fit (``jerkpost.postproc.geometry.fit``) solves for the others.  Two
pieces whose spans share a control point must agree on it: they meet C2 (same
polynomial jet at the joint) or are at least three knot spans apart
(:func:`gap_knots` makes room).  Knots inside a piece are harmless (the curve stays the
polynomial) but useless, so the fit puts none there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

K = 3
#: Knot spans at least between two exact pieces that do not meet C2: 3 keep them from
#: sharing a control point, the 4th gives the fit one control point of its own.
GAP_SPANS = 4
#: Piece ends this close to 0 or 1 (in u) are the curve's ends, not knots.
END_EPS = 1e-12


@dataclass(frozen=True, eq=False)
class ExactPiece:
    """p(u) = sum_k coeffs[k] w^k, w = (u - origin) / scale, on lo <= u <= hi."""

    lo: float
    hi: float
    origin: float
    scale: float
    coeffs: np.ndarray  # (4, 3) ascending powers of w

    def __call__(self, u) -> np.ndarray:
        w = (np.asarray(u, dtype=float) - self.origin) / self.scale
        c = self.coeffs
        return ((c[3] * w[..., None] + c[2]) * w[..., None] + c[1]) * w[..., None] + c[0]

    def derivative(self, u, nu: int) -> np.ndarray:
        """d^nu p / du^nu at u (nu = 1, 2)."""
        w = (np.asarray(u, dtype=float) - self.origin) / self.scale
        c = self.coeffs
        if nu == 1:
            d = (3 * c[3] * w[..., None] + 2 * c[2]) * w[..., None] + c[1]
        else:
            d = 6 * c[3] * w[..., None] + 2 * c[2]
        return d / self.scale**nu

    def mapped(self, alpha: float, beta: float) -> "ExactPiece":
        """The same curve under the new parameter u' = alpha u + beta."""
        return ExactPiece(alpha * self.lo + beta, alpha * self.hi + beta, alpha * self.origin + beta,
                          alpha * self.scale, self.coeffs)

    def restricted(self, lo: float, hi: float) -> "ExactPiece":
        return ExactPiece(lo, hi, self.origin, self.scale, self.coeffs)


def line_piece(lo: float, hi: float, p_lo: np.ndarray, p_hi: np.ndarray) -> ExactPiece:
    """The line through p_lo at u = lo and p_hi at u = hi, affine in u."""
    return ExactPiece(lo, hi, lo, hi - lo, np.stack([p_lo, p_hi - p_lo, np.zeros(3), np.zeros(3)]))


def bezier_piece(lo: float, hi: float, u0: float, u1: float, control: np.ndarray) -> ExactPiece:
    """The Bezier curve with ``control`` (3 or 4 points: quadratic or cubic) run with
    its parameter s = (u - u0) / (u1 - u0), on [lo, hi]."""
    c = np.asarray(control, dtype=float)
    if c.shape[0] == 3:  # degree elevation: a quadratic is a cubic (Farin, ch. 5)
        c = np.stack([c[0], (c[0] + 2 * c[1]) / 3, (2 * c[1] + c[2]) / 3, c[2]])
    # Bernstein to power basis
    a0 = c[0]
    a1 = 3 * (c[1] - c[0])
    a2 = 3 * (c[2] - 2 * c[1] + c[0])
    a3 = c[3] - 3 * c[2] + 3 * c[1] - c[0]
    return ExactPiece(lo, hi, u0, u1 - u0, np.stack([a0, a1, a2, a3]))


def joins_c2(a: ExactPiece, b: ExactPiece, u: float, reach: float, eps: float) -> bool:
    """Whether piece a ends and piece b starts at u with the same position, first and
    second derivative, to eps (mm) over a parameter reach (the derivatives scaled by
    reach and reach^2): then they can share control points."""
    d0 = np.linalg.norm(a(u) - b(u))
    d1 = np.linalg.norm(a.derivative(u, 1) - b.derivative(u, 1)) * reach
    d2 = np.linalg.norm(a.derivative(u, 2) - b.derivative(u, 2)) * reach**2
    return bool(max(d0, d1, d2) <= eps)


def control_points(t: np.ndarray, pieces: list[ExactPiece], eps: float = 0.0):
    """Indices and values (B1) of the control points the exact pieces hold, for the
    clamped knots t; where two pieces disagree on a control point by more than eps
    the later one's value is kept (the caller keeps such pieces apart)."""
    n = t.size - K - 1
    if not pieces:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    lo = np.array([p.lo for p in pieces])
    hi = np.array([p.hi for p in pieces])
    i = np.arange(K, n)
    a, b = t[i], t[i + 1]
    live = b > a
    i, a, b = i[live], a[live], b[live]
    width = max(float(t[-1] - t[0]), 1e-300)
    tol = 1e-12 * width
    k = np.searchsorted(lo, a + tol, side="right") - 1
    inside = (k >= 0) & (b <= hi[np.maximum(k, 0)] + tol) & (a >= lo[np.maximum(k, 0)] - tol)
    i, k = i[inside], k[inside]
    if i.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 3))
    j = (i[:, None] - K + np.arange(K + 1)[None, :]).ravel()
    owner = np.repeat(k, K + 1)
    origin = np.array([p.origin for p in pieces])[owner]
    scale = np.array([p.scale for p in pieces])[owner]
    coeffs = np.stack([p.coeffs for p in pieces])[owner]
    w = (np.stack([t[j + 1], t[j + 2], t[j + 3]], axis=1) - origin[:, None]) / scale[:, None]
    e1 = w.sum(axis=1) / 3.0
    e2 = (w[:, 0] * w[:, 1] + w[:, 0] * w[:, 2] + w[:, 1] * w[:, 2]) / 3.0
    e3 = w.prod(axis=1)
    vals = coeffs[:, 0] + e1[:, None] * coeffs[:, 1] + e2[:, None] * coeffs[:, 2] + e3[:, None] * coeffs[:, 3]
    # one value per control point: the last piece's (pieces are in u order)
    order = np.lexsort((owner, j))
    j, vals = j[order], vals[order]
    last = np.r_[j[1:] != j[:-1], True]
    return j[last], vals[last]


def gap_knots(pieces: list[ExactPiece], joined: list[bool], interior: np.ndarray, min_gap: float = 0.0) -> np.ndarray:
    """The interior knots with the ends of every piece added, those strictly inside a
    piece or closer than min_gap to a piece's end dropped, and every gap between consecutive pieces that do not meet C2
    (``joined[k]`` False for pieces k, k + 1) holding at least GAP_SPANS knot spans
    (evenly spaced knots added where it holds fewer)."""
    if not pieces:
        return interior
    lo = np.array([p.lo for p in pieces])
    hi = np.array([p.hi for p in pieces])
    ends = np.concatenate([lo, hi])
    ends = ends[(ends > END_EPS) & (ends < 1.0 - END_EPS)]
    k = np.searchsorted(lo, interior, side="right") - 1
    inside = (k >= 0) & (interior > lo[np.maximum(k, 0)]) & (interior < hi[np.maximum(k, 0)])
    if ends.size:
        e = np.sort(ends)
        j = np.clip(np.searchsorted(e, interior), 1, e.size) - 1
        near = np.minimum(np.abs(interior - e[j]), np.abs(interior - e[np.minimum(j + 1, e.size - 1)])) < min_gap
        inside |= near
    knots = np.union1d(interior[~inside], ends)
    # gaps: before the first piece, between pieces, after the last (the curve's ends
    # are held, so an end gap needs room as much as an inner one)
    g_lo = np.concatenate([[0.0], hi])
    g_hi = np.concatenate([lo, [1.0]])
    need = np.concatenate([[lo[0] > END_EPS], ~np.asarray(joined, dtype=bool), [hi[-1] < 1.0 - END_EPS]])
    extra = []
    for a, b, want in zip(g_lo, g_hi, need):
        if not want or not b > a:
            continue
        count = np.count_nonzero((knots > a) & (knots < b)) + 1
        if count < GAP_SPANS:
            extra.append(np.linspace(a, b, GAP_SPANS + 1)[1:-1])
    if extra:
        knots = np.union1d(knots, np.concatenate(extra))
    return knots


def inside_pieces(u: np.ndarray, pieces: list[ExactPiece]) -> np.ndarray:
    """Booleans: which u lie strictly inside a piece."""
    if not pieces:
        return np.zeros(np.shape(u), dtype=bool)
    lo = np.array([p.lo for p in pieces])
    hi = np.array([p.hi for p in pieces])
    k = np.searchsorted(lo, u, side="right") - 1
    return (k >= 0) & (u > lo[np.maximum(k, 0)]) & (u < hi[np.maximum(k, 0)])
