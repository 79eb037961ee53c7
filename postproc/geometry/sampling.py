"""Programmed geometry as a polyline: the points the curve fit works from.

Every block of a run of motions is sampled in its own parameter s in [0, 1]:

- a line by its end points, subdivided so that no chord is longer than ``spacing``
  (a line is its own chord: the polyline is exact);
- an arc or helix with a constant angle step small enough that the chord's sagitta is
  at most ``sagitta`` (for radius rho, step = 2 acos(1 - sagitta / rho)), and no chord
  longer than ``spacing``;
- a Bezier or NURBS curve by doubling a uniform parameter grid until the middle of every
  chord lies within ``sagitta`` of the curve (the curve is evaluated at every chord's
  mid-parameter), and no chord is longer than ``spacing``.

So the polyline lies within ``sagitta`` of the programmed path and the programmed path
within ``sagitta`` of the polyline (both ways); the fit's tolerance budget subtracts it.
Units: mm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gcode.program import Arc, Line, Motion, chord_lengths, line_ends

#: A move shorter than this (mm) is a zero-length move: it keeps its place in the block
#: map (a zero-width interval of u) but has no direction and no samples of its own.
ZERO_LENGTH = 1e-9

#: Most chords the sampler puts on one block (a bound on work, not on accuracy: at
#: 2**16 chords a block of 1 m would be sampled every 15 um).
MAX_CHORDS_PER_BLOCK = 2**16


@dataclass(frozen=True, eq=False)
class Samples:
    """The polyline of a run of blocks.

    points : (N, 3) samples in order, the first block's start first, the last block's end
        last; consecutive duplicates (zero-length moves) are kept out.
    block_start : (n_blocks + 1,) index into ``points`` of each block's start point; the
        last entry is N - 1 (the end).  A zero-length block starts and ends at the same index.
    lengths : (n_blocks,) length of each block (mm).
    params : (N,) each point's parameter s in its own block's [0, 1) (the last point: 1,
        the end of the last block).
    """

    points: np.ndarray
    block_start: np.ndarray
    lengths: np.ndarray
    params: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class RunGeometry:
    """Per-block arrays of a run of motions, computed once (lines vectorised).

    is_line (n,), start / end (n, 3), lengths (n,), t0 / t1 (n, 3) unit tangents at
    the start and the end (NaN for a zero-length block)."""

    is_line: np.ndarray
    start: np.ndarray
    end: np.ndarray
    lengths: np.ndarray
    t0: np.ndarray
    t1: np.ndarray


def run_geometry(blocks) -> RunGeometry:
    n = len(blocks)
    geoms = [m.geometry for m in blocks]
    is_line = np.fromiter((type(g) is Line for g in geoms), bool, count=n)
    start, end = line_ends(geoms)
    d = end - start
    lengths = chord_lengths(d)
    t0 = np.full((n, 3), np.nan)
    t1 = np.full((n, 3), np.nan)
    ok = is_line & (lengths > ZERO_LENGTH)
    t0[ok] = t1[ok] = d[ok] / lengths[ok, None]
    for i in np.nonzero(~is_line)[0]:
        m = blocks[i]
        lengths[i] = block_length(m)
        if lengths[i] > ZERO_LENGTH:
            t0[i], t1[i] = _curve_end_directions(m.geometry)
    return RunGeometry(is_line, start, end, lengths, t0, t1)


def block_length(m: Motion) -> float:
    g = m.geometry
    if isinstance(g, Line):
        return g.length
    length = getattr(g, "length", None)
    if length is not None:
        return float(length)
    pts = g.evaluate(np.linspace(0.0, 1.0, 257))
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


def _arc_params(g: Arc, sagitta: float, spacing: float, length: float) -> np.ndarray:
    rho = max(abs(g.r0), abs(g.r1), 1e-300)
    ratio = min(sagitta / rho, 1.0)
    step = 2.0 * np.arccos(1.0 - ratio) if ratio < 1.0 else np.pi / 2
    n = max(int(np.ceil(abs(g.sweep) / step)), int(np.ceil(length / spacing)), 2)
    n = min(n, MAX_CHORDS_PER_BLOCK)
    return np.linspace(0.0, 1.0, n + 1)


def _adaptive_params(g, sagitta: float, spacing: float, length: float) -> np.ndarray:
    n = max(4, int(np.ceil(length / spacing)))
    while True:
        s = np.linspace(0.0, 1.0, n + 1)
        p = g.evaluate(s)
        mid = g.evaluate(0.5 * (s[:-1] + s[1:]))
        a, b = p[:-1], p[1:]
        ab = b - a
        den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        w = np.clip(np.einsum("ij,ij->i", mid - a, ab) / den, 0.0, 1.0)
        err = np.linalg.norm(a + w[:, None] * ab - mid, axis=1)
        chord = np.sqrt(den)
        if (err.max() <= sagitta and chord.max() <= spacing) or n >= MAX_CHORDS_PER_BLOCK:
            return s
        n *= 2


def _dense_ends(s: np.ndarray, length: float, head: float, tail: float, step: float) -> np.ndarray:
    """s with samples ``step`` (mm, as a share of the block's length) apart added within
    ``head`` of the start and ``tail`` of the end (the block's parameter is taken as
    proportional to its length there: exact for arcs, close for splines)."""
    if not (length > 0 and step > 0):
        return s
    extra = []
    if head > 0:
        extra.append(np.arange(0.0, min(head, 0.5 * length), step) / length)
    if tail > 0:
        extra.append(1.0 - np.arange(0.0, min(tail, 0.5 * length), step) / length)
    if not extra:
        return s
    return np.union1d(s, np.clip(np.concatenate(extra), 0.0, 1.0))


def sample_blocks(blocks, geo: RunGeometry, sagitta: float, spacing: float, ends=None) -> Samples:
    """Sample a run of motions into one polyline (see the module docstring).

    The blocks must join (each starts where the previous one ends, as the reader makes
    them); lines are sampled vectorised, other blocks one by one.  ``ends``: {block:
    (head, tail, step)} (mm): curved blocks sampled at most ``step`` apart within
    ``head`` of their start and ``tail`` of their end (where a corner blend meets them,
    so that the fit there follows the curve, not its chords).
    """
    n_blocks = len(blocks)
    lengths = geo.lengths
    is_line = geo.is_line
    counts = np.zeros(n_blocks, dtype=np.int64)  # chords per block
    curved: dict[int, np.ndarray] = {}
    live = lengths > ZERO_LENGTH
    counts[is_line & live] = np.maximum(1, np.ceil(lengths[is_line & live] / spacing)).astype(np.int64)
    for i in np.nonzero(~is_line & live)[0]:
        g = blocks[i].geometry
        if isinstance(g, Arc):
            s = _arc_params(g, sagitta, spacing, lengths[i])
        else:
            s = _adaptive_params(g, sagitta, spacing, lengths[i])
        if ends and int(i) in ends:
            s = _dense_ends(s, lengths[i], *ends[int(i)])
        curved[int(i)] = (s, g.evaluate(s))
        counts[i] = s.size - 1
    block_start = np.concatenate([[0], np.cumsum(counts)])
    n_pts = int(block_start[-1]) + 1
    points = np.empty((n_pts, 3))
    params = np.empty(n_pts)
    # lines, vectorised: chord j of line i is start + (j / n_i) (end - start)
    li = np.nonzero(is_line & live)[0]
    if li.size:
        starts = geo.start[li]
        ends = geo.end[li]
        rep = counts[li]
        owner = np.repeat(np.arange(li.size), rep)
        first = np.repeat(block_start[li], rep)
        j = np.arange(owner.size) - np.repeat(np.cumsum(rep) - rep, rep)
        frac = (j / rep[owner])[:, None]
        points[first + j] = starts[owner] + frac * (ends[owner] - starts[owner])
        params[first + j] = frac[:, 0]
    for i, (s_i, pts) in curved.items():
        points[block_start[i] : block_start[i] + counts[i]] = pts[:-1]
        params[block_start[i] : block_start[i] + counts[i]] = s_i[:-1]
    # the end point of the run
    last_live = np.nonzero(live)[0]
    points[-1] = geo.end[int(last_live[-1])] if last_live.size else geo.end[-1]
    params[-1] = 1.0
    return Samples(points=points, block_start=block_start, lengths=lengths, params=params)


def _curve_end_directions(g) -> tuple[np.ndarray, np.ndarray]:
    out = []
    for s, sign in ((0.0, 1.0), (1.0, -1.0)):
        d = None
        if hasattr(g, "derivative"):
            d = np.asarray(g.derivative(np.array(s)), dtype=float) * 1.0
            if not np.linalg.norm(d) > 1e-12:
                d = None
        if d is None:  # degenerate derivative (coincident control points): a short chord
            for h in (1e-6, 1e-4, 1e-2):
                p = g.evaluate(np.array([s, s + sign * h]))
                d = (p[1] - p[0]) * sign
                if np.linalg.norm(d) > 1e-12:
                    break
        nd = np.linalg.norm(d)
        out.append(d / nd if nd > 1e-12 else np.full(3, np.nan))
    return out[0], out[1]


def end_curvatures(blocks) -> tuple[np.ndarray, np.ndarray]:
    """Curvature (1/mm) at the start and at the end of each block, shape (n,) each:
    0 for a line, 1 / rho for an arc (an upper bound for a helix, whose curvature is
    rho / (rho^2 + c^2)), |r' x r''| / |r'|^3 from a finite-difference second derivative
    for other curves (the corner blends need only its size)."""
    n = len(blocks)
    k0 = np.zeros(n)
    k1 = np.zeros(n)
    for i, m in enumerate(blocks):
        g = m.geometry
        if isinstance(g, Line):
            continue
        if isinstance(g, Arc):
            k0[i] = 1.0 / max(abs(g.r0), 1e-300)
            k1[i] = 1.0 / max(abs(g.r1), 1e-300)
            continue
        h = 1e-3
        for s, out in ((0.0, k0), (1.0, k1)):
            ss = np.array([0.0, h, 2 * h]) if s == 0.0 else np.array([1.0 - 2 * h, 1.0 - h, 1.0])
            p = g.evaluate(ss)
            d1 = (p[2] - p[0]) / (2 * h)
            d2 = (p[2] - 2 * p[1] + p[0]) / (h * h)
            sp = np.linalg.norm(d1)
            out[i] = np.linalg.norm(np.cross(d1, d2)) / sp**3 if sp > 1e-12 else 0.0
    return k0, k1
