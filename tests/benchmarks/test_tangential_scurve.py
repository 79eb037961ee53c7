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
