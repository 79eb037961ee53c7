"""The SLP between two given states (jerkpost.planner.robust.local_polish, slp.solve_window's
end_state), the rows that keep b positive, and the dense check of a b that is not.

The discrete pass alone is 3-33 % slower than the reference optimum on curves where a
jerk limit binds all along (README "The robust engine"); polished between its own
states it comes within 0.5 %."""

from tests.helpers.repo import BENCHMARKS
import sys
from pathlib import Path

import numpy as np
import pytest

import jerkpost.planner.robust.engine as robust
import jerkpost.planner.robust.slp as slp
from jerkpost.planner.robust.constraints import eval_points
from jerkpost.planner.limits import PathConstraints
from jerkpost.planner.robust.local_polish import busy_runs, polish
from jerkpost.planner.robust.phase_timing import PhaseTiming
from jerkpost.planner.robust.engine import measure, plan_robust

from tests.helpers.plans import assert_holds, random_case

sys.path.insert(0, str(BENCHMARKS))

import curves  # noqa: E402

from curves import REFERENCE  # noqa: E402

CASES = {(c.curve.name, c.limits_name): c for c in curves.cases()}


def _discrete(key):
    case = CASES[key]
    pc = case.constraints if case.constraints is not None else PathConstraints()
    return case, pc, plan_robust(case.curve.path, case.limits, pc, method="discrete")


def test_window_between_two_states_starts_and_ends_on_them():
    """A window of the discrete plan's grid, planned from its state at node s to its
    state at node e: the LP's nodes start and end there, the piecewise quadratic stays
    C1 (b_{i+1} = b_i + h (d_i + d_{i+1}) / 2, also into the fixed end node) and every
    row holds at the discrete plan itself, so the first LP is feasible."""
    case, pc, plan = _discrete(("ellipse 20x5 full", "J"))
    tm = plan.timing
    s, e = 40, 200
    ep = eval_points(case.curve.path, case.limits, pc, tm.u[s:e + 1], start_at_rest=False, end_at_rest=False)
    x0 = np.concatenate([tm.b[s:e], tm.d[s:e + 1], [tm.b[e]]])
    margin = robust.PLAN_MARGIN
    res = slp.solve_window(ep, tm.h[s:e], case.limits.jerk * (1 - margin), case.limits.acceleration * (1 - margin),
                           np.ones(e - s), None, start_state=(tm.b[s], tm.d[s]), end_state=(tm.b[e], tm.d[e]), x0=x0)
    assert res.status == "ok"
    assert res.b[0] == pytest.approx(tm.b[s], rel=1e-9) and res.d[0] == pytest.approx(tm.d[s], rel=1e-9)
    b = np.append(res.b, tm.b[e])
    d = np.append(res.d, tm.d[e])
    resid = b[1:] - b[:-1] - tm.h[s:e] * (d[:-1] + d[1:]) / 2
    assert np.max(np.abs(resid)) <= 1e-6 * np.max(b)
    # the polished stretch is faster than the discrete plan's (it is the LP's objective)
    assert np.sum(tm.h[s:e] / np.sqrt(b[1:] * b[:-1])) < np.sum(tm.h[s:e] / np.sqrt(tm.b[s + 1:e + 1] * tm.b[s:e]))


@pytest.mark.parametrize("key", [("ellipse 20x5 full", "J"), ("S two arcs R10", "J"), ("circle R10 full", "J")],
                         ids=lambda k: f"{k[0]} [{k[1]}]")
def test_polished_discrete_plan_is_near_the_reference(key, monkeypatch):
    """"auto" without its full SLP (POLISH_MAX_INTERVALS = 0, as on a large grid): the
    discrete plan polished between its own states, within 0.6 % of the reference
    optimum where the discrete pass alone is 4.7-33 % slower, and every limit holds."""
    monkeypatch.setattr(robust, "POLISH_MAX_INTERVALS", 0)
    case, pc, fast = _discrete(key)
    T_ref = REFERENCE[key][0]
    plan = plan_robust(case.curve.path, case.limits, pc)
    assert fast.duration > 1.04 * T_ref
    assert any("SLP between its states" in n for n in plan.notes), plan.notes
    assert T_ref * (1 - 1e-4) <= plan.duration <= 1.006 * T_ref
    assert_holds(plan, case.limits, pc, n=20_001)


def test_polish_keeps_the_runs_end_states_and_the_rest():
    """Only the nodes inside the runs move; their end nodes and everything outside
    them keep the discrete plan's b and d."""
    path, lim, pc = random_case(17)
    plan = plan_robust(path, lim, pc, method="discrete")
    tm = plan.timing
    runs = [(10, 60), (120, 170)]
    out = polish(path, lim, pc, tm, np.ones(tm.n), robust.PLAN_MARGIN, runs)
    assert out is not None
    b, d, info = out
    inside = np.zeros(tm.n + 1, dtype=bool)
    for s, e in runs:
        inside[s + 1:e] = True
    assert np.array_equal(b[~inside], tm.b[~inside]) and np.array_equal(d[~inside], tm.d[~inside])
    assert info["intervals"] == 100


def test_busy_runs_from_block_density_and_lowered_stretches():
    grid = np.linspace(0.0, 1.0, 1001)
    hits = np.zeros(1001)
    hits[500:520] = 50.0          # 1000 blocks near node 510: dense over a window
    info = {"hits": hits, "stretches": [(0.9, 0.91, 0.85)]}
    runs = busy_runs(grid, info)
    assert len(runs) == 2
    (a, z), (a2, z2) = runs
    assert a < 500 and z > 520            # around the dense nodes, padded
    assert a2 <= 900 - 40 and z2 >= 910   # the lowered stretch, padded
    assert busy_runs(grid, {"hits": np.zeros(1001)}) == []


def test_slp_plan_keeps_b_positive_inside_the_intervals():
    """No interior node at b = 0 and no valley below FLOOR b_i inside an interval: the
    FLOOR rows of jerkpost.planner.robust.slp (without them the LP stopped at a corner node of a
    0.001 mm zigzag and crossed b = 0 next to it)."""
    path, lim, pc = random_case(6)
    plan = plan_robust(path, lim, pc, method="slp")
    tm = plan.timing
    assert np.all(tm.b[1:-1] > 0)
    rho = np.linspace(0, 1, 33)[1:-1]
    iv = np.arange(1, tm.n - 1)
    u = tm.u[iv][:, None] + rho[None, :] * tm.h[iv][:, None]
    b_in = tm.b_form(u.ravel(), np.repeat(iv, rho.size))[0].reshape(u.shape)
    assert np.all(b_in >= (1 - 1e-6) * slp.FLOOR * tm.b[iv][:, None])


def test_dense_check_flags_a_negative_valley():
    """A timing law whose b crosses zero inside an interval (d jumps sign across a
    node at b ~ 0) is never a plan: the dense check reports it as an infinite ratio."""
    path, lim, pc = random_case(17)
    plan = plan_robust(path, lim, pc, method="discrete")
    tm = plan.timing
    b, d = tm.b.copy(), tm.d.copy()
    i = tm.n // 2
    # a C1 valley through b < 0 on interval i: b_{i+1} = b_i + h (d_i + d_{i+1}) / 2
    d[i] = -8.0 * b[i] / tm.h[i]
    d[i + 1] = 2 * (b[i + 1] - b[i]) / tm.h[i] - d[i]
    d[i + 2] = 2 * (b[i + 2] - b[i + 1]) / tm.h[i + 1] - d[i + 1]
    bad = PhaseTiming(tm.u, b, d)
    assert np.min(bad.b_form(np.linspace(tm.u[i], tm.u[i + 1], 101)[1:-1])[0]) < 0
    ratio, _ = measure(path, bad, lim, pc)
    assert np.isinf(ratio[i])
