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
5. at corners where a stop is faster than a blend within the tolerance, and at
   reversals (``corners.stop_angle``, measured: docs/results/corners.md).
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
``SAGITTA_SHARE`` tol; a corner blend cuts ``corners.STRAIGHT_SHARE`` tol between straight
legs, ``corners.CURVED_BLEND_SHARE`` tol where a leg is curved (lower shares in turn where
the fit misses, ``corners.SHARE_STEPS``); the fit is accepted when the curve and the
polyline are within (1 - SAGITTA_SHARE) tol both ways.  Lines and Beziers are exact
pieces of the curve where they can be (``jerkpost.postproc.geometry.pieces``): there the
curve is the program.  Design and figures: docs/design/geometry.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from jerkpost.planner.limits import PathConstraints
from jerkpost.planner.path import PiecewisePolyPath

from . import corners
from .sampling import ZERO_LENGTH, end_curvatures, run_geometry, sample_blocks
from .fit import Curve, curve_samples, fit_curve, initial_knots
from .pieces import Layout, RunJoints, arc_length_map, layout
from ..errors import GCodeError, InputError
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
#: a run whose length / (DENSE_STEP x tolerance) is above this is refused (its dense
#: deviation samples alone would not fit in memory: --tolerance 1e-6 on an 800 mm spiral
#: of 3,000 blocks asked for 8.2e8 of them and the process grew to 24 GB; 1e-5, 8.2e7
#: samples, planned in 22 s at a peak of 4.2 GB; found by a sweep of the command line,
#: 2026-12-22)
MAX_DENSE_SAMPLES = 1e8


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
    return tuple(iter_segments(program, tolerance))


def iter_segments(program: Program, tolerance: float | None = None):
    """The items of :func:`build_segments`, each given out as soon as it is final: a
    segment when it is fitted, a Pause when the next item comes (consecutive stops
    merge into one), so that a caller can plan a segment while the next ones are
    fitted."""
    for item in iter_work(program, tolerance):
        if isinstance(item, FitWork):
            yield from fit_work(item)
        else:
            yield item


@dataclass(frozen=True, eq=False)
class FitWork:
    """Feed moves to be fitted into one or more segments (:func:`fit_work`): the
    blocks between two corners where the tool stops, with their geometry and joints
    (indices into ``blocks``).  Cheap to make; the fit is the costly part, so a caller
    can fit them in another process.  Fitted, they give at least one segment."""

    blocks: tuple[Motion, ...]
    geo: object  # sampling.RunGeometry of blocks
    prev: np.ndarray  # joints: the live block before, the live block after
    nxt: np.ndarray
    theta: np.ndarray  # turn angle at each joint
    exact: np.ndarray  # the joint is under exact path (G61)
    override: float | None  # the caller's tolerance, or None (each block's)


def fit_work(work: FitWork) -> list[Segment]:
    """The segments of ``work``, in program order: the fit of its blocks
    (:func:`_fit_run`), or, if that still misses the tolerance or its parameter is
    still far from proportional to arc length (SPLIT_BAND) and the run has blended
    corners, one fit per piece between those corners (each corner then an exact
    stop)."""
    blocks, geo, prev, nxt, theta, exact = work.blocks, work.geo, work.prev, work.nxt, work.theta, work.exact
    seg = _fit_run(blocks, geo, prev, nxt, theta, exact, work.override)
    blended = nxt[(theta > corners.BLEND_MIN_ANGLE) & ~exact]
    if blended.size == 0 or (seg.deviation <= seg.tolerance * (1.0 + 1e-9)
                             and _within(SPLIT_BAND, _speed_range(seg.path, seg.spline))):
        return [seg]
    out = []
    for lo, hi in zip(np.concatenate([[0], blended]), np.concatenate([blended, [len(blocks)]])):
        if np.any(geo.lengths[lo:hi] > ZERO_LENGTH):
            sel = (prev >= lo) & (nxt < hi)
            out.append(_fit_run(blocks[lo:hi], _sliced(geo, lo, hi), prev[sel] - lo, nxt[sel] - lo, theta[sel],
                                exact[sel], work.override))
    return out


def iter_work(program: Program, tolerance: float | None = None):
    """The items of :func:`iter_segments` in the same order, each run of feed moves
    given out unfitted, as :class:`FitWork` items (:func:`fit_work` makes their
    segments); rapids are given as their Segment, stops as Pause items."""
    if tolerance is not None and not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance = {tolerance!r} mm must be > 0")
    run: list[Motion] = []
    pause: Pause | None = None  # not given out yet: the next stop may join it

    def fitted():
        if run:
            blocks = tuple(run)
            run.clear()
            yield from _feed_work(blocks, tolerance)

    def given(items):
        nonlocal pause
        for item in items:  # each gives at least one segment
            if pause is not None:
                yield pause
                pause = None
            yield item

    for b in program.blocks:
        if isinstance(b, Verbatim):
            if b.needs_rest:
                yield from given(fitted())
                dwell = float(b.dwell or 0.0) if b.kind == "dwell" else 0.0
                pause = Pause((b,), dwell) if pause is None else Pause(pause.blocks + (b,), pause.dwell + dwell)
            continue
        if b.kind == "rapid":
            yield from given(fitted())
            seg = _rapid_segment(b, tolerance)
            yield from given(() if seg is None else (seg,))
            continue
        if run and run[-1].modal.feed_mode != b.modal.feed_mode:
            yield from given(fitted())
        run.append(b)
        if b.modal.path_mode == "exact_stop":
            yield from given(fitted())
    yield from given(fitted())
    if pause is not None:
        yield pause


def _modal_tolerance(modal, override: float | None) -> float:
    """The fit tolerance (mm) under ``modal``: the caller's, else G64 P, else the default."""
    if override is not None:
        return float(override)
    p = modal.blend_tolerance
    return float(p) if p is not None and p > 0 else DEFAULT_TOLERANCE


def _per_modal(blocks, value) -> np.ndarray:
    """``value(modal)`` of each block, computed once per stretch of blocks that share
    one Modal object (the reader gives consecutive blocks the same Modal until a mode
    changes): a run of 20,000 blocks costs a few stretches, not 20,000 calls."""
    n = len(blocks)
    modals = [m.modal for m in blocks]
    ids = np.fromiter(map(id, modals), np.int64, count=n)
    starts = np.flatnonzero(np.concatenate([[True], ids[1:] != ids[:-1]])) if n else np.zeros(0, np.int64)
    values = np.array([value(modals[i]) for i in starts.tolist()])
    return np.repeat(values, np.diff(np.append(starts, n)))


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
        tolerance=_modal_tolerance(m.modal, override),
    )


def _ro(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a, dtype=float)
    a.setflags(write=False)
    return a


def _feeds(blocks, lengths) -> np.ndarray:
    """Programmed feed (mm/s) per block; G93 blocks: length / inverse-time duration.
    Zero-length blocks without a feed take their neighbour's."""
    n = len(blocks)
    given = np.array([m.feed for m in blocks], dtype=float).reshape(n)  # None -> NaN
    f = np.where(given > 0, given, np.nan)
    timed = np.flatnonzero(~(given > 0) & (lengths > ZERO_LENGTH))  # moving without a feed
    if timed.size:
        inverse = np.array([blocks[i].inverse_time for i in timed.tolist()], dtype=float).reshape(-1)
        ok = inverse > 0
        f[timed[ok]] = lengths[timed[ok]] / inverse[ok]
        if not ok.all():
            src = blocks[int(timed[~ok][0])].source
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


def _feed_work(blocks: tuple[Motion, ...], override):
    """Split a run of feed moves at sharp (or, under exact path, any) corners: one
    :class:`FitWork` per piece with moves of non-zero length."""
    n = len(blocks)
    geo = run_geometry(blocks)
    lengths, t0, t1 = geo.lengths, geo.t0, geo.t1
    live = np.nonzero(lengths > ZERO_LENGTH)[0]
    if live.size == 0:
        return
    prev, nxt = live[:-1], live[1:]
    theta = corners.turn_angles(t1[prev], t0[nxt]) if prev.size else np.zeros(0)
    mode = _per_modal(blocks, lambda modal: modal.path_mode == "exact_path").astype(bool)
    exact = mode[prev] | mode[nxt]
    tol = _per_modal(blocks, lambda modal: _modal_tolerance(modal, override)).astype(float)
    limit = corners.stop_angle(np.minimum(tol[prev], tol[nxt]))
    limit = np.where(geo.is_line[prev] & geo.is_line[nxt], limit, np.minimum(limit, corners.CURVED_STOP_ANGLE))
    split = (theta > limit) | (exact & (theta > corners.TANGENT_ANGLE))
    starts = np.concatenate([[0], nxt[split], [n]])
    for a, b in zip(starts[:-1], starts[1:]):
        if not np.any(lengths[a:b] > ZERO_LENGTH):
            continue
        sel = (prev >= a) & (nxt < b)
        yield FitWork(blocks[a:b], _sliced(geo, a, b), prev[sel] - a, nxt[sel] - a, theta[sel], exact[sel],
                      override)


def _sliced(geo, a: int, b: int):
    """The RunGeometry of blocks a..b-1 of ``geo``'s run."""
    return type(geo)(*(getattr(geo, f)[a:b] for f in ("is_line", "start", "end", "lengths", "t0", "t1")))


#: a fitted curve's path speed |r'(u)| stays within these multiples of its mean (its
#: length, u in [0, 1]): u close to arc length, the planner's grid is spaced in u
SPEED_BAND = (0.5, 2.0)
#: the band each fit refines its knots for (inside SPEED_BAND: the fit samples the
#: speed less densely than the final check)
FIT_SPEED_BAND = (0.6, 1.7)
#: the fallback's band: a run whose fit leaves it even after re-parametrisation is
#: fitted piece by piece between its corners (each then a stop)
SPLIT_BAND = (0.02, 4.0)
#: :func:`_speed_range` samples a curve of at least this many knot spans at
#: EVEN_SAMPLES even points (a spike of |r'| at a blend can be narrower than 1/2000 of
#: the parameter: measured, 4.9 x the mean seen at 20,001 points and missed at 2,001)
EVEN_SPANS = 625
EVEN_SAMPLES = 20_001


def _speed_range(path, spline) -> tuple[float, float]:
    """(min, max) of |r'(u)| / length over the segment: on a curve of fewer than
    EVEN_SPANS knot spans the exact extremes (:meth:`PiecewisePolyPath.speed_range`),
    else EVEN_SAMPLES even samples of the B-spline ``spline`` = (t, c) that ``path``
    was made from (fit.Curve).

    The even samples took 1.7 ms a call whatever the curve: on flowsnake.ngc (1,027
    runs of one or a few spans, 2,052 calls) 3.4 s of a 38.6 s retime under cProfile;
    the exact extremes take 0.4 ms there.  On long curves the samples stay: they are
    cheaper there (1,300 spans: 1.5-1.8 ms against 3-5 ms), and the SPLIT_BAND and
    SPEED_BAND decisions with them: the exact extremes of blur_torus.ngc's 6,912-span
    raster leave SPLIT_BAND where the samples (missing a narrow span's) did not, and the
    fallback's split at its corners planned the program 2.5 % slower (254.0 -> 260.4 s
    with the linuxcnc_scurve limits)."""
    length = path.length()
    if path.n_pieces < EVEN_SPANS:
        lo, hi = path.speed_range()
        return lo / length, hi / length
    speed = np.linalg.norm(Curve(*spline, path=path)(np.linspace(0.0, 1.0, EVEN_SAMPLES), 1), axis=1)
    return float(speed.min() / length), float(speed.max() / length)


def _within(band, rng) -> bool:
    return band[0] < rng[0] and rng[1] < band[1]


@dataclass(frozen=True, eq=False)
class _Run:
    """A run of blocks being fitted, with what every attempt shares."""

    blocks: tuple
    geo: object
    prev: np.ndarray
    nxt: np.ndarray
    theta: np.ndarray
    rounded: np.ndarray  # joints with a corner blend
    tol: float
    feeds: np.ndarray
    smp: object
    s_raw: np.ndarray


@dataclass(frozen=True, eq=False)
class _Data:
    """The data of one attempt: blended points, their program arc length s and
    parameters, how far each may lie from the program, the polyline of the program."""

    points: np.ndarray
    s: np.ndarray
    excess: np.ndarray
    ref: np.ndarray
    ref_s: np.ndarray
    blend_spans: np.ndarray
    blend_s: np.ndarray  # (K, 2) s of each rounded corner's T1, T2
    straight: np.ndarray  # (K,) both legs of the corner straight


def _check_samples(blocks, length: float, tol: float) -> None:
    """InputError at the run's first line if checking its fit would take more than
    MAX_DENSE_SAMPLES samples (``length`` mm of moves at tolerance ``tol``)."""
    n = length / (DENSE_STEP * tol)
    if n > MAX_DENSE_SAMPLES:
        first = blocks[0].source
        raise InputError(first.file, first.line, (
            f"a tolerance of {tol:g} mm over the {length:.4g} mm of moves from here would take {n:.3g} samples to "
            f"check the fit; jerkpost takes at most {MAX_DENSE_SAMPLES:.0e} (a tolerance of at least "
            f"{length / (DENSE_STEP * MAX_DENSE_SAMPLES):.2g} mm here: --tolerance, or G64 P)"))


def _fit_run(blocks, geo, prev, nxt, theta, exact, override) -> Segment:
    """One segment for the run: exact pieces where the program is polynomial, the fit
    elsewhere (jerkpost.postproc.geometry.pieces); corners that miss the tolerance get
    a smaller share of it, and their blocks are fitted, in turn; a parameter far from
    arc length is re-parametrised by the curve's own arc length."""
    lengths = geo.lengths
    tol = float(_per_modal(blocks, lambda modal: _modal_tolerance(modal, override)).min())
    feeds = _feeds(blocks, lengths)
    live = np.nonzero(lengths > ZERO_LENGTH)[0]
    if _straight(geo, live, prev, nxt, theta):
        return _line_segment(blocks, geo, live, feeds, tol)
    _check_samples(blocks, float(np.sum(lengths)), tol)
    rounded = (theta > corners.BLEND_MIN_ANGLE) & ~exact
    smp = sample_blocks(blocks, geo, sagitta=SAGITTA_SHARE * tol, spacing=DATA_SPACING * tol,
                        ends=_curved_ends(blocks, geo, prev[rounded], nxt[rounded], theta[rounded], tol))
    step = np.linalg.norm(np.diff(smp.points, axis=0), axis=1)
    run = _Run(tuple(blocks), geo, prev, nxt, theta, rounded, tol, feeds, smp,
               np.concatenate([[0.0], np.cumsum(step)]))
    pb, nb = prev[run.rounded], nxt[run.rounded]
    straight = geo.is_line[pb] & geo.is_line[nb]
    shares = np.where(straight, corners.STRAIGHT_SHARE, corners.CURVED_BLEND_SHARE)
    allow = np.ones(len(blocks), dtype=bool)
    seg = None
    for level in range(len(corners.SHARE_STEPS) + 1):
        data = _blended_data(run, shares)
        lay = _layout(run, data, allow)
        seg, fit = _fit_layout(run, data, lay)
        if fit.converged:
            break
        near_c, near_b = _near_miss(run, data, lay, fit)
        if level == len(corners.SHARE_STEPS):
            break
        shares = np.where(near_c, np.minimum(shares, corners.SHARE_STEPS[level]), shares)
        allow &= ~near_b
    within_tol = seg.deviation <= (1.0 - SAGITTA_SHARE) * tol
    if within_tol and not _within(SPEED_BAND, _speed_range(seg.path, seg.spline)):
        even = _refit_even(run, data, lay, seg, fit)
        if even is not None:
            seg = even
    return seg


#: the even refit holds the new curve this close to the first one, in shares of the
#: tolerance the first one left (it is checked against the program as every fit is)
EVEN_SHARE = 0.8


def _refit_even(run: _Run, data: _Data, lay: Layout, seg: Segment, fit) -> Segment | None:
    """The curve re-fitted to itself with u its own arc length (``pieces.arc_length_map``):
    the first fit's speed |r'(u)| leaves SPEED_BAND where it cuts across detail of the
    data, and a fit to the curve itself has no such detail.  None if that fit misses
    the tolerance or is no more even."""
    tol = run.tol
    bound = (1.0 - SAGITTA_SHARE) * tol
    grid, mapped, pieces = arc_length_map(lay, seg.path)
    length = seg.path.length()
    u_old = curve_samples(fit.t, length, DENSE_STEP * tol)
    pts = seg.path(u_old)
    w = np.interp(u_old, grid, mapped)
    keep = np.concatenate([[True], np.diff(w) > 0])
    pts, w = pts[keep], w[keep]
    w[-1] = 1.0
    slack = max(bound - seg.deviation, 0.05 * bound)
    targets = np.full(w.size, EVEN_SHARE * slack)
    ref_u = np.interp(np.interp(data.ref_s, data.s, fit.data_u), grid, mapped)
    knots = np.interp(np.unique(fit.t)[1:-1], grid, mapped)
    new = fit_curve(pts, w, targets, data.ref, ref_u, bound=bound, dense=DENSE_STEP * tol, length=length,
                    knots=knots, uniform=False, exact=list(pieces), joined=list(lay.joined),
                    fine=np.array([[0.0, 1.0, FINE_SPAN["curved"]]]), speed_band=FIT_SPEED_BAND)
    if not new.converged:
        return None
    path = new.path
    old_rng, new_rng = _speed_range(seg.path, seg.spline), _speed_range(path, (new.t, new.c))
    if max(new_rng[1], 1 / new_rng[0]) >= max(old_rng[1], 1 / old_rng[0]):
        return None
    bu = np.interp(seg.block_u, grid, mapped)
    bu = np.maximum.accumulate(np.clip(bu, 0.0, 1.0))
    bu[0], bu[-1] = 0.0, 1.0
    bu = _ro(bu)
    return Segment(kind="feed", path=path, blocks=run.blocks, block_u=bu, feed_breaks=bu, feed=_ro(run.feeds),
                   tolerance=tol, to_program=new.to_program, from_program=new.from_program, spline=(new.t, new.c))


#: a curved block is sampled at most 1/END_STEPS of its corner blend's tangent length
#: apart within END_REACH tangent lengths of that corner
END_STEPS = 16
END_REACH = 3.0


def _curved_ends(blocks, geo, pb, nb, theta, tol) -> dict:
    """{block: (head, tail, step)} for sample_blocks: the curved legs of rounded
    corners, densely near the corner (the blend's tangent length at the largest share a
    curved corner gets, corners.blend_geometry)."""
    curved = ~geo.is_line
    sel = curved[pb] | curved[nb]
    if not np.any(sel):
        return {}
    pb, nb, theta = pb[sel], nb[sel], theta[sel]
    k0, k1 = end_curvatures([blocks[i] for i in np.union1d(pb, nb)])
    where = {int(b): j for j, b in enumerate(np.union1d(pb, nb))}
    kappa = np.array([max(k1[where[int(i)]], k0[where[int(j)]]) for i, j in zip(pb, nb)])
    length, _ = corners.blend_geometry(theta, corners.CURVED_BLEND_SHARE * tol, geo.lengths[pb], geo.lengths[nb],
                                       kappa, corners.CURVED_SHARE * tol)
    out: dict = {}
    for i, j, L in zip(pb, nb, length):
        step = L / END_STEPS
        if curved[i]:
            h, t, s0 = out.get(int(i), (0.0, 0.0, step))
            out[int(i)] = (h, max(t, END_REACH * L), min(s0, step))
        if curved[j]:
            h, t, s0 = out.get(int(j), (0.0, 0.0, step))
            out[int(j)] = (max(h, END_REACH * L), t, min(s0, step))
    return out


def _straight(geo, live, prev, nxt, theta) -> bool:
    """Every live block a line and every joint collinear: one straight segment."""
    if not np.all(geo.is_line[live]):
        return False
    if prev.size == 0:
        return True
    if np.any(theta > 0.0):
        d = geo.end[live[-1]] - geo.start[live[0]]
        total = float(np.linalg.norm(d))
        if not total > 0:
            return False
        off = np.cross(geo.end[live] - geo.start[live[0]], d / total)
        return bool(np.all(np.linalg.norm(off, axis=1) <= 1e-12 * max(1.0, total)) and np.all(theta < 1e-6))
    return True


def _blended_data(run: _Run, shares) -> _Data:
    geo, smp, tol = run.geo, run.smp, run.tol
    raw, s_raw = smp.points, run.s_raw
    pb, nb = run.prev[run.rounded], run.nxt[run.rounded]
    ci = smp.block_start[nb]
    if pb.size:
        k0, k1 = end_curvatures([run.blocks[i] for i in np.union1d(pb, nb)])
        where = {int(b): j for j, b in enumerate(np.union1d(pb, nb))}
        kappa = np.array([max(k1[where[int(i)]], k0[where[int(j)]]) for i, j in zip(pb, nb)])
    else:
        kappa = np.zeros(0)
    data, data_s, excess, spans, blend_len = corners.round_corners(
        raw, s_raw, ci, geo.t1[pb], geo.t0[nb], run.theta[run.rounded], shares * tol, geo.lengths[pb],
        geo.lengths[nb], kappa, corners.CURVED_SHARE * tol,
    )
    data, data_s, excess = _dedupe(data, data_s, excess, tol)
    ref, ref_s, _ = _dedupe(raw, s_raw, np.zeros(raw.shape[0]), tol)
    sc = s_raw[ci] if ci.size else np.zeros(0)
    return _Data(data, data_s, excess, ref, ref_s, spans, np.stack([sc - blend_len, sc + blend_len], axis=1)
                 if ci.size else np.zeros((0, 2)), geo.is_line[pb] & geo.is_line[nb])


def _layout(run: _Run, data: _Data, allow) -> Layout:
    u_mm = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(data.points, axis=0), axis=1))])
    blend_len = np.zeros(run.prev.size)
    blend_len[run.rounded] = 0.5 * (data.blend_s[:, 1] - data.blend_s[:, 0])
    joints = RunJoints(run.prev, run.nxt, run.theta, run.rounded, blend_len)
    lay = layout(run.blocks, run.geo, run.smp, run.s_raw, joints, data.s, u_mm, run.tol, allow)
    return lay.scaled(float(lay.data_u[-1]))


def _fit_layout(run: _Run, data: _Data, lay: Layout):
    """The fit of ``data`` with the exact pieces and parameters of ``lay`` (u in [0, 1])."""
    tol, smp, s_raw = run.tol, run.smp, run.s_raw
    data_u = lay.data_u
    length = float(np.sum(np.linalg.norm(np.diff(data.points, axis=0), axis=1)))
    ref_u = np.interp(data.ref_s, data.s, data_u)
    bound = (1.0 - SAGITTA_SHARE) * tol
    targets = bound - data.excess
    knots = initial_knots(length, bound, data.points.shape[0])
    knots = np.concatenate([knots, np.interp(data.blend_spans.reshape(-1), data.s, data_u)])
    fit = fit_curve(data.points, data_u, targets, data.ref, ref_u, bound=bound, dense=DENSE_STEP * tol,
                    length=length, knots=knots, uniform=False, exact=list(lay.pieces), joined=list(lay.joined),
                    fine=_fine(data, data_u), speed_band=FIT_SPEED_BAND)
    path = fit.path
    bu = np.interp(s_raw[smp.block_start], data.s, fit.data_u)
    bu = np.maximum.accumulate(np.clip(bu, 0.0, 1.0))
    bu[0], bu[-1] = 0.0, 1.0
    bu = _ro(bu)
    seg = Segment(kind="feed", path=path, blocks=run.blocks, block_u=bu, feed_breaks=bu, feed=_ro(run.feeds),
                  tolerance=tol, to_program=fit.to_program, from_program=fit.from_program, spline=(fit.t, fit.c))
    return seg, fit


#: Inside corner blends spans may get this much narrower than fit.MIN_SPAN: a blend of
#: 0.95 tolerances between straight legs leaves the fit 0.03 tolerances, and the apex
#: of a sharp corner's blend is a few tolerances long (measured: a 170 degree corner at
#: 0.01 mm needs spans of 0.05 of MIN_SPAN there); on a curved leg the data is a
#: polyline of chords, and spans far shorter than a chord make the fit ring (measured:
#: a Z line into an XY arc of radius 0.81 mm at 0.05 mm rang at 0.05, not at 0.3).
FINE_SPAN = {"straight": 0.05, "curved": 0.3}


def _fine(data: _Data, data_u) -> np.ndarray | None:
    """The blends in u, each with its FINE_SPAN factor (fit.fit_curve's ``fine``)."""
    if data.blend_s.size == 0:
        return None
    lohi = np.interp(data.blend_s, data.s, data_u)
    f = np.where(data.straight, FINE_SPAN["straight"], FINE_SPAN["curved"])
    return np.column_stack([lohi, f])


#: where a fit misses, corners and blocks within this many tolerances (in u, times the
#: run's length) of a miss count as near it
NEAR_MISS = 50.0


def _near_miss(run: _Run, data: _Data, lay: Layout, fit):
    """(rounded corners, blocks) near where ``fit`` missed the tolerance."""
    bad = np.asarray(fit.bad_u if fit.bad_u is not None else np.zeros(0))
    length = float(np.sum(np.linalg.norm(np.diff(data.points, axis=0), axis=1)))
    reach = NEAR_MISS * run.tol / max(length, 1e-300)
    bs = np.interp(data.blend_s, data.s, lay.data_u) if data.blend_s.size else np.zeros((0, 2))
    if bad.size == 0:
        return np.ones(bs.shape[0], dtype=bool), np.ones(len(run.blocks), dtype=bool)
    bad = np.sort(bad)

    def hit(lo, hi):
        k = np.searchsorted(bad, lo - reach)
        return (k < bad.size) & (bad[np.minimum(k, bad.size - 1)] <= hi + reach)

    near_c = hit(bs[:, 0], bs[:, 1]) if bs.size else np.zeros(0, dtype=bool)
    b_lo = np.interp(run.s_raw[run.smp.block_start[:-1]], data.s, lay.data_u)
    b_hi = np.interp(run.s_raw[run.smp.block_start[1:]], data.s, lay.data_u)
    return near_c, hit(b_lo, b_hi)


def _line_segment(blocks, geo, live, feeds, tol) -> Segment:
    """A segment whose moves of non-zero length are one straight line: r(u) = a + u (b -
    a), of degree 1 (affine: the planner's closed-form S-curve plans it), each block
    its share of u by length (exact)."""
    a, b = geo.start[live[0]], geo.end[live[-1]]
    path = PiecewisePolyPath([0.0, 1.0], np.stack([a, b - a])[None, :, :])
    ends = np.zeros(len(blocks) + 1)
    ends[1:] = np.cumsum(np.where(geo.lengths > ZERO_LENGTH, geo.lengths, 0.0))
    bu = np.clip(ends / ends[-1], 0.0, 1.0)
    bu[-1] = 1.0
    bu = _ro(np.maximum.accumulate(bu))
    t = np.concatenate([np.zeros(4), np.ones(4)])
    c = a + np.array([0.0, 1 / 3, 2 / 3, 1.0])[:, None] * (b - a)
    return Segment(kind="feed", path=path, blocks=tuple(blocks), block_u=bu, feed_breaks=bu, feed=_ro(feeds),
                   tolerance=tol, spline=(t, c))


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
