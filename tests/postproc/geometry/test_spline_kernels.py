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
    np.testing.assert_allclose(sk.evaluate(t, c, u, nu), ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(Curve(t, c)(u, nu), ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_basis_is_a_partition_of_unity():
    rng = np.random.default_rng(2)
    t, _ = random_spline(rng)
    u = np.linspace(0, 1, 501)
    np.testing.assert_allclose(sk.evaluate(t, np.ones((t.size - 4, 3)), u, 0), 1.0, atol=1e-14)
    np.testing.assert_allclose(sk.evaluate(t, np.ones((t.size - 4, 3)), u, 1), 0.0, atol=1e-10)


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
    feet = sk.project(t, c, p, u_true + 2e-3, 4)
    np.testing.assert_allclose(feet, u_true, atol=1e-9)
    assert np.all((feet >= 0) & (feet <= 1))
    # and from far outside: clamped to the ends
    far = np.array([[-5.0, 0, 0], [20.0, 0, 0]])
    np.testing.assert_array_equal(sk.project(t, c, far, np.array([0.3, 0.7]), 20), [0.0, 1.0])
