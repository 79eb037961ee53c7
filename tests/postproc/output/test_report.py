"""The report and the summary line tell what the self-check of the written motion found
(not the planner's bookkeeping), on hand-built jobs with a known timing law."""

import numpy as np
import pytest

from jerkpost.postproc.output.report import build_report, summary
from jerkpost.postproc.verify import self_check
from tests.helpers.synthetic_job import _U, line_job

T = 0.8
L = 50.0  # the line (1, 2, 3) -> (31, 42, 3): 30, 40, 0


@pytest.fixture
def job():
    return line_job(["G21 G90"], [[1, 2, 3], [31, 42, 3]], T, [200.0], jerk=1e5)


def test_axes_are_the_checks_figures(job):
    check = self_check.gate(self_check.check_plan(job, 0.001), job)
    rep = build_report(job, check)
    assert rep["self_check"] == {"output": "plan", "period_s": 0.001, "samples": check.samples, "allowance": 0.001}
    for e in check.extremes:
        entry = rep["axes"][e.axis]
        assert entry[f"max_{e.quantity}"] == pytest.approx(e.value, rel=1e-11)
        assert entry[f"{e.quantity}_at_s"] == pytest.approx(e.time)
        assert entry[f"{e.quantity}_line"] == e.line
        if e.limit is None:
            assert entry[f"{e.quantity}_limit"] is None and entry[f"{e.quantity}_ratio"] is None
    # the septic law's peak velocity is 2.1875 L / T; at 1 kHz the mean over 2 ms
    assert rep["axes"]["X"]["max_velocity"] == pytest.approx(2.1875 * 30 / T, rel=1e-4)
    assert rep["axes"]["Z"]["max_velocity"] == 0
    assert rep["axes"]["X"]["velocity_line"] == 2


def test_summary_shows_every_quantity_from_the_check(job):
    check = self_check.locate(self_check.check_plan(job, 0.001, "stream"), job)
    text = summary(build_report(job, check))
    peak_j = np.abs(_U.deriv(3)(np.linspace(0, 1, 100001))).max() / T**3
    jx = check.peak("X", "jerk").ratio
    assert jx == pytest.approx(peak_j * 30 / 1e5, rel=1e-3)
    line = text.splitlines()[-1]
    assert line.startswith("  peak / limit of the stream sampled every 1 ms: jerk ")
    assert f"X {100 * jx:.1f}%" in line and f"Y {100 * check.peak('Y', 'jerk').ratio:.1f}%" in line
    assert "Z" not in line  # Z does not move, and has no other limit
    assert "acceleration" not in line and "velocity" not in line  # no such limits


def test_the_library_report_checks_the_stream(job):
    rep = job.report
    assert rep["self_check"]["output"] == "stream" and rep["self_check"]["period_s"] == job.options.period
    assert rep["axes"]["Y"]["jerk_ratio"] == pytest.approx(
        self_check.check_plan(job, job.options.period).peak("Y", "jerk").ratio, rel=1e-11)
