"""The benchmark baseline (benchmarks/baselines/tangential_scurve.py): on a line it is
the classic S-curve; its look-ahead formulas invert each other; it starts and ends at
rest and covers the path."""

from tests.helpers.repo import BENCHMARKS
import sys

import numpy as np
import pytest

sys.path.insert(0, str(BENCHMARKS / "baselines"))

from jerkpost.planner.limits import AxisLimits  # noqa: E402
from jerkpost.planner.path import PiecewisePolyPath  # noqa: E402
from tangential_scurve import ArcLength, plan_segment, ramp_distance, reachable_speed  # noqa: E402
from tests.helpers.jerk_profiles import scurve_phases  # noqa: E402


@pytest.mark.parametrize("v0, L, A, J", [(0.0, 5.0, 200.0, 500.0), (30.0, 0.2, 200.0, 500.0),
                                          (10.0, 80.0, 100.0, 5000.0), (0.0, 1.0, np.inf, 1.0)])
def test_reachable_speed_inverts_ramp_distance(v0, L, A, J):
    v1 = reachable_speed(v0, L, A, J)
    assert v1 > v0
    assert float(ramp_distance(v0, v1, A, J)) == pytest.approx(L, rel=1e-9)


def test_line_is_the_classic_scurve():
    d = np.array([30.0, 40.0, 0.0])  # 50 mm, unit tangent (0.6, 0.8, 0)
    path = PiecewisePolyPath([0.0, 1.0], np.stack([np.zeros(3), d])[None])
    lim = AxisLimits(jerk=[400.0, 400.0, 400.0], acceleration=[120.0, 120.0, 120.0], velocity=[80.0, 80.0, 80.0])
    plan = plan_segment(path, lim, feed=[60.0])
    # path limits: J / 0.8, A / 0.8, V / 0.8 = 100 > feed 60
    dur, _ = scurve_phases(50.0, 60.0, 150.0, 500.0)
    assert plan.duration == pytest.approx(sum(dur), rel=1e-9)
    t = np.linspace(0.0, plan.duration, 4001)
    k = plan.kinematics(t)
    assert np.max(np.abs(k.jerk[:, 1])) == pytest.approx(400.0, rel=1e-6)
    assert np.max(np.linalg.norm(k.velocity, axis=1)) == pytest.approx(60.0, rel=1e-9)
    np.testing.assert_allclose(plan(np.array([0.0, plan.duration])), [np.zeros(3), d], atol=1e-9)


def test_curve_plan_covers_the_path_from_rest_to_rest():
    path = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])  # the paper's (u, u^2)
    plan = plan_segment(path, AxisLimits(jerk=[1.0, 1.0, 1.0]))
    st = plan.state(np.array([0.0, plan.duration]))
    np.testing.assert_allclose(st.u, [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(st.v, [0.0, 0.0], atol=1e-12)
    # slower than the optimum 3.6808806 s (docs/design/exact-engine.md), as a tangential planner is
    assert plan.duration > 3.6808806
    t = np.linspace(0.0, plan.duration, 2001)
    assert np.all(np.diff(plan.state(t).u) >= -1e-12)
    np.testing.assert_allclose(plan.time_at(plan.state(t[::100]).u), t[::100], atol=1e-6)


def test_arc_length_inverse():
    path = PiecewisePolyPath.polynomial([[0, 0, 0], [1, 0, 0.2], [0, 2, 0], [0.5, 0, 0]])
    from scipy.integrate import quad

    arc = ArcLength(path)
    exact = quad(lambda u: np.linalg.norm(path(np.array(u), 1)), 0.0, 1.0, epsabs=1e-13, epsrel=1e-13)[0]
    assert arc.length == pytest.approx(exact, rel=1e-12)
    s = np.linspace(0.0, arc.length, 101)
    np.testing.assert_allclose(arc.s_at(arc.u_at(s)), s, atol=1e-10)


def test_a_whole_program_is_laid_out_on_one_clock():
    """plan_program builds the same timeline items as jerkpost's own jobs (it broke once
    when the timeline's items became dataclasses)."""
    from tangential_scurve import plan_program

    from jerkpost.postproc.gcode.reader import read_program

    prog = read_program("G21 G90\nG0 X0 Y0 Z0\nG1 X10 F600\nG4 P0.5\nG1 Y10\nM2\n", "p.ngc")
    lim = AxisLimits(jerk=[500.0] * 3, acceleration=[200.0] * 3, velocity=[50.0] * 3)
    job = plan_program(prog, lim)
    moves = [p for p in job.plans if p is not None]
    assert len(moves) == 2 and job.timeline.duration == pytest.approx(sum(p.duration for p in moves) + 0.5)
    end = job.timeline.sample(np.array([job.timeline.duration])).position[0]
    np.testing.assert_allclose(end, [10.0, 10.0, 0.0], atol=1e-9)
