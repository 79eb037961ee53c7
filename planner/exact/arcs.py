"""Closed-form bang-bang arcs (paper section 3.2, eqs. 19-27; docs/design/exact-engine.md) and the timing law made of them.

While axis k holds j_k = sigma J_k, that axis moves as a cubic in time,

    r_k(t) = x_a + xd_a tau + xdd_a tau^2 / 2 + sigma J_k tau^3 / 6,   tau = t - t_a,

from an anchor state (t_a; x_a, xd_a, xdd_a) = (r_k, r_k' v, r_k'' v^2 + r_k' a) at the
anchor.  u(t) is the root of r_k(u) = r_k(t) on the branch where r_k' keeps one sign
(one polynomial root per evaluation, found per knot span), and then

    v = rdot_k / r_k'(u),   a = (rddot_k - r_k'' v^2) / r_k',
    s = (sigma J_k - r_k''' v^3 - 3 r_k'' v a) / r_k'          (paper eq. 5 solved for s).

Eqs. 19-27 are the same relation with u as the variable (their integration constants
C1, C2 are functions of the anchor state).  Each arc is evaluated from its own anchor,
never by accumulating, so a long plan does not drift; where r_k' -> 0 (VSC1) the cubic
simply reaches its extremum (docs/design/exact-engine.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..path import PiecewisePolyPath
from ..plan import ParamState, PlanPiece

_EPS = np.finfo(float).eps
_CHUNK = 1 << 15  # samples per chunk of a large evaluation
_FAST_MIN = 4096  # evaluations above this size start from a node table (ArcTiming._nodes)


class PathJet:
    """r, r', r'', r''' of a :class:`PiecewisePolyPath`, vectorised, one search per call.

    ``all(u)`` gives every axis; ``axis(k, u)`` gives, element by element, the axis
    ``k[i]`` at ``u[i]`` (the control axis of the arc each sample belongs to).
    """

    __slots__ = ("path", "breaks", "c", "_rows")

    def __init__(self, path: PiecewisePolyPath):
        self.path = path
        self.breaks = path.breaks
        c0 = path.coeffs
        if c0.shape[1] < 4:  # pad to degree 3 so that r''' is defined (zero)
            c0 = np.concatenate([c0, np.zeros((c0.shape[0], 4 - c0.shape[1], 3))], axis=1)
        cs = [c0]
        for _ in range(3):
            c = cs[-1]
            p = np.arange(1, c.shape[1])
            cs.append(c[:, 1:, :] * p[None, :, None])
        self.c = tuple(np.ascontiguousarray(x) for x in cs)
        m, n1, _ = c0.shape
        self._rows = np.ascontiguousarray(c0.transpose(0, 2, 1).reshape(m * 3, n1))

    def rows(self, span, k):
        """Coefficients (ascending in w = u - breaks[span]) of axis k on piece span."""
        return self._rows[np.asarray(span) * 3 + np.asarray(k)]

    def index(self, u, side="right"):
        idx = np.searchsorted(self.breaks, u, side=side) - 1
        return np.clip(idx, 0, self.breaks.size - 2)

    def all(self, u, side="right"):
        """(r, r', r'', r''') at u, each of shape u.shape + (3,)."""
        u = np.asarray(u, dtype=float)
        idx = self.index(u, side)
        w = (u - self.breaks[idx])[..., None]
        out = []
        for c in self.c:
            cc = c[idx]  # (..., deg+1, 3)
            acc = cc[..., -1, :]
            for p in range(c.shape[1] - 2, -1, -1):
                acc = acc * w + cc[..., p, :]
            out.append(acc)
        return tuple(out)

    def axis(self, k, u, side="right", nmax=3):
        """(r_k, r_k', ...) up to order nmax at u, axis k per element."""
        u = np.asarray(u, dtype=float)
        k = np.broadcast_to(np.asarray(k), u.shape)
        idx = self.index(u, side)
        w = u - self.breaks[idx]
        out = []
        for c in self.c[: nmax + 1]:
            cc = c[idx, :, k]  # (..., deg+1)
            acc = cc[..., -1]
            for p in range(c.shape[1] - 2, -1, -1):
                acc = acc * w + cc[..., p]
            out.append(acc)
        return tuple(out)

    def axis_zeros(self, k: int, nu: int = 1) -> np.ndarray:
        """Sorted u in (0, 1) where d^nu r_k / du^nu changes sign: the ends of the
        branches on which an arc controlled by axis k can run (VSC1 when nu = 1)."""
        c = self.c[nu][:, :, k]
        b = self.breaks
        h = np.diff(b)
        out = []
        c = np.concatenate([c, np.zeros((c.shape[0], max(0, 3 - c.shape[1])))], axis=1)
        if not np.any(c[:, 3:]):  # at most quadratic: the roots in closed form, all spans at once
            c0, c1, c2 = c[:, 0], c[:, 1], c[:, 2]
            disc = c1 * c1 - 4 * c0 * c2
            sq = np.sqrt(np.maximum(disc, 0.0))
            q = -0.5 * (c1 + np.where(c1 >= 0, sq, -sq))
            with np.errstate(divide="ignore", invalid="ignore"):
                cand = np.stack([q / c2, c0 / q, -c0 / c1])
            ok = np.stack([(c2 != 0) & (disc >= 0), (q != 0) & (c2 != 0) & (disc >= 0), (c2 == 0) & (c1 != 0)])
            ok &= (cand > 0) & (cand < h)
            out.extend((b[:-1][None, :] + cand)[ok].tolist())
        else:
            for i in range(c.shape[0]):
                coef = np.trim_zeros(c[i, :], "b")
                if coef.size <= 1:
                    continue
                r = np.roots(coef[::-1])
                r = r[np.abs(r.imag) <= 1e-12 * max(1.0, h[i])].real
                r = r[(r > 0) & (r < h[i])]
                out.extend((b[i] + r).tolist())
        # a zero exactly at a break counts too
        out.extend(b[1:-1][c[1:, 0] == 0.0].tolist())
        return np.unique(np.array(out, dtype=float))


def solve_monotone(fun, target, lo, hi, x0=None, max_iter=200):
    """Vectorised safeguarded Newton: x in [lo, hi] with fun(x) = target, fun monotone.

    ``fun(x, sel)`` returns (value, derivative) for the elements ``sel`` (an index array,
    or ``slice(None)`` for all).  Starts from ``x0`` or by false position; the bracket
    shrinks at every step and a Newton step leaving it is replaced by bisection, so the
    result is the root to a few ulps (or the end of the bracket the target lies beyond).
    """
    shape = np.shape(target)
    target = np.asarray(target, dtype=float).reshape(-1)
    lo = np.array(np.broadcast_to(lo, shape), dtype=float).reshape(-1)
    hi = np.array(np.broadcast_to(hi, shape), dtype=float).reshape(-1)
    allsel = slice(None)
    flo, _ = fun(lo, allsel)
    fhi, _ = fun(hi, allsel)
    orient = np.where(fhi >= flo, 1.0, -1.0)
    glo, ghi = orient * (flo - target), orient * (fhi - target)
    if x0 is None:
        with np.errstate(divide="ignore", invalid="ignore"):
            x = lo + (hi - lo) * (glo / (glo - ghi))
        x = np.where(np.isfinite(x), x, 0.5 * (lo + hi))
    else:
        x = np.asarray(x0, dtype=float).reshape(-1).copy()
    x = np.clip(x, lo, hi)
    below = ghi <= 0  # target at or beyond hi
    above = glo >= 0  # target at or before lo
    x = np.where(below, hi, np.where(above, lo, x))
    done = below | above
    small = target.size <= 512
    act = np.nonzero(~done)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return _newton_loop(fun, x, lo, hi, orient, target, done, act, small, allsel, max_iter).reshape(shape)


def _newton_loop(fun, x, lo, hi, orient, target, done, act, small, allsel, max_iter):
    for _ in range(max_iter):
        if act.size == 0:
            break
        sel = allsel if small else act
        xa, l, h, o, tg = (z[sel] for z in (x, lo, hi, orient, target))
        f, df = fun(xa, sel)
        g = o * (f - tg)
        dg = o * df
        l = np.where(g < 0, xa, l)
        h = np.where(g > 0, xa, h)
        xn = xa - g / dg
        ok = np.isfinite(xn) & (xn > l) & (xn < h)
        xn = np.where(ok, xn, 0.5 * (l + h))
        tol = 2.0 * _EPS * np.maximum(np.abs(xa), 1e-300)
        fin = (g == 0) | (np.abs(xn - xa) <= tol) | (h - l <= tol)
        xn = np.where(g == 0, xa, xn)
        if small:
            keep = ~done
            x = np.where(keep, xn, x)
            lo = np.where(keep, l, lo)
            hi = np.where(keep, h, hi)
            done = done | fin
            act = np.nonzero(~done)[0]
        else:
            x[act], lo[act], hi[act] = xn, l, h
            act = act[~fin]
    return x


def cubic(tau, x, xd, xdd, j):
    """(X, Xd, Xdd) of the axis cubic x + xd tau + xdd tau^2/2 + j tau^3/6."""
    X = x + tau * (xd + tau * (0.5 * xdd + tau * (j / 6.0)))
    Xd = xd + tau * (xdd + 0.5 * j * tau)
    Xdd = xdd + j * tau
    return X, Xd, Xdd


@dataclass(frozen=True)
class Arc:
    """One bang-bang arc: axis ``axis`` holds j = ``jerk`` (= sigma J_axis) over
    [t0, t1], u running from u0 to u1; the axis cubic is anchored at time ``ta``
    with axis position, velocity and acceleration (xa, xda, xdda)."""

    t0: float
    t1: float
    u0: float
    u1: float
    axis: int
    jerk: float
    ta: float
    xa: float
    xda: float
    xdda: float

    @classmethod
    def from_state(cls, jet: PathJet, t0, u0, v0, a0, axis, jerk, t1=None, u1=None):
        """The arc that leaves the state (u0, v0, a0) at time t0 with j_axis = jerk."""
        r0, r1, r2, _ = jet.axis(axis, np.array(u0), nmax=3)
        r0, r1, r2 = float(r0), float(r1), float(r2)
        return cls(t0, t0 if t1 is None else t1, u0, u0 if u1 is None else u1, int(axis), float(jerk),
                   t0, r0, r1 * v0, r2 * v0 * v0 + r1 * a0)

    def with_end(self, t1, u1) -> "Arc":
        return Arc(self.t0, t1, self.u0, u1, self.axis, self.jerk, self.ta, self.xa, self.xda, self.xdda)

    def with_start(self, t0, u0) -> "Arc":
        return Arc(t0, self.t1, u0, self.u1, self.axis, self.jerk, self.ta, self.xa, self.xda, self.xdda)

    def time_reversed(self, T: float) -> "Arc":
        """The same motion run backwards, t -> T - t, on the reversed path r(1 - u):
        positions unchanged, velocity and jerk change sign (docs/design/exact-engine.md, step 3)."""
        return Arc(T - self.t1, T - self.t0, 1.0 - self.u1, 1.0 - self.u0, self.axis, -self.jerk,
                   T - self.ta, self.xa, -self.xda, self.xdda)

    def shifted(self, dt: float) -> "Arc":
        return Arc(self.t0 + dt, self.t1 + dt, self.u0, self.u1, self.axis, self.jerk, self.ta + dt,
                   self.xa, self.xda, self.xdda)


def arc_states(jet: PathJet, t, ta, xa, xda, xdda, jerk, axis, ulo, uhi, u_guess=None):
    """ParamState of arcs (one per element, arrays broadcast to t) at times t.

    u is the root of r_axis(u) = X(t) in [ulo, uhi], where r_axis is monotone."""
    t = np.asarray(t, dtype=float)
    X, Xd, Xdd = cubic(t - ta, xa, xda, xdda, jerk)
    axis = np.broadcast_to(axis, t.shape).reshape(-1)
    flat = X.reshape(-1)

    def fun(u, sel):
        r0, r1 = jet.axis(axis[sel], u, nmax=1)
        return r0, r1

    u = solve_monotone(fun, flat, np.broadcast_to(ulo, t.shape).reshape(-1),
                       np.broadcast_to(uhi, t.shape).reshape(-1),
                       None if u_guess is None else np.broadcast_to(u_guess, t.shape).reshape(-1))
    u = u.reshape(t.shape)
    return _param_state(jet, axis.reshape(t.shape), u, Xd, Xdd, jerk)


def _param_state(jet, axis, u, Xd, Xdd, jerk, derivs=None):
    """v, a, s from u and the control-axis cubic (docs/design/exact-engine.md, "Arcs in closed form")."""
    if derivs is None:
        _, r1, r2, r3 = jet.axis(axis, u, nmax=3)
    else:
        r1, r2, r3 = derivs
    with np.errstate(divide="ignore", invalid="ignore"):
        v = Xd / r1
        a = (Xdd - r2 * v * v) / r1
        s = (jerk - r3 * v**3 - 3.0 * r2 * v * a) / r1
        # at the extremum of the control axis (r_k' = 0, VSC1) the quotients are 0/0.
        # Their limits: v^2 = rddot_k / r_k'', and a from j_k = r_k''' v^3 + 3 r_k'' v a
        # (the state lies on the VSC1 curve, paper eqs. 17-18); s is not determined.
        flat = np.abs(r1) <= 1e-12 * (np.abs(r2) + np.abs(r3))
        if np.any(flat):
            vf = np.sqrt(np.maximum(Xdd / r2, 0.0))
            af = (jerk - r3 * vf**3) / (3.0 * r2 * vf)
            v = np.where(flat, vf, v)
            a = np.where(flat, af, a)
            s = np.where(flat, np.nan, s)
    return ParamState(u, v, a, s)


class ArcTiming:
    """A timing law made of closed-form arcs, in time order (implements
    :class:`jerkpost.planner.plan.TimingLaw`).  Immutable; ``state`` and ``time_at`` are
    vectorised and evaluate each sample from the anchor of its own arc."""

    def __init__(self, path: PiecewisePolyPath, arcs, jet: PathJet | None = None):
        arcs = tuple(arcs)
        if not arcs:
            raise ValueError("an ArcTiming needs at least one arc")
        self._path = path
        self._jet = jet if jet is not None else PathJet(path)
        self._arcs = arcs
        self._tab = None
        f = lambda name: np.array([getattr(a, name) for a in arcs], dtype=float)  # noqa: E731
        self.t0, self.t1, self.u0, self.u1 = f("t0"), f("t1"), f("u0"), f("u1")
        self.ta, self.xa, self.xda, self.xdda, self.jerk = f("ta"), f("xa"), f("xda"), f("xdda"), f("jerk")
        self.axis = np.array([a.axis for a in arcs], dtype=int)
        for arr in (self.t0, self.t1, self.u0, self.u1, self.ta, self.xa, self.xda, self.xdda, self.jerk, self.axis):
            arr.setflags(write=False)

    @property
    def arcs(self):
        return self._arcs

    @property
    def path(self):
        return self._path

    @property
    def duration(self) -> float:
        return float(self.t1[-1])

    def pieces(self) -> tuple[PlanPiece, ...]:
        return tuple(PlanPiece(a.t0, a.t1, a.u0, a.u1, a.axis, int(np.sign(a.jerk)), "jerk") for a in self._arcs)

    def _index_t(self, t):
        return np.clip(np.searchsorted(self.t1, t, side="left"), 0, len(self._arcs) - 1)

    def state(self, t) -> ParamState:
        t = np.clip(np.asarray(t, dtype=float), self.t0[0], self.t1[-1])
        if t.size > _FAST_MIN:
            # in chunks that stay in cache: 10^6 samples in ~0.3 s instead of 0.5-1.0 s
            flat = t.reshape(-1)
            parts = [self._state_fast(flat[k:k + _CHUNK]) for k in range(0, flat.size, _CHUNK)]
            return ParamState(*(np.concatenate([getattr(q, n) for q in parts]).reshape(t.shape)
                                for n in ParamState._fields))
        i = self._index_t(t)
        return arc_states(self._jet, t, self.ta[i], self.xa[i], self.xda[i], self.xdda[i], self.jerk[i],
                          self.axis[i], self.u0[i], self.u1[i])

    def _nodes(self):
        """Node table for large evaluations: arc ends, knots and 16 times per arc, with
        their exact states; it only supplies starting guesses (cubic Hermite in t)."""
        if self._tab is None:
            ts = [np.linspace(a.t0, a.t1, 17) for a in self._arcs]
            b = self._jet.breaks
            kn = b[(b > self.u0[0]) & (b < self.u1[-1])]
            if kn.size:
                ts.append(np.concatenate([self._time_at(c)[0] for c in np.array_split(kn, int(np.ceil(kn.size / _FAST_MIN)))]))
            tn = np.unique(np.concatenate(ts))
            st = self._state_slow(tn)
            mid = 0.5 * (tn[1:] + tn[:-1])
            span = self._jet.index(0.5 * (st.u[1:] + st.u[:-1]))
            self._tab = (tn, st.u, st.v, self._index_t(mid), span)
        return self._tab

    def _state_slow(self, t):
        out = [self.state(c) for c in np.array_split(t, int(np.ceil(t.size / _FAST_MIN)))]
        return ParamState(*(np.concatenate([getattr(o, n) for o in out]) for n in ("u", "v", "a", "s")))

    def _state_fast(self, t):
        tn, un, vn, arc_of, span_of = self._nodes()
        shape = t.shape
        t = t.reshape(-1)
        j = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, tn.size - 2)
        h = tn[j + 1] - tn[j]
        x = (t - tn[j]) / h
        x2, x3 = x * x, x * x * x
        u = ((2 * x3 - 3 * x2 + 1) * un[j] + (x3 - 2 * x2 + x) * h * vn[j]
             + (-2 * x3 + 3 * x2) * un[j + 1] + (x3 - x2) * h * vn[j + 1])
        lo, hi = un[j], un[j + 1]
        u = np.clip(u, lo, hi)
        i = arc_of[j]
        ax, jk = self.axis[i], self.jerk[i]
        X, Xd, Xdd = cubic(t - self.ta[i], self.xa[i], self.xda[i], self.xdda[i], jk)
        # node intervals never straddle a knot: one polynomial per sample, gathered once
        sp = span_of[j]
        cc = self._jet.rows(sp, ax)  # (n, deg + 1), ascending powers of w = u - break
        base = self._jet.breaks[sp]
        deg = cc.shape[1] - 1
        with np.errstate(divide="ignore", invalid="ignore"):
            for _ in range(2):  # Newton on r_axis(u) = X(t) from the Hermite guess (error ~1e-9)
                w = u - base
                r0, r1 = cc[:, deg], np.zeros_like(u)
                for p in range(deg - 1, -1, -1):
                    r1 = r1 * w + r0
                    r0 = r0 * w + cc[:, p]
                un_ = np.clip(u - (r0 - X) / r1, lo, hi)
                step = np.abs(un_ - u)
                u = np.where(np.isfinite(un_), un_, u)
            free = (u > lo) & (u < hi)  # a step stopped by the clip is no convergence
        bad = ~((step <= 8 * _EPS * np.maximum(np.abs(u), 1e-300)) & (free | (step == 0) & (np.abs(r0 - X) <= 8 * _EPS * (np.abs(X) + np.abs(r0)))))
        if np.any(bad):  # slow, bracketed, where Newton has not settled (r_k' -> 0)
            ib = np.nonzero(bad)[0]
            u[ib] = arc_states(self._jet, t[ib], self.ta[i[ib]], self.xa[i[ib]], self.xda[i[ib]],
                               self.xdda[i[ib]], jk[ib], ax[ib], lo[ib], hi[ib]).u
        w = u - base
        d0, d1, d2, d3 = cc[:, deg], np.zeros_like(u), np.zeros_like(u), np.zeros_like(u)
        for p in range(deg - 1, -1, -1):  # value and three derivatives by Horner
            d3 = d3 * w + 3 * d2
            d2 = d2 * w + 2 * d1
            d1 = d1 * w + d0
            d0 = d0 * w + cc[:, p]
        st = _param_state(self._jet, ax, u, Xd, Xdd, jk, (d1, d2, d3))
        return ParamState(*(z.reshape(shape) for z in st))

    def v_at(self, u) -> np.ndarray:
        """Parametric velocity v at parameter u: rdot_k(time_at(u)) / r_k'(u)."""
        u = np.clip(np.asarray(u, dtype=float), self.u0[0], self.u1[-1])
        t, i = self._time_at(u)
        _, Xd, _ = cubic(t - self.ta[i], self.xa[i], self.xda[i], self.xdda[i], self.jerk[i])
        r1 = self._jet.axis(self.axis[i], u, nmax=1)[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(Xd == 0, 0.0, Xd / r1)

    def time_at(self, u) -> np.ndarray:
        """Time at which the motion passes u (paper section 5: k dt = int du / v), the
        root of the control-axis cubic X(tau) = r_axis(u) on the arc holding u."""
        u = np.clip(np.asarray(u, dtype=float), self.u0[0], self.u1[-1])
        return self._time_at(u)[0]

    def _time_at(self, u):
        if u.size > _FAST_MIN:
            return self._time_at_fast(u)
        i = np.clip(np.searchsorted(self.u1, u, side="left"), 0, len(self._arcs) - 1)
        target = self._jet.axis(self.axis[i], u, nmax=0)[0]
        ta, xa, xda, xdda, jk = self.ta[i], self.xa[i], self.xda[i], self.xdda[i], self.jerk[i]
        flat = [np.asarray(z, dtype=float).reshape(-1) for z in (ta, xa, xda, xdda, jk)]

        def fun(t, sel):
            X, Xd, _ = cubic(t - flat[0][sel], flat[1][sel], flat[2][sel], flat[3][sel], flat[4][sel])
            return X, Xd

        tt = solve_monotone(fun, np.asarray(target).reshape(-1), self.t0[i].reshape(-1), self.t1[i].reshape(-1))
        return tt.reshape(u.shape), i

    def _time_at_fast(self, u):
        tn, un, vn, arc_of, _ = self._nodes()
        shape = u.shape
        u = u.reshape(-1)
        j = np.clip(np.searchsorted(un, u, side="right") - 1, 0, un.size - 2)
        i = arc_of[j]
        lo, hi = tn[j], tn[j + 1]
        du = un[j + 1] - un[j]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(du > 0, lo + (hi - lo) * (u - un[j]) / du, lo)
        target = self._jet.axis(self.axis[i], u, nmax=0)[0]
        ta, xa, xda, xdda, jk = self.ta[i], self.xa[i], self.xda[i], self.xdda[i], self.jerk[i]
        step = np.full(u.shape, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            for _ in range(4):  # Newton on the control-axis cubic X(t) = r_axis(u)
                X, Xd, _ = cubic(t - ta, xa, xda, xdda, jk)
                tn_ = np.clip(t - (X - target) / Xd, lo, hi)
                step = np.abs(tn_ - t)
                t = np.where(np.isfinite(tn_), tn_, t)
            X, Xd, _ = cubic(t - ta, xa, xda, xdda, jk)
        bad = ~((step <= 8 * _EPS * np.maximum(np.abs(t), 1e-300))
                & (np.abs(X - target) <= 16 * _EPS * (np.abs(target) + np.abs(xa))))
        if np.any(bad):  # slow, bracketed (near v = 0 the cubic has a multiple root)
            ib = np.nonzero(bad)[0]

            def fun(tt, sel):
                k = ib[sel]
                X, Xd, _ = cubic(tt - ta[k], xa[k], xda[k], xdda[k], jk[k])
                return X, Xd

            t[ib] = solve_monotone(fun, target[ib], lo[ib], hi[ib])
        return t.reshape(shape), i.reshape(shape)
