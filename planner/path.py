"""Tool paths as piecewise polynomials with explicit knots.

A segment's path is r(u) = (x(u), y(u), z(u)), 0 <= u <= 1, C2 overall and a
polynomial on each knot span (paper, section 2.1: "each segment of the curve is
infinitely differentiable").  The knots are where r''' may jump: the paper's VSC2
sections (section 3.3).  The geometry stage produces cubic B-splines; tests may feed
any piecewise polynomial of degree <= 5, such as the paper's (u, u^2).

The object follows ``scipy.interpolate.BSpline``: small, immutable, vectorised
``__call__(u, nu)`` of shape ``u.shape + (3,)``, and ``derivative(nu)`` returning a new
object.
"""

from __future__ import annotations

import sys

import numpy as np

from .errors import PathError
from .quadrature import arc_length
from .tolerances import KNOT_MERGE_TOL, STILL_AXIS_TOL, UNIT_INTERVAL_TOL

AXES = ("X", "Y", "Z")
N_AXES = 3

#: positions at this many points or more are computed by the robust engine's compiled
#: loop (:func:`jerkpost.planner.robust.kernels.path_points`, bit for bit the numpy
#: sum below) when a curve has loaded it already: a run that fits curves always has,
#: a program of straight lines never loads numba for it.  The self-check of the
#: 100,000-block program evaluates 524,000 points: 0.074 s in numpy under cProfile.
#: Likewise :meth:`PiecewisePolyPath.from_bspline`'s Taylor coefficients
#: (:func:`jerkpost.planner.robust.kernels.span_taylor`, bit for bit :func:`_span_taylor`:
#: 0.2-0.3 ms a call in numpy however small the curve).
COMPILED_POINTS = 4096
_KERNELS = __name__.rsplit(".", 1)[0] + ".robust.kernels"


def _readonly(a: np.ndarray) -> np.ndarray:
    """A read-only copy: the caller's array is never frozen, nor shared."""
    a = np.array(a, dtype=float, order="C", copy=True)
    a.setflags(write=False)
    return a


def _span_taylor(t: np.ndarray, c: np.ndarray, k: int, spans: np.ndarray) -> np.ndarray:
    """Taylor coefficients f^(p)(t_i+) / p!, p = 0..k, of the B-spline (t, c, k) at the
    left end t_i of each knot span i in ``spans`` (t_i < t_(i+1)), shape
    (spans, k + 1, axes): the span's polynomial in ascending powers of u - t_i.

    The p-th derivative is the degree k - p B-spline on the same knots with the
    control points (de Boor, A Practical Guide to Splines, ch. X: the derivative of a
    spline in B-form)

        c_j^(p) = (k - p + 1) (c_j^(p-1) - c_(j-1)^(p-1)) / (t_(j+k-p+1) - t_j),

    and its value at t_i on span i is de Boor's recursion (ibid.: evaluation) on
    c_(i-k+p) .. c_i^(p) (the other control points do not reach the span).  Vectorised
    over the spans; equal to scipy's ``PPoly.from_spline`` to 1.7e-16 relative on 200
    random splines of degree 1-5 (tests/planner/test_path.py), without importing
    scipy.interpolate (0.3 s of a run's start-up, measured with ``python -X importtime``)."""
    spans = np.asarray(spans)
    # the k + 1 control points of each span, (spans, k + 1, axes)
    d = c[spans[:, None] - k + np.arange(k + 1)[None, :]]
    out = np.empty((spans.size, k + 1, c.shape[1]))
    x = t[spans]
    fact = 1.0
    for p in range(k + 1):
        if p:
            fact *= p
            # derivative control points within the span: index q = 1..k-p+1 of d
            # is c_(i-k+p-1+q)^(p); the knot difference t_(j+k-p+1) - t_j for
            # j = i - k + p - 1 + q
            j = spans[:, None] - k + p + np.arange(k + 1 - p)[None, :]
            dt = t[j + k - p + 1] - t[j]
            d = (k - p + 1) * (d[:, 1:] - d[:, :-1]) / dt[:, :, None]
        # de Boor at x = t_i of the degree k - p spline on span i
        e = d.copy()
        deg = k - p
        for r in range(1, deg + 1):
            m = np.arange(deg, r - 1, -1)  # the entries updated at this level, high first
            jj = spans[:, None] - deg + m[None, :]
            den = t[jj + deg + 1 - r] - t[jj]
            alpha = ((x[:, None] - t[jj]) / den)[:, :, None]
            e[:, m] = (1.0 - alpha) * e[:, m - 1] + alpha * e[:, m]
        out[:, p] = e[:, deg] / fact
    return out


class PiecewisePolyPath:
    """r(u) on [0, 1], piece i a polynomial in the local variable w = u - breaks[i].

    Parameters
    ----------
    breaks : (m + 1,) strictly increasing, breaks[0] = 0, breaks[-1] = 1.
    coeffs : (m, deg + 1, d), ascending powers: on piece i,
        r(u) = sum_p coeffs[i, p, :] * (u - breaks[i])**p.  d is 1, 2 or 3; missing
        axes are zero (a planar path lies in z = 0).
    """

    __slots__ = ("_breaks", "_coeffs", "_memo")

    def __init__(self, breaks, coeffs):
        breaks = np.asarray(breaks, dtype=float)
        coeffs = np.asarray(coeffs, dtype=float)
        if breaks.ndim != 1 or breaks.size < 2:
            raise PathError("breaks must be a 1-D array of at least 2 values")
        if not np.all(np.isfinite(breaks)) or np.any(np.diff(breaks) <= 0):
            raise PathError("breaks must be finite and strictly increasing")
        if abs(breaks[0]) > UNIT_INTERVAL_TOL or abs(breaks[-1] - 1.0) > UNIT_INTERVAL_TOL:
            raise PathError(f"breaks must run from 0 to 1, got {breaks[0]!r} .. {breaks[-1]!r}")
        if coeffs.ndim != 3 or coeffs.shape[0] != breaks.size - 1:
            raise PathError(
                f"coeffs must have shape (pieces, degree + 1, axes) = ({breaks.size - 1}, ., .), "
                f"got {coeffs.shape}"
            )
        if coeffs.shape[1] > 6:
            raise PathError(f"degree {coeffs.shape[1] - 1} > 5 is not supported")
        if not 1 <= coeffs.shape[2] <= N_AXES:
            raise PathError(f"a path has 1 to 3 axes, got {coeffs.shape[2]}")
        if not np.all(np.isfinite(coeffs)):
            raise PathError("coeffs must be finite")
        if coeffs.shape[2] < N_AXES:
            pad = np.zeros(coeffs.shape[:2] + (N_AXES - coeffs.shape[2],))
            coeffs = np.concatenate([coeffs, pad], axis=2)
        breaks = breaks.copy()
        breaks[0], breaks[-1] = 0.0, 1.0
        self._breaks = _readonly(breaks)
        self._coeffs = _readonly(coeffs)
        # the whole length and the moving axes at the default tolerance, computed once
        # (the object is immutable; every engine asks for them several times)
        self._memo = {}

    def __getstate__(self):
        # the default form of a slotted object, without the memo
        return None, {"_breaks": self._breaks, "_coeffs": self._coeffs}

    def __setstate__(self, state):
        slots = state[1]
        self._breaks = slots["_breaks"]
        self._coeffs = slots["_coeffs"]
        self._memo = {}

    # -- construction ---------------------------------------------------------------
    @classmethod
    def polynomial(cls, coeffs) -> "PiecewisePolyPath":
        """One polynomial piece on [0, 1]; ``coeffs[p, k]`` multiplies u**p on axis k.

        ``PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])`` is the paper's
        example r(u) = (u, u^2).
        """
        c = np.asarray(coeffs, dtype=float)
        if c.ndim == 1:
            c = c[:, None]
        return cls([0.0, 1.0], c[None, :, :])

    @classmethod
    def from_bspline(cls, t, c, k) -> "PiecewisePolyPath":
        """Convert a B-spline (knots t, control points c of shape (n, d), degree k).

        The parameter is rescaled affinely from [t[k], t[n]] to [0, 1]; repeated knots
        (zero-width spans) are dropped.  The breaks of the result are the distinct knots:
        the planner's VSC2 sections.
        """
        t = np.asarray(t, dtype=float)
        c = np.asarray(c, dtype=float)
        if c.ndim == 1:
            c = c[:, None]
        n = c.shape[0]
        lo, hi = t[k], t[n]
        if not hi > lo:
            raise PathError("B-spline has an empty parameter range")
        x = t[k:n + 1]
        keep = np.nonzero(np.diff(x) > KNOT_MERGE_TOL * (hi - lo))[0]
        xb = np.concatenate([x[keep], [x[keep[-1] + 1]]])
        scale = xb[-1] - xb[0]
        # ascending powers of w = (u - x_i) / scale: the coefficient of w**p gains a
        # factor scale**p
        kernels = sys.modules.get(_KERNELS)
        taylor = _span_taylor if kernels is None else kernels.span_taylor  # the same bits (see COMPILED_POINTS)
        # fresh contiguous writable copies: one compiled signature whatever the caller's arrays
        coeffs = taylor(t.copy(), np.array(c, order="C"), k, keep + k) * (scale ** np.arange(k + 1))[None, :, None]
        return cls((xb - xb[0]) / scale, coeffs)

    # -- read-only data -------------------------------------------------------------
    @property
    def breaks(self) -> np.ndarray:
        """All piece boundaries, 0 and 1 included."""
        return self._breaks

    @property
    def knots(self) -> np.ndarray:
        """Interior piece boundaries: where r''' may jump (VSC2)."""
        return self._breaks[1:-1]

    @property
    def coeffs(self) -> np.ndarray:
        return self._coeffs

    @property
    def degree(self) -> int:
        return self._coeffs.shape[1] - 1

    @property
    def n_pieces(self) -> int:
        return self._coeffs.shape[0]

    n_axes = N_AXES

    # -- evaluation -----------------------------------------------------------------
    def piece_index(self, u, side: str = "right") -> np.ndarray:
        """Index of the piece that holds u.  At a knot, ``side`` chooses the piece to
        the right (default) or to the left; the ends always map into [0, m - 1]."""
        u = np.asarray(u, dtype=float)
        idx = np.searchsorted(self._breaks, u, side=side) - 1
        # minimum/maximum, not np.clip: the same integers, a tenth of the call's cost
        # on the short arrays of a small segment (flowsnake's retime: 18,000 calls)
        return np.minimum(np.maximum(idx, 0), self.n_pieces - 1)

    def __call__(self, u, nu: int = 0, side: str = "right", piece=None) -> np.ndarray:
        """The nu-th derivative d^nu r / du^nu at u, shape ``u.shape + (3,)``.

        Values outside [0, 1] extrapolate the end pieces.  At a knot the one-sided
        value from ``side`` is returned (matters for nu >= 3 on a C2 cubic).
        ``piece`` (an index array of u's shape) forces the polynomial of that piece.
        """
        u = np.asarray(u, dtype=float)
        if nu == 0 and piece is None and side == "right" and u.ndim == 1 and u.size >= COMPILED_POINTS:
            kernels = sys.modules.get(_KERNELS)
            if kernels is not None:  # loaded already: the same values, one compiled pass
                uc = np.ascontiguousarray(u)  # contiguous and writable: one compiled signature
                return kernels.path_points(self._coeffs, self._breaks, uc if uc.flags.writeable else uc.copy())
        idx = self.piece_index(u, side) if piece is None else np.asarray(piece)
        w = u - self._breaks[idx]
        deg = self.degree
        if nu > deg:
            return np.zeros(u.shape + (N_AXES,))
        # d^nu/dw^nu of sum_p c_p w^p = sum_{p>=nu} c_p p!/(p-nu)! w^(p-nu)
        fact = np.ones(deg + 1)
        for p in range(deg + 1):
            for q in range(nu):
                fact[p] *= p - q
        w = w[..., None]
        out = self._coeffs[idx, deg] * fact[deg]
        for p in range(deg - 1, nu - 1, -1):
            out = out * w + self._coeffs[idx, p] * fact[p]
        return out

    def jet(self, u, n: int = 3, side: str = "right") -> np.ndarray:
        """r and its first n derivatives at u in one pass: shape ``(n + 1,) + u.shape + (3,)``.

        Same values as ``[self(u, nu, side) for nu in range(n + 1)]``, with one piece
        search and one Horner sweep (simultaneous Horner for the derivatives)."""
        u = np.asarray(u, dtype=float)
        idx = self.piece_index(u, side)
        w = (u - self._breaks[idx])[..., None]
        deg = self.degree
        c = self._coeffs
        d = [c[idx, deg]] + [np.zeros(u.shape + (N_AXES,)) for _ in range(n)]
        for p in range(deg - 1, -1, -1):
            for m in range(min(n, deg - p), 0, -1):
                d[m] = d[m] * w + m * d[m - 1]
            d[0] = d[0] * w + c[idx, p]
        return np.stack(d)

    def derivative(self, nu: int = 1) -> "PiecewisePolyPath":
        """The path of the nu-th derivative (degree lowered by nu, at least a constant)."""
        c = self._coeffs
        for _ in range(nu):
            if c.shape[1] == 1:
                c = np.zeros_like(c)
                break
            p = np.arange(1, c.shape[1])
            c = c[:, 1:, :] * p[None, :, None]
        return PiecewisePolyPath(self._breaks, c)

    def reversed(self) -> "PiecewisePolyPath":
        """The same curve run backwards: r(1 - u).  The backward pass of the greedy
        algorithm is the forward pass on this path (paper section 3.4)."""
        m, deg = self.n_pieces, self.degree
        new_breaks = 1.0 - self._breaks[::-1]
        coeffs = np.empty_like(self._coeffs)
        # piece i of the reverse covers old piece m-1-i; with h its width and
        # w' = u' - new_break, the old local variable is w = h - w'.
        h = np.diff(self._breaks)
        for i in range(m):
            j = m - 1 - i
            old = self._coeffs[j]  # ascending in w
            # expand sum_p old[p] (h - w')^p in powers of w'
            new = np.zeros_like(old)
            for p in range(deg + 1):
                for q in range(p + 1):
                    new[q] += old[p] * _binom(p, q) * h[j] ** (p - q) * (-1.0) ** q
            coeffs[i] = new
        return PiecewisePolyPath(new_breaks, coeffs)

    def length(self, u0: float = 0.0, u1: float = 1.0) -> float:
        """Arc length between u0 and u1: Gauss-Legendre, 8 nodes on each quarter of
        every piece (|r'| is smooth on a piece; the test holds it to 1e-12 relative on
        the parabola, whose length is known in closed form)."""
        whole = u0 == 0.0 and u1 == 1.0
        if whole and "length" in self._memo:
            return self._memo["length"]
        b = np.clip(self._breaks, u0, u1)
        quarters = b[:-1, None] + (b[1:] - b[:-1])[:, None] * np.linspace(0.0, 1.0, 5)[None, :]
        edges = np.concatenate([quarters[:, :-1].ravel(), b[-1:]])
        out = arc_length(lambda u: self(u, 1), edges, 8)
        if whole:
            self._memo["length"] = out
        return out

    def speed_range(self) -> tuple[float, float]:
        """(min, max) of the parametric speed |r'(u)| over [0, 1], exact for degree <= 3.

        On piece i, r' = d0 + d1 w + d2 w^2 (w = u - breaks[i]), so
        q = |r'|^2 is a quartic whose derivative

            q'/2 = d0.d1 + (|d1|^2 + 2 d0.d2) w + 3 d1.d2 w^2 + 2 |d2|^2 w^3

        has at most three roots: the extremes of |r'| are at the piece ends and at
        the real roots inside (:func:`_cubic_roots`).
        However narrow a piece, its extremes are found; an even sampling of u misses
        a narrow piece's (2.9e-2 of the speed at 20,001 points on the corpus's fits)."""
        if self.degree > 3:
            raise PathError("speed_range is exact for degree <= 3 only")
        c = np.zeros((self.n_pieces, 4, N_AXES))
        c[:, : self.degree + 1] = self._coeffs
        d0, d1, d2 = c[:, 1], 2.0 * c[:, 2], 3.0 * c[:, 3]
        dot = lambda a, b: np.einsum("ik,ik->i", a, b)  # noqa: E731
        a = np.stack([dot(d0, d1), dot(d1, d1) + 2.0 * dot(d0, d2), 3.0 * dot(d1, d2), 2.0 * dot(d2, d2)], axis=1)
        h = np.diff(self._breaks)
        # w scaled by the piece width (x = w / h in [0, 1]) so that the coefficients compare
        a = a * h[:, None] ** np.arange(4)[None, :]
        scale = np.max(np.abs(a), axis=1)
        x = _cubic_roots(a, scale)
        x = np.where((x > 0) & (x < 1), x, 0.0)  # NaN (no root) too
        w = np.concatenate([np.zeros((self.n_pieces, 1)), np.ones((self.n_pieces, 1)), x], axis=1) * h[:, None]
        v = d0[:, None, :] + w[:, :, None] * (d1[:, None, :] + w[:, :, None] * d2[:, None, :])
        speed = np.linalg.norm(v, axis=2)
        return float(speed.min()), float(speed.max())

    def moving_axes(self, tol: float = STILL_AXIS_TOL) -> np.ndarray:
        """Booleans of 3: which axes move along the path, by more than ``tol`` (mm).

        On piece i, |r_k(u) - r_k(breaks[i])| <= sum_{p>=1} |c_ipk| h_i^p, so an axis
        whose every piece has that bound (and whose piece ends) within ``tol`` stays
        within ``tol`` of one position: it does not move.  The one rule every engine and
        the library call use to decide which axes need limits."""
        key = ("moving", tol)
        if key not in self._memo:
            self._memo[key] = self._moving_axes(tol)
        return self._memo[key].copy()

    def _moving_axes(self, tol: float) -> np.ndarray:
        h = np.diff(self._breaks)
        powers = h[:, None] ** np.arange(1, self.degree + 1)[None, :]
        within = np.einsum("ip,ipk->ik", powers, np.abs(self._coeffs[:, 1:, :]))
        ends = self._coeffs[:, 0, :]
        spread = np.ptp(np.concatenate([ends, self(np.array([1.0]))]), axis=0)
        return (within.max(axis=0) > tol) | (spread > tol)

    def continuity_jumps(self, nu: int) -> np.ndarray:
        """|jump| of the nu-th derivative at each interior knot, shape (knots, 3)."""
        k = self.knots
        return np.abs(self(k, nu, side="right") - self(k, nu, side="left"))

    def __repr__(self) -> str:
        return f"PiecewisePolyPath(pieces={self.n_pieces}, degree={self.degree})"


def _cubic_roots(a: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Real roots of a[:, 0] + a[:, 1] x + a[:, 2] x^2 + a[:, 3] x^3 = 0, row by row,
    shape (n, 3), NaN where there are fewer.  Trigonometric form for three real roots,
    Cardano's for one; a leading coefficient below 1e-12 of ``scale`` (the row's
    largest) makes the row the quadratic or line it is in rounding.  Each root is
    polished by two Newton steps on the cubic."""
    n = a.shape[0]
    out = np.full((n, 3), np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        cubic = np.abs(a[:, 3]) > 1e-12 * scale
        m = a[cubic] / a[cubic, 3:4]
        p2, p1, p0 = m[:, 2], m[:, 1], m[:, 0]
        P = p1 - p2 * p2 / 3.0
        Q = 2.0 * p2**3 / 27.0 - p2 * p1 / 3.0 + p0
        D = Q * Q / 4.0 + P**3 / 27.0
        three = D < 0.0
        r = np.full((m.shape[0], 3), np.nan)
        # three real roots: y = 2 sqrt(-P/3) cos(phi/3 - 2 pi k / 3)
        Pt, Qt = P[three], Q[three]
        amp = 2.0 * np.sqrt(-Pt / 3.0)
        phi = np.arccos(np.clip(1.5 * Qt / Pt * np.sqrt(-3.0 / Pt), -1.0, 1.0))
        r[three] = amp[:, None] * np.cos((phi[:, None] - 2.0 * np.pi * np.arange(3)[None, :]) / 3.0)
        # one real root (or a repeated one): Cardano
        sq = np.sqrt(np.maximum(D[~three], 0.0))
        r[~three, 0] = np.cbrt(-Q[~three] / 2.0 + sq) + np.cbrt(-Q[~three] / 2.0 - sq)
        r = r - p2[:, None] / 3.0
        for _ in range(2):
            f = ((r + p2[:, None]) * r + p1[:, None]) * r + p0[:, None]
            df = (3.0 * r + 2.0 * p2[:, None]) * r + p1[:, None]
            r = np.where(np.abs(df) > 0, r - f / df, r)
        out[cubic] = r
        quad = ~cubic & (np.abs(a[:, 2]) > 1e-12 * scale)
        disc = np.sqrt(a[quad, 1] ** 2 - 4.0 * a[quad, 2] * a[quad, 0])  # NaN: no real root
        out[quad, 0] = (-a[quad, 1] + disc) / (2.0 * a[quad, 2])
        out[quad, 1] = (-a[quad, 1] - disc) / (2.0 * a[quad, 2])
        line = ~cubic & ~quad & (np.abs(a[:, 1]) > 0)
        out[line, 0] = -a[line, 0] / a[line, 1]
    return out


def _binom(n: int, k: int) -> float:
    from math import comb

    return float(comb(n, k))
