"""jerkpost.planner.limits: per-axis limits and path constraints are validated and named."""

import numpy as np
import pytest

from jerkpost.planner import AxisLimits, LimitError, PathConstraints


def test_scalars_broadcast_and_missing_is_unlimited():
    lim = AxisLimits(jerk=500)
    assert lim.jerk.tolist() == [500, 500, 500]
    assert np.all(np.isinf(lim.acceleration)) and lim.jerk_only
    assert not AxisLimits(jerk=1, velocity=[1, 2, 3]).jerk_only


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"jerk": [1, -5, 1]}, r"jerk\[Y\] = -5 must be > 0"),
        ({"jerk": [0, 1, 1]}, r"jerk\[X\] = 0 must be > 0"),
        ({"jerk": 1, "acceleration": [1, 1, np.nan]}, r"acceleration\[Z\] is not a number"),
        ({"jerk": [1, 1]}, "one value per axis"),
    ],
)
def test_bad_limits_name_quantity_axis_and_value(kwargs, match):
    with pytest.raises(LimitError, match=match):
        AxisLimits(**kwargs)


def test_require_jerk_names_the_axis():
    lim = AxisLimits(jerk=[1, np.inf, 1])
    lim.require_jerk([True, False, True])
    with pytest.raises(LimitError, match=r"jerk\[Y\] is needed"):
        lim.require_jerk([True, True, False])


def test_feed_at_block_boundaries():
    pc = PathConstraints(feed_breaks=[0, 0.5, 1], feed=[10, 20])
    assert pc.feed_at(0.25) == 10 and pc.feed_at(0.75) == 20
    assert pc.feed_at(0.5, "right") == 20 and pc.feed_at(0.5, "left") == 10
    assert np.all(np.isinf(PathConstraints().feed_at([0.1, 0.9])))


def test_feed_at_is_the_blocks_feed_with_repeated_feeds_and_zero_length_blocks():
    # feed_at searches a table with consecutive equal feeds merged: the same value as
    # the block-by-block search everywhere, boundaries and zero-length blocks included
    rng = np.random.default_rng(8)
    for _ in range(50):
        n = int(rng.integers(1, 40))
        feed = rng.choice([5.0, 10.0, 20.0], size=n, p=[0.6, 0.3, 0.1])
        inner = np.sort(rng.choice(np.linspace(0.0, 1.0, 11)[1:-1], size=n - 1))  # repeats: zero length
        breaks = np.concatenate([[0.0], inner, [1.0]])
        pc = PathConstraints(feed_breaks=breaks, feed=feed)
        u = np.concatenate([breaks, rng.uniform(-0.1, 1.1, 200)])
        for side in ("left", "right"):
            idx = np.clip(np.searchsorted(breaks, u, side=side) - 1, 0, n - 1)
            np.testing.assert_array_equal(pc.feed_at(u, side), feed[idx])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"feed_breaks": [0, 1], "feed": [0]}, r"feed\[0\] = 0 mm/s must be > 0"),
        ({"feed_breaks": [0, 0.2, 0.5, 1], "feed": [5, np.nan, -1]}, r"feed\[1\] = nan mm/s must be > 0"),
        ({"feed_breaks": [0, 0.2, 0.5, 1], "feed": [5, 2, -1]}, r"feed\[2\] = -1 mm/s must be > 0"),
        ({"feed_breaks": [0, 1]}, "go together"),
        ({"feed_breaks": [0, 0.5, 1], "feed": [1]}, "one more value"),
        ({"chord_error": 0.001}, "go together"),
        ({"chord_error": -1, "period": 0.001}, "must be > 0"),
    ],
)
def test_bad_path_constraints(kwargs, match):
    with pytest.raises(LimitError, match=match):
        PathConstraints(**kwargs)


def test_path_caps_lower_each_moving_axis_by_the_root_of_their_count():
    lim = AxisLimits(jerk=[500, 400, 300], acceleration=[100, 100, 20])
    capped = lim.within_path_caps([True, True, False], acceleration=120, jerk=None)
    np.testing.assert_allclose(capped.acceleration, [120 / np.sqrt(2), 120 / np.sqrt(2), 20])
    np.testing.assert_array_equal(capped.jerk, lim.jerk)
    one = lim.within_path_caps([False, False, True], acceleration=120, jerk=250)
    np.testing.assert_allclose(one.jerk, [250, 250, 250])
    np.testing.assert_allclose(one.acceleration, [100, 100, 20])
    assert lim.within_path_caps([True] * 3) is lim
    with pytest.raises(LimitError, match="path jerk"):
        lim.within_path_caps([True] * 3, jerk=-1)
