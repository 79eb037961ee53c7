"""The reference optimum (benchmarks/reference_optimum.py) against known answers.

Coarse grids only.  Skips cleanly where CasADi (a development dependency, the
``bench`` extra) is not installed.
"""

from tests.helpers.repo import BENCHMARKS
import sys

import numpy as np
import pytest

pytest.importorskip("casadi")

sys.path.insert(0, str(BENCHMARKS))

import curves  # noqa: E402
import reference_optimum as ro  # noqa: E402

from jerkpost.planner.limits import AxisLimits, PathConstraints  # noqa: E402
from jerkpost.planner.path import PiecewisePolyPath  # noqa: E402

#: The paper's example (docs/design/exact-engine.md): greedy T = 3.6808806 s; an independent
#: transcription 3.68088 +- 1e-5 s.
PAPER_T = 3.6808806


def _line(d, axis=0):
    c = np.zeros((2, 3))
    c[1, axis] = d
    return PiecewisePolyPath.polynomial(c)


def test_straight_line_matches_closed_form_within_error_estimate():
    D, J = 10.0, 1000.0
    exact = (32 * D / J) ** (1 / 3)
    ext = ro.extrapolated_reference(_line(D), AxisLimits(jerk=J), grids=(40, 80, 120))
    assert ext.success
    assert abs(ext.T - exact) <= max(ext.error, 1e-12 * exact)
    # the estimate is informative, not a blanket allowance
    assert ext.error < 1e-4 * exact
    # the coarse grid itself is close (the jerk switches became free boundaries)
    assert abs(ext.T_grid[0] - exact) < 1e-3 * exact


def test_line_moved_by_two_axes_is_set_by_the_slower_axis():
    dx, dy, J = (40.0, 30.0), 0, (10_000.0, 2_000.0, np.inf)
    path = PiecewisePolyPath.polynomial([[0.0, 0.0], [dx[0], dx[1]]])
    exact = max((32 * dx[k] / J[k]) ** (1 / 3) for k in range(2))
    assert dy == 0
    ext = ro.extrapolated_reference(path, AxisLimits(jerk=J), grids=(40, 80, 120))
    assert abs(ext.T - exact) <= max(ext.error, 1e-12 * exact)
    assert ext.error < 1e-4 * exact


def test_line_with_feed_cap_matches_closed_form():
    # jerk J and a path-speed cap F reached (no acceleration limit): accelerate for
    # 2 sqrt(F / J) covering F sqrt(F / J), cruise, brake symmetrically:
    # T = D / F + 2 sqrt(F / J)
    D, J, F = 100.0, 1000.0, 40.0
    exact = D / F + 2 * np.sqrt(F / J)
    con = PathConstraints(feed_breaks=[0.0, 1.0], feed=[F])
    ext = ro.extrapolated_reference(_line(D, axis=1), AxisLimits(jerk=J), con, grids=(40, 80, 120))
    assert ext.success
    assert abs(ext.T - exact) <= max(ext.error, 1e-9 * exact)
    assert ext.error < 1e-4 * exact


def test_line_seven_phase_s_curve():
    # velocity V, acceleration A and jerk J all reached: T = D / V + V / A + A / J
    D, V, A, J = 10.0, 50.0, 500.0, 10_000.0
    assert V / A > A / J and D > V * (V / A + A / J)  # both V and A are reached
    exact = D / V + V / A + A / J
    ext = ro.extrapolated_reference(
        _line(D), AxisLimits(jerk=J, acceleration=A, velocity=V), grids=(40, 80, 120)
    )
    assert ext.success
    assert abs(ext.T - exact) <= max(ext.error, 1e-9 * exact)
    assert ext.error < 1e-4 * exact


@pytest.mark.slow  # up to 2.0 s (measured 2026-12-21, full suite on 2 cores)
def test_paper_example_extrapolates_to_the_greedy_optimum():
    path = curves.paper_example()
    ext = ro.extrapolated_reference(path, AxisLimits(jerk=[1.0, 1.0, np.inf]), grids=(200, 300, 400))
    assert ext.success
    assert abs(ext.T - PAPER_T) < 1e-5
    assert ext.error < 1e-5
    # between its check points the finest grid overshoots the jerk limit by O(h^2)
    assert 0 < ext.best.max_violation["jerk"] < 1e-3
    assert ext.results[0].max_violation["jerk"] > ext.best.max_violation["jerk"]


def test_grid_solution_is_a_rest_to_rest_motion_within_the_limits():
    path = curves.paper_example()
    r = ro.reference_time(path, AxisLimits(jerk=[1.0, 1.0, np.inf]), n_steps=120)
    assert r.success, r.status
    assert r.u[0] == 0.0 and r.u[-1] == 1.0
    assert r.v[0] == 0.0 and r.v[-1] == 0.0 and r.a[0] == 0.0 and r.a[-1] == 0.0
    assert np.all(r.v >= 0.0) and np.all(np.diff(r.u) >= -1e-12)
    assert r.t[-1] == pytest.approx(r.T, rel=1e-12)
    # jerk from the grid solution, recomputed independently of the solver
    t, u, v, a, s = r.dense(8)
    j = path(u, 3) * v[:, None] ** 3 + 3 * path(u, 2) * (v * a)[:, None] + path(u, 1) * s[:, None]
    assert np.max(np.abs(j[:, :2])) <= 1.0 + 1e-2
    assert r.max_violation["jerk"] == pytest.approx(np.max(np.abs(j[:, :2])) - 1.0, abs=1e-3)
    # a coarse grid is already close to the optimum (error ~ h^2)
    assert abs(r.T - PAPER_T) < 2e-3
    # slowed until it holds the limits everywhere, it bounds the optimum from above
    assert PAPER_T <= r.T_feasible < PAPER_T + 2e-2


def test_feed_drop_holds_at_the_block_boundary():
    # a line whose feed drops from 60 to 20 mm/s halfway: the lower feed must hold
    # from the boundary on (PathConstraints semantics), in every grid solution
    D, J = 60.0, 5000.0
    con = PathConstraints(feed_breaks=[0.0, 0.5, 1.0], feed=[60.0, 20.0])
    r = ro.reference_time(_line(D), AxisLimits(jerk=J), con, n_steps=120)
    assert r.success
    # at every node from the boundary on (the boundary node sits at u = 1/2 exactly)
    assert 0.5 in r.u
    assert np.max(D * r.v[r.u >= 0.5]) <= 20.0 * (1 + 1e-8)
    t, u, v, a, s = r.dense(16)
    speed = D * v
    assert np.max(speed[u < 0.5]) > 40.0  # it does use the higher feed before
    # between the check points the speed overshoots by O(h^2) only
    over = np.max(speed[u >= 0.5]) / 20.0 - 1.0
    assert over < 5e-3
    assert r.max_violation["feed"] == pytest.approx(over, abs=1e-4)


def test_curve_set_is_c2_and_well_formed():
    cs = curves.curve_set()
    assert len({c.name for c in cs}) == len(cs)
    for c in cs:
        if c.path.n_pieces > 1:
            for nu in (0, 1, 2):
                scale = np.abs(c.path(np.linspace(0, 1, 33), nu)).max()
                assert c.path.continuity_jumps(nu).max() <= 1e-9 * scale, (c.name, nu)
    quarter = next(c for c in cs if c.name == "circle R10 quarter").path
    uu = np.linspace(0, 1, 1001)
    assert np.max(np.abs(np.linalg.norm(quarter(uu), axis=-1) - 10.0)) < 1e-4 * 10.0
    assert len(curves.cases()) == 2 * len(cs)


@pytest.mark.slow  # up to 1.1 s (measured 2026-12-21, full suite on 2 cores)
def test_chord_error_bound_acts_as_the_equivalent_feed_on_a_circle():
    # v^2 Ts^2 kappa / 8 <= delta on a circle (kappa = 1 / R) is a path-speed cap
    # F = sqrt(8 delta R) / Ts: the two optima must agree (the spline's curvature
    # ripple, ~1e-4, is all that separates them)
    R, delta, Ts = 10.0, 2e-5, 1e-3
    F = np.sqrt(8 * delta * R) / Ts
    path = curves.arc(R, 90.0)
    lim = AxisLimits(jerk=curves.MACHINE_JERK)
    t_chord = ro.reference_time(path, lim, PathConstraints(chord_error=delta, period=Ts), n_steps=100)
    t_feed = ro.reference_time(path, lim, PathConstraints(feed_breaks=[0.0, 1.0], feed=[F]), n_steps=100)
    t_free = ro.reference_time(path, lim, None, n_steps=100)
    assert t_chord.success and t_feed.success and t_free.success
    assert t_chord.T > 1.05 * t_free.T  # the bound is active
    assert t_chord.T == pytest.approx(t_feed.T, rel=1e-3)
    assert t_chord.max_violation["chord"] < 1e-2
