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


@settings(max_examples=300, deadline=None)
@given(st.lists(st.floats(0.0, 10.0), min_size=8, max_size=60), st.floats(0.01, 0.5), st.floats(1.0, 1e3),
       st.floats(1.0, 1e2))
def test_jerk_envelope_stays_below_the_profile_and_rises_as_an_s_curve(values, dt, J, A):
    v = np.array([0.0] + values + [0.0])
    t = np.arange(v.size) * dt
    out = kernels.jerk_envelope(t, v, np.full(v.size, J), np.full(v.size, A))
    assert np.all(out <= v)
    assert np.all(out >= 0.0)
    # its speed leaves every dip as an S-curve would: the mean acceleration of a step
    # is at most A in size and at most J dt above the step's before (where the forward
    # and backward passes meet, at a crest, it may fall at once: the warm start's
    # local scaling takes the jerk there)
    slope = np.diff(out) / dt
    assert np.all(np.abs(slope) <= A * (1 + 1e-9))
    assert np.all(np.diff(slope) <= J * dt * (1 + 1e-9) + 1e-9)


def test_jerk_envelope_leaves_a_stop_as_an_s_curve():
    # at rest in the middle of a cruise at 10: the envelope is the S-curve from rest
    # (J 100, A 5: jerk phase 0.05 s) on both sides, to rounding
    t = np.linspace(0.0, 2.0, 2001)
    v = np.full(t.size, 10.0)
    v[0] = v[-1] = v[1000] = 0.0
    J, A = 100.0, 5.0
    out = kernels.jerk_envelope(t, v, np.full(t.size, J), np.full(t.size, A))
    tau = np.abs(t - 1.0)
    tj = A / J
    scurve = np.where(tau <= tj, 0.5 * J * tau**2, 0.5 * A * tj + A * (tau - tj))
    near = tau < 0.5
    np.testing.assert_allclose(out[near], np.minimum(scurve[near], 10.0), rtol=1e-9, atol=1e-12)


def test_warm_start_of_a_profile_raster_is_near_its_solution():
    """The start of a CAM-like profile raster (one blended segment of ~500 short G1
    blocks whose speed dips every few blocks) is within 3 times the first solve's
    time; the erosion over A / J windows it replaced gave 4.4 (and 80 against 63
    Newton steps)."""
    from jerkpost.planner import AxisLimits
    from jerkpost.postproc.api import retime
    from tests.helpers.rasters import profile_raster_gcode

    lim = AxisLimits(jerk=5e4, acceleration=3000.0, velocity=200.0)
    job = retime(profile_raster_gcode(), lim)
    curved = [s for s in job.segments
              if getattr(s, "kind", None) == "feed" and engine.affine_direction(s.path) is None]
    seg = max(curved, key=lambda s: len(s.blocks))
    assert len(seg.blocks) > 400
    path, pc = seg.path, seg.constraints(None, None)
    us = engine.end_piece_estimate(path, lim, pc, False)
    ue = engine.end_piece_estimate(path, lim, pc, True)
    grid = build_grid(engine.mandatory_nodes(path, pc), engine.HMAX, us, ue)
    factor = np.ones(grid.size - 1)
    rows = build_rows(path, lim, pc, grid, factor, engine.PLAN_MARGIN)
    x0 = warm_start.start_point(path, lim, pc, grid, factor, rows)
    res = interior_point.solve(rows, x0, gap=engine.ROUND_GAP)
    assert interior_point.time_proxy(rows, x0) < 3.0 * res.T_proxy


def test_dense_check_kernel_bounds_the_sampled_ratios():
    path, lim, pc = random_case(5)
    plan = engine.plan_robust(path, lim, pc)
    tm = plan.timing
    got = dense_check._measure_chunk(path, tm, lim, pc, np.arange(tm.n))
    r, _ = dense_check._ratios(path, tm, lim, pc, np.linspace(0, 1, dense_check.CHECK_POINTS))
    sampled = r.max(axis=(1, 3))
    assert np.all(got >= sampled * (1 - 1e-12) - 1e-15)
    assert np.max(got.max(axis=1)) <= 1.0


def _zoomed_ratios_computing_every_sample(path, tm, lim, pc, ivs):
    """dense_ratios written out in Python with every zoom sample computed (no values
    taken from the level before), each sample by the compiled kernels._ratios_at."""
    from jerkpost.planner.robust.dense_check import CHECK_POINTS, ZOOM_FROM, reciprocals

    u = tm.u
    N = u.size - 1
    mid = 0.5 * (u[:-1] + u[1:])
    pieces = path.piece_index(mid).astype(np.int64)
    iJ, iA, iV, iF = reciprocals(lim, pc.feed_at(mid).astype(float))
    eps = np.inf if pc.chord_error is None else float(pc.chord_error)
    Ts = 0.0 if pc.period is None else float(pc.period)
    K0, K1 = tm.b[1] / tm.h[0] ** (4.0 / 3.0), tm.b[-2] / tm.h[-1] ** (4.0 / 3.0)
    tmp, r1, r2, r3 = np.empty(5), np.empty(3), np.empty(3), np.empty(3)
    P = CHECK_POINTS
    out = np.zeros((len(ivs), 5))

    def at(i, uu):
        kernels._ratios_at(path.coeffs, path.breaks, int(pieces[i]), int(i), N, float(uu), float(u[i]), float(tm.b[i]),
                           float(tm.d[i]), float(tm._k[i]), K0, K1, tm._sigma0, tm._sigma1, iJ, iA, iV, float(iF[i]),
                           eps, Ts, tmp, r1, r2, r3)
        return tmp.copy()

    for q, i in enumerate(ivs):
        h = u[i + 1] - u[i]
        coarse = np.array([at(i, u[i + 1] if m == P - 1 else u[i] + m / (P - 1) * h) for m in range(P)])
        out[q] = coarse.max(axis=0)
        for c in range(5):
            if out[q, c] < ZOOM_FROM:
                continue
            for m in range(P):
                v = coarse[m, c]
                if v < ZOOM_FROM or (m > 0 and coarse[m - 1, c] > v) or (m < P - 1 and coarse[m + 1, c] > v):
                    continue
                step, centre = 1.0 / (P - 1), m / (P - 1)
                for _ in range(3):
                    best, bc = -1.0, centre
                    for mm in range(9):
                        rho = min(max(centre + step * (mm - 4) / 4.0, 0.0), 1.0)
                        r = at(i, u[i] + rho * h)
                        out[q] = np.maximum(out[q], r)
                        if r[c] > best:
                            best, bc = r[c], rho
                    centre, step = bc, step / 4.0
    return out


def test_dense_check_zooms_reuse_samples_bit_for_bit():
    """The zooms take three of each level's samples from the level before; the figures
    are those of the loop that computes every sample.  The plans' b is given a bump in
    every interval (its slope at the nodes moved up and down in turn) and the velocity
    limits are put at the sampled peaks, so that velocity and jerk peak between samples
    and the zooms find them (on the plans themselves the peaks are at the nodes)."""
    from jerkpost.planner import AxisLimits

    checked = 0
    for seed in (5, 11):
        path, lim, pc = random_case(seed)
        tm = engine.plan_robust(path, lim, pc).timing
        d = tm.d.copy()
        i = np.arange(2, tm.n - 1)
        d[i] += np.where(i % 2 == 0, 1.0, -1.0) * 0.3 * tm.b[i] / tm.h[i]
        wavy = PhaseTiming(tm.u, tm.b, d)
        rho = np.linspace(0, 1, dense_check.CHECK_POINTS)
        _, axes = dense_check._ratios(path, wavy, lim, pc, rho)
        V = np.nanmax(np.abs(axes[:, 2]), axis=0) * 1.001
        lim = AxisLimits(jerk=lim.jerk, acceleration=lim.acceleration, velocity=np.where(V > 0, V, np.inf))
        got = dense_check._measure_chunk(path, wavy, lim, pc, np.arange(wavy.n))
        coarse = dense_check._ratios(path, wavy, lim, pc, rho)[0].max(axis=(1, 3))
        # the intervals where a zoom found more than the coarse samples, and the end pieces
        ivs = np.unique(np.r_[0, 1, wavy.n - 2, wavy.n - 1,
                              np.nonzero(np.any(got > coarse * (1 + 1e-9), axis=1))[0]])
        checked += ivs.size
        np.testing.assert_array_equal(got[ivs], _zoomed_ratios_computing_every_sample(path, wavy, lim, pc, ivs))
    assert checked > 1000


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


def test_refinement_at_its_budget_puts_the_parts_where_they_gain_most():
    """Where the budget binds, the parts go by their estimated gain e_i / (k (k - 1)):
    an interval that holds most of the loss takes more than an unconstrained round's
    MAX_PARTS (up to BUDGET_MAX_PARTS), the rest what is left, and the grid keeps the
    budget, its nodes and its start and end pieces."""
    from jerkpost.planner.robust import refinement

    grid = np.linspace(0.0, 1.0, 101)
    losses = np.full(100, 1e-6)
    losses[60:80] = 1e-4  # twenty lossy intervals: more parts than the budget holds
    losses[40] = 1e-2  # and one that loses most of the time
    losses[0] = losses[-1] = 0.0
    assert np.sum(np.clip(np.ceil(losses / (refinement.EPS / 100)), 1, refinement.MAX_PARTS)) > 160
    step = refinement.refined_grid(grid, losses, 1.0, budget=160)
    assert step is not None
    n = step.grid.size - 1
    assert 100 < n <= 160
    assert np.all(np.isin(grid, step.grid))
    inside = np.sum((step.grid > grid[40]) & (step.grid < grid[41]))
    assert refinement.MAX_PARTS < inside + 1 <= refinement.BUDGET_MAX_PARTS
    # the start and end pieces are never split
    assert step.grid[1] == grid[1] and step.grid[-2] == grid[-2]
