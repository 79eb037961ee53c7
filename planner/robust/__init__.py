"""The robust engine: every segment, every limit (jerk, acceleration, velocity, feed,
chord error), on b(u) = v^2 over a grid in u.  :func:`plan_robust` is its entry point;
:mod:`.engine` holds the plan-check-tighten loop."""

from .engine import measure, plan_robust

__all__ = ["plan_robust", "measure"]
