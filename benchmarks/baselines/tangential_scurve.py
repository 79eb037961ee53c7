"""Baseline: the tangential S-curve planning of today's jerk-limited controllers.

This is the planner jerkpost is compared with side by side, modelled on the documented
behaviour of LinuxCNC 2.10's S-curve planner (``[TRAJ] PLANNER_TYPE = 1`` with one path
jerk ``MAX_LINEAR_JERK``; per-segment S-curves with a look-ahead that lowers each
segment's start speed so the next can still slow down; arcs and blends with a speed
capped by their curvature) and of grblHAL's jerk option and Marlin's FT Motion
constant-jerk planner (per block a 7-phase jerk-limited profile whose acceleration is
zero at every block boundary, the peak speed found by bisection between the entry and
exit speeds fixed by the look-ahead).  No controller code was copied; the rules are
written here from their descriptions.

The geometry is jerkpost's own: the planner runs on the segments of
``jerkpost.postproc.geometry.toolpath.build_segments`` (same corner blends within the same tolerance,
same stops), so the two planners differ in timing only.

Rules (s = arc length along the path, t the unit tangent, kappa the curvature)
--------------------------------------------------------------------------------
* Path limits from axis limits along the tangent (exact on a line):
  V_path = min_k V_k / |t_k|, A_path = min_k A_k / |t_k|, J_path = min_k J_k / |t_k|,
  over the piece (largest |t_k| in it).
* Curvature caps (what a tangential planner can do; the normal direction gets the
  smallest axis limit A_n = min_k A_k, J_n = min_k J_k, shared as LinuxCNC shares an
  arc's acceleration: normal sqrt(3)/2, tangential 1/2):
      v^2 kappa <= (sqrt(3)/2) A_n           (centripetal acceleration)
      v^3 kappa^2 <= (sqrt(3)/2) J_n         (rotation of the acceleration vector)
      v^3 |dkappa/ds| <= (sqrt(3)/2) J_n     (changing curvature)
  and on a piece where a curvature cap binds, the tangential A and J are halved.
* Pieces: the program's blocks, cut further where the speed cap crosses a level of the
  ladder 1.25^n (so a blend or a NURBS is run as a chain of constant-cap pieces, as a
  controller runs a blend arc or the arcs/lines it turns a NURBS into).  Each piece has
  a constant speed cap: the smallest cap in it, and the programmed feed.  With
  ``split_blocks=False`` block boundaries do not cut (an idealised variant: a chain of
  short tangent blocks runs as one curve; the feed still changes where the program
  changes it, since the cap ladder sees it).
* Look-ahead: the speed at each piece boundary is at most both caps, the largest that
  the backward pass (from rest at the end) and the forward pass (from rest at the
  start) can reach with acceleration zero at both ends of every piece:
      dv <= A^2/J:  L = (v0 + v1) sqrt(dv / J)
      dv >  A^2/J:  L = (v0 + v1) / 2 (dv / A + A / J)
* Per piece: accelerate from v0 to a peak vp, cruise, decelerate to v1 (7 phases, jerk
  +J 0 -J 0 -J 0 +J), vp the largest within the cap that fits the piece length.

Where it departs from LinuxCNC 2.10: LinuxCNC replans each segment with Ruckig from the
current state, so it may carry acceleration across a boundary; here acceleration is zero
at every boundary (as grblHAL and Marlin FT Motion do), which is slower on long chains
of short pieces that accelerate.  Nothing here checks the axis jerk that the
cross-terms 3 v a kappa and the blend geometry add: that is what ``jerkpost verify``
measures.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from jerkpost.planner.limits import AxisLimits  # noqa: E402
from jerkpost.planner.path import PiecewisePolyPath  # noqa: E402
from jerkpost.planner.plan import ParamState, Plan  # noqa: E402

ENGINE = "baseline-tangential-scurve"
NORMAL_SHARE = math.sqrt(3.0) / 2.0
TANGENT_SHARE = 0.5
CAP_LADDER = 1.25
#: Arc-length grid (where the speed caps are evaluated): cells at most GRID_SPACING mm
#: long, at least GRID_PER_SPAN per knot span, at most about MAX_GRID cells in all.
GRID_PER_SPAN = 8
GRID_SPACING = 0.005
MAX_GRID = 2_000_000
_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)


# ----------------------------------------------------------------------------------
# 1-D profile pieces with zero acceleration at both ends
# ----------------------------------------------------------------------------------
def ramp_distance(va, vb, A, J):
    """Distance to change speed from va to vb (either way) with a = 0 at both ends."""
    va, vb, A, J = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (va, vb, A, J)))
    dv = np.abs(vb - va)
    tri = dv * J <= A * A
    with np.errstate(invalid="ignore", divide="ignore"):
        d_tri = (va + vb) * np.sqrt(dv / J)
        d_trap = (va + vb) / 2 * (dv / A + A / J)
    return np.where(tri, d_tri, d_trap)


def ramp_times(dv, A, J):
    """(Tj, Ta) of a speed change by dv: jerk phases and constant-acceleration phase."""
    dv, A, J = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (dv, A, J)))
    tri = dv * J <= A * A
    with np.errstate(invalid="ignore", divide="ignore"):
        tj = np.where(tri, np.sqrt(np.maximum(dv, 0) / J), A / J)
        ta = np.where(tri, 0.0, dv / A - A / J)
    return tj, np.maximum(ta, 0.0)


def reachable_speed(v0: float, L: float, A: float, J: float) -> float:
    """Largest v1 >= v0 reachable from v0 over distance L with a = 0 at both ends
    (inverse of :func:`ramp_distance`, closed form)."""
    if L <= 0:
        return v0
    # triangular: J x^3 + 2 v0 x - L = 0 with x = sqrt(dv / J) (Cardano, one real root)
    p, q = 2.0 * v0 / J, -L / J
    disc = math.sqrt(q * q / 4 + p**3 / 27)
    x = float(np.cbrt(-q / 2 + disc) + np.cbrt(-q / 2 - disc))
    for _ in range(2):  # polish (the two cube roots can cancel)
        x -= (J * x**3 + 2 * v0 * x - L) / (3 * J * x * x + 2 * v0)
    dv = J * x * x
    if dv * J <= A * A:
        return v0 + dv
    # trapezoidal: dv^2 / (2A) + dv (v0/A + A/(2J)) + v0 A/J - L = 0
    a2, b, c = 1.0 / (2 * A), v0 / A + A / (2 * J), v0 * A / J - L
    dv = (-b + math.sqrt(b * b - 4 * a2 * c)) / (2 * a2)
    return v0 + dv


# ----------------------------------------------------------------------------------
# Arc length of a PiecewisePolyPath, and its inverse
# ----------------------------------------------------------------------------------
class ArcLength:
    """s(u) tabulated on a grid (Gauss-Legendre per cell) and u(s) by Newton steps."""

    def __init__(self, path: PiecewisePolyPath, per_span: int = GRID_PER_SPAN, spacing: float = GRID_SPACING,
                 max_points: int = MAX_GRID):
        self.path = path
        b = path.breaks
        span_len = self._integral(b[:-1], b[1:])
        h = max(spacing, float(span_len.sum()) / max_points)
        n = np.clip(np.ceil(span_len / h).astype(int), per_span, None)
        # cell k of span i starts at b[i] + (k / n[i]) (b[i + 1] - b[i])
        span = np.repeat(np.arange(b.size - 1), n)
        first = np.concatenate([[0], np.cumsum(n)[:-1]])
        k = np.arange(n.sum()) - np.repeat(first, n)
        u = b[span] + (k / n[span]) * (b[span + 1] - b[span])
        self.u = np.append(u, 1.0)
        self.s = np.concatenate([[0.0], np.cumsum(self._integral(self.u[:-1], self.u[1:]))])

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def speed(self, u):
        return np.linalg.norm(self.path(u, 1), axis=-1)

    def _integral(self, a, b):
        half = 0.5 * (b - a)
        uu = (0.5 * (a + b))[..., None] + half[..., None] * _GL_X
        return half * np.sum(_GL_W * self.speed(uu), axis=-1)

    def u_at(self, s):
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = np.clip(np.searchsorted(self.s, s, side="right") - 1, 0, self.u.size - 2)
        u0 = self.u[i]
        u = u0 + (s - self.s[i]) / np.maximum(self.speed(u0), 1e-300)
        lo, hi = self.u[i], self.u[i + 1]
        for _ in range(4):
            u = np.clip(u, lo, hi)
            f = self.s[i] + self._integral(u0, u) - s
            u = u - f / np.maximum(self.speed(u), 1e-300)
        return np.clip(u, lo, hi)

    def s_at(self, u):
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        i = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, self.u.size - 2)
        return self.s[i] + self._integral(self.u[i], u)


# ----------------------------------------------------------------------------------
# The timing law
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TangentialTiming:
    """s(t) as a chain of 7-phase pieces, mapped to u(t) through the arc length.

    phase_t0 (n,) start time of each phase; phase_s0, phase_v0, phase_a0 the path state
    at its start; phase_j its path jerk.  Implements jerkpost.planner.plan.TimingLaw.
    """

    arc: ArcLength
    phase_t0: np.ndarray
    phase_s0: np.ndarray
    phase_v0: np.ndarray
    phase_a0: np.ndarray
    phase_j: np.ndarray
    total: float

    @property
    def duration(self) -> float:
        return self.total

    def path_state(self, t):
        """(s, v, a, j) along the path at times t."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.total)
        k = np.clip(np.searchsorted(self.phase_t0, t, side="right") - 1, 0, self.phase_t0.size - 1)
        tau = t - self.phase_t0[k]
        j = self.phase_j[k]
        a0, v0 = self.phase_a0[k], self.phase_v0[k]
        s = self.phase_s0[k] + v0 * tau + a0 * tau**2 / 2 + j * tau**3 / 6
        v = v0 + a0 * tau + j * tau**2 / 2
        a = a0 + j * tau
        return np.clip(s, 0.0, self.arc.length), np.maximum(v, 0.0), a, j

    def state(self, t) -> ParamState:
        s, sd, sdd, sddd = self.path_state(t)
        u = self.arc.u_at(s)
        p = self.arc.path
        r1, r2, r3 = p(u, 1), p(u, 2), p(u, 3)
        sig = np.maximum(np.linalg.norm(r1, axis=-1), 1e-300)
        sig1 = np.einsum("...k,...k", r1, r2) / sig
        sig2 = (np.einsum("...k,...k", r2, r2) + np.einsum("...k,...k", r1, r3) - sig1**2) / sig
        # s = S(u): sdot = sig u', sddot = sig' u'^2 + sig u'', s''' = sig'' u'^3 + 3 sig' u' u'' + sig u'''
        ud = sd / sig
        udd = (sdd - sig1 * ud**2) / sig
        uddd = (sddd - sig2 * ud**3 - 3 * sig1 * ud * udd) / sig
        return ParamState(u, ud, udd, uddd)

    def time_at(self, u):
        s = self.arc.s_at(u)
        k = np.clip(np.searchsorted(self.phase_s0, s, side="right") - 1, 0, self.phase_t0.size - 1)
        lo = self.phase_t0[k]
        hi = np.append(self.phase_t0[1:], self.total)[k]
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = self.path_state(mid)[0] < s
            lo = np.where(below, mid, lo)
            hi = np.where(below, hi, mid)
        t = 0.5 * (lo + hi)
        # at the ends s(t) is flat to third order: the ends are exact by definition
        t = np.where(s <= 0.0, 0.0, t)
        return np.where(s >= self.arc.length, self.total, t)


# ----------------------------------------------------------------------------------
# Planning one segment
# ----------------------------------------------------------------------------------
def plan_segment(path: PiecewisePolyPath, limits: AxisLimits, block_u=None, feed=None,
                 split_blocks: bool = True) -> Plan:
    """Tangential S-curve plan of one rest-to-rest segment.

    block_u (n + 1,) the block boundaries in u, feed (n,) the programmed feed per block
    (mm/s) or None (a rapid: axis velocity limits only).  ``split_blocks=False`` cuts
    pieces at changes of the speed cap only, not at block boundaries: an idealised
    planner that runs a tangent chain of short blocks as one curve.
    """
    arc = ArcLength(path)
    u = arc.u
    s = arc.s
    r1, r2, r3 = path(u, 1), path(u, 2), path(u, 3)
    sig = np.maximum(np.linalg.norm(r1, axis=-1), 1e-300)
    tan = r1 / sig[:, None]
    cross = np.cross(r1, r2)
    kappa = np.linalg.norm(cross, axis=-1) / sig**3
    # dkappa/ds by the chain rule: kappa = |c| / sig^3, c = r' x r'', c' = r' x r'''
    dc = np.cross(r1, r3)
    cn = np.maximum(np.linalg.norm(cross, axis=-1), 1e-300)
    sig1 = np.einsum("ij,ij->i", r1, r2) / sig
    dkappa_du = np.einsum("ij,ij->i", cross, dc) / cn / sig**3 - 3 * kappa * sig1 / sig
    dkappa = np.abs(dkappa_du) / sig

    J = np.asarray(limits.jerk, dtype=float)
    A = np.asarray(limits.acceleration, dtype=float)
    V = np.asarray(limits.velocity, dtype=float)
    An, Jn = float(np.min(A)), float(np.min(J))
    with np.errstate(divide="ignore", invalid="ignore"):
        cap_curv = np.minimum.reduce([
            np.sqrt(NORMAL_SHARE * An / kappa),
            np.cbrt(NORMAL_SHARE * Jn / kappa**2),
            np.cbrt(NORMAL_SHARE * Jn / dkappa),
        ])
        cap_axis = np.min(V[None, :] / np.abs(tan), axis=1)
    cap_curv = np.where(np.isnan(cap_curv), np.inf, cap_curv)
    if block_u is None:
        block_u = np.array([0.0, 1.0])
    block_u = np.asarray(block_u, dtype=float)
    if feed is not None:
        bi = np.clip(np.searchsorted(block_u, u, side="right") - 1, 0, len(feed) - 1)
        cap_feed = np.asarray(feed, dtype=float)[bi]
    else:
        cap_feed = np.full(u.shape, np.inf)
    cap = np.minimum.reduce([cap_curv, cap_axis, cap_feed])

    # piece boundaries: blocks, and where the cap changes its ladder level
    level = np.floor(np.log(np.minimum(cap, 1e30)) / math.log(CAP_LADDER))
    cut = np.flatnonzero(np.diff(level) != 0) + 1
    blk = np.clip(np.searchsorted(u, block_u[1:-1]), 1, u.size - 2) if split_blocks else np.zeros(0, int)
    cuts = np.unique(np.concatenate([[0], cut, blk, [u.size - 1]]))
    cuts = cuts[np.concatenate([[True], np.diff(s[cuts]) > 1e-9 * max(arc.length, 1e-300)])]
    if cuts[-1] != u.size - 1:
        cuts[-1] = u.size - 1
    n = cuts.size - 1
    L = np.diff(s[cuts])
    pc = np.empty(n)
    pa = np.empty(n)
    pj = np.empty(n)
    for i in range(n):  # per piece: reductions over its grid points
        # a piece holds the grid points from its first up to (not including) the first
        # of the next piece: one ladder level; the boundary points cap the boundary speeds
        pc[i] = np.min(cap[cuts[i] : max(cuts[i + 1], cuts[i] + 1)])
        sl = slice(cuts[i], cuts[i + 1] + 1)
        tmax = np.max(np.abs(tan[sl]), axis=0)
        with np.errstate(divide="ignore"):
            a_path = float(np.min(A / tmax))
            j_path = float(np.min(J / tmax))
        curved = np.min(cap_curv[sl]) <= np.min(np.minimum(cap_axis[sl], cap_feed[sl]))
        share = TANGENT_SHARE if curved else 1.0
        pa[i] = share * a_path
        pj[i] = share * j_path

    # look-ahead: boundary speeds
    vb = np.empty(n + 1)
    vb[0] = vb[-1] = 0.0
    vb[1:-1] = np.minimum.reduce([pc[:-1], pc[1:], cap[cuts[1:-1]]])
    for i in range(n - 1, -1, -1):
        vb[i] = min(vb[i], reachable_speed(vb[i + 1], L[i], pa[i], pj[i]))
    for i in range(n):
        vb[i + 1] = min(vb[i + 1], reachable_speed(vb[i], L[i], pa[i], pj[i]))
    v0, v1 = vb[:-1], vb[1:]

    # per piece: the largest peak within the cap that fits (vectorised bisection)
    lo = np.maximum(v0, v1)
    hi = np.array([min(pc[i], reachable_speed(max(v0[i], v1[i]), L[i], pa[i], pj[i])) for i in range(n)])
    hi = np.maximum(hi, lo)
    fits_hi = ramp_distance(v0, hi, pa, pj) + ramp_distance(hi, v1, pa, pj) <= L
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        ok = ramp_distance(v0, mid, pa, pj) + ramp_distance(mid, v1, pa, pj) <= L
        lo = np.where(ok, mid, lo)
        hi = np.where(ok, hi, mid)
    vp = np.where(fits_hi, hi, lo)
    tj1, ta1 = ramp_times(vp - v0, pa, pj)
    tj2, ta2 = ramp_times(vp - v1, pa, pj)
    d_ramps = ramp_distance(v0, vp, pa, pj) + ramp_distance(vp, v1, pa, pj)
    with np.errstate(divide="ignore", invalid="ignore"):
        tc = np.where(vp > 0, np.maximum(L - d_ramps, 0.0) / vp, 0.0)
    dur = np.stack([tj1, ta1, tj1, tc, tj2, ta2, tj2], axis=1)
    jer = np.stack([pj, 0 * pj, -pj, 0 * pj, -pj, 0 * pj, pj], axis=1)
    jer = np.where(dur > 0, jer, 0.0)
    # states at phase starts, each piece restarted at its exact (s, v, a = 0)
    ps = np.empty((n, 7))
    pv = np.empty((n, 7))
    pa0 = np.empty((n, 7))
    ss, vv, aa = s[cuts[:-1]].copy(), v0.copy(), np.zeros(n)
    for k in range(7):
        ps[:, k], pv[:, k], pa0[:, k] = ss, vv, aa
        h, jj = dur[:, k], jer[:, k]
        ss = ss + vv * h + aa * h**2 / 2 + jj * h**3 / 6
        vv = vv + aa * h + jj * h**2 / 2
        aa = aa + jj * h
    t_piece = np.concatenate([[0.0], np.cumsum(dur.sum(axis=1))])
    t0 = t_piece[:-1, None] + np.concatenate([np.zeros((n, 1)), np.cumsum(dur, axis=1)[:, :-1]], axis=1)
    keep = (dur > 0).ravel()
    keep[0] = True
    timing = TangentialTiming(
        arc=arc,
        phase_t0=t0.ravel()[keep],
        phase_s0=ps.ravel()[keep],
        phase_v0=pv.ravel()[keep],
        phase_a0=pa0.ravel()[keep],
        phase_j=jer.ravel()[keep],
        total=float(t_piece[-1]),
    )
    return Plan(path=path, timing=timing, engine=ENGINE, notes=(f"{n} pieces",))


# ----------------------------------------------------------------------------------
# A whole program: the same segments as jerkpost, the same timeline and writers
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class BaselineJob:
    """What ``jerkpost.postproc.output.stream_writer.write_stream`` needs: timeline, options.period,
    opaque_blocks(); plus the program, segments and plans."""

    program: object
    segments: tuple
    plans: tuple
    timeline: object
    options: object
    limits: AxisLimits

    @property
    def duration(self) -> float:
        return self.timeline.duration

    def opaque_blocks(self):
        return self.program.opaque


@dataclass(frozen=True)
class _Options:
    period: float = 0.001
    tolerance: float | None = None


def plan_program(program, limits: AxisLimits, tolerance: float | None = None, period: float = 0.001,
                 segments=None, split_blocks: bool = True) -> BaselineJob:
    """Plan a read Program (or reuse ``segments`` from ``toolpath.build_segments``)."""
    from jerkpost.postproc.geometry import toolpath
    from jerkpost.postproc.output.timeline import MoveItem, RestItem, build_timeline

    if segments is None:
        segments = tuple(toolpath.build_segments(program, toolpath.DEFAULT_TOLERANCE if tolerance is None else tolerance))
    items, plans = [], []
    for seg in segments:
        if isinstance(seg, toolpath.Segment):
            plan = plan_segment(seg.path, limits, seg.block_u, seg.feed, split_blocks=split_blocks)
            plans.append(plan)
            items.append(MoveItem(plan, np.asarray(seg.block_u), [b.source.line for b in seg.blocks], seg.kind))
        else:
            plans.append(None)
            line = seg.blocks[0].source.line if seg.blocks else 0
            items.append(RestItem(float(seg.dwell or 0.0), line, tuple(seg.blocks)))
    return BaselineJob(program, tuple(segments), tuple(plans), build_timeline(items), _Options(period, tolerance), limits)


def main(argv=None) -> int:
    """python benchmarks/baselines/tangential_scurve.py PROGRAM.ngc OUT.csv --jx .. --jy .."""
    import argparse

    from jerkpost.postproc.gcode.reader import read_file
    from jerkpost.postproc.output.stream_writer import write_stream

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program")
    ap.add_argument("out", help="stream file (.csv or .npy)")
    for q, letter in (("jerk", "j"), ("acceleration", "a"), ("velocity", "v")):
        for ax in "xyz":
            ap.add_argument(f"--{letter}{ax}", type=float, default=None)
    ap.add_argument("--tolerance", type=float, default=None)
    ap.add_argument("--period", type=float, default=0.001)
    a = ap.parse_args(argv)
    lim = {q: [getattr(a, f"{c}{ax}") or np.inf for ax in "xyz"] for q, c in (("jerk", "j"), ("acceleration", "a"), ("velocity", "v"))}
    limits = AxisLimits(**lim)
    job = plan_program(read_file(a.program), limits, a.tolerance, a.period)
    fmt = "npy" if a.out.endswith(".npy") else "csv"
    with open(a.out, "wb") as f:
        write_stream(job, f, fmt=fmt, columns=("line",))
    print(f"{a.program}: cycle time {job.duration:.4f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
