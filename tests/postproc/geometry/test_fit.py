"""The curve fit (jerkpost.postproc.geometry.fit) and corner blends (jerkpost.postproc.geometry.corners): the
least-squares pieces against naive references, and the fitted curves' shape on dense
CAM micro-segments: few knots, no wiggles, the curvature of the surface they sample."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from jerkpost.postproc.geometry import corners

from jerkpost.postproc.geometry import fit as curve_fit
from jerkpost.postproc.geometry.fit import (
    chord_parameters,
    clamped_knots,
    fit_curve,
    lsq_spline,
    polyline_quadrature,
)
from jerkpost.postproc.geometry.toolpath import build_segments
from tests.helpers.path_deviation import deviation_both_ways, line, polyline, program


def random_knots(rng, n_interior=15):
    return clamped_knots(np.sort(rng.uniform(0.0, 1.0, n_interior)))


# ----------------------------------------------------------------------------------
# building blocks against naive references
# ----------------------------------------------------------------------------------
def test_lsq_spline_equals_dense_constrained_least_squares(monkeypatch):
    monkeypatch.setattr(curve_fit, "PENALTY", 0.0)
    rng = np.random.default_rng(2)
    t = random_knots(rng, 12)
    x = np.concatenate([[0.0], np.sort(rng.uniform(0, 1, 300)), [1.0]])
    y = np.c_[np.sin(4 * x), np.cos(3 * x), x**3]
    w = rng.uniform(0.5, 2.0, x.size)
    c = lsq_spline(t, x, y, w)
    a = BSpline.design_matrix(x, t, 3).toarray()
    n = t.size - 4
    rhs = y - np.outer(a[:, 0], y[0]) - np.outer(a[:, n - 1], y[-1])
    sw = np.sqrt(w)[:, None]
    ref = np.linalg.lstsq(a[:, 1 : n - 1] * sw, rhs * sw, rcond=None)[0]
    np.testing.assert_allclose(c[1:-1], ref, atol=1e-10)
    np.testing.assert_array_equal(c[0], y[0])
    np.testing.assert_array_equal(c[-1], y[-1])


def test_penalty_does_not_move_a_well_posed_fit(monkeypatch):
    rng = np.random.default_rng(3)
    t = random_knots(rng, 10)
    x = np.linspace(0, 1, 500)
    y = np.c_[np.sin(4 * x), x, x**2]
    c = lsq_spline(t, x, y)
    monkeypatch.setattr(curve_fit, "PENALTY", 0.0)
    c0 = lsq_spline(t, x, y)
    assert np.abs(BSpline(t, c, 3)(x) - BSpline(t, c0, 3)(x)).max() < 1e-6


def test_penalty_keeps_a_span_without_points_straight():
    # knots far finer than the points: the unpenalised system is singular
    t = clamped_knots(np.linspace(0, 1, 41)[1:-1])
    x = np.array([0.0, 0.5, 1.0])
    y = np.c_[x, 2 * x, 0 * x]
    c = lsq_spline(t, x, y)
    r = BSpline(t, c, 3)(np.linspace(0, 1, 1001))
    np.testing.assert_allclose(r[:, 1], 2 * r[:, 0], atol=1e-9)  # on the line: no wiggle
    np.testing.assert_allclose(r[:, 2], 0.0, atol=1e-12)
    assert np.all(np.diff(r[:, 0]) > 0)  # and running forward


def test_polyline_quadrature_integrates_the_polyline_exactly():
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(40, 3))
    u, _ = chord_parameters(pts)
    t = random_knots(rng, 7)
    qu, qw, qp = polyline_quadrature(t, u, pts)
    assert qw.sum() == pytest.approx(1.0, abs=1e-14)
    trapezoid = np.sum(0.5 * (pts[1:] + pts[:-1]) * np.diff(u)[:, None], axis=0)
    np.testing.assert_allclose(np.sum(qw[:, None] * qp, axis=0), trapezoid, atol=1e-13)
    # and a degree-4 integrand (cubic times linear) on one interval exactly
    f = qu**4
    assert np.sum(qw * f) == pytest.approx(0.2, abs=1e-13)


def test_fit_needs_two_points():
    p = np.zeros((1, 3))
    with pytest.raises(ValueError):
        fit_curve(p, np.zeros(1), np.ones(1), p, np.zeros(1), 0.01, 0.01, 1.0)


def test_two_points_give_the_straight_line_uniformly():
    p = np.array([[0.0, 0, 0], [3.0, 4, 0]])
    res = fit_curve(p, np.array([0.0, 1.0]), np.full(2, 0.01), p, np.array([0.0, 1.0]), 0.01, 0.01, 5.0)
    assert res.converged
    u = np.linspace(0, 1, 11)
    np.testing.assert_allclose(res.spline(u), u[:, None] * p[1], atol=1e-12)


# ----------------------------------------------------------------------------------
# corner blends
# ----------------------------------------------------------------------------------
def test_blend_geometry_formula():
    theta = np.radians([30.0, 90.0, 92.0])
    d = 0.0045
    length, dev = corners.blend_geometry(theta, d, np.full(3, 10.0), np.full(3, 10.0), np.zeros(3), 0.0)
    np.testing.assert_allclose(dev, d)  # legs long, straight: the full depth is used
    np.testing.assert_allclose(length, 4 * d / np.sin(theta / 2))


def test_blend_shrinks_to_half_the_shorter_block_and_on_curved_blocks():
    theta = np.radians([60.0, 60.0])
    length, dev = corners.blend_geometry(theta, 0.0045, np.array([0.01, 10.0]), np.array([10.0, 10.0]),
                                         np.array([0.0, 4.0]), 0.0005)
    assert length[0] == pytest.approx(0.005)
    assert length[1] == pytest.approx(np.sqrt(2 * 0.0005 / 4.0))
    assert np.all(dev <= 0.0045 + 0.0005 + 1e-15)


def test_blend_is_tangent_with_zero_end_curvature_and_cuts_by_its_depth():
    v = np.array([[1.0, 0, 0]])
    a = np.array([[1.0, 0, 0]])
    b = np.array([[0.0, 1, 0]])
    theta = np.array([np.pi / 2])
    length, dev = corners.blend_geometry(theta, 0.01, np.array([1.0]), np.array([1.0]), np.zeros(1), 0.0)
    pts, phase = corners.blend_points(v, a, b, theta, length)
    p = pts[0]
    np.testing.assert_allclose(p[0], v[0] - length[0] * a[0], atol=1e-15)
    np.testing.assert_allclose(p[-1], v[0] + length[0] * b[0], atol=1e-15)
    assert np.all(np.diff(phase[0]) > 0) and phase[0, 0] == 0 and phase[0, -1] == 1
    # the shape's middle (its own parameter 1/2) is the depth d from the vertex, and no
    # sample is nearer
    from jerkpost.postproc.geometry import blends

    shape = corners.shapes_for(theta)[0]
    mid = shape.points(float(theta[0]), np.array([0.5]))[0] * length[0]  # frame: T1 at 0, V at (L, 0)
    assert np.hypot(mid[0] - length[0], mid[1]) == pytest.approx(dev[0], rel=1e-12)
    assert np.linalg.norm(p - v[0], axis=1).min() >= dev[0] * (1 - 1e-12)
    assert shape is blends.SHAPE["bezier"]
    # end curvature zero: the first three samples are collinear to O(h^3)
    h1, h2 = p[1] - p[0], p[2] - p[1]
    kappa0 = 2 * np.linalg.norm(np.cross(h1, h2)) / (np.linalg.norm(h1) * np.linalg.norm(h2) * np.linalg.norm(h1 + h2))
    kappa_mid = 2 * np.linalg.norm(np.cross(p[p.shape[0] // 2] - p[p.shape[0] // 2 - 1],
                                            p[p.shape[0] // 2 + 1] - p[p.shape[0] // 2]))
    assert kappa0 < 0.1 / length[0] and kappa_mid > 0


# ----------------------------------------------------------------------------------
# shape on CAM micro-segments
# ----------------------------------------------------------------------------------
A, LAM = 2.0, 5.0  # y = A sin(x / LAM): curvature up to A / LAM^2 = 0.08 / mm


def sine_polyline(n=1500, seed=5):
    """0.05-0.2 mm steps along a planar sine, rounded to 4 decimals as CAM writes."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, n))])
    return np.round(np.c_[x, A * np.sin(x / LAM), np.zeros_like(x)], 4)


def signed_curvature_xy(path, u):
    d1, d2 = path(u, 1), path(u, 2)
    return (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.linalg.norm(d1, axis=1) ** 3


def sign_changes(k, floor):
    s = np.sign(k[np.abs(k) > floor])
    return int(np.sum(s[1:] != s[:-1]))


def test_micro_segments_become_a_smooth_curve_with_far_fewer_knots():
    pts = sine_polyline()
    seg = build_segments(program(polyline(pts)))[0]
    assert len(seg.blocks) == 1500
    assert seg.path.n_pieces <= 1500 / 10  # measured: 66 pieces
    d_out, d_in = deviation_both_ways(seg, 0.0005)
    assert max(d_out, d_in) <= 0.01 + 0.00025


def test_a_segments_path_is_its_fitted_spline_as_the_fit_checked_it():
    """The planner's path is the spline's piecewise form, bit for bit, and the very
    object the fit measured its deviation on (made once)."""
    from jerkpost.planner.path import PiecewisePolyPath

    seg = build_segments(program(polyline(sine_polyline())))[0]
    again = PiecewisePolyPath.from_bspline(*seg.spline, 3)
    np.testing.assert_array_equal(seg.path.breaks, again.breaks)
    np.testing.assert_array_equal(seg.path.coeffs, again.coeffs)
    made = []
    real = PiecewisePolyPath.from_bspline.__func__

    def counting(cls, *a, **k):
        made.append(1)
        return real(cls, *a, **k)

    pts = sine_polyline()
    u, length = chord_parameters(pts)
    try:
        PiecewisePolyPath.from_bspline = classmethod(counting)
        res = fit_curve(pts, u, np.full(len(pts), 0.01), pts, u, bound=0.01, dense=0.001, length=length)
        assert len(made) == res.rounds  # one conversion per round, none after
    finally:
        PiecewisePolyPath.from_bspline = classmethod(real)
    assert res.path.n_pieces == np.unique(res.t).size - 1


def test_micro_segments_fit_has_the_curvature_of_the_sampled_curve_and_no_wiggles():
    pts = sine_polyline()
    seg = build_segments(program(polyline(pts)))[0]
    u = np.linspace(0.0, 1.0, 200001)
    x = seg.path(u)[:, 0]
    k_fit = signed_curvature_xy(seg.path, u)
    k_true = -(A / LAM**2) * np.sin(x / LAM) / (1 + (A / LAM * np.cos(x / LAM)) ** 2) ** 1.5
    k_max = A / LAM**2
    # no extra curvature: within 10 % of the sampled curve's largest curvature everywhere
    # (measured: 5 %, from a deviation of up to 0.92 tolerance)
    assert np.abs(k_fit - k_true).max() <= 0.1 * k_max
    assert np.abs(k_fit).max() <= 1.1 * k_max
    # no wiggles: the fit turns the other way exactly where the sine does (its
    # inflections), counted away from the ends where the sine starts with zero curvature
    inner = (u > 0.01) & (u < 0.99)
    assert sign_changes(k_fit[inner], 1e-4 * k_max) == sign_changes(k_true[inner], 1e-4 * k_max)


def test_polyline_on_a_circle_keeps_one_sense_of_turning():
    rng = np.random.default_rng(6)
    th = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, 600) / 15.0)])
    pts = np.round(np.c_[15 * np.cos(th), 15 * np.sin(th), np.zeros_like(th)], 4)
    seg = build_segments(program(polyline(pts)))[0]
    u = np.linspace(0, 1, 100001)
    k = signed_curvature_xy(seg.path, u)
    assert k.min() > 0  # counter-clockwise all the way: no sign change
    np.testing.assert_allclose(k, 1 / 15.0, rtol=0.05)
    assert seg.path.n_pieces < 600 / 20


def test_rounded_corner_has_no_overshoot_wiggle():
    # a 60 degree turn between two micro-segment legs (blended: corners up to the measured
    # stop angle, 68 degrees at 0.01 mm, are faster blended than stopped): one-signed
    leg = np.linspace(0, 5, 51)
    c, s_ = np.cos(np.pi / 3), np.sin(np.pi / 3)
    pts = np.r_[np.c_[leg, 0 * leg, 0 * leg], np.c_[5 + c * leg[1:], s_ * leg[1:], 0 * leg[1:]]]
    segs = build_segments(program(polyline(pts)))
    assert len(segs) == 1  # blended, not stopped
    seg = segs[0]
    u = np.linspace(0, 1, 400001)
    k = signed_curvature_xy(seg.path, u)
    assert k.max() > 10  # it does turn, tightly (radius about 0.06 mm)
    assert k.min() >= -0.01 * k.max()


def test_surface_path_curvature_matches_the_surface():
    """A pass over the benchmark's smooth surface: a 3D curve whose curvature is known."""
    rng = np.random.default_rng(7)
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, 1200))])
    y0 = 3.0

    def z(x):
        return 2.0 * np.sin(x / 15.0) * np.cos(y0 / 11.0) + 0.5 * np.sin(x / 4.0 + y0 / 7.0)

    def z1(x):
        return 2.0 / 15 * np.cos(x / 15.0) * np.cos(y0 / 11.0) + 0.5 / 4 * np.cos(x / 4.0 + y0 / 7.0)

    def z2(x):
        return -2.0 / 225 * np.sin(x / 15.0) * np.cos(y0 / 11.0) - 0.5 / 16 * np.sin(x / 4.0 + y0 / 7.0)

    pts = np.round(np.c_[x, np.full_like(x, y0), z(x)], 4)
    seg = build_segments(program(polyline(pts)))[0]
    assert seg.path.n_pieces <= 1200 / 10
    u = np.linspace(0, 1, 100001)
    d1, d2 = seg.path(u, 1), seg.path(u, 2)
    k_fit = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    xs = seg.path(u)[:, 0]
    k_true = np.abs(z2(xs)) / (1 + z1(xs) ** 2) ** 1.5  # curve (x, y0, z(x)) in a plane
    assert np.abs(k_fit - k_true).max() <= 0.1 * k_true.max()
    d_out, d_in = deviation_both_ways(seg, 0.0005)
    assert max(d_out, d_in) <= 0.01 + 0.00025


def test_fit_reports_its_deviation_and_converges_on_a_straight_polyline():
    p = np.c_[np.linspace(0, 10, 21), np.zeros(21), np.zeros(21)]
    u, length = chord_parameters(p)
    res = fit_curve(p, u, np.full(21, 0.01), p, u, 0.01, 0.01, length)
    assert res.converged and res.to_program < 1e-12 and res.from_program < 1e-12


@pytest.mark.parametrize("rounds", [1, 2, 3, 5, 8])
def test_reported_deviation_is_that_of_the_returned_curve(monkeypatch, rounds):
    # stopped after any number of rounds (converged or not), the distances a fit reports
    # are measured on the curve it returns, not on an earlier round's
    monkeypatch.setattr(curve_fit, "MAX_ROUNDS", rounds)
    rng = np.random.default_rng(rounds)
    s = np.linspace(0, 1, 400)
    pts = np.c_[30 * s, 2 * np.sin(9 * s) + 0.3 * np.sign(np.sin(40 * s)), np.zeros_like(s)]
    u, length = chord_parameters(pts)
    targets = np.where(rng.uniform(size=s.size) < 0.1, 0.02, 0.2)
    res = fit_curve(pts, u, targets, pts, u, 0.2, 0.1, length)
    again = curve_fit.deviation(curve_fit.Curve(res.t, res.c), pts, u, length, 0.1, 0.2)
    assert res.to_program == again.to_program
    assert res.from_program == again.from_program


def test_zero_length_between_segments_in_a_fit_run():
    seg = build_segments(program(line([0, 0, 0], [1, 0, 0]), line([1, 0, 0], [1, 0, 0]), line([1, 0, 0], [2, 0.1, 0])))
    assert len(seg) == 1


def test_speed_band_rounds_are_bounded(monkeypatch):
    """A fit whose speed never meets the band stops after MAX_SPEED_ROUNDS rounds that
    split for it (not after MAX_ROUNDS), within the tolerance but not converged."""
    p = np.c_[np.linspace(0, 10, 201), np.sin(np.linspace(0, 3, 201)), np.zeros(201)]
    u, length = chord_parameters(p)
    monkeypatch.setattr(curve_fit, "_uneven", lambda spl, t, length, band: np.array([0.5]))
    res = fit_curve(p, u, np.full(p.shape[0], 0.01), p, u, 0.01, 0.01, length, speed_band=(0.6, 1.7))
    assert not res.converged and max(res.to_program, res.from_program) <= 0.01
    tolerance_rounds = fit_curve(p, u, np.full(p.shape[0], 0.01), p, u, 0.01, 0.01, length).rounds
    # the round that meets the tolerance is the first that splits for the band
    assert res.rounds == tolerance_rounds - 1 + curve_fit.MAX_SPEED_ROUNDS < curve_fit.MAX_ROUNDS
