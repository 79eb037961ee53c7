"""Read an RS274/NGC (LinuxCNC dialect) G-code program into a :class:`Program`.

The reader is an interpreter: it runs the program as LinuxCNC's does (parameters,
expressions, O-word control flow and subroutines, polar coordinates, rotation, canned
cycles, offsets) and keeps what the machine does: exact geometry in millimetres, in
machine coordinates (machine.py), and the blocks that need the machine at rest.  It
does its own lexing (lexer.py; pygcode is not used).

LinuxCNC's interpreter (``rs274``, 2.9) is the reference; the rules below are the ones
it applies, measured with ``rs274 -g`` and read in its source (interp_arc.cc,
interp_convert.cc, interp_cycles.cc, interp_execute.cc, interp_find.cc,
interp_internal.hh, interp_read.cc, interp_o_word.cc, nurbs_additional_functions.cc):

Lexical
    Whitespace anywhere is ignored, letters are case-insensitive, ``N`` may only start
    a line.  ``(...)`` comments (not nested, closed on the line) and ``;`` comments
    (to the end of the line) may be mixed on one line.  A ``%`` line is allowed as the
    first non-blank line; the program then ends at the next ``%``.  Block delete
    ``/``: LinuxCNC's block-delete switch is OFF by default (``rs274 -b`` toggles it),
    so a ``/`` line is EXECUTED; jerkpost does the same.  Lines after M2/M30 or the
    closing ``%`` are not executed; they are kept as comment blocks.  A program
    without M2/M30 or closing ``%`` is read (rs274 complains only at end of file,
    after executing everything).  Refused: M98/M99 (Fanuc subroutines) and everything
    unknown.

Parameters and expressions (parameters.py, expressions.py)
    Every value may be an expression.  All the values of a line are read before any
    of its parameter settings takes effect, then the settings are made in line order,
    then the line runs (LinuxCNC's rule).

O-words (owords.py)
    sub/endsub/call/return, if/elseif/else/endif, while/endwhile, do/while,
    repeat/endrepeat, break/continue; subroutine files found in the program's folder
    or ``ReadOptions.subroutine_path``.  Each block keeps the file and line it came
    from; lines run more than once get distinct ``Source.visit`` numbers, and lines
    that were evaluated get a plain text (their words with values) for the writers.
    O-word lines and lines that only set parameters produce no block.

Polar coordinates and rotation
    ``@`` (radius) and ``^`` (angle, degrees) replace X Y: absolute under G90, added to
    the current polar position under G91 (interp_find.cc find_ends).  G10 L2/L20 R
    rotates the coordinate system about its origin; arcs outside G17 under a rotation
    are turned rigidly (program.RotatedArc), as LinuxCNC's canon does.

Arcs (G2/G3, every plane; IJK or R; P turns; helical)
    Centre from IJK (incremental unless G90.1) or from R (|R| > half chord; R < 0
    takes the long way, LinuxCNC's arc_data_r formula).  Radius check, exactly as
    rs274 2.9 behaves (measured): with r1 = |start - centre|, r2 = |end - centre|,
    abs_err = |r1 - r2| and rel_err = abs_err / max(r1, r2), the arc is refused when
    abs_err > A AND rel_err > 0.001, with A = 2 * 0.01 * sqrt(2) mm = 0.028284 mm
    under G21 and 2 * 0.001 * sqrt(2) in = 0.0028284 in under G20 (LinuxCNC's
    CENTER_ARC_RADIUS_TOLERANCE and SPIRAL_RELATIVE_TOLERANCE).  (The LinuxCNC
    source read, interp_arc.cc at commit a877715, refuses when EITHER bound is
    exceeded; the installed 2.9 rs274 accepts e.g. r1 = 10, r2 = 10.015 mm and
    r1 = 1000, r2 = 1001 mm, so it needs both; jerkpost follows the installed one.)
    Zero radius: r1 or r2 below 0.00005 in = 0.00127 mm.  R arcs: refused when the
    half chord exceeds |R| by more than 0.00127 mm.  Accepted arcs with r1 != r2 are
    the spiral that program.Arc describes.  P must be an integer >= 1; start == end
    is a full circle.

Splines (splines.py)
    G5 (cubic Bezier: I J from the start, P Q from the end; without I J it continues
    from the previous G5 with I J = -P, -Q) and G5.1 (quadratic: I J) are XY only
    (G17), no Z, as in LinuxCNC.  G5.2 ... G5.3: the first control point is the
    current position (weight P of the G5.2 line when it has no X Y, else 1), each
    line with X Y adds a point with weight P > 0; order L (default 3; LinuxCNC only
    takes L > 3); the clamped uniform knot vector of
    nurbs_G5_knot_vector_creator: with n + 1 points and order k, knot i is 0 for
    i < k, i - k + 1 for k <= i <= n, n - k + 2 after.  Under G91 each control point
    is relative to the spline's START (LinuxCNC does not advance the current
    position while collecting points).  jerkpost refuses G5.2 outside G17 (rs274
    silently uses X Y there).  G6.2 (LinuxCNC 2.10 / Fanuc form, which rs274 2.9 does
    not know): first line ``G6.2 P<order> K<knot> X Y [Z] [R<weight>]`` starting at
    the current position, continuation lines ``X Y [Z] [R] K``, then knot-only lines
    (``K`` or ``G6.2 K``) until there are n + order knots; the knot vector must be
    clamped.  A ``Q`` word on the G6.2 line is accepted and has no effect here (its
    meaning in LinuxCNC 2.10 could not be confirmed).

Units and feeds
    Everything is converted to mm once, here; F is per minute and becomes mm/s.  As
    in LinuxCNC, F is applied before G20/G21 of the same line (LinuxCNC executes
    SET_FEED_RATE before USE_LENGTH_UNITS), so ``G20 F10`` in a mm program means
    10 mm/min.  A feed-mode change (G93/G94) resets the feed to 0, as in LinuxCNC.
    Under G93 each feed move needs F and Motion.inverse_time = 60 / F seconds, except
    that LinuxCNC never feeds slower than 0.1 program units per minute (inverse-time
    rate max(0.1, L F)), so a tiny move takes L / 0.1 minutes.

Modes
    G61 is exact PATH and G61.1 exact STOP (LinuxCNC; Modal.path_mode "exact_path"
    and "exact_stop"); G64 P Q tolerances are converted to mm.  G54-G59.3 are
    recorded in Modal.wcs.

Mixed lines
    LinuxCNC executes F, S, T, M6, M3-M5, M7-M9, G4 before the motion of the same
    line and M0/M1/M2/M30/M60 after it: a Verbatim "stop"/"dwell" with
    ``shares_line=True`` is put before or after the Motion (same Source).

The machine's state (machine.py, cycles.py)
    G92/G92.1/G92.2/G92.3, G52, G10 L1/L2/L10/L20, G54-G59.3 and G43/G43.1/G49 change
    the offsets; G28/G30 go through their intermediate point to the stored position,
    G53 moves are in machine coordinates; canned cycles G73, G81-G83, G85-G89 become
    their rapids, feeds, dwells and stops.  All of these are "mode" Verbatims or
    Motions: the program stays plannable and streamable.  The defaults are rs274's:
    every offset and stored position 0 (or from ``ReadOptions.var_file``), the start
    at machine X0 Y0 Z0 (or ``ReadOptions.start``).  Where the motion depends on such
    a default, the Program carries one warning naming the line, the assumption and
    the option that changes it.  Probing (G38.x) stays opaque: after it the probed
    axes are unknown (Motion.unknown_axes).

Speed
    Plain G0/G1/axis-only lines take a fast path (one regular expression, no word
    objects); tests check that it gives the same blocks as the general path.  Lines
    are parsed once and the parse is reused when loops and subroutines run them again.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from pathlib import Path

from .. import collector
from ..errors import GCodeError, InputError
from . import codes as C
from .codes import AXES, MM_PER_INCH, LineError as _Fail, gname as _gname
from .cycles import CycleError, CycleState, expand as expand_cycle
from .expressions import ExprError, evaluate, param_index
from .lexer import LexError, comments_of, parse_oword, parse_statement, split_comments, squeeze
from .machine import Offsets
from .owords import Executor, FlowError, index_file
from .parameters import Parameters, read_tool_table, read_var_file
from .program import Line, Modal, Motion, Program, Source, Verbatim, lines_between
from .splines import SplineBlocks, nurbs_knot_vector  # noqa: F401  (re-exported)
from .arcs import ArcBlocks

# A number of a word.  Its quantifiers are possessive (Python 3.11): in every pattern
# below a number is followed by a letter or the end, never by a digit or a dot, so
# giving characters back could never lead to another match; without the backtracking
# points a fast-path line matches in 0.73 us instead of 1.28 (tested against the
# ordinary quantifiers).
_NUMBER = r"[+-]?(?:\d++\.?+\d*+|\.\d++)"
# A line of words after comments, whitespace and case are dealt with.
_WORDS_RE = re.compile(rf"(?:[A-Z]{_NUMBER})*")
_WORD_RE = re.compile(rf"([A-Z])({_NUMBER})")
# Fast path: plain G0/G1 or axis-only lines (tested against the general path).
_FAST_RE = re.compile(
    r"(?:G0?([01])(?![\d.]))?"
    rf"(?:X({_NUMBER}))?"
    rf"(?:Y({_NUMBER}))?"
    rf"(?:Z({_NUMBER}))?"
    rf"(?:F({_NUMBER}))?"
)
#: var-file parameters that are lengths (converted from the file's units to mm)
_VAR_LENGTHS = frozenset([5161, 5162, 5163, 5181, 5182, 5183, 5211, 5212, 5213]
                         + [5221 + 20 * k + a for k in range(9) for a in range(3)])


@dataclass(frozen=True)
class ReadOptions:
    """What the reader takes from outside the program.

    subroutine_path: folders searched for ``<name>.ngc`` after the program's own folder;
    var_file: a LinuxCNC parameter file (offsets, stored positions); tool_table: a
    LinuxCNC tool table (tool length offsets for G43); var_units: the length unit of
    both files ("mm", or "inch" as standalone rs274 reads them);
    start: the machine position (mm) where the program starts (default X0 Y0 Z0, rs274's).
    """

    subroutine_path: tuple = ()
    var_file: str | None = None
    var_units: str = "mm"
    start: tuple | None = None
    tool_table: str | None = None


def _num_text(v: float) -> str:
    """A value as G-code text: up to 10 decimals, never an exponent, no "-0"."""
    r = repr(v)
    if "e" not in r:
        if r.endswith(".0"):
            r = r[:-2]
        return "0" if r == "-0" else r
    t = f"{v:.10f}".rstrip("0").rstrip(".")
    return "0" if t in ("-0", "") else t


#: the longest line LinuxCNC 2.9's interpreter reads (characters, without the line
#: end): rs274 reads a comment line of 252 characters and refuses one of 253 with
#: "Command too long"; it reads no line after the program's end (M2, M30, the closing
#: %), and neither does this reader (measured 2026-12-22)
MAX_LINE_CHARS = 252


class _Reader(SplineBlocks, ArcBlocks):
    def __init__(self, name: str, options: ReadOptions | None = None, path=None):
        self.name = name
        self.options = options or ReadOptions()
        self.path = Path(path) if path is not None else None
        self.blocks: list = []
        # the fast path's Lines, empty until the end of the read, and their (start, end)
        self._lines: list = []
        self._line_points: list = []
        self.warnings: list = []
        self._warned: set = set()
        # moves through a non-identity frame (_geom), and the lines inverse-time G-code
        # cannot write back (_not_resampled)
        self._framed = 0
        self._not_resamplable: dict = {}
        # modal state
        self.units = "mm"
        self.plane = 17
        self.distance = "absolute"
        self.arc_distance = "incremental"
        self.feed_mode = "per_minute"
        self.path_mode = "blend"
        self.blend_tol = None
        self.naive_tol = None
        self.wcs = "G54"
        self.retract_r = True  # G99, LinuxCNC's initial mode (rs274: a cycle with neither G98 nor G99 retracts to R)
        self.motion = None  # current motion mode (G code * 10) or None
        self._modal = None
        # parameters, offsets, position (mm, program coordinates)
        self.params = Parameters(self._var_values())
        self.params.computed_num = self._computed_num
        self.params.computed_named = self._computed_named
        self.offsets = Offsets(self.params)
        self.wcs = C.WCS_NAMES.get(540 + 10 * (self.offsets.wcs - 1) if self.offsets.wcs <= 6
                                   else 590 + self.offsets.wcs - 6, "G54")
        start = self.options.start
        self.pos = self.offsets.frame.from_machine(list(start) if start is not None else [0.0] * 3)
        self.known = [True, True, True]
        self.set_axes = [start is not None] * 3
        self.feed = 0.0  # mm/min under G94
        self.g5_prev = (0.0, 0.0)  # -P, -Q of the previous G5 (mm)
        self.cycle = CycleState()
        self.tools = self._tool_table()  # tool number -> Z length offset (mm); G10 L1/L10 set it
        self.tool = 0  # in the spindle
        self.spindle = None  # "cw", "ccw" or None (stopped)
        self.next_tool = 0
        # open multi-line splines
        self.nurbs = None
        self.g6 = None
        self.ended = False
        self.percent = False
        self.seen_code = False
        self._parsed: dict = {}
        self._settled = False
        self._start_warned = False

    def _tool_table(self) -> dict:
        if self.options.tool_table is None:
            return {}
        scale = MM_PER_INCH if self.options.var_units == "inch" else 1.0
        return {t: z * scale for t, z in read_tool_table(self.options.tool_table).items()}

    def _var_values(self) -> dict:
        if self.options.var_file is None:
            return {}
        values = read_var_file(self.options.var_file)
        if self.options.var_units == "inch":
            values = {k: v * MM_PER_INCH if k in _VAR_LENGTHS else v for k, v in values.items()}
        return values

    # -------------------------------------------------------------- helpers
    @property
    def modal(self) -> Modal:
        if self._modal is None:
            self._modal = Modal(
                units=self.units, plane=self.plane, distance=self.distance,
                arc_distance=self.arc_distance, feed_mode=self.feed_mode,
                path_mode=self.path_mode, blend_tolerance=self.blend_tol,
                naive_tolerance=self.naive_tol, wcs=self.wcs)
        return self._modal

    def _set(self, attr, value):
        if getattr(self, attr) != value:
            setattr(self, attr, value)
            self._modal = None

    def _scale(self) -> float:
        return MM_PER_INCH if self.units == "inch" else 1.0

    def _unknown(self, axes=(0, 1, 2)):
        for a in axes:
            self.known[a] = False

    def _unknown_str(self) -> str:
        k = self.known
        if k[0] and k[1] and k[2]:
            return ""
        return "".join(AXES[a] for a in range(3) if not k[a])

    def _warn(self, key, src, text):
        if key not in self._warned:
            self._warned.add(key)
            self.warnings.append(f"{src.file}:{src.line}: {text}")

    def _geom(self, g, rapid=False):
        """Program -> machine coordinates (identity without offsets).  A feed move through
        another frame is counted (``_framed``; a rapid is written as it was by every
        writer, and the controller applies the offset to it)."""
        if self.offsets.identity:
            return g
        self._framed += not rapid
        frame = self.offsets.frame
        return frame.geometry(g)

    def _note_move(self, src, kind, absolute, depends=None):
        """Warn once when a feed move's path depends on a start coordinate the program
        never set (rs274's start position is then assumed): ``depends`` are the axes
        its shape needs the start of (default: those it gives absolutely).  Every move
        sets the axes it gives absolutely."""
        sa = self.set_axes
        if sa[0] and sa[1] and sa[2]:
            return
        if kind != "rapid" and not self._start_warned:
            unset = [a for a in (absolute if depends is None else depends) if not sa[a]]
            if unset:
                self._start_warned = True
                if self.options.start is None:
                    names = " ".join(f"{AXES[a]}0" for a in sorted(set(unset)))
                    self._warn("start", src, f"this feed move starts from {names} (machine), a "
                               "position the program never sets: rs274's start position is "
                               "assumed; --start X Y Z sets it")
        for a in absolute:
            sa[a] = True

    def _computed_num(self, index):
        s = self._scale()
        if 5420 <= index <= 5422:
            return self.pos[index - 5420] / s
        if 5423 <= index <= 5428:
            return 0.0
        if index == 5220:
            return float(self.offsets.wcs)
        if index == 5400:
            return float(self.tool)
        if index == 5403:
            return self.offsets.tool[2] / s
        if 5401 <= index <= 5409:
            return 0.0
        return None

    def _computed_named(self, name):
        s = self._scale()
        table = {
            "_x": lambda: self.pos[0] / s, "_y": lambda: self.pos[1] / s, "_z": lambda: self.pos[2] / s,
            "_metric": lambda: 1.0 if self.units == "mm" else 0.0,
            "_imperial": lambda: 1.0 if self.units == "inch" else 0.0,
            "_absolute": lambda: 1.0 if self.distance == "absolute" else 0.0,
            "_incremental": lambda: 1.0 if self.distance == "incremental" else 0.0,
            "_retract_r_plane": lambda: 1.0 if self.retract_r else 0.0,
            "_retract_old_z": lambda: 0.0 if self.retract_r else 1.0,
            "_coord_system": lambda: float({v: k for k, v in C.WCS_NAMES.items()}[self.wcs]),
            "_plane": lambda: float(self.plane * 10),
            "_feed": lambda: self.feed / s,
            "_motion_mode": lambda: float(self.motion if self.motion is not None else 800),
            "_call_level": lambda: float(self.params.depth),
            "_current_tool": lambda: float(self.tool),
            "_selected_tool": lambda: float(self.next_tool),
            "_task": lambda: 0.0,
            "_value": lambda: 0.0, "_value_returned": lambda: 0.0,
        }
        fn = table.get(name)
        return None if fn is None else fn()

    def _end_point(self, params, scale):
        """find_ends: target point of the axis words (mm), and which are absolute;
        polar ``@`` ``^`` in the XY plane (interp_find.cc)."""
        end = list(self.pos)
        absolute = []
        inc = self.distance == "incremental"
        for a, letter in enumerate(AXES):
            v = params.get(letter)
            if v is not None:
                if inc:
                    end[a] = self.pos[a] + v * scale
                else:
                    end[a] = v * scale
                    absolute.append(a)
        if "@" in params or "^" in params:
            self._polar(end, params, scale, inc)
            if not inc:
                absolute.extend((0, 1))
        return end, absolute

    def _polar(self, end, params, scale, inc):
        if "X" in params or "Y" in params:
            raise _Fail("cannot give X or Y words with polar coordinates (@ ^)")
        x, y = self.pos[0], self.pos[1]
        if not inc:
            rad = params["@"] * scale if "@" in params else None
            th = math.radians(params["^"]) if "^" in params else None
            if rad is None or th is None:
                if x == 0 and y == 0 and th is None:
                    raise _Fail("an angle (^) is needed for polar coordinates at the origin")
                rad = math.hypot(y, x) if rad is None else rad
                th = math.atan2(y, x) if th is None else th
        else:
            if x == 0 and y == 0:
                raise _Fail("incremental (G91) polar coordinates are indeterminate at the origin")
            rad = math.hypot(y, x) + params.get("@", 0.0) * scale
            th = math.atan2(y, x) + math.radians(params.get("^", 0.0))
        end[0], end[1] = rad * math.cos(th), rad * math.sin(th)

    # -------------------------------------------------------------- driver
    def run(self, text: str) -> Program:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
        lines = text.split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        try:
            main = index_file(self.name, lines)
            Executor(main, self.path, self.options.subroutine_path, self.params,
                     self._run_line, self._oword_values, self).run()
        except FlowError as exc:
            raise GCodeError(exc.file, exc.line, exc.message) from None
        if self.nurbs is not None:
            raise GCodeError(self.name, self.nurbs["src"].line, "G5.2 NURBS has no closing G5.3")
        if self.g6 is not None:
            self._g6_finish(None)
        if self.percent and not self.ended:
            raise GCodeError(self.name, len(lines), "program starts with '%' but has no closing '%'")
        if self._lines:
            lines_between(self._line_points, self._lines)
        self._lines, self._line_points = [], []  # freed now, not when the reader is collected
        return Program(self.name, tuple(self.blocks), tuple(self.warnings), tuple(self._not_resamplable.values()))

    def _not_resampled(self, kind, src, reason):
        """The first line of ``kind`` whose motion inverse-time G-code cannot write back."""
        if kind not in self._not_resamplable:
            self._not_resamplable[kind] = (src, reason)

    def _run_line(self, code, k, visit):
        raw = code.lines[k]
        src = Source(code.name, k + 1, raw, visit)
        try:
            if self.ended:
                self._verbatim("comment", src, reason="after the end of the program")
                return
            if len(raw) > MAX_LINE_CHARS:
                raise _Fail(f"the line is {len(raw)} characters long; LinuxCNC reads at most {MAX_LINE_CHARS} "
                            "(rs274: 'Command too long')")
            stripped = raw.strip()
            fast = self.nurbs is None and self.g6 is None
            if fast and self._settled and stripped and stripped[0] != "/" and stripped != "%":
                self.seen_code = True
                m = _FAST_RE.fullmatch(stripped.replace(" ", ""))
                if m is not None and m.group(0) and self._fast(src, m):
                    return
                fast = False  # tried
            framed = self._framed
            self._line(src, stripped, code, fast)
            if self._framed != framed:
                self._not_resampled("frame", src, "it moves under a work offset, G92/G52, a rotation or a tool "
                                    "length offset, and the resampled moves are machine coordinates")
        except LexError as exc:
            msg = str(exc)
            raise GCodeError(code.name, k + 1, msg if msg.startswith("cannot read")
                             else f"cannot read the line: {msg}") from None
        except (_Fail, ExprError, CycleError) as exc:
            raise GCodeError(code.name, k + 1, str(exc)) from None
        except (GCodeError, InputError):
            raise
        except Exception as exc:  # a bug must still name the line
            raise GCodeError(code.name, k + 1,
                             f"internal error reading this line: {type(exc).__name__}: {exc}") from None

    def _oword_values(self, code, k):
        key = ("o", id(code), k)
        ow = self._parsed.get(key)
        try:
            if ow is None:
                parts, _ = split_comments(code.lines[k].strip().lstrip("/"))
                text = squeeze(parts)
                if text.startswith("n"):
                    text = text.lstrip("n0123456789.")
                ow = self._parsed[key] = parse_oword(text)
            return ow, [evaluate(a, self.params) for a in ow.args]
        except (LexError, ExprError) as exc:
            raise FlowError(code.name, k + 1, str(exc)) from None

    def _verbatim(self, kind, src, **kw):
        self.blocks.append(Verbatim(kind, src, self.modal, **kw))

    def _line(self, src: Source, stripped: str, code=None, fast=True):
        if not stripped:
            self._collect_or_comment(src)
            return
        if stripped == "%":
            self._percent(src)
            return
        self.seen_code = True
        if stripped[0] == "/":  # block delete: LinuxCNC's switch is off by default
            stripped = stripped[1:]
            fast = self.nurbs is None and self.g6 is None
        if fast and (id(code), src.line) not in self._parsed:
            m = _FAST_RE.fullmatch(stripped.replace(" ", ""))
            if m is not None and m.group(0) and self._fast(src, m):
                return
        words, src = self._words(src, stripped, code)
        if words is None:
            return
        if not words:
            self._collect_or_comment(src)
            return
        self._block(src, words)
        self._settle()

    def _settle(self):
        """May the next plain G0/G1 line take the fast path (absolute moves, every axis
        known and set, no offsets)?  Recomputed after every general-path line."""
        k, sa = self.known, self.set_axes
        self._settled = (k[0] and k[1] and k[2] and (self._start_warned or sa[0] and sa[1] and sa[2])
                         and self.offsets.identity and self.distance == "absolute"
                         and self.feed_mode == "per_minute")

    def _percent(self, src):
        if not self.seen_code and not self.percent:
            self.percent = True
            self.seen_code = True
            self._verbatim("comment", src)
            return
        if self.percent:
            self._check_open(src)
            self.ended = True
            self._verbatim("comment", src, reason="end of program ('%')")
            return
        raise _Fail("'%' is only allowed as the first line and to close such a program")

    def _words(self, src, stripped, code):
        """(words, source) of a line; words None for a line that only sets parameters.
        The parse of a line is kept: loops and subroutines run it again."""
        key = (id(code), src.line)
        st = self._parsed.get(key)
        if st is None:
            st = self._parsed[key] = self._parse(stripped)
        if st.__class__ is list:  # plain words
            return st, src
        ctx = self.params
        words = [(a, v if v.__class__ is float else v(ctx)) for a, v in st.words]
        if st.settings:
            self._settings(st.settings)
            if not words:
                return None, src
        if not st.plain:
            text = " ".join([a + _num_text(v) for a, v in words])
            if "(" in src.text or ";" in src.text:
                text = f"{text} {comments_of(src.text)}".rstrip()
            src = Source(src.file, src.line, text, src.visit)
        return words, src

    @staticmethod
    def _parse(stripped):
        """A line -> its plain words (a list) or a lexer Statement."""
        parts, _ = split_comments(stripped)
        text = "".join("".join(parts).split()).upper()
        if not text:
            return []
        if "#" not in text and "[" not in text and "@" not in text and "^" not in text \
                and text[0] != "O" and _WORDS_RE.fullmatch(text):
            return [(a, float(t)) for a, t in _WORD_RE.findall(text)]
        if text[0] == "O":
            raise _Fail("cannot read the O-word (o<name> or oNUMBER followed by sub, call, "
                        "if, while, do, repeat, ...)")
        return parse_statement(text.lower())

    def _settings(self, settings):
        """Read every value first, then set (LinuxCNC: reads before writes on a line)."""
        ctx = self.params
        done = []
        for (kind, target), value in settings:
            v = evaluate(value, ctx)
            if kind == "named":
                done.append((kind, target, v))
            else:
                done.append((kind, param_index(evaluate(target, ctx)), v))
        for kind, target, v in done:
            if kind == "named":
                self.params.set_named(target, v)
            else:
                self.params.set_num(target, v)

    def _collect_or_comment(self, src):
        if self.nurbs is not None:
            self.nurbs["lines"].append(src)
        elif self.g6 is not None:
            self.g6["lines"].append(src)
        else:
            self._verbatim("comment", src)

    def _check_open(self, src):
        if self.nurbs is not None:
            raise _Fail(f"G5.2 NURBS started on line {self.nurbs['src'].line} is not closed by G5.3")
        if self.g6 is not None:
            self._g6_finish(src)

    # -------------------------------------------------------------- fast path
    def _fast(self, src, m) -> bool:
        """Plain ``G0``/``G1``/axis/F lines; returns False to use the general path.

        Gives the same blocks as the general path (tests/postproc/gcode/test_reader.py checks
        this on random lines)."""
        g, xs, ys, zs, fs = m.groups()
        if g is None and self.motion not in (0, 10):
            return False
        if xs is None and ys is None and zs is None:
            return False
        code = self.motion if g is None else (0 if g == "0" else 10)
        scale = MM_PER_INCH if self.units == "inch" else 1.0
        if fs is not None:
            if self.feed_mode != "per_minute":
                return False
            f = float(fs)
            if f < 0:
                return False
            self.feed = f * scale
        if g is not None:
            if self.motion != code:
                self.cycle.initial = None
            self.motion = code
        if not self._settled:
            params = {}
            if xs is not None:
                params["X"] = float(xs)
            if ys is not None:
                params["Y"] = float(ys)
            if zs is not None:
                params["Z"] = float(zs)
            self._straight(src, code, params, scale, None)
            self._settle()
            return True
        start = self.pos
        end = [start[0] if xs is None else float(xs) * scale,
               start[1] if ys is None else float(ys) * scale,
               start[2] if zs is None else float(zs) * scale]
        if code == 0:
            feed = None
        elif self.feed_mode != "per_minute":
            raise _Fail("F word missing with inverse time (G93) G1 move")
        elif self.feed <= 0.0:
            raise _Fail("cannot do G1 with zero feed rate (F0, or no F given)")
        else:
            feed = self.feed / 60.0
        self.pos = end
        # the Line gets its coordinates at the end of the read (lines_between: one array)
        line = object.__new__(Line)
        self._lines.append(line)
        self._line_points.append((*start, *end))
        self.blocks.append(Motion.quick("rapid" if code == 0 else "line", line, feed, src, self.modal))
        return True

    def run_lines(self, code, k: int, end: int, owords) -> int:
        """Lines k .. end - 1 of ``code``, run once (visit 0), up to the first O-word
        line or the first line that does not take the fast path: read in one loop, the
        same blocks and state as :meth:`_run_line` gives them one by one (:meth:`_fast`
        on a settled state; tests/postproc/gcode/test_reader.py compares the two).
        Returns the index of the first line not read (``k`` for none): that line goes
        through :meth:`_run_line`, which also reports its errors (a G1 without feed)."""
        if self.ended or self.nurbs is not None or self.g6 is not None or not self._settled:
            return k
        lines, name = code.lines, code.name
        fullmatch = _FAST_RE.fullmatch
        scale = MM_PER_INCH if self.units == "inch" else 1.0
        modal = self.modal
        motion, feed = self.motion, self.feed
        x0, y0, z0 = self.pos
        blocks, points, fast_lines = self.blocks, self._line_points, self._lines
        quick, new, source = Motion.quick, object.__new__, tuple.__new__
        first = k
        while k < end and k not in owords:
            raw = lines[k]
            stripped = raw.strip()
            if not stripped or stripped[0] == "/" or stripped == "%":
                break
            m = fullmatch(stripped.replace(" ", ""))
            if m is None:
                break
            g, xs, ys, zs, fs = m.groups()
            if xs is None and ys is None and zs is None:
                break
            if g is None:
                if motion != 0 and motion != 10:
                    break
                kind = motion
            else:
                kind = 0 if g == "0" else 10
            f = feed
            if fs is not None:
                f = float(fs)
                if f < 0:
                    break
                f *= scale
            if kind == 10 and not f > 0.0:
                break
            if kind != motion:
                self.cycle.initial = None
                motion = kind
            feed = f
            x = x0 if xs is None else float(xs) * scale
            y = y0 if ys is None else float(ys) * scale
            z = z0 if zs is None else float(zs) * scale
            line = new(Line)
            fast_lines.append(line)
            points.append((x0, y0, z0, x, y, z))
            blocks.append(quick("rapid" if kind == 0 else "line", line, None if kind == 0 else feed / 60.0,
                                source(Source, (name, k + 1, raw, 0)), modal))  # Source(...) without its __new__
            x0, y0, z0 = x, y, z
            k += 1
        if k > first:
            self.seen_code = True
            self.motion, self.feed = motion, feed
            self.pos = [x0, y0, z0]
        return k

    # -------------------------------------------------------------- general path
    def _block(self, src, words):
        groups, mgroups, params = _classify(words)
        # ---- multi-line splines in progress
        if self.nurbs is not None:
            self._nurbs_line(src, groups, mgroups, params)
            return
        if self.g6 is not None:
            if self._g6_line(src, groups, mgroups, params):
                return
        rest_reasons, after = [], []  # stop reasons before the motion; (kind, reason) after
        f_inverse, dwell = self._before_motion(groups, mgroups, params, rest_reasons, after)
        self._modes(src, groups, params, rest_reasons)
        scale = self._scale()
        has_axes = any(a in params for a in "XYZ@^")
        motion_code = groups.get("motion")
        nonmodal = groups.get("nonmodal")
        if nonmodal is not None and nonmodal != 40:
            if nonmodal in (280, 300, 530) or (motion_code is not None and motion_code != 800):
                for_before = self._stops_before(src, rest_reasons, dwell)
                self.blocks.extend(for_before)
                rest_reasons, dwell = [], None
            self._nonmodal(src, nonmodal, motion_code, params, scale, rest_reasons, after)
            return
        if motion_code is not None:
            if motion_code not in C.CANNED and motion_code != self.motion:
                self.cycle.initial = None
            if motion_code not in C.CANNED:
                self.cycle.motion = None
            self.motion = None if motion_code == 800 else motion_code
            if motion_code == 800:
                if has_axes:
                    raise _Fail("axis words with G80 (LinuxCNC: cannot use axis values with G80)")
                self._emit_simple(src, None, "", rest_reasons, dwell, after)
                return
        if self.motion is None and has_axes:
            raise _Fail("axis words without a motion mode (none active: start, G80 or G5.3)")
        if not (motion_code is not None or has_axes):
            for letter in "IJKR":
                if letter in params:
                    raise _Fail(f"{letter} word with no G2, G3, G5 or G5.1 to use it")
            self._emit_simple(src, None, "", rest_reasons, dwell, after)
            return
        for_before = self._stops_before(src, rest_reasons, dwell)
        self.blocks.extend(for_before)
        self._motion(src, self.motion, params, scale, f_inverse, bool(for_before))
        self._emit_after(src, after)

    def _stops_before(self, src, rest_reasons, dwell):
        if rest_reasons:
            return [Verbatim("stop", src, self.modal, dwell=dwell, shares_line=True,
                             reason=", ".join(rest_reasons))]
        if dwell is not None:
            return [Verbatim("dwell", src, self.modal, dwell=dwell, shares_line=True)]
        return []

    def _motion(self, src, code, params, scale, f_inverse, shared):
        if code in C.CANNED:
            self._cycle(src, code, params, scale)
        elif code in (382, 383, 384, 385):
            self._probe(src, code, params, scale, shared)
        elif code in (0, 10):
            for letter in "IJKR":
                if letter in params:
                    raise _Fail(f"{letter} word with no G2, G3, G5 or G5.1 to use it")
            self._straight(src, code, params, scale, f_inverse, shared=shared)
        elif code in (20, 30):
            self._arc(src, code, params, scale, f_inverse)
        elif code in (50, 51):
            self._spline(src, code, params, scale, f_inverse)
        elif code == 52:
            self._nurbs_start(src, params, scale)
        elif code == 53:
            raise _Fail("G5.3 without G5.2 first")
        elif code == 62:
            self._g6_start(src, params, scale)
        else:  # pragma: no cover - all motion codes handled above
            raise _Fail(f"unsupported motion {_gname(code)}")

    def _before_motion(self, groups, mgroups, params, rest_reasons, after):
        """Feed mode, F, S, T, M codes, G4 (LinuxCNC executes them before the motion)."""
        units_before = self.units
        fm = groups.get("feed_mode")
        if fm is not None:
            new = "inverse_time" if fm == 930 else "per_minute"
            if new != self.feed_mode:
                self._set("feed_mode", new)
                self.feed = 0.0
                rest_reasons.append("feed-mode change")
        f_inverse = None
        if "F" in params:
            f = params["F"]
            if f < 0:
                raise _Fail("negative F word")
            if self.feed_mode == "per_minute":
                self.feed = f * (MM_PER_INCH if units_before == "inch" else 1.0)
            else:
                f_inverse = f
        if "S" in params:
            if params["S"] < 0:
                raise _Fail("negative S word")
            rest_reasons.append("spindle speed")
        if "T" in params:
            if params["T"] < 0 or params["T"] != int(params["T"]):
                raise _Fail("T word must be a non-negative integer")
            self.next_tool = int(params["T"])
        for code in mgroups.values():
            kind = C.M_GROUP[code][1]
            if kind == "stop":
                rest_reasons.append(f"M{code}")
                if code in (3, 4, 5):
                    self.spindle = {3: "cw", 4: "ccw", 5: None}[code]
                if code in (6, 61):
                    self.tool = self.next_tool if code == 6 else int(params.get("Q", self.tool))
            elif kind == "after":
                after.append(("stop", f"M{code}"))
        if "spindle_mode" in groups:
            rest_reasons.append(_gname(groups["spindle_mode"]))
        dwell = None
        if groups.get("nonmodal") == 40:
            if "P" not in params or params["P"] < 0:
                raise _Fail("G4 dwell needs a P word >= 0 (seconds)")
            dwell = params["P"]
        return f_inverse, dwell

    def _modes(self, src, groups, params, rest_reasons):
        """Plane, units, tool length, work offset, path control, distance modes."""
        if "plane" in groups:
            self._set("plane", groups["plane"] // 10)
        if "units" in groups:
            self._set("units", "inch" if groups["units"] == 200 else "mm")
        scale = self._scale()
        if "tool_length" in groups:
            self._tool_length(src, groups["tool_length"], params, scale)
        if "wcs" in groups:
            self._select_wcs(src, groups["wcs"])
        if "control" in groups:
            c = groups["control"]
            if c == 610:
                self._set("path_mode", "exact_path")
            elif c == 611:
                self._set("path_mode", "exact_stop")
            else:
                self._set("path_mode", "blend")
                p = params.get("P")
                q = params.get("Q")
                if p is not None and p < 0 or q is not None and q < 0:
                    raise _Fail("G64 P and Q must not be negative")
                self._set("blend_tol", None if p is None else p * scale)
                self._set("naive_tol", None if q is None else q * scale)
        if "distance" in groups:
            self._set("distance", "absolute" if groups["distance"] == 900 else "incremental")
        if "arc_distance" in groups:
            self._set("arc_distance", "absolute" if groups["arc_distance"] == 901 else "incremental")
        if "retract" in groups:
            self.retract_r = groups["retract"] == 990

    def _tool_length(self, src, code, params, scale):
        off = self.offsets
        if code == 490:
            new = 0.0
        elif code == 431:
            if "Z" not in params:
                raise _Fail("G43.1 needs a Z word (the tool length offset)")
            new = params.pop("Z") * scale  # the Z word is the offset, not a move
            params.pop("X", None)
            params.pop("Y", None)
        else:
            h = params.get("H", float(self.tool))
            if h != int(h) or h < 0:
                raise _Fail("H must be a non-negative integer")
            h = int(h)
            length = self.tools.get(h)
            if length is None:
                length = 0.0
                if h != 0:
                    self._warn(f"tool{h}", src, f"tool {h}'s length offset is not set by the program "
                               f"(G10 L1 P{h} Z...): 0 is assumed; --tool-table FILE sets it")
            new = length + (off.tool[2] if code == 432 else 0.0)
        if new != off.tool[2]:
            def update():
                off.tool[2] = new
            self.pos = off.change(self.pos, update)

    def _select_wcs(self, src, code):
        name = C.WCS_NAMES[code]
        index = C.WCS_INDEX[name]
        off = self.offsets
        base = 5221 + 20 * (index - 1)
        if index != 1 and not any(base + a in self.params.values for a in range(3)):
            self._warn(f"wcs{index}", src, f"{name}'s offsets are not set by the program: 0 is "
                       "assumed (rs274's default); --var-file FILE sets them")
        self.pos = off.change(self.pos, lambda: off.select(index))
        self._set("wcs", name)

    def _emit_after(self, src, after):
        for kind, reason in after:
            self._verbatim(kind, src, reason=reason, shares_line=True)
            if reason in ("M2", "M30"):
                self.ended = True

    def _emit_simple(self, src, kind, reason, rest_reasons, dwell, after):
        """A line without motion: one Verbatim (plus M0/M2... which end it)."""
        if kind is None:
            if rest_reasons or after:
                kind = "stop"
                reason = ", ".join(rest_reasons + [r for _, r in after])
            elif dwell is not None:
                kind = "dwell"
            else:
                kind = "mode"
        self._verbatim(kind, src, dwell=dwell, reason=reason)
        if any(r in ("M2", "M30") for _, r in after):
            self.ended = True

    # -------------------------------------------------------------- group 0
    def _nonmodal(self, src, code, motion_code, params, scale, rest_reasons, after):
        name = _gname(code)
        if code in (280, 300, 530):
            self._home_or_machine(src, code, motion_code, params, scale)
            self._emit_after(src, after)
            return
        if code == 100:
            reason = self._g10(src, params, scale)
        else:
            self._offset(src, code, params, scale)
            reason = f"{name} offset"
        if code == 281 or code == 301:
            reason = f"{name} stores the position"
        if motion_code is not None:
            if motion_code not in C.CANNED:
                self.cycle.motion = None
                self.cycle.initial = None
            self.motion = None if motion_code == 800 else motion_code
        kind = "stop" if rest_reasons else "mode"
        if rest_reasons:
            reason = reason + "; " + ", ".join(rest_reasons)
        self._verbatim(kind, src, reason=reason)
        self._emit_after(src, after)

    def _axis_values(self, params, scale) -> dict:
        return {a: params[AXES[a]] * scale for a in range(3) if AXES[a] in params}

    def _offset(self, src, code, params, scale):
        off = self.offsets
        values = self._axis_values(params, scale)
        if code == 920:
            if not values:
                raise _Fail("G92 needs at least one axis word")
            pos = list(self.pos)
            self.pos = off.change(self.pos, lambda: off.g92_set(pos, values))
            for a in values:
                self.set_axes[a] = True
        elif code == 520:
            self.pos = off.change(self.pos, lambda: off.g52_set(values))
        elif code in (921, 922):
            self.pos = off.change(self.pos, lambda: off.g92_reset(keep_parameters=code == 922))
        elif code == 923:
            if not any(5211 + a in self.params.values for a in range(3)):
                self._warn("g92.3", src, "G92.3 restores G92 offsets the program never set: 0 is "
                           "assumed; --var-file FILE sets them (#5211-#5213)")
            self.pos = off.change(self.pos, off.g92_restore)
        elif code in (281, 301):
            off.store(5161 if code == 281 else 5181, self.pos)

    def _g10(self, src, params, scale) -> str:
        lnum = params.get("L")
        if lnum not in (1.0, 2.0, 10.0, 11.0, 20.0):
            raise _Fail("G10 needs L1, L2, L10, L11 or L20")
        p = params.get("P", 0.0 if lnum in (2.0, 20.0) else None)
        if p is None or p != int(p):
            raise _Fail(f"G10 L{int(lnum)} needs an integer P word")
        p = int(p)
        values = self._axis_values(params, scale)
        off = self.offsets
        if lnum in (2.0, 20.0):
            if not 0 <= p <= 9:
                raise _Fail("G10 L2/L20: P must be 0 (active) or 1 (G54) .. 9 (G59.3)")
            rot = params.get("R")
            pos = list(self.pos)
            if lnum == 2.0:
                self.pos = off.change(self.pos, lambda: off.set_table(p, values, rot))
            else:
                self.pos = off.change(self.pos, lambda: off.set_table_here(p, pos, values, rot))
            return f"G10 L{int(lnum)} coordinate system {p or off.wcs}"
        if p < 0:
            raise _Fail("G10 L1/L10/L11: P must be a tool number >= 0")
        if 2 in values:
            if lnum == 1.0:
                self.tools[p] = values[2]
            else:  # L10/L11: the length that makes the current point read Z
                m = off.frame.to_machine(self.pos)
                self.tools[p] = m[2] - off.frame.g5x[2] - off.frame.g92[2] - values[2]
        return f"G10 L{int(lnum)} tool {p}"

    def _home_or_machine(self, src, code, motion_code, params, scale):
        """G28/G30 (through the intermediate point to the stored position) and G53 moves."""
        off = self.offsets
        given = [a for a in range(3) if AXES[a] in params]
        if "@" in params or "^" in params:
            raise _Fail(f"cannot use polar coordinates with {_gname(code)}")
        if code == 530:
            move = motion_code if motion_code is not None else self.motion
            if move not in (0, 10):
                raise _Fail("G53 (machine coordinates) is only allowed with G0 or G1")
            if motion_code is not None:
                self.motion = motion_code
            m = off.frame.to_machine(self.pos)
            for a in given:
                m[a] = params[AXES[a]] * scale
            self._straight_to(src, move, off.frame.from_machine(m), given)
            return
        if motion_code is not None:
            self.motion = None if motion_code == 800 else motion_code
        base = 5161 if code == 280 else 5181
        end, absolute = self._end_point(params, scale)
        self._straight_to(src, 0, end, absolute)
        if not any(base + a in self.params.values for a in range(3)):
            self._warn(f"home{base}", src, f"{_gname(code)} goes to the stored position "
                       f"#{base}-#{base + 2} = 0 0 0, which the program never sets: rs274's default "
                       "is assumed; --var-file FILE sets it")
        stored = off.stored(base)
        m = off.frame.to_machine(self.pos)
        for a in (given or (0, 1, 2)):
            m[a] = stored[a]
        self._straight_to(src, 0, off.frame.from_machine(m), given or (0, 1, 2))

    def _probe(self, src, code, params, scale, shared):
        end, _ = self._end_point(params, scale)
        self._verbatim("opaque", src, reason=f"probing {_gname(code)} (stops where the probe "
                       "touches the workpiece)", shares_line=shared)
        self.pos = end
        self._unknown()

    # -------------------------------------------------------------- canned cycles
    def _cycle(self, src, code, params, scale):
        if self.feed <= 0.0:
            raise _Fail(f"{_gname(code)}: cannot feed with zero feed rate (F0, or no F given)")
        if self.feed_mode == "inverse_time":
            raise _Fail(f"{_gname(code)}: canned cycles cannot run under inverse time (G93)")
        if code in (860, 870, 880) and self.spindle is None:
            raise _Fail(f"{_gname(code)}: the spindle is not turning (M3 or M4 first)")
        self._not_resampled("cycle", src, "its canned cycle would be written without its motion")
        moves, final = expand_cycle(code, params, self.cycle, self.pos, self.plane,
                                    self.distance == "incremental", self.retract_r, scale, self.units)
        path_mode = self.path_mode  # LinuxCNC runs a cycle in exact path mode (G61)
        self._set("path_mode", "exact_path")
        self._cycle_moves(src, moves)
        self._set("path_mode", path_mode)
        if code == 880:  # the operator retracts by hand: where to, the program cannot know
            self._verbatim("opaque", src, reason="G88 manual retract", shares_line=True)
        self.pos = final

    def _cycle_moves(self, src, moves):
        for kind, arg in moves:
            if kind in ("rapid", "feed"):
                self._straight_to(src, 0 if kind == "rapid" else 10, arg, (0, 1, 2))
            elif kind == "dwell":
                self._verbatim("dwell", src, dwell=arg, shares_line=True)
            else:
                self._verbatim("stop", src, reason=arg, shares_line=True)

    # -------------------------------------------------------------- straight moves
    def _straight_to(self, src, code, end, absolute):
        self._straight_end(src, code, end, absolute, None, True)

    def _straight(self, src, code, params, scale, f_inverse, shared=False):
        end, absolute = self._end_point(params, scale)
        self._straight_end(src, code, end, absolute, f_inverse, shared)

    def _straight_end(self, src, code, end, absolute, f_inverse, shared):
        start = self.pos
        unknown = self._unknown_str()
        for a in absolute:
            self.known[a] = True
        self.pos = end
        self._note_move(src, "rapid" if code == 0 else "line", absolute)
        if code == 0:
            geom = self._geom(Line.between(start, end), rapid=True)
            self.blocks.append(Motion("rapid", geom, None, src, self.modal, unknown_axes=unknown))
            return
        feed, f_inv = self._feed(f_inverse, "G1")
        geom = self._geom(Line.between(start, end))
        inv = None if f_inv is None else self._duration(f_inv, geom.length)
        if any(AXES[a] in unknown for a in absolute):
            self._verbatim("opaque", src, shares_line=shared,
                           reason=f"feed move from where a probe stopped ({unknown} not known)")
            return
        self.blocks.append(Motion("line", geom, feed, src, self.modal, inverse_time=inv,
                                  unknown_axes=unknown))

    def _feed(self, f_inverse, what):
        """(feed mm/s, None) under G94; (None, F) under G93 (see _duration)."""
        if self.feed_mode == "inverse_time":
            if f_inverse is None:
                raise _Fail(f"F word missing with inverse time (G93) {what} move")
            if f_inverse <= 0:
                raise _Fail("F must be positive under inverse time (G93)")
            return None, f_inverse
        if self.feed <= 0.0:
            raise _Fail(f"cannot do {what} with zero feed rate (F0, or no F given)")
        return self.feed / 60.0, None

    def _duration(self, f_inverse, length_mm):  # noqa: D401
        """Block time under G93, as LinuxCNC computes it (inverse_time_rate_*): the
        feed is max(0.1, L F) program units per minute, L the path length in program
        units, so the time is L / that rate (1/F minutes unless the move is tiny)."""
        if f_inverse is None:
            return None
        length = length_mm / self._scale()
        rate = max(0.1, length * f_inverse)
        return 60.0 * length / rate


def _classify(words):
    """Words -> (G codes by modal group, M codes by group, other words by letter)."""
    gs, ms, params = [], [], {}
    for idx, (letter, value) in enumerate(words):
        if letter == "G":
            code = int(round(value * 10))
            if abs(value * 10 - code) > 1e-6:
                raise _Fail(f"unknown G-code G{value}")
            gs.append(code)
        elif letter == "M":
            code = int(round(value * 10))
            if code % 10:
                raise _Fail(f"unknown M-code M{value}")
            ms.append(code // 10)
        elif letter == "N":
            if idx != 0:
                raise _Fail("N word must start the line")
        elif letter in C.LETTER_REFUSED:
            raise _Fail(C.LETTER_REFUSED[letter])
        else:
            if letter in params:
                raise _Fail(f"more than one {letter} word on the line")
            params[letter] = float(value)
    groups = {}
    for code in gs:
        if code in C.G_REFUSED:
            raise _Fail(C.G_REFUSED[code])
        grp = C.G_GROUP.get(code)
        if grp is None:
            raise _Fail(f"unsupported G-code {_gname(code)}")
        if grp in groups:
            raise _Fail("two G-codes from the same modal group: "
                        f"{_gname(groups[grp])} and {_gname(code)}")
        groups[grp] = code
    mgroups = {}
    for code in ms:
        if code in C.M_REFUSED:
            raise _Fail(C.M_REFUSED[code])
        if code not in C.M_GROUP:
            raise _Fail(f"unsupported M-code M{code}")
        grp = C.M_GROUP[code][0]
        if grp in mgroups:
            raise _Fail(f"two M-codes from the same modal group: M{mgroups[grp]} and M{code}")
        mgroups[grp] = code
    if len(ms) > 4:
        raise _Fail("more than four M words on the line")
    return groups, mgroups, params


def read_program(text: str, name: str = "<stdin>", options: ReadOptions | None = None,
                 path=None) -> Program:
    """Read G-code text; raises GCodeError("NAME:LINE: cause") on bad input.  ``path``
    (the program's file) is where ``o<name> call`` looks for ``name.ngc`` first.  The
    garbage collector is paused while reading (:mod:`jerkpost.postproc.collector`)."""
    with collector.paused():
        return _Reader(name, options, path).run(text)


def read_file(path, options: ReadOptions | None = None) -> Program:
    """Read a G-code file (bytes decoded as UTF-8, else Latin-1; CRLF handled)."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(name, None, f"cannot read the file: {exc.strerror or exc}") from None
    text, encoding = decode(data)
    return with_encoding(read_program(text, name, options, path), encoding)


def decode(data: bytes) -> tuple[str, str]:
    """(text, encoding) of a program's bytes: UTF-8, else Latin-1 (every byte is a
    character there); a UTF-8 byte-order mark is dropped."""
    encoding = "utf-8"
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text, encoding = data.decode("latin-1"), "latin-1"
    return (text[1:] if text.startswith("\ufeff") else text), encoding


def with_encoding(program: Program, encoding: str) -> Program:
    """``program`` marked as read in ``encoding`` (the writers write it back in it)."""
    return program if encoding == program.encoding else replace(program, encoding=encoding)
