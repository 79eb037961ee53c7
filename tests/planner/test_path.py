"""jerkpost.planner.path.PiecewisePolyPath: construction, evaluation, derivatives, reversal."""

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from jerkpost.planner import PathError, PiecewisePolyPath

PARABOLA = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])


def _spline_path(n=25, seed=3):
    rng = np.random.default_rng(seed)
    x = np.sort(np.concatenate([[0, 1], rng.uniform(0, 1, n - 2)]))
    y = np.c_[np.cos(3 * x), np.sin(3 * x), x**2]
    b = make_interp_spline(x, y, k=3)
    return b, PiecewisePolyPath.from_bspline(b.t, b.c, 3)


def test_polynomial_is_the_papers_curve():
    u = np.linspace(0, 1, 11)
    np.testing.assert_allclose(PARABOLA(u), np.c_[u, u**2, 0 * u], atol=1e-15)
    np.testing.assert_allclose(PARABOLA(u, 1), np.c_[1 + 0 * u, 2 * u, 0 * u], atol=1e-15)
    np.testing.assert_allclose(PARABOLA(u, 2), np.c_[0 * u, 2 + 0 * u, 0 * u], atol=1e-15)
    assert np.all(PARABOLA(u, 3) == 0)


def test_length_of_the_parabola_is_analytic():
    exact = (2 * np.sqrt(5) + np.arcsinh(2)) / 4  # integral_0^1 sqrt(1 + 4u^2) du
    assert PARABOLA.length() == pytest.approx(exact, rel=1e-12)


def test_from_bspline_reproduces_scipy_and_keeps_knots():
    b, p = _spline_path()
    x = np.linspace(0, 1, 2001)
    for nu in range(4):
        np.testing.assert_allclose(p(x, nu), b(x, nu), atol=1e-10 * max(1, np.abs(b(x, nu)).max()))
    np.testing.assert_allclose(p.knots, np.unique(b.t[4:-4]), atol=1e-15)
    assert p.degree == 3


@pytest.mark.parametrize("k", [1, 2, 3, 4, 5])
def test_from_bspline_matches_scipys_ppoly_for_every_degree_and_repeated_knots(k):
    """The span polynomials are scipy's PPoly.from_spline's to rounding (1e-15 of the
    coefficients), with double and (k - 1)-fold interior knots too."""
    from scipy.interpolate import BSpline, PPoly

    rng = np.random.default_rng(10 + k)
    for trial in range(20):
        n = int(rng.integers(k + 1, 40))
        inner = np.sort(rng.uniform(0, 1, n - k - 1))
        if inner.size >= k and trial % 2:
            inner[1:k] = inner[0]  # a knot of multiplicity k: the spline is C0 there
        t = np.r_[[0.0] * (k + 1), inner, [1.0] * (k + 1)]
        c = rng.normal(size=(n, 3))
        p = PiecewisePolyPath.from_bspline(t, c, k)
        x = np.unique(t)
        for j in range(3):
            ref = PPoly.from_spline(BSpline(t, c[:, j], k))
            keep = [np.searchsorted(ref.x, a, side="right") - 1 for a in x[:-1]]
            want = ref.c[::-1, keep].T * (x[-1] - x[0]) ** np.arange(k + 1)
            np.testing.assert_allclose(p.coeffs[:, :, j], want, rtol=0, atol=1e-14 * max(1.0, np.abs(want).max()))
        np.testing.assert_array_equal(p.breaks, x)


def test_c2_at_knots_and_third_derivative_jumps():
    _, p = _spline_path()
    for nu in range(3):
        assert p.continuity_jumps(nu).max() < 1e-9
    assert p.continuity_jumps(3).max() > 1e-3  # the VSC2 sections are real


def test_shape_of_vectorised_call():
    _, p = _spline_path()
    u = np.random.default_rng(0).uniform(0, 1, (4, 5))
    assert p(u).shape == (4, 5, 3)
    assert p(0.5).shape == (3,)
    assert p.jet(u, 3).shape == (4, 4, 5, 3)


def test_jet_equals_separate_derivatives():
    _, p = _spline_path()
    u = np.random.default_rng(1).uniform(0, 1, 500)
    jet = p.jet(u, 3)
    for nu in range(4):
        np.testing.assert_allclose(jet[nu], p(u, nu), rtol=1e-13, atol=1e-12)


def test_derivative_object_matches_nu():
    _, p = _spline_path()
    u = np.linspace(0, 1, 101)
    np.testing.assert_allclose(p.derivative(2)(u), p(u, 2), atol=1e-12)


def test_reversed_runs_backwards():
    _, p = _spline_path()
    r = p.reversed()
    u = np.linspace(0, 1, 301)
    np.testing.assert_allclose(r(u), p(1 - u), atol=1e-12)
    np.testing.assert_allclose(r(u, 1), -p(1 - u, 1), atol=1e-11)
    np.testing.assert_allclose(r(u, 3, side="left"), -p(1 - u, 3, side="right"), atol=1e-8)
    np.testing.assert_allclose(r.reversed()(u), p(u), atol=1e-12)


@pytest.mark.parametrize(
    "breaks, coeffs, match",
    [
        ([0, 0.5, 0.5, 1], np.zeros((3, 2, 3)), "strictly increasing"),
        ([0, 2], np.zeros((1, 2, 3)), "from 0 to 1"),
        ([0, 1], np.zeros((2, 2, 3)), "shape"),
        ([0, 1], np.zeros((1, 7, 3)), "degree 6"),
        ([0, 1], np.full((1, 2, 3), np.nan), "finite"),
        ([0, 1], np.zeros((1, 2, 4)), "1 to 3 axes"),
    ],
)
def test_bad_input_is_named(breaks, coeffs, match):
    with pytest.raises(PathError, match=match):
        PiecewisePolyPath(breaks, coeffs)


def test_arrays_are_read_only():
    with pytest.raises(ValueError):
        PARABOLA.coeffs[0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        PARABOLA.breaks[0] = 0.1


def test_moving_axes_ignores_rounding_noise_at_any_offset():
    """An axis held at Z5.3 carries coefficients of about 1e-15 mm after a fit: it does
    not move.  One rule for every engine and the library call (planner.path)."""
    c = np.zeros((2, 4, 3))
    c[:, 0, 0], c[:, 1, 0] = [0.0, 5.0], 10.0  # X moves 10 mm
    c[:, 0, 2] = 5.3
    c[:, 1:, 2] = 3e-15  # fit noise on Z
    path = PiecewisePolyPath([0.0, 0.5, 1.0], c)
    assert path.moving_axes().tolist() == [True, False, False]
    c[1, 1, 2] = 1e-6  # a real (micron-sized) move
    assert PiecewisePolyPath([0.0, 0.5, 1.0], c).moving_axes().tolist() == [True, False, True]


def test_moving_axes_sees_an_offset_between_pieces():
    c = np.zeros((2, 2, 3))
    c[:, 1, 0] = 1.0
    c[1, 0, 1] = 0.5  # Y jumps (not C0: only the rule's second half sees it)
    assert PiecewisePolyPath([0.0, 0.5, 1.0], c).moving_axes().tolist() == [True, True, False]


def test_whole_length_and_moving_axes_are_computed_once_and_stay_the_callers():
    """The whole length and the moving axes are kept with the (immutable) path: asked
    again they are the same values, a caller that changes the returned mask changes
    nothing, the partial lengths are not taken from the memo, and a pickled copy (the
    worker processes) carries the data but not the memo."""
    import pickle

    _, p = _spline_path()
    first = p.length()
    assert p.length() == first == PiecewisePolyPath(p.breaks, p.coeffs).length()
    assert p.length(0.0, 0.5) < first and p.length(0.0, 0.5) + p.length(0.5, 1.0) == pytest.approx(first)
    mask = p.moving_axes()
    mask[:] = False
    assert p.moving_axes().tolist() == [True, True, True]
    assert p.moving_axes(tol=10.0).tolist() == [False, False, False]
    q = pickle.loads(pickle.dumps(p))
    assert q._memo == {}
    assert q.length() == first and q.moving_axes().tolist() == [True, True, True]
    np.testing.assert_array_equal(q(np.linspace(0, 1, 7)), p(np.linspace(0, 1, 7)))


def _dense_speed(path, per_piece=4096):
    b = path.breaks
    u = np.concatenate([(b[:-1, None] + np.diff(b)[:, None] * np.linspace(0, 1, per_piece + 1)[None, :]).ravel()])
    return np.linalg.norm(path(u, 1), axis=1)


@pytest.mark.parametrize("seed", range(6))
def test_speed_range_is_the_exact_extremes_of_the_speed(seed):
    """Smooth random cubic splines with a very narrow span among ordinary ones: the
    extremes are at least as wide as a dense sampling of every piece and agree with it
    to 1e-6 (a sampling can only miss an extreme, never exceed it).  (Interpolating
    random points instead gives near-cusps, where |r'| dips within less than a
    sample spacing of 1/4096 of a piece: there the exact minimum is below every
    sample, as it should be.)"""
    rng = np.random.default_rng(seed)
    x = np.sort(np.concatenate([[0, 1, 0.5, 0.5 + 1e-6], rng.uniform(0, 1, 8)]))
    k = rng.uniform(1, 3, 3)
    y = np.c_[np.cos(k[0] * x), np.sin(k[1] * x), 0.3 * x**2 + 0.1 * np.sin(k[2] * x)]
    b = make_interp_spline(x, y, k=3)
    p = PiecewisePolyPath.from_bspline(b.t, b.c, 3)
    lo, hi = p.speed_range()
    dense = _dense_speed(p)
    assert lo <= dense.min() * (1 + 1e-12) and hi >= dense.max() * (1 - 1e-12)
    assert lo == pytest.approx(dense.min(), rel=1e-6) and hi == pytest.approx(dense.max(), rel=1e-6)


def test_speed_range_of_lines_parabolas_and_a_cusp():
    """The degenerate cases: a line (constant speed), the paper's parabola (speed
    1 .. sqrt(5), the quadratic case), and a cubic whose speed falls to 0 inside
    the piece (r = (u^3 - 1.5 u^2 + 0.75 u): r' = 3 (u - 1/2)^2, zero at u = 1/2),
    which even samples that miss u = 1/2 put above 0."""
    line = PiecewisePolyPath.polynomial([[1, 2, 0], [3, -1, 2]])
    assert line.speed_range() == pytest.approx((np.sqrt(14), np.sqrt(14)), rel=1e-15)
    assert PARABOLA.speed_range() == pytest.approx((1.0, np.sqrt(5)), rel=1e-14)
    cusp = PiecewisePolyPath.polynomial([[0.0], [0.75], [-1.5], [1.0]])
    lo, hi = cusp.speed_range()
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.75, rel=1e-14)
    even = np.linalg.norm(cusp(np.linspace(0, 1, 2000), 1), axis=1)
    assert even.min() > 1e-7
    with pytest.raises(PathError):
        PiecewisePolyPath.polynomial(np.ones((5, 1))).speed_range()


@pytest.mark.parametrize("deg", [1, 2, 3, 5])
def test_positions_from_the_compiled_loop_are_the_numpy_sums_bit_for_bit(deg, monkeypatch):
    # large evaluations go through kernels.path_points once the kernels are loaded
    from jerkpost.planner import path as path_mod
    from jerkpost.planner.robust import kernels

    rng = np.random.default_rng(deg)
    m = 40
    breaks = np.concatenate([[0.0], np.sort(rng.uniform(0, 1, m - 1)), [1.0]])
    path = PiecewisePolyPath(breaks, rng.normal(size=(m, deg + 1, 3)) * 100.0)
    u = np.concatenate([np.sort(rng.uniform(-0.1, 1.1, path_mod.COMPILED_POINTS)), breaks,
                        rng.uniform(0, 1, 500), [np.nan]])  # sorted, then at every break, then unsorted
    assert u.size >= path_mod.COMPILED_POINTS
    compiled = path(u)
    monkeypatch.setattr(path_mod, "COMPILED_POINTS", 10**9)  # the numpy sum
    plain = path(u)
    np.testing.assert_array_equal(compiled, plain)
    np.testing.assert_array_equal(kernels.path_points(path.coeffs, path.breaks, u), plain)


def test_compiled_taylor_coefficients_are_the_numpy_ones_bit_for_bit():
    from jerkpost.planner.path import _span_taylor
    from jerkpost.planner.robust import kernels

    rng = np.random.default_rng(11)
    for k in range(1, 6):
        for _ in range(30):
            n = int(rng.integers(k + 1, 30))
            inner = np.sort(rng.choice(np.linspace(0, 1, 9)[1:-1], size=n - k - 1))  # repeated knots too
            t = np.concatenate([np.zeros(k + 1), inner, np.ones(k + 1)])
            c = rng.normal(size=(n, int(rng.integers(1, 4)))) * 10.0
            spans = np.nonzero(np.diff(t[k:n + 1]) > 0)[0] + k
            np.testing.assert_array_equal(kernels.span_taylor(t, c, k, spans), _span_taylor(t, c, k, spans))
            path = PiecewisePolyPath.from_bspline(t, c, k)  # through the kernel, kernels being loaded
            assert path.n_pieces == spans.size
