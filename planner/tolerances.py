"""Named numerical tolerances, in one place (units: mm, s).

Every check in the planner and the tests refers to these names, so the guarantees
in README's table and the code cannot drift apart.
"""

#: A returned plan holds every limit to this relative allowance, between nodes too.
LIMIT_RTOL = 1e-6

#: Relative slack in event functions so that the axis that just became the control
#: axis (sitting exactly on its bound) does not re-trigger at once
#: (docs/design/exact-engine.md, bookkeeping).
EVENT_RTOL = 1e-9

#: Knots closer than this (in u) are merged when a path is built.
KNOT_MERGE_TOL = 1e-14

#: An axis whose position varies by less than this along a path (mm) does not move:
#: it needs no limits and bounds nothing (:meth:`planner.path.PiecewisePolyPath.moving_axes`).
#: Far above the rounding noise of a fitted curve at any work offset (an XY program at
#: Z5.3 carries z-coefficients of about 1e-15 mm), far below a real move.
STILL_AXIS_TOL = 1e-9
