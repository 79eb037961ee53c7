"""The robust engine: every segment, every limit (jerk, acceleration, velocity, feed,
chord error), near the time optimum, in O(N) per Newton step.

* Straight segments with an affine parametrisation (rapids, G1 lines) get the
  closed-form S-curve (:mod:`jerkpost.planner.scurve`); the plan carries engine
  "robust" and a note "closed-form S-curve".
* Curved segments: b(u) = v^2 as a quadratic B-spline on a grid that holds the knots
  and the feed changes (:mod:`.grid`, :mod:`.profile`), planned by a barrier interior
  point with conservative jerk rows (:mod:`.interior_point`, rows in :mod:`.rows`),
  started from an O(N) acceleration-only pass (:mod:`.warm_start`).

The result is the C1 piecewise-quadratic b(u) of :mod:`.phase_timing`: a C2 motion
in time, v = a = 0 at both ends, bounded jerk everywhere.  Guarantee: every limit
holds to :data:`jerkpost.planner.tolerances.LIMIT_RTOL` between the nodes as well as
at them.  The rows certify the nodes and midpoints only, so the plan is checked
densely (:func:`.dense_check.measure`); intervals that break a limit are tightened
and split and the problem solved again from the previous solution; a violation that
survives MAX_TIGHTEN rounds is removed by scaling b uniformly
(:func:`.dense_check.scaled_to_limits`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import LimitError, PlanningError
from ..limits import AxisLimits, PathConstraints
from ..path import AXES, PiecewisePolyPath
from ..plan import Plan, PlanPiece
from ..scurve import LineTiming, SCurve, line_limits
from .grid import build_grid, even_points
from .phase_timing import PhaseTiming

# The modules below compile with numba; they are imported on the first curved
# segment (:func:`_core`), so that a program of straight lines starts without numba.

#: the rows plan against limits reduced by this relative margin
PLAN_MARGIN = 2e-4
#: the first grid's intervals are at most this wide in u (the refinement of
#: :mod:`.refinement` then splits where the plan loses time)
HMAX = 1.0 / 64.0
#: every knot span is split into at least this many intervals
SPAN_PARTS = 1
#: knot spans shorter than this (in u) are not split
MIN_SPLIT_SPAN = 1e-9
#: start/end piece length as a fraction of the first jerk phase's distance
START_FRACTION = 0.02
#: re-solves with locally tightened limits before the uniform fallback
MAX_TIGHTEN = 4
#: a dense check whose excess the uniform scaling (:func:`.dense_check.scaled_to_limits`)
#: removes for at most this relative cost in T (b x lam: T x lam^(-1/2)) is answered
#: by the scaling alone; above it the offending intervals are tightened and the
#: problem solved again.  Measured on benchmarks/bench_robust.py's 12,000-span jerk
#: case: the first check's worst ratio 1.000326 (jerk: the scaling costs 1.1e-4 of
#: T); the re-solve after tightening its 307 intervals took 47 of the 103 Newton
#: steps and gave T 3.4e-4 lower (it also carried the rest of the path on).  The
#: rule before, a ratio of 1 + 2e-4 for every kind (at most 1.3e-4 of T for jerk,
#: 2e-4 for velocity and feed), re-solved there
RESOLVE_COST = 3e-4
#: refinement rounds at most (:mod:`.refinement`), each solved again from the last
REFINE_ROUNDS = 4
#: the refined grid holds at most max(BUDGET_FLOOR, BUDGET_GROWTH x the first
#: grid's) intervals.  The small segments of dense programs reach the floor (all 95
#: of blur_torus's segments of 17-100 knot spans do); with the parts placed where
#: they gain most (refinement.BUDGET_MAX_PARTS) 2,000 give them the T that 3,000
#: gave before for a third less work (measured there); 1,500: T +8e-4.  It is a
#: trade where the parts were already well placed: the golden micro fixture's 400
#: chords (one segment at the floor) T +2.5e-4 (0.890525 -> 0.890749 s; 2,500:
#: +1.2e-4) for 45 Newton steps on 2,000 intervals instead of 46 on 3,000; under
#: linuxcnc_scurve test_12mmflat +1.0e-3, scorpion +4.0e-4, wheels +2.6e-4,
#: buildbotics +1.7e-4 (2,500: +2.4e-4, +2.9e-4, +1e-4, +6e-5; 3,000 with the 32
#: parts: every one equal or shorter; measured 2026-12-22).  The
#: reference rows end at 400-2,000 intervals; the two wave rows reach the floor
#: (T / T_ref 1.00088 and 1.00068 at 2,684 and 3,000 intervals before, 1.00107 and
#: 1.00093 now; the worst row is the 270 degree arc's 1.00166, as before)
BUDGET_FLOOR = 2000
BUDGET_GROWTH = 2
#: a re-solve starts at a barrier weight mu m = (the expected relative change of T)
#: x T, within these bounds (times T / m: the barrier's bound on the distance to the
#: optimum then matches the distance to go).  Measured on blur_torus's segments
#: (refinement from 260 to 600 intervals, T changing by 5-10 %): 24-34 Newton
#: steps against 58-109 at a fixed 1e-3.  A refinement round never starts below the
#: weight its previous round ended at (:func:`_refined`): its start, the previous
#: solution on the finer grid, is near that round's centre, and re-centring at a
#: smaller weight from it took most of a round's steps (38 of 58 on a blur_torus
#: segment, step lengths 1e-3 to 3e-2).  Measured against the expected change alone:
#: ten of blur_torus's small segments 1,302 -> 1,219 Newton steps, the 100,000-block
#: program 432 -> 423, scorpion 2,235 -> 2,206, blur_torus 9,530 -> 9,325, the reference
#: rows 581 -> 585 (T equal or lower there to 1e-5, within 1.5e-6 elsewhere).  A
#: re-solve after a dense check expects the change the uniform scaling would cost
#: (:func:`scaling_cost`; it was 0, so 1e-3): blur_torus's two rasters (costs 1.2e-4
#: to 1.6e-2) 686 -> 609 Newton steps, T equal to 1e-7 (`bench_segments.py --split
#: 2000`, the refinement's budget change already in); the
#: 100,000-block program 438 -> 437 steps (T +3e-7); its small segments, scorpion and
#: Pasta (measured 2026-12-22) unchanged.  Restarting there at the weight the finished
#: solve ended at instead: 686 -> 1,141 steps (a third of it: 1,730)
RESTART_MU_RANGE = (1e-3, 1e-1)
#: the first solve and the refinement rounds stop at this gap (relative to T: the
#: plan only has to tell where to refine), the last one is carried on to the
#: solver's GAP (:func:`_finished`)
ROUND_GAP = 1e-2
#: a refinement round (not the first solve) stops after this many Newton steps even
#: short of ROUND_GAP: its plan only places the next round's intervals.  Measured
#: (2026-12-21, `benchmarks/bench_segments.py`): blur_torus's 97 curved segments 8,967
#: -> 7,422 Newton steps, the solver's work (unknowns x steps) 20.02M -> 18.37M, T
#: 115.18502 -> 115.18269 s; Pasta's 70 curved segments T -6.5e-5, scorpion's -1.6e-5,
#: flowsnake, the reference rows, the 100,000-block program and bench_robust's
#: 12,000-span case unchanged (their rounds end sooner); 5 steps: T +4e-5 on blur_torus;
#: 15: 7,780 steps, T 115.18199 s
ROUND_STEPS = 10


@dataclass(frozen=True)
class CurveReport:
    """How a curved segment was planned (for the plan's notes)."""

    intervals: int
    newton_steps: int
    solves: int
    converged: bool
    tightened: tuple[int, ...] = ()

    def note(self) -> str:
        t = f", tightened {'+'.join(map(str, self.tightened))} intervals" if self.tightened else ""
        c = "" if self.converged else " (step limit reached; plan verified)"
        return (f"interior point on b = v^2: {self.intervals} intervals, {self.newton_steps} Newton steps "
                f"in {self.solves} solves{t}{c}")


def plan_robust(path: PiecewisePolyPath, limits: AxisLimits,
                constraints: PathConstraints = PathConstraints()) -> Plan:
    """Plan ``path`` rest to rest under ``limits`` and ``constraints``; engine "robust"."""
    moving = path.moving_axes()
    limits.require_jerk(moving)
    if not np.any(moving):
        raise LimitError("the path does not move: nothing to plan")
    line = affine_direction(path)
    if line is not None and (constraints.feed is None or np.unique(constraints.feed).size == 1):
        return _plan_line(path, line, limits, constraints)
    return _plan_curve(path, limits, constraints)


# -- straight lines -----------------------------------------------------------------
def affine_direction(path: PiecewisePolyPath, rtol: float = 1e-12):
    """p1 - p0 if r(u) = p0 + u (p1 - p0) (every piece of degree <= 1 in effect and
    one slope, to ``rtol`` of the move), else None."""
    c = path.coeffs
    d = c[:, 1, :]
    scale = float(np.max(np.abs(d[0]))) if d.size else 0.0
    if scale == 0.0:
        return None
    if c.shape[1] > 2 and np.any(np.abs(c[:, 2:, :]) > rtol * scale):
        return None
    if not np.all(np.abs(d - d[0]) <= rtol * scale):
        return None
    return d[0]


def _plan_line(path, direction, limits, constraints):
    feed = float(constraints.feed[0]) if constraints.feed is not None else np.inf
    V, A, J = line_limits(direction, limits.velocity, limits.acceleration, limits.jerk, feed)
    L = float(np.linalg.norm(direction))
    curve = SCurve.plan(L, V, A, J)
    out = []
    names = (("jerk", 1), ("acceleration", 1), ("jerk", -1), ("velocity", 0),
             ("jerk", -1), ("acceleration", -1), ("jerk", 1))
    timing = LineTiming(curve)
    with np.errstate(divide="ignore"):
        axis = int(np.argmin(np.where(np.abs(direction) > 0, limits.jerk / np.abs(direction), np.inf)))
    bounds = np.concatenate([[0.0], np.cumsum(curve.phases)])  # the phases' ends, t += dt
    u = timing.state(bounds).u  # all at once: a line segment is planned in microseconds
    for k, (dt, (kind, sgn)) in enumerate(zip(curve.phases, names)):
        if dt > 0:
            out.append(PlanPiece(float(bounds[k]), float(bounds[k + 1]), float(u[k]), float(u[k + 1]), axis, sgn,
                                 kind))
    reached = ", ".join(sorted(curve.limits_reached)) or "none"
    note = f"closed-form S-curve (straight line, {curve.n_phases} phases, limits reached: {reached})"
    return Plan(path, timing, "robust", tuple(out), (note,))


# -- curves -------------------------------------------------------------------------
def end_piece_estimate(path, limits, constraints, at_end: bool) -> float:
    """Start (end) piece length in u: START_FRACTION of the distance the first jerk
    phase of the S-curve along the end tangent would cover."""
    u = np.array([1.0 if at_end else 0.0])
    r1 = path(u, 1)[0]
    speed = float(np.linalg.norm(r1))
    if speed == 0:
        return 0.01
    feed = float(constraints.feed_at(u, side="left" if at_end else "right")[0])
    V, A, J = line_limits(r1, limits.velocity, limits.acceleration, limits.jerk, feed)
    c = SCurve.plan(path.length(), V, A, J)
    tj = c.phases[0]
    return float(np.clip(START_FRACTION * J * tj**3 / 6.0 / speed, 1e-7, 0.05))


def mandatory_nodes(path, constraints) -> np.ndarray:
    """The knots, the feed changes, and each knot span split into SPAN_PARTS."""
    knots = path.breaks
    parts = np.full(knots.size - 1, SPAN_PARTS)
    parts[np.diff(knots) < MIN_SPLIT_SPAN] = 1
    extra = even_points(knots[:-1], knots[1:], parts)
    return np.unique(np.concatenate([knots, constraints.feed_changes, extra]))


def scaling_cost(kinds: np.ndarray) -> float:
    """Relative rise of T if b is scaled uniformly until every ratio of the dense check
    ``kinds`` is at most 1 (:func:`.dense_check.uniform_scale`): T x lam^(-1/2)."""
    lam = _core()[0].uniform_scale(kinds)
    return lam ** -0.5 - 1.0 if lam > 0 else np.inf


def _split(grid, factor, mask):
    """The grid with the intervals in ``mask`` halved (not the start and end pieces),
    and ``factor`` carried over to the halves."""
    mids = 0.5 * (grid[:-1] + grid[1:])[mask]
    new_grid = np.unique(np.concatenate([grid, mids[(mids > grid[1]) & (mids < grid[-2])]]))
    iv = np.clip(np.searchsorted(grid, 0.5 * (new_grid[:-1] + new_grid[1:])) - 1, 0, grid.size - 2)
    return new_grid, factor[iv]


def _core():
    """The numba-compiled part of the engine (imported on first use)."""
    from . import dense_check, interior_point, rows, warm_start

    return dense_check, interior_point, rows, warm_start


def measure(path, timing, limits, constraints):
    """:func:`.dense_check.measure`."""
    return _core()[0].measure(path, timing, limits, constraints)


@dataclass(frozen=True)
class _Solved:
    """A solve: its timing law, the solver's answer, the rows and the gap it met."""

    timing: PhaseTiming
    res: object
    rows: object
    gap: float

    @property
    def ended_at(self) -> float:
        """The barrier weight the solve ended at, relative: mu m / T (as RESTART_MU_RANGE)."""
        _, interior_point, _, _ = _core()
        return self.res.mu * max(interior_point.n_rows(self.rows), 1) / self.res.T_proxy


def _solve(path, limits, constraints, grid, factor, previous=None, change=0.0, gap=None,
           max_steps=None) -> _Solved:
    """One interior-point solve on ``grid`` to ``gap`` (default the solver's), in at most
    ``max_steps`` Newton steps (default the solver's); from ``previous`` (a
    PhaseTiming) when given, whose T is expected to change by the relative amount
    ``change``."""
    _, interior_point, rows_mod, warm_start = _core()
    gap = interior_point.GAP if gap is None else gap
    max_steps = interior_point.MAX_STEPS if max_steps is None else max_steps
    rows = rows_mod.build_rows(path, limits, constraints, grid, factor, PLAN_MARGIN)
    if previous is None:
        x0 = warm_start.start_point(path, limits, constraints, grid, factor, rows)
        res = interior_point.solve(rows, x0, gap=gap, max_steps=max_steps)
    else:
        mu = float(np.clip(change, *RESTART_MU_RANGE))
        res = interior_point.solve(rows, warm_start.from_timing(rows, previous), gap=gap, mu_start=mu,
                                   max_steps=max_steps)
    b, d = rows.profile.nodes(res.x)
    return _Solved(PhaseTiming(grid, b, d), res, rows, gap)


def _finished(solved: _Solved, progress) -> PhaseTiming:
    """``solved`` carried on to the solver's gap (the path following goes on from its
    last barrier weight; a round stopped at ROUND_STEPS re-centres there first)."""
    _, interior_point, _, _ = _core()
    if solved.gap <= interior_point.GAP:
        return solved.timing
    res = interior_point.solve(solved.rows, solved.res.x, mu_start=solved.ended_at)
    progress.add(res, solve=False)
    b, d = solved.rows.profile.nodes(res.x)
    return PhaseTiming(solved.timing.u, b, d)


@dataclass
class _Progress:
    """The solves so far (for the plan's note)."""

    steps: int = 0
    solves: int = 0
    converged: bool = True

    def add(self, res, solve=True, final=True):
        """``final``: a solve whose plan is kept as it is (a refinement round stops
        at ROUND_STEPS by design and is carried on)."""
        self.steps += res.steps
        self.solves += int(solve)
        self.converged = self.converged and (res.converged or not final)


def _refined(path, limits, constraints, solved: _Solved, progress) -> _Solved:
    """Refinement rounds (:mod:`.refinement`) from ``solved``, each solved to
    ROUND_GAP or for ROUND_STEPS Newton steps; a round whose solve fails keeps the plan
    before it."""
    from . import refinement

    grid = solved.timing.u
    budget = max(BUDGET_FLOOR, BUDGET_GROWTH * (grid.size - 1))
    for _ in range(REFINE_ROUNDS):
        timing = solved.timing
        losses = refinement.interval_losses(path, timing, limits, constraints)
        step = refinement.refined_grid(timing.u, losses, timing.duration, budget)
        if step is None:
            break
        try:
            new = _solve(path, limits, constraints, step.grid, np.ones(step.grid.size - 1), timing,
                         max(step.predicted, solved.ended_at), ROUND_GAP, ROUND_STEPS)
        except ValueError:
            break
        if not np.isfinite(new.timing.duration):
            break
        solved = new
        progress.add(new.res, final=False)
    return solved


def _plan_curve(path, limits, constraints):
    dense_check = _core()[0]
    us = end_piece_estimate(path, limits, constraints, False)
    ue = end_piece_estimate(path, limits, constraints, True)
    grid = build_grid(mandatory_nodes(path, constraints), HMAX, us, ue)
    progress = _Progress()
    solved = _solve(path, limits, constraints, grid, np.ones(grid.size - 1), gap=ROUND_GAP)
    progress.add(solved.res)
    if np.isfinite(solved.timing.duration):
        solved = _refined(path, limits, constraints, solved, progress)
    timing = _finished(solved, progress)
    grid = timing.u
    factor = np.ones(grid.size - 1)
    rounds, notes = [], []
    checked = None
    for k in range(MAX_TIGHTEN + 1):
        if not np.isfinite(timing.duration):
            raise PlanningError("robust planner: the timing law is not finite")
        kinds = dense_check.measure_kinds(path, timing, limits, constraints, checked)
        checked = (timing, kinds)
        cost = scaling_cost(kinds)
        if k == MAX_TIGHTEN or cost <= RESOLVE_COST:
            break
        # an offending interval's neighbours are tightened with it (they crossed next:
        # the 100,000-block program's second rounds tightened 51-60 intervals next to
        # the first 131-135; with them 527 -> 500 Newton steps, the 12,000-span jerk case
        # 115 -> 103 and 4 -> 3 solves, blur_torus's curved segments T -0.09 %)
        ratio, _ = dense_check.worst(kinds)
        bad = ratio > 1.0
        spread = np.maximum(ratio, np.maximum(np.r_[ratio[1:], 0.0], np.r_[0.0, ratio[:-1]]))
        grid, factor = _split(grid, dense_check.tightened(factor, spread, PLAN_MARGIN), spread > 1.0)
        again = _solve(path, limits, constraints, grid, factor, previous=timing, change=cost)
        timing = again.timing
        progress.add(again.res)
        rounds.append(int(bad.sum()))
    timing = dense_check.scaled_to_limits(timing, kinds, notes, "interior point")
    report = CurveReport(grid.size - 1, progress.steps, progress.solves, progress.converged, tuple(rounds))
    return Plan(path, timing, "robust", dense_check.pieces(path, timing, limits, constraints),
                (report.note(),) + tuple(notes))


__all__ = ["plan_robust", "measure", "AXES"]
