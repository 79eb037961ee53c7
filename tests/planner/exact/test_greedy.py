"""The exact greedy planner (paper section 3.4) against answers known in advance."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import make_interp_spline

from jerkpost.planner import AxisLimits, LimitError, NoPlan, PiecewisePolyPath, Plan, axis_kinematics
from jerkpost.planner.exact.greedy import forward_pass, plan_exact

PARABOLA = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
PAPER_SWITCHES = [0.05, 0.1893031, 0.4335903, 0.9579592]
PAPER_T = 3.6808806


def assert_plan_valid(plan, J, n=20001):
    """Dense, independent check of a returned plan: every axis |j_k| <= J_k
    (1 + 1e-6); a continuous; v >= 0; v and a vanish at both ends; at every sampled
    instant some axis at its bound (bang-bang)."""
    assert isinstance(plan, Plan) and plan.engine == "exact"
    J = np.asarray(J, dtype=float)
    T = plan.duration
    bounds = np.array([p.t0 for p in plan.pieces[1:]])
    d = 1e-8 * T
    t = np.unique(np.concatenate([np.linspace(0, T, n), bounds - d, bounds + d, [0, T]]))
    sp = plan.state(t)
    kin = axis_kinematics(plan.path, sp)
    ratio = np.abs(kin.jerk) / J
    assert np.max(ratio) <= 1 + 1e-6, np.max(ratio)
    assert np.all(np.max(ratio, axis=1) >= 1 - 1e-6), "not bang-bang somewhere"
    vmax = np.max(sp.v)
    amax = np.max(np.abs(sp.a))
    assert np.min(sp.v) >= -1e-12 * vmax
    ends = plan.state(np.array([0.0, T]))
    assert np.allclose(ends.u, [0, 1], atol=1e-12)
    assert np.max(np.abs(ends.v)) <= 1e-9 * vmax and np.max(np.abs(ends.a)) <= 1e-7 * amax
    # a continuous: across each boundary the jump is what 2 d of jerk-bounded motion allows
    lo, hi = plan.state(bounds - d), plan.state(bounds + d)
    s_scale = np.max(np.abs(sp.s))
    assert np.all(np.abs(hi.a - lo.a) <= 2 * d * s_scale + 1e-6 * amax)
    assert np.all(np.abs(hi.v - lo.v) <= 1e-9 * vmax + 2 * d * amax)
    # the pieces tile [0, T] and [0, 1]
    p = plan.pieces
    assert p[0].t0 == 0 and np.isclose(p[-1].t1, T) and p[0].u0 == 0 and np.isclose(p[-1].u1, 1)
    for a, b in zip(p[:-1], p[1:]):
        assert np.isclose(a.t1, b.t0, rtol=0, atol=1e-12 * T) and np.isclose(a.u1, b.u0, atol=1e-9)


@pytest.fixture(scope="module")
def paper_plan():
    return plan_exact(PARABOLA, AxisLimits(jerk=1.0))


# -- straight lines ---------------------------------------------------------------------
@pytest.mark.parametrize("D, J", [(2.0, 3.0), (150.0, 5000.0)])
def test_line_one_axis(D, J):
    plan = plan_exact(PiecewisePolyPath.polynomial([[0, 0, 0], [D, 0, 0]]), AxisLimits(jerk=J))
    T = (32 * D / J) ** (1 / 3)
    assert abs(plan.duration / T - 1) < 1e-9
    assert [(p.axis, p.sign) for p in plan.pieces] == [(0, 1), (0, -1), (0, 1)]
    durations = [p.t1 - p.t0 for p in plan.pieces]
    np.testing.assert_allclose(durations, [T / 4, T / 2, T / 4], rtol=1e-7)
    assert_plan_valid(plan, [J, np.inf, np.inf])


def test_line_several_axes():
    Dk = np.array([3.0, -2.0, 1.0])
    J = np.array([1.0, 4.0, 2.0])
    plan = plan_exact(PiecewisePolyPath.polynomial([[0, 0, 0], Dk]), AxisLimits(jerk=J))
    T = np.max((32 * np.abs(Dk) / J) ** (1 / 3))
    assert abs(plan.duration / T - 1) < 1e-9
    assert {p.axis for p in plan.pieces} == {0}  # X has the largest D/J
    assert_plan_valid(plan, J)


def test_axis_that_does_not_move_drops_out():
    """Z is constant: its limit (even missing) plays no part."""
    p = PiecewisePolyPath.polynomial([[0, 0, 5.0], [2.0, 0, 0]])
    plan = plan_exact(p, AxisLimits(jerk=[3.0, 3.0, np.inf]))
    assert abs(plan.duration / (32 * 2.0 / 3.0) ** (1 / 3) - 1) < 1e-9


# -- the paper's example ----------------------------------------------------------------
@pytest.mark.slow  # up to 2.1 s (measured 2026-12-21, full suite on 2 cores)
def test_paper_example_arcs_and_switches(paper_plan):
    assert isinstance(paper_plan, Plan)
    assert [(p.axis, p.sign) for p in paper_plan.pieces] == [(0, 1), (1, 1), (0, -1), (1, -1), (1, 1)]
    np.testing.assert_allclose([p.u1 for p in paper_plan.pieces[:-1]], PAPER_SWITCHES, rtol=0, atol=1e-6)
    assert abs(paper_plan.duration / PAPER_T - 1) < 1e-6


def test_paper_example_holds_the_limits(paper_plan):
    assert_plan_valid(paper_plan, [1.0, 1.0, np.inf])


@pytest.mark.slow  # up to 1.3 s (measured 2026-12-21, full suite on 2 cores)
def test_paper_backward_pass_meets_the_vls_at_08104():
    """Section 4, step 3: the backward J+ trajectory is controlled by y, crosses the CASS
    at u = 0.9253, meets the VLS at u = 0.8104; the J- trajectory that replaces it runs
    to the VSC1 at u = 0, reaching (u, v) = (0, 0.7528)."""
    res = forward_pass(PARABOLA.reversed(), AxisLimits(jerk=1.0))
    kinds = [k for k, _ in res.events]
    assert kinds[:2] == ["cass", "vls_hi"]
    assert abs(1 - res.events[0][1] - 0.9253) < 1e-4
    assert abs(1 - res.events[1][1] - 0.8104) < 1e-4
    end = res.timing.state(np.array([res.timing.duration]))
    assert abs(end.u[0] - 1) < 1e-12
    assert abs(end.v[0] - 0.7528) < 1e-4
    # the J- arc (y; jerk +Jy in the backward pass's own time) leaves the backward J+
    # trajectory at u = 0.9561, before its CASS: the latest switch is on an earlier arc
    p = res.timing.pieces()
    assert (p[0].axis, p[0].sign, p[1].axis, p[1].sign) == (1, -1, 1, 1)
    assert abs(1 - p[1].u0 - 0.9561) < 1e-4 and 1 - p[1].u1 < 1e-3


def test_paper_forward_pass_switches_at_005():
    res = forward_pass(PARABOLA, AxisLimits(jerk=1.0))
    assert [k for k, _ in res.events] == ["cass"]
    assert abs(res.events[0][1] - 0.05) < 1e-8
    assert res.timing.u1[-1] == 1.0


@pytest.mark.slow  # up to 1.9 s (measured 2026-12-21, full suite on 2 cores)
def test_scaling_follows_dimensional_analysis(paper_plan):
    """Size x10, jerk x1000: T ~ (L / J)^(1/3) gives T x (10/1000)^(1/3)."""
    big = PiecewisePolyPath.polynomial([[0, 0], [10, 0], [0, 10]])
    plan = plan_exact(big, AxisLimits(jerk=1000.0))
    assert abs(plan.duration / (paper_plan.duration * (10 / 1000) ** (1 / 3)) - 1) < 1e-9
    np.testing.assert_allclose([p.u1 for p in plan.pieces], [p.u1 for p in paper_plan.pieces], atol=1e-8)


@pytest.mark.slow  # up to 2.3 s (measured 2026-12-21, full suite on 2 cores)
def test_same_curve_as_bspline_gives_the_same_plan(paper_plan):
    """(u, u^2) interpolated exactly by a cubic B-spline (not-a-knot reproduces it) with
    uneven knots: VSC2 sections everywhere, same plan."""
    uu = np.array([0, 0.1, 0.2, 0.35, 0.5, 0.6, 0.8, 0.9, 1.0])
    sp = make_interp_spline(uu, np.c_[uu, uu**2], k=3)
    path = PiecewisePolyPath.from_bspline(sp.t, sp.c, 3)
    assert path.n_pieces > 3
    plan = plan_exact(path, AxisLimits(jerk=1.0))
    assert isinstance(plan, Plan), plan
    assert abs(plan.duration / paper_plan.duration - 1) < 1e-9
    assert [(p.axis, p.sign) for p in plan.pieces] == [(p.axis, p.sign) for p in paper_plan.pieces]
    np.testing.assert_allclose([p.u1 for p in plan.pieces], [p.u1 for p in paper_plan.pieces], atol=1e-7)


def test_time_at_is_the_inverse(paper_plan):
    t = np.linspace(0, paper_plan.duration, 501)[1:-1]
    u = paper_plan.state(t).u
    np.testing.assert_allclose(paper_plan.time_at(u), t, rtol=1e-9, atol=1e-12)


# -- other curves -----------------------------------------------------------------------
def _circle_arc(a0, a1, n=13, R=1.0):
    """A circular arc as a cubic B-spline with exact end tangents."""
    th = np.linspace(a0, a1, n)
    d = (a1 - a0) * R
    bc = ([(1, d * np.array([-np.sin(a0), np.cos(a0)]))], [(1, d * np.array([-np.sin(a1), np.cos(a1)]))])
    sp = make_interp_spline((th - a0) / (a1 - a0), R * np.c_[np.cos(th), np.sin(th)], k=3, bc_type=bc)
    return PiecewisePolyPath.from_bspline(sp.t, sp.c, 3)


@pytest.mark.slow  # up to 2.5 s (measured 2026-12-21, full suite on 2 cores)
def test_circular_arc_without_turning_points():
    """A 69 degree arc on which neither axis reverses: planned, within the limits."""
    plan = plan_exact(_circle_arc(0.2, 1.4), AxisLimits(jerk=1.0))
    assert isinstance(plan, Plan), plan
    assert_plan_valid(plan, [1.0, 1.0, np.inf])


def _valid_or_reported(out, J):
    if isinstance(out, Plan):
        assert_plan_valid(out, J, n=4001)
    else:
        assert isinstance(out, NoPlan) and out.engine == "exact" and out.reason
        assert out.u is None or -1e-9 <= out.u <= 1 + 1e-9


@pytest.mark.slow  # up to 21.5 s (measured 2026-12-21, full suite on 2 cores)
def test_quarter_circle():
    """x' = 0 at u = 0 and y' = 0 at u = 1 (VSC1 at both ends).  The J- trajectory of
    each pass that must reach the far end on the VSC1 chatters between the two axes in
    the last 1e-4 of u; the pass is closed there (the connection replaces that end).
    Measured: planned, 4 arcs +Jy -Jy +Jx -Jx, T = 3.91723 s, within every limit."""
    out = plan_exact(_circle_arc(0.0, np.pi / 2), AxisLimits(jerk=1.0))
    assert isinstance(out, Plan), out
    assert [(p.axis, p.sign) for p in out.pieces] == [(1, 1), (1, -1), (0, 1), (0, -1)]
    assert_plan_valid(out, [1.0, 1.0, np.inf])


@pytest.mark.slow  # up to 18.4 s (measured 2026-12-21, full suite on 2 cores)
def test_s_curve_with_one_inflection():
    """Cubic Bezier (0,0) (1,1) (1,-1) (2,0), inflection at u = 1/2.  Measured: planned,
    8 arcs, T = 5.57695 s (the bracket for the switch to J- reaching back over earlier
    tangency points finds the pair of switches); it holds every limit."""
    P = np.array([[0, 0], [1, 1], [1, -1], [2, 0]], float)
    M = np.array([[1, 0, 0, 0], [-3, 3, 0, 0], [3, -6, 3, 0], [-1, 3, -3, 1]], float)
    out = plan_exact(PiecewisePolyPath.polynomial(M @ P), AxisLimits(jerk=1.0))
    assert isinstance(out, Plan), out
    assert_plan_valid(out, [1.0, 1.0, np.inf])


# -- input handling -----------------------------------------------------------------------
def test_velocity_limits_are_not_this_engines_problem():
    out = plan_exact(PARABOLA, AxisLimits(jerk=1.0, velocity=1.0))
    assert isinstance(out, NoPlan) and "jerk limits only" in out.reason


def test_missing_jerk_limit_of_a_moving_axis_raises():
    with pytest.raises(LimitError):
        plan_exact(PARABOLA, AxisLimits(jerk=[1.0, None, None]))


def test_path_that_is_not_c2_is_reported():
    p = PiecewisePolyPath([0, 0.5, 1], [[[0, 0], [1, 0]], [[0.5, 0], [0, 1]]])
    out = plan_exact(p, AxisLimits(jerk=1.0))
    assert isinstance(out, NoPlan) and "C2" in out.reason and abs(out.u - 0.5) < 1e-12


# -- property test ------------------------------------------------------------------------
@st.composite
def bspline_paths(draw):
    n = draw(st.integers(4, 7))
    dim = draw(st.sampled_from([2, 3]))
    steps = draw(st.lists(st.lists(st.floats(-1, 1), min_size=dim, max_size=dim), min_size=n, max_size=n))
    c = np.cumsum(np.array(steps) + np.r_[1.0, np.zeros(dim - 1)], axis=0)  # drifts along +x
    k = 3
    t = np.r_[np.zeros(k), np.linspace(0, 1, n - k + 1), np.ones(k)]
    return PiecewisePolyPath.from_bspline(t, c, k)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(bspline_paths(), st.floats(0.5, 5.0))
@pytest.mark.slow  # up to 9.3 s (measured 2026-12-21, full suite on 2 cores)
def test_random_bsplines_plan_within_limits_or_report(path, jerk):
    J = np.array([jerk, 1.0, 2.0])
    out = plan_exact(path, AxisLimits(jerk=J))  # never raises
    _valid_or_reported(out, J)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.floats(0.5, 3.0), st.floats(0.2, 3.0), st.floats(0.5, 5.0), st.floats(0.5, 5.0))
@pytest.mark.slow  # up to 26.0 s (measured 2026-12-21, full suite on 2 cores)
def test_paper_family_always_plans(a, b, jx, jy):
    """The paper's example scaled: r(u) = (a u, b u^2) under any jerk limits.  Every draw
    must plan (measured: 10 of 10 random draws planned in 1.4-2.3 s each), so a NoPlan
    here is a regression, unlike on the random B-splines above, where the paper's rule can
    dead-end (docs/design/exact-engine.md: no tangency point, cascades, inflections)."""
    J = np.array([jx, jy, np.inf])
    out = plan_exact(PiecewisePolyPath.polynomial([[0, 0], [a, 0], [0, b]]), AxisLimits(jerk=J))
    assert isinstance(out, Plan), out
    assert_plan_valid(out, J, n=4001)
