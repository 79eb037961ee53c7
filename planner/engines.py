"""Engine choice for one segment: exact greedy, robust, or automatic.

* ``"exact"``: the paper's greedy engine (``jerkpost.planner.exact.greedy.plan_exact``, closed-form
  arcs).  It handles jerk limits only; where it has no plan (``NoPlan``) this raises
  :class:`ExactEngineError` carrying the reason.
* ``"robust"``: :func:`jerkpost.planner.robust.engine.plan_robust`, every limit.  Straight segments
  with an affine parametrisation (rapids, G1 lines) are planned there by the
  closed-form S-curve; such a plan carries engine "robust" and a note that starts
  with "closed-form S-curve".
* ``"auto"`` (default): a straight segment with an affine parametrisation goes to the
  closed-form S-curve (time-optimal there, and microseconds instead of the exact
  engine's tenths of a second).  Otherwise the exact engine when the segment has jerk
  limits only and no chord-error constraint, has at most ``EXACT_AUTO_MAX_PIECES`` knot
  spans, that engine returns a plan within ``EXACT_AUTO_MAX_SCANS`` arc scans (it costs
  15-40 ms per scan; docs/design/exact-engine.md), and the plan's path speed stays within the programmed feed
  (checked densely: the exact engine does not know feeds, so a feed that never
  binds does not force the robust engine); the robust engine otherwise (also when
  ``jerkpost.planner.exact.greedy`` is not available).  When the exact engine was not used, the
  robust plan's notes say why.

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
from .tolerances import LIMIT_RTOL
from .robust.engine import affine_direction, mandatory_nodes, plan_robust
from .robust.lower_bound import bound_grid, lower_bound

ENGINES = ("auto", "exact", "robust")

#: "auto" tries the exact engine only on segments with at most this many knot spans
#: (on the golden fixtures the exact engine planned none over 6 within its scan budget).
EXACT_AUTO_MAX_PIECES = 16

#: "auto" gives the exact engine at most this many arc scans per segment (the paper's
#: example takes 100; measured on the golden fixtures: 16-17 per line, 348 on a
#: 6-span arc chain (5 s), 1,480 on a 43-span helix (62 s), against 0.3-0.6 s for the
#: robust engine within 0.2 % of the optimum)
EXACT_AUTO_MAX_SCANS = 120

#: samples per plan for the feed check of an exact plan in "auto"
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
    jerk_only = limits.jerk_only and constraints.empty
    if engine == "exact":
        if not jerk_only:
            raise ExactEngineError("the exact engine plans jerk limits only (no velocity, "
                                   "acceleration, feed or chord-error limits)")
        exact = _exact_engine()
        if exact is None:
            raise ExactEngineError("jerkpost.planner.exact.greedy is not available")
        out = exact(path, limits)
        if isinstance(out, NoPlan) or not out:
            raise ExactEngineError(getattr(out, "reason", "no plan"), getattr(out, "u", None))
        return out
    # auto
    why = "segment has velocity, acceleration or chord-error limits"
    if affine_direction(path) is not None:
        why = "straight segment: closed-form S-curve"
    elif limits.jerk_only and constraints.chord_error is None:
        exact = _exact_engine()
        if exact is None:
            why = "exact engine not available"
        elif path.n_pieces > EXACT_AUTO_MAX_PIECES:
            why = f"{path.n_pieces} knot spans > {EXACT_AUTO_MAX_PIECES}"
        else:
            out = exact(path, limits, EXACT_AUTO_MAX_SCANS)
            if isinstance(out, Plan):
                if _within_feed(out, constraints):
                    return out
                why = "the exact plan exceeds the programmed feed"
            else:
                why = f"exact engine: {getattr(out, 'reason', 'no plan')}"
    plan = plan_robust(path, limits, constraints)
    return replace(plan, notes=plan.notes + (f"auto: robust engine ({why})",))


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
