"""A G-code program as jerkpost reads it: exact programmed geometry plus verbatim blocks.

Everything here is in millimetres, seconds and mm/s, in program (work) coordinates;
the reader converts G20 inches and F per minute at the border, once.  Each block keeps
its source line and original text so that writers can give it back.

Geometry objects are small and immutable with a vectorised ``evaluate(s)`` over the
block's own parameter s in [0, 1] (not arc length), like the rest of the project.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import NamedTuple

import numpy as np

from jerkpost.planner.quadrature import arc_length

# Arc planes: (first axis, second axis, normal axis).  G2/G3 turn from the first
# towards the second axis (G3 counter-clockwise seen from +normal), as in RS274/NGC:
# G17 XY, G18 ZX, G19 YZ.
PLANES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}


def _ro(a) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


# ----------------------------------------------------------------------------------
# Geometry
# ----------------------------------------------------------------------------------
class _RowView:
    """``Line.start`` / ``Line.end`` of a Line made by :func:`lines_between`: the view
    of its row, made when first read and then kept in the instance (like
    functools.cached_property, which in Python 3.11 takes a lock on every first read:
    1.4 against 0.5 us a Line's first read, measured on 100,000)."""

    def __init__(self, end: int):
        self.end = end

    def __set_name__(self, owner, name):
        self.name = name

    def __get__(self, line, owner=None):
        if line is None:
            return self
        d = line.__dict__
        view = d[self.name] = d["_pts"][d["_row"], self.end]
        return view


class Line:
    """Straight move from ``start`` to ``end`` (G0, G1); immutable.

    A Line made by :func:`lines_between` keeps its row of that call's one (m, 2, 3)
    array and makes its ``start`` and ``end`` (read-only views of the row) when they
    are first asked for: the reader makes one Line per G0/G1 block, and code that
    takes the coordinates of many Lines at once reads the rows (:func:`line_ends`)."""

    def __init__(self, start, end):
        d = self.__dict__
        d["start"] = _ro(start)
        d["end"] = _ro(end)

    def __setattr__(self, name, value):
        raise AttributeError(f"Line is immutable: cannot set {name!r}")

    def __delattr__(self, name):
        raise AttributeError(f"Line is immutable: cannot delete {name!r}")

    def __reduce__(self):  # its own coordinates only, not the array it is a row of
        return Line, (self.start, self.end)

    def __repr__(self) -> str:
        return f"Line(start={self.start!r}, end={self.end!r})"

    start = _RowView(0)
    end = _RowView(1)

    @classmethod
    def between(cls, start, end) -> "Line":
        """The same Line as ``Line(start, end)``, built with one array."""
        return lines_between([(start, end)])[0]

    def evaluate(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)[..., None]
        return self.start + s * (self.end - self.start)

    def derivative(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        return np.broadcast_to(self.end - self.start, s.shape + (3,)).copy()

    @cached_property
    def length(self) -> float:
        return float(chord_lengths((self.end - self.start)[None])[0])


def chord_lengths(d: np.ndarray) -> np.ndarray:
    """Lengths of the rows of ``d`` (m, 3), the chords end - start: the one formula of
    a line's length (Line.length, the lines of :func:`lines_between`, and
    sampling.run_geometry's vectorised lengths give the same bits)."""
    return np.sqrt(np.einsum("ij,ij->i", d, d))


def lines_between(points, lines: list | None = None) -> list:
    """Lines from ``points``, m (start, end) pairs, or m rows of the 6 numbers: the same
    as ``Line(start, end)`` for each, rows of one new read-only array, their lengths
    computed at once (the reader's hot path, one per G0/G1 block, fills ``lines``,
    made empty beforehand with ``object.__new__(Line)``)."""
    pts = np.array(points, dtype=float).reshape(-1, 2, 3)
    pts.setflags(write=False)
    if lines is None:
        lines = [object.__new__(Line) for _ in range(pts.shape[0])]
    lengths = chord_lengths(pts[:, 1] - pts[:, 0]).tolist()
    for row, (line, length) in enumerate(zip(lines, lengths)):
        d = line.__dict__
        d["_pts"] = pts
        d["_row"] = row
        d["length"] = length
    return lines


def line_ends(lines) -> tuple[np.ndarray, np.ndarray]:
    """(start, end), both (n, 3), of a sequence of geometries without making each Line's
    views: the Lines that are rows of the largest array among them (the reader's
    fast-path lines, :func:`lines_between` at the end of a read) in one gather, the
    others (other Lines, arcs, splines) one by one."""
    n = len(lines)
    dicts = [g.__dict__ for g in lines]
    bases = [d.get("_pts") for d in dicts]
    main = max((b for b in bases if b is not None), key=len, default=None)
    if main is not None and all(b is main for b in bases):
        rows = np.fromiter((d["_row"] for d in dicts), np.int64, count=n)
        return main[rows, 0], main[rows, 1]
    start, end = np.empty((n, 3)), np.empty((n, 3))
    if main is not None:
        mine = np.fromiter((b is main for b in bases), bool, count=n)
        rows = np.fromiter((d["_row"] for d, b in zip(dicts, bases) if b is main), np.int64)
        start[mine], end[mine] = main[rows, 0], main[rows, 1]
        others = np.nonzero(~mine)[0].tolist()
    else:
        others = range(n)
    for i in others:
        start[i], end[i] = lines[i].start, lines[i].end
    return start, end


@dataclass(frozen=True, eq=False)
class Arc:
    """Circular arc or helix (G2, G3) in the plane ``PLANES[plane]``.

    In the plane, the point at parameter s is centre + rho(s) (cos th, sin th), with
    th = theta0 + s * sweep and rho = r0 + s (r1 - r0) (LinuxCNC allows the end
    radius to differ from the start radius within a tolerance; the path is then this
    spiral).  Along the normal axis the tool moves linearly from start to end (helix).
    ``sweep`` is signed: > 0 counter-clockwise (G3), < 0 clockwise (G2), and includes
    the full turns of a P word.
    """

    start: np.ndarray
    end: np.ndarray
    center: np.ndarray  # full 3-vector; its normal component is unused
    plane: int  # 17, 18 or 19
    sweep: float
    r0: float
    r1: float
    theta0: float
    turns: int = 1  # rs274's "turns" count: sign = direction, |turns| - 1 full turns extra

    def __post_init__(self):
        for name in ("start", "end", "center"):
            object.__setattr__(self, name, _ro(getattr(self, name)))

    def evaluate(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        i, j, n = PLANES[self.plane]
        th = self.theta0 + s * self.sweep
        rho = self.r0 + s * (self.r1 - self.r0)
        out = np.empty(s.shape + (3,))
        out[..., i] = self.center[i] + rho * np.cos(th)
        out[..., j] = self.center[j] + rho * np.sin(th)
        out[..., n] = self.start[n] + s * (self.end[n] - self.start[n])
        return out

    def derivative(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        i, j, n = PLANES[self.plane]
        th = self.theta0 + s * self.sweep
        rho = self.r0 + s * (self.r1 - self.r0)
        dr = self.r1 - self.r0
        out = np.empty(s.shape + (3,))
        out[..., i] = dr * np.cos(th) - rho * self.sweep * np.sin(th)
        out[..., j] = dr * np.sin(th) + rho * self.sweep * np.cos(th)
        out[..., n] = self.end[n] - self.start[n]
        return out

    @cached_property
    def length(self) -> float:
        """Arc length: 16-point Gauss-Legendre over s in [0, 1]."""
        return arc_length(self.derivative, (0.0, 1.0), 16)


@dataclass(frozen=True, eq=False)
class RotatedArc:
    """An :class:`Arc` in the ZX or YZ plane of a rotated coordinate system (G10 L2 R):
    the arc, turned by ``rotation`` radians about Z, then moved by ``shift`` (mm):
    p = Rz(rotation) arc(s) + shift.  LinuxCNC's canon turns such an arc rigidly
    (its plane is then no axis plane).  Start, end and centre are in the turned frame;
    radii, sweep and turns are the arc's."""

    arc: Arc
    rotation: float
    shift: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "shift", _ro(self.shift))

    def _turn(self, p):
        c, s = np.cos(self.rotation), np.sin(self.rotation)
        p = np.array(p, dtype=float)
        x, y = p[..., 0].copy(), p[..., 1].copy()
        p[..., 0], p[..., 1] = c * x - s * y, s * x + c * y
        return p

    def evaluate(self, s) -> np.ndarray:
        return self._turn(self.arc.evaluate(s)) + self.shift

    def derivative(self, s) -> np.ndarray:
        return self._turn(self.arc.derivative(s))

    @cached_property
    def start(self) -> np.ndarray:
        return _ro(self._turn(self.arc.start) + self.shift)

    @cached_property
    def end(self) -> np.ndarray:
        return _ro(self._turn(self.arc.end) + self.shift)

    @cached_property
    def center(self) -> np.ndarray:
        return _ro(self._turn(self.arc.center) + self.shift)

    plane = property(lambda self: self.arc.plane)
    sweep = property(lambda self: self.arc.sweep)
    r0 = property(lambda self: self.arc.r0)
    r1 = property(lambda self: self.arc.r1)
    turns = property(lambda self: self.arc.turns)

    @property
    def length(self) -> float:
        return self.arc.length


@dataclass(frozen=True, eq=False)
class Bezier:
    """Polynomial Bezier curve with control points ``control`` (degree + 1, 3).

    G5 (cubic): P0 = start, P1 = start + (I, J), P2 = end + (P, Q), P3 = end.
    G5.1 (quadratic): P0 = start, P1 = start + (I, J), P2 = end.
    """

    control: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "control", _ro(self.control))

    @property
    def start(self) -> np.ndarray:
        return self.control[0]

    @property
    def end(self) -> np.ndarray:
        return self.control[-1]

    @staticmethod
    def _bernstein(ctrl: np.ndarray, s: np.ndarray) -> np.ndarray:
        # de Casteljau, vectorised over s
        pts = np.broadcast_to(ctrl, s.shape + ctrl.shape).copy()
        ss = s[..., None, None]
        for m in range(ctrl.shape[0] - 1, 0, -1):
            pts = (1.0 - ss) * pts[..., :m, :] + ss * pts[..., 1 : m + 1, :]
        return pts[..., 0, :]

    def evaluate(self, s) -> np.ndarray:
        return self._bernstein(self.control, np.asarray(s, dtype=float))

    def derivative(self, s) -> np.ndarray:
        d = self.control.shape[0] - 1
        hod = d * np.diff(self.control, axis=0)
        return self._bernstein(hod, np.asarray(s, dtype=float))

    @cached_property
    def length(self) -> float:
        """Arc length: 16-point Gauss-Legendre over s in [0, 1]."""
        return arc_length(self.derivative, (0.0, 1.0), 16)


@dataclass(frozen=True, eq=False)
class Nurbs:
    """Rational B-spline (G5.2/G5.3, G6.2): control points (n, 3), weights (n,),
    clamped knot vector (n + degree + 1,), degree.

    C(u) = sum_i N_{i,p}(u) w_i P_i / sum_i N_{i,p}(u) w_i  (Piegl & Tiller, eq. 4.1),
    u = k_first + s (k_last - k_first): ``evaluate(s)`` maps s in [0, 1] affinely onto
    the knot range, and ``derivative(s)`` is dC/ds (so it includes the factor
    k_last - k_first).  Evaluation goes through geomdl's ``NURBS.Curve`` (the
    intended use of geomdl in this project: holding and evaluating NURBS), built
    once per object on a knot vector normalised to [0, 1].
    """

    control: np.ndarray
    weights: np.ndarray
    knots: np.ndarray
    degree: int

    def __post_init__(self):
        for name in ("control", "weights", "knots"):
            object.__setattr__(self, name, _ro(getattr(self, name)))
        n = self.control.shape[0]
        if self.control.ndim != 2 or self.control.shape[1] != 3:
            raise ValueError("Nurbs control points must have shape (n, 3)")
        if self.weights.shape != (n,) or np.any(self.weights <= 0):
            raise ValueError("Nurbs needs one positive weight per control point")
        if self.knots.shape != (n + self.degree + 1,):
            raise ValueError("Nurbs needs n + degree + 1 knots")
        if np.any(np.diff(self.knots) < 0) or self.knots[-1] <= self.knots[0]:
            raise ValueError("Nurbs knots must be non-decreasing and span a range")

    @property
    def start(self) -> np.ndarray:
        return self.control[0]

    @property
    def end(self) -> np.ndarray:
        return self.control[-1]

    @cached_property
    def _curve(self):
        from geomdl import NURBS  # geomdl is only needed where NURBS are used

        curve = NURBS.Curve()
        curve.degree = int(self.degree)
        curve.ctrlpts = self.control.tolist()
        curve.weights = self.weights.tolist()
        k = self.knots
        curve.knotvector = ((k - k[0]) / (k[-1] - k[0])).tolist()
        return curve

    def evaluate(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        flat = np.clip(s.ravel(), 0.0, 1.0)
        pts = np.array(self._curve.evaluate_list(flat.tolist()), dtype=float)
        return pts.reshape(s.shape + (3,))

    def derivative(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        flat = np.clip(s.ravel(), 0.0, 1.0)
        crv = self._curve
        out = np.array([crv.derivatives(float(u), 1)[1] for u in flat], dtype=float)
        return out.reshape(s.shape + (3,))

    @cached_property
    def spans(self) -> np.ndarray:
        """Distinct knot values mapped to s in [0, 1] (the polynomial pieces)."""
        k = self.knots
        return np.unique((k - k[0]) / (k[-1] - k[0]))

    @cached_property
    def length(self) -> float:
        """Arc length: 16-point Gauss-Legendre on each quarter of every knot span
        (|C'| of a rational curve is not polynomial; quarters keep it accurate)."""
        sp = self.spans
        b = np.unique(np.concatenate([sp[:-1, None] + np.diff(sp)[:, None] * np.arange(4) / 4,
                                      sp[-1:, None]], axis=None))
        return arc_length(self.derivative, b, 16)


Geometry = Line | Arc | RotatedArc | Bezier | Nurbs


# ----------------------------------------------------------------------------------
# Blocks
# ----------------------------------------------------------------------------------
class Source(NamedTuple):
    """Where a block came from: file name for messages, 1-based line, and the text the
    G-code writers give back (without the line ending): the raw line, or for a line the
    reader evaluated (parameters, expressions, polar words) the same words with their
    values, so that the text means the same thing wherever it is written.  ``visit``
    counts the executions of a line run more than once (loops, subroutines), so that two
    passes through one line are two distinct sources.  (A NamedTuple: immutable, and
    the cheapest object to make once per block.)"""

    file: str
    line: int
    text: str
    visit: int = 0


@dataclass(frozen=True)
class Modal:
    """Modal state in force for a block (an immutable snapshot).

    units: "mm" or "inch" (G21/G20) -- the program's units, kept for the writers;
    plane: 17, 18, 19; distance / arc_distance: "absolute" or "incremental"
    (G90/G91, G90.1/G91.1); feed_mode: "per_minute" (G94) or "inverse_time" (G93);
    path_mode: "exact_path" (G61), "exact_stop" (G61.1) or "blend" (G64) -- G61 is
    exact PATH and G61.1 exact STOP in LinuxCNC (rs274 prints CANON_EXACT_PATH for G61
    and CANON_EXACT_STOP for G61.1; the reader follows it) -- with blend_tolerance
    (G64 P, mm; None when not given) and naive_tolerance (G64 Q, mm);
    wcs: the work offset selected, e.g. "G54" (positions stay in program coordinates).
    """

    units: str = "mm"
    plane: int = 17
    distance: str = "absolute"
    arc_distance: str = "incremental"
    feed_mode: str = "per_minute"
    path_mode: str = "blend"
    blend_tolerance: float | None = None
    naive_tolerance: float | None = None
    wcs: str = "G54"


@dataclass(frozen=True)
class Motion:
    """One programmed move.

    kind: "rapid" (G0), "line" (G1), "arc" (G2/G3), "bezier" (G5, G5.1), "nurbs"
    (G5.2/G5.3, G6.2).  ``feed`` is the programmed path speed in mm/s (None for a
    rapid, or under G93 where ``inverse_time`` gives the block's duration in s).
    A NURBS of several lines has its first line as ``source`` and the rest in
    ``extra_lines`` (every line up to and including the closing G5.3 / last knot
    line, comments included).

    ``unknown_axes`` names the axes (e.g. "XZ") whose START coordinate is not known
    from the program: after a probing move (G38.x), which stops where the probe touched
    the workpiece.  The reader then uses the probe's programmed end as a placeholder.  A
    rapid, or a feed move that is incremental in the unknown axes (its shape is known,
    its absolute position is not), can have unknown axes; a feed move whose shape
    depends on an unknown start becomes a Verbatim "opaque" block.  Everything else
    (canned cycles, G28/G30, G53, G92, G10, work offsets, tool lengths) the reader turns
    into known moves, in machine coordinates (see machine.py).
    """

    kind: str
    geometry: Geometry
    feed: float | None
    source: Source
    modal: Modal
    inverse_time: float | None = None
    extra_lines: tuple[Source, ...] = ()
    unknown_axes: str = ""

    @classmethod
    def quick(cls, kind: str, geometry, feed, source, modal) -> "Motion":
        """The same Motion as ``Motion(kind, geometry, feed, source, modal)``, without
        the frozen dataclass's per-field ``__init__`` (the reader's hot path).  The other
        fields keep their defaults as the class's attributes (a dataclass keeps them
        there): five entries fit a dictionary's smallest table, eight do not (184
        against 272 bytes a block, ``sys.getsizeof`` of its ``__dict__``)."""
        m = object.__new__(cls)
        m.__dict__.update(kind=kind, geometry=geometry, feed=feed, source=source, modal=modal)
        return m

    @property
    def start(self) -> np.ndarray:
        return self.geometry.start

    @property
    def end(self) -> np.ndarray:
        return self.geometry.end


@dataclass(frozen=True)
class Verbatim:
    """A block kept for the output as it was written.

    kind: "comment" (nothing but a comment, blank or %), "mode" (modal settings
    only, machine need not stop), "dwell" (G4, ``dwell`` seconds), "stop" (needs the
    machine at rest: spindle, coolant, tool change, program stop or end, feed-mode
    change), "opaque" (moves whose path cannot be known from the program: probing,
    feed moves from where a probe stopped, G88's manual retract; passed through for
    G-code output with the machine at rest before and after, refused for stream output).

    ``shares_line`` is True when this block is the non-motion part of a line that
    also produced a Motion (same ``source``): LinuxCNC executes S, T, M6, M3-M9,
    G4 and feed-mode changes before the line's motion and M0/M1/M2/M30/M60 after it,
    so the reader puts a Verbatim before or after the Motion.  Writers write such a
    line once.  ``reason`` says why a block is opaque or a stop (for messages).
    """

    kind: str
    source: Source
    modal: Modal
    dwell: float | None = None
    shares_line: bool = False
    reason: str = ""

    @property
    def needs_rest(self) -> bool:
        return self.kind in ("dwell", "stop", "opaque")


Block = Motion | Verbatim


@dataclass(frozen=True)
class Program:
    """An ordered list of blocks read from one file (with the subroutine files it
    calls), and the reader's warnings: defaults assumed for values the program never
    sets, each naming the line, the assumption and the option that changes it."""

    name: str
    blocks: tuple[Block, ...] = field(default_factory=tuple)
    warnings: tuple[str, ...] = ()
    #: (Source, reason) of the first line of each kind whose motion inverse-time G-code
    #: cannot write back (moves under a work offset, G92/G52, a rotation or a tool length
    #: offset; canned cycles): :func:`jerkpost.postproc.output.gcode_writer.check_resamplable`
    not_resamplable: tuple = ()
    #: the encoding the file was read in ("utf-8", or "latin-1" for bytes that are not
    #: UTF-8): the G-code writers write it back in the same, so that its comments keep
    #: their bytes
    encoding: str = "utf-8"

    # the blocks never change: each selection is made once (a pass over 100,000 blocks
    # took 25 ms, and a run asks for them several times)
    @cached_property
    def motions(self) -> tuple[Motion, ...]:
        return tuple(b for b in self.blocks if b.__class__ is Motion)

    @cached_property
    def opaque(self) -> tuple[Verbatim, ...]:
        """The blocks passed through unplanned whose motion cannot be known from the
        program: probing (G38.x), the feed moves that start where a probe stopped, and
        the manual retract of G88."""
        return tuple(b for b in self.blocks if b.__class__ is Verbatim and b.kind == "opaque")
