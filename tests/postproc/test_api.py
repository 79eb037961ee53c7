"""The library call ``jerkpost.retime``."""

import numpy as np

from jerkpost import AxisLimits, retime

XY_AT_Z53 = """G21 G90 G17
G92 X0 Y0 Z5.3
G1 X10 Y0 F600
G2 X20 Y10 I0 J10
G1 X20 Y20
G3 X10 Y30 I-10 J0
M2
"""


def test_xy_program_at_a_z_offset_needs_no_z_limit():
    """Regression: an XY program at Z5.3 (set with G92), given jerk limits for X and Y
    only, was refused with "jerk[Z] is needed: the path moves axis Z" (the robust
    engine counted rounding noise in the fitted z as motion); at Z0 it planned."""
    limits = AxisLimits(jerk=[500.0, 500.0, np.inf])
    at_offset = retime(XY_AT_Z53, limits)
    at_zero = retime(XY_AT_Z53.replace("Z5.3", "Z0"), limits)
    assert at_offset.duration == at_zero.duration > 0


def test_segments_come_out_as_they_are_fitted(monkeypatch):
    """iter_segments gives a segment out before the next feed stretch is fitted (what
    lets the workers plan while the main process fits), and the same items as
    build_segments."""
    from jerkpost.postproc.api import read_program_input
    from jerkpost.postproc.geometry import toolpath

    text = "G21 G90\nG0 X0 Y0\nG1 X10 Y2 F600\nG1 X20 Y0\nG4 P1\nG4 P2\nG0 X30\nG1 X40 Y3 F600\nG1 X50 Y0\nM2\n"
    prog = read_program_input(text)
    fitted = []
    real = toolpath._feed_segments
    monkeypatch.setattr(toolpath, "_feed_segments", lambda run, tol: fitted.append(run) or real(run, tol))
    items = toolpath.iter_segments(prog)
    first_feed = next(i for i in items if getattr(i, "kind", "") == "feed")
    assert len(fitted) == 1 and first_feed.blocks == fitted[0]
    rest = list(items)
    assert len(fitted) == 2
    # the two dwells are one pause, given out whole (M2 is the other)
    pauses = [i for i in rest if isinstance(i, toolpath.Pause)]
    assert [p.dwell for p in pauses] == [3.0, 0.0]
    kinds = [getattr(i, "kind", "pause") for i in toolpath.build_segments(prog)]
    assert kinds == ["feed", "pause", "rapid", "feed", "pause"]  # G0 X0 Y0 from the origin: no move


class _Queued:
    """A stand-in for a pool's Future: cancel() succeeds only while it is queued."""

    def __init__(self, queued):
        self.queued = queued

    def cancel(self):
        return self.queued


def test_planning_takes_back_the_last_queued_segment_first():
    from jerkpost.postproc.api import _Planning

    planning = _Planning(jobs=2)
    planning.tasks = list(range(6))
    # 0 and 1 run in the workers, 2 and 4 are queued, 3 is running, 5 was never sent
    planning.futures = {0: _Queued(False), 1: _Queued(False), 2: _Queued(True), 3: _Queued(False),
                        4: _Queued(True)}
    done = {}
    order = []
    while (j := planning._take_back(0, done)) is not None:
        order.append(j)
        done[j] = "planned here"
    assert order == [5, 4, 2]
