"""Closed-form arcs (paper eqs. 19-27) against high-accuracy numerical integration."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import make_interp_spline

from jerkpost.planner import PiecewisePolyPath, axis_kinematics
from jerkpost.planner.exact.arcs import Arc, ArcTiming, PathJet, arc_states, solve_monotone

PARABOLA = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])


def _arc_path():
    """A 70 degree circular arc as a cubic B-spline with 8 knot spans (r''' jumps)."""
    a0, a1 = 0.2, 1.4
    th = np.linspace(a0, a1, 9)
    sp = make_interp_spline((th - a0) / (a1 - a0), np.c_[np.cos(th), np.sin(th)], k=3)
    return PiecewisePolyPath.from_bspline(sp.t, sp.c, 3)


def _integrate(path, axis, jerk, u0, v0, a0, taus):
    """u''' = s with s from eq. 5 solved for the control axis: the ODE the closed form
    replaces, integrated with DOP853 at tight tolerances."""

    def rhs(t, y):
        u, v, a = y
        r1, r2, r3 = (path(np.array(u), nu)[axis] for nu in (1, 2, 3))
        return [v, a, (jerk - r3 * v**3 - 3 * r2 * v * a) / r1]

    sol = solve_ivp(rhs, (0, taus[-1]), [u0, v0, a0], method="DOP853", rtol=1e-13, atol=1e-15, t_eval=taus)
    assert sol.success
    return sol.y


@pytest.mark.parametrize(
    "path, axis, jerk, state",
    [
        (PARABOLA, 1, 1.0, (0.3, 0.2, 0.05)),  # y = u^2 under +Jy
        (PARABOLA, 1, -1.0, (0.2, 0.4, 0.1)),  # -Jy, decelerating
        (_arc_path(), 0, -1.0, (0.1, 0.3, 0.2)),  # across knots, x decreasing
        (_arc_path(), 1, 1.0, (0.05, 0.2, 0.1)),
    ],
)
def test_closed_form_matches_integration(path, axis, jerk, state):
    jet = PathJet(path)
    u0, v0, a0 = state
    arc = Arc.from_state(jet, 0.0, u0, v0, a0, axis, jerk)
    taus = np.linspace(0.0, 0.6, 13)
    st = arc_states(jet, taus, arc.ta, arc.xa, arc.xda, arc.xdda, arc.jerk, arc.axis, u0, 1.0)
    u, v, a = _integrate(path, axis, jerk, u0, v0, a0, taus)
    assert st.u[-1] > u0 + 0.05  # the arc actually travels
    np.testing.assert_allclose(st.u, u, rtol=0, atol=1e-10)
    np.testing.assert_allclose(st.v, v, rtol=0, atol=1e-9)
    np.testing.assert_allclose(st.a, a, rtol=0, atol=1e-8)


def test_control_axis_holds_its_jerk_exactly():
    jet = PathJet(PARABOLA)
    arc = Arc.from_state(jet, 0.0, 0.3, 0.2, 0.05, 1, 1.0)
    taus = np.linspace(0.0, 0.8, 101)
    st = arc_states(jet, taus, arc.ta, arc.xa, arc.xda, arc.xdda, arc.jerk, 1, 0.3, 1.0)
    kin = axis_kinematics(PARABOLA, st)
    np.testing.assert_allclose(kin.jerk[:, 1], 1.0, rtol=1e-12)
    # the axis position is the cubic in time
    cub = arc.xa + arc.xda * taus + arc.xdda * taus**2 / 2 + taus**3 / 6
    np.testing.assert_allclose(kin.position[:, 1], cub, rtol=1e-14, atol=1e-15)


def test_start_from_rest():
    """From rest under +Jx on x = u: u = J t^3 / 6 exactly."""
    jet = PathJet(PARABOLA)
    arc = Arc.from_state(jet, 0.0, 0.0, 0.0, 0.0, 0, 1.0)
    t = np.linspace(0, 0.6, 7)
    st = arc_states(jet, t, arc.ta, arc.xa, arc.xda, arc.xdda, arc.jerk, 0, 0.0, 1.0)
    np.testing.assert_allclose(st.u, t**3 / 6, rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(st.v, t**2 / 2, rtol=1e-14)
    np.testing.assert_allclose(st.a, t, rtol=1e-14)


def test_arc_reaching_a_vanishing_tangent_is_regular():
    """Under -Jy towards u = 0 on the reversed parabola (y' -> 0 at the end, VSC1), the
    closed form reaches the extremum of the y cubic: v and a stay finite."""
    rev = PARABOLA.reversed()
    jet = PathJet(rev)
    # start on the paper's backward J- arc state (0.9561 in u, i.e. w = 0.0439)
    w0 = 1 - 0.9561
    arc = Arc.from_state(jet, 0.0, w0, 0.1679, 0.4486, 1, -1.0)
    # time at which the cubic reaches its extremum (Xd = 0), and the value there
    qa, qb, qc = arc.jerk / 2, arc.xdda, arc.xda
    tx = (-qb - np.sqrt(qb * qb - 4 * qa * qc)) / (2 * qa)
    t = np.linspace(0, tx, 50)
    st = arc_states(jet, t, arc.ta, arc.xa, arc.xda, arc.xdda, arc.jerk, 1, w0, 1.0)
    assert np.all(np.isfinite(st.v[:-1])) and np.all(np.isfinite(st.a[:-1]))
    assert np.all(np.diff(st.u) >= 0)


def test_solve_monotone_to_rounding():
    f = lambda x, sel: (x**3 + x, 3 * x**2 + 1)  # noqa: E731
    target = np.linspace(0.0, 1.9, 1001)
    x = solve_monotone(f, target, 0.0, 1.5)
    assert np.max(np.abs(x**3 + x - target)) <= 4e-16 * 2
    # a target beyond the bracket stops at its end
    assert solve_monotone(f, np.array([10.0]), 0.0, 1.5)[0] == 1.5


def _timing():
    jet = PathJet(PARABOLA)
    a1 = Arc.from_state(jet, 0.0, 0.0, 0.0, 0.0, 0, 1.0)
    t1 = 0.669  # u = t^3/6 = 0.0499...
    s = arc_states(jet, np.array([t1]), 0.0, a1.xa, a1.xda, a1.xdda, 1.0, 0, 0.0, 1.0)
    u1 = float(s.u[0])
    a1 = a1.with_end(t1, u1)
    a2 = Arc.from_state(jet, t1, u1, float(s.v[0]), float(s.a[0]), 1, 1.0)
    s2 = arc_states(jet, np.array([1.5]), a2.ta, a2.xa, a2.xda, a2.xdda, 1.0, 1, u1, 1.0)
    a2 = a2.with_end(1.5, float(s2.u[0]))
    return ArcTiming(PARABOLA, [a1, a2])


def test_timing_law_state_and_inverse():
    tl = _timing()
    t = np.linspace(0, tl.duration, 2001)
    st = tl.state(t)
    assert np.all(np.diff(st.u) > 0)
    np.testing.assert_allclose(tl.time_at(st.u[1:]), t[1:], rtol=1e-10, atol=1e-12)
    # acceleration continuous at the arc boundary
    tb = tl.t1[0]
    s = tl.state(np.array([tb - 1e-9, tb + 1e-9]))
    assert abs(s.a[1] - s.a[0]) < 1e-7
    assert len(tl.pieces()) == 2 and tl.pieces()[1].axis == 1


def test_time_reversed_arc_is_the_same_motion():
    """An arc on the reversed path run backwards in time is the same motion on the path."""
    rev = PARABOLA.reversed()
    jr = PathJet(rev)
    arc = Arc.from_state(jr, 0.0, 0.1, 0.3, -0.2, 1, -1.0)
    tq = 0.5
    s = arc_states(jr, np.array([tq]), 0.0, arc.xa, arc.xda, arc.xdda, arc.jerk, 1, 0.1, 1.0)
    arc = arc.with_end(tq, float(s.u[0]))
    T = 2.0
    fwd = arc.time_reversed(T)
    tl = ArcTiming(PARABOLA, [fwd.with_start(fwd.t0, fwd.u0)])
    tau = np.linspace(0, tq, 11)
    sr = arc_states(jr, tau, 0.0, arc.xa, arc.xda, arc.xdda, arc.jerk, 1, 0.1, arc.u1)
    sf = tl.state(T - tau)
    np.testing.assert_allclose(sf.u, 1 - sr.u, atol=1e-14)
    np.testing.assert_allclose(sf.v, sr.v, rtol=1e-11)
    np.testing.assert_allclose(sf.a, -sr.a, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sf.s, sr.s, rtol=1e-9, atol=1e-12)
