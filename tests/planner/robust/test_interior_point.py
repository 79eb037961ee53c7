"""The interior point's parts: the B-spline profile, the kernels, the warm start, the
solver's feasibility, the dense check's kernel and its node consistency check."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jerkpost.planner.robust import dense_check, engine, interior_point, kernels, warm_start
from jerkpost.planner.robust.grid import build_grid
from jerkpost.planner.robust.phase_timing import PhaseTiming
from jerkpost.planner.robust.profile import BProfile
from jerkpost.planner.robust.rows import build_rows

from tests.helpers.plans import random_case


def _setup(seed=3):
    path, lim, pc = random_case(seed)
    us = engine.end_piece_estimate(path, lim, pc, False)
    ue = engine.end_piece_estimate(path, lim, pc, True)
    grid = build_grid(engine.mandatory_nodes(path, pc), 1 / 300, us, ue)
    factor = np.ones(grid.size - 1)
    rows = build_rows(path, lim, pc, grid, factor, engine.PLAN_MARGIN)
    return path, lim, pc, grid, factor, rows


def test_profile_nodes_are_a_c1_quadratic_spline():
    rng = np.random.default_rng(0)
    grid = np.unique(np.concatenate([[0, 1], rng.uniform(0, 1, 40)]))
    prof = BProfile(grid)
    x = rng.uniform(0.5, 2.0, prof.n)
    b, d = prof.nodes(x)
    h = np.diff(grid)
    # every interior interval: b_{j+1} = b_j + h (d_j + d_{j+1}) / 2 (PhaseTiming's form)
    j = np.arange(1, prof.N - 1)
    np.testing.assert_allclose(b[j + 1], b[j] + h[j] * (d[j] + d[j + 1]) / 2, rtol=1e-12)
    # start and end pieces: d_1 = 4 b_1 / (3 h_0), d_{N-1} = -4 b_{N-1} / (3 h_{N-1})
    assert d[1] == pytest.approx(4 * b[1] / (3 * h[0]), rel=1e-12)
    assert d[-2] == pytest.approx(-4 * b[-2] / (3 * h[-1]), rel=1e-12)
    # the point bases reproduce b, b' of the nodes
    pb = prof.basis(j, np.zeros(j.size))
    xl = np.stack([np.where((pb.base + q >= 0) & (pb.base + q < prof.n), x[np.clip(pb.base + q, 0, prof.n - 1)], 0)
                   for q in range(3)], axis=1)
    np.testing.assert_allclose(np.sum(pb.B * xl, axis=1), b[j], rtol=1e-12)
    np.testing.assert_allclose(np.sum(pb.D * xl, axis=1), d[j], rtol=1e-10, atol=1e-12)


def test_restart_on_a_refined_grid_is_exact_knot_insertion():
    path, lim, pc, grid, factor, rows = _setup()
    x = warm_start.start_point(path, lim, pc, grid, factor, rows)
    b, d = rows.profile.nodes(x)
    old = PhaseTiming(grid, b, d)
    mids = 0.5 * (grid[5:-5:7] + grid[6:-4:7])
    fine = np.unique(np.concatenate([grid, mids]))
    rows2 = build_rows(path, lim, pc, fine, np.ones(fine.size - 1), engine.PLAN_MARGIN)
    x2 = warm_start.from_timing(rows2, old) / warm_start.RESTART_MARGIN
    b2, d2 = rows2.profile.nodes(x2)
    new = PhaseTiming(fine, b2, d2)
    u = np.linspace(grid[1], grid[-2], 3001)
    np.testing.assert_allclose(new.b_form(u)[0], old.b_form(u)[0], rtol=1e-9)


def test_pentadiagonal_solve_matches_a_dense_solve():
    rng = np.random.default_rng(1)
    n = 50
    M = np.zeros((n, n))
    for k in range(3):
        v = rng.uniform(-1, 1, n - k)
        M += np.diag(v, k) + (np.diag(v, -k) if k else 0)
    M += np.eye(n) * 6.0
    rhs = rng.normal(size=n)
    out = np.empty(n)
    kernels.solve_penta(np.diag(M).copy(), np.diag(M, 1).copy(), np.diag(M, 2).copy(), rhs, out)
    np.testing.assert_allclose(out, np.linalg.solve(M, rhs), rtol=1e-10)


def test_warm_start_and_solution_are_strictly_feasible():
    path, lim, pc, grid, factor, rows = _setup()
    sargs = (rows.base, rows.B, rows.L, rows.Jl, rows.A, rows.Al, rows.U, rows.T, rows.Ut)
    x0 = warm_start.start_point(path, lim, pc, grid, factor, rows)
    assert np.all(kernels.point_scale(x0, *sargs) >= 1.0)
    res = interior_point.solve(rows, x0)
    assert res.converged
    assert np.all(kernels.point_scale(res.x, *sargs) >= 1.0)
    assert np.all(res.x > 0)
    assert res.T_proxy < 0.9 * interior_point.time_proxy(rows, x0)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, 10.0), min_size=8, max_size=60), st.floats(0.01, 2.0))
def test_opening_in_time_never_exceeds_the_profile(values, window):
    b = np.array([0.0] + values + [0.0])
    t = np.cumsum(np.concatenate([[0.0], np.full(b.size - 1, 0.1)]))
    w = np.minimum(window, 0.5 * np.minimum(t, t[-1] - t))
    out = kernels.open_in_time(t, b, w)
    assert np.all(out <= b + 1e-12)


def test_dense_check_kernel_bounds_the_sampled_ratios():
    path, lim, pc = random_case(5)
    plan = engine.plan_robust(path, lim, pc)
    tm = plan.timing
    got = dense_check._measure_chunk(path, tm, lim, pc, np.arange(tm.n))
    r, _ = dense_check._ratios(path, tm, lim, pc, np.linspace(0, 1, dense_check.CHECK_POINTS))
    sampled = r.max(axis=(1, 3))
    assert np.all(got >= sampled * (1 - 1e-12) - 1e-15)
    assert np.max(got.max(axis=1)) <= 1.0


def test_a_time_law_off_its_nodes_fails_the_dense_check():
    """An interval whose time was solved on a wrong branch must never pass: state(t)
    at the node times is compared with the nodes."""
    path, lim, pc = random_case(5)
    plan = engine.plan_robust(path, lim, pc)
    tm = plan.timing
    ratio, _ = dense_check.measure(path, tm, lim, pc)
    assert np.all(np.isfinite(ratio))
    k = tm.n // 2
    tm.durations[k] *= 1.01  # as if interval k had been timed on another branch
    tm.t = np.concatenate([[0.0], np.cumsum(tm.durations)])
    ratio, _ = dense_check.measure(path, tm, lim, pc)
    assert not np.isfinite(ratio[k])


def test_newton_direction_on_a_hessian_singular_in_rounding():
    """Second-difference rows (1, -2, 1) with weights over 15 decades: positive
    semi-definite with the null space {1, u}, a ridge of 1e-20 of the largest entry.
    The plain LDL^T overflows to NaN on it (as on a blur_torus segment near the end of
    a solve); the damped direction is finite and a descent direction."""
    n = 2000
    rng = np.random.default_rng(1)
    H0, H1, H2 = np.zeros(n), np.zeros(n), np.zeros(n)
    a = np.array([1.0, -2.0, 1.0])
    for p in range(n - 2):
        w = 10 ** rng.uniform(0, 15)
        H0[p:p + 3] += w * a * a
        H1[p] += w * a[0] * a[1]
        H1[p + 1] += w * a[1] * a[2]
        H2[p] += w * a[0] * a[2]
    H0 += 1e-20 * H0.max()
    g = rng.normal(size=n)
    plain = np.empty(n)
    kernels.solve_penta(H0, H1, H2, -g, plain)
    assert not np.all(np.isfinite(plain))  # the case is a hard one
    dx = np.empty(n)
    dec = kernels._newton_direction(g, H0.copy(), H1, H2, dx, np.empty(n), np.empty(n), np.empty(n))
    assert np.isfinite(dec) and dec > 0
    assert np.all(np.isfinite(dx))
    assert float(g @ dx) < 0
