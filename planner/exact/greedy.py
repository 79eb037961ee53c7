"""The paper's exact greedy planner (section 3.4), generalised to 3 axes.

``plan_exact(path, limits)`` returns a :class:`jerkpost.planner.plan.Plan` made of closed-form
bang-bang arcs (:mod:`jerkpost.planner.exact.arcs`) or a :class:`jerkpost.planner.plan.NoPlan` saying where
and why the greedy rule has no continuation.

Algorithm (docs/design/exact-engine.md):

1. *Forward pass.*  From rest at u = 0 run s = J+ (the control axis is the one whose
   upper bound on s is smallest, eq. 15; it changes where another axis reaches its
   bound on the same side: the CASS, section 3.2).  Each arc is closed form; events are
   found on samples (every knot span, several per span, and uniform in time) and
   refined to rounding by a 32-ary search on "some bound is broken".  Event functions
   are in jerk units times |r_k'|, never divided by r_k' (lesson 4):
       |r_k'| (J_i -+ j_i) = J_i |r_k'| -+ sgn(r_k') (r_k' c_i + r_i' (sigma J_k - c_k)).
   An axis reaching its bound on the *other* side means the trajectory reaches the VLS
   (J+ = J-); which side (a > a_hi or a < a_lo) is read off :func:`vls.accel_interval`.
2. *Bottleneck.*  When the J+ trajectory crosses the upper side of the VLS, the switch
   to J- is put at the latest feasible time by bisection on the predicate of lesson 2:
   a J- trajectory started at time t_s is *too late* if it first crosses the upper side
   of the VLS; crossing the lower side, stalling (v -> 0) or reaching the end counts as
   too early.  The bracket starts at the last tangency point Q and moves back to
   earlier ones (and to the start) while that is still too late: the latest feasible
   switch can lie on an earlier arc.  The J- trajectory from the
   converged switch point P grazes the upper side at Q (VSC3 tangency, a knot = VSC2, or
   the path end = VSC1): Q is the minimum of a_hi - a along it.  From Q, J+ again.
3. *Backward pass* = forward pass on ``path.reversed()``.
4. *Connection* (section 3.4 step 5; lesson 3): a J- trajectory from a point P of the
   forward pass that touches the backward pass from below in the (u, v) projection;
   P by bisection on "the gap v - v_backward reaches 0" (the maximum of the gap refined
   between samples).  The plan is forward up to P, the connection up to the touching
   point, then the backward pass run backwards in time.

Near a path end where an axis tangent vanishes (VSC1 at the end, e.g. a quarter circle),
the J- trajectory that must reach the end can chatter between two axes that are both
near their bounds (lesson 7: riding a switching surface needs a mode J+/J- shooting does
not have).  Within _END_ZONE of u = 1 the pass is closed there; the connection (step 4)
replaces that end of each pass by the other pass, and the final check samples the plan.

Where step 1 or 2 finds no continuation (a J+ arc crossing the *lower* side of the VLS,
the inflection of docs/design/exact-engine.md; a stall; a cascade of ever shorter bottlenecks), the
engine returns NoPlan.  Every plan is sampled and checked against the limits before it
is returned; a plan that fails the check is reported as NoPlan, never returned.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..limits import AxisLimits
from ..path import AXES, PiecewisePolyPath
from ..plan import NoPlan, ParamState, Plan, axis_kinematics
from ..tolerances import C2_JUMP_RTOL, LIMIT_RTOL, UNIT_INTERVAL_TOL
from .arcs import Arc, ArcTiming
from .events import ArcContext, NoContinuation, ScanBudget, refine_extremum, run_arcs

ENGINE = "exact"
_BISECT_RTOL = 1e-14  # switch times to this relative precision
_MAX_BOTTLENECKS = 200
_END_ZONE = 1e-3  # chattering this close to u = 1 ends a pass there (see _pass)
#: a margin (jerk units, relative) or a gap in v below this counts as touching: the J-
#: trajectory grazing the VLS at Q, the connection touching the backward pass
_TOUCH_TOL = 1e-6
#: a tangency point that does not advance by this much in u is no progress (a cascade)
_PROGRESS_TOL = 1e-12
#: the connection's bisection stops once the gap is this small
_GAP_EXACT = 1e-15
#: a plan that starts and ends at rest: |v| at the ends within this of the peak v
_REST_RTOL = 1e-7
_CHATTER = ("the control axis chatters across a CASS (two axes at their bounds at once: a "
            "sliding mode the J+/J- rule cannot follow: riding the VLS)")


@dataclass
class PassResult:
    """One greedy pass (forward, or backward on the reversed path) and what it met."""

    timing: ArcTiming
    events: list = field(default_factory=list)  # (kind, u) in the pass's own parameter


# -- one pass -------------------------------------------------------------------------
def _traj_state(traj: ArcTiming, t):
    st = traj.state(np.array([t]))
    return float(st.u[0]), float(st.v[0]), float(st.a[0])


def _truncate(arcs, t, u):
    out = [a for a in arcs if a.t1 <= t]
    for a in arcs:
        if a.t0 < t < a.t1:
            out.append(a.with_end(t, u))
    return out


def _stuck_at_end(ev) -> bool:
    """A run that chatters between two axes (or stalls in zero-length switches) within
    _END_ZONE of u = 1, where an axis tangent vanishes (VSC1 at the end)."""
    return ev.kind in ("chatter", "limit") and ev.u > 1 - _END_ZONE


def _hi_margin(ctx: ArcContext):
    """Distance to the upper side of the VLS along a J- arc, in jerk units: the smallest
    margin J_i -+ j_i of a bound that would mean J+ = J- (axis i's upper bound on s
    reached), counted only where a is in the upper half of [a_lo, a_hi]."""
    def margin(s, arc):
        k, sg = arc.axis, -np.sign(arc.jerk)
        ep, em, r1 = ctx.margins(s, k, sg, -1)
        si = np.sign(r1)
        m = np.minimum(np.where(si != -1, ep, np.inf), np.where(si != 1, em, np.inf)).min(axis=-1)
        lo, hi = ctx.a_interval(s.u, s.v)
        return np.where(s.a >= 0.5 * (lo + hi), m, np.inf)
    return margin


def _check_hits_upper_side(ev) -> None:
    """A J+ run that did not reach the end must have met the upper side of the VLS;
    anything else is a dead end of the greedy rule."""
    if ev.kind == "chatter":
        raise NoContinuation(_CHATTER, ev.u)
    if ev.kind == "vls_lo":
        raise NoContinuation(
            "a J+ arc crosses the lower side of the VLS (the smallest feasible acceleration "
            "rises faster than the largest s can follow, e.g. before an inflection): the "
            "greedy rule has no continuation (an inflection)", ev.u)
    if ev.kind != "vls_hi":
        raise NoContinuation(f"the J+ trajectory ends in a {ev.kind} (v -> 0 or r' -> 0) before u = 1", ev.u)


def _latest_switch(ctx: ArcContext, traj: ArcTiming, t_cross: float, q_times, u_cross: float) -> float:
    """The latest time at which a switch to J- on ``traj`` is not too late (section 3.4
    step 2): too late if the J- trajectory first crosses the upper side of the VLS.  The
    bracket starts at the last tangency time and moves back over earlier ones while that
    is still too late (the latest feasible switch can lie on an earlier arc)."""
    def late(ts):
        _, e, _ = run_arcs(ctx, ts, *_traj_state(traj, ts), -1)
        return e.kind == "vls_hi"

    t_hi, t_lo = t_cross, None
    for tq in reversed(q_times):
        if late(tq):
            t_hi = tq
        else:
            t_lo = tq
            break
    if t_lo is None:
        raise NoContinuation("no feasible switch to J- before the VLS (even from the start)", u_cross)
    for _ in range(200):
        if t_hi - t_lo <= _BISECT_RTOL * max(t_hi, ctx.t_scale):
            break
        tm = 0.5 * (t_lo + t_hi)
        if late(tm):
            t_hi = tm
        else:
            t_lo = tm
    return t_lo


def _pass(ctx: ArcContext) -> PassResult:
    """The forward greedy pass from rest at u = 0 (section 3.4, steps 0-3)."""
    arcs: list[Arc] = []
    t, st = 0.0, (0.0, 0.0, 0.0)
    q_times = [0.0]
    log = []
    u_q_prev = -1.0
    hi_margin = _hi_margin(ctx)
    for _ in range(_MAX_BOTTLENECKS):
        new, ev, _ = run_arcs(ctx, t, *st, +1, log=log)
        arcs += new
        if ev.kind == "end" or _stuck_at_end(ev):
            if ev.kind != "end":
                log.append(("chatter", ev.u))
            return PassResult(ArcTiming(ctx.path, arcs, ctx.jet), log)
        _check_hits_upper_side(ev)
        log.append(("vls_hi", ev.u_b))
        full = ev.arc.with_end(ev.t_b, ev.u_b)
        traj_arcs = arcs[:-1] + [full] if (new and new[-1].t0 == full.t0) else arcs + [full]
        traj = ArcTiming(ctx.path, traj_arcs, ctx.jet)
        t_lo = _latest_switch(ctx, traj, ev.t_b, q_times, ev.u)
        st_p = _traj_state(traj, t_lo)
        m_arcs, m_ev, recs = run_arcs(ctx, t_lo, *st_p, -1, record=True)
        val, ri, t_q = refine_extremum(ctx, recs, hi_margin, +1)
        touch = ri >= 0 and abs(val) < _TOUCH_TOL
        if touch and m_ev.kind == "end" and ri == len(recs) - 1 and t_q >= recs[-1].t[-1]:
            touch = False  # the touching point is the path end (VSC1 there)
        arcs = _truncate(traj_arcs, t_lo, st_p[0])
        q_times = [q for q in q_times if q < t_lo]
        if not touch:
            if m_ev.kind == "end" or _stuck_at_end(m_ev):
                # the latest J- trajectory reaches u = 1 (or, chattering between two axes
                # near their bounds, comes within _END_ZONE of it): the pass is complete.
                # The connection replaces this end of the pass by the other pass.
                arcs += m_arcs
                log.append(("Q", 1.0) if m_ev.kind == "end" else ("chatter", m_ev.u))
                return PassResult(ArcTiming(ctx.path, arcs, ctx.jet), log)
            if m_ev.kind in ("chatter", "limit"):
                raise NoContinuation(_CHATTER, m_ev.u)
            raise NoContinuation(f"the J- trajectory from the latest switch point does not touch the VLS "
                                 f"(closest margin {val:.3g}, then {m_ev.kind}): no tangency point Q", st_p[0])
        r = recs[ri]
        sq = ctx.eval_arc(r.arc, r.ub, np.array([t_q]))
        u_q = float(sq.u[0])
        arcs += _truncate(m_arcs, t_q, u_q)
        log.append(("Q", u_q))
        if u_q <= u_q_prev + _PROGRESS_TOL:
            raise NoContinuation("a cascade of ever shorter bottlenecks (no progress past a tangency)", u_q)
        u_q_prev = u_q
        q_times.append(t_q)
        t, st = t_q, (u_q, float(sq.v[0]), float(sq.a[0]))
    raise NoContinuation("too many bottlenecks", st[0])


# -- connection -------------------------------------------------------------------------
def _connect(ctx: ArcContext, F: ArcTiming, B: ArcTiming, path: PiecewisePolyPath) -> ArcTiming:
    """Join the forward pass F and the backward pass B (on the reversed path) with a J-
    trajectory touching B from below (section 3.4 step 5, findings lesson 3)."""
    v_scale = 1.0 / ctx.t_scale

    def v_back(u):
        return B.v_at(1.0 - np.asarray(u, dtype=float))

    def gap(s, arc=None):
        return (s.v - v_back(s.u)) / v_scale

    def run(tp, record):
        return run_arcs(ctx, tp, *_traj_state(F, tp), -1, record=record)

    def max_gap(tp):
        """Refined maximum of v - v_backward along the J- trajectory from F(tp):
        continuous and increasing in tp; its root is the connection (lesson 3)."""
        u, v, a = _traj_state(F, tp)
        g0 = float(gap(ParamState(np.array([u]), np.array([v]), np.array([a]), np.zeros(1)))[0])
        _, ev, recs = run_arcs(ctx, tp, u, v, a, -1, record=True)
        if ev.kind == "vls_hi":
            return np.inf
        g, _, _ = refine_extremum(ctx, recs, gap, -1)
        return max(g, g0) if np.isfinite(g) else g0

    t_lo, t_hi = 0.0, F.duration
    g_lo, g_hi = -np.inf, max_gap(t_hi)
    if not g_hi >= 0:
        raise NoContinuation("the forward pass ends below the backward pass", 1.0)
    side = 0
    for _ in range(200):
        if t_hi - t_lo <= _BISECT_RTOL * max(t_hi, ctx.t_scale) or g_lo == 0:
            break
        if np.isfinite(g_lo) and np.isfinite(g_hi):  # Illinois false position
            tm = (t_lo * g_hi - t_hi * g_lo) / (g_hi - g_lo)
            if not t_lo < tm < t_hi:
                tm = 0.5 * (t_lo + t_hi)
        else:
            tm = 0.5 * (t_lo + t_hi)
        gm = max_gap(tm)
        if gm >= 0:
            t_hi, g_hi = tm, gm
            if side == 1 and np.isfinite(g_lo):
                g_lo *= 0.5
            side = 1
        else:
            t_lo, g_lo = tm, gm
            if side == -1 and np.isfinite(g_hi):
                g_hi *= 0.5
            side = -1
        if abs(gm) <= _GAP_EXACT:
            break
    st_p = _traj_state(F, t_lo)
    m_arcs, ev, recs = run(t_lo, True)
    g, ri, t_q = refine_extremum(ctx, recs, gap, -1)
    if ri < 0 or not abs(g) < _TOUCH_TOL:
        raise NoContinuation(f"the connecting J- trajectory does not touch the backward pass (gap {g:.3g})", st_p[0])
    r = recs[ri]
    u_q = float(ctx.eval_arc(r.arc, r.ub, np.array([t_q])).u[0])
    arcs = _truncate(F.arcs, t_lo, st_p[0]) + _truncate(m_arcs, t_q, u_q)
    w_q = 1.0 - u_q
    tb = float(B.time_at(np.array([w_q]))[0])
    T = t_q + tb
    back = _truncate(B.arcs, tb, w_q)
    arcs += [a.time_reversed(T) for a in reversed(back)]
    arcs = [a for a in arcs if a.t1 > a.t0]
    return ArcTiming(path, arcs)


# -- checks and entry point -------------------------------------------------------------
def check_limits(plan: Plan, J, n: int = 4001, rtol: float = LIMIT_RTOL) -> str | None:
    """Sample a plan (uniformly and just inside every arc boundary) and return what is
    wrong with it, or None: |j_k| <= J_k (1 + rtol), v >= 0, rest at both ends."""
    T = plan.duration
    t = plan.sample_times(n)
    st = plan.state(t)
    kin = axis_kinematics(plan.path, st)
    J = np.asarray(J, dtype=float)
    over = np.abs(kin.jerk) / np.where(np.isfinite(J), J, np.inf)
    if np.nanmax(over) > 1 + rtol or not np.all(np.isfinite(st.v)):
        i = int(np.nanargmax(np.max(over, axis=-1)))
        return f"jerk {np.max(over[i]):.9g} x limit at t = {t[i]:.6g} (u = {st.u[i]:.6g})"
    v_scale = np.max(st.v)
    if np.min(st.v) < -_REST_RTOL * v_scale:
        return f"v < 0 at u = {st.u[int(np.argmin(st.v))]:.6g}"
    end = plan.state(np.array([0.0, T]))
    if np.max(np.abs(end.v)) > _REST_RTOL * v_scale or abs(end.u[0]) > UNIT_INTERVAL_TOL or abs(end.u[1] - 1) > C2_JUMP_RTOL:
        return "the plan does not start and end at rest at u = 0 and u = 1"
    return None


def forward_pass(path: PiecewisePolyPath, limits: AxisLimits) -> PassResult | NoPlan:
    """The forward pass alone (steps 0-3) on ``path``; the backward pass is
    ``forward_pass(path.reversed(), limits)``."""
    moving = path.moving_axes()
    limits.require_jerk(moving)
    try:
        with np.errstate(all="ignore"):
            return _pass(ArcContext(path, limits.jerk, moving))
    except NoContinuation as f:
        return NoPlan(ENGINE, f.reason, f.u)


def plan_exact(path: PiecewisePolyPath, limits: AxisLimits, max_scans: int | None = None) -> Plan | NoPlan:
    """The paper's greedy plan (section 3.4) for ``path`` under per-axis jerk limits,
    from rest to rest, or NoPlan with the reason and the u where the rule stopped.
    ``max_scans``: NoPlan once more than this many arcs were scanned (None: no bound)."""
    if not isinstance(path, PiecewisePolyPath):
        raise TypeError("path must be a PiecewisePolyPath")
    if not limits.jerk_only:
        return NoPlan(ENGINE, "the exact engine plans jerk limits only (paper section 2.1); "
                      "velocity/acceleration limits need the robust engine")
    moving = path.moving_axes()
    if not moving.any():
        return NoPlan(ENGINE, "the path does not move any axis", 0.0)
    limits.require_jerk(moving)
    for nu in (0, 1, 2):
        jump = path.continuity_jumps(nu)
        if jump.size and np.max(jump) > C2_JUMP_RTOL * max(1.0, np.max(np.abs(path.coeffs))):
            return NoPlan(ENGINE, f"the path is not C2 (derivative {nu} jumps at a knot)",
                          float(path.knots[np.argmax(np.max(jump, axis=1))]))
    rev = path.reversed()
    try:
        with np.errstate(all="ignore"):
            budget = ScanBudget(max_scans)
            ctx_f = ArcContext(path, limits.jerk, moving, budget)
            ctx_b = ArcContext(rev, limits.jerk, moving, budget)
            try:
                F = _pass(ctx_f).timing
            except NoContinuation as f:
                raise NoContinuation("forward pass: " + f.reason, f.u)
            try:
                B = _pass(ctx_b).timing
            except NoContinuation as f:
                raise NoContinuation("backward pass: " + f.reason, None if f.u is None else 1.0 - f.u)
            timing = _connect(ctx_f, F, B, path)
    except NoContinuation as f:
        return NoPlan(ENGINE, f.reason, f.u)
    except (ArithmeticError, ValueError, IndexError, np.linalg.LinAlgError) as e:
        return NoPlan(ENGINE, f"numerical failure: {type(e).__name__}: {e}")
    plan = Plan(path, timing, ENGINE, timing.pieces(),
                notes=(f"{len(timing.arcs)} arcs: " + ", ".join(
                    f"{'+' if a.jerk > 0 else '-'}J{AXES[a.axis]}" for a in timing.arcs),))
    bad = check_limits(plan, np.where(moving, limits.jerk, np.inf))
    if bad is not None:
        return NoPlan(ENGINE, "the plan failed its own check: " + bad)
    return plan
