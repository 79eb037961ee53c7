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
