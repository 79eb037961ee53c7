"""Running the paper's arcs to their events (section 3.2): the machinery under the
greedy passes of :mod:`.greedy`.

An *arc* holds one control axis k at j_k = sigma J_k (s = J+ or J-), in closed form
(:mod:`.arcs`).  :func:`scan_arc` runs one arc from a state to its first event; the
events are, in jerk units (never divided by r_k': docs/design/exact-engine.md):

* ``cass``: another axis reaches its bound on the same side: the control axis switches
  (the CASS, section 3.2);
* ``vls_hi`` / ``vls_lo``: an axis reaches its bound on the other side: J+ = J-, the
  trajectory reaches the upper or lower side of the VLS (section 3.3; which side is read
  off :func:`.vls.accel_interval`);
* ``end`` (u = 1), ``branch`` (r_k' = 0 ahead: the control axis's branch ends), ``stall``
  (v -> 0), ``extra`` (a caller's own predicate), ``limit`` (no finite margin).

Events are found on samples (every knot span, several per span, and uniform in time) and
refined to rounding by a 32-ary search on "some bound is broken"; an event at a knot
(VSC2) restarts exactly on the knot.  :func:`run_arcs` chains arcs across the CASS up to
the first other event; :func:`refine_extremum` refines a minimum or maximum of any
function of the state along recorded arcs (the tangency Q, the connection's gap).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..path import PiecewisePolyPath
from ..plan import ParamState
from ..tolerances import EVENT_RTOL
from .arcs import Arc, PathJet, arc_states, cubic, solve_monotone
from .vls import accel_interval, jerk_drift, s_bounds

_EPS = np.finfo(float).eps
_N_UNIFORM = 64  # uniform-in-time samples per arc (catches events near a stall)
_MIN_PER_ARC = 64  # at least this many u-samples per arc
_SUB_PER_SPAN = 4  # u-samples per knot span
_CHUNK = 1024  # samples evaluated at once while scanning an arc
_MAX_CHATTER = 12  # CASS switches within 1e-3 in u before the run is declared sliding


class NoContinuation(Exception):
    """Internal: the rule has no continuation; carries NoPlan's reason and u."""

    def __init__(self, reason, u=None):
        super().__init__(reason)
        self.reason, self.u = reason, u


class ScanBudget:
    """A bound on the arcs one plan may scan (both passes and the connection share it):
    past it the rule stops with :class:`NoContinuation`.  Counting work, not time, keeps
    the outcome the same on every machine."""

    def __init__(self, limit: int | None = None):
        self.limit, self.used = limit, 0

    def spend(self, u) -> None:
        self.used += 1
        if self.limit is not None and self.used > self.limit:
            raise NoContinuation(f"more than {self.limit} arcs scanned (the work budget)", float(u))


@dataclass
class Event:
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
class ArcRecord:
    """Samples of one arc: times, states."""

    arc: Arc
    ub: float
    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray


class ArcContext:
    """A path prepared for planning: jet, active axes and their limits."""

    def __init__(self, path: PiecewisePolyPath, J: np.ndarray, moving: np.ndarray,
                 budget: ScanBudget | None = None):
        self.budget = ScanBudget() if budget is None else budget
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
            raise NoContinuation("no axis has a tangent component here (r'(u) = 0)", float(u))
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


def _tau_of_u(ctx: ArcContext, arc: Arc, u, tau_max):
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


def _arc_extent(ctx: ArcContext, arc: Arc, u0: float, k: int, sg: float, mode: int):
    """How far the arc can run: (tau_max, end kind, u at the end of its branch ub).  The
    control axis's branch ends at the next zero of r_k' (or u = 1); the arc ends where
    the axis cubic reaches the branch end, or earlier where |r_k'| v falls to 0 (stall)."""
    z = ctx.zeros[k]
    z = z[z > u0]
    ub = float(z[0]) if z.size and z[0] < 1.0 - 1e-10 else 1.0
    x_end = float(ctx.jet.axis(k, np.array(ub), nmax=0)[0])
    tau_stall = _stall_time(sg * arc.xda, sg * arc.xdda, mode * ctx.J[k])
    tau_reach = _reach_time(arc, sg, x_end, tau_stall, ctx.t_scale)
    if tau_reach <= tau_stall:
        return tau_reach, ("end" if ub == 1.0 else "branch"), ub
    return tau_stall, "stall", ub


def _sample_us(ctx: ArcContext, u0: float, u_max: float) -> np.ndarray:
    """u-samples of an arc: every knot span, _SUB_PER_SPAN per span and at least
    _MIN_PER_ARC per arc, clustered towards the end of the branch (r_k' -> 0: VSC1),
    where events crowd."""
    b = ctx.jet.breaks
    nodes = np.concatenate([[u0], b[(b > u0) & (b < u_max)], [u_max]])
    nsub = max(_SUB_PER_SPAN, int(np.ceil(_MIN_PER_ARC / (nodes.size - 1))))
    frac = np.arange(1, nsub + 1) / nsub
    us = (nodes[:-1, None] + np.diff(nodes)[:, None] * frac[None, :]).reshape(-1)
    us = np.concatenate([us, u_max - (u_max - u0) * 2.0 ** -np.arange(1, 48)])
    return np.unique(us[us > u0])


def _first_event(ctx, arc, ub, k, sg, mode, extra, t0, tau_max, tt, st, tau_prev):
    """The first sample of ``tt`` (times after t0) that breaks a bound, refined onto the
    event: (event, index of that sample), or None when every sample is feasible."""
    bad = _violated(ctx, st, k, sg, mode, extra)
    if not bad.any():
        return None
    j = int(np.argmax(bad))
    lo, hi = _refine_first(ctx, arc, ub, k, sg, mode, extra, t0, tt[j - 1] if j > 0 else tau_prev, tt[j])
    sa = ctx.eval_arc(arc, ub, np.array([t0 + lo]))
    sb = ctx.eval_arc(arc, ub, np.array([t0 + hi]))
    b = ctx.jet.breaks
    kn = b[(b > min(sa.u[0], sb.u[0]) - 4 * _EPS) & (b <= max(sa.u[0], sb.u[0]) + 4 * _EPS)]
    if kn.size:  # the event is a knot (VSC2): restart exactly on it, right side
        knot = float(kn[0])
        lo = float(_tau_of_u(ctx, arc, np.array([knot]), tau_max)[0])
        sa = ctx.eval_arc(arc, ub, np.array([t0 + lo]), bracket=(knot, knot))
    kind, axis = _classify(ctx, sb, k, sg, mode, extra)
    ev = Event(kind, t0 + lo, float(sa.u[0]), float(sa.v[0]), float(sa.a[0]), t0 + hi, float(sb.u[0]), axis,
               arc, ub)
    return ev, j, lo, sa


def scan_arc(ctx: ArcContext, t0, u0, v0, a0, k, mode, extra=None, record=False):
    """Run one arc (axis k, s = J+ if mode = +1 else J-) from a state to its first event.

    Returns (arc truncated at the last feasible time, event, record or None)."""
    ctx.budget.spend(u0)
    r1k = float(ctx.jet.axis(k, np.array(u0), nmax=1)[1])
    sg = float(np.sign(r1k))
    if sg == 0:
        return None, Event("branch", t0, u0, v0, a0, t0, u0), None
    arc = Arc.from_state(ctx.jet, t0, u0, v0, a0, k, mode * sg * ctx.J[k])
    tau_max, end_kind, ub = _arc_extent(ctx, arc, u0, k, sg, mode)
    if not np.isfinite(tau_max):
        raise NoContinuation("an arc runs without end (no stall, no path end)", u0)
    if tau_max <= 0.0:
        ev = Event(end_kind, t0, u0, v0, a0, t0, u0, arc=arc, ub=ub)
        return arc.with_end(t0, u0), ev, (ArcRecord(arc, ub, *(np.empty(0),) * 4) if record else None)
    u_max = float(ctx.eval_arc(arc, ub, np.array([t0 + tau_max])).u[0]) if end_kind == "stall" else ub
    us = _sample_us(ctx, u0, u_max)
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
        hit = _first_event(ctx, arc, ub, k, sg, mode, extra, t0, tau_max, tt, st, tau_prev)
        if hit is not None:
            ev, j, lo, sa = hit
            if record:
                rec_t += [tt[:j], np.array([lo])]
                rec_st += [ParamState(*(x[:j] for x in st)), sa]
            return arc.with_end(ev.t, ev.u), ev, _mkrec(arc, ub, t0, rec_t, rec_st, record)
        if record:
            rec_t.append(tt)
            rec_st.append(st)
        tau_prev = hi_c
    u_end = ub if end_kind != "stall" else u_max
    st_end = ctx.eval_arc(arc, ub, np.array([t0 + tau_max]))
    ev = Event(end_kind, t0 + tau_max, u_end, float(st_end.v[0]), float(st_end.a[0]), t0 + tau_max, u_end,
               arc=arc, ub=ub)
    return arc.with_end(t0 + tau_max, u_end), ev, _mkrec(arc, ub, t0, rec_t, rec_st, record)


def _mkrec(arc, ub, t0, rec_t, rec_st, record):
    if not record:
        return None
    if not rec_t:
        return ArcRecord(arc, ub, *(np.empty(0),) * 4)
    t = t0 + np.concatenate(rec_t)
    return ArcRecord(arc, ub, t, *(np.concatenate([getattr(s, n) for s in rec_st]) for n in ("u", "v", "a")))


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


def run_arcs(ctx: ArcContext, t0, u0, v0, a0, mode, extra=None, record=False, log=None, max_arcs=100000):
    """Arcs with s = J+ (mode +1) or J- (mode -1) from a state, switching the control axis
    at the CASS, up to the first other event."""
    k = ctx.pick_axis(u0, v0, a0, mode)
    arcs, recs, switches = [], [], []
    stuck = 0
    for _ in range(max_arcs):
        arc, ev, rec = scan_arc(ctx, t0, u0, v0, a0, k, mode, extra, record)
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
    raise NoContinuation("too many arcs", u0)


# -- refinement of extrema along recorded arcs ---------------------------------------
def refine_extremum(ctx, recs, fun, sign):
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
