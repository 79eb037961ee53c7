"""The robust engine against known answers and on dense samples of its own plans."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jerkpost.planner import AxisLimits, PathConstraints, PiecewisePolyPath
from jerkpost.planner.robust.phase_timing import PhaseTiming
from jerkpost.planner.robust.engine import plan_robust
from jerkpost.planner.tolerances import LIMIT_RTOL

from tests.helpers.plans import T_PAPER, assert_holds, circle_path, random_case, spline_path
from tests.helpers.repo import FIXTURES

# -- straight lines: the closed-form S-curve ---------------------------------------
@pytest.mark.parametrize("V,A,J,phases", [(5.0, 2.0, 1.0, 7), (5.0, 100.0, 1.0, 5), (1e6, 2.0, 1.0, 5),
                                          (1e6, 1e6, 1.0, 3)])
def test_straight_line_equals_scurve_time(V, A, J, phases):
    p0, p1 = np.array([1.0, 2.0, 0.0]), np.array([61.0, 82.0, 0.0])  # length 100, direction (0.6, 0.8)
    path = PiecewisePolyPath([0.0, 1.0], np.stack([p0, p1 - p0])[None])
    # axis limits chosen so that the path limits are V, A, J (Y binds: |t_y| = 0.8)
    lim = AxisLimits(jerk=[10 * J, 0.8 * J, 1], acceleration=[10 * A, 0.8 * A, 1], velocity=[10 * V, 0.8 * V, 1])
    plan = plan_robust(path, lim)
    D = 100.0
    # analytic time, written out case by case
    if phases == 7:
        tj, ta = A / J, V / A - A / J
        T = 4 * tj + 2 * ta + (D - V * (2 * tj + ta)) / V
    elif phases == 5 and A > V**2:  # V reached, A not
        tj = np.sqrt(V / J)
        T = 4 * tj + (D - 2 * V * tj) / V
    elif phases == 5:  # A reached, V not
        vp = (-A * A / J + np.sqrt((A * A / J) ** 2 + 4 * D * A)) / 2
        T = 4 * A / J + 2 * (vp / A - A / J)
    else:
        T = (32 * D / J) ** (1 / 3)
    assert plan.duration == pytest.approx(T, rel=1e-6)
    assert plan.engine == "robust" and plan.notes[0].startswith("closed-form S-curve")
    assert_holds(plan, lim)


# -- the paper's example -------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_plan():
    path = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    lim = AxisLimits(jerk=[1, 1, 1])
    return path, lim, plan_robust(path, lim)


def test_paper_example_near_optimum(paper_plan):
    _, _, plan = paper_plan
    assert T_PAPER * (1 - 1e-6) <= plan.duration <= T_PAPER * 1.005


def test_paper_example_holds_limits(paper_plan):
    _, lim, plan = paper_plan
    assert_holds(plan, lim)


def test_paper_example_pieces_follow_the_arcs(paper_plan):
    """The active constraints follow the paper's arcs +Jx, +Jy, -Jx, -Jy, +Jy."""
    _, _, plan = paper_plan
    seq = [(p.axis, p.sign) for p in plan.pieces if p.limit == "jerk" and p.u1 - p.u0 > 0.02]
    assert seq == [(0, 1), (1, 1), (0, -1), (1, -1), (1, 1)]
    pieces = plan.pieces
    assert pieces[0].t0 == 0.0 and pieces[-1].t1 == pytest.approx(plan.duration)
    assert all(a.t1 == b.t0 and a.u1 == b.u0 for a, b in zip(pieces, pieces[1:]))


def test_timing_law_is_consistent(paper_plan):
    _, _, plan = paper_plan
    u = np.linspace(0, 1, 2001)
    t = plan.time_at(u)
    assert np.all(np.diff(t) > 0)
    np.testing.assert_allclose(plan.state(t).u, u, atol=1e-12)
    # the closed form in time agrees with the b-form in u: v^2 = b, a = b'/2
    tm = plan.timing
    st_ = plan.state(t)
    b, db, _ = tm.b_form(u)
    np.testing.assert_allclose(st_.v**2, b, atol=1e-11)
    np.testing.assert_allclose(st_.a, db / 2, atol=1e-9)
    # v and a continuous across nodes (C2 in time), time of each node = cumulative sum
    eps = 1e-9
    left, right = plan.state(tm.t[1:-1] - eps), plan.state(tm.t[1:-1] + eps)
    assert np.max(np.abs(left.v - right.v)) < 1e-7
    assert np.max(np.abs(left.a - right.a)) < 1e-6


# -- circles ---------------------------------------------------------------------------
def test_circle_holds_feed_below_axis_bounds():
    R, F = 10.0, 20.0
    lim = AxisLimits(jerk=1e5, acceleration=1e3, velocity=200.0)  # F^2/R = 40, F^3/R^2 = 80
    path = circle_path(R, 2.0)
    pc = PathConstraints(feed_breaks=[0.0, 1.0], feed=[F])
    plan = plan_robust(path, lim, pc)
    assert_holds(plan, lim, pc)
    u = np.linspace(0.2, 0.8, 5001)
    k = plan.kinematics(plan.time_at(u))
    speed = np.linalg.norm(k.velocity, axis=1)
    # the interior point ends inside its boxes by about 1e-5 at its default gap
    # (every row weighs mu, interior_point.GAP): the time that costs is 1e-5 of T
    assert np.all(speed <= F * (1 + LIMIT_RTOL)) and np.all(speed >= F * (1 - 2e-5))


def test_circle_with_high_feed_is_limited_by_the_axes():
    R = 10.0
    lim = AxisLimits(jerk=[2e4, 1e4, 1e4], acceleration=[2e3, 1e3, 1e3], velocity=300.0)
    path = circle_path(R, 1.0)
    pc = PathConstraints(feed_breaks=[0.0, 1.0], feed=[1000.0])
    plan = plan_robust(path, lim, pc)
    assert_holds(plan, lim, pc)
    u = np.linspace(0.15, 0.85, 2001)
    speed = np.linalg.norm(plan.kinematics(plan.time_at(u)).velocity, axis=1)
    assert np.max(speed) < 1000.0 * 0.5
    assert np.std(speed) > 0.02 * np.mean(speed)  # not constant: limits bind at different angles


def test_chord_error_bound_holds():
    lim = AxisLimits(jerk=1e5, acceleration=5e3, velocity=500.0)
    path = circle_path(5.0, 1.0)
    pc = PathConstraints(chord_error=1e-4, period=1e-3)
    plan = plan_robust(path, lim, pc)
    assert_holds(plan, lim, pc)
    # the chord bound binds: v^2 Ts^2 / (8 R) = eps -> v = sqrt(8 R eps) / Ts = 63.2 mm/s
    u = np.linspace(0.3, 0.7, 101)
    speed = np.linalg.norm(plan.kinematics(plan.time_at(u)).velocity, axis=1)
    assert np.max(speed) == pytest.approx(np.sqrt(8 * 5.0 * 1e-4) / 1e-3, rel=2e-3)


# -- feed that changes inside one segment ----------------------------------------------
def _gentle_curve():
    x = np.linspace(0, 100, 41)
    return spline_path(np.stack([x, 5 * np.sin(x / 20)], axis=1))


def test_feed_drop_is_met_before_the_boundary():
    lim = AxisLimits(jerk=5e4, acceleration=2e3, velocity=300.0)
    path = _gentle_curve()
    pc = PathConstraints(feed_breaks=[0.0, 0.5, 1.0], feed=[80.0, 20.0])
    plan = plan_robust(path, lim, pc)
    assert_holds(plan, lim, pc)
    t_b = plan.time_at(0.5)
    speed_at = lambda t: np.linalg.norm(plan.kinematics(np.atleast_1d(t)).velocity, axis=1)
    assert speed_at(t_b)[0] <= 20.0 * (1 + LIMIT_RTOL)
    assert np.max(speed_at(np.linspace(0, t_b, 2001))) > 60.0   # the higher feed was used before
    # and the feed rises again: a second plan with the blocks swapped
    pc2 = PathConstraints(feed_breaks=[0.0, 0.5, 1.0], feed=[20.0, 80.0])
    plan2 = plan_robust(path, lim, pc2)
    assert_holds(plan2, lim, pc2)
    t_b2 = plan2.time_at(0.5)
    sp2 = np.linalg.norm(plan2.kinematics(np.array([t_b2, plan2.time_at(0.56)])).velocity, axis=1)
    assert sp2[0] <= 20.0 * (1 + LIMIT_RTOL) and sp2[1] > 20.5   # accelerates from the boundary on


# -- shapes from the design notes -------------------------------------------------------
def test_quarter_circle_and_inflection():
    lim = AxisLimits(jerk=[1.0, 1.0, 1.0])
    th = np.linspace(0, np.pi / 2, 9)
    quarter = spline_path(np.stack([np.cos(th), np.sin(th)], axis=1))
    s_curve = PiecewisePolyPath.from_bspline([0, 0, 0, 0, 1, 1, 1, 1],
                                             np.array([[0, 0], [1, 0], [0, 1], [1, 1.0]]), 3)
    for path in (quarter, s_curve):
        plan = plan_robust(path, lim)
        assert_holds(plan, lim)
        # no faster than the straight chord moved by its fastest axis at full jerk
        chord = np.abs(path(np.array([1.0]))[0] - path(np.array([0.0]))[0])
        assert plan.duration >= np.max((32 * chord / 1.0) ** (1 / 3))


# -- properties over random curves and limits -------------------------------------------
@settings(max_examples=5, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 7), dim=st.sampled_from([2, 3]),
       with_va=st.booleans(), with_feed=st.booleans())
def test_random_curves_always_plan_and_hold(seed, n, dim, with_va, with_feed):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-10, 10, size=(n, dim)), axis=0)
    path = spline_path(pts)
    jerk = rng.uniform(1e3, 1e5, 3)
    lim = AxisLimits(jerk=jerk, acceleration=rng.uniform(100, 3000, 3) if with_va else None,
                     velocity=rng.uniform(20, 300, 3) if with_va else None)
    pc = PathConstraints(feed_breaks=[0, 0.4, 1], feed=rng.uniform(5, 200, 2)) if with_feed else PathConstraints()
    plan = plan_robust(path, lim, pc)
    assert plan.duration > 0
    assert_holds(plan, lim, pc, n=20_001)


def test_phase_timing_representation_exact():
    """A hand-made b profile: node times, closed forms and b-form agree to rounding."""
    u = np.linspace(0, 1, 11)
    b = np.zeros(11)
    d = np.zeros(11)
    # b = 1 on the interior (d = 0) would break C1 at the pieces; build a consistent one
    b[1], h0 = 0.1, 0.1
    d[1] = 4 * b[1] / (3 * h0)
    for i in range(1, 9):
        d[i + 1] = d[i] - 0.3 * (0.1 if i % 2 else -0.2)
        b[i + 1] = b[i] + 0.1 * (d[i] + d[i + 1]) / 2
    # end piece consistency fixes d[9] by b[9]: adjust the last step
    d[9] = -4 * b[9] / (3 * 0.1)
    b[9] = b[8] + 0.1 * (d[8] + d[9]) / 2
    d[9] = -4 * b[9] / (3 * 0.1)
    tm = PhaseTiming(u, b, d)
    # integral of du / sqrt(b) over an interior interval by quadrature
    i = 4
    x, w = np.polynomial.legendre.leggauss(40)
    uu = u[i] + (x + 1) / 2 * 0.1
    bb = tm.b_form(uu, np.full(uu.size, i))[0]
    assert tm.durations[i] == pytest.approx(np.sum(w / np.sqrt(bb)) * 0.05, rel=1e-13)
    # start piece: u = sigma t^3 / 6
    assert tm.durations[0] == pytest.approx((6 * 0.1 / ((2 / 9) * (b[1] / 0.1 ** (4 / 3)) ** 1.5)) ** (1 / 3))


@pytest.mark.parametrize("h, b0, b1, d0, d1", [
    # CAMotics buildbotics: plain Newton diverged (duration inf)
    (0.0037934974545019706, 0.0013687487429349587, 0.0004729149665578499, 1.3214171524073048, -1.7937168110318122),
    # CAMotics scorpion: a bracket without the sign of v found the closed form's second
    # crossing, after its turning point (0.3647 s instead of 0.1563 s; the stream jumped)
    (0.004108153915315549, 0.0004926010346836974, 0.00012689390987315587, 0.5928146965397394, -0.7708543378721413),
])
def test_interval_time_past_a_sharp_fall_of_b(h, b0, b1, d0, d1):
    """An interval where b falls steeply (b'' < 0, the closed form near its turning
    point): its time is the quadrature of du / sqrt(b).  The numbers are those of
    corpus segments on which earlier iterations went wrong."""
    from scipy.integrate import quad
    # a start piece and an end piece whose lengths match d0 and d1 (C1 at the nodes)
    us, ue = 4 * b0 / (3 * d0), -4 * b1 / (3 * d1)
    L = us + h + ue
    # in u' = u / L: b' = b / L^2, d' = d / L
    u = np.array([0.0, us, us + h, L]) / L
    b = np.array([0.0, b0, b1, 0.0]) / L**2
    d = np.array([0.0, d0, d1, 0.0]) / L
    tm = PhaseTiming(u, b, d)
    c = (d0 - d1) / h
    ref, _ = quad(lambda x: 1 / np.sqrt(b0 + d0 * x - 0.5 * c * x * x), 0, h, limit=200)
    assert np.isfinite(tm.duration)
    assert tm.durations[1] == pytest.approx(ref, rel=1e-9)



# -- regression: a long slow segment whose start the time proxy hardly sees ---------
SLOW_SEGMENT = FIXTURES / "regression" / "slow_surface_segment.npz"


def test_long_slow_segment_keeps_b_positive_between_the_points():
    """One blended segment (346 pieces, 708 mm at F105.5, J 1e4, A 1e3) of the
    50,000-block surfacing program (benchmarks/gen_surface_program.py --blocks 50000
    with F1500 replaced by F105.5), linuxcnc_scurve limits.  Its start and end take a
    few ms of a 400 s plan, below the solver's gap, and b ~ 1e-12 there makes every
    jerk row slack: the B-spline coefficients drifted below 0 and b with them, between
    the rows' points (the solve stopped with "an iterate left the rows"; on the
    fitting of main at 8b498e9 the same drift gave "the timing law is not finite").
    Fixed by the coefficient rows x_i > 0 of the interior point."""
    data = np.load(SLOW_SEGMENT)
    path = PiecewisePolyPath(data["breaks"], data["coeffs"])
    limits = AxisLimits(jerk=data["jerk"], acceleration=data["acceleration"], velocity=data["velocity"])
    pc = PathConstraints(feed_breaks=data["feed_breaks"], feed=data["feed"])
    plan = plan_robust(path, limits, pc)
    assert np.isfinite(plan.duration)
    assert np.all(plan.timing.b[1:-1] > 0)
    assert_holds(plan, limits, pc)
    # the programmed feed bounds the time from below (708 mm at 1.758 mm/s)
    assert plan.duration >= path.length() / float(np.max(data["feed"]))


def test_scaling_cost_is_the_time_the_uniform_scaling_adds():
    from jerkpost.planner.robust.engine import scaling_cost

    def kinds(*rows):  # (jerk, acceleration, velocity, feed, chord) per interval
        return np.array(rows, dtype=float)

    # nothing over: no cost; jerk 1.001 (p 3/2): b x 1.001^(-2/3), T x 1.001^(1/3);
    # velocity 1.0005 (p 1/2): b x 1.0005^-2, T x 1.0005
    assert scaling_cost(kinds([0.5, 1.0, 0.2, 0.0, 0.0])) == 0.0
    k = kinds([0.9, 0.1, 0.1, 0.0, 0.0], [1.001, 0.5, 0.5, 0.0, 0.0], [0.2, 0.3, 1.0005, 0.9, 0.0])
    expected = max(1.001 ** (1 / 3), 1.0005 ** 1.0) - 1.0
    assert scaling_cost(k) == pytest.approx(expected, rel=1e-9)
    # every kind counts, not only each interval's worst: velocity 1.0008 under jerk 1.001
    k = kinds([1.001, 0.5, 1.0008, 0.0, 0.0])
    assert scaling_cost(k) == pytest.approx(1.0008 - 1.0, rel=1e-9)
    # a node mismatch (ratio inf) is never answered by scaling
    assert scaling_cost(kinds([np.inf] * 5)) == np.inf


def test_one_uniform_scaling_is_what_a_new_dense_check_measures():
    """scaled_to_limits does not check the scaled plan again: its figures are the check's
    times lam^p.  A new check of the scaled plan gives the same figures for each
    interval's worst kind; a kind that falls below ZOOM_FROM by the scaling is not
    zoomed into again, so its new figure may be lower, never higher; every one <= 1."""
    from jerkpost.planner.robust import dense_check

    for seed in range(4):
        path, lim, pc = random_case(seed)
        tm = plan_robust(path, lim, pc).timing
        # b x 1.3: every ratio x 1.3^p, so the check finds it over
        over = tm.scaled(1.3)
        k_over = dense_check.measure_kinds(path, over, lim, pc)
        assert np.max(k_over) > 1.0
        notes = []
        back = dense_check.scaled_to_limits(over, k_over, notes, "test")
        assert len(notes) == 1
        lam = back.b[1] / over.b[1]
        again = dense_check.measure_kinds(path, back, lim, pc)
        predicted = k_over * lam ** dense_check._SCALE_POWER
        assert np.all(again <= predicted * (1 + 1e-12) + 1e-15)
        rows = np.arange(again.shape[0])
        kind = np.argmax(predicted, axis=1)
        # zoomed into in both checks: the worst kind, at or above ZOOM_FROM after the scaling
        same = (np.argmax(again, axis=1) == kind) & (predicted[rows, kind] >= dense_check.ZOOM_FROM)
        assert same.sum() > 0.5 * rows.size, (same.sum(), rows.size)
        np.testing.assert_allclose(again[rows, kind][same], predicted[rows, kind][same], rtol=1e-9)
        assert np.max(again) <= 1.0


# -- acceleration rows that cannot bind (rows.acceleration_free) ------------------------
def test_acceleration_free_is_the_jerk_and_speed_bound():
    from jerkpost.planner.robust.rows import ACC_FREE, acceleration_free

    moving = np.array([0, 1, 2])
    # sqrt(2 J V): 1000, 2449, 4472 against A = 2000 x ACC_FREE
    lim = AxisLimits(jerk=[2e3, 1e4, 5e4], acceleration=2e3, velocity=[250.0, 300.0, 200.0])
    np.testing.assert_array_equal(acceleration_free(lim, PathConstraints(), moving), [True, False, False])
    # a feed of 25 mm/s caps every axis's speed: sqrt(2 J F) = 316, 707, 1581 <= 1800
    slow = PathConstraints(feed_breaks=[0.0, 0.5, 1.0], feed=[25.0, 10.0])
    np.testing.assert_array_equal(acceleration_free(lim, slow, moving), [True, True, True])
    # just at the share: sqrt(2 J V) = ACC_FREE A
    edge = AxisLimits(jerk=1e4, acceleration=2e3, velocity=(ACC_FREE * 2e3) ** 2 / 2e4)
    assert acceleration_free(edge, PathConstraints(), moving[:1])[0]
    # no speed bound at all: nothing bounds the acceleration
    assert not acceleration_free(AxisLimits(jerk=1e4, acceleration=2e3), PathConstraints(), moving[:1])[0]


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 7))
def test_plans_without_free_acceleration_rows_hold_the_bound_and_lose_nothing(seed, n):
    """Axes whose acceleration limit cannot bind get no acceleration rows; the plan
    still holds every limit densely, each such axis stays below sqrt(2 J V) (the
    bound that makes its rows redundant), and the plan is as fast as with the rows
    (to the solver's gap)."""
    from jerkpost.planner.robust import rows as rows_mod

    rng = np.random.default_rng(seed)
    path = spline_path(np.cumsum(rng.uniform(-10, 10, size=(n, 3)), axis=0))
    jerk = rng.uniform(1e3, 2e4, 3)
    feed = float(rng.uniform(5, 60))
    # acceleration limits around the bound: some axes free, some not
    acc = np.sqrt(2 * jerk * feed) * rng.uniform(0.6, 1.6, 3)
    lim = AxisLimits(jerk=jerk, acceleration=acc, velocity=300.0)
    pc = PathConstraints(feed_breaks=[0.0, 1.0], feed=[feed])
    free = rows_mod.acceleration_free(lim, pc, np.arange(3))
    plan = plan_robust(path, lim, pc)
    assert_holds(plan, lim, pc, n=20_001)
    k = plan.kinematics(np.linspace(0.0, plan.duration, 20_001))
    peak = np.max(np.abs(k.acceleration), axis=0)
    assert np.all(peak[free] <= np.sqrt(2 * jerk * feed)[free] * (1 + LIMIT_RTOL))
    saved = rows_mod.ACC_FREE
    try:
        rows_mod.ACC_FREE = 0.0  # every acceleration row kept
        kept = plan_robust(path, lim, pc)
    finally:
        rows_mod.ACC_FREE = saved
    assert plan.duration == pytest.approx(kept.duration, rel=1e-4)


@pytest.mark.parametrize("deg", [1, 2, 3, 4, 5])
def test_compiled_derivatives_are_the_paths_own_bit_for_bit(deg):
    """rows.derivatives (one compiled pass) gives path(u, nu, piece=piece) exactly,
    also at the breaks and with coefficients over six decades."""
    from jerkpost.planner.robust.rows import derivatives

    rng = np.random.default_rng(deg)
    m = 40
    breaks = np.r_[0.0, np.sort(rng.uniform(0, 1, m - 1)), 1.0]
    coeffs = rng.normal(size=(m, deg + 1, 3)) * 10 ** rng.uniform(-3, 3, size=(m, deg + 1, 1))
    path = PiecewisePolyPath(breaks, coeffs)
    u = np.r_[rng.uniform(0, 1, 3000), breaks]
    piece = path.piece_index(u)
    for nu, got in zip((1, 2, 3), derivatives(path, u, piece)):
        np.testing.assert_array_equal(got, path(u, nu, piece=piece))


def _libm_pow(x, y):
    """x ** y element by element with the C library's pow, as the compiled kernels
    call it.  numpy's own power is not the same function on every machine: with its
    AVX-512 loops (numpy 2.4 on an AMD EPYC, 2026-12-22) it differed from pow in the
    last bit for 210 of 4,000 arguments of x ** 1.5; with them switched off
    (NPY_DISABLE_CPU_FEATURES) it agreed everywhere."""
    return np.frompyfunc(math.pow, 2, 1)(x, y).astype(float)


def _numpy_box(limits, constraints, r1, r2, feed):
    """The boxes on b of rows.box_b written with numpy (the formula of its docstring)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        vel = np.min(np.where(np.abs(r1) > 0, (limits.velocity / np.abs(r1)) ** 2, np.inf), axis=1)
        speed2 = np.sum(r1**2, axis=1)
        out = np.minimum(vel, np.where(speed2 > 0, feed**2 / speed2, np.inf))
        if constraints.chord_error is not None:
            kappa = np.linalg.norm(np.cross(r1, r2), axis=1) / _libm_pow(speed2, 1.5)
            ch = np.where(kappa > 0, 8 * constraints.chord_error / (constraints.period**2 * kappa * speed2),
                          np.inf)
            out = np.minimum(out, ch)
    return np.where(np.isnan(out), np.inf, out)


@pytest.mark.parametrize("chord", [None, 0.002])
def test_compiled_boxes_are_the_numpy_formula_bit_for_bit(chord):
    """rows.box_b and the stretch minima of rows._box_rows (compiled) against the numpy
    formula: still axes (r_k' = 0), a still point (r' = 0), straight stretches (kappa
    0), axes without a velocity limit, feeds per point."""
    from jerkpost.planner.robust import rows as rows_mod

    rng = np.random.default_rng(7)
    n = 4000
    r1 = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-3, 2, size=(n, 1))
    r2 = rng.normal(size=(n, 3)) * 10 ** rng.uniform(-3, 3, size=(n, 1))
    r1[::7, 2] = 0.0
    r1[::97] = 0.0
    r2[::13] = r1[::13] * 2.5  # r'' parallel to r': no curvature
    feed = rng.uniform(5.0, 200.0, n)
    feed[::11] = np.inf
    lim = AxisLimits(jerk=5e4, acceleration=3e3, velocity=[200.0, np.inf, 100.0])
    pc = PathConstraints(chord_error=chord, period=1e-3 if chord else None)
    np.testing.assert_array_equal(rows_mod.box_b(lim, pc, r1, r2, feed), _numpy_box(lim, pc, r1, r2, feed))
    # the stretch minima: the point, the middle (m1, m2) and the next point, with the point's feed
    m1, m2 = r1[::-1].copy(), r2[::-1].copy()
    inside = rng.uniform(size=n) < 0.8
    inside[-1] = False
    at, ahead = rows_mod.kernels.box_rows(r1, r2, m1, m2, inside, feed, *rows_mod._box_constants(lim, pc))
    nxt = np.where(inside[:, None], np.roll(r1, -1, axis=0), r1), np.where(inside[:, None], np.roll(r2, -1, axis=0), r2)
    expected = np.minimum(np.minimum(_numpy_box(lim, pc, r1, r2, feed), _numpy_box(lim, pc, m1, m2, feed)),
                          _numpy_box(lim, pc, *nxt, feed))
    np.testing.assert_array_equal(at, _numpy_box(lim, pc, r1, r2, feed))
    np.testing.assert_array_equal(ahead, expected)


def test_refinement_rounds_cut_short_still_give_a_converged_verified_plan(monkeypatch):
    """A refinement round stops after ROUND_STEPS Newton steps by design; the plan is
    carried on to the solver's gap, holds every limit, and its note does not report a
    step limit (here every round is cut after one step)."""
    from jerkpost.planner.robust import engine

    path, lim, pc = random_case(7)
    full = plan_robust(path, lim, pc)
    monkeypatch.setattr(engine, "ROUND_STEPS", 1)
    cut = plan_robust(path, lim, pc)
    assert "solves" in cut.notes[0] and "step limit" not in cut.notes[0]
    assert_holds(cut, lim, pc)
    assert cut.duration == pytest.approx(full.duration, rel=2e-3)


def test_rows_with_vanishing_coefficients_warn_nothing():
    """A row coefficient of 1e-310 makes A / alpha overflow to inf, which is the meaning
    (no bound): no RuntimeWarning may reach the user (seven did, with --tolerance 5 on
    a generated program, even with -q)."""
    import warnings

    from jerkpost.planner.robust.warm_start import _rows_of

    a = np.array([[1e-310, -1.0, 1e-310]])
    b = np.array([[1e-310, 1e-310, -1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fa, fb, fwd, ba, bb, bwd, box_i, box_j = _rows_of(a, b, np.array([[1e10, 1e10, 1e10]]))
    assert np.isinf(box_i[0]) and np.isinf(box_j[0]) and np.isinf(fa[0, 1]) and np.isinf(ba[0, 2])
