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

from .arcs import Arc, ArcTiming, PathJet, arc_states, cubic, solve_monotone
from ..limits import AxisLimits
from ..path import AXES, PiecewisePolyPath
from ..plan import NoPlan, ParamState, Plan, axis_kinematics
from ..tolerances import C2_JUMP_RTOL, EDGE_SAMPLE_RTOL, EVENT_RTOL, LIMIT_RTOL, UNIT_INTERVAL_TOL
from .vls import accel_interval, jerk_drift, s_bounds

ENGINE = "exact"
_EPS = np.finfo(float).eps
_N_UNIFORM = 64  # uniform-in-time samples per arc (catches events near a stall)
_MIN_PER_ARC = 64  # at least this many u-samples per arc
_SUB_PER_SPAN = 4  # u-samples per knot span
_CHUNK = 1024  # samples evaluated at once while scanning an arc
_BISECT_RTOL = 1e-14  # switch times to this relative precision
_MAX_BOTTLENECKS = 200
_MAX_CHATTER = 12  # CASS switches within 1e-3 in u before the run is declared sliding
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


class _Fail(Exception):
    """Internal: the rule has no continuation; carries NoPlan's reason and u."""

    def __init__(self, reason, u=None):
        super().__init__(reason)
        self.reason, self.u = reason, u


@dataclass
class _Event:
    kind: str  # end stall branch cass vls_hi vls_lo extra limit
    t: float  # last feasible time
    u: float
    v: float
    a: float
    t_b: float = np.nan  # first time past the event
    u_b: float = np.nan
    axis: int = -1  # new control axis at a CASS
    arc: Arc | None = None  # the arc that was running, untruncated
    ub: float = 1.0


@dataclass
class _Rec:
    """Samples of one arc: times, states."""

    arc: Arc
    ub: float
    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


@dataclass
class PassResult:
    """One greedy pass (forward, or backward on the reversed path) and what it met."""

    timing: ArcTiming
    events: list = field(default_factory=list)  # (kind, u) in the pass's own parameter


class _Ctx:
    """A path prepared for planning: jet, active axes and their limits."""

    def __init__(self, path: PiecewisePolyPath, J: np.ndarray, moving: np.ndarray):
        c = np.array(path.coeffs)
        c[:, 1:, ~moving] = 0.0  # an axis that does not move drops out
        self.path = PiecewisePolyPath(path.breaks, c)
        self.jet = PathJet(self.path)
        self.J = np.where(moving, J, 0.0)
        self.moving = moving
        self.zeros = [self.jet.axis_zeros(k) if moving[k] else np.empty(0) for k in range(3)]
        L = max(path.length(), 1e-300)
        self.t_scale = (L / np.min(J[moving])) ** (1.0 / 3.0)

    # -- evaluation along one arc -------------------------------------------------
    def eval_arc(self, arc: Arc, ub: float, t, bracket=None) -> ParamState:
        """State on the arc at times t; u is sought in [arc.u0, ub] or in ``bracket``."""
        t = np.asarray(t, dtype=float)
        lo, hi = (arc.u0, ub) if bracket is None else bracket
        return arc_states(self.jet, t, arc.ta, arc.xa, arc.xda, arc.xdda, arc.jerk, arc.axis, lo, hi)

    def margins(self, st: ParamState, k: int, sg: float, mode: int):
        """Event functions (J_i -+ j_i) |r_k'| / (J_i max|r'|), shape (n, 3) each, on an
        arc where axis k holds j_k = mode sgn(r_k') J_k; +inf for k and inactive axes."""
        _, r1, r2, r3 = self.jet.all(st.u)
        c = jerk_drift(r2, r3, st.v, st.a)
        J = self.J
        r1k, ck = r1[..., k], c[..., k]
        N = r1k[..., None] * c + r1 * (mode * sg * J[k] - ck)[..., None]  # = r_k' j_i
        absk = np.abs(r1k)[..., None]
        scale = J * np.max(np.abs(r1), axis=-1, keepdims=True)
        with np.errstate(divide="ignore", invalid="ignore"):
            ep = (J * absk - sg * N) / scale
            em = (J * absk + sg * N) / scale
        ep = np.where(np.isnan(ep), -np.inf, ep)  # v -> inf (an arc run past its branch)
        em = np.where(np.isnan(em), -np.inf, em)
        dead = ~self.moving.copy()
        dead[k] = True
        ep[..., dead] = np.inf
        em[..., dead] = np.inf
        return ep, em, r1

    def a_interval(self, u, v, side="right"):
        _, r1, r2, r3 = self.jet.all(u, side)
        return accel_interval(r1, r2, r3, v, self.J)

    def pick_axis(self, u, v, a, mode: int) -> int:
        """Control axis at a state: argmin of the upper bounds on s (J+) or argmax of
        the lower ones (J-), eq. 15."""
        _, r1, r2, r3 = self.jet.all(np.array(u))
        lo, hi = s_bounds(r1, r2, r3, v, a, self.J)
        ok = self.moving & (r1 != 0)
        if not ok.any():
            raise _Fail("no axis has a tangent component here (r'(u) = 0)", float(u))
        if mode > 0:
            return int(np.argmin(np.where(ok, hi, np.inf)))
        return int(np.argmax(np.where(ok, lo, -np.inf)))


# -- one arc -----------------------------------------------------------------------
def _stall_time(C, B, A2):
    """First tau > 0 where q(tau) = C + B tau + A2 tau^2 / 2 (= |r_k'| v) reaches 0, C >= 0."""
    if C <= 0.0:
        if B < 0 or (B == 0 and A2 <= 0):
            return 0.0
        return -2.0 * B / A2 if A2 < 0 else np.inf
    a = 0.5 * A2
    if a == 0:
        return -C / B if B < 0 else np.inf
    disc = B * B - 4 * a * C
    if disc < 0:
        return np.inf
    qq = -0.5 * (B + np.copysign(np.sqrt(disc), B))
    roots = [r for r in (qq / a, C / qq if qq != 0 else np.inf) if r > 0]
    return min(roots) if roots else np.inf


def _reach_time(arc: Arc, sg: float, x_end: float, tau_stall: float, t_scale: float):
    """First tau in [0, tau_stall] where the axis cubic reaches x_end (inf if none)."""

    def F(tau):
        return sg * (cubic(tau, arc.xa, arc.xda, arc.xdda, arc.jerk)[0] - x_end)

    if F(0.0) >= 0:
        return 0.0
    if np.isfinite(tau_stall):
        if F(tau_stall) < 0:
            return np.inf
        hi = tau_stall
    else:
        hi = max((6.0 * abs(x_end - arc.xa) / abs(arc.jerk)) ** (1 / 3), 1e-6 * t_scale)
        for _ in range(400):
            if F(hi) >= 0:
                break
            hi *= 2.0
        else:
            return np.inf

    def fun(tau, sel):
        X, Xd, _ = cubic(tau, arc.xa, arc.xda, arc.xdda, arc.jerk)
        return sg * (X - x_end), sg * Xd

    return float(solve_monotone(fun, np.zeros(1), np.zeros(1), np.full(1, hi))[0])


def _tau_of_u(ctx: _Ctx, arc: Arc, u, tau_max):
    """tau at which the arc passes u (the axis cubic is monotone up to a stall)."""
    target = ctx.jet.axis(arc.axis, u, nmax=0)[0]

    def fun(tau, sel):
        X, Xd, _ = cubic(tau, arc.xa, arc.xda, arc.xdda, arc.jerk)
        return X, Xd

    return solve_monotone(fun, target, np.zeros_like(target), np.full_like(target, tau_max))


def _violated(ctx, st, k, sg, mode, extra):
    ep, em, _ = ctx.margins(st, k, sg, mode)
    bad = np.any((ep < -EVENT_RTOL) | (em < -EVENT_RTOL), axis=-1)
    if extra is not None:
        bad |= extra(st.u, st.v, st.a) < 0
    return bad


def _classify(ctx, st, k, sg, mode, extra):
    """What was broken at a (just infeasible) state: ('cass', i) or ('vls_hi'|'vls_lo'|
    'extra', -1)."""
    ep, em, r1 = ctx.margins(st, k, sg, mode)
    ep, em, r1 = ep[0], em[0], r1[0]
    worst_p, worst_m = np.min(ep), np.min(em)
    worst = min(worst_p, worst_m)
    if extra is not None and extra(st.u, st.v, st.a)[0] < 0 and worst >= -EVENT_RTOL:
        return "extra", -1
    if not np.isfinite(worst):
        return "limit", -1
    # the refinement put st just past the first violation: the worst margin is it
    if worst_p <= worst_m:
        i, side = int(np.argmin(ep)), 1
    else:
        i, side = int(np.argmin(em)), -1
    if side * np.sign(r1[i]) == mode:
        return "cass", i
    lo, hi = ctx.a_interval(st.u, st.v)
    a = st.a[0]
    if a > hi[0]:
        return "vls_hi", -1
    if a < lo[0]:
        return "vls_lo", -1
    return ("vls_hi" if a - hi[0] >= lo[0] - a else "vls_lo"), -1


def _scan(ctx: _Ctx, t0, u0, v0, a0, k, mode, extra=None, record=False):
    """Run one arc (axis k, s = J+ if mode = +1 else J-) from a state to its first event.

    Returns (arc truncated at the last feasible time, event, record or None)."""
    J = ctx.J
    r1k = float(ctx.jet.axis(k, np.array(u0), nmax=1)[1])
    sg = float(np.sign(r1k))
    if sg == 0:
        return None, _Event("branch", t0, u0, v0, a0, t0, u0), None
    arc = Arc.from_state(ctx.jet, t0, u0, v0, a0, k, mode * sg * J[k])
    z = ctx.zeros[k]
    z = z[z > u0]
    ub = float(z[0]) if z.size and z[0] < 1.0 - 1e-10 else 1.0
    x_end = float(ctx.jet.axis(k, np.array(ub), nmax=0)[0])
    tau_stall = _stall_time(sg * arc.xda, sg * arc.xdda, mode * J[k])
    tau_reach = _reach_time(arc, sg, x_end, tau_stall, ctx.t_scale)
    if tau_reach <= tau_stall:
        tau_max, end_kind = tau_reach, ("end" if ub == 1.0 else "branch")
    else:
        tau_max, end_kind = tau_stall, "stall"
    if not np.isfinite(tau_max):
        raise _Fail("an arc runs without end (no stall, no path end)", u0)
    if tau_max <= 0.0:
        ev = _Event(end_kind, t0, u0, v0, a0, t0, u0, arc=arc, ub=ub)
        return arc.with_end(t0, u0), ev, (_Rec(arc, ub, *(np.empty(0),) * 4) if record else None)
    if end_kind == "stall":
        u_max = float(ctx.eval_arc(arc, ub, np.array([t0 + tau_max])).u[0])
    else:
        u_max = ub
    # u-samples: every knot span, _SUB_PER_SPAN per span, at least _MIN_PER_ARC per arc
    b = ctx.jet.breaks
    nodes = np.concatenate([[u0], b[(b > u0) & (b < u_max)], [u_max]])
    nsub = max(_SUB_PER_SPAN, int(np.ceil(_MIN_PER_ARC / (nodes.size - 1))))
    frac = np.arange(1, nsub + 1) / nsub
    us = (nodes[:-1, None] + np.diff(nodes)[:, None] * frac[None, :]).reshape(-1)
    # cluster towards the end of the branch (r_k' -> 0: VSC1) where events crowd
    us = np.concatenate([us, u_max - (u_max - u0) * 2.0 ** -np.arange(1, 48)])
    us = np.unique(us[us > u0])
    rec_t, rec_st = [], []
    tau_prev = 0.0
    n_chunks = max(1, int(np.ceil(us.size / _CHUNK)))
    tau_uni = np.concatenate([tau_max * np.arange(1, _N_UNIFORM + 1) / _N_UNIFORM,
                              tau_max * (1.0 - 2.0 ** -np.arange(1, 48))])
    for ci in range(n_chunks):
        uc = us[ci * _CHUNK:(ci + 1) * _CHUNK]
        last = ci == n_chunks - 1
        tc = _tau_of_u(ctx, arc, uc, tau_max) if uc.size else np.empty(0)
        hi_c = tau_max if last else float(tc[-1])
        tt = np.concatenate([tc, tau_uni[(tau_uni > tau_prev) & (tau_uni <= hi_c)], [hi_c]])
        tt = np.unique(tt[(tt > tau_prev) & (tt <= tau_max)])
        if tt.size == 0:
            continue
        st = ctx.eval_arc(arc, ub, t0 + tt)
        bad = _violated(ctx, st, k, sg, mode, extra)
        if bad.any():
            j = int(np.argmax(bad))
            lo = tt[j - 1] if j > 0 else tau_prev
            hi = tt[j]
            lo, hi = _refine_first(ctx, arc, ub, k, sg, mode, extra, t0, lo, hi)
            sa = ctx.eval_arc(arc, ub, np.array([t0 + lo]))
            sb = ctx.eval_arc(arc, ub, np.array([t0 + hi]))
            kn = b[(b > min(sa.u[0], sb.u[0]) - 4 * _EPS) & (b <= max(sa.u[0], sb.u[0]) + 4 * _EPS)]
            if kn.size:  # the event is a knot (VSC2): restart exactly on it, right side
                knot = float(kn[0])
                lo = float(_tau_of_u(ctx, arc, np.array([knot]), tau_max)[0])
                sa = ctx.eval_arc(arc, ub, np.array([t0 + lo]), bracket=(knot, knot))
            kind, axis = _classify(ctx, sb, k, sg, mode, extra)
            if record:
                rec_t.append(tt[:j])
                rec_st.append(ParamState(*(x[:j] for x in st)))
                rec_t.append(np.array([lo]))
                rec_st.append(sa)
            ev = _Event(kind, t0 + lo, float(sa.u[0]), float(sa.v[0]), float(sa.a[0]), t0 + hi,
                        float(sb.u[0]), axis, arc, ub)
            return arc.with_end(t0 + lo, float(sa.u[0])), ev, _mkrec(arc, ub, t0, rec_t, rec_st, record)
        if record:
            rec_t.append(tt)
            rec_st.append(st)
        tau_prev = hi_c
    u_end = ub if end_kind != "stall" else u_max
    st_end = ctx.eval_arc(arc, ub, np.array([t0 + tau_max]))
    ev = _Event(end_kind, t0 + tau_max, u_end, float(st_end.v[0]), float(st_end.a[0]), t0 + tau_max, u_end,
                arc=arc, ub=ub)
    return arc.with_end(t0 + tau_max, u_end), ev, _mkrec(arc, ub, t0, rec_t, rec_st, record)


def _mkrec(arc, ub, t0, rec_t, rec_st, record):
    if not record:
        return None
    if not rec_t:
        return _Rec(arc, ub, *(np.empty(0),) * 4)
    t = t0 + np.concatenate(rec_t)
    return _Rec(arc, ub, t, *(np.concatenate([getattr(s, n) for s in rec_st]) for n in ("u", "v", "a")))


def _refine_first(ctx, arc, ub, k, sg, mode, extra, t0, lo, hi):
    """Shrink [lo, hi] (lo feasible, hi not) onto the first violation, 32-ary search."""
    ul, uh = ctx.eval_arc(arc, ub, t0 + np.array([lo, hi])).u
    for _ in range(40):
        if hi - lo <= 4 * _EPS * max(hi, 1e-300):
            break
        ts = lo + (hi - lo) * np.arange(1, 33) / 33.0
        st = ctx.eval_arc(arc, ub, t0 + ts, bracket=(min(ul, uh), max(ul, uh)))
        bad = _violated(ctx, st, k, sg, mode, extra)
        if not bad.any():
            lo, ul = ts[-1], st.u[-1]
        else:
            j = int(np.argmax(bad))
            hi, uh = ts[j], st.u[j]
            if j > 0:
                lo, ul = ts[j - 1], st.u[j - 1]
    return lo, hi


def _run(ctx: _Ctx, t0, u0, v0, a0, mode, extra=None, record=False, log=None, max_arcs=100000):
    """Arcs with s = J+ (mode +1) or J- (mode -1) from a state, switching the control axis
    at the CASS, up to the first other event."""
    k = ctx.pick_axis(u0, v0, a0, mode)
    arcs, recs, switches = [], [], []
    stuck = 0
    for _ in range(max_arcs):
        arc, ev, rec = _scan(ctx, t0, u0, v0, a0, k, mode, extra, record)
        if arc is not None and arc.t1 > arc.t0:
            arcs.append(arc)
            stuck = 0
        else:
            stuck += 1
        if rec is not None:
            recs.append(rec)
        if ev.kind != "cass":
            return arcs, ev, recs
        if log is not None:
            log.append(("cass", ev.u))
        switches.append(ev.u)
        if len(switches) > _MAX_CHATTER and switches[-1] - switches[-_MAX_CHATTER] < 1e-3:
            ev.kind = "chatter"
            return arcs, ev, recs
        if stuck > 4:
            ev.kind = "limit"
            return arcs, ev, recs
        t0, u0, v0, a0, k = ev.t, ev.u, ev.v, ev.a, ev.axis
    raise _Fail("too many arcs", u0)


# -- refinement of extrema along recorded arcs ---------------------------------------
def _refine_extremum(ctx, recs, fun, sign):
    """Minimum (sign=+1) or maximum (sign=-1) of fun(ParamState) over recorded samples,
    refined between samples by 32-ary search.  Returns (value, rec index, time)."""
    best = (np.inf, -1, np.nan)
    for ri, r in enumerate(recs):
        if r.t.size == 0:
            continue
        f = sign * fun(ParamState(r.u, r.v, r.a, np.zeros_like(r.u)), r.arc)
        j = int(np.argmin(f))
        if f[j] < best[0]:
            best = (f[j], ri, j)
    if best[1] < 0:
        return np.nan, -1, np.nan
    _, ri, j = best
    r = recs[ri]
    lo = r.t[j - 1] if j > 0 else r.arc.t0
    hi = r.t[j + 1] if j + 1 < r.t.size else r.t[j]
    tb, fb = r.t[j], best[0]
    ulo, uhi = ctx.eval_arc(r.arc, r.ub, np.array([lo, hi])).u
    for _ in range(12):
        if hi - lo <= 4 * _EPS * max(abs(hi), 1e-300):
            break
        ts = np.linspace(lo, hi, 33)
        st = ctx.eval_arc(r.arc, r.ub, ts, bracket=(min(ulo, uhi), max(ulo, uhi)))
        f = sign * fun(st, r.arc)
        f = np.where(np.isnan(f), np.inf, f)
        j2 = int(np.argmin(f))
        if f[j2] <= fb:
            fb, tb = f[j2], ts[j2]
        lo, hi = ts[max(j2 - 1, 0)], ts[min(j2 + 1, 32)]
        ulo, uhi = st.u[max(j2 - 1, 0)], st.u[min(j2 + 1, 32)]
    return sign * fb, ri, tb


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


def _pass(ctx: _Ctx) -> PassResult:
    """The forward greedy pass from rest at u = 0 (section 3.4, steps 0-3)."""
    arcs: list[Arc] = []
    t, st = 0.0, (0.0, 0.0, 0.0)
    q_times = [0.0]
    log = []
    u_q_prev = -1.0

    def hi_margin(s, arc):
        """Distance to the upper side of the VLS along a J- arc, in jerk units: the
        smallest margin J_i -+ j_i of a bound that would mean J+ = J- (axis i's upper
        bound on s reached), counted only where a is in the upper half of [a_lo, a_hi]."""
        k, sg = arc.axis, -np.sign(arc.jerk)
        ep, em, r1 = ctx.margins(s, k, sg, -1)
        si = np.sign(r1)
        m = np.minimum(np.where(si != -1, ep, np.inf), np.where(si != 1, em, np.inf)).min(axis=-1)
        lo, hi = ctx.a_interval(s.u, s.v)
        return np.where(s.a >= 0.5 * (lo + hi), m, np.inf)

    for _ in range(_MAX_BOTTLENECKS):
        new, ev, _ = _run(ctx, t, *st, +1, log=log)
        arcs += new
        if ev.kind == "end" or _stuck_at_end(ev):
            if ev.kind != "end":
                log.append(("chatter", ev.u))
            return PassResult(ArcTiming(ctx.path, arcs, ctx.jet), log)
        if ev.kind == "chatter":
            raise _Fail(_CHATTER, ev.u)
        if ev.kind == "vls_lo":
            raise _Fail(
                "a J+ arc crosses the lower side of the VLS (the smallest feasible acceleration "
                "rises faster than the largest s can follow, e.g. before an inflection): the "
                "greedy rule has no continuation (an inflection)", ev.u)
        if ev.kind != "vls_hi":
            raise _Fail(f"the J+ trajectory ends in a {ev.kind} (v -> 0 or r' -> 0) before u = 1", ev.u)
        log.append(("vls_hi", ev.u_b))
        full = ev.arc.with_end(ev.t_b, ev.u_b)
        traj_arcs = arcs[:-1] + [full] if (new and new[-1].t0 == full.t0) else arcs + [full]
        traj = ArcTiming(ctx.path, traj_arcs, ctx.jet)

        def late(ts):
            _, e, _ = _run(ctx, ts, *_traj_state(traj, ts), -1)
            return e.kind == "vls_hi"

        t_hi = ev.t_b
        t_lo = None
        for tq in reversed(q_times):
            if late(tq):
                t_hi = tq
            else:
                t_lo = tq
                break
        if t_lo is None:
            raise _Fail("no feasible switch to J- before the VLS (even from the start)", ev.u)
        for _ in range(200):
            if t_hi - t_lo <= _BISECT_RTOL * max(t_hi, ctx.t_scale):
                break
            tm = 0.5 * (t_lo + t_hi)
            if late(tm):
                t_hi = tm
            else:
                t_lo = tm
        st_p = _traj_state(traj, t_lo)
        m_arcs, m_ev, recs = _run(ctx, t_lo, *st_p, -1, record=True)
        val, ri, t_q = _refine_extremum(ctx, recs, hi_margin, +1)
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
                raise _Fail(_CHATTER, m_ev.u)
            raise _Fail(f"the J- trajectory from the latest switch point does not touch the VLS "
                        f"(closest margin {val:.3g}, then {m_ev.kind}): no tangency point Q", st_p[0])
        r = recs[ri]
        sq = ctx.eval_arc(r.arc, r.ub, np.array([t_q]))
        u_q = float(sq.u[0])
        for a in m_arcs:
            if a.t1 <= t_q:
                arcs.append(a)
            elif a.t0 < t_q:
                arcs.append(a.with_end(t_q, u_q))
        log.append(("Q", u_q))
        if u_q <= u_q_prev + _PROGRESS_TOL:
            raise _Fail("a cascade of ever shorter bottlenecks (no progress past a tangency)", u_q)
        u_q_prev = u_q
        q_times.append(t_q)
        t, st = t_q, (u_q, float(sq.v[0]), float(sq.a[0]))
    raise _Fail("too many bottlenecks", st[0])


# -- connection -------------------------------------------------------------------------
def _connect(ctx: _Ctx, F: ArcTiming, B: ArcTiming, path: PiecewisePolyPath) -> ArcTiming:
    """Join the forward pass F and the backward pass B (on the reversed path) with a J-
    trajectory touching B from below (section 3.4 step 5, findings lesson 3)."""
    v_scale = 1.0 / ctx.t_scale

    def v_back(u):
        return B.v_at(1.0 - np.asarray(u, dtype=float))

    def gap(s, arc=None):
        return (s.v - v_back(s.u)) / v_scale

    def run(tp, record):
        return _run(ctx, tp, *_traj_state(F, tp), -1, record=record)

    def max_gap(tp):
        """Refined maximum of v - v_backward along the J- trajectory from F(tp):
        continuous and increasing in tp; its root is the connection (lesson 3)."""
        u, v, a = _traj_state(F, tp)
        g0 = float(gap(ParamState(np.array([u]), np.array([v]), np.array([a]), np.zeros(1)))[0])
        _, ev, recs = _run(ctx, tp, u, v, a, -1, record=True)
        if ev.kind == "vls_hi":
            return np.inf
        g, _, _ = _refine_extremum(ctx, recs, gap, -1)
        return max(g, g0) if np.isfinite(g) else g0

    t_lo, t_hi = 0.0, F.duration
    g_lo, g_hi = -np.inf, max_gap(t_hi)
    if not g_hi >= 0:
        raise _Fail("the forward pass ends below the backward pass", 1.0)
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
    g, ri, t_q = _refine_extremum(ctx, recs, gap, -1)
    if ri < 0 or not abs(g) < _TOUCH_TOL:
        raise _Fail(f"the connecting J- trajectory does not touch the backward pass (gap {g:.3g})", st_p[0])
    r = recs[ri]
    u_q = float(ctx.eval_arc(r.arc, r.ub, np.array([t_q])).u[0])
    arcs = _truncate(F.arcs, t_lo, st_p[0])
    for a in m_arcs:
        if a.t1 <= t_q:
            arcs.append(a)
        elif a.t0 < t_q:
            arcs.append(a.with_end(t_q, u_q))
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
    tb = np.array([p.t0 for p in plan.pieces] + [T])
    d = EDGE_SAMPLE_RTOL * T
    t = np.unique(np.clip(np.concatenate([np.linspace(0, T, n), tb - d, tb + d]), 0, T))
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


def greedy_pass(path: PiecewisePolyPath, limits: AxisLimits) -> PassResult | NoPlan:
    """The forward pass alone (steps 0-3) on ``path``; the backward pass is
    ``greedy_pass(path.reversed(), limits)``."""
    moving = path.moving_axes()
    limits.require_jerk(moving)
    try:
        with np.errstate(all="ignore"):
            return _pass(_Ctx(path, limits.jerk, moving))
    except _Fail as f:
        return NoPlan(ENGINE, f.reason, f.u)


def plan_exact(path: PiecewisePolyPath, limits: AxisLimits) -> Plan | NoPlan:
    """The paper's greedy plan (section 3.4) for ``path`` under per-axis jerk limits,
    from rest to rest, or NoPlan with the reason and the u where the rule stopped."""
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
            ctx_f = _Ctx(path, limits.jerk, moving)
            ctx_b = _Ctx(rev, limits.jerk, moving)
            try:
                F = _pass(ctx_f).timing
            except _Fail as f:
                raise _Fail("forward pass: " + f.reason, f.u)
            try:
                B = _pass(ctx_b).timing
            except _Fail as f:
                raise _Fail("backward pass: " + f.reason, None if f.u is None else 1.0 - f.u)
            timing = _connect(ctx_f, F, B, path)
    except _Fail as f:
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
