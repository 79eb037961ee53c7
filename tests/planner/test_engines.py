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


def test_auto_is_the_robust_engine_and_never_calls_the_exact_one(fake_exact):
    """"auto" does not try the exact engine (measured: it found no plan on ordinary
    curves at 1-4 s each; planner/engines.py), not even on a jerk-only curve it
    would plan."""
    answers, calls = fake_exact
    answers["out"] = _marker_plan
    lim = AxisLimits(jerk=[1.0, 1.0, 1.0], velocity=[0.5, 0.5, 0.5])
    pc = PathConstraints(feed_breaks=[0, 1], feed=[0.3], chord_error=1e-3, period=1e-3)
    for path, limits, constraints in ((CURVE, JERK, PathConstraints()), (CURVE, lim, PathConstraints()),
                                      (LINE, JERK, pc), (CURVE, JERK, pc)):
        plan = plan_segment(path, limits, constraints)
        assert plan.engine == "robust" and calls == []
    assert plan_segment(CURVE, JERK, engine="exact").engine == "exact" and len(calls) == 1


def test_exact_forced_keeps_its_plan_only_within_the_feed(fake_exact):
    # the exact engine plans without the feed; its plan must then stay within it
    answers, calls = fake_exact
    answers["out"] = _marker_plan
    marker = _marker_plan(CURVE, JERK)
    st = marker.state(np.linspace(0, marker.duration, 2001))
    peak = np.max(np.linalg.norm(CURVE(st.u, 1), axis=-1) * st.v)
    loose = PathConstraints(feed_breaks=[0, 1], feed=[1.01 * peak])
    assert plan_segment(CURVE, JERK, loose, engine="exact").engine == "exact"
    tight = PathConstraints(feed_breaks=[0, 1], feed=[0.9 * peak])
    with pytest.raises(ExactEngineError, match="exceeds the programmed feed"):
        plan_segment(CURVE, JERK, tight, engine="exact")
    with pytest.raises(ExactEngineError, match="jerk limits only"):
        plan_segment(CURVE, JERK, PathConstraints(chord_error=1e-3, period=1e-3), engine="exact")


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
    assert plan_segment(CURVE, JERK).engine == "robust"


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
    assert plan.notes[0].startswith("closed-form S-curve")
    exact = plan_exact(LINE, JERK)
    assert plan.duration == pytest.approx(exact.duration, rel=1e-9)


def test_exact_engine_stops_at_its_work_budget():
    from jerkpost.planner.exact.greedy import plan_exact

    paper = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    assert isinstance(plan_exact(paper, JERK, 120), Plan)  # the paper's example takes 100 scans
    out = plan_exact(paper, JERK, 5)
    assert isinstance(out, NoPlan) and "more than 5 arcs scanned" in out.reason and out.u is not None
