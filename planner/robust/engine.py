"""The robust engine: every segment, every limit (jerk, acceleration, velocity, feed,
chord error), near the time optimum.

Formulation, on b(u) = v^2 on a grid that holds the knots and the feed's block
boundaries (:mod:`jerkpost.planner.robust.grid`), two methods (``plan_robust(..., method=...)``):

* ``"discrete"``: a greedy forward/backward pass with backtracking
  (:mod:`jerkpost.planner.robust.discrete`, scalar loop in :mod:`jerkpost.planner.robust.discrete_pass`): cost near
  linear in the grid nodes (about 0.2 ms per knot span);
* ``"slp"``: sequential linear programming (:mod:`jerkpost.planner.robust.slp`) in overlapping windows
  (:mod:`jerkpost.planner.robust.windowing`), nearer the optimum, about 100x slower;
* ``"auto"`` (default): the discrete pass, plus the SLP on small grids (at most
  POLISH_MAX_INTERVALS intervals), the shorter verified plan kept.

The result is the C1 piecewise-quadratic b(u) of :mod:`jerkpost.planner.robust.phase_timing`: a C2
motion in time, v = a = 0 at both ends, bounded jerk everywhere.

Guarantee (both methods): every limit holds to :data:`jerkpost.planner.tolerances.LIMIT_RTOL`
between the nodes as well as at them.  The profile is planned with a margin, the
result is checked on a dense sample of every interval (:func:`measure`), intervals that break a limit are
tightened and split and the problem solved again; if a violation survives, b is
scaled down uniformly (velocity x sqrt(lam), acceleration x lam, jerk x lam^1.5,
exactly), so a returned plan never breaks a limit.

Straight segments with an affine parametrisation (rapids, G1 lines) go to the
closed-form S-curve (:mod:`jerkpost.planner.scurve`); the plan then carries engine "robust"
and a note "closed-form S-curve".
"""

from __future__ import annotations

import numpy as np

from .constraints import eval_on_piece, tightened
from .discrete import solve_discrete
from ..errors import LimitError, PlanningError
from .grid import build_grid, even_points
from ..limits import AxisLimits, PathConstraints
from .local_polish import polish_timing
from ..path import AXES, PiecewisePolyPath
from .phase_timing import PhaseTiming
from ..plan import Plan, PlanPiece
from ..scurve import LineTiming, SCurve, line_limits
from ..tolerances import LIMIT_RTOL
from .windowing import solve_windows as _solve_windows

#: the LP plans against limits reduced by this relative margin
PLAN_MARGIN = 2e-4
#: intervals of a path with few knots are subdivided to at most this width in u
HMAX = 1.0 / 240.0
#: the discrete pass splits a knot span that held block boundaries into at most
#: this many intervals (:func:`_mandatory`).  Measured on the 100,000-block
#: program's two big segments (about 16 blocks per span): 1 per span
#: gives 516.3 + 288.1 s of cycle time, 4 gives 287.6 + 264.7 s in 9.3 + 7.0 s of
#: planning, 8 gives 285.9 + 262.2 s in 26 + 14 s, 16 stalls more (296.1 + 282.7 s)
SPAN_SPLIT = 4
#: knot spans shorter than this (in u) are not split
MIN_SPLIT_SPAN = 1e-9
#: start/end piece length as a fraction of the first jerk phase's distance
START_FRACTION = 0.05
#: dense check: points per interval
CHECK_POINTS = 17
#: the dense check zooms into intervals whose samples reach this ratio
ZOOM_FROM = 0.9
#: intervals per block of the dense check (bounds its memory)
CHUNK = 4000
#: re-solves with locally tightened limits before the uniform fallback
MAX_TIGHTEN = 3
#: the same for the discrete pass (a re-run costs about one pass)
MAX_TIGHTEN_DISCRETE = 8

#: rounds of refinement where the plan falls below every limit (:func:`_slack`)
REFINE_ROUNDS = 3
#: intervals whose samples all stay below this ratio are halved in a refinement round
SLACK_SPLIT = 0.95
#: ... as long as the grid stays within this many intervals, and the round shortens
#: the plan by at least this fraction (else it is undone and the refinement stops:
#: measured on LinuxCNC's leto-xy NURBS program, where each round made the plan
#: longer, 28.350 -> 28.371 -> 28.390 -> 28.448 s)
REFINE_MAX_INTERVALS = 2000
REFINE_MIN_GAIN = 2e-4

LIMIT_KINDS = ("jerk", "acceleration", "velocity", "feed", "chord")


#: planning methods of curved segments (see :func:`plan_robust`)
METHODS = ("auto", "discrete", "slp")
#: "auto" polishes the discrete plan with the SLP on grids of at most this many intervals
POLISH_MAX_INTERVALS = 700
#: ... giving up once it has taken this many LP solves (measured: on LinuxCNC's
#: leto-xy NURBS program the SLP took over 200 LPs, up to 4 s each, for a plan no
#: faster than the discrete pass's; the reference curves take 10-40, LinuxCNC's
#: short-segment program 63)
POLISH_LP_BUDGET = 100
#: ... and with the SLP between the discrete plan's own states
#: (:mod:`jerkpost.planner.robust.local_polish`) on grids of at most this many
LOCAL_POLISH_MAX_INTERVALS = 3000


def plan_robust(path: PiecewisePolyPath, limits: AxisLimits,
                constraints: PathConstraints = PathConstraints(), method: str = "auto") -> Plan:
    """Plan ``path`` rest to rest under ``limits`` and ``constraints``; engine "robust".

    ``method`` for curved segments:

    * ``"discrete"``: the fast greedy forward/backward pass of :mod:`jerkpost.planner.robust.discrete`
      (cost near-linear in the grid nodes); the SLP only if that pass fails;
    * ``"slp"``: sequential linear programming in windows (:mod:`jerkpost.planner.robust.slp`), the
      slower formulation nearest the optimum;
    * ``"auto"`` (default): the discrete pass; on small grids (at most
      :data:`POLISH_MAX_INTERVALS` intervals) also the SLP, and the shorter of the
      two verified plans is returned (the SLP polishes the last ~0.2 %).

    Every plan goes through the same dense check, local tightening and uniform scaling.
    """
    if method not in METHODS:
        raise ValueError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    moving = path.moving_axes()
    limits.require_jerk(moving)
    if not np.any(moving):
        raise LimitError("the path does not move: nothing to plan")
    line = _affine_direction(path)
    if line is not None and (constraints.feed is None or np.unique(constraints.feed).size == 1):
        return _plan_line(path, line, limits, constraints)
    return _plan_curve(path, limits, constraints, method)


# -- straight lines -----------------------------------------------------------------
def _affine_direction(path: PiecewisePolyPath):
    """p1 - p0 if r(u) = p0 + u (p1 - p0) exactly (degree <= 1 in effect), else None."""
    c = path.coeffs
    if c.shape[1] > 2 and np.any(c[:, 2:, :] != 0):
        return None
    d = c[:, 1, :]
    if not np.all(d == d[0]):
        return None
    return d[0]


def _plan_line(path, direction, limits, constraints):
    feed = float(constraints.feed[0]) if constraints.feed is not None else np.inf
    V, A, J = line_limits(direction, limits.velocity, limits.acceleration, limits.jerk, feed)
    L = float(np.linalg.norm(direction))
    curve = SCurve.plan(L, V, A, J)
    tj, ta, _, tv = curve.phases[:4]
    pieces, t = [], 0.0
    names = (("jerk", 1), ("acceleration", 1), ("jerk", -1), ("velocity", 0),
             ("jerk", -1), ("acceleration", -1), ("jerk", 1))
    timing = LineTiming(curve)
    with np.errstate(divide="ignore"):
        axis = int(np.argmin(np.where(np.abs(direction) > 0, limits.jerk / np.abs(direction), np.inf)))
    for dt, (kind, sgn) in zip(curve.phases, names):
        if dt > 0:
            u0, u1 = (float(x) for x in timing.state(np.array([t, t + dt])).u)
            pieces.append(PlanPiece(t, t + dt, u0, u1, axis, sgn, kind))
            t += dt
    reached = ", ".join(sorted(curve.limits_reached)) or "none"
    note = f"closed-form S-curve (straight line, {curve.n_phases} phases, limits reached: {reached})"
    return Plan(path, timing, "robust", tuple(pieces), (note,))


# -- curves -------------------------------------------------------------------------
def _end_piece_estimate(path, limits, constraints, at_end: bool) -> float:
    """A first guess of the start (end) piece length in u: START_FRACTION of the
    distance the first jerk phase of the S-curve along the end tangent would cover
    (the constant-s piece loses time where the axis jerk varies along it, the graded
    intervals after it do not)."""
    u = np.array([1.0 if at_end else 0.0])
    r1 = path(u, 1)[0]
    speed = float(np.linalg.norm(r1))
    if speed == 0:
        return 0.01
    feed = float(constraints.feed_at(u, side="left" if at_end else "right")[0])
    V, A, J = line_limits(r1, limits.velocity, limits.acceleration, limits.jerk, feed)
    L = path.length()
    c = SCurve.plan(L, V, A, J)
    tj = c.phases[0]
    return float(np.clip(START_FRACTION * J * tj**3 / 6.0 / speed, 1e-7, 0.05))


def _first_accel_peak(timing: PhaseTiming, reverse: bool):
    """u of the first local maximum of the parametric acceleration (the end of the
    first jerk phase), counted from the start or, with ``reverse``, from the end."""
    a = timing.a_node
    u = timing.u
    if reverse:
        a, u = -a[::-1], 1.0 - u[::-1]
    n = a.size
    for i in range(1, n - 1):
        if a[i] >= a[i - 1] and a[i] > a[i + 1]:
            return float(u[i])
    return None


def _end_pieces_from(timing: PhaseTiming, us: float, ue: float):
    """Start and end piece lengths from the first jerk phase of ``timing``
    (START_FRACTION of where the parametric acceleration first peaks), never longer
    than the S-curve estimates ``us``, ``ue``: where the acceleration limit binds,
    the first jerk phase ends where the axis acceleration reaches it, well before
    the parametric acceleration peaks."""
    ps, pe = _first_accel_peak(timing, False), _first_accel_peak(timing, True)
    return (min(START_FRACTION * ps, us) if ps else us,
            min(START_FRACTION * pe, ue) if pe else ue)


def solve_windows(path, limits, constraints, grid, factor, margin, warm=None, hint=None):
    """:func:`jerkpost.planner.robust.windowing.solve_windows`, retried with windows 2x and 4x as
    large if a window's LP fails (a committed state without continuation).  ``hint``
    (the previous solve's info, see :func:`jerkpost.planner.robust.discrete.solve_discrete`) is
    accepted for the common interface and unused."""
    for size in (1, 2, 4):
        try:
            return _solve_windows(path, limits, constraints, grid, factor, margin, warm, size)
        except PlanningError:
            if size == 4:
                raise


def _plan_curve(path, limits, constraints, method="auto"):
    if method == "slp":
        return _plan_curve_with(path, limits, constraints, solve_windows, "slp")
    kept = {}
    try:
        plan = _plan_curve_with(path, limits, constraints, solve_discrete, "discrete", kept=kept)
    except PlanningError as e:
        plan = _plan_curve_with(path, limits, constraints, solve_windows, "slp")
        return _with_notes(plan, (f"discrete pass failed ({e}); SLP used",))
    if method != "auto":
        return plan
    if plan.timing.n <= LOCAL_POLISH_MAX_INTERVALS:
        polished = _polished(path, limits, constraints, plan, kept)
        if polished is not None and polished.duration < plan.duration:
            plan = polished
    if _slp_intervals(path, limits, constraints) <= POLISH_MAX_INTERVALS:
        grid_of = "slp"
    elif plan.timing.n <= POLISH_MAX_INTERVALS:
        # many equal-feed blocks: the SLP on the discrete pass's grid (10,000 block
        # boundaries on LinuxCNC's 10,000-segment circle, 550 intervals on this one)
        grid_of = "discrete"
    else:
        return plan
    try:
        polished = _plan_curve_with(path, limits, constraints, solve_windows, "slp", grid_of=grid_of,
                                    lp_budget=POLISH_LP_BUDGET, beat=plan.duration)
    except PlanningError:
        return plan
    if polished.duration < plan.duration:
        # the SLP plan exactly as method "slp" returns it (on grid_of's grid)
        return polished
    return plan


def _split(grid, factor, mask):
    """The grid with the intervals in ``mask`` halved (not the start and end pieces),
    and ``factor`` carried over to the halves."""
    mids = 0.5 * (grid[:-1] + grid[1:])[mask]
    new_grid = np.unique(np.concatenate([grid, mids[(mids > grid[1]) & (mids < grid[-2])]]))
    iv = np.clip(np.searchsorted(grid, 0.5 * (new_grid[:-1] + new_grid[1:])) - 1, 0, grid.size - 2)
    return new_grid, factor[iv]


def _slack(path, timing, limits, constraints):
    """Per interval, the lowest over CHECK_POINTS samples of the largest ratio to a
    limit.  The time-optimal motion is bang-bang: everywhere some limit is active, so an
    interval whose samples drop well below every limit is where the piecewise-quadratic
    b (constant b'' per interval) cannot follow a switch of the active constraint."""
    rho = np.linspace(0.0, 1.0, CHECK_POINTS)
    out = np.empty(timing.n)
    for i in range(0, timing.n, CHUNK):
        ivs = np.arange(i, min(i + CHUNK, timing.n))
        r, _ = _ratios(path, timing, limits, constraints, rho, ivs)
        out[ivs] = r.max(axis=(2, 3)).min(axis=1)
    return out


def _with_notes(plan, notes):
    return Plan(plan.path, plan.timing, plan.engine, plan.pieces, tuple(plan.notes) + tuple(notes))


def _mandatory(path, constraints, name):
    """Grid nodes: the knots and the block boundaries.

    The SLP keeps every block boundary (its plans were measured that way).  The
    discrete pass keeps only those where the feed changes (a long run of equal-feed
    micro-blocks put a node at every block: 10,000 on LinuxCNC's 10,000-segment
    circle, where the pass then took 45 s), and instead splits each knot span that
    held block boundaries into as many equal parts as it held blocks, at most
    SPAN_SPLIT.  Spans without block boundaries stay whole (splitting every span
    cost 5 x the planning time on a curve of 20,000 1 mm spans, for 0.006 %)."""
    if constraints.feed is None:
        return path.breaks
    if name != "discrete":
        return np.unique(np.concatenate([path.breaks, constraints.feed_breaks]))
    knots = path.breaks
    inner = constraints.feed_breaks[1:-1]
    span = np.clip(np.searchsorted(knots, inner, side="right") - 1, 0, knots.size - 2)
    parts = np.minimum(SPAN_SPLIT, np.bincount(span, minlength=knots.size - 1) + 1)
    # (near-coincident knots stay whole: they would give intervals of a few ulp)
    parts[np.diff(knots) < MIN_SPLIT_SPAN] = 1
    extra = even_points(knots[:-1], knots[1:], parts)
    return np.unique(np.concatenate([knots, constraints.feed_changes, extra]))


def _slp_intervals(path, limits, constraints) -> int:
    """Intervals of the grid the SLP starts from."""
    us = _end_piece_estimate(path, limits, constraints, False)
    ue = _end_piece_estimate(path, limits, constraints, True)
    return build_grid(_mandatory(path, constraints, "slp"), HMAX, us, ue).size - 1


def _plan_curve_with(path, limits, constraints, solve, name, warm=None, grid_of=None, kept=None,
                     lp_budget=None, beat=None):
    """Grid, solve (:func:`solve_windows` or :func:`jerkpost.planner.robust.discrete.solve_discrete`),
    dense check, local tightening, uniform scaling.  The discrete pass's grid differs
    from the SLP's (:func:`_mandatory`, SPAN_SPLIT, graded neighbours).  For an
    optional polish: ``lp_budget``, PlanningError once the solves have taken more LPs
    than this; ``beat``, PlanningError if the plan before the dense check is not
    shorter than this duration (the checks and re-solves after it only lengthen it)."""
    spent = [0]
    _solve = solve

    def solve(*args, **kw):
        out = _solve(*args, **kw)
        spent[0] += out[2]["lp_solves"]
        if lp_budget is not None and spent[0] > lp_budget:
            raise PlanningError(f"robust planner ({name}): over its budget of {lp_budget} LP solves")
        return out

    grid_of = grid_of or name
    mandatory = _mandatory(path, constraints, grid_of)
    us = _end_piece_estimate(path, limits, constraints, False)
    ue = _end_piece_estimate(path, limits, constraints, True)
    grade = grid_of == "discrete"
    notes = []
    if warm is not None:
        us, ue = _end_pieces_from(warm, us, ue)
    grid = build_grid(mandatory, HMAX, us, ue, grade_neighbours=grade)
    factor = np.ones(grid.size - 1)
    b, d, info = solve(path, limits, constraints, grid, factor, PLAN_MARGIN, warm)
    timing = PhaseTiming(grid, b, d)
    if info["windows"] == 1 and warm is None:
        # second pass: start/end pieces sized from the first jerk phase just planned
        us2, ue2 = _end_pieces_from(timing, us, ue)
        if abs(np.log(us2 / us)) > 0.7 or abs(np.log(ue2 / ue)) > 0.7:
            grid = build_grid(mandatory, HMAX, us2, ue2, grade_neighbours=grade)
            factor = np.ones(grid.size - 1)
            b, d, info = solve(path, limits, constraints, grid, factor, PLAN_MARGIN, timing, hint=info)
            timing = PhaseTiming(grid, b, d)
    for round_ in range(REFINE_ROUNDS if name == "slp" else 0):
        # refinement where the constraints are active and switch: the intervals
        # where the plan falls below every limit are halved and the SLP solved again;
        # a round that does not shorten the plan by REFINE_MIN_GAIN is undone
        slack = _slack(path, timing, limits, constraints) < SLACK_SPLIT
        slack[0] = slack[-1] = False
        if not np.any(slack) or grid.size + slack.sum() > REFINE_MAX_INTERVALS:
            break
        grid2, factor2 = _split(grid, factor, slack)
        b2, d2, info2 = solve(path, limits, constraints, grid2, factor2, PLAN_MARGIN, timing, hint=info)
        refined = PhaseTiming(grid2, b2, d2)
        if not refined.duration < timing.duration * (1.0 - REFINE_MIN_GAIN):
            break
        grid, factor, info, timing = grid2, factor2, info2, refined
        notes.append(f"refined {int(slack.sum())} intervals below every limit (round {round_ + 1})")
    if beat is not None and not timing.duration < beat:
        raise PlanningError(f"robust planner ({name}): {timing.duration:.6g} s before the checks, "
                            f"no shorter than {beat:.6g} s")
    measured = checked = None
    for round_ in range(MAX_TIGHTEN if name == "slp" else MAX_TIGHTEN_DISCRETE):
        if not np.isfinite(timing.duration):
            raise PlanningError(f"robust planner ({name}): the timing law is not finite")
        measured = measure(path, timing, limits, constraints, checked)
        checked = (timing,) + measured
        ratio = measured[0]
        bad = ratio > 1.0
        if not np.any(bad):
            break
        measured = None
        # tighten the offending intervals and split them in two
        grid, factor = _split(grid, tightened(factor, ratio, PLAN_MARGIN), bad)
        b, d, info = solve(path, limits, constraints, grid, factor, PLAN_MARGIN, timing, hint=info)
        timing = PhaseTiming(grid, b, d)
        notes.append(f"tightened {int(bad.sum())} intervals (round {round_ + 1})")
    timing = _scaled_to_limits(path, timing, limits, constraints, measured, checked, notes, name)
    if name == "slp":
        if not info["converged"]:
            notes.append("SLP did not converge to tolerance in every window (plan verified)")
        notes.insert(0, f"SLP on b = v^2: {grid.size - 1} intervals, {info['windows']} windows, "
                        f"{info['lp_solves']} LP solves")
    else:
        ceiling, stretches = info.get("ceiling"), info.get("stretches", ())
        under = "" if ceiling is None else f", under {ceiling:g} x the smooth static ceiling (the backtracking stalled)"
        if stretches:
            share = sum(u1 - u0 for u0, u1, _ in stretches)
            under += (f", ceiling lowered on {len(stretches)} stretches where the backtracking stalled or over-braked "
                      f"(to {min(x for _, _, x in stretches):g} x the smooth static ceiling at the lowest, "
                      f"{100 * share:.2g} % of u)")
        notes.insert(0, f"discrete greedy pass on b = v^2: {grid.size - 1} intervals, "
                        f"{info['steps']} steps, {info['blocks']} blocked nodes{under}")
    if kept is not None:
        # (the final tightening factors and solve info, for :func:`_polished`)
        kept.update(factor=factor, info=info)
    pieces = _pieces(path, timing, limits, constraints)
    return Plan(path, timing, "robust", pieces, tuple(notes))


def _scaled_to_limits(path, timing, limits, constraints, measured, checked, notes, name):
    """``timing``, scaled down uniformly until the dense check passes (at most five
    times: velocity x sqrt(lam), acceleration x lam, jerk x lam^1.5 exactly); a note
    per scaling.  ``measured``: its check if already done; ``checked``: an earlier
    check to reuse (:func:`measure`)."""
    for _ in range(5):
        if not np.isfinite(timing.duration):
            raise PlanningError(f"robust planner ({name}): the timing law is not finite")
        ratio, exponent = measured if measured is not None else measure(path, timing, limits, constraints, checked)
        checked = (timing, ratio, exponent)
        measured = None
        worst = float(np.max(ratio))
        if worst <= 1.0:
            return timing
        lam = float(np.min(np.where(ratio > 1.0, ratio ** (-exponent), 1.0))) * (1.0 - 1e-7)
        timing = timing.scaled(lam)
        notes.append(f"scaled b by {lam:.9f} to hold every limit (worst ratio {worst:.9f})")
    raise PlanningError("robust planner: a limit still fails after uniform scaling")


def _polished(path, limits, constraints, plan, kept):
    """``plan`` (the discrete pass's, verified) polished by the SLP between its own
    states where the pass struggled (:func:`jerkpost.planner.robust.local_polish.polish_timing`),
    checked like every plan; None if the polish fails or breaks a limit it cannot
    be held to."""
    def check(timing, previous=None):
        return measure(path, timing, limits, constraints, previous)
    try:
        out = polish_timing(path, limits, constraints, plan.timing, kept["factor"], kept["info"],
                            PLAN_MARGIN, check)
        if out is None:
            return None
        timing, measured, notes = out
        timing = _scaled_to_limits(path, timing, limits, constraints, measured, None, notes, "polish")
    except PlanningError:
        return None
    pieces = _pieces(path, timing, limits, constraints)
    return Plan(path, timing, "robust", pieces, tuple(plan.notes) + tuple(notes))


# -- dense check ----------------------------------------------------------------------
def _ratios(path, timing, limits, constraints, rho, ivs=None):
    """Ratios |quantity| / limit at points rho of the intervals ``ivs`` (default all):
    arrays of shape (intervals, points, 5 kinds, 3 axes) (feed and chord on axis 0)."""
    ivs = np.arange(timing.n) if ivs is None else np.asarray(ivs)
    n = ivs.size
    rho = np.broadcast_to(np.asarray(rho, dtype=float), (n, np.shape(rho)[-1]))
    m = rho.shape[1]
    iv = np.repeat(ivs, m)
    u = timing.u[iv] + np.clip(rho, 0.0, 1.0).ravel() * timing.h[iv]
    piece = path.piece_index(0.5 * (timing.u[iv] + timing.u[iv + 1]))
    r1, r2, r3 = (eval_on_piece(path, u, piece, nu) for nu in (1, 2, 3))
    v, a, s = timing.param_state_u(u, iv)
    b = v**2
    vv, aa, ss = v[:, None], a[:, None], s[:, None]
    out = np.zeros((u.size, 5, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        out[:, 0] = np.abs(r3 * vv**3 + 3 * r2 * vv * aa + r1 * ss) / limits.jerk
        out[:, 1] = np.abs(r2 * vv**2 + r1 * aa) / limits.acceleration
        out[:, 2] = np.abs(r1 * vv) / limits.velocity
        speed2 = np.sum(r1**2, axis=1)
        feed = constraints.feed_at(0.5 * (timing.u[iv] + timing.u[iv + 1]))
        out[:, 3, 0] = np.sqrt(speed2) * v / feed
        if constraints.chord_error is not None:
            kappa = np.linalg.norm(np.cross(r1, r2), axis=1) / speed2**1.5
            out[:, 4, 0] = speed2 * b * constraints.period**2 * kappa / 8 / constraints.chord_error
    out = np.nan_to_num(out, nan=0.0, posinf=np.inf)
    # b < 0 between the nodes (v is NaN: no motion there) is never a plan
    out[np.isnan(v)] = np.inf
    return out.reshape(n, m, 5, 3), (r1, v, a, s, iv)


#: how each kind scales when b is scaled by lam: ratio -> ratio * lam^p
_SCALE_POWER = np.array([1.5, 1.0, 0.5, 0.5, 1.0])


def measure(path, timing, limits, constraints, previous=None):
    """Worst ratio per interval, over CHECK_POINTS points per interval, every axis and
    every limit (plus the exponent 1/p that undoes it by scaling b: see
    :meth:`PhaseTiming.scaled`).

    ``previous``: ``(timing, ratio, exponent)`` of an earlier check of the same path and
    constraints; its figures are reused for the interior intervals that are unchanged
    (:func:`_unchanged`), so a re-solve that moved b only near a few tightened
    intervals is re-checked only there."""
    todo = np.arange(timing.n)
    ratio = np.empty(timing.n)
    exponent = np.empty(timing.n)
    if previous is not None:
        old, same = _unchanged(previous[0], timing)
        ratio[same], exponent[same] = previous[1][old[same]], previous[2][old[same]]
        todo = np.nonzero(~same)[0]
    if todo.size:
        per_kind = np.concatenate([_measure_chunk(path, timing, limits, constraints, todo[i:i + CHUNK])
                                   for i in range(0, todo.size, CHUNK)])
        kind = np.argmax(per_kind, axis=1)
        ratio[todo] = per_kind[np.arange(todo.size), kind]
        exponent[todo] = 1.0 / _SCALE_POWER[kind]
    return ratio, exponent


def _unchanged(old: PhaseTiming, new: PhaseTiming):
    """(index into ``old``, mask over ``new``'s intervals): the interior intervals of
    ``new`` whose nodes (u, b, d at both ends) equal those of an interior interval of
    ``old`` exactly.  An interior interval's motion in u depends on nothing else
    (:mod:`jerkpost.planner.robust.phase_timing`), so its dense check gives the same figures; the
    start and end pieces (which depend on their neighbours' nodes) never match."""
    j = np.clip(np.searchsorted(old.u, new.u[:-1]), 0, old.n - 1)
    same = ((old.u[j] == new.u[:-1]) & (old.u[j + 1] == new.u[1:])
            & (old.b[j] == new.b[:-1]) & (old.b[j + 1] == new.b[1:])
            & (old.d[j] == new.d[:-1]) & (old.d[j + 1] == new.d[1:])
            & (j > 0) & (j < old.n - 1))
    same[0] = same[-1] = False
    return j, same


def _measure_chunk(path, timing, limits, constraints, ivs):
    """Worst ratio per kind, shape (len(ivs), 5), for the intervals ivs."""
    rho = np.linspace(0.0, 1.0, CHECK_POINTS)
    r, _ = _ratios(path, timing, limits, constraints, rho, ivs)
    r = r.max(axis=3)  # (n, m, 5): the axes first (a contiguous reduction)
    per_kind = r.max(axis=1)  # (n, 5)
    # zoom twice around each interval's worst sample: a peak between samples is
    # found to ~1e-9 relative (the jerk can peak sharply inside an interval)
    # (only where the coarse samples come within ZOOM_FROM of a limit: a peak
    # between samples 1/16 of an interval apart is not 10 % above both of them)
    step = rho[1] - rho[0]
    worst = r.max(axis=2)
    near = np.nonzero(worst.max(axis=1) >= ZOOM_FROM)[0]
    if near.size == 0:
        return per_kind
    centre = rho[np.argmax(worst[near], axis=1)]
    sub = np.asarray(ivs)[near]
    for _ in range(3):
        local = centre[:, None] + np.linspace(-step, step, 9)[None, :]
        rz, _ = _ratios(path, timing, limits, constraints, local, sub)
        rz = rz.max(axis=3)
        per_kind[near] = np.maximum(per_kind[near], rz.max(axis=1))
        centre = np.clip(local[np.arange(local.shape[0]), np.argmax(rz.max(axis=2), axis=1)], 0, 1)
        step /= 4
    return per_kind


def _pieces(path, timing, limits, constraints):
    """PlanPiece per run of intervals sharing the active constraint at their middle."""
    r, (r1, v, a, s, iv) = _ratios(path, timing, limits, constraints, np.array([0.5]))
    r = r[:, 0]  # (n, 5, 3)
    n = r.shape[0]
    flat = r.reshape(n, 15)
    best = np.argmax(flat, axis=1)
    val = flat[np.arange(n), best]
    kind, axis = best // 3, best % 3
    # sign of the active quantity
    u = timing.u[:-1] + 0.5 * timing.h
    piece = path.piece_index(u)
    q1, q2, q3 = (eval_on_piece(path, u, piece, nu) for nu in (1, 2, 3))
    vv, aa, ss = v[:, None], a[:, None], s[:, None]
    signed = np.stack([q3 * vv**3 + 3 * q2 * vv * aa + q1 * ss, q2 * vv**2 + q1 * aa, q1 * vv,
                       np.ones_like(q1), np.ones_like(q1)], axis=1)
    sign = np.sign(signed[np.arange(n), kind, axis]).astype(int)
    active = val >= 0.98
    labels = [(int(axis[i]) if kind[i] < 3 else -1, int(sign[i]), LIMIT_KINDS[kind[i]]) if active[i]
              else (-1, 0, "") for i in range(n)]
    pieces = []
    start = 0
    for i in range(1, n + 1):
        if i == n or labels[i] != labels[start]:
            ax, sg, lim = labels[start]
            pieces.append(PlanPiece(float(timing.t[start]), float(timing.t[i]), float(timing.u[start]),
                                    float(timing.u[i]), ax, sg, lim))
            start = i
    return tuple(pieces)


__all__ = ["plan_robust", "measure", "AXES"]
