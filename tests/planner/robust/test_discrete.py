"""The robust engine's fast path (jerkpost.planner.robust.discrete): limits held densely, T near the SLP."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jerkpost.planner import AxisLimits, PathConstraints, PiecewisePolyPath
from jerkpost.planner.robust.discrete import solve_discrete
from jerkpost.planner.robust.discrete_pass import greedy_pass
from jerkpost.planner.robust.grid import build_grid
from jerkpost.planner.robust.engine import plan_robust

from tests.helpers.plans import T_PAPER, assert_holds, circle_path, random_case, spline_path

#: measured T_discrete / T_exact on the paper's example: 1.00395 (SLP: 1.00287)
PAPER_RATIO = 1.006
#: measured T_discrete / T_slp: paper 1.0011, random curves below 1.03 (see report)
SLP_RATIO = 1.06


@pytest.fixture(scope="module")
def paper():
    path = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    lim = AxisLimits(jerk=[1, 1, 1])
    return path, lim, plan_robust(path, lim, method="discrete")


def test_paper_example_near_the_exact_optimum(paper):
    path, lim, plan = paper
    assert plan.notes[0].startswith("discrete greedy pass")
    # never faster than the optimum, within PAPER_RATIO of it
    assert T_PAPER * (1 - 1e-6) <= plan.duration <= T_PAPER * PAPER_RATIO
    assert_holds(plan, lim)


def test_paper_example_close_to_the_slp(paper):
    path, lim, plan = paper
    slp = plan_robust(path, lim, method="slp")
    assert plan.duration <= slp.duration * 1.003


def test_pass_without_end_condition_is_greedy():
    """On a straight-line-like curve with only a velocity cap the forward pass from
    rest rises and then rides the cap: b never exceeds it and reaches it."""
    path = PiecewisePolyPath.polynomial([[0, 0], [10, 0.1], [0, 0.1]])
    lim = AxisLimits(jerk=1e4, acceleration=1e3, velocity=50.0)
    grid = build_grid(path.breaks, 1 / 240, 1e-3, 1e-3)
    b, d, info = solve_discrete(path, lim, PathConstraints(), grid, np.ones(grid.size - 1), 2e-4)
    r1 = path(grid, 1)
    speed_x = np.abs(r1[:, 0]) * np.sqrt(b)
    assert np.all(speed_x <= 50.0 * (1 + 1e-9))
    assert np.max(speed_x) > 50.0 * 0.99
    assert b[0] == 0 and b[-1] == 0 and np.all(b[1:-1] > 0)
    # C1 form: b_{i+1} = b_i + h (d_i + d_{i+1}) / 2 on interior intervals
    h = np.diff(grid)
    np.testing.assert_allclose(b[2:-1], b[1:-2] + h[1:-1] * (d[1:-2] + d[2:-1]) / 2, rtol=1e-9, atol=1e-12)


def test_circle_feed_held_by_the_fast_path():
    R, F = 10.0, 20.0
    lim = AxisLimits(jerk=1e5, acceleration=1e3, velocity=200.0)
    path = circle_path(R, 2.0)
    pc = PathConstraints(feed_breaks=[0.0, 1.0], feed=[F])
    plan = plan_robust(path, lim, pc, method="discrete")
    assert plan.notes[0].startswith("discrete greedy pass")
    assert_holds(plan, lim, pc)
    u = np.linspace(0.2, 0.8, 2001)
    speed = np.linalg.norm(plan.kinematics(plan.time_at(u)).velocity, axis=1)
    # rides the feed within the planning margin (2e-4 on b: 1e-4 on the speed)
    assert np.all(speed <= F * (1 + 1e-6))
    assert np.min(speed) >= F * (1 - 1e-3)


def test_feed_drop_inside_a_segment_fast_path():
    x = np.linspace(0, 100, 41)
    path = spline_path(np.stack([x, 5 * np.sin(x / 20)], axis=1))
    lim = AxisLimits(jerk=5e4, acceleration=2e3, velocity=300.0)
    pc = PathConstraints(feed_breaks=[0.0, 0.5, 1.0], feed=[80.0, 20.0])
    plan = plan_robust(path, lim, pc, method="discrete")
    assert_holds(plan, lim, pc)
    t_b = plan.time_at(0.5)
    assert np.linalg.norm(plan.kinematics(np.atleast_1d(t_b)).velocity, axis=1)[0] <= 20.0 * (1 + 1e-6)
    slp = plan_robust(path, lim, pc, method="slp")
    assert slp.duration <= plan.duration <= slp.duration * SLP_RATIO


@settings(max_examples=6, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(4, 8), dim=st.sampled_from([2, 3]),
       with_va=st.booleans(), with_feed=st.booleans(), with_chord=st.booleans())
def test_random_curves_fast_path_holds_every_limit(seed, n, dim, with_va, with_feed, with_chord):
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-10, 10, size=(n, dim)), axis=0)
    path = spline_path(pts)
    lim = AxisLimits(jerk=rng.uniform(1e3, 1e5, 3), acceleration=rng.uniform(100, 3000, 3) if with_va else None,
                     velocity=rng.uniform(20, 300, 3) if with_va else None)
    kw = {}
    if with_feed:
        kw.update(feed_breaks=[0, 0.4, 1], feed=rng.uniform(5, 200, 2))
    if with_chord:
        kw.update(chord_error=rng.uniform(1e-4, 1e-2), period=1e-3)
    pc = PathConstraints(**kw)
    plan = plan_robust(path, lim, pc, method="discrete")
    assert plan.duration > 0
    assert_holds(plan, lim, pc, n=20_001)


#: measured T_discrete / T_slp on random_case: seeds 17, 1, 4, 5 -> 1.0099, 1.0181,
#: 1.0110, 1.0097; the pinch-heavy seeds 6 and 3 -> 1.078 and 1.264 (see
#: test_pinch_case_gap_is_known_and_auto_recovers)
RANDOM_RATIO = 1.03


@pytest.mark.parametrize("seed", [17, 5])
def test_random_curve_time_close_to_the_slp(seed):
    path, lim, pc = random_case(seed)
    fast = plan_robust(path, lim, pc, method="discrete")
    slp = plan_robust(path, lim, pc, method="slp")
    assert_holds(fast, lim, pc, n=20_001)
    assert fast.notes[0].startswith("discrete greedy pass")
    assert slp.duration * (1 - 1e-3) <= fast.duration <= slp.duration * RANDOM_RATIO


def test_pinch_case_gap_is_known_and_auto_recovers():
    """Seed 3 has VLS pinches where the discrete cascade over-brakes (measured ratio
    1.264): the fast path alone stays feasible and within 1.3x; "auto" (discrete + SLP
    on small grids, shorter plan kept) gets the SLP's time."""
    path, lim, pc = random_case(3)
    fast = plan_robust(path, lim, pc, method="discrete")
    auto = plan_robust(path, lim, pc)
    slp = plan_robust(path, lim, pc, method="slp")
    assert_holds(fast, lim, pc, n=20_001)
    assert fast.duration <= slp.duration * 1.3
    assert auto.duration <= min(fast.duration, slp.duration) * (1 + 1e-9)


def test_auto_is_never_slower_than_either(paper):
    path, lim, fast = paper
    auto = plan_robust(path, lim)
    assert auto.duration <= fast.duration
    assert T_PAPER * (1 - 1e-6) <= auto.duration <= T_PAPER * 1.005


def test_unknown_method():
    path = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    with pytest.raises(ValueError, match="method must be one of"):
        plan_robust(path, AxisLimits(jerk=1.0), method="fast")


def test_pass_budget_raises_as_data_not_hang():
    """A pass that cannot progress within its step budget raises Blocked (the robust
    engine then falls back to the SLP)."""
    from jerkpost.planner.robust.discrete_pass import Blocked
    h = [0.1] * 6
    R = [[1.0, 0, 0] + [0.0] * 6 + [1.0, 0, 0] + [0.0] * 6 + [1.0, 0, 0] + [0.0] * 6] * 6
    J = [1.0] * 18
    A = [float("inf")] * 18
    cap = [1e200] * 7
    capmid = [[1e200] * 3] * 6
    with pytest.raises(Blocked):
        greedy_pass(h, R, J, A, cap, capmid, 1e-3, max_steps=2)


def test_lowered_ceiling_plans_where_the_backtracking_stalls(monkeypatch):
    """When the backtracking runs out of steps (forced here by a step budget of 3 per
    node; on real programs it happens on cascades of sharp bottlenecks, e.g. 7 of the
    17 curved segments of CAMotics' buildbotics at the old budget), the retry under a
    lowered smooth static ceiling gets through, says so, and the plan holds every
    limit.  Without the retry the same budget fails."""
    import jerkpost.planner.robust.discrete as discrete
    import jerkpost.planner.robust.discrete_pass as discrete_pass
    from jerkpost.planner.errors import PlanningError

    path = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    lim = AxisLimits(jerk=[1, 1, 1])
    grid = build_grid(path.breaks, 1 / 240, 1e-3, 1e-3)
    monkeypatch.setattr(discrete_pass, "STEP_BUDGET", 3)
    monkeypatch.setattr(discrete_pass, "STEP_BASE", 0)
    with monkeypatch.context() as m:
        m.setattr(discrete, "RETRY_CEILING", ())
        with pytest.raises(PlanningError, match="no progress"):
            solve_discrete(path, lim, PathConstraints(), grid, np.ones(grid.size - 1), 2e-4)
    b, d, info = solve_discrete(path, lim, PathConstraints(), grid, np.ones(grid.size - 1), 2e-4)
    assert info["ceiling"] is not None and np.all(b[1:-1] > 0)
    plan = plan_robust(path, lim, method="discrete")
    assert "smooth static ceiling" in plan.notes[0]
    assert_holds(plan, lim)
    # slower than the unconstrained pass, never faster than the optimum
    assert plan.duration >= T_PAPER * (1 - 1e-6)
