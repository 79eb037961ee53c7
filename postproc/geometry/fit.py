"""One C2 cubic B-spline through a polyline, within a tolerance both ways.

The fit (``fit_curve``) works on points in order with a parameter u in [0, 1] (the
caller gives chord length, normalised: u is then roughly proportional to arc length,
and the fitted curve's speed |r'(u)| stays close to the path length everywhere).

1. Knots.  Start with uniform interior knots ``INITIAL_SPAN`` tolerances apart in
   length (few: smooth stretches keep them) plus any the caller requires (corner
   blends), then split every knot span where the curve misses the tolerance, until it
   holds.  Where the miss lies in a span too short to split (``MIN_SPAN``), its
   neighbours are split instead: a long span beside a cluster of short ones can ring
   (swing off the program while passing near every point), and the miss shows in the
   short span beside it.  The knots are therefore far fewer than the vertices of a
   dense CAM polyline, and clustered only at features that need them.
2. Control points.  Continuous penalised least squares: minimise
       integral_0^1 |r(u) - p(u)|^2 du + lam sum_j |c_{j-1} - 2 c_j + c_{j+1}|^2
   where p(u) is the polyline through the points (linear in u between their
   parameters), integrated exactly by Gauss-Legendre on every interval between point
   parameters and knots (``polyline_quadrature``).  Fitting the whole polyline rather
   than its vertices keeps the curve from wiggling between vertices however fine the
   knots get near a feature (a discrete fit to the vertices only is ill-posed once a
   knot span holds fewer than about 4 of them).  c_0 = p_0 and c_{n-1} = p_{N-1} are
   held (a clamped cubic ends on its end control points, so the segment starts and
   ends exactly on the programmed points).  The normal equations
   B^T W B + lam D2^T D2 (W the quadrature weights) are symmetric positive definite with half
   bandwidth 3 and are solved by banded Cholesky (``spline_kernels.solve_banded_spd``), O(N).
   lam is ``PENALTY`` times the mean diagonal of B^T W B: a guard for the conditioning,
   too small to move the curve measurably.
3. Check.  First every point must lie within its own target of the curve (its foot by
   Newton's method, below); spans holding points that miss are split, in proportion to
   sqrt(miss / target), and the fit repeated.  Then the deviation, both ways, densely
   (``deviation``):
   - program -> curve: every point of the program polyline, and points between them so
     that none are more than ``dense`` apart (mm), is projected onto the curve by Newton's
     method on (r(u) - p) . r'(u) = 0 started from its parameter; the distance to the
     foot is an upper bound of the distance to the curve (it is the distance to one of
     its points);
   - curve -> program: the curve is sampled at least ``MIN_SAMPLES_PER_SPAN`` times per
     knot span and at most ``dense`` mm apart, and each sample's distance to the
     program polyline is taken to the chord whose end points' feet bracket it, and
     where that one is beyond the bound, over ``WINDOW`` chords either side too: again
     an upper bound.
   Both distance functions are 1-Lipschitz in arc length, so between samples each can
   exceed its sampled maximum by at most dense / 2 and in practice (curve and program
   nearly parallel) by dense / 2 times the sine of the angle between them.
   Every span that holds a point or a sample beyond the bound is bisected and the fit
   repeated, until both hold (``FitResult.converged``) or no span can be split.
4. Parametrisation: u stays the chord length of the points.  Where the curve cuts
   across detail (a corner blend meeting an arc, a loop smaller than the tolerance)
   its speed |r'(u)| departs from its mean; it never reaches zero (measured in the
   tests and benchmarks/bench_toolpath.py).  A re-run on the curve's own arc length
   was tried and dropped: it did not bring the speed into [0.5, 1.5] of its mean on
   those cases and cost 70 % more time on the benchmark.

Units: mm.  O(N) per round.  The loops over points (evaluation, the Newton feet, both
halves of the deviation, the normal equations of step 2 and their banded solve) are
compiled (:mod:`.spline_kernels`); the rest is numpy.  Fitting and checking the
100,000-block benchmark program takes 0.6 s of CPU (1.0 s with de Boor's triangle for
every evaluation, 1.8 s with numpy and scipy's BSpline: benchmarks/compare_fits.py,
docs/results/geometry.md); geomdl's pure-Python fitting took 390 s for 2,000 points
(docs/design/dependencies.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from jerkpost.planner.path import PiecewisePolyPath
from jerkpost.planner.quadrature import gauss_legendre, legendre_rule
from .exact import control_points, gap_knots, inside_pieces

# scipy.interpolate is imported where it is used (FitResult.spline, for tests and
# benchmarks): importing it costs 0.2-0.3 s of a run's start-up (measured)
if TYPE_CHECKING:
    from scipy.interpolate import BSpline

K = 3  # cubic
#: First knot spacing, in tolerances of length.
INITIAL_SPAN = 300.0
#: Smoothing weight relative to the mean diagonal of B^T W B (see step 2).
PENALTY = 1e-7
#: Dense sampling: curve samples per knot span at least this many.
MIN_SAMPLES_PER_SPAN = 4
#: Chords of the program polyline searched either side of the expected one.
WINDOW = 1
#: Newton iterations of a projection onto the curve.
NEWTON_STEPS = 3
#: A failing span is split into at most this many.
MAX_SPLIT = 8
#: Refinement rounds at most (each splits the failing spans).
MAX_ROUNDS = 40
#: Rounds that split spans for the speed band at most (``fit_curve``'s ``speed_band``).
#: Measured over the corpus (benchmarks/corpus_run.py's programs and blur_torus): of
#: 1,350 fits that met the band, 1,349 did within 10 such rounds (one, in
#: test_12mmflat.ngc, after 27); 58 fits never met it and ran 13-16 rounds before no
#: span could be split, on blur_torus re-fitting 35,000 points each round
MAX_SPEED_ROUNDS = 10
#: Knot spans shorter than this (in tolerances of length) are not bisected further:
#: a deviation that persists at that scale is in the data, not in the fit.
MIN_SPAN = 0.25
def _kernels():
    """The compiled loops (imported on first use: a program of straight lines never
    fits, and numba's import is part of every run's start-up otherwise)."""
    from . import spline_kernels

    return spline_kernels


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


class Curve:
    """A clamped cubic B-spline (t, c) evaluated by the compiled loops: ``curve(u, nu)``
    is its nu-th derivative (nu <= 2) at the points u, shape (len(u), 3), like
    ``scipy.interpolate.BSpline(t, c, 3)(u, nu)`` on [0, 1].  The loops evaluate its
    pieces in ascending powers (:attr:`pieces`).  ``path``: its
    ``PiecewisePolyPath.from_bspline(t, c, 3)`` when the caller has it already."""

    __slots__ = ("t", "c", "_path")

    def __init__(self, t: np.ndarray, c: np.ndarray, path: PiecewisePolyPath | None = None):
        self.t, self.c = _f64(t), _f64(c)
        self._path = path

    @property
    def path(self) -> PiecewisePolyPath:
        """``PiecewisePolyPath.from_bspline(t, c, 3)``: the path the planner is given
        from this curve (made once)."""
        if self._path is None:
            self._path = PiecewisePolyPath.from_bspline(self.t, self.c, K)
        return self._path

    @property
    def pieces(self) -> tuple[np.ndarray, np.ndarray]:
        """(breaks, coefficients) of :attr:`path`."""
        return self.path.breaks, self.path.coeffs

    def __call__(self, u, nu: int = 0) -> np.ndarray:
        return _kernels().evaluate(*self.pieces, _f64(np.atleast_1d(u)), nu)


@dataclass(frozen=True, eq=False)
class FitResult:
    """A fitted clamped cubic B-spline and its measured deviation.

    t : knots (clamped: K + 1 copies of 0 and of 1); c : (n, 3) control points;
    to_program / from_program : largest distance measured curve -> program and
    program -> curve (mm); rounds : fit rounds run; converged : both within bound
    (and the speed within its band, if one was asked for); data_u : the data points'
    parameters; bad_u : where the last fit missed (empty when converged); path : the
    curve as the planner's path (``Curve.path``, made while checking it).
    """

    t: np.ndarray
    c: np.ndarray
    to_program: float
    from_program: float
    rounds: int
    converged: bool
    data_u: np.ndarray | None = None
    bad_u: np.ndarray | None = None
    path: PiecewisePolyPath | None = None

    @property
    def spline(self) -> BSpline:
        from scipy.interpolate import BSpline

        return BSpline(self.t, self.c, K, extrapolate=False)

    @property
    def interior_knots(self) -> np.ndarray:
        return self.t[K + 1 : -K - 1]


def chord_parameters(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Cumulative chord length, normalised to [0, 1], and the total length."""
    d = np.linalg.norm(np.diff(points, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(d)])
    total = float(s[-1])
    return s / total, total


def clamped_knots(interior: np.ndarray) -> np.ndarray:
    return np.concatenate([np.zeros(K + 1), interior, np.ones(K + 1)])


# ----------------------------------------------------------------------------------
# least squares
# ----------------------------------------------------------------------------------
#: Gauss-Legendre nodes per interval of the continuous least squares (exact to degree
#: 5: for a cubic B-spline times the polyline, nearly so for the degree-6 products of
#: two cubic B-splines).
GAUSS_NODES = 3


def polyline_quadrature(t: np.ndarray, data_u: np.ndarray, data: np.ndarray):
    """Nodes, weights and values for the continuous least squares of step 2: the
    integral over u of |r(u) - p(u)|^2, p the polyline through the data (linear in u
    between data parameters), by Gauss-Legendre on every interval between consecutive
    data parameters and knots (on which the integrand is a polynomial)."""
    br = np.union1d(data_u, t)  # sorted and distinct: every interval has a positive width
    u, w = gauss_legendre(br, GAUSS_NODES)
    u, w = u.reshape(-1), w.reshape(-1)
    i = np.clip(np.searchsorted(data_u, u, side="right") - 1, 0, data_u.size - 2)
    f = (u - data_u[i]) / (data_u[i + 1] - data_u[i])
    p = data[i] + f[:, None] * (data[i + 1] - data[i])
    return u, w, p


def lsq_spline(t: np.ndarray, u: np.ndarray, p: np.ndarray, w: np.ndarray | None = None, ends=None,
               fixed=None) -> np.ndarray:
    """Control points (n, 3) of the penalised weighted least squares of step 2 at
    parameters u (increasing) with values p and weights w.  Held control points:
    ``fixed`` = (indices, values (m, 3)) if given (the exact pieces of
    ``jerkpost.postproc.geometry.exact``), and always the two end control points, at
    ``ends`` = (first, last), by default p[0] and p[-1]."""
    if w is None:
        w = np.ones(u.size)
    ab, rhs = _kernels().normal_equations(t, _f64(u), _f64(w), _f64(p))
    return _solve_normal(ab, rhs, (p[0], p[-1]) if ends is None else ends, fixed)


def lsq_polyline(t: np.ndarray, data_u: np.ndarray, data: np.ndarray, ends=None, fixed=None) -> np.ndarray:
    """The control points of step 2 for the polyline through ``data`` at ``data_u``:
    the same as ``lsq_spline(t, *polyline_quadrature(t, data_u, data))`` with the nodes
    never formed (spline_kernels.polyline_normal_equations)."""
    xg, wg = legendre_rule(GAUSS_NODES)
    ab, rhs = _kernels().polyline_normal_equations(t, _f64(data_u), _f64(data), xg, wg)
    return _solve_normal(ab, rhs, (data[0], data[-1]) if ends is None else ends, fixed)


def _solve_normal(ab: np.ndarray, rhs: np.ndarray, ends, fixed) -> np.ndarray:
    """Penalise, hold the end (and ``fixed``) control points, solve (step 2)."""
    n = ab.shape[1]
    lam = PENALTY * float(np.mean(ab[K]))
    if n >= 3:
        # D2^T D2 in the same banded form; row r of D2 is c_r - 2 c_{r+1} + c_{r+2}
        wd = np.array([1.0, -2.0, 1.0])
        rows = n - 2
        pen = np.zeros((K + 1, n))
        for q in range(3):
            pen[K, q : q + rows] += wd[q] * wd[q]
        for q in range(2):
            pen[K - 1, q + 1 : q + 1 + rows] += wd[q] * wd[q + 1]
        pen[K - 2, 2 : 2 + rows] += wd[0] * wd[2]
        ab += lam * pen
    p0, p1 = ends
    idx = [np.array([0, n - 1])]
    vals = [np.stack([p0, p1])]
    if fixed is not None and len(fixed[0]):
        idx.append(np.asarray(fixed[0], dtype=np.int64))
        vals.append(np.asarray(fixed[1], dtype=float))
    idx = np.concatenate(idx)
    vals = np.concatenate(vals)
    if fixed is not None and len(fixed[0]):
        # an exact piece that reaches an end holds that end itself
        idx, first = np.unique(idx[::-1], return_index=True)
        vals = vals[::-1][first]
    _hold(ab, rhs, idx, vals)
    return _kernels().solve_banded_spd(_f64(ab), _f64(rhs))


def _hold(ab: np.ndarray, rhs: np.ndarray, idx: np.ndarray, vals: np.ndarray) -> None:
    """Eliminate the held control points idx (values vals) from the banded normal
    equations in place: their columns move to the right-hand side, their rows and
    columns become those of the identity."""
    n = ab.shape[1]
    if n == 1:
        ab[K, 0] = 1.0
        rhs[0] = vals[-1]
        return
    sub = []
    for m in range(1, K + 1):
        up = idx - m >= 0  # A[j - m, j] = ab[K - m, j]
        sub.append((idx[up] - m, ab[K - m, idx[up]][:, None] * vals[up]))
        dn = idx + m < n  # A[j + m, j] = A[j, j + m] = ab[K - m, j + m]
        sub.append((idx[dn] + m, ab[K - m, idx[dn] + m][:, None] * vals[dn]))
    for rows, amount in sub:
        np.subtract.at(rhs, rows, amount)
    for m in range(1, K + 1):
        up = idx[idx - m >= 0]
        ab[K - m, up] = 0.0
        dn = idx[idx + m < n]
        ab[K - m, dn + m] = 0.0
    ab[K, idx] = 1.0
    rhs[idx] = vals


# ----------------------------------------------------------------------------------
# projection and distances
# ----------------------------------------------------------------------------------
def project(spl: Curve, p: np.ndarray, u0: np.ndarray, steps: int = NEWTON_STEPS) -> np.ndarray:
    """Feet of the points p on the curve ``spl``, by Newton's method on
    f(u) = (r - p) . r' from u0 (f' = |r'|^2 + (r - p) . r'', |r'|^2 where that is not
    positive), clamped to [0, 1] (spline_kernels.project)."""
    return _kernels().project(*spl.pieces, _f64(p), _f64(u0), steps)


@dataclass(frozen=True, eq=False)
class Deviation:
    """Measured deviation: largest distances both ways (mm), and where in u the
    bound was missed (bad_u, possibly empty)."""

    to_program: float
    from_program: float
    bad_u: np.ndarray
    ref_feet: np.ndarray


def curve_samples(t: np.ndarray, length: float, dense: float) -> np.ndarray:
    """Dense parameter samples of the curve (see the module docstring, step 3)."""
    br = np.unique(t)
    h = np.diff(br)
    n = np.maximum(MIN_SAMPLES_PER_SPAN, np.ceil(h * length / dense)).astype(np.int64)
    owner = np.repeat(np.arange(h.size), n)
    j = np.arange(owner.size) - np.repeat(np.cumsum(n) - n, n)
    u = br[owner] + h[owner] * (j / n[owner])
    return np.concatenate([u, [1.0]])


def deviation(spl: Curve, ref: np.ndarray, ref_u: np.ndarray, length: float, dense: float, bound: float) -> Deviation:
    """Both one-sided distances between the curve and the polyline ``ref`` (whose
    points have starting parameters ``ref_u``), sampled densely (module docstring)."""
    k = _kernels()
    # program -> curve
    feet = np.maximum.accumulate(project(spl, ref, ref_u))
    from_program, bad_in = k.program_to_curve(*spl.pieces, _f64(ref), feet, float(dense), float(bound))
    # curve -> program
    us = curve_samples(spl.t, length, dense)
    to_program, bad_out = k.curve_to_program(*spl.pieces, us, feet, _f64(ref), float(bound), WINDOW)
    return Deviation(to_program=to_program, from_program=from_program, bad_u=np.concatenate([bad_in, bad_out]),
                     ref_feet=feet)


def _refine(t: np.ndarray, bad_u: np.ndarray, ratio: np.ndarray, min_span_u, fine=None) -> np.ndarray | None:
    """Interior knots with every span that holds a bad parameter split into m equal
    spans, m = clip(ceil(sqrt(ratio)), 2, MAX_SPLIT) from the worst ratio of deviation
    to bound in it (the deviation near a curvature jump falls with the square of the
    span); None if no span can be split (all narrower than min_span_u, or than
    min_span_u times their factor inside the ``fine`` intervals of u)."""
    br = np.unique(t)
    span = np.clip(np.searchsorted(br, bad_u, side="right") - 1, 0, br.size - 2)
    worst = np.zeros(br.size - 1)
    np.maximum.at(worst, span, ratio)
    span = np.nonzero(worst > 0)[0]
    width = br[span + 1] - br[span]
    floor = np.full(br.size - 1, float(min_span_u))
    if fine is not None and len(fine):
        mid = 0.5 * (br[:-1] + br[1:])
        f = np.asarray(fine, dtype=float).reshape(-1, 3)
        f = f[np.argsort(f[:, 0])]
        k = np.clip(np.searchsorted(f[:, 0], mid, side="right") - 1, 0, f.shape[0] - 1)
        floor = np.where((mid >= f[k, 0]) & (mid <= f[k, 1]), f[k, 2] * min_span_u, floor)
    m = np.clip(np.ceil(np.sqrt(worst[span])), 2, MAX_SPLIT).astype(np.int64)
    m = np.minimum(m, np.maximum(1, np.floor(width / floor[span]))).astype(np.int64)
    ok = m >= 2
    if not ok.all():
        # spans too narrow to split: split their neighbours instead (the deviation
        # there comes from beside them)
        narrow = span[~ok]
        nb = np.unique(np.clip(np.concatenate([narrow - 1, narrow + 1]), 0, br.size - 2))
        nb = nb[(br[nb + 1] - br[nb]) >= 2 * floor[nb]]
        nb = np.setdiff1d(nb, span[ok])
        span = np.concatenate([span[ok], nb])
        width = br[span + 1] - br[span]
        m = np.concatenate([m[ok], np.full(nb.size, 2, dtype=np.int64)])
        order = np.argsort(span)
        span, width, m = span[order], width[order], m[order]
    if span.size == 0:
        return None
    owner = np.repeat(np.arange(span.size), m - 1)
    j = np.arange(owner.size) - np.repeat(np.cumsum(m - 1) - (m - 1), m - 1) + 1
    new = br[span][owner] + width[owner] * j / m[owner]
    return np.union1d(br[1:-1], new)


#: speed samples per knot span of :func:`_uneven`
SPEED_SAMPLES = 16


def _uneven(spl: Curve, t: np.ndarray, length: float, band) -> np.ndarray:
    """Parameters where |r'(u)| leaves band x length (SPEED_SAMPLES per knot span)."""
    br = np.unique(t)
    f = np.arange(SPEED_SAMPLES) / SPEED_SAMPLES
    u = np.concatenate([(br[:-1, None] + np.diff(br)[:, None] * f[None, :]).ravel(), [1.0]])
    speed = np.linalg.norm(spl(u, 1), axis=1)
    out = (speed <= band[0] * length) | (speed >= band[1] * length)
    return u[out]


def initial_knots(length: float, bound: float, n_points: int) -> np.ndarray:
    """Uniform interior knots about INITIAL_SPAN * bound apart in length (at least one
    span, at most a quarter as many spans as points)."""
    n_spans = int(np.clip(np.ceil(length / (INITIAL_SPAN * bound)), 1, max(1, n_points // 4)))
    return np.linspace(0.0, 1.0, n_spans + 1)[1:-1]


def _merge_knots(uniform: np.ndarray, extra: np.ndarray, min_gap: float) -> np.ndarray:
    """The union of the uniform knots and the required ones, dropping uniform knots
    closer than min_gap to a required one and required ones outside (0, 1) or closer
    than min_gap to each other or to the ends."""
    extra = np.unique(extra[(extra > min_gap) & (extra < 1.0 - min_gap)])
    if extra.size:
        extra = extra[np.concatenate([[True], np.diff(extra) > min_gap])]
    if extra.size == 0:
        return uniform
    j = np.clip(np.searchsorted(extra, uniform), 1, extra.size) - 1
    near = np.minimum(np.abs(uniform - extra[j]), np.abs(uniform - extra[np.minimum(j + 1, extra.size - 1)]))
    return np.union1d(uniform[near > min_gap], extra)


def fit_curve(
    data: np.ndarray,
    data_u: np.ndarray,
    targets: np.ndarray,
    ref: np.ndarray,
    ref_u: np.ndarray,
    bound: float,
    dense: float,
    length: float,
    knots: np.ndarray | None = None,
    uniform: bool = True,
    exact: list | None = None,
    joined: list | None = None,
    fine: np.ndarray | None = None,
    speed_band: tuple[float, float] | None = None,
) -> FitResult:
    """Fit a clamped cubic B-spline to ``data`` at parameters ``data_u`` (increasing,
    0 and 1 at the ends) such that each data point lies within ``targets`` of the curve
    and the curve and the polyline ``ref`` (initial parameters ``ref_u``) stay within
    ``bound`` of each other, measured densely (``dense`` mm apart) both ways.

    ``length`` is the path length (mm) that u = 0..1 covers; ``knots`` are interior
    knots the fit must have from the start (e.g. at the ends and middle of corner
    blends), added to the uniform first knots (``uniform``; False: ``knots`` alone are
    the first knots).  ``exact``: :class:`jerkpost.postproc.geometry.exact.ExactPiece` s in
    u order where the curve must equal a programmed polynomial (their control points
    are held, their spans never split); ``joined[k]``: pieces k and k + 1 meet C2.
    Returns a :class:`FitResult`; ``converged`` is False only if the spans could not be
    refined further (the result is then the last fit, with its measured deviation).
    ``fine`` (k, 3): intervals of u (lo, hi, in order) where spans may be split down to
    the third column times the usual smallest span (corner blends: the fit follows
    them to a small share of the tolerance).  ``speed_band`` (lo, hi): the curve's speed |r'(u)|
    must also stay within lo..hi times ``length`` (sampled SPEED_SAMPLES times per knot
    span); spans where it does not are split like spans that miss the tolerance (a
    fit to data whose parameter is their arc length then follows that parameter too).
    """
    if data.shape[0] < 2:
        raise ValueError("a curve fit needs at least 2 points")
    interior = initial_knots(length, bound, data.shape[0]) if uniform else np.zeros(0)
    min_gap = MIN_SPAN * bound / length
    if knots is not None and knots.size:
        interior = _merge_knots(interior, knots, min_gap)
    pieces = list(exact or [])
    if pieces:
        interior = gap_knots(pieces, list(joined if joined is not None else [False] * (len(pieces) - 1)),
                             interior, min_gap)
    rounds = 0
    speed_rounds = 0
    while True:
        rounds += 1
        t = clamped_knots(interior)
        fixed = control_points(t, pieces) if pieces else None
        c = lsq_polyline(t, data_u, data, ends=(data[0], data[-1]), fixed=fixed)
        spl = Curve(t, c)
        dev = None  # this round's
        feet = project(spl, data, data_u)
        d = np.linalg.norm(spl(feet) - data, axis=1)
        miss = d > targets
        if miss.any():
            bad_u = data_u[miss]
            ratio = d[miss] / targets[miss]
        else:
            dev = deviation(spl, ref, ref_u, length, dense, bound)
            bad_u = dev.bad_u
            if bad_u.size == 0 and speed_band is not None:
                bad_u = _uneven(spl, t, length, speed_band)
                speed_rounds += int(bad_u.size > 0)
            if bad_u.size == 0:
                return FitResult(t, c, dev.to_program, dev.from_program, rounds, True, data_u, path=spl.path)
            ratio = np.full(bad_u.size, 2.0)
        more = rounds < MAX_ROUNDS and speed_rounds < MAX_SPEED_ROUNDS
        new = _refine(t, bad_u, ratio, min_gap, fine) if more else None
        if new is not None and pieces:
            new = new[~inside_pieces(new, pieces)]
            if new.size == interior.size:  # only exact spans missed: nothing left to split
                new = None
        if new is None:
            if dev is None:
                dev = deviation(spl, ref, ref_u, length, dense, bound)
            return FitResult(t, c, dev.to_program, dev.from_program, rounds, False, data_u, bad_u, spl.path)
        interior = new
