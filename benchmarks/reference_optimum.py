"""Reference optimum: minimum-time rest-to-rest timing by direct transcription.

An independent check of the planning engines (issues 3 and 4).  It shares only the
curve (:class:`jerkpost.planner.path.PiecewisePolyPath`) and the limit objects
(:mod:`jerkpost.planner.limits`) with them; the solver imports no engine.  A development
tool, not a runtime dependency: it needs CasADi (``pip install casadi``, which ships
IPOPT with MUMPS).

Method (docs/design/exact-engine.md, "Answers known in advance")
----------------------------------------------------
The path is cut into *phases* at every knot (VSC2, where r''' jumps) and at every
feed-block boundary.  Each phase p has a free duration T_p and a uniform time grid of
n_p steps; its first and last nodes sit exactly at the phase's ends in u.  The
parametric jerk s = d3u/dt3 is continuous and piecewise linear in time inside a
phase and may jump at a phase boundary (where u, v and a are continuous), as the
optimum's does where r''' jumps.  Over a step of length h, with s0, s1 the jerks at
its ends and ds = s1 - s0, the state is integrated exactly::

    a(tau) = a0 + s0 tau + ds tau^2 / (2h)
    v(tau) = v0 + a0 tau + s0 tau^2 / 2 + ds tau^3 / (6h)
    u(tau) = u0 + v0 tau + a0 tau^2 / 2 + s0 tau^3 / 6 + ds tau^4 / (24h)

The limits hold at every node (at a phase boundary with both one-sided r''' and s)
and at the midpoint of every step:

* axis jerk      |r_k''' v^3 + 3 r_k'' v a + r_k' s| <= J_k      (paper eqs. 5, 7)
* axis velocity  |r_k' v| <= V_k
* axis accel.    |r_k'' v^2 + r_k' a| <= A_k
* feed           |r'(u)| v <= F(u), F piecewise constant over u; at a block
                 boundary the lower of the two feeds holds
                 (:class:`jerkpost.planner.limits.PathConstraints` semantics)
* chord error    v^2 |r'|^2 Ts^2 kappa / 8 <= delta, kappa = |r' x r''| / |r'|^3

with v = a = 0 at u = 0 and u = 1 (paper eq. 8); the objective is T = sum T_p
(eq. 6).  Inside a phase the path is one polynomial, so no piece search is needed.
The problem is scaled by a feasible initial duration T0 (every constraint O(1)) and
solved by IPOPT from a feasible start: one rest-to-rest quintic u(t) over the whole
path, slowed until it meets every limit.

The transcription bounds the optimum neither from above nor from below (the limits
hold at 2N + 1 points only; the jerk is restricted to piecewise linear), and its error
falls roughly with h^2: :func:`extrapolated_reference` solves on several grids, each
refining every phase by the same integer factor m, and fits T(m) = T* + c / m^2.
Where the optimum's jerk jumps inside a phase (a J+ to J- switch, the entry into a
velocity or acceleration arc), a continuous piecewise-linear jerk needs a ramp whose
cost depends on where the switch falls between two nodes, so T(m) m^2 wobbles by
tens of percent from grid to grid.  ``extrapolated_reference`` therefore finds these
jumps in a first coarse solve (:func:`find_switches`) and makes each one a *free*
phase boundary (u there is a variable, within two coarse steps of the jump; s may
jump), which on the paper's example makes T(m) m^2 constant to three digits.
``ReferenceResult.T_feasible`` is an upper bound: the grid solution slowed uniformly
in time until its densely sampled overshoot between the check points is gone.

``python benchmarks/reference_optimum.py`` runs the curve set of
``benchmarks/curves.py`` and prints the table of docs/results/reference-optimum.md, with T_engine / T_reference for
the engines that exist (``jerkpost.planner.exact.greedy.plan_exact``, ``jerkpost.planner.robust.engine.plan_robust``);
the engines are imported in the table runner only, never by the solver.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import time
import traceback
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

_HERE = Path(__file__).resolve().parent
if __package__ in (None, ""):
    sys.path.insert(0, str(_HERE.parent))
    sys.path.insert(0, str(_HERE))

from jerkpost.planner.limits import AxisLimits, PathConstraints  # noqa: E402
from jerkpost.planner.path import PiecewisePolyPath  # noqa: E402

#: Axes whose extent and tangent stay below this fraction of the largest do not move.
STILL_AXIS_RTOL = 1e-12

#: Default grids (total steps) for the extrapolation: multiples of their gcd, 100.
DEFAULT_GRIDS = (200, 300, 400, 600, 800)

#: IPOPT's tolerance (on the scaled problem: T and every constraint are O(1)).
_TOL = 1e-10

#: Expand the NLP to CasADi SX before solving (faster iterations, slower set-up).
EXPAND = True


# ----------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReferenceResult:
    """One transcription solve, physical units.

    The arrays hold every node of every phase in time order; a node at a phase
    boundary appears twice (end of one phase, start of the next): same t, u, v, a,
    the two one-sided jerks s.  ``phase_offsets[p]`` is the index of phase p's first
    node (``phase_offsets[-1]`` = number of nodes).  ``status`` is IPOPT's return
    status; ``success`` is True when it converged.  ``max_violation`` maps each limit
    kind to max(|value| / limit) - 1 found by sampling every step densely between the
    nodes (positive where the grid solution overshoots between check points: an
    amount that falls with h^2).
    """

    T: float
    t: np.ndarray
    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    s: np.ndarray
    status: str
    success: bool
    n_steps: int
    phase_steps: tuple[int, ...]
    phase_offsets: tuple[int, ...]
    solve_seconds: float
    iterations: int
    max_violation: dict = field(default_factory=dict)

    @property
    def T_feasible(self) -> float:
        """An upper bound on the optimum: this grid solution slowed uniformly in time
        (u(t / lam): velocities scale by 1 / lam, accelerations 1 / lam^2, jerks
        1 / lam^3) until its densely sampled overshoot is gone, T lam."""
        power = {"jerk": 3, "velocity": 1, "acceleration": 2, "feed": 1, "chord": 2}
        lam = max([1.0] + [(1.0 + max(w, 0.0)) ** (1.0 / power[k]) for k, w in self.max_violation.items()])
        return float(self.T * lam)

    @property
    def phase_durations(self) -> np.ndarray:
        o = self.phase_offsets
        return np.array([self.t[o[p + 1] - 1] - self.t[o[p]] for p in range(len(o) - 1)])

    def dense(self, per_step: int = 16):
        """(t, u, v, a, s) sampled ``per_step`` times per step with the exact step
        integration (jerk linear in time), phase by phase."""
        return _dense_all(self.t, self.u, self.v, self.a, self.s, self.phase_offsets, per_step)


@dataclass(frozen=True)
class ExtrapolatedReference:
    """Solves on several grids and their extrapolation to h -> 0.

    ``T`` extrapolates T(m) = T* + c / m^2 (m: refinement factor of every phase);
    ``T``, ``error`` and ``order`` as in :func:`extrapolate` (order: a check that
    the error does fall like h^2).  ``grids`` are the
    total step counts actually used.  Unpacks as ``T, error, {N: T_N}``.
    """

    T: float
    error: float
    grids: tuple[int, ...]
    T_grid: tuple[float, ...]
    order: float
    results: tuple[ReferenceResult, ...]
    #: free switch boundaries (u_lo, u, u_hi) added after the first solve
    switches: tuple = ()

    @property
    def success(self) -> bool:
        return all(r.success for r in self.results)

    @property
    def best(self) -> ReferenceResult:
        """The finest grid's solution."""
        return self.results[-1]

    def __iter__(self):
        return iter((self.T, self.error, dict(zip(self.grids, self.T_grid))))


# ----------------------------------------------------------------------------------
# exact step integration (jerk linear in time), numpy
# ----------------------------------------------------------------------------------
def _step_state(u0, v0, a0, s0, s1, h, tau):
    """State at tau into a step of length h whose jerk runs linearly s0 -> s1."""
    ds = s1 - s0
    a = a0 + s0 * tau + ds * tau**2 / (2 * h)
    v = v0 + a0 * tau + s0 * tau**2 / 2 + ds * tau**3 / (6 * h)
    u = u0 + v0 * tau + a0 * tau**2 / 2 + s0 * tau**3 / 6 + ds * tau**4 / (24 * h)
    s = s0 + ds * tau / h
    return u, v, a, s


def _dense_phase(t, u, v, a, s, per_step):
    h = np.diff(t)[:, None]
    tau = h * (np.arange(per_step)[None, :] / per_step)
    uu, vv, aa, ss = _step_state(u[:-1, None], v[:-1, None], a[:-1, None], s[:-1, None], s[1:, None], h, tau)
    tt = t[:-1, None] + tau
    return [np.concatenate([x.ravel(), [last[-1]]]) for x, last in ((tt, t), (uu, u), (vv, v), (aa, a), (ss, s))]


def _dense_all(t, u, v, a, s, offsets, per_step):
    parts = [
        _dense_phase(*(x[offsets[p] : offsets[p + 1]] for x in (t, u, v, a, s)), per_step)
        for p in range(len(offsets) - 1)
    ]
    return tuple(np.concatenate([pt[i] for pt in parts]) for i in range(5))


# ----------------------------------------------------------------------------------
# problem data
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Problem:
    path: PiecewisePolyPath
    jerk_axes: tuple[int, ...]
    vel_axes: tuple[int, ...]
    acc_axes: tuple[int, ...]
    J: np.ndarray
    V: np.ndarray
    A: np.ndarray
    feed_bounds: np.ndarray  # (B + 1,) feed-block boundaries in u
    feed: np.ndarray  # (B,) feed per block (inf: none)
    chord: float | None  # 8 delta / Ts^2: the cap on v^2 |r' x r''| / |r'|
    bounds: np.ndarray  # (P + 1,) phase boundaries in u (knots and feed boundaries)
    piece: np.ndarray  # (P,) path piece of each phase
    phase_feed: np.ndarray  # (P,) feed cap in each phase
    #: (P + 1,) range of u allowed for each phase boundary: equal to ``bounds`` at
    #: knots and feed boundaries, an interval at a free switch boundary
    free_lo: np.ndarray = None
    free_hi: np.ndarray = None

    def __post_init__(self):
        if self.free_lo is None:
            object.__setattr__(self, "free_lo", self.bounds.copy())
            object.__setattr__(self, "free_hi", self.bounds.copy())

    @property
    def free(self) -> np.ndarray:
        return self.free_hi > self.free_lo

    @property
    def has_feed(self) -> bool:
        return bool(np.isfinite(self.feed).any())


def _moving_axes(path: PiecewisePolyPath) -> np.ndarray:
    uu = np.union1d(np.linspace(0.0, 1.0, 257), path.breaks)
    pts = path(uu)
    ext = pts.max(axis=0) - pts.min(axis=0)
    d1 = np.abs(path(uu, 1)).max(axis=0)
    scale = max(ext.max(), d1.max(), 1e-300)
    return (ext > STILL_AXIS_RTOL * scale) | (d1 > STILL_AXIS_RTOL * scale)


def _problem(path, limits: AxisLimits, constraints: PathConstraints | None) -> _Problem:
    if not isinstance(path, PiecewisePolyPath):
        raise TypeError("path must be a jerkpost.planner.path.PiecewisePolyPath")
    if not isinstance(limits, AxisLimits):
        raise TypeError("limits must be a jerkpost.planner.limits.AxisLimits")
    moving = _moving_axes(path)
    if not moving.any():
        raise ValueError("the path does not move")
    limits.require_jerk(moving)
    axes = {
        name: tuple(int(k) for k in range(3) if moving[k] and np.isfinite(arr[k]))
        for name, arr in (("j", limits.jerk), ("v", limits.velocity), ("a", limits.acceleration))
    }
    fb, ff = np.array([0.0, 1.0]), np.array([np.inf])
    chord = None
    if constraints is not None:
        if constraints.feed is not None:
            b = np.asarray(constraints.feed_breaks, float)
            f = np.asarray(constraints.feed, float)
            keep = np.diff(b) > 0  # empty blocks hold no motion
            lo, f = b[:-1][keep], f[keep]
            kb, kf = [0.0], [f[0]]
            for bi, fi in zip(lo[1:], f[1:]):
                if fi != kf[-1]:  # merge neighbours of equal feed
                    kb.append(float(bi))
                    kf.append(float(fi))
            fb, ff = np.array(kb + [1.0]), np.array(kf)
        if constraints.chord_error is not None:
            chord = 8.0 * constraints.chord_error / constraints.period**2
    bounds = np.union1d(path.breaks, fb)
    # merge boundaries closer than 1e-12 (a feed break on a knot)
    keep = np.concatenate([[True], np.diff(bounds) > 1e-12])
    bounds = bounds[keep]
    bounds[-1] = 1.0
    mid = 0.5 * (bounds[:-1] + bounds[1:])
    piece = path.piece_index(mid)
    blk = np.clip(np.searchsorted(fb, mid, side="right") - 1, 0, ff.size - 1)
    return _Problem(
        path=path,
        jerk_axes=axes["j"],
        vel_axes=axes["v"],
        acc_axes=axes["a"],
        J=np.asarray(limits.jerk, float),
        V=np.asarray(limits.velocity, float),
        A=np.asarray(limits.acceleration, float),
        feed_bounds=fb,
        feed=ff,
        chord=chord,
        bounds=bounds,
        piece=piece,
        phase_feed=ff[blk],
    )


def _feed_at(pb: _Problem, u):
    """Feed cap at u; at a block boundary the lower of the two neighbouring feeds."""
    u = np.asarray(u, float)
    n = pb.feed.size
    right = np.clip(np.searchsorted(pb.feed_bounds, u, side="right") - 1, 0, n - 1)
    left = np.clip(np.searchsorted(pb.feed_bounds, u, side="left") - 1, 0, n - 1)
    return np.minimum(pb.feed[right], pb.feed[left])


def _ratios(pb: _Problem, u, v, a, s, side="right"):
    """|value| / limit for every limit kind (numpy, physical units): dict of arrays."""
    r1, r2, r3 = (pb.path(u, nu, side=side) for nu in (1, 2, 3))
    vv, aa, ss = v[..., None], a[..., None], s[..., None]
    out = {}
    if pb.jerk_axes:
        j = r3 * vv**3 + 3 * r2 * vv * aa + r1 * ss
        out["jerk"] = np.abs(j[..., pb.jerk_axes]) / pb.J[list(pb.jerk_axes)]
    if pb.vel_axes:
        out["velocity"] = np.abs(r1 * vv)[..., pb.vel_axes] / pb.V[list(pb.vel_axes)]
    if pb.acc_axes:
        acc = r2 * vv**2 + r1 * aa
        out["acceleration"] = np.abs(acc[..., pb.acc_axes]) / pb.A[list(pb.acc_axes)]
    speed = np.linalg.norm(r1, axis=-1) * np.abs(v)
    if pb.has_feed:
        out["feed"] = speed / _feed_at(pb, u)
    if pb.chord is not None:
        cr = np.linalg.norm(np.cross(r1, r2), axis=-1)
        n1 = np.maximum(np.linalg.norm(r1, axis=-1), 1e-300)
        out["chord"] = v**2 * cr / n1 / pb.chord
    return out


def _violations(pb: _Problem, t, u, v, a, s, offsets, per_step=16):
    """max(|value| / limit) - 1 per limit kind, sampled densely inside every step,
    each phase evaluated on its own piece (at the phase's end: the left side)."""
    worst: dict[str, float] = {}
    for p in range(len(offsets) - 1):
        sl = slice(offsets[p], offsets[p + 1])
        uu, vv, aa, ss = _dense_phase(t[sl], u[sl], v[sl], a[sl], s[sl], per_step)[1:]
        uu = np.clip(uu, u[sl][0], u[sl][-1])
        end = np.zeros(uu.shape, bool)
        end[-1] = True
        for mask, side in ((~end, "right"), (end, "left")):
            if mask.any():
                for k, r in _ratios(pb, uu[mask], vv[mask], aa[mask], ss[mask], side=side).items():
                    worst[k] = max(worst.get(k, -np.inf), float(np.max(r)))
    return {k: w - 1.0 for k, w in worst.items()}


# ----------------------------------------------------------------------------------
# initial guess: one rest-to-rest quintic over the whole path, slowed until feasible
# ----------------------------------------------------------------------------------
def _quintic(sig):
    q = 10 * sig**3 - 15 * sig**4 + 6 * sig**5
    q1 = 30 * sig**2 - 60 * sig**3 + 30 * sig**4
    q2 = 60 * sig - 180 * sig**2 + 120 * sig**3
    q3 = 60 - 360 * sig + 360 * sig**2
    return q, q1, q2, q3


def _quintic_time(pb: _Problem) -> float:
    """Duration at which u(t) = q(t / T) meets every limit (q the quintic)."""
    sig = np.linspace(0.0, 1.0, 4001)
    q, q1, q2, q3 = _quintic(sig)
    r = _ratios(pb, q, q1, q2, q3)  # duration 1: ratios scale as T^-3, -1, -2, -1, -2
    power = {"jerk": 3, "velocity": 1, "acceleration": 2, "feed": 1, "chord": 2}
    return float(max(np.max(r[k]) ** (1.0 / power[k]) for k in r))


def _quintic_sigma_at(u):
    """sigma with q(sigma) = u (q monotone on [0, 1])."""
    sig = np.linspace(0.0, 1.0, 20001)
    return np.interp(u, _quintic(sig)[0], sig)


def _quintic_guess(pb: _Problem, steps, T):
    sb = _quintic_sigma_at(pb.bounds)
    sb[0], sb[-1] = 0.0, 1.0
    out = [[] for _ in range(5)]
    for p, n in enumerate(steps):
        sig = np.linspace(sb[p], sb[p + 1], n + 1)
        q, q1, q2, q3 = _quintic(sig)
        q[0], q[-1] = pb.bounds[p], pb.bounds[p + 1]
        for lst, x in zip(out, (T * sig, q, q1 / T, q2 / T**2, q3 / T**3)):
            lst.append(x)
    return tuple(np.concatenate(x) for x in out)


def _warm_guess(prev: ReferenceResult, steps):
    """Interpolate a previous solution (same phases) onto new grids, in time."""
    o = prev.phase_offsets
    out = [[] for _ in range(5)]
    for p, n in enumerate(steps):
        sl = slice(o[p], o[p + 1])
        t_old = prev.t[sl]
        t_new = np.linspace(t_old[0], t_old[-1], n + 1)
        out[0].append(t_new)
        for lst, src in zip(out[1:], (prev.u, prev.v, prev.a, prev.s)):
            lst.append(np.interp(t_new, t_old, src[sl]))
    return tuple(np.concatenate(x) for x in out)


def _boundary_times(prev: ReferenceResult, u_bounds) -> np.ndarray:
    """Times at which a previous solution passes the given u (monotone in t)."""
    t, u = prev.dense(8)[:2]
    u = np.maximum.accumulate(u)
    tb = np.interp(u_bounds, u, t)
    tb[0], tb[-1] = 0.0, prev.T
    return tb


def _global_guess(prev: ReferenceResult, tb, steps):
    """Interpolate a previous solution of another phase structure onto new phases
    whose boundaries it passes at times ``tb``."""
    td, ud, vd, ad, sd = prev.dense(8)
    out = [[] for _ in range(5)]
    for p, n in enumerate(steps):
        t_new = np.linspace(tb[p], tb[p + 1], n + 1)
        out[0].append(t_new)
        for lst, src in zip(out[1:], (ud, vd, ad, sd)):
            lst.append(np.interp(t_new, td, src))
    return tuple(np.concatenate(x) for x in out)


def find_switches(res: ReferenceResult, spread_steps: float = 2.0):
    """Jumps of the optimum's jerk inside a phase (J+ to J- switches, entries into
    velocity or acceleration arcs), seen in a grid solution as steps where the
    piecewise-linear s changes by much more than on its neighbours.

    Returns a list of (u_lo, u_switch, u_hi): the switch and the range of u,
    ``spread_steps`` steps either side, within which a free phase boundary may move.
    """
    td, ud = res.dense(8)[:2]
    ud = np.maximum.accumulate(ud)
    o = res.phase_offsets
    scale = float(np.percentile(np.abs(res.s), 95))
    out = []
    for p in range(len(o) - 1):
        sl = slice(o[p], o[p + 1])
        sp, tp, up = res.s[sl], res.t[sl], res.u[sl]
        if sp.size < 4:
            continue
        ds = np.abs(np.diff(sp))
        thr = max(0.15 * scale, 8.0 * float(np.median(ds)))
        marked = ds > thr
        i = 0
        while i < marked.size:
            if not marked[i]:
                i += 1
                continue
            j = i
            while j + 1 < marked.size and marked[j + 1]:
                j += 1
            mids = 0.5 * (tp[i : j + 1] + tp[i + 1 : j + 2])
            t_sw = float(np.average(mids, weights=ds[i : j + 1]))
            h = float(tp[1] - tp[0])
            u_sw, lo, hi = np.interp([t_sw, t_sw - spread_steps * h, t_sw + spread_steps * h], td, ud)
            pad = 1e-9 * (up[-1] - up[0])
            lo, hi = max(lo, up[0] + pad), min(hi, up[-1] - pad)
            if lo < u_sw < hi:
                out.append([float(lo), float(u_sw), float(hi)])
            i = j + 1
    out.sort(key=lambda x: x[1])
    for a, b in zip(out[:-1], out[1:]):  # neighbouring ranges must not overlap
        if a[2] > b[0]:
            cut = 0.5 * (a[1] + b[1])
            a[2], b[0] = cut, cut
    return [tuple(x) for x in out]


def _with_switches(pb: _Problem, switches) -> _Problem:
    """The problem with a free phase boundary at each switch (s may jump there)."""
    if not switches:
        return pb
    sw = np.array(switches, float)
    bounds = np.concatenate([pb.bounds, sw[:, 1]])
    lo = np.concatenate([pb.free_lo, sw[:, 0]])
    hi = np.concatenate([pb.free_hi, sw[:, 2]])
    order = np.argsort(bounds, kind="stable")
    bounds, lo, hi = bounds[order], lo[order], hi[order]
    mid = 0.5 * (bounds[:-1] + bounds[1:])
    piece = pb.path.piece_index(mid)
    blk = np.clip(np.searchsorted(pb.feed_bounds, mid, side="right") - 1, 0, pb.feed.size - 1)
    return replace(pb, bounds=bounds, piece=piece, phase_feed=pb.feed[blk], free_lo=lo, free_hi=hi)


def _allocate(total: int, fractions, minimum: int = 1) -> list[int]:
    fr = np.asarray(fractions, float)
    fr = np.maximum(fr, 0.0) / fr.sum()
    return [int(x) for x in np.maximum(np.round(fr * total).astype(int), minimum)]


# ----------------------------------------------------------------------------------
# CasADi transcription
# ----------------------------------------------------------------------------------
def _casadi():
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - exercised where casadi is absent
        raise ImportError("benchmarks/reference_optimum.py needs CasADi: pip install casadi") from exc
    return casadi


def _piece_coeffs(pb: _Problem) -> tuple[np.ndarray, int]:
    """Per phase: ascending coefficients of r', r'', r''' on its piece, in the local
    variable w = u - breaks[piece], zero-padded to a common length; flattened
    (P, 3 derivatives * ncoef * 3 axes)."""
    path = pb.path
    ncoef = max(path.degree, 1)
    C = np.zeros((path.n_pieces, 3, ncoef, 3))
    for d, nu in enumerate((1, 2, 3)):
        c = path.derivative(nu).coeffs
        C[:, d, : c.shape[1], :] = c[:, :ncoef, :]
    return C[pb.piece].reshape(len(pb.piece), -1), ncoef


def _point_function(ca, pb: _Problem, ncoef: int, T0: float):
    """CasADi Function (u, vh, ah, sh, b, coeffs, wf) -> constraint rows at one point.

    vh = v T0, ah = a T0^2, sh = s T0^3 (scaled state); b the piece's first break;
    coeffs its r', r'', r''' coefficients; wf = 1 / (F T0)^2 the feed weight.
    Returns (rows, kinds): jerk, velocity, acceleration per axis normalised to [-1, 1];
    feed (speed / F)^2 <= 1; chord v^4 |r' x r''|^2 / cap^2 - |r'|^2 <= 0."""
    u, v, a, s, b, wf = (ca.SX.sym(n) for n in ("u", "v", "a", "s", "b", "wf"))
    cf = ca.SX.sym("c", 3 * ncoef * 3)
    w = u - b

    def deriv(d, k):
        val = cf[(d * ncoef + ncoef - 1) * 3 + k]
        for p in range(ncoef - 2, -1, -1):
            val = val * w + cf[(d * ncoef + p) * 3 + k]
        return val

    r1, r2, r3 = ([deriv(d, k) for k in range(3)] for d in range(3))
    rows, kinds = [], []
    for k in pb.jerk_axes:
        rows.append((r3[k] * v**3 + 3 * r2[k] * v * a + r1[k] * s) / (pb.J[k] * T0**3))
        kinds.append("jerk")
    for k in pb.vel_axes:
        rows.append(r1[k] * v / (pb.V[k] * T0))
        kinds.append("velocity")
    for k in pb.acc_axes:
        rows.append((r2[k] * v**2 + r1[k] * a) / (pb.A[k] * T0**2))
        kinds.append("acceleration")
    n1sq = r1[0] ** 2 + r1[1] ** 2 + r1[2] ** 2
    if pb.has_feed:
        rows.append(n1sq * v**2 * wf)
        kinds.append("feed")
    if pb.chord is not None:
        cx = r1[1] * r2[2] - r1[2] * r2[1]
        cy = r1[2] * r2[0] - r1[0] * r2[2]
        cz = r1[0] * r2[1] - r1[1] * r2[0]
        rows.append(v**4 * (cx**2 + cy**2 + cz**2) / (pb.chord * T0**2) ** 2 - n1sq)
        kinds.append("chord")
    return ca.Function("point", [u, v, a, s, b, cf, wf], [ca.vertcat(*rows)]), kinds


def _solve(pb: _Problem, steps, guess, T0, tol, max_iter, verbose):
    ca = _casadi()
    P = len(steps)
    steps = np.asarray(steps, int)
    offsets = np.concatenate([[0], np.cumsum(steps + 1)])
    Nn, N = int(offsets[-1]), int(steps.sum())
    t_g, u_g, v_g, a_g, s_g = guess

    theta = ca.MX.sym("theta", P)
    U, Vh, Ah, Sh = (ca.MX.sym(n, Nn) for n in "UVAS")

    # steps: node i -> i + 1 inside each phase
    i0 = np.concatenate([offsets[p] + np.arange(steps[p]) for p in range(P)])
    step_phase = np.repeat(np.arange(P), steps)
    Pm = ca.DM(np.zeros((N, P)))
    for i, p in enumerate(step_phase):
        Pm[i, p] = 1.0 / steps[p]
    h = ca.mtimes(Pm, theta)
    idx0, idx1 = [int(i) for i in i0], [int(i) + 1 for i in i0]
    u0, v0, a0, s0, s1 = U[idx0], Vh[idx0], Ah[idx0], Sh[idx0], Sh[idx1]
    h2, h3 = h * h, h * h * h
    ds = s1 - s0
    dyn = [
        U[idx1] - (u0 + v0 * h + a0 * h2 / 2 + h3 * (3 * s0 + s1) / 24),
        Vh[idx1] - (v0 + a0 * h + h2 * (2 * s0 + s1) / 6),
        Ah[idx1] - (a0 + h * (s0 + s1) / 2),
    ]
    last = [int(offsets[p + 1] - 1) for p in range(P - 1)]
    first = [int(offsets[p + 1]) for p in range(P - 1)]
    if P > 1:  # continuity of v and a across phase boundaries (u is fixed there)
        dyn += [Vh[last] - Vh[first], Ah[last] - Ah[first]]
    free_b = [b for b in range(1, P) if pb.free[b]]
    if free_b:  # and of u where the boundary is a free switch point
        dyn += [U[[last[b - 1] for b in free_b]] - U[[first[b - 1] for b in free_b]]]
    um = u0 + v0 * h / 2 + a0 * h2 / 8 + s0 * h3 / 48 + ds * h3 / 384
    vm = v0 + a0 * h / 2 + s0 * h2 / 8 + ds * h2 / 48
    am = a0 + s0 * h / 2 + ds * h / 8
    sm = (s0 + s1) / 2

    coeffs, ncoef = _piece_coeffs(pb)
    node_phase = np.repeat(np.arange(P), steps + 1)
    pt_phase = np.concatenate([node_phase, step_phase])
    Bp = pb.path.breaks[pb.piece][pt_phase]
    Cp = coeffs[pt_phase].T
    F_pt = pb.phase_feed[pt_phase].copy()
    for p in range(P - 1):  # boundary nodes: the lower feed of the two phases
        f = min(pb.phase_feed[p], pb.phase_feed[p + 1])
        F_pt[last[p]] = F_pt[first[p]] = f
    W = 1.0 / (F_pt * T0) ** 2  # inf feed -> weight 0

    fpt, kinds = _point_function(ca, pb, ncoef, T0)
    M = Nn + N
    G = fpt.map(M)(
        ca.vertcat(U, um).T,
        ca.vertcat(Vh, vm).T,
        ca.vertcat(Ah, am).T,
        ca.vertcat(Sh, sm).T,
        ca.DM(Bp).T,
        ca.DM(Cp),
        ca.DM(W).T,
    )
    lo = {"feed": -np.inf, "chord": -np.inf}
    hi = {"chord": 0.0}
    g = ca.vertcat(*dyn, ca.reshape(G.T, -1, 1))
    n_dyn = 3 * N + 2 * (P - 1) + len(free_b)
    lbg = np.concatenate([np.zeros(n_dyn)] + [np.full(M, lo.get(k, -1.0)) for k in kinds])
    ubg = np.concatenate([np.zeros(n_dyn)] + [np.full(M, hi.get(k, 1.0)) for k in kinds])

    # bounds: u inside its phase, fixed at phase ends; v >= 0; rest at both ends
    lbu, ubu = pb.free_lo[node_phase].copy(), pb.free_hi[node_phase + 1].copy()
    for p in range(P):
        lbu[offsets[p]], ubu[offsets[p]] = pb.free_lo[p], pb.free_hi[p]
        lbu[offsets[p + 1] - 1], ubu[offsets[p + 1] - 1] = pb.free_lo[p + 1], pb.free_hi[p + 1]
    lbv, ubv = np.zeros(Nn), np.full(Nn, np.inf)
    lba, uba = np.full(Nn, -np.inf), np.full(Nn, np.inf)
    for arr in (ubv, lba, uba):
        arr[0] = arr[-1] = 0.0
    x = ca.vertcat(theta, U, Vh, Ah, Sh)
    lbx = np.concatenate([np.full(P, 1e-9), lbu, lbv, lba, np.full(Nn, -np.inf)])
    ubx = np.concatenate([np.full(P, np.inf), ubu, ubv, uba, np.full(Nn, np.inf)])
    theta_g = np.array([t_g[offsets[p + 1] - 1] - t_g[offsets[p]] for p in range(P)]) / T0
    x0 = np.clip(np.concatenate([theta_g, u_g, v_g * T0, a_g * T0**2, s_g * T0**3]), lbx, ubx)

    opts = {
        "ipopt.tol": tol,
        "ipopt.constr_viol_tol": 1e-10,
        "ipopt.max_iter": max_iter,
        "ipopt.print_level": 5 if verbose else 0,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.sb": "yes",
        "print_time": False,
        "expand": EXPAND,
    }
    solver = ca.nlpsol("reference", "ipopt", {"x": x, "f": ca.sum1(theta), "g": g}, opts)
    t_start = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    elapsed = time.perf_counter() - t_start
    stats = solver.stats()
    xs = np.asarray(sol["x"]).ravel()
    th = xs[:P]
    parts = [xs[P + k * Nn : P + (k + 1) * Nn] for k in range(4)]
    tx = np.concatenate([T0 * (th[:p].sum() + th[p] * np.arange(steps[p] + 1) / steps[p]) for p in range(P)])
    return dict(
        T=float(T0 * th.sum()),
        t=tx,
        u=parts[0],
        v=parts[1] / T0,
        a=parts[2] / T0**2,
        s=parts[3] / T0**3,
        status=str(stats.get("return_status", "")),
        success=bool(stats.get("success", False)),
        n_steps=N,
        phase_steps=tuple(int(n) for n in steps),
        phase_offsets=tuple(int(o) for o in offsets),
        solve_seconds=elapsed,
        iterations=int(stats.get("iter_count", -1)),
    )


def reference_time(
    path: PiecewisePolyPath,
    limits: AxisLimits,
    constraints: PathConstraints | None = None,
    n_steps: int = 400,
    *,
    phase_steps=None,
    warm_start: ReferenceResult | None = None,
    switches=(),
    tol: float = _TOL,
    max_iter: int = 3000,
    verbose: bool = False,
) -> ReferenceResult:
    """Minimum rest-to-rest time of ``path`` under ``limits`` (and ``constraints``:
    feed blocks, chord error) by direct transcription on about ``n_steps`` steps.

    The steps are shared among the phases (knot spans and feed blocks) in proportion
    to the phases' durations in ``warm_start`` when given, else in the feasible
    initial quintic, at least one step each; ``phase_steps`` sets them explicitly.
    ``warm_start`` (a result on the same path and limits) is also the starting point.
    ``switches`` (from :func:`find_switches`) adds a free phase boundary, where s may
    jump, at each (u_lo, u, u_hi): the boundary moves freely in [u_lo, u_hi].
    """
    pb = _with_switches(_problem(path, limits, constraints), switches)
    P = len(pb.piece)
    T_q = _quintic_time(pb)
    same = warm_start is not None and len(warm_start.phase_offsets) == P + 1
    tb = _boundary_times(warm_start, pb.bounds) if warm_start is not None and not same else None
    if phase_steps is None:
        if same:
            fractions = warm_start.phase_durations
        elif tb is not None:
            fractions = np.diff(tb)
        else:
            sb = _quintic_sigma_at(pb.bounds)
            sb[0], sb[-1] = 0.0, 1.0
            fractions = np.diff(sb)
        phase_steps = _allocate(n_steps, fractions)
    phase_steps = [int(n) for n in phase_steps]
    if len(phase_steps) != P or min(phase_steps) < 1:
        raise ValueError(f"phase_steps needs {P} positive values, one per knot span / feed block")
    if same:
        guess = _warm_guess(warm_start, phase_steps)
        T0 = float(warm_start.T)
    elif tb is not None:
        guess = _global_guess(warm_start, tb, phase_steps)
        T0 = float(warm_start.T)
    else:
        guess = _quintic_guess(pb, phase_steps, T_q)
        T0 = T_q
    res = _solve(pb, phase_steps, guess, T0, tol, max_iter, verbose)
    viol = _violations(pb, res["t"], res["u"], res["v"], res["a"], res["s"], res["phase_offsets"])
    return ReferenceResult(max_violation=viol, **res)


def _fit(m, T, p=2.0):
    """Least squares T = T* + c m^-p: returns (T*, c, standard error of T*)."""
    X = np.column_stack([np.ones_like(m), m**-p])
    coef, *_ = np.linalg.lstsq(X, T, rcond=None)
    dof = len(m) - 2
    if dof > 0:
        res = T - X @ coef
        s2 = float(res @ res) / dof
        cov = s2 * np.linalg.inv(X.T @ X)
        se = math.sqrt(max(cov[0, 0], 0.0))
    else:
        se = 0.0
    return float(coef[0]), float(coef[1]), se


#: Safety factor on the spread of the extrapolations (the spread alone can
#: under-estimate the true error: by 1.4x on a feed-capped line with an earlier
#: estimator).
ERROR_SAFETY = 2.0


def extrapolate(mult, Ts, tol: float = _TOL):
    """T(m) = T* + c / m^2 over the grids (m: refinement factor): (T*, error, order).

    T* is the Richardson value of the two finest grids.  The coarse grids wobble
    about the c / m^2 law (where a jump of the optimum's jerk falls between two
    nodes matters), so the error is ERROR_SAFETY x the larger of the change from the
    Richardson value of the next coarser pair and the distance to the least-squares
    fit over all grids; at least 100 tol T* (what the solver's tolerance leaves in
    each T).  order: the best-fitting p of T* + c / m^p over all grids."""
    mult, Ts = np.asarray(mult, float), np.asarray(Ts, float)

    def rich(i, j):
        return (mult[j] ** 2 * Ts[j] - mult[i] ** 2 * Ts[i]) / (mult[j] ** 2 - mult[i] ** 2)

    T_star = rich(-2, -1)
    if len(Ts) >= 3:
        err = max(abs(T_star - rich(-3, -2)), abs(T_star - _fit(mult, Ts)[0]))
        ps = np.linspace(0.5, 4.0, 351)
        sse = [np.sum((Ts - (lambda f: f[0] + f[1] * mult**-p)(_fit(mult, Ts, p))) ** 2) for p in ps]
        order = float(ps[int(np.argmin(sse))])
    else:
        err = abs(Ts[-1] - T_star)
        order = float("nan")
    err = max(ERROR_SAFETY * err, 100.0 * tol * abs(T_star))
    return float(T_star), float(err), order


def extrapolated_reference(
    path: PiecewisePolyPath,
    limits: AxisLimits,
    constraints: PathConstraints | None = None,
    grids=DEFAULT_GRIDS,
    refine_switches: bool = True,
    **kwargs,
) -> ExtrapolatedReference:
    """Solve on each grid (coarse to fine, warm-started) and extrapolate to h -> 0.

    ``grids`` are total step counts; they are made exact multiples m of their
    greatest common divisor g, and every phase gets m times its share of g steps (the
    share from a first solve on the coarsest grid), so that each grid refines every
    phase by the same factor.  With ``refine_switches`` the first solve's jerk jumps
    (:func:`find_switches`) become free phase boundaries where s may jump, which
    removes most of the grid-to-grid wobble of T(m) m^2.  Unpacks as
    ``T_ext, error_estimate, {N: T_N}``."""
    grids = sorted(int(n) for n in grids)
    if len(grids) < 2:
        raise ValueError("extrapolation needs at least two grids")
    g = math.gcd(*grids)
    mult = np.array([n // g for n in grids], float)
    pre = reference_time(path, limits, constraints, grids[0], **kwargs)
    switches = find_switches(pre) if refine_switches else []
    if switches:
        pre = reference_time(path, limits, constraints, grids[0], warm_start=pre, switches=switches, **kwargs)
    base = _allocate(g, pre.phase_durations)
    results, prev = [], pre
    for m in mult:
        r = reference_time(
            path,
            limits,
            constraints,
            phase_steps=[int(m) * b for b in base],
            warm_start=prev,
            switches=switches,
            **kwargs,
        )
        results.append(r)
        prev = r
    Ts = np.array([r.T for r in results])
    T_fit, err, order = extrapolate(mult, Ts, kwargs.get("tol", _TOL))
    return ExtrapolatedReference(
        T=T_fit,
        error=float(err),
        grids=tuple(r.n_steps for r in results),
        T_grid=tuple(float(x) for x in Ts),
        order=order,
        results=tuple(results),
        switches=tuple(switches),
    )


# ----------------------------------------------------------------------------------
# the table runner (engines are imported here only, never by the solver)
# ----------------------------------------------------------------------------------
def _engine(module: str, name: str):
    """The engine function, or a string saying why there is none."""
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name in (module, module.split(".")[0]):
            return "n/a"
        return f"import error: {exc}"
    except Exception as exc:  # a module being written may be broken for a while
        return f"import error: {type(exc).__name__}: {exc}"
    fn = getattr(mod, name, None)
    return fn if callable(fn) else "n/a"


def dense_check(plan, limits: AxisLimits, constraints: PathConstraints | None, n: int = 200_001) -> dict:
    """max(|value| / limit) per limit kind for a Plan, sampled densely in time (also
    just before and after each piece boundary), by ``jerkpost.planner.plan.axis_kinematics``."""
    from jerkpost.planner.plan import axis_kinematics

    T = plan.duration
    t = np.linspace(0.0, T, n)
    edges = np.array([p.t0 for p in plan.pieces] + [p.t1 for p in plan.pieces], float)
    if edges.size:
        eps = 1e-9 * max(T, 1e-300)
        t = np.union1d(t, np.clip(np.concatenate([edges - eps, edges, edges + eps]), 0.0, T))
    st = plan.state(t)
    ax = axis_kinematics(plan.path, st)
    out = {}
    for kind, arr, lim in (
        ("jerk", ax.jerk, limits.jerk),
        ("acceleration", ax.acceleration, limits.acceleration),
        ("velocity", ax.velocity, limits.velocity),
    ):
        fin = np.isfinite(lim)
        if fin.any():
            out[kind] = float(np.max(np.abs(arr[:, fin]) / lim[fin]))
    if constraints is not None and constraints.feed is not None:
        speed = np.linalg.norm(ax.velocity, axis=-1)
        fl = np.minimum(constraints.feed_at(st.u, "right"), constraints.feed_at(st.u, "left"))
        out["feed"] = float(np.max(speed / fl))
    out["v_min"] = float(np.min(st.v))
    out["u_end"] = float(st.u[-1])
    return out


def _run_engine(fn, case, use_constraints: bool):
    if isinstance(fn, str):
        return fn, None, None
    con = case.constraints if case.constraints is not None else PathConstraints()
    t0 = time.perf_counter()
    try:
        out = fn(case.curve.path, case.limits, con) if use_constraints else fn(case.curve.path, case.limits)
    except Exception as exc:
        return f"raised {type(exc).__name__}: {exc}", None, time.perf_counter() - t0
    dt = time.perf_counter() - t0
    if not out:  # NoPlan
        return f"no plan ({getattr(out, 'reason', out)})", None, dt
    return None, out, dt


def _fmt_ratio(msg, plan, ref: ExtrapolatedReference):
    if plan is None:
        return msg
    return f"{plan.duration / ref.T:.5f}"


def run_table(cases, grids=DEFAULT_GRIDS, engines=True, log=sys.stderr):
    """Reference (and engine ratios) for each case: list of dict rows."""
    exact = _engine("jerkpost.planner.exact.greedy", "plan_exact") if engines else "not run"
    robust = _engine("jerkpost.planner.robust.engine", "plan_robust") if engines else "not run"
    rows = []
    for case in cases:
        t0 = time.perf_counter()
        try:
            ref = extrapolated_reference(case.curve.path, case.limits, case.constraints, grids=grids)
        except Exception as exc:
            traceback.print_exc(file=log)
            rows.append(dict(case=case.name, error=f"{type(exc).__name__}: {exc}"))
            continue
        t_ref = time.perf_counter() - t0
        row = dict(
            case=case.name,
            curve=case.curve.name,
            limits=case.limits_name,
            T_ref=ref.T,
            err=ref.error,
            order=ref.order,
            grids=list(ref.grids),
            T_grid=list(ref.T_grid),
            success=ref.success,
            status=[r.status for r in ref.results],
            violation=ref.best.max_violation,
            T_feasible=ref.best.T_feasible,
            ref_seconds=t_ref,
        )
        for key, fn, with_con in (("exact", exact, False), ("robust", robust, True)):
            if key == "exact" and not case.jerk_only:
                row[key] = "-"  # the exact engine plans jerk-only problems
                continue
            msg, plan, dt = _run_engine(fn, case, with_con)
            row[key] = _fmt_ratio(msg, plan, ref)
            row[key + "_seconds"] = dt
            if plan is not None:
                ratio = plan.duration / ref.T
                row[key + "_T"] = plan.duration
                if ratio < 1.0 - max(3.0 * ref.error / ref.T, 1e-6) or ratio > 1.005:
                    row[key + "_check"] = dense_check(plan, case.limits, case.constraints)
        rows.append(row)
        print(
            f"{case.name}: T_ref {ref.T:.7f} +- {ref.error:.1e} (order {ref.order:.2f}, "
            f"{t_ref:.0f} s) exact {row.get('exact')} robust {row.get('robust')}",
            file=log,
            flush=True,
        )
    return rows


def format_table(rows) -> str:
    """The table of docs/results/reference-optimum.md (markdown)."""
    lines = [
        "| curve | limits | T_reference (s) | T_exact / T_ref | T_robust / T_ref |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['case']} | | reference failed: {r['error']} | | |")
            continue
        flag = "" if r["success"] else " (IPOPT: " + ",".join(sorted(set(r["status"]))) + ")"
        lines.append(
            f"| {r['curve']} | {r['limits']} | {r['T_ref']:.7f} +- {r['err']:.1e}{flag} "
            f"| {r['exact']} | {r['robust']} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", default=[], help="run cases whose name contains this (repeatable)")
    ap.add_argument("--grids", default=",".join(str(g) for g in DEFAULT_GRIDS), help="total steps per grid")
    ap.add_argument("--no-engines", action="store_true", help="reference only")
    ap.add_argument("--json", help="also write the rows as JSON to this file")
    args = ap.parse_args(argv)
    import curves

    cases = curves.cases()
    if args.only:
        cases = [c for c in cases if any(s in c.name for s in args.only)]
    grids = tuple(int(g) for g in args.grids.split(","))
    rows = run_table(cases, grids=grids, engines=not args.no_engines)
    print(format_table(rows))
    notes = [
        (r["case"], k, r[k + "_check"]) for r in rows for k in ("exact", "robust") if r.get(k + "_check") is not None
    ]
    for name, k, chk in notes:
        print(f"\n{name}: {k} plan outside [1 - 3 err, 1.005] x T_ref; dense check max |value|/limit: {chk}")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
