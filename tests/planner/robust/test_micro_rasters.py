"""Dense micro-segment programs (tests/helpers/rasters.py): 3-D rasters of 0.01-0.5 mm
steps with 90 and 180 degree turns, planned end to end.  Every segment holds every
limit densely, plans above its certified lower bound, and comes within 1.01 x of the
SLP on the same grid (benchmarks/slp_oracle, an independent optimum of the rows on a
given grid; the direct-transcription reference is too slow for these)."""

import sys

import numpy as np
import pytest

from jerkpost.planner import AxisLimits
from jerkpost.planner.robust import engine
from jerkpost.planner.robust.phase_timing import PhaseTiming
from jerkpost.postproc.api import retime

from tests.helpers.plans import assert_holds
from tests.helpers.rasters import raster_gcode
from tests.helpers.repo import BENCHMARKS

LIMITS = AxisLimits(jerk=[5e4, 5e4, 2e4], acceleration=[3000, 3000, 1500], velocity=[200, 200, 100])

PROGRAMS = {
    "0.1 mm steps": dict(rows=3, row_length=4.0, step=0.1),
    "0.02 mm steps": dict(rows=2, row_length=1.0, step=0.02, pitch=0.2, depth=0.05),
    "0.5 mm steps": dict(rows=4, row_length=10.0, step=0.5, pitch=1.0),
}


@pytest.fixture(scope="module", params=list(PROGRAMS))
def job(request):
    return retime(raster_gcode(**PROGRAMS[request.param]), LIMITS, name=request.param)


def _feed_segments(job):
    return [(seg, plan) for seg, plan in zip(job.segments, job.plans) if plan is not None and seg.kind == "feed"]


@pytest.mark.slow
def test_every_segment_holds_every_limit_and_its_bound(job):
    segs = _feed_segments(job)
    assert segs
    for seg, plan in segs:
        pc = seg.constraints(None, None)
        assert_holds(plan, LIMITS, pc, n=20_001)
        assert plan.lower_bound is not None and plan.lower_bound <= plan.duration


@pytest.mark.slow
def test_within_one_percent_of_the_slp_on_the_same_grid(job, monkeypatch):
    """On a coarser grid than the default (the SLP's LPs grow too slow beyond about
    1,500 intervals), the interior point's plan against the SLP's on that grid."""
    sys.path.insert(0, str(BENCHMARKS / "slp_oracle"))
    from windowing import solve_windows

    monkeypatch.setattr(engine, "HMAX", 1.0 / 300.0)
    monkeypatch.setattr(engine, "SPAN_PARTS", 1)
    monkeypatch.setattr(engine, "REFINE_ROUNDS", 0)
    checked = 0
    for seg, _ in _feed_segments(job):
        pc = seg.constraints(None, None)
        plan = engine.plan_robust(seg.path, LIMITS, pc)
        if plan.notes[0].startswith("closed-form"):
            continue
        grid = plan.timing.u
        b, d, _ = solve_windows(seg.path, LIMITS, pc, grid, np.ones(grid.size - 1), engine.PLAN_MARGIN)
        T_slp = PhaseTiming(grid, b, d).duration
        if not np.isfinite(T_slp):
            continue  # the oracle has no finite plan on this grid (measured: one segment)
        assert plan.duration <= 1.01 * T_slp, (plan.duration, T_slp, grid.size)
        checked += 1
    assert checked
