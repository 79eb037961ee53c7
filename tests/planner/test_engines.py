"""Engine dispatch: auto, exact, robust."""

import sys
import types

import numpy as np
import pytest

from jerkpost.planner import AxisLimits, NoPlan, PathConstraints, PiecewisePolyPath, Plan
from jerkpost.planner.engines import ExactEngineError, plan_segment
from jerkpost.planner.scurve import LineTiming

LINE = PiecewisePolyPath([0.0, 1.0], np.array([[[0.0, 0.0, 0.0], [3.0, 4.0, 0.0]]]))
CURVE = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
JERK = AxisLimits(jerk=[1.0, 1.0, 1.0])


@pytest.fixture
def fake_exact(monkeypatch):
    """Install a stand-in jerkpost.planner.exact.greedy whose answer the test chooses."""
    answers = {}
    calls = []

    def plan_exact(path, limits, max_scans=None):
        calls.append(path)
        return answers["out"](path, limits)

    mod = types.ModuleType("jerkpost.planner.exact.greedy")
    mod.plan_exact = plan_exact
    monkeypatch.setitem(sys.modules, "jerkpost.planner.exact.greedy", mod)
    return answers, calls


def _marker_plan(path, limits):
    from jerkpost.planner.robust.engine import plan_robust
    p = plan_robust(LINE, limits)
    return Plan(path, p.timing, "exact")


def test_robust_forced(fake_exact):
    answers, calls = fake_exact
    answers["out"] = _marker_plan
    plan = plan_segment(LINE, JERK, engine="robust")
    assert plan.engine == "robust" and calls == []
    assert isinstance(plan.timing, LineTiming)  # a straight line goes to the S-curve


def test_auto_uses_exact_when_jerk_only_and_it_plans(fake_exact):
    answers, calls = fake_exact
    answers["out"] = _marker_plan
    plan = plan_segment(CURVE, JERK)
    assert plan.engine == "exact" and len(calls) == 1


def test_auto_falls_back_to_robust_on_noplan(fake_exact):
    answers, calls = fake_exact
    answers["out"] = lambda p, l: NoPlan("exact", "no continuation past the inflection", 0.42)
    plan = plan_segment(CURVE, JERK)
    assert plan.engine == "robust" and len(calls) == 1
    assert "no continuation past the inflection" in plan.notes[-1]


def test_auto_skips_exact_with_other_limits(fake_exact):
    answers, calls = fake_exact
    answers["out"] = _marker_plan
    lim = AxisLimits(jerk=[1.0, 1.0, 1.0], velocity=[0.5, 0.5, 0.5])
    plan = plan_segment(LINE, lim)
    assert plan.engine == "robust" and calls == []
    pc = PathConstraints(feed_breaks=[0, 1], feed=[0.3], chord_error=1e-3, period=1e-3)
    plan = plan_segment(LINE, JERK, pc)
    assert plan.engine == "robust" and calls == []


def test_auto_keeps_an_exact_plan_only_within_the_feed(fake_exact):
    answers, calls = fake_exact
    answers["out"] = _marker_plan
    marker = _marker_plan(CURVE, JERK)
    st = marker.state(np.linspace(0, marker.duration, 2001))
    peak = np.max(np.linalg.norm(CURVE(st.u, 1), axis=-1) * st.v)
    loose = PathConstraints(feed_breaks=[0, 1], feed=[1.01 * peak])
    assert plan_segment(CURVE, JERK, loose).engine == "exact"
    tight = PathConstraints(feed_breaks=[0, 1], feed=[0.9 * peak])
    plan = plan_segment(CURVE, JERK, tight)
    assert plan.engine == "robust" and len(calls) == 2
    assert "exceeds the programmed feed" in plan.notes[-1]


def test_auto_skips_exact_on_long_segments(fake_exact):
    from jerkpost.planner.engines import EXACT_AUTO_MAX_PIECES

    answers, calls = fake_exact
    answers["out"] = _marker_plan
    n = EXACT_AUTO_MAX_PIECES + 1
    breaks = np.linspace(0, 1, n + 1)
    b = breaks[:-1]
    coeffs = np.zeros((n, 3, 3))  # x = 3u, y = u^2 in local s = u - b: a curve, not a line
    coeffs[:, 0, 0], coeffs[:, 1, 0] = 3.0 * b, 3.0
    coeffs[:, 0, 1], coeffs[:, 1, 1], coeffs[:, 2, 1] = b ** 2, 2.0 * b, 1.0
    plan = plan_segment(PiecewisePolyPath(breaks, coeffs), JERK)
    assert plan.engine == "robust" and calls == []
    assert "knot spans" in plan.notes[-1]


def test_exact_forced_raises_with_reason(fake_exact):
    answers, _ = fake_exact
    answers["out"] = lambda p, l: NoPlan("exact", "pinch at the inflection", 0.5)
    with pytest.raises(ExactEngineError, match="pinch at the inflection") as e:
        plan_segment(LINE, JERK, engine="exact")
    assert e.value.u == 0.5
    with pytest.raises(ExactEngineError, match="jerk limits only"):
        plan_segment(LINE, AxisLimits(jerk=1.0, acceleration=1.0), engine="exact")


def test_exact_missing_module(monkeypatch):
    monkeypatch.setitem(sys.modules, "jerkpost.planner.exact.greedy", None)  # import fails
    with pytest.raises(ExactEngineError, match="not available"):
        plan_segment(LINE, JERK, engine="exact")
    plan = plan_segment(CURVE, JERK)
    assert plan.engine == "robust" and "not available" in plan.notes[-1]


def test_unknown_engine():
    with pytest.raises(ValueError, match="engine must be one of"):
        plan_segment(LINE, JERK, engine="fast")


def test_auto_plans_a_straight_segment_in_closed_form_as_fast_as_the_exact_engine(fake_exact):
    """A straight segment never reaches the exact engine in "auto": the S-curve is
    time-optimal there (the real exact engine gives the same T)."""
    from jerkpost.planner.exact.greedy import plan_exact

    answers, calls = fake_exact
    answers["out"] = _marker_plan
    plan = plan_segment(LINE, JERK)
    assert plan.engine == "robust" and calls == [] and isinstance(plan.timing, LineTiming)
    assert "straight segment" in plan.notes[-1]
    exact = plan_exact(LINE, JERK)
    assert plan.duration == pytest.approx(exact.duration, rel=1e-9)


def test_exact_engine_stops_at_its_work_budget():
    from jerkpost.planner.engines import EXACT_AUTO_MAX_SCANS
    from jerkpost.planner.exact.greedy import plan_exact

    paper = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    assert isinstance(plan_exact(paper, JERK, EXACT_AUTO_MAX_SCANS), Plan)  # the paper's example fits
    out = plan_exact(paper, JERK, 5)
    assert isinstance(out, NoPlan) and "more than 5 arcs scanned" in out.reason and out.u is not None
