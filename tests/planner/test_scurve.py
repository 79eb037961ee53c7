"""The closed-form S-curve against times derived by hand in each test."""

import numpy as np
import pytest

from jerkpost.planner.errors import LimitError
from jerkpost.planner.scurve import SCurve, line_limits


def _check_motion(c: SCurve):
    """Continuity and limits on a dense sample; s(T) = D, v = a = 0 at both ends."""
    t = np.linspace(0.0, c.duration, 200_001)
    s, v, a, j = c.at(t)
    dt = t[1] - t[0]
    assert s[0] == 0.0 and v[0] == 0.0 and a[0] == 0.0
    assert s[-1] == c.distance and abs(v[-1]) < 1e-12 * max(c.peak, 1) and abs(a[-1]) < 1e-12
    # each derivative is the integral of the next (trapezoid, exact to O(dt^2))
    np.testing.assert_allclose(np.diff(s), 0.5 * (v[1:] + v[:-1]) * dt, atol=1e-9 * c.distance)
    np.testing.assert_allclose(np.diff(v), 0.5 * (a[1:] + a[:-1]) * dt, atol=1e-7 * max(c.peak, 1))
    assert np.max(np.abs(np.diff(a))) <= c.jerk * dt * (1 + 1e-9)  # a continuous, |da/dt| <= J
    assert np.max(v) <= c.velocity * (1 + 1e-12)
    assert np.max(np.abs(a)) <= c.acceleration * (1 + 1e-12)
    assert np.all(np.isin(j, [c.jerk, 0.0, -c.jerk]))


def test_jerk_only_is_three_phase():
    D, J = 10.0, 2.0
    c = SCurve.plan(D, jerk=J)
    T = (32 * D / J) ** (1 / 3)
    assert c.duration == pytest.approx(T, rel=1e-12)
    assert c.limits_reached == frozenset() and c.n_phases == 3
    _check_motion(c)


def test_seven_phase_times():
    D, V, A, J = 100.0, 5.0, 2.0, 1.0
    c = SCurve.plan(D, V, A, J)
    tj, ta = A / J, V / A - A / J          # 2, 0.5
    d_acc = V * (2 * tj + ta) / 2           # distance of the acceleration half
    tv = (D - 2 * d_acc) / V
    assert c.phases == pytest.approx((tj, ta, tj, tv, tj, ta, tj), rel=1e-12)
    assert c.duration == pytest.approx(4 * tj + 2 * ta + tv, rel=1e-12)
    assert c.limits_reached == {"A", "V"} and c.n_phases == 7
    _check_motion(c)


def test_five_phase_velocity_reached_acceleration_not():
    D, V, A, J = 100.0, 5.0, 100.0, 1.0
    c = SCurve.plan(D, V, A, J)
    tj = np.sqrt(V / J)
    tv = (D - 2 * V * tj) / V
    assert c.duration == pytest.approx(4 * tj + tv, rel=1e-12)
    assert c.limits_reached == {"V"} and c.n_phases == 5
    _check_motion(c)


def test_five_phase_acceleration_reached_velocity_not():
    D, V, A, J = 40.0, 1e6, 2.0, 1.0
    c = SCurve.plan(D, V, A, J)
    # peak velocity vp: vp^2/A + vp A/J = D
    vp = (-A * A / J + np.sqrt((A * A / J) ** 2 + 4 * D * A)) / 2
    tj, ta = A / J, vp / A - A / J
    assert c.peak == pytest.approx(vp, rel=1e-12)
    assert c.duration == pytest.approx(4 * tj + 2 * ta, rel=1e-12)
    assert c.limits_reached == {"A"} and c.n_phases == 5
    _check_motion(c)


def test_four_phase_neither_reached():
    D, V, A, J = 1.0, 100.0, 100.0, 10.0
    c = SCurve.plan(D, V, A, J)
    assert c.duration == pytest.approx((32 * D / J) ** (1 / 3), rel=1e-12)
    assert c.phases[0] == pytest.approx(c.duration / 4, rel=1e-12)
    assert c.phases[2] + c.phases[4] == pytest.approx(c.duration / 2, rel=1e-12)
    _check_motion(c)


def test_boundary_case_velocity_exactly_a2_over_j():
    D, A, J = 50.0, 2.0, 1.0
    V = A * A / J
    c = SCurve.plan(D, V, A, J)
    tj = A / J
    assert c.duration == pytest.approx(4 * tj + (D - 2 * V * tj) / V, rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_time_at_is_exact_to_rounding_monotone_and_ends_at_rest(seed):
    # random S-curves of every shape (A and V reached or not); the time found gives back
    # the distance to rounding everywhere, at the flat ends (v = 0) too
    rng = np.random.default_rng(seed)
    for _ in range(50):
        c = SCurve.plan(10 ** rng.uniform(-4, 3), 10 ** rng.uniform(0, 3), 10 ** rng.uniform(1, 4),
                        10 ** rng.uniform(2, 6))
        D, T = c.distance, c.duration
        s = np.concatenate([[0.0, D, 0.5 * D, 1e-12 * D, (1 - 1e-12) * D], np.sort(rng.uniform(0, D, 60))])
        t = c.time_at(s)
        assert t[0] == 0.0 and t[1] == T
        assert np.all((t >= 0) & (t <= T))
        assert np.all(np.abs(c.at(t)[0] - s) <= 2e-15 * D)
        assert np.all(np.diff(t[5:]) >= 0)


def test_time_at_inverts_position():
    c = SCurve.plan(100.0, 5.0, 2.0, 1.0)
    t = np.linspace(0, c.duration, 101)
    s = c.at(t)[0]
    np.testing.assert_allclose(c.time_at(s)[1:-1], t[1:-1], rtol=1e-9)


def test_line_limits_min_over_axes():
    V, A, J = line_limits([3.0, 4.0, 0.0], [10, 10, 1], [100, 50, 1], [1000, 1000, 1], feed=9.0)
    assert V == pytest.approx(9.0)         # feed below 10/0.8 = 12.5
    assert A == pytest.approx(50 / 0.8)
    assert J == pytest.approx(1000 / 0.8)


@pytest.mark.parametrize("bad", [dict(jerk=0.0), dict(jerk=np.nan), dict(velocity=-1.0, jerk=1.0),
                                 dict(jerk=np.inf)])
def test_bad_limits_raise(bad):
    with pytest.raises(LimitError):
        SCurve.plan(1.0, **bad)
