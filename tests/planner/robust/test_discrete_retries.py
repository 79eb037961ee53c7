"""The discrete pass's rows, retries and re-solves: the jerk rows never admit a c past
the bound, stalls and dips lower the ceiling only around them, a re-run resumes where
its inputs changed, the dense check reuses unchanged intervals, and segments planned
by worker processes give the same job."""

import math

import numpy as np
import pytest

import jerkpost.planner.robust.discrete as discrete
import jerkpost.planner.robust.discrete_pass as discrete_pass
import jerkpost.planner.robust.engine as robust
from jerkpost.planner import AxisLimits, PathConstraints, PiecewisePolyPath
from jerkpost.planner.robust.discrete import _node_arrays, local_ceiling, smooth_ceiling, solve_discrete
from jerkpost.planner.robust.discrete_pass import _interval, greedy_pass
from jerkpost.planner.robust.grid import build_grid
from jerkpost.planner.robust.phase_timing import PhaseTiming
from jerkpost.planner.robust.engine import measure, plan_robust

from tests.helpers.plans import assert_holds, random_case


def _rows(path, lim, pc):
    grid = build_grid(np.unique(np.concatenate([path.breaks, pc.feed_breaks])), 1 / 240, 1e-3, 1e-3)
    h, ra, rb, rm, J, A, cap, capmid, b1, bN = _node_arrays(path, lim, pc, grid, np.ones(grid.size - 1), 2e-4)
    R = np.concatenate(ra + rb + rm, axis=1)
    return grid, h, R, J, A, cap, capmid, (ra, rb, b1, bN)


def _jerk_at(R, i, h, b, d, c, where):
    """Exact |axis jerk| at the end (where=1) or middle (where=0.5) of interval i."""
    w = where * h
    bw = b + d * w + 0.5 * c * w * w
    dw = d + c * w
    base = 9 if where == 1 else 18
    r1, r2, r3 = R[i, base:base + 3], R[i, base + 3:base + 6], R[i, base + 6:base + 9]
    return np.abs(math.sqrt(max(bw, 0.0)) * (r3 * bw + 1.5 * r2 * dw + 0.5 * r1 * c))


def test_jerk_rows_never_admit_a_c_beyond_the_bound():
    """At random states, also steeply falling ones (where b at the interval's end is
    not positive at the first linearisation point, which earlier rows
    took as half of sqrt(b_i) and then admitted up to 1.9 x the jerk bound), every c
    of the interval the rows return keeps the exact jerk at the interval's middle and
    end within the bound."""
    path, lim, pc = random_case(3)
    grid, h, R, J, A, cap, capmid, _ = _rows(path, lim, pc)
    hl, Rl, Jl, Al, capl, cml = h.tolist(), R.tolist(), J.ravel().tolist(), A.ravel().tolist(), \
        np.where(np.isfinite(cap), cap, 1e200).tolist(), np.minimum(capmid, 1e200).tolist()
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(4000):
        i = int(rng.integers(1, h.size - 2))
        b = float(cap[i] * rng.uniform(0.01, 1.0))
        d = float(rng.choice([-1, 1]) * rng.uniform(0, 3) * b / h[i] * rng.uniform(0, 1) ** 3)
        cprev = float(rng.normal(0, 1) * abs(d) / h[i])
        lo, hi, _ = _interval(i, b, d, cprev, hl, Rl, Jl, Al, capl, cml)
        if lo > hi:
            continue
        checked += 1
        for c in (lo, 0.5 * (lo + hi), hi):
            for where in (0.5, 1.0):
                assert np.all(_jerk_at(R, i, h[i], b, d, c, where) <= J[i] * (1 + 1e-9))
    assert checked > 1000


def test_local_ceiling_lowers_only_around_its_stretch():
    path, lim, pc = random_case(3)
    grid, h, R, J, A, cap, capmid, (ra, rb, b1, bN) = _rows(path, lim, pc)
    ceiling = smooth_ceiling(h, ra, rb, J, A, cap, b1, bN)
    level = np.full(grid.size, np.inf)
    level[200:211] = 0.6
    local = local_ceiling(h, ra, rb, J, A, ceiling, level)
    inner = slice(1, -1)
    # exactly the lowered ceiling on the stretch, never below the uniformly lowered one
    np.testing.assert_allclose(local[200:211], 0.6 * ceiling[200:211], rtol=1e-9)
    assert np.all(local[inner] >= 0.6 * ceiling[inner] * (1 - 1e-9))
    # far from the stretch it is above the full ceiling: it no longer binds there
    assert np.min(local[[10, grid.size - 10]] / ceiling[[10, grid.size - 10]]) > 1.0


def test_a_stalled_pass_is_retried_with_the_ceiling_lowered_around_the_stall(monkeypatch):
    """With a stall limit small enough that the plain pass stalls on the pinch case
    (and only the fine bisection width), the retry lowers the ceiling only on stretches (no whole-path ceiling), says so,
    and the plan holds every limit."""
    path, lim, pc = random_case(3)
    grid = build_grid(np.unique(np.concatenate([path.breaks, pc.feed_breaks])), 1 / 240, 1e-3, 1e-3)
    monkeypatch.setattr(discrete_pass, "STALL_STEPS", 400)
    # only the fine bisection (the coarser plain pass would get through here)
    monkeypatch.setattr(discrete, "RETRY_BISECT_TOL", (1.0 / 64,))
    stalls = []

    def counting(*a, **kw):
        try:
            return greedy_pass(*a, **kw)
        except discrete_pass.Blocked:
            stalls.append(1)
            raise

    monkeypatch.setattr(discrete, "greedy_pass", counting)
    b, d, info = solve_discrete(path, lim, pc, grid, np.ones(grid.size - 1), 2e-4)
    assert stalls
    assert info["ceiling"] is None
    assert info["stretches"] and all(0 < x < 1 for _, _, x in info["stretches"])
    # the stretches cover part of the path, not all of it
    assert sum(u1 - u0 for u0, u1, _ in info["stretches"]) < 0.9
    plan = plan_robust(path, lim, pc, method="discrete")
    assert "stretches where the backtracking stalled or over-braked" in plan.notes[0]
    assert_holds(plan, lim, pc, n=20_001)


def test_dips_are_retried_and_the_shorter_plan_kept(monkeypatch):
    """The pinch case's plain pass over-brakes into deep dips (measured 1.659 s
    against the SLP's 0.988 s); the retry with the ceiling lowered around the dips
    is kept because it is shorter (measured 1.034 s).  Without the dip retry (DIP =
    0) the plan is the plain pass's."""
    path, lim, pc = random_case(3)
    with_dips = plan_robust(path, lim, pc, method="discrete")
    monkeypatch.setattr(discrete, "DIP", 0.0)
    plain = plan_robust(path, lim, pc, method="discrete")
    assert with_dips.duration < plain.duration
    assert_holds(with_dips, lim, pc, n=20_001)


def test_resumed_pass_keeps_the_nodes_before_the_resume_point():
    """greedy_pass(resume=(state, i0)) keeps nodes < i0 bit for bit and plans the
    rest with every interval inside its admissible range."""
    path, lim, pc = random_case(17)
    grid, h, R, J, A, cap, capmid, (ra, rb, b1, bN) = _rows(path, lim, pc)
    args = (h.tolist(), R.tolist(), J.ravel().tolist(), A.ravel().tolist(),
            np.where(np.isfinite(cap), cap, 1e200).tolist(), np.minimum(capmid, 1e200).tolist())
    out = {}
    b, d, _, _ = greedy_pass(*args, b1, state_out=out)
    i0 = h.size // 2
    b2, d2, _, _ = greedy_pass(*args, b1, resume=(out["state"], i0))
    assert b2[:i0 + 1] == b[:i0 + 1] and d2[:i0 + 1] == d[:i0 + 1]
    hl, Rl, Jl, Al, capl, cml = args
    for i in range(i0, h.size - 2):
        c = (d2[i + 1] - d2[i]) / h[i]
        lo, hi, _ = _interval(i, b2[i], d2[i], (d2[i] - d2[i - 1]) / h[i - 1], hl, Rl, Jl, Al, capl, cml)
        assert lo - 1e-9 * abs(lo) <= c <= hi + 1e-9 * abs(hi)


def test_dense_check_reuses_exactly_the_unchanged_intervals(monkeypatch):
    """measure(previous=...) gives the figures a fresh check gives, and re-checks only
    the intervals whose nodes changed (plus the start and end pieces)."""
    path, lim, pc = random_case(17)
    plan = plan_robust(path, lim, pc, method="discrete")
    t1 = plan.timing
    first = measure(path, t1, lim, pc)
    b, d = t1.b.copy(), t1.d.copy()
    b[100:103] *= 0.97
    d[100:103] *= 0.97
    t2 = PhaseTiming(t1.u, b, d)
    counted = []
    orig = robust._measure_chunk
    monkeypatch.setattr(robust, "_measure_chunk", lambda *a: counted.append(len(a[-1])) or orig(*a))
    reused = measure(path, t2, lim, pc, (t1,) + first)
    assert sum(counted) == 4 + 2  # intervals 99..102 and the two end pieces
    counted.clear()
    fresh = measure(path, t2, lim, pc)
    np.testing.assert_array_equal(reused[0], fresh[0])
    np.testing.assert_array_equal(reused[1], fresh[1])


def test_segments_planned_in_worker_processes_give_the_same_job(monkeypatch, tmp_path):
    """retime(jobs=2) (every segment sent to the pool here) gives plans of exactly the
    same durations and byte-identical G-code and stream as jobs=1; the CLI's --jobs on
    one input too."""
    import jerkpost.postproc.api as api
    from click.testing import CliRunner
    from jerkpost.postproc.cli import main

    src = "fixtures/golden/rapids_dwells.ngc"
    lim = AxisLimits(jerk=[2000, 2000, 2000], acceleration=[500, 500, 500], velocity=[100, 100, 50])
    one = api.retime(open(src).read(), lim)
    monkeypatch.setattr(api, "POOL_MIN_PIECES", 1)
    two = api.retime(open(src).read(), lim, jobs=2)
    d1 = [p.duration for p in one.plans if p is not None]
    d2 = [p.duration for p in two.plans if p is not None]
    assert len(d1) > 2 and d1 == d2
    outs = []
    for jobs in ("1", "2"):
        for suffix in (".ngc", ".csv"):
            out = tmp_path / f"j{jobs}{suffix}"
            r = CliRunner().invoke(main, [src, "-o", str(out), "--jx", "2000", "--jy", "2000", "--jz", "2000",
                                          "--jobs", jobs, "-q"], catch_exceptions=False)
            assert r.exit_code == 0, r.output
            outs.append(out.read_bytes())
    assert outs[0] == outs[2] and outs[1] == outs[3]


def test_jobs_must_be_a_positive_integer():
    import jerkpost.postproc.api as api

    with pytest.raises(ValueError, match="jobs"):
        api.retime("G0 X1\n", AxisLimits(jerk=[1, 1, 1]), jobs=0)


#: the reference optimum of the paper example with V, A and F (README "Reference
#: optimum", benchmarks/reference_optimum.py, 2026-12-13): 5.0255552 +- 5.7e-06 s
T_REF_PAPER_VAF = 5.0255552


def test_paper_example_with_v_a_f_near_the_reference():
    """The start and end pieces are sized from the first jerk phase.  Where the
    acceleration limit binds, that phase ends long before the parametric
    acceleration peaks; sizing from the peak made both pieces about 40 x too long
    (constant parametric jerk at 57 % and 38 % of the limit for about 0.5 s each):
    5.3132 s, 1.0572 x the reference, for both methods.  Now within 0.1 %."""
    path = PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])
    lim = AxisLimits(jerk=[1, 1, np.inf], acceleration=[0.25, 0.25, np.inf], velocity=[0.45, 0.45, np.inf])
    pc = PathConstraints(feed_breaks=[0, 1], feed=[0.55])
    for method in ("discrete", "slp"):
        plan = plan_robust(path, lim, pc, method=method)
        assert_holds(plan, lim, pc)
        assert T_REF_PAPER_VAF * (1 - 1e-5) <= plan.duration <= T_REF_PAPER_VAF * 1.001, method


def test_grid_grades_towards_a_tiny_knot_span():
    """A knot span 10^-6 long (the fitted rounding of a corner; CAMotics' buildbotics
    has one at u = 0.565 of its first segment, 3500 x shorter than its neighbours,
    where the discrete pass could not get through at any ceiling) sits in a geometric
    ladder: no interior interval is more than NEIGHBOUR_TRIGGER x a neighbour, and
    every mandatory node and the whole-span split stay."""
    from jerkpost.planner.robust.grid import NEIGHBOUR_TRIGGER

    mandatory = np.unique(np.concatenate([[0.0, 0.25, 0.5, 0.5 + 1e-6, 0.75, 1.0],
                                          0.5 + np.arange(1, 4) * 0.25e-6]))
    g = build_grid(mandatory, 1 / 240, 1e-3, 1e-3, grade_neighbours=True)
    h = np.diff(g)
    inner = h[1:-1]
    assert np.all(inner[1:] <= NEIGHBOUR_TRIGGER * inner[:-1] * (1 + 1e-9))
    assert np.all(inner[:-1] <= NEIGHBOUR_TRIGGER * inner[1:] * (1 + 1e-9))
    assert np.all(np.isin(mandatory, g))
    for x in 0.5 + np.arange(4) * 0.25e-6:
        assert np.min(np.abs(g - x)) < 1e-15
    # the start and end pieces are whole, and no interval is degenerate
    assert h[0] == pytest.approx(1e-3) and h[-1] == pytest.approx(1e-3)
    assert np.min(h) > 1e-12
    # without the grading the jump stays
    plain = np.diff(build_grid(mandatory, 1 / 240, 1e-3, 1e-3))
    assert np.max(plain[1:-1][1:] / plain[1:-1][:-1]) > 1000


def test_equal_feed_blocks_add_no_grid_nodes():
    """A run of micro-blocks at one feed (the 10,000-segment circle of LinuxCNC's
    tests) does not put a grid node at every block (there, that made 10,235
    intervals and a 45 s plan): 1000 and 100 equal-feed blocks give the discrete pass
    the same grid (each knot span split in SPAN_SPLIT), smaller than 1000 intervals;
    a single block leaves the spans whole.  A boundary where the feed changes is
    still a node."""
    from jerkpost.planner.robust.engine import SPAN_SPLIT, _mandatory

    path = PiecewisePolyPath.polynomial([[0, 0], [10, 0], [0, 3]])
    lim = AxisLimits(jerk=[1e4, 1e4, 1e4], acceleration=[1e3, 1e3, 1e3], velocity=[300, 300, 300])
    many = PathConstraints(feed_breaks=np.linspace(0, 1, 1001), feed=np.full(1000, 50.0))
    some = PathConstraints(feed_breaks=np.linspace(0, 1, 101), feed=np.full(100, 50.0))
    one = PathConstraints(feed_breaks=[0, 1], feed=[50.0])
    np.testing.assert_array_equal(many.feed_changes, [0.0, 1.0])
    p1, p2 = plan_robust(path, lim, many, method="discrete"), plan_robust(path, lim, some, method="discrete")
    assert p1.timing.n == p2.timing.n < 1000 and p1.duration == p2.duration
    assert _mandatory(path, many, "discrete").size == path.n_pieces * SPAN_SPLIT + 1
    np.testing.assert_array_equal(_mandatory(path, one, "discrete"), path.breaks)
    assert _mandatory(path, many, "slp").size == 1001
    two = PathConstraints(feed_breaks=[0, 0.25, 0.5, 1], feed=[50.0, 50.0, 20.0])
    np.testing.assert_array_equal(two.feed_changes, [0.0, 0.5, 1.0])
    assert 0.5 in plan_robust(path, lim, two, method="discrete").timing.u


def test_auto_polishes_on_the_discrete_grid_when_blocks_are_many(monkeypatch):
    """With 1000 equal-feed blocks the SLP's own grid (every block boundary a node)
    is over POLISH_MAX_INTERVALS, so "auto" runs the SLP on the discrete pass's grid
    instead (on LinuxCNC's short-segment program that took the plan from 3.437 s to
    1.418 s), and keeps the shorter verified plan."""
    import jerkpost.planner.robust.engine as rb

    path = PiecewisePolyPath.polynomial([[0, 0], [10, 0], [0, 3]])
    lim = AxisLimits(jerk=[1e4, 1e4, 1e4], acceleration=[1e3, 1e3, 1e3], velocity=[300, 300, 300])
    many = PathConstraints(feed_breaks=np.linspace(0, 1, 1001), feed=np.full(1000, 50.0))
    assert rb._slp_intervals(path, lim, many) > rb.POLISH_MAX_INTERVALS
    grids = []
    orig = rb.solve_windows
    monkeypatch.setattr(rb, "solve_windows", lambda *a, **kw: grids.append(a[3].size - 1) or orig(*a, **kw))
    auto = plan_robust(path, lim, many)
    fast = plan_robust(path, lim, many, method="discrete")
    assert grids and grids[0] <= rb.POLISH_MAX_INTERVALS
    assert auto.duration <= fast.duration
    assert_holds(auto, lim, many)
