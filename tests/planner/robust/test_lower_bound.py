"""The certified lower bound (planner/robust/lower_bound.py): valid, non-trivial,
and below every plan."""

import sys

import numpy as np
import pytest
from scipy.optimize import linprog

from jerkpost.planner import AxisLimits, PathConstraints, PiecewisePolyPath
from jerkpost.planner.engines import plan_segment
from jerkpost.planner.robust import lower_bound as lb
from jerkpost.planner.scurve import SCurve

from tests.helpers.plans import random_case, spline_path
from tests.helpers.repo import BENCHMARKS

sys.path.insert(0, str(BENCHMARKS))
import curves  # noqa: E402
from curves import REFERENCE  # noqa: E402

CASES = {(c.curve.name, c.limits_name): c for c in curves.cases()}


def _max_displacement(n, a0_free, a1_free):
    """max integral x' dt over [0, 1] with |x'''| <= 1, x'(0) = x'(1) = 0, x''(0) = 0
    unless a0_free, x''(1) = 0 unless a1_free: an LP on a piecewise-constant jerk."""
    dt = 1.0 / n
    nv = n + 1
    acc = np.zeros((n + 1, nv))
    for k in range(1, n + 1):
        acc[k] = acc[k - 1]
        acc[k, k - 1] += dt
    acc[:, n] = 1.0 if a0_free else 0.0
    vel = np.zeros((n + 1, nv))
    for k in range(1, n + 1):
        vel[k] = vel[k - 1] + dt * (acc[k - 1] + acc[k]) / 2
    disp = dt * (vel[:-1] + vel[1:]).sum(0) / 2
    eq, rhs = [vel[n]], [0.0]
    if not a1_free:
        eq.append(acc[n])
        rhs.append(0.0)
    bounds = [(-1, 1)] * n + [(None, None) if a0_free else (0, 0)]
    res = linprog(-disp, A_eq=np.array(eq), b_eq=rhs, bounds=bounds, method="highs")
    return -res.fun


def test_one_dimensional_constants_match_an_lp():
    n = 1500
    assert _max_displacement(n, False, False) == pytest.approx(1 / 32, rel=1e-4)
    assert _max_displacement(n, False, True) == pytest.approx(lb.C_ONE_FREE, rel=1e-4)
    assert _max_displacement(n, True, True) == pytest.approx(lb.C_BOTH_FREE, rel=1e-4)


@pytest.mark.parametrize("key", list(REFERENCE), ids=[f"{k[0]} [{k[1]}]" for k in REFERENCE])
def test_bound_is_below_the_reference_optimum_and_every_plan(key):
    case = CASES[key]
    T_ref, err = REFERENCE[key]
    pc = case.constraints if case.constraints is not None else PathConstraints()
    plan = plan_segment(case.curve.path, case.limits, pc, engine="robust")
    assert plan.lower_bound is not None
    # valid: below the independent optimum (within its error) and below the plan
    assert plan.lower_bound <= T_ref + err
    assert plan.lower_bound <= plan.duration
    # non-trivial, also with jerk limits only (measured: 0.61 at the lowest)
    assert plan.lower_bound >= 0.6 * T_ref
    assert plan.gap == pytest.approx(plan.duration / plan.lower_bound)


def test_straight_line_bound_is_its_s_curve():
    path = PiecewisePolyPath.polynomial([[0.0, 0.0, 0.0], [30.0, 40.0, 0.0]])
    lim = AxisLimits(jerk=[1e4, 5e3, 1e4], acceleration=[500, 300, 500], velocity=100)
    pc = PathConstraints(feed_breaks=[0, 1], feed=[60.0])
    plan = plan_segment(path, lim, pc)
    assert plan.lower_bound == pytest.approx(plan.duration, rel=1e-12)


def test_axis_bound_sums_the_monotone_pieces():
    # x goes 0 -> 10 -> 0 (one interior extremum), y 0 -> 1: jerk only
    path = PiecewisePolyPath.polynomial([[0.0, 0.0], [40.0, 1.0], [-40.0, 0.0]])
    lim = AxisLimits(jerk=[100.0, 1e9, 1e9])
    want = 2 * (10.0 / (lb.C_ONE_FREE * 100.0)) ** (1 / 3)
    assert lb.axis_bound(path, lim, PathConstraints()) == pytest.approx(want, rel=1e-9)


def test_envelope_bound_tends_to_the_line_time_with_acceleration():
    # a line along x with A and V: the envelope's time is below and near the
    # acceleration-only time (jerk is what it leaves out)
    path = PiecewisePolyPath.polynomial([[0.0, 0.0], [100.0, 0.0]])
    lim = AxisLimits(jerk=1e9, acceleration=1000.0, velocity=200.0)
    T_acc = SCurve.plan(100.0, 200.0, 1000.0, 1e12).duration
    T = lb.envelope_bound(path, lim, PathConstraints(), lb.bound_grid())
    assert 0.995 * T_acc <= T <= T_acc


@pytest.mark.parametrize("seed", range(6))
def test_random_curves_plan_above_their_bound(seed):
    path, lim, pc = random_case(seed)
    plan = plan_segment(path, lim, pc, engine="robust")
    assert 0 < plan.lower_bound <= plan.duration


def test_bound_with_jerk_only_is_not_trivial():
    path = spline_path([[0, 0, 0], [10, 5, 0], [20, -5, 2], [30, 0, 0]])
    lim = AxisLimits(jerk=[5e3, 5e3, 5e3])
    plan = plan_segment(path, lim, PathConstraints(), engine="robust")
    assert plan.gap < 1.5


def _reversing_at_breaks(breaks, rng):
    """x reverses at every interior break, y is a staircase (still on the even pieces,
    rising by 1 on the odd ones: never reversing).  For x the even pieces rise,
    x = x0 + a (2 w / h - w^2 / h^2), their x' falling to 0 at their right ends (a peak
    on a break, r_x' = 0 there: the root lies on the edge of both pieces); the odd ones
    fall, x = x0 - a w^2 / h^2, and meet the next rising piece in a valley (a kink)."""
    h = np.diff(breaks)
    coeffs = np.zeros((h.size, 3, 3))
    x0 = 0.0
    for i, hi in enumerate(h):
        a = rng.uniform(0.5, 2.0)
        if i % 2 == 0:
            coeffs[i, :, 0] = [x0, 2 * a / hi, -a / hi**2]
            x0 += a
        else:
            coeffs[i, :, 0] = [x0, 0.0, -a / hi**2]
            x0 -= a
        coeffs[i, :, 1] = [i // 2, (i % 2) / hi, 0.0]
    return PiecewisePolyPath(breaks, coeffs)


@pytest.mark.parametrize("seed", range(4))
def test_axis_reversals_at_breaks_are_found_whatever_the_rounding(seed):
    """An axis that reverses exactly at a knot (r_k' = 0 there, a raster's turn) is split
    there whatever rounding does to the root (which lies on the edge of both pieces), and
    rounding noise on a still axis splits nothing: the per-axis bound is the same for the
    path and for copies perturbed at 1e-15."""
    rng = np.random.default_rng(seed)
    n = 2 * int(rng.integers(5, 40))
    breaks = np.r_[0.0, np.sort(rng.uniform(0, 1, n - 1)), 1.0]
    path = _reversing_at_breaks(breaks, rng)
    # the exact split: every interior break
    np.testing.assert_allclose(lb._extrema(path, 0), breaks[1:-1], rtol=0, atol=1e-12)
    lim = AxisLimits(jerk=1e4, acceleration=1e3, velocity=300.0)
    T = lb.axis_bound(path, lim, PathConstraints())
    assert lb._extrema(path, 1).size == 0
    # noise of 1e-15 (relative) on every coefficient, and on y's still steps
    for _ in range(3):
        c = path.coeffs.copy()
        c *= 1.0 + 1e-15 * rng.standard_normal(c.shape)
        c[::2, 1, 1] = 1e-15 * rng.standard_normal(c[::2, 1, 1].shape)
        noisy = PiecewisePolyPath(breaks, c)
        np.testing.assert_allclose(lb._extrema(noisy, 0), breaks[1:-1], rtol=0, atol=1e-12)
        assert lb._extrema(noisy, 1).size == 0  # the noise's sign changes split nothing
        assert lb.axis_bound(noisy, lim, PathConstraints()) == pytest.approx(T, rel=1e-9)


def test_the_chord_error_box_is_in_the_bound():
    """Where the chord error binds, the bound carries it (a spiral at --chord-error 1e-9
    read a gap of 121 without it) and stays below the plan."""
    from tests.helpers.plans import circle_path

    path = circle_path(10.0, 1)
    lim = AxisLimits(jerk=[5e4] * 3, acceleration=[3000.0] * 3, velocity=[200.0] * 3)
    tight = PathConstraints(feed_breaks=[0.0, 1.0], feed=[200.0], chord_error=1e-7, period=1e-3)
    loose = PathConstraints(feed_breaks=[0.0, 1.0], feed=[200.0])
    plan = plan_segment(path, lim, tight)
    with_box = lb.lower_bound(path, lim, tight, lb.bound_grid(plan.timing.u)).T_lower
    without = lb.lower_bound(path, lim, loose, lb.bound_grid(plan.timing.u)).T_lower
    assert with_box <= plan.duration * (1 + 1e-12)
    assert plan.duration / with_box < 1.05 and with_box > 3 * without
