"""The self-check (postproc/verify/self_check.py): the same estimates as ``jerkpost
verify`` in bounded chunks, a motion that holds its limits passes with margin, a jump of
0.1 mm in one period fails by orders of magnitude, the allowance is where it says."""

import numpy as np
import pytest

from jerkpost.planner import finite_differences as fd
from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.tolerances import LIMIT_RTOL, PEAK_TIE_RTOL
from jerkpost.postproc.verify.check import ORDER, Stream, verify_stream
from jerkpost.postproc.verify.self_check import (
    SELF_CHECK_ALLOWANCE, ClockCheck, SelfCheckFailure, check_plan, gate, position_extent,
)
from tests.helpers.jerk_profiles import (
    LINE_A, LINE_DIRECTION, LINE_J, LINE_PERIOD, LINE_START, LINE_V, line_scurve_samples,
)
from tests.helpers.synthetic_job import _U, line_job

T = LINE_PERIOD
DIRECTION, START = LINE_DIRECTION, LINE_START
J, A, V = LINE_J, LINE_A, LINE_V


def _scurve(extra=0.3):
    t, pos, _ = line_scurve_samples(extra)
    return t, pos


def _limits(scale=1.0):
    """Axis limits at which the S-curve's true axis peaks are ``scale`` x the limit."""
    return AxisLimits(jerk=DIRECTION * J / scale, acceleration=DIRECTION * A / scale, velocity=DIRECTION * V / scale)


def _check(pos, limits, chunk=65536, runs=None, t0=0.0, extent=None):
    c = ClockCheck(limits, T, np.abs(pos).max(axis=0) if extent is None else extent)
    for run in (runs or [pos]):
        c.begin(t0)
        for k in range(0, run.shape[0], chunk):
            c.add(run[k : k + chunk])
        c.end()
    return c.result()


@pytest.mark.parametrize("chunk, extent", [(1, None), (2, None), (7, None), (1000, None), (65536, None),
                                           (3, 1e9), (1000, 1e9), (65536, 1e9)])
def test_chunked_estimates_are_verify_estimates(chunk, extent):
    """Float64 samples (the shortest windows, by differences) and, as if coordinates
    reached 1e9 mm, longer windows (eq. 1 by its weights)."""
    t, pos = _scurve()
    lim = _limits()
    got = _check(pos, lim, chunk, extent=None if extent is None else np.full(3, extent))
    big = np.abs(pos).max(axis=0) if extent is None else np.full(3, extent)
    ref = verify_stream(Stream("s", t, pos, (0, 1, 2), tuple(big * 2.0**-52), 0.0), lim, SELF_CHECK_ALLOWANCE)
    assert (extent is None) == all(e.window == fd.SHORTEST[ORDER[e.quantity]] for e in got.extremes)
    assert got.samples == t.size and got.runs == 1
    for a, b in zip(got.extremes, ref.extremes):
        assert (a.axis, a.quantity, a.window) == (b.axis, b.quantity, b.window)
        # equal to rounding (the noise bound: each chunk is differenced from its own level)
        assert a.value == pytest.approx(b.value, rel=1e-12, abs=2 * a.noise)
        # a plateau (cruise, constant acceleration or jerk) has many maxima to rounding:
        # the sample given is the first that reaches the peak to PEAK_TIE_RTOL
        k = "XYZ".index(a.axis)
        est = np.abs(fd.estimate(pos[:, k], T, ORDER[a.quantity], a.window, ends="rest"))
        tie = 2 * a.noise + PEAK_TIE_RTOL * b.value
        assert est[a.sample] == pytest.approx(b.value, rel=1e-12, abs=tie)
        assert np.all(est[: a.sample] < b.value - tie + 4 * a.noise)
        assert a.time == pytest.approx(a.sample * T)


def test_motion_at_its_limits_passes_with_margin():
    _, pos = _scurve()
    res = _check(pos, _limits())
    assert res.ok
    worst = res.worst()
    # the estimates are means of the true derivative: never above it (plus rounding)
    assert worst.ratio <= 1 + LIMIT_RTOL
    assert {e.window for e in res.extremes} <= {1, 2}  # float64 samples: the shortest windows


@pytest.mark.parametrize("scale, ok", [(1.0 + 0.5 * SELF_CHECK_ALLOWANCE, True), (1.0 + 2 * SELF_CHECK_ALLOWANCE, False)])
def test_the_allowance_decides(scale, ok):
    _, pos = _scurve()
    res = _check(pos, _limits(scale))
    assert res.ok is ok
    # each quantity peaks at its limit x scale (the S-curve reaches every limit)
    for q in ("velocity", "acceleration", "jerk"):
        assert max(e.ratio for e in res.extremes if e.quantity == q) == pytest.approx(scale, rel=2e-4)


@pytest.mark.parametrize("size", [0.1, 1e-3])
def test_a_jump_in_one_period_fails_by_orders_of_magnitude(size):
    _, pos = _scurve()
    pos = pos.copy()
    i = pos.shape[0] // 3
    pos[i:, 0] += size  # X steps by `size` mm between two samples
    res = _check(pos, _limits(), chunk=4096)
    assert not res.ok
    x = {e.quantity: e for e in res.extremes if e.axis == "X"}
    # a step e adds e / T, ~e / T^2, ~e / T^3 (at most the kernel's weights)
    assert x["velocity"].value >= 0.49 * size / T
    assert x["jerk"].ratio > 100 * (size / 1e-3)
    assert abs(x["jerk"].sample - i) <= 2
    assert res.worst().axis == "X"


def test_a_position_that_is_not_finite_fails():
    _, pos = _scurve()
    pos = pos.copy()
    pos[500, 1] = np.nan
    res = _check(pos, _limits())
    assert not res.ok and res.worst().axis == "Y" and not np.isfinite(res.worst().ratio)


def test_runs_are_each_from_rest_and_never_differenced_across():
    _, pos = _scurve()
    back = pos[::-1] + np.array([5.0, 0.0, 0.0])  # starts 5 mm away from where the first ended
    res = _check(np.concatenate([pos, back]), _limits(), chunk=333, runs=[pos, back], t0=2.0)
    assert res.ok and res.runs == 2 and res.samples == 2 * pos.shape[0]
    # taken as one run, the 5 mm step between them is a fault
    assert not _check(np.concatenate([pos, back]), _limits(), chunk=333).ok


def test_short_runs():
    lim = _limits()
    for n in (1, 2, 3, 5):
        res = _check(np.tile(START, (n, 1)), lim, chunk=1)
        assert res.ok and res.samples == n
        assert all(e.value == 0 for e in res.extremes)


def test_a_job_is_checked_and_located_and_a_bad_one_refused():
    job = line_job(["G21 G90"], [[1, 2, 3], [31, 42, 3]], 0.8, [200.0], jerk=1e5)
    res = check_plan(job, T)
    t = np.arange(0, res.samples) * T
    pos = job.timeline.sample(t).position
    assert np.all(position_extent(job) >= np.abs(pos).max(axis=0))
    # the septic law on a straight line: peak jerk |u'''| max x L / T^3, exactly known
    tau = np.linspace(0, 1, 200001)
    L = np.hypot(30, 40)
    peak_j = np.abs(_U.deriv(3)(tau)).max() * L / 0.8**3
    jx = res.peak("X", "jerk")
    assert jx.value <= peak_j * 0.6 * (1 + 1e-9) and jx.value == pytest.approx(peak_j * 0.6, rel=1e-3)
    assert gate(res, job).peak("X", "jerk").line == 2  # the G1 block
    tight = line_job(["G21 G90"], [[1, 2, 3], [31, 42, 3]], 0.8, [200.0], jerk=0.9 * peak_j * 0.6)
    with pytest.raises(SelfCheckFailure, match=r"^t\.ngc:2: the plan breaks the [XY] jerk limit: .* nothing was written$"):
        gate(check_plan(tight, T), tight)
