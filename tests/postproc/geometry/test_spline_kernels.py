"""The fit's compiled loops (jerkpost.postproc.geometry.spline_kernels) against scipy's
B-splines and the numpy forms of the same sums."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from jerkpost.postproc.geometry import fit as curve_fit
from jerkpost.postproc.geometry import spline_kernels as sk
from jerkpost.postproc.geometry.fit import Curve, chord_parameters, clamped_knots, legendre_rule


def random_spline(rng, n_interior=15):
    t = clamped_knots(np.sort(rng.uniform(0.0, 1.0, n_interior)))
    return t, rng.normal(size=(t.size - 4, 3))


@pytest.mark.parametrize("nu", [0, 1, 2])
def test_evaluate_matches_scipy_everywhere_including_knots_and_ends(nu):
    rng = np.random.default_rng(1)
    t, c = random_spline(rng)
    u = np.concatenate([[0.0, 1.0], t[4:-4], rng.uniform(0, 1, 400)])  # unsorted on purpose
    ref = BSpline(t, c, 3)(u, nu)
    np.testing.assert_allclose(sk.evaluate(*Curve(t, c).pieces, u, nu), ref, rtol=1e-12,
                               atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(Curve(t, c)(u, nu), ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_basis_is_a_partition_of_unity():
    rng = np.random.default_rng(2)
    t, _ = random_spline(rng)
    u = np.linspace(0, 1, 501)
    np.testing.assert_allclose(Curve(t, np.ones((t.size - 4, 3)))(u, 0), 1.0, atol=1e-14)
    np.testing.assert_allclose(Curve(t, np.ones((t.size - 4, 3)))(u, 1), 0.0, atol=1e-10)


def test_normal_equations_are_the_design_matrix_products():
    rng = np.random.default_rng(3)
    t, _ = random_spline(rng, 12)
    x = np.concatenate([[0.0], np.sort(rng.uniform(0, 1, 300)), [1.0]])
    y = np.c_[np.sin(4 * x), np.cos(3 * x), x**3]
    w = rng.uniform(0.5, 2.0, x.size)
    ab, rhs = sk.normal_equations(t, x, w, y)
    a = BSpline.design_matrix(x, t, 3).toarray()
    full = a.T @ (w[:, None] * a)
    n = t.size - 4
    for k in range(4):  # upper band: ab[3 - k, j] = A[j - k, j]
        np.testing.assert_allclose(ab[3 - k, k:], np.diagonal(full, k), atol=1e-13)
    np.testing.assert_allclose(rhs, a.T @ (w[:, None] * y), atol=1e-13)
    assert ab.shape == (4, n)


def test_polyline_normal_equations_are_those_of_the_quadrature_nodes():
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(60, 3))
    u, _ = chord_parameters(pts)
    t, _ = random_spline(rng, 9)
    t = clamped_knots(np.union1d(t[4:-4], u[10:13]))  # knots that coincide with data parameters
    qu, qw, qp = curve_fit.polyline_quadrature(t, u, pts)
    ab1, r1 = sk.normal_equations(t, qu, qw, qp)
    ab2, r2 = sk.polyline_normal_equations(t, u, pts, *legendre_rule(curve_fit.GAUSS_NODES))
    np.testing.assert_allclose(ab2, ab1, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(r2, r1, rtol=1e-13, atol=1e-15)
    c1 = curve_fit.lsq_spline(t, qu, qp, qw, ends=(pts[0], pts[-1]))
    c2 = curve_fit.lsq_polyline(t, u, pts)
    np.testing.assert_allclose(c2, c1, rtol=1e-10, atol=1e-12)


def test_project_finds_the_nearest_point_of_a_nearby_curve():
    rng = np.random.default_rng(5)
    t = clamped_knots(np.linspace(0, 1, 9)[1:-1])
    s = np.linspace(0, 1, t.size - 4)
    c = np.c_[10 * s, np.sin(3 * s), 0.5 * s**2]
    curve = BSpline(t, c, 3)
    u_true = np.sort(rng.uniform(0.05, 0.95, 200))
    normal = np.cross(curve(u_true, 1), [0.0, 0.0, 1.0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    p = curve(u_true) + 1e-3 * normal  # off the curve along its normal: the foot is u_true
    feet = sk.project(*Curve(t, c).pieces, p, u_true + 2e-3, 4)
    np.testing.assert_allclose(feet, u_true, atol=1e-9)
    assert np.all((feet >= 0) & (feet <= 1))
    # and from far outside: clamped to the ends
    far = np.array([[-5.0, 0, 0], [20.0, 0, 0]])
    np.testing.assert_array_equal(sk.project(*Curve(t, c).pieces, far, np.array([0.3, 0.7]), 20), [0.0, 1.0])


def _near_polyline(rng, t, c, n=120):
    """Points near the curve (t, c), in order, with parameters: a program polyline."""
    u = np.sort(rng.uniform(0.0, 1.0, n))
    u[0], u[-1] = 0.0, 1.0
    return BSpline(t, c, 3)(u) + rng.normal(scale=2e-3, size=(n, 3)), u


def test_program_to_curve_is_one_newton_step_per_point_from_scipys_curve():
    rng = np.random.default_rng(6)
    t, c = random_spline(rng)
    ref, feet = _near_polyline(rng, t, c)
    dense, bound = 0.01, 3e-3
    best, bad = sk.program_to_curve(*Curve(t, c).pieces, ref, feet, dense, bound)
    # the same points and one Newton step on (r - p) . r', with scipy's B-spline
    spl = BSpline(t, c, 3)
    pieces = np.maximum(1, np.ceil(np.linalg.norm(np.diff(ref, axis=0), axis=1) / dense)).astype(int)
    f = np.concatenate([np.arange(n) / n for n in pieces] + [[0.0]])
    k = np.concatenate([np.full(n, i) for i, n in enumerate(pieces)] + [[ref.shape[0] - 1]])
    k1 = np.minimum(k + 1, ref.shape[0] - 1)
    p = ref[k] + f[:, None] * (ref[k1] - ref[k])
    x = feet[k] + f * (feet[k1] - feet[k])
    e0, e1, e2 = spl(x) - p, spl(x, 1), spl(x, 2)
    fp = np.sum(e1 * e1, 1) + np.sum(e0 * e2, 1)
    fp = np.where(fp > 0, fp, np.sum(e1 * e1, 1))
    x = np.clip(x - np.sum(e0 * e1, 1) / fp, 0.0, 1.0)
    d = np.linalg.norm(spl(x) - p, axis=1)
    assert (d > bound).sum() > 10 and (d <= bound).sum() > 10  # both kinds of point
    assert best == pytest.approx(d.max(), rel=1e-12)
    np.testing.assert_allclose(bad, x[d > bound], rtol=0, atol=1e-12)


def test_curve_to_program_is_the_distance_to_the_bracketing_chords():
    rng = np.random.default_rng(7)
    t, c = random_spline(rng)
    ref, feet = _near_polyline(rng, t, c)
    us = curve_fit.curve_samples(t, 3.0, 0.01)
    bound = 2e-3
    best, bad = sk.curve_to_program(*Curve(t, c).pieces, us, feet, ref, bound, 1)
    q = BSpline(t, c, 3)(us)

    def to_chord(k):
        a, b = ref[k], ref[np.minimum(k + 1, ref.shape[0] - 1)]
        w = np.clip(np.sum((q - a) * (b - a), 1) / np.maximum(np.sum((b - a) ** 2, 1), 1e-300), 0, 1)
        return np.linalg.norm(q - a - w[:, None] * (b - a), axis=1)

    last = ref.shape[0] - 2
    k = np.clip(np.searchsorted(feet, us, side="right") - 1, 0, last)
    d = to_chord(k)
    far = d > bound
    d = np.where(far, np.minimum.reduce([d] + [to_chord(np.clip(k + o, 0, last)) for o in (-1, 0, 1)]), d)
    assert (d > bound).sum() > 10 and (d <= bound).sum() > 10
    assert best == pytest.approx(d.max(), rel=1e-12)
    np.testing.assert_array_equal(bad, us[d > bound])


def test_banded_cholesky_solves_as_scipys_solveh_banded():
    from scipy.linalg import solveh_banded

    rng = np.random.default_rng(9)
    for n in (1, 2, 3, 4, 5, 9, 200):
        # a random symmetric positive definite matrix of half bandwidth 3
        m = rng.normal(size=(n, n)) * (np.abs(np.subtract.outer(np.arange(n), np.arange(n))) <= 1)
        a = m @ m.T + 0.1 * np.eye(n)
        ab = np.zeros((4, n))
        for k in range(4):
            ab[3 - k, k:] = np.diagonal(a, k)
        rhs = rng.normal(size=(n, 3))
        keep = (ab.copy(), rhs.copy())
        x = sk.solve_banded_spd(ab, rhs)
        np.testing.assert_allclose(x, solveh_banded(ab, rhs), rtol=1e-9, atol=1e-11)
        np.testing.assert_allclose(a @ x, rhs, atol=1e-9)
        np.testing.assert_array_equal(ab, keep[0])
        np.testing.assert_array_equal(rhs, keep[1])
    ab = np.array([[0.0, 1.0], [1.0, -1.0]])  # half bandwidth 1 padded: not positive definite
    assert np.isnan(sk.solve_banded_spd(np.vstack([np.zeros((2, 2)), ab]), np.ones((2, 3)))).any()
