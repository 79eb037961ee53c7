"""Exceptions raised by the planning mathematics.

Bad input raises; a planning *outcome* (a plan, or the reason there is none) is
returned as data (:class:`jerkpost.planner.plan.Plan` or :class:`jerkpost.planner.plan.NoPlan`).
"""


class JerkpostError(Exception):
    """Base of every error jerkpost raises on purpose."""


class LimitError(JerkpostError, ValueError):
    """A machine limit is missing, zero, negative or not a number.

    The message names the quantity, the axis, the value and the bound,
    e.g. ``jerk[Y] = -5 must be > 0``.
    """


class PlanningError(JerkpostError, RuntimeError):
    """A planning engine failed where no retry helps (the robust engine's LP or
    discrete pass): an internal error, reported with the segment's source line."""


class PathError(JerkpostError, ValueError):
    """A curve handed to the planner is malformed (knots, coefficients, shape)."""
