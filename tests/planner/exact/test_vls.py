"""Bounds on s = d3u/dt3 from per-axis jerk limits (paper eqs. 14-18) and the feasible
acceleration interval [a_lo, a_hi] (both sides of the VLS)."""

import numpy as np
import pytest

from jerkpost.planner import PiecewisePolyPath
from jerkpost.planner.exact.vls import accel_interval, jerk_drift, s_bounds, s_limits, vsc1_margin

J = np.array([1.0, 2.0, 0.5])


def _random_states(n, seed=0, flat_axis=None):
    rng = np.random.default_rng(seed)
    d1, d2, d3 = (rng.normal(size=(n, 3)) for _ in range(3))
    if flat_axis is not None:
        d1[:, flat_axis] = 0.0
    v = rng.uniform(0.0, 2.0, n)
    a = 3.0 * rng.normal(size=n)
    return d1, d2, d3, v, a


def _jerks(d1, d2, d3, v, a, s):
    """Axis jerks by eq. 5 written out here (independently of jerkpost.planner.exact.vls)."""
    v, a, s = v[:, None], a[:, None], s[:, None]
    return d3 * v**3 + 3 * d2 * v * a + d1 * s


def test_drift_is_eq5_without_s():
    d1, d2, d3, v, a = _random_states(100)
    assert np.allclose(jerk_drift(d2, d3, v, a), _jerks(d1, d2, d3, v, a, np.zeros(100)))


def test_s_bounds_are_exactly_the_jerk_limits():
    d1, d2, d3, v, a = _random_states(2000, seed=1)
    lo, hi = s_bounds(d1, d2, d3, v, a, J)
    for k in range(3):
        for s, sign in ((lo[:, k], -1), (hi[:, k], 1)):
            j = _jerks(d1, d2, d3, v, a, s)[:, k]
            # at the bound axis k sits on +J or -J, and the sign follows r_k' (eq. 14)
            assert np.allclose(j, sign * np.sign(d1[:, k]) * J[k], rtol=1e-9, atol=1e-9)
    assert np.all(lo <= hi)


def test_s_limits_inside_means_all_axes_within():
    d1, d2, d3, v, a = _random_states(5000, seed=2)
    jm, jp = s_limits(d1, d2, d3, v, a, J)
    ok = jm <= jp
    s = 0.5 * (jm + jp)
    j = _jerks(d1[ok], d2[ok], d3[ok], v[ok], a[ok], s[ok])
    assert np.all(np.abs(j) <= J * (1 + 1e-9))
    # outside [J-, J+] some axis is over its limit
    j_out = _jerks(d1[ok], d2[ok], d3[ok], v[ok], a[ok], jp[ok] + 1e-3)
    assert np.all(np.any(np.abs(j_out) > J, axis=1))


@pytest.mark.parametrize("flat_axis", [None, 1])
def test_accel_interval_agrees_with_the_s_bounds(flat_axis):
    """a in [a_lo, a_hi] exactly when J- <= J+ (and the VSC1 bound holds where r_k' = 0)."""
    d1, d2, d3, v, a = _random_states(100000, seed=3, flat_axis=flat_axis)
    lo, hi = accel_interval(d1, d2, d3, v, J)
    jm, jp = s_limits(d1, d2, d3, v, a, J)
    feasible = (jm <= jp) & np.all(vsc1_margin(d1, d2, d3, v, a, J) >= 0, axis=-1)
    inside = (a >= lo) & (a <= hi)
    assert 0.05 < inside.mean() < 0.95  # both outcomes occur: the test can fail
    margin = np.minimum(np.abs(a - lo), np.abs(a - hi))
    disagree = (inside != feasible) & (margin > 1e-9 * (1 + np.abs(a)))
    assert not disagree.any()


def test_paper_vsc1_at_u0():
    """r(u) = (u, u^2): at u = 0, y' = 0 and the y axis bounds the state:
    |y''' v^3 + 3 y'' v a| = |6 v a| <= Jy (paper section 4: VSC1 1 -+ 6 v a = 0)."""
    p = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    u = np.zeros(4)
    v = np.array([0.1, 0.5, 0.7528, 2.0])
    d = [p(u, nu) for nu in (1, 2, 3)]
    Jxy = np.array([1.0, 1.0, 0.0])
    lo, hi = accel_interval(*d, v, Jxy)
    assert np.allclose(hi, 1 / (6 * v), rtol=1e-12)
    assert np.allclose(lo, -1 / (6 * v), rtol=1e-12)


def test_bounds_at_rest_are_J_over_tangent():
    """At v = a = 0 the bound of axis k is J_k / |r_k'| (section 3.2: control axis at the start)."""
    d1 = np.array([[2.0, -0.5, 0.0]])
    z = np.zeros((1, 3))
    lo, hi = s_bounds(d1, z, z, np.zeros(1), np.zeros(1), J)
    assert np.allclose(hi[0, :2], J[:2] / np.abs(d1[0, :2]))
    assert np.allclose(lo[0, :2], -J[:2] / np.abs(d1[0, :2]))
    assert np.isinf(hi[0, 2]) and np.isinf(lo[0, 2])
    a_lo, a_hi = accel_interval(d1, z, z, np.zeros(1), J)
    assert a_lo[0] == -np.inf and a_hi[0] == np.inf
