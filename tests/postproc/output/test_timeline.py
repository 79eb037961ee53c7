"""The timeline: spans back to back, rests, events, vectorised sampling."""

import numpy as np
import pytest

from jerkpost.planner.path import PiecewisePolyPath
from jerkpost.planner.plan import Plan
from jerkpost.postproc.output.timeline import EventItem, MoveItem, MoveSpan, RestItem, RestSpan, build_timeline
from tests.helpers.synthetic_job import SepticTiming, _U


def _plan(p0, p1, T):
    path = PiecewisePolyPath([0.0, 1.0], np.array([[p0, np.subtract(p1, p0)]], dtype=float))
    return Plan(path, SepticTiming(T), "test")


@pytest.fixture
def tl():
    a = _plan([0, 0, 0], [2, 0, 0], 1.0)
    b = _plan([2, 0, 0], [2, 3, 0], 2.0)
    items = [
        MoveItem(a, [0.0, 0.5, 1.0], [10, 11], "feed"),
        RestItem(0.5, 12, ("dwell",)),
        EventItem(1.5, ("mode",)),
        MoveItem(b, [0.0, 1.0], [13], "rapid"),
        RestItem(0.0, 14, ("stop",)),
    ]
    return build_timeline(items)


def test_layout(tl):
    kinds = [type(s) for s in tl.spans]
    assert kinds == [MoveSpan, RestSpan, MoveSpan, RestSpan]
    assert [s.t0 for s in tl.spans] == [0.0, 1.0, 1.5, 3.5]
    assert tl.duration == 3.5
    np.testing.assert_array_equal(tl.spans[1].position, [2, 0, 0])
    assert tl.events == ((1.0, "dwell"), (1.5, "mode"), (3.5, "stop"))


def test_sample_any_order_with_derivatives_and_lines(tl):
    t = np.array([3.0, 0.25, 1.2, -1.0, 0.75, 9.0])
    s = tl.sample(t, derivatives=3, lines=True)
    u = _U(0.25)
    np.testing.assert_allclose(s.position[1], [2 * u, 0, 0], atol=1e-15)
    np.testing.assert_allclose(s.position[0], [2, 3 * _U(0.75), 0], atol=1e-15)
    np.testing.assert_allclose(s.position[2], [2, 0, 0])  # in the dwell
    np.testing.assert_allclose(s.position[3], [0, 0, 0])  # before the start: clipped
    np.testing.assert_allclose(s.position[5], [2, 3, 0])  # after the end: at rest
    np.testing.assert_allclose(s.velocity[1], [2 * _U.deriv(1)(0.25), 0, 0])
    np.testing.assert_allclose(s.jerk[0], [0, 3 * _U.deriv(3)(0.75) / 8, 0])
    assert np.all(s.velocity[[2, 3, 5]] == 0)
    assert s.line.tolist() == [13, 10, 12, 10, 11, 14]


def test_grid_count(tl):
    assert tl.n_samples(0.001) == 3501
    assert tl.n_samples(0.3) == 13  # 12 * 0.3 = 3.6 >= 3.5
