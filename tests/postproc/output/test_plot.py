"""The plot: a PNG comes out, for a short job and a job of many segments."""

import io

import numpy as np
import pytest

from jerkpost.postproc.output.plot import BINS, collect, write_plot
from tests.helpers.synthetic_job import _U, line_job

pytest.importorskip("matplotlib")


def test_png_for_a_short_job():
    job = line_job(["G21"], [[0, 0, 0], [3, 0, 0], [3, 4, 1]], 0.8, [20.0, 10.0], dwell=0.2)
    buf = io.BytesIO()
    write_plot(job, buf)
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    d = collect(job)
    assert d["few"] and d["speed"].hi.shape == (BINS, 1)
    # the envelope holds the true peak speed of the septic law: 35/16 * L / T
    L = 3 + np.sqrt(17)
    assert np.nanmax(d["speed"].hi) == pytest.approx(35 / 16 * L / 0.8, rel=1e-3)


def test_envelope_keeps_extremes_when_decimating():
    job = line_job(["G21"], [[0, 0, 0], [3, 0, 0]], 600.0, [20.0])  # 600 s at 1 ms: decimated
    d = collect(job)
    assert not d["few"]
    J = d["jerk"]
    # jerk_x = L u3(tau) / T^3 with L = 3, u3 the third derivative of the septic law,
    # whose largest value is found on a fine grid
    peak = np.max(_U.deriv(3)(np.linspace(0, 1, 200001)))
    assert np.nanmax(J.hi[:, 0]) == pytest.approx(3 * peak / 600.0**3, rel=1e-3)
    assert d["path"].shape[0] <= 20_001
