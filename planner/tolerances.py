"""Named numerical tolerances, in one place (units: mm, s).

Every check in the planner and the tests refers to these names, so the guarantees
in README's guarantees table and the code cannot drift apart.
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

#: Where an axis's velocity along a path is below this, relative to its largest there,
#: the axis counts as standing still for the per-axis lower bound
#: (:func:`planner.robust.lower_bound.axis_bound`): along a raster row the still axis's
#: fitted velocity is rounding noise whose sign changes from build to build (5,092 and
#: 5,096 sign changes of blur_torus.ngc's Y on its 6,912-span raster, with span
#: polynomials equal to 1.7e-16), and each change would split the axis there.
STILL_VELOCITY_RTOL = 1e-9

#: The ends of a unit interval (a path's breaks, a segment's feed breaks) may miss 0 and 1
#: by this much and are then set to 0 and 1 exactly.
UNIT_INTERVAL_TOL = 1e-12

#: A derivative whose jump at a knot is below this, relative to the largest coefficient,
#: counts as continuous (the exact engine plans C2 paths only).
C2_JUMP_RTOL = 1e-9

#: Dense checks sample both sides of every piece boundary, this far (relative to the
#: plan's duration) from it, so that a quantity that jumps there is seen on both sides.
EDGE_SAMPLE_RTOL = 1e-9

#: A duration within this (relative) of a whole number of periods counts as that number
#: (the sample count of the stream and of inverse-time G-code).
CLOCK_RTOL = 1e-9

#: Estimates within this (relative) of the largest count as the same peak: where a
#: quantity peaks is the first sample that reaches it, so that rounding does not move it
#: along a plateau (constant jerk, acceleration or cruise) from run to run.
PEAK_TIE_RTOL = 1e-9
