"""From a read Program to the segments the planner runs on.

``build_segments(program, tolerance=None)`` returns, in program order, a tuple of

- :class:`Segment`: a stretch the machine runs from rest to rest.  ``kind`` "rapid"
  (one G0 block, a straight line of degree 1) or "feed" (one or more G1/G2/G3/G5/NURBS
  blocks fitted by ONE piecewise-C2 cubic B-spline, see ``jerkpost.postproc.geometry.fit``);
- :class:`Pause`: the verbatim blocks that need the machine at rest (dwell, spindle,
  coolant, tool change, program stop or end, feed-mode change, opaque moves), with the
  dwell time they add.

Where the tool must stop (a segment ends):
1. before and after every rapid (each rapid is its own segment);
2. at every verbatim block that ``needs_rest`` (a Pause item);
3. where the feed mode changes (G93 / G94) between two feed moves;
4. after every block under exact stop (``Modal.path_mode == "exact_stop"``); under
   exact path (``"exact_path"``) at every joint that is not tangent;
5. at corners sharper than the tolerance allows to round (``corners.SPLIT_ANGLE``).
Verbatim blocks that need no rest (comments, mode changes) stop nothing and are in no
item: they keep their place in ``program.blocks``.  Moves of zero length keep their
place in a feed segment's block map (a zero-width interval of u); a zero-length rapid
or a run of zero-length feed moves makes no segment at all.

Tolerance: ``tolerance`` (mm) given by the caller holds everywhere.  If None, each block
uses ``Modal.blend_tolerance`` (G64 P, from there on) or ``DEFAULT_TOLERANCE``; a
segment uses the smallest tolerance among its blocks.  The fitted curve stays within
the tolerance of the programmed path both ways (curve to program and program to curve,
sampled at least every ``DENSE_STEP`` tolerances, see ``jerkpost.postproc.geometry.fit``).

Budget of the tolerance tol: the program polyline approximates arcs and splines within
``SAGITTA_SHARE`` tol; corner blends cut at most ``corners.BLEND_SHARE`` tol; the fit is
accepted when the curve and the polyline are within (1 - SAGITTA_SHARE) tol both ways.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from jerkpost.planner.limits import PathConstraints
from jerkpost.planner.path import PiecewisePolyPath

from . import corners
from .sampling import ZERO_LENGTH, end_curvatures, run_geometry, sample_blocks
from .fit import INITIAL_SPAN, chord_parameters, fit_curve, initial_knots
from ..errors import GCodeError
from ..gcode.program import Motion, Program, Verbatim

#: Default tolerance (mm) between the fitted curve and the programmed path.
DEFAULT_TOLERANCE = 0.01
#: Share of the tolerance the polyline of arcs and splines may be off the exact curve.
SAGITTA_SHARE = 0.02
#: Polyline spacing: chords at most this many tolerances long (lines are subdivided;
#: the fit integrates along the chords, so this bounds only the verification's search).
DATA_SPACING = 100.0
#: Deviation sampling step, in tolerances ("densely").
DENSE_STEP = 1.0


@dataclass(frozen=True, eq=False)
class Segment:
    """A stretch of the program run from rest to rest.

    kind : "rapid" or "feed".
    path : :class:`jerkpost.planner.path.PiecewisePolyPath`, u in [0, 1] roughly proportional to
        arc length; a rapid is one piece of degree 1, a feed segment a C2 cubic whose
        breaks are the B-spline's distinct knots (the planner's VSC2 sections).
    blocks : the Motion blocks covered, in program order.
    block_u : (len(blocks) + 1,) non-decreasing, 0 first and 1 last: block i covers
        u in [block_u[i], block_u[i + 1]] (zero width for a zero-length move).
    feed_breaks, feed : the programmed feed per block (mm/s) for
        :class:`jerkpost.planner.limits.PathConstraints`; feed_breaks is block_u.  None for a
        rapid (the machine's own rapid speed applies).
    tolerance : the tolerance (mm) the fit was held to.
    to_program, from_program : measured deviation curve -> program and program ->
        curve (mm); 0 for a rapid (exact).
    spline : (t, c) of the clamped cubic B-spline (None for a rapid).
    """

    kind: str
    path: PiecewisePolyPath
    blocks: tuple[Motion, ...]
    block_u: np.ndarray
    feed_breaks: np.ndarray | None
    feed: np.ndarray | None
    tolerance: float
    to_program: float = 0.0
    from_program: float = 0.0
    spline: tuple | None = field(default=None, repr=False)

    @property
    def deviation(self) -> float:
        return max(self.to_program, self.from_program)

    @property
    def length(self) -> float:
        return self.path.length()

    def constraints(self, chord_error: float | None = None, period: float | None = None) -> PathConstraints:
        """The segment's :class:`PathConstraints` (feed cap per block, optional chord error)."""
        return PathConstraints(feed_breaks=self.feed_breaks, feed=self.feed, chord_error=chord_error, period=period)

    def block_at(self, u, side: str = "right") -> np.ndarray:
        """Index into ``blocks`` of the block that holds u (at a boundary: ``side``)."""
        u = np.asarray(u, dtype=float)
        i = np.searchsorted(self.block_u, u, side=side) - 1
        return np.clip(i, 0, len(self.blocks) - 1)


@dataclass(frozen=True, eq=False)
class Pause:
    """Verbatim blocks that need the machine at rest, between two segments.

    blocks : the Verbatim blocks in program order; dwell : the time they hold the
    machine (s, the sum of their G4 dwells); reasons : each block's kind.
    """

    blocks: tuple[Verbatim, ...]
    dwell: float = 0.0

    @property
    def reasons(self) -> tuple[str, ...]:
        return tuple(b.kind for b in self.blocks)


# ----------------------------------------------------------------------------------
def build_segments(program: Program, tolerance: float | None = None) -> tuple[Segment | Pause, ...]:
    """Split ``program`` at every stop and fit each feed stretch (module docstring)."""
    if tolerance is not None and not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance = {tolerance!r} mm must be > 0")
    items: list[Segment | Pause] = []
    run: list[Motion] = []

    def flush():
        if run:
            items.extend(_feed_segments(tuple(run), tolerance))
            run.clear()

    for b in program.blocks:
        if isinstance(b, Verbatim):
            if b.needs_rest:
                flush()
                dwell = float(b.dwell or 0.0) if b.kind == "dwell" else 0.0
                if items and isinstance(items[-1], Pause):
                    last = items.pop()
                    items.append(Pause(last.blocks + (b,), last.dwell + dwell))
                else:
                    items.append(Pause((b,), dwell))
            continue
        if b.kind == "rapid":
            flush()
            seg = _rapid_segment(b, tolerance)
            if seg is not None:
                items.append(seg)
            continue
        if run and run[-1].modal.feed_mode != b.modal.feed_mode:
            flush()
        run.append(b)
        if b.modal.path_mode == "exact_stop":
            flush()
    flush()
    return tuple(items)


def _block_tolerance(m: Motion, override: float | None) -> float:
    if override is not None:
        return float(override)
    p = m.modal.blend_tolerance
    return float(p) if p is not None and p > 0 else DEFAULT_TOLERANCE


def _rapid_segment(m: Motion, override) -> Segment | None:
    g = m.geometry
    d = np.asarray(g.end - g.start, dtype=float)
    if not np.linalg.norm(d) > ZERO_LENGTH:
        return None
    path = PiecewisePolyPath([0.0, 1.0], np.stack([g.start, d])[None, :, :])
    return Segment(
        kind="rapid",
        path=path,
        blocks=(m,),
        block_u=_ro(np.array([0.0, 1.0])),
        feed_breaks=None,
        feed=None,
        tolerance=_block_tolerance(m, override),
    )


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _feeds(blocks, lengths) -> np.ndarray:
    """Programmed feed (mm/s) per block; G93 blocks: length / inverse-time duration.
    Zero-length blocks without a feed take their neighbour's."""
    f = np.full(len(blocks), np.nan)
    for i, m in enumerate(blocks):
        if m.feed is not None and m.feed > 0:
            f[i] = m.feed
        elif m.inverse_time is not None and m.inverse_time > 0 and lengths[i] > ZERO_LENGTH:
            f[i] = lengths[i] / m.inverse_time
        elif lengths[i] > ZERO_LENGTH:
            src = m.source
            raise GCodeError(src.file, src.line, "feed move without a feed rate (F)")
    if np.isnan(f).all():
        f[:] = np.inf
    # fill zero-length gaps forward then backward
    idx = np.where(np.isnan(f), 0, np.arange(f.size))
    np.maximum.accumulate(idx, out=idx)
    f = np.where(np.isnan(f), f[idx], f)
    if np.isnan(f).any():
        first = np.nonzero(~np.isnan(f))[0][0]
        f[:first] = f[first]
    return f


def _feed_segments(blocks: tuple[Motion, ...], override) -> list[Segment]:
    """Split a run of feed moves at sharp (or, under exact path, any) corners and fit
    each piece."""
    n = len(blocks)
    geo = run_geometry(blocks)
    lengths, t0, t1 = geo.lengths, geo.t0, geo.t1
    live = np.nonzero(lengths > ZERO_LENGTH)[0]
    if live.size == 0:
        return []
    prev, nxt = live[:-1], live[1:]
    theta = corners.turn_angles(t1[prev], t0[nxt]) if prev.size else np.zeros(0)
    mode = np.fromiter((m.modal.path_mode == "exact_path" for m in blocks), bool, count=n)
    exact = mode[prev] | mode[nxt]
    split = (theta > corners.SPLIT_ANGLE) | (exact & (theta > corners.TANGENT_ANGLE))
    starts = np.concatenate([[0], nxt[split], [n]])
    out = []
    for a, b in zip(starts[:-1], starts[1:]):
        sub = blocks[a:b]
        if not np.any(lengths[a:b] > ZERO_LENGTH):
            continue
        sel = (prev >= a) & (nxt < b)
        out.extend(_fit_or_split(blocks, geo, a, b, prev[sel], nxt[sel], theta[sel], exact[sel], override))
    return out


#: a fitted curve's path speed |r'(u)| must stay within these multiples of its length
#: (u roughly proportional to arc length: the planner's grid is spaced in u)
SPEED_BAND = (0.02, 4.0)


#: samples of :func:`_even` (a spike of |r'| at a blend can be narrower than 1/2000 of
#: the parameter: measured, 4.9 x the mean seen at 20,001 points and missed at 2,001)
EVEN_SAMPLES = 20_001


def _even(path) -> bool:
    """|r'(u)| within SPEED_BAND x the length, sampled at EVEN_SAMPLES points."""
    speed = np.linalg.norm(path(np.linspace(0.0, 1.0, EVEN_SAMPLES), 1), axis=1)
    length = path.length()
    return bool(np.all(speed > SPEED_BAND[0] * length) and np.all(speed < SPEED_BAND[1] * length))


def _fit_or_split(blocks, geo, a, b, prev, nxt, theta, exact, override) -> list[Segment]:
    """The fit of blocks a..b-1, or, if it misses the tolerance or its parameter is
    far from proportional to arc length (:func:`_even`) and the run has blended
    corners, one fit per piece between those corners (each corner then an exact
    stop).  Measured: a 1 mm line along Z, a 344 degree XY arc of radius 0.81 mm and a
    line along Z, at tolerance 0.05 mm, fitted 0.062 mm off the program with its two
    right-angle corners blended; an XZ arc into an XY arc at a right angle, fitted with
    a path speed 4.2 x its mean at the blend."""
    def fit(a, b, sel):
        sub_geo = type(geo)(*(getattr(geo, f)[a:b] for f in ("is_line", "start", "end", "lengths", "t0", "t1")))
        return _fit_run(blocks[a:b], sub_geo, prev[sel] - a, nxt[sel] - a, theta[sel], exact[sel], override)

    seg = fit(a, b, np.ones(prev.size, dtype=bool))
    blended = nxt[(theta > corners.BLEND_MIN_ANGLE) & ~exact]
    if blended.size == 0 or (seg.deviation <= seg.tolerance * (1.0 + 1e-9) and _even(seg.path)):
        return [seg]
    lengths = geo.lengths
    out = []
    for lo, hi in zip(np.concatenate([[a], blended]), np.concatenate([blended, [b]])):
        if np.any(lengths[lo:hi] > ZERO_LENGTH):
            out.append(fit(lo, hi, (prev >= lo) & (nxt < hi)))
    return out


def _fit_run(blocks, geo, prev, nxt, theta, exact, override) -> Segment:
    lengths, t0, t1 = geo.lengths, geo.t0, geo.t1
    tol = min(_block_tolerance(m, override) for m in blocks)
    feeds = _feeds(blocks, lengths)
    live = np.nonzero(lengths > ZERO_LENGTH)[0]
    if live.size == 1 and geo.is_line[live[0]]:
        return _line_segment(blocks, geo, live[0], feeds, tol)
    smp = sample_blocks(blocks, geo, sagitta=SAGITTA_SHARE * tol, spacing=DATA_SPACING * tol)
    raw = smp.points
    step = np.linalg.norm(np.diff(raw, axis=0), axis=1)
    s_raw = np.concatenate([[0.0], np.cumsum(step)])
    # corner blends (joints turning between BLEND_MIN_ANGLE and SPLIT_ANGLE)
    rb = (theta > corners.BLEND_MIN_ANGLE) & ~exact
    ci = smp.block_start[nxt[rb]]
    pb, nb = prev[rb], nxt[rb]
    k0, k1 = end_curvatures([blocks[i] for i in np.union1d(pb, nb)]) if pb.size else (np.zeros(0), np.zeros(0))
    where = {int(b): j for j, b in enumerate(np.union1d(pb, nb))}
    kappa = np.array([max(k1[where[int(i)]], k0[where[int(j)]]) for i, j in zip(pb, nb)])
    data, data_s, excess, blend_spans = corners.round_corners(
        raw, s_raw, ci, t1[pb], t0[nb], theta[rb], corners.BLEND_SHARE * tol, lengths[pb], lengths[nb],
        kappa, corners.CURVED_SHARE * tol,
    )
    data, data_s, excess = _dedupe(data, data_s, excess, tol)
    ref, ref_s, _ = _dedupe(raw, s_raw, np.zeros(raw.shape[0]), tol)
    data_u, length = chord_parameters(data)
    ref_u = np.interp(ref_s, data_s, data_u)
    bound = (1.0 - SAGITTA_SHARE) * tol
    targets = bound - excess
    # first knots: uniform, except inside long lines (a line needs no knot of its own),
    # plus the ends and middle of every corner blend
    knots = initial_knots(length, bound, data.shape[0])
    long_line = np.nonzero(geo.is_line & (lengths > 0.5 * INITIAL_SPAN * bound))[0]
    if long_line.size and knots.size:
        lo = np.interp(s_raw[smp.block_start[long_line]], data_s, data_u)
        hi = np.interp(s_raw[smp.block_start[long_line + 1]], data_s, data_u)
        j = np.searchsorted(lo, knots, side="right") - 1
        inside = (j >= 0) & (knots < hi[np.maximum(j, 0)])
        knots = knots[~inside]
    knots = np.concatenate([knots, np.interp(blend_spans.reshape(-1), data_s, data_u)])
    fit = fit_curve(data, data_u, targets, ref, ref_u, bound=bound, dense=DENSE_STEP * tol, length=length,
                    knots=knots, uniform=False)
    path = PiecewisePolyPath.from_bspline(fit.t, fit.c, 3)
    bu = np.interp(s_raw[smp.block_start], data_s, fit.data_u)
    bu = np.maximum.accumulate(np.clip(bu, 0.0, 1.0))
    bu[0], bu[-1] = 0.0, 1.0
    bu = _ro(bu)
    return Segment(
        kind="feed",
        path=path,
        blocks=tuple(blocks),
        block_u=bu,
        feed_breaks=bu,
        feed=_ro(feeds),
        tolerance=tol,
        to_program=fit.to_program,
        from_program=fit.from_program,
        spline=(fit.t, fit.c),
    )


def _line_segment(blocks, geo, i, feeds, tol) -> Segment:
    """A segment whose only move of non-zero length is a line: the cubic with control
    points at 0, 1/3, 2/3 and 1 of it is that line, run at constant speed (exact)."""
    a, b = geo.start[i], geo.end[i]
    t = np.concatenate([np.zeros(4), np.ones(4)])
    c = a + np.array([0.0, 1 / 3, 2 / 3, 1.0])[:, None] * (b - a)
    bu = np.zeros(len(blocks) + 1)
    bu[i + 1 :] = 1.0
    bu = _ro(bu)
    return Segment(kind="feed", path=PiecewisePolyPath.from_bspline(t, c, 3), blocks=tuple(blocks), block_u=bu,
                   feed_breaks=bu, feed=_ro(feeds), tolerance=tol, spline=(t, c))


def _dedupe(p: np.ndarray, s: np.ndarray, e: np.ndarray, tol: float):
    """Drop points that repeat the previous one (closer than 1e-6 tolerances), keeping
    the last point (the segment's exact end)."""
    if p.shape[0] < 2:
        return p, s, e
    d = np.linalg.norm(np.diff(p, axis=0), axis=1)
    eps = 1e-6 * tol
    keep = np.concatenate([[True], d > eps])
    if not keep[-1]:
        keep[-1] = True
        # the previous kept point duplicates the end: drop it (unless it is the start)
        k = np.nonzero(keep[:-1])[0][-1]
        if k > 0:
            keep[k] = False
    return p[keep], s[keep], e[keep]
