"""Engine choice for one segment: exact greedy, robust, or automatic.

* ``"exact"``: the paper's greedy engine (``jerkpost.planner.exact.greedy.plan_exact``, closed-form
  arcs).  It handles jerk limits only: it plans without the programmed feed, and its
  plan is kept if its path speed stays within the feed (checked densely,
  :func:`_within_feed`); where it has no plan (``NoPlan``), or the feed refuses it,
  this raises :class:`ExactEngineError` carrying the reason.
* ``"robust"``: :func:`jerkpost.planner.robust.engine.plan_robust`, every limit.  Straight segments
  with an affine parametrisation (rapids, G1 lines) are planned there by the
  closed-form S-curve; such a plan carries engine "robust" and a note that starts
  with "closed-form S-curve".
* ``"auto"`` (default): the robust engine.  The exact engine is not tried: measured
  (docs/results/exact-auto.md, ``benchmarks/bench_exact_auto.py``: jerk limits only, 500
  mm/s^3) on thirteen curved segments of short programs (single arcs of 45-270 degrees,
  G5 and G5.1 cubics, two G5.1 blocks, two semicircles), it planned only the paper's
  own example (0.098 % faster than the robust engine) and ran out of its 120 arc scans
  or dead-ended on the twelve others, after 0.6-2.5 s each where the robust engine
  takes 0.01-0.06 s.  Before, "auto" tried it on segments of at most 16 knot spans
  within 120 scans.

Every plan that :func:`plan_segment` returns carries a certified lower bound on the
segment's time (``Plan.lower_bound``, :mod:`jerkpost.planner.robust.lower_bound`).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .errors import JerkpostError
from .limits import AxisLimits, PathConstraints
from .path import PiecewisePolyPath
from .plan import NoPlan, Plan
from .robust.engine import affine_direction, mandatory_nodes, plan_robust
from .robust.lower_bound import bound_grid, lower_bound
from .tolerances import LIMIT_RTOL

ENGINES = ("auto", "exact", "robust")

#: samples per plan for the feed check of an exact plan
_FEED_CHECK_SAMPLES = 20001


class ExactEngineError(JerkpostError):
    """The exact engine was forced and has no plan for this segment (or is missing)."""

    def __init__(self, reason: str, u: float | None = None):
        where = f" at u = {u:.6g}" if u is not None else ""
        super().__init__(f"exact engine: no plan{where}: {reason}")
        self.reason = reason
        self.u = u


def _exact_engine():
    """``jerkpost.planner.exact.greedy.plan_exact``, or None when that module is not there."""
    try:
        from .exact.greedy import plan_exact
    except ImportError:
        return None
    return plan_exact


def plan_segment(path: PiecewisePolyPath, limits: AxisLimits,
                 constraints: PathConstraints = PathConstraints(), engine: str = "auto") -> Plan:
    """Plan one segment rest to rest with the chosen engine (see module docstring),
    with its certified lower bound."""
    plan = _plan_with(path, limits, constraints, engine)
    line = affine_direction(path)
    if line is not None and constraints.feed is not None and np.unique(constraints.feed).size > 1:
        line = None
    grid = None if line is not None else bound_grid(mandatory_nodes(path, constraints))
    return replace(plan, lower_bound=lower_bound(path, limits, constraints, grid, line).T_lower)


def _plan_with(path, limits, constraints, engine):
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "robust":
        return plan_robust(path, limits, constraints)
    if engine == "exact":
        if not (limits.jerk_only and constraints.chord_error is None):
            raise ExactEngineError("the exact engine plans jerk limits only (no velocity, "
                                   "acceleration or chord-error limits)")
        exact = _exact_engine()
        if exact is None:
            raise ExactEngineError("jerkpost.planner.exact.greedy is not available")
        out = exact(path, limits)
        if isinstance(out, NoPlan) or not out:
            raise ExactEngineError(getattr(out, "reason", "no plan"), getattr(out, "u", None))
        if not _within_feed(out, constraints):
            raise ExactEngineError("its plan exceeds the programmed feed (it plans jerk limits only)")
        return out
    return plan_robust(path, limits, constraints)


def _within_feed(plan: Plan, constraints: PathConstraints) -> bool:
    """Whether the path speed |r'(u)| v of ``plan`` stays within the feed cap, sampled
    densely (uniform in time plus both sides of every piece boundary).  At a block
    boundary the lower of the two feeds applies (limits.PathConstraints)."""
    if constraints.feed is None:
        return True
    st = plan.state(plan.sample_times(_FEED_CHECK_SAMPLES))
    speed = np.linalg.norm(plan.path(st.u, 1), axis=-1) * st.v
    cap = np.minimum(constraints.feed_at(st.u, "left"), constraints.feed_at(st.u, "right"))
    return bool(np.all(speed <= cap * (1.0 + LIMIT_RTOL)))
