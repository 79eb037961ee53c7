"""Read an RS274/NGC (LinuxCNC dialect) G-code program into a :class:`Program`.

pygcode reads the words of each line; jerkpost keeps its own modal state (pygcode's
``Machine`` moves straight to the end point of any spline and cannot be trusted with
positions) and builds exact geometry in millimetres, program coordinates.

LinuxCNC's interpreter (``rs274``, 2.9) is the reference; the rules below are the ones
it applies, measured with ``rs274 -g`` and read in its source (interp_arc.cc,
interp_convert.cc, interp_internal.hh, nurbs_additional_functions.cc):

Lexical
    Whitespace anywhere is ignored, letters are case-insensitive, ``N`` may only start
    a line.  ``(...)`` comments (not nested, closed on the line) and ``;`` comments
    (to the end of the line) may be mixed on one line.  A ``%`` line is allowed as the
    first non-blank line; the program then ends at the next ``%``.  Block delete
    ``/``: LinuxCNC's block-delete switch is OFF by default (``rs274 -b`` toggles it),
    so a ``/`` line is EXECUTED; jerkpost does the same.  Lines after M2/M30 or the
    closing ``%`` are not executed; they are kept as comment blocks.  A program
    without M2/M30 or closing ``%`` is read (rs274 complains only at end of file,
    after executing everything).  Refused:
    #parameters and [expressions], O-words, M98/M99, and everything unknown.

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

Splines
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
    recorded in Modal.wcs; positions stay in program coordinates.

Mixed lines
    LinuxCNC executes F, S, T, M6, M3-M5, M7-M9, G4 before the motion of the same
    line and M0/M1/M2/M30/M60 after it: a Verbatim "stop"/"dwell" with
    ``shares_line=True`` is put before or after the Motion (same Source).

Positions the program does not define
    The start position is not known (rs274 assumes 0, 0, 0; jerkpost uses 0 as a
    placeholder).  G28/G30, G53 moves, G38 probing, canned cycles, G92.1-G92.3, G52,
    G10 on the active offsets, a work-offset change, G43/G49 and M6 (after a tool
    change LinuxCNC re-reads the machine position) make the affected axes unknown
    again; G92 with axes sets them exactly.  Rapids, and feed moves incremental in
    the unknown axes, are Motions with ``unknown_axes``; a feed move whose shape
    would depend on an unknown coordinate becomes a Verbatim "opaque" block.

Speed
    Plain G0/G1/axis-only lines take a fast path (one regular expression, no word
    objects); tests check that it gives the same blocks as the general path.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from ..errors import GCodeError, InputError
from .program import (
    PLANES,
    Arc,
    Bezier,
    Line,
    Modal,
    Motion,
    Nurbs,
    Program,
    Source,
    Verbatim,
)

try:  # pygcode reads the words
    from pygcode.words import text2words
except Exception as exc:  # pragma: no cover - dependency missing
    raise ImportError("jerkpost needs pygcode") from exc

MM_PER_INCH = 25.4
#: LinuxCNC CENTER_ARC_RADIUS_TOLERANCE_{MM,INCH}, in mm
ARC_ABS_TOL_MM = {"mm": 2 * 0.01 * math.sqrt(2.0), "inch": 2 * 0.001 * math.sqrt(2.0) * MM_PER_INCH}
#: LinuxCNC SPIRAL_RELATIVE_TOLERANCE
ARC_REL_TOL = 0.001
#: LinuxCNC RADIUS_TOLERANCE_INCH (and its mm equivalent), in mm
RADIUS_TOL_MM = 0.00005 * MM_PER_INCH
#: two plane points closer than this (mm) make an IJK arc a full circle
FULL_CIRCLE_FUZZ = 1e-9

AXES = "XYZ"
_TWO_PI = 2.0 * math.pi

# A line of words after comments, whitespace and case are dealt with.
_WORDS_RE = re.compile(r"(?:[A-Z][+-]?(?:\d+\.?\d*|\.\d+))*")
_WORD_RE = re.compile(r"([A-Z])([+-]?(?:\d+\.?\d*|\.\d+))")
# Fast path: plain G0/G1 or axis-only lines (tested against the general path).
_FAST_RE = re.compile(
    r"(?:G0?([01])(?![\d.]))?"
    r"(?:X([+-]?(?:\d+\.?\d*|\.\d+)))?"
    r"(?:Y([+-]?(?:\d+\.?\d*|\.\d+)))?"
    r"(?:Z([+-]?(?:\d+\.?\d*|\.\d+)))?"
    r"(?:F([+-]?(?:\d+\.?\d*|\.\d+)))?"
)

# G codes (value * 10) -> modal group, as in LinuxCNC (interp_internal.hh)
_G_GROUP = {}
for _c in (0, 10, 20, 30, 50, 51, 52, 53, 62, 382, 383, 384, 385, 730, 760, 800,
           810, 820, 830, 840, 850, 860, 870, 880, 890):
    _G_GROUP[_c] = "motion"
for _c in (40, 100, 280, 281, 300, 301, 520, 530, 920, 921, 922, 923):
    _G_GROUP[_c] = "nonmodal"
_G_GROUP.update({170: "plane", 180: "plane", 190: "plane",
                 900: "distance", 910: "distance", 901: "arc_distance", 911: "arc_distance",
                 930: "feed_mode", 940: "feed_mode", 200: "units", 210: "units",
                 400: "cutter", 430: "tool_length", 431: "tool_length", 432: "tool_length",
                 490: "tool_length", 980: "retract", 990: "retract",
                 610: "control", 611: "control", 640: "control",
                 960: "spindle_mode", 970: "spindle_mode", 80: "lathe"})
for _c in (540, 550, 560, 570, 580, 590, 591, 592, 593):
    _G_GROUP[_c] = "wcs"

_G_REFUSED = {
    410: "cutter radius compensation (G41) is not supported",
    420: "cutter radius compensation (G42) is not supported",
    411: "dynamic cutter radius compensation (G41.1) is not supported",
    421: "dynamic cutter radius compensation (G42.1) is not supported",
    680: "coordinate rotation (G68) is not supported",
    690: "coordinate rotation (G69) is not supported",
    150: "polar coordinates (G15) are not supported",
    160: "polar coordinates (G16) are not supported",
    950: "feed per revolution (G95) is not supported",
    330: "spindle-synchronised motion (G33) is not supported",
    331: "rigid tapping (G33.1) is not supported",
    70: "lathe diameter mode (G7) is not supported",
    171: "plane G17.1 (UV axes) is not supported",
    181: "plane G18.1 (UW axes) is not supported",
    191: "plane G19.1 (VW axes) is not supported",
    740: "G74 is not supported",
}

_CANNED = {730, 760, 810, 820, 830, 840, 850, 860, 870, 880, 890}

# M codes -> (group, kind): kind "stop" before motion, "after" after motion, "mode"
_M_GROUP = {0: ("stop", "after"), 1: ("stop", "after"), 2: ("stop", "after"),
            30: ("stop", "after"), 60: ("stop", "after"),
            3: ("spindle", "stop"), 4: ("spindle", "stop"), 5: ("spindle", "stop"),
            19: ("spindle", "stop"), 6: ("toolchange", "stop"), 61: ("toolchange", "stop"),
            7: ("coolant", "stop"), 8: ("coolant", "stop"), 9: ("coolant", "stop"),
            48: ("override", "mode"), 49: ("override", "mode"), 50: ("override", "mode"),
            51: ("override", "mode"), 52: ("override", "mode"), 53: ("override", "mode")}
for _c in range(62, 69):
    _M_GROUP[_c] = ("io", "stop")
for _c in range(100, 200):
    _M_GROUP[_c] = ("user", "stop")
_M_REFUSED = {98: "subroutine call M98 is not supported",
              99: "subroutine return M99 is not supported",
              70: "modal state save/restore (M70) is not supported",
              71: "modal state save/restore (M71) is not supported",
              72: "modal state save/restore (M72) is not supported",
              73: "modal state save/restore (M73) is not supported"}

_LETTER_REFUSED = {c: f"axis {c} is not supported (jerkpost reads X Y Z only)" for c in "ABCUVW"}
_LETTER_REFUSED["D"] = "D word is not supported (cutter compensation is refused)"
_LETTER_REFUSED["E"] = "E word is not supported"
_LETTER_REFUSED["O"] = "O-word control flow and subroutines are not supported"

_WCS_NAMES = {540: "G54", 550: "G55", 560: "G56", 570: "G57", 580: "G58", 590: "G59",
              591: "G59.1", 592: "G59.2", 593: "G59.3"}
_WCS_INDEX = {name: i + 1 for i, name in enumerate(_WCS_NAMES.values())}


def _gname(code: int) -> str:
    return f"G{code // 10}" if code % 10 == 0 else f"G{code // 10}.{code % 10}"


def _fmt(v: float) -> str:
    return f"{v:.4f}"


class _Fail(Exception):
    """Internal: a message for the current line."""


def _split_comments(text: str):
    """Split a line into code parts and comment texts (LinuxCNC rules)."""
    if "(" not in text and ";" not in text:
        return [text], []
    code, comments = [], []
    i, n = 0, len(text)
    while i < n:
        p = text.find("(", i)
        q = text.find(";", i)
        if q != -1 and (p == -1 or q < p):
            code.append(text[i:q])
            comments.append(text[q + 1:])
            return code, comments
        if p == -1:
            code.append(text[i:])
            break
        code.append(text[i:p])
        e = text.find(")", p + 1)
        if e == -1:
            raise _Fail("unclosed comment '(' on this line")
        inner = text[p + 1:e]
        if "(" in inner:
            raise _Fail("nested comment '(' inside '(...)'")
        comments.append(inner)
        i = e + 1
    return code, comments


def _words(part: str):
    """Words of one comment-free code part: list of (letter, value)."""
    code = "".join(part.split()).upper()
    if not code:
        return []
    if "#" in code:
        raise _Fail("#parameters are not supported")
    if "[" in code or "]" in code:
        raise _Fail("[expressions] are not supported")
    if code[0] == "O":
        raise _Fail("O-word control flow and subroutines are not supported")
    if not _WORDS_RE.fullmatch(code):
        m = _WORDS_RE.match(code)
        bad = code[m.end():]
        raise _Fail(f"cannot read the words: bad text {bad[:20]!r}")
    code = code.replace("+", "")
    try:
        words = [(w.letter, w.value) for w in text2words(code)]
    except Exception as exc:  # pygcode raises assorted exceptions
        raise _Fail(f"cannot read the words: {exc}") from None
    # pygcode skips text it cannot place (e.g. the last digit of "G64.05"): every word
    # must be exactly the one the line spells
    spelled = _WORD_RE.findall(code)
    wrong = [a + t for (a, t), (b, v) in zip(spelled, words) if a != b or float(t) != float(v)]
    if wrong or len(spelled) != len(words):
        raise _Fail(f"cannot read the word {(wrong or [a + t for a, t in spelled[-1:]] or ['?'])[0]}")
    return words


class _Reader:
    def __init__(self, name: str):
        self.name = name
        self.blocks: list = []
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
        self.motion = None  # current motion mode (G code * 10) or None
        self._modal = None
        # machine state (mm, program coordinates)
        self.pos = [0.0, 0.0, 0.0]
        self.known = [False, False, False]
        self.feed = 0.0  # mm/min under G94
        self.g5_prev = (0.0, 0.0)  # -P, -Q of the previous G5 (mm)
        # open multi-line splines
        self.nurbs = None
        self.g6 = None
        self.ended = False
        self.percent = False
        self.seen_code = False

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

    def _end_point(self, params, scale):
        """find_ends: target point of the axis words (mm), and which are absolute."""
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
        return end, absolute

    # -------------------------------------------------------------- driver
    def run(self, text: str) -> Program:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
        lines = text.split("\n")
        if lines and lines[-1] == "":
            lines.pop()
        for number, raw in enumerate(lines, start=1):
            src = Source(self.name, number, raw)
            try:
                self._line(src, raw)
            except _Fail as exc:
                raise GCodeError(self.name, number, str(exc)) from None
            except GCodeError:
                raise
            except Exception as exc:  # a bug must still name the line
                raise GCodeError(self.name, number,
                                 f"internal error reading this line: {type(exc).__name__}: {exc}") from None
        if self.nurbs is not None:
            raise GCodeError(self.name, self.nurbs["src"].line, "G5.2 NURBS has no closing G5.3")
        if self.g6 is not None:
            self._g6_finish(None)
        if self.percent and not self.ended:
            raise GCodeError(self.name, len(lines), "program starts with '%' but has no closing '%'")
        return Program(self.name, tuple(self.blocks))

    def _verbatim(self, kind, src, **kw):
        self.blocks.append(Verbatim(kind, src, self.modal, **kw))

    def _line(self, src: Source, raw: str):
        if self.ended:
            self._verbatim("comment", src, reason="after the end of the program")
            return
        stripped = raw.strip()
        if not stripped:
            self._collect_or_comment(src)
            return
        if stripped == "%":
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
        self.seen_code = True
        if stripped[0] == "/":  # block delete: LinuxCNC's switch is off by default
            stripped = stripped[1:]
        if self.nurbs is None and self.g6 is None:
            m = _FAST_RE.fullmatch(stripped.replace(" ", ""))
            if m is not None and m.group(0) and self._fast(src, m):
                return
        parts, comments = _split_comments(stripped)
        words = []
        for part in parts:
            words.extend(_words(part))
        if not words:
            self._collect_or_comment(src)
            return
        self._block(src, words)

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
            self.motion = code
        k = self.known
        if not (k[0] and k[1] and k[2]) or self.distance != "absolute":
            params = {}
            if xs is not None:
                params["X"] = float(xs)
            if ys is not None:
                params["Y"] = float(ys)
            if zs is not None:
                params["Z"] = float(zs)
            self._straight(src, code, params, scale, None)
            return True
        start = self.pos
        end = [start[0] if xs is None else float(xs) * scale,
               start[1] if ys is None else float(ys) * scale,
               start[2] if zs is None else float(zs) * scale]
        self.pos = end
        if code == 0:
            self.blocks.append(Motion("rapid", Line(start, end), None, src, self.modal))
            return True
        if self.feed_mode != "per_minute":
            raise _Fail("F word missing with inverse time (G93) G1 move")
        if self.feed <= 0.0:
            raise _Fail("cannot do G1 with zero feed rate (no F given)")
        self.blocks.append(Motion("line", Line(start, end), self.feed / 60.0, src, self.modal))
        return True

    # -------------------------------------------------------------- general path
    def _block(self, src, words):
        # ---- words -> codes and parameters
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
            elif letter in _LETTER_REFUSED:
                raise _Fail(_LETTER_REFUSED[letter])
            else:
                if letter in params:
                    raise _Fail(f"more than one {letter} word on the line")
                params[letter] = float(value)
        groups = {}
        for code in gs:
            if code in _G_REFUSED:
                raise _Fail(_G_REFUSED[code])
            grp = _G_GROUP.get(code)
            if grp is None:
                raise _Fail(f"unsupported G-code {_gname(code)}")
            if grp in groups:
                raise _Fail("two G-codes from the same modal group: "
                            f"{_gname(groups[grp])} and {_gname(code)}")
            groups[grp] = code
        mgroups = {}
        for code in ms:
            if code in _M_REFUSED:
                raise _Fail(_M_REFUSED[code])
            if code not in _M_GROUP:
                raise _Fail(f"unsupported M-code M{code}")
            grp = _M_GROUP[code][0]
            if grp in mgroups:
                raise _Fail(f"two M-codes from the same modal group: M{mgroups[grp]} and M{code}")
            mgroups[grp] = code
        if len(ms) > 4:
            raise _Fail("more than four M words on the line")

        # ---- multi-line splines in progress
        if self.nurbs is not None:
            self._nurbs_line(src, groups, mgroups, params)
            return
        if self.g6 is not None:
            if self._g6_line(src, groups, mgroups, params):
                return

        units_before = self.units
        before, after = [], []  # (kind, reason, dwell)
        rest_reasons = []

        # ---- feed mode, F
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
        for grp, code in mgroups.items():
            kind = _M_GROUP[code][1]
            if kind == "stop":
                rest_reasons.append(f"M{code}")
                if code == 6:  # LinuxCNC re-reads the machine position after a tool change
                    self._unknown()
            elif kind == "after":
                after.append(("stop", f"M{code}", None))
        if "spindle_mode" in groups:
            rest_reasons.append(_gname(groups["spindle_mode"]))
        nonmodal = groups.get("nonmodal")
        dwell = None
        if nonmodal == 40:
            if "P" not in params or params["P"] < 0:
                raise _Fail("G4 dwell needs a P word >= 0 (seconds)")
            dwell = params["P"]

        # ---- modal settings (LinuxCNC order)
        if "plane" in groups:
            self._set("plane", groups["plane"] // 10)
        if "units" in groups:
            self._set("units", "inch" if groups["units"] == 200 else "mm")
        scale = self._scale()
        if "tool_length" in groups:
            rest_reasons.append(_gname(groups["tool_length"]))
            self._unknown((2,))
        if "wcs" in groups:
            name = _WCS_NAMES[groups["wcs"]]
            if name != self.wcs:
                self._set("wcs", name)
                self._unknown()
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

        has_axes = any(a in params for a in AXES)
        motion_code = groups.get("motion")

        # ---- group 0: passed through or computed
        if nonmodal is not None and nonmodal != 40:
            self._nonmodal(src, nonmodal, motion_code, params, scale, rest_reasons, after)
            return

        if motion_code is not None:
            # G80 ends a canned cycle (opaque like the cycle: where the cycle leaves the
            # tool is the machine's business); with no cycle active it only clears the
            # motion mode, a plain mode change
            in_cycle = self.motion in _CANNED
            self.motion = None if motion_code == 800 else motion_code
            if motion_code == 800:
                if has_axes:
                    raise _Fail("axis words with G80 (LinuxCNC: cannot use axis values with G80)")
                if in_cycle:
                    self._emit_simple(src, "opaque", "G80 (canned cycle cancel)", rest_reasons, dwell, after)
                else:
                    self._emit_simple(src, None, "", rest_reasons, dwell, after)
                return
        if self.motion is None and has_axes:
            raise _Fail("axis words without a motion mode (none active: start, G80 or G5.3)")
        triggers = motion_code is not None or has_axes
        if not triggers:
            for letter in "IJKR":
                if letter in params:
                    raise _Fail(f"{letter} word with no G2, G3, G5 or G5.1 to use it")
            self._emit_simple(src, None, "", rest_reasons, dwell, after)
            return

        code = self.motion
        # verbatim parts before the motion
        for_before = []
        if rest_reasons:
            for_before.append(Verbatim("stop", src, self.modal, dwell=dwell, shares_line=True,
                                       reason=", ".join(rest_reasons)))
        elif dwell is not None:
            for_before.append(Verbatim("dwell", src, self.modal, dwell=dwell, shares_line=True))

        if code in _CANNED or code in (382, 383, 384, 385):
            self.blocks.extend(for_before)
            if code in _CANNED:
                reason = f"canned cycle {_gname(code)}"
                if "L" in params and (params["L"] < 1 or params["L"] != int(params["L"])):
                    raise _Fail("L (repeat) must be a positive integer")
            else:
                reason = f"probing {_gname(code)}"
            self._verbatim("opaque", src, reason=reason, shares_line=bool(for_before))
            self._opaque_motion_positions(params, scale)
            self._unknown()
            self._emit_after(src, after)
            return

        if code in (0, 10):
            for letter in "IJKR":
                if letter in params:
                    raise _Fail(f"{letter} word with no G2, G3, G5 or G5.1 to use it")
            self.blocks.extend(for_before)
            self._straight(src, code, params, scale, f_inverse, shared=bool(for_before))
        elif code in (20, 30):
            self.blocks.extend(for_before)
            self._arc(src, code, params, scale, f_inverse)
        elif code in (50, 51):
            self.blocks.extend(for_before)
            self._spline(src, code, params, scale, f_inverse)
        elif code == 52:
            self.blocks.extend(for_before)
            self._nurbs_start(src, params, scale)
        elif code == 53:
            raise _Fail("G5.3 without G5.2 first")
        elif code == 62:
            self.blocks.extend(for_before)
            self._g6_start(src, params, scale)
        else:  # pragma: no cover - all motion codes handled above
            raise _Fail(f"unsupported motion {_gname(code)}")
        self._emit_after(src, after)

    def _emit_after(self, src, after):
        for kind, reason, _ in after:
            self._verbatim(kind, src, reason=reason, shares_line=True)
            if reason in ("M2", "M30"):
                self.ended = True

    def _emit_simple(self, src, kind, reason, rest_reasons, dwell, after):
        """A line without motion: one Verbatim (plus M0/M2... which end it)."""
        if kind is None:
            if rest_reasons or after:
                kind = "stop"
                reason = ", ".join(rest_reasons + [r for _, r, _ in after])
            elif dwell is not None:
                kind = "dwell"
            else:
                kind = "mode"
        self._verbatim(kind, src, dwell=dwell, reason=reason)
        if any(r in ("M2", "M30") for _, r, _ in after):
            self.ended = True

    # -------------------------------------------------------------- group 0
    def _nonmodal(self, src, code, motion_code, params, scale, rest_reasons, after):
        name = _gname(code)
        if code == 920:  # G92: exact
            given = [a for a in range(3) if AXES[a] in params]
            if not given:
                raise _Fail("G92 needs at least one axis word")
            for a in given:
                self.pos[a] = params[AXES[a]] * scale
                self.known[a] = True
            reason = "G92 offset"
        elif code in (921, 922, 923, 520):
            self._unknown()
            reason = f"{name} offset"
        elif code in (280, 300):
            given = [a for a in range(3) if AXES[a] in params]
            if given:
                end, _ = self._end_point(params, scale)  # intermediate point
                self.pos = end
            self._unknown(given if given else (0, 1, 2))
            reason = f"{name} move to a stored position"
        elif code in (281, 301):
            reason = f"{name} stores a position"
        elif code == 100:
            r = params.get("R")
            if r is not None and r != 0.0:
                raise _Fail("coordinate rotation (G10 L2/L20 with R) is not supported")
            lnum = params.get("L")
            if lnum in (2.0, 20.0):
                p = params.get("P", 0.0)
                if p == 0.0 or p == _WCS_INDEX[self.wcs]:
                    self._unknown()
            reason = "G10 offset/table setting"
        elif code == 530:
            if (motion_code if motion_code is not None else self.motion) not in (0, 10):
                raise _Fail("G53 (machine coordinates) is only allowed with G0 or G1")
            if motion_code is not None:
                self.motion = motion_code
            given = [a for a in range(3) if AXES[a] in params]
            for a in given:
                self.pos[a] = params[AXES[a]] * scale
            self._unknown(given)
            reason = "G53 machine-coordinate move"
        else:  # pragma: no cover
            raise _Fail(f"unsupported {name}")
        if motion_code is not None and code != 530:
            self.motion = None if motion_code == 800 else motion_code
        if rest_reasons:
            reason = reason + "; " + ", ".join(rest_reasons)
        self._verbatim("opaque", src, reason=reason)
        self._emit_after(src, after)

    def _opaque_motion_positions(self, params, scale):
        end, _ = self._end_point(params, scale)
        self.pos = end

    # -------------------------------------------------------------- straight moves
    def _straight(self, src, code, params, scale, f_inverse, shared=False):
        start = self.pos
        end, absolute = self._end_point(params, scale)
        unknown = self._unknown_str()
        for a in absolute:
            self.known[a] = True
        self.pos = end
        if code == 0:
            geom = Line(start, end)
            self.blocks.append(Motion("rapid", geom, None, src, self.modal, unknown_axes=unknown))
            return
        feed, f_inv = self._feed(f_inverse, "G1")
        geom = Line(start, end)
        inv = None if f_inv is None else self._duration(f_inv, geom.length)
        if any(AXES[a] in unknown for a in absolute):
            self._verbatim("opaque", src, shares_line=shared,
                           reason=f"feed move from an unknown position ({unknown} not known yet)")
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
            raise _Fail(f"cannot do {what} with zero feed rate (no F given)")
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

    # -------------------------------------------------------------- arcs
    def _arc(self, src, code, params, scale, f_inverse):
        name = "G2" if code == 20 else "G3"
        i, j, n = PLANES[self.plane]
        off = "IJK"
        has_ijk = any(c in params for c in off)
        if "R" not in params and not has_ijk:
            raise _Fail(f"{name}: R, I, J, K words all missing for arc")
        if "R" in params and has_ijk:
            raise _Fail(f"{name}: mixed radius (R) and centre (I J K) format")
        if off[n] in params:
            raise _Fail(f"{name}: {off[n]} word given for an arc in the {_PLANE_NAME[self.plane]} plane")
        p = params.get("P", 1.0)
        if p != int(p):
            raise _Fail(f"{name}: P (turns) must be an integer")
        turns_abs = int(p)
        if turns_abs < 1:
            raise _Fail(f"{name}: P (turns) must be 1 or more")
        feed, f_inv = self._feed(f_inverse, name)
        start = list(self.pos)
        end, absolute = self._end_point(params, scale)
        unknown = self._unknown_str()
        s1, s2, e1, e2 = start[i], start[j], end[i], end[j]
        if "R" in params:
            if AXES[i] not in params and AXES[j] not in params:
                raise _Fail(f"{name}: {AXES[i]} and {AXES[j]} words missing for an R arc "
                            f"in the {_PLANE_NAME[self.plane]} plane")
            radius = params["R"] * scale
            if e1 == s1 and e2 == s2:
                raise _Fail(f"{name}: current point same as end point of an R arc")
            c1, c2 = _centre_from_r(code, s1, s2, e1, e2, radius)
        else:
            if self.arc_distance == "absolute":
                for a in (i, j):
                    if off[a] not in params:
                        raise _Fail(f"{name}: {off[a]} word missing in absolute-centre (G90.1) arc")
                c1 = params[off[i]] * scale
                c2 = params[off[j]] * scale
            else:
                c1 = s1 + params.get(off[i], 0.0) * scale
                c2 = s2 + params.get(off[j], 0.0) * scale
        r0 = math.hypot(s1 - c1, s2 - c2)
        r1 = math.hypot(e1 - c1, e2 - c2)
        if "R" not in params:
            if r0 < RADIUS_TOL_MM or r1 < RADIUS_TOL_MM:
                raise _Fail(f"{name}: zero-radius arc (r1={_fmt(r0 / scale)}, r2={_fmt(r1 / scale)})")
            abs_err = abs(r0 - r1)
            rel_err = abs_err / max(r0, r1)
            if abs_err > ARC_ABS_TOL_MM[self.units] and rel_err > ARC_REL_TOL:
                u = "in" if self.units == "inch" else "mm"
                raise _Fail(
                    f"{name}: radius to end of arc differs from radius to start: "
                    f"r1={_fmt(r0 / scale)} r2={_fmt(r1 / scale)} {u} "
                    f"(|r1-r2| = {abs_err / scale:.4g} {u} exceeds "
                    f"{ARC_ABS_TOL_MM[self.units] / scale:.4g} {u} and {ARC_REL_TOL:.1%} of the radius)")
        for a in absolute:
            self.known[a] = True
        self.pos = end
        if any(AXES[a] in unknown for a in (i, j)) or (AXES[n] in unknown and n in absolute):
            self._verbatim("opaque", src,
                           reason=f"arc from an unknown position ({unknown} not known yet)")
            return
        th0 = math.atan2(s2 - c2, s1 - c1)
        th1 = math.atan2(e2 - c2, e1 - c1)
        if math.hypot(e1 - s1, e2 - s2) < FULL_CIRCLE_FUZZ:
            d = _TWO_PI if code == 30 else -_TWO_PI
        else:
            d = th1 - th0
            if code == 30:
                while d <= 0.0:
                    d += _TWO_PI
                while d > _TWO_PI:
                    d -= _TWO_PI
            else:
                while d >= 0.0:
                    d -= _TWO_PI
                while d < -_TWO_PI:
                    d += _TWO_PI
        sign = 1 if code == 30 else -1
        sweep = d + sign * (turns_abs - 1) * _TWO_PI
        centre = [0.0, 0.0, 0.0]
        centre[i], centre[j], centre[n] = c1, c2, start[n]
        geom = Arc(start=start, end=end, center=centre, plane=self.plane, sweep=sweep,
                   r0=r0, r1=r1, theta0=th0, turns=sign * turns_abs)
        # LinuxCNC's find_arc_length: start radius times the sweep, with the helix rise
        inv = self._duration(f_inv, math.hypot(r0 * sweep, end[n] - start[n]))
        self.blocks.append(Motion("arc", geom, feed, src, self.modal, inverse_time=inv,
                                  unknown_axes=unknown))

    # -------------------------------------------------------------- G5, G5.1
    def _spline(self, src, code, params, scale, f_inverse):
        name = "G5" if code == 50 else "G5.1"
        if self.plane != 17:
            raise _Fail(f"{name}: splines must be in the XY plane (G17)")
        if "Z" in params:
            raise _Fail(f"{name}: splines may not have motion in Z")
        if "R" in params or "K" in params:
            raise _Fail(f"{name}: R and K words are not used by splines")
        if self.feed_mode == "inverse_time":
            # rs274 applies no F to G5/G5.1 under G93 (it keeps the last rate)
            raise _Fail(f"{name}: splines under inverse time (G93) are not supported")
        feed, f_inv = self._feed(f_inverse, name)
        start = list(self.pos)
        end, absolute = self._end_point(params, scale)
        if code == 51:
            if "I" not in params or "J" not in params:
                raise _Fail("G5.1: both I and J must be given")
            if "P" in params or "Q" in params:
                raise _Fail("G5.1: P and Q words are not used (quadratic spline: I J only)")
            p1 = [start[0] + params["I"] * scale, start[1] + params["J"] * scale, start[2]]
            ctrl = [start, p1, end]
        else:
            if ("I" in params) != ("J" in params):
                raise _Fail("G5: give both I and J, or neither")
            if "I" in params:
                di, dj = params["I"] * scale, params["J"] * scale
            else:
                di, dj = self.g5_prev
            if "P" not in params or "Q" not in params:
                raise _Fail("G5: both P and Q must be given")
            dp, dq = params["P"] * scale, params["Q"] * scale
            ctrl = [start, [start[0] + di, start[1] + dj, start[2]],
                    [end[0] + dp, end[1] + dq, start[2]], end]
            self.g5_prev = (-dp, -dq)
        unknown = self._unknown_str()
        for a in absolute:
            self.known[a] = True
        self.pos = end
        if "X" in unknown or "Y" in unknown:
            self._verbatim("opaque", src, reason=f"spline from an unknown position ({unknown} not known yet)")
            return
        geom = Bezier(ctrl)
        self.blocks.append(Motion("bezier", geom, feed, src, self.modal,
                                  inverse_time=self._duration(f_inv, geom.length)))

    # -------------------------------------------------------------- G5.2 .. G5.3
    def _nurbs_start(self, src, params, scale):
        if self.plane != 17:
            raise _Fail("G5.2: NURBS must be in the XY plane (G17); jerkpost refuses them in G18/G19")
        if self.feed_mode != "per_minute":
            raise _Fail("G5.2: NURBS under inverse time (G93) are not supported")
        if self.feed <= 0.0:
            raise _Fail("G5.2: cannot make a NURBS with zero feed rate (no F given)")
        if self._unknown_str().replace("Z", ""):
            raise _Fail("G5.2: NURBS from an unknown position (give X and Y absolutely first)")
        for letter in "IJKRQZ":
            if letter in params:
                raise _Fail(f"G5.2: {letter} word is not used by NURBS")
        has_x, has_y = "X" in params, "Y" in params
        if has_x != has_y:
            raise _Fail("G5.2: give both X and Y for a control point")
        p = params.get("P")
        start = list(self.pos)
        self.nurbs = {"src": src, "lines": [], "start": start, "order": 3,
                      "points": [[start[0], start[1]]],
                      "weights": [p if (p is not None and p > 0 and not has_x) else 1.0]}
        self._nurbs_words(params, scale, first=True)

    def _nurbs_words(self, params, scale, first):
        nb = self.nurbs
        has_x, has_y = "X" in params, "Y" in params
        if has_x != has_y:
            raise _Fail("G5.2: give both X and Y for a control point")
        if "L" in params:
            lnum = params["L"]
            if lnum != int(lnum):
                raise _Fail("G5.2: L (order) must be an integer")
            if lnum > 3:  # LinuxCNC only takes L > 3; the order is 3 otherwise
                nb["order"] = int(lnum)
        if has_x:
            p = params.get("P")
            if p is None or p <= 0:
                raise _Fail("G5.2: every control point needs a positive weight P")
            inc = self.distance == "incremental"
            s = nb["start"]
            x = params["X"] * scale + (s[0] if inc else 0.0)
            y = params["Y"] * scale + (s[1] if inc else 0.0)
            nb["points"].append([x, y])
            nb["weights"].append(p)
        elif not first and "P" in params:
            raise _Fail("G5.2: P without X and Y is only allowed on the G5.2 line")

    def _nurbs_line(self, src, groups, mgroups, params):
        nb = self.nurbs
        open_msg = f"inside the G5.2 NURBS started on line {nb['src'].line} (close it with G5.3 first)"
        if mgroups:
            raise _Fail(f"M{next(iter(mgroups.values()))} {open_msg}")
        motion = groups.get("motion")
        others = [g for k, g in groups.items() if k != "motion"]
        if others:
            raise _Fail(f"{_gname(others[0])} {open_msg}")
        if motion == 53:
            if params:
                raise _Fail("G5.3 takes no other words")
            nb["lines"].append(src)
            self._nurbs_finish(src)
            return
        if motion is not None and motion != 52:
            raise _Fail(f"{_gname(motion)} {open_msg}")
        for letter in params:
            if letter not in "XYPL":
                raise _Fail(f"{letter} word {open_msg}; control point lines take X Y P [L]")
        nb["lines"].append(src)
        self._nurbs_words(params, self._scale(), first=False)

    def _nurbs_finish(self, src):
        nb = self.nurbs
        self.nurbs = None
        k = nb["order"]
        pts = nb["points"]
        if len(pts) < k:
            raise _Fail(f"G5.3: a NURBS of order L = {k} needs at least {k} control points "
                        f"(got {len(pts)})")
        z = nb["start"][2]
        ctrl = np.array([[x, y, z] for x, y in pts])
        knots = np.array(nurbs_knot_vector(len(pts), k), dtype=float)
        geom = Nurbs(ctrl, np.array(nb["weights"], dtype=float), knots, k - 1)
        self.pos = [ctrl[-1, 0], ctrl[-1, 1], z]
        self.known[0] = self.known[1] = True
        self.motion = None  # LinuxCNC: motion mode none after G5.3
        first = nb["src"]
        self.blocks.append(Motion("nurbs", geom, self.feed / 60.0, first, self.modal,
                                  extra_lines=tuple(nb["lines"])))

    # -------------------------------------------------------------- G6.2
    def _g6_start(self, src, params, scale):
        if self.feed_mode != "per_minute":
            raise _Fail("G6.2: NURBS under inverse time (G93) are not supported")
        if self.distance != "absolute":
            raise _Fail("G6.2: NURBS under incremental distance (G91) are not supported")
        if self.feed <= 0.0:
            raise _Fail("G6.2: cannot make a NURBS with zero feed rate (no F given)")
        if "P" not in params or params["P"] != int(params["P"]) or params["P"] < 2:
            raise _Fail("G6.2: P (order) must be an integer >= 2")
        if "X" not in params or "Y" not in params or "K" not in params:
            raise _Fail("G6.2: the first line needs X, Y and K (it is the first control point)")
        if self._unknown_str():
            raise _Fail("G6.2: NURBS from an unknown position (give X Y Z absolutely first)")
        for letter in "IJL":
            if letter in params:
                raise _Fail(f"G6.2: {letter} word is not used by G6.2 NURBS")
        self.g6 = {"src": src, "lines": [], "order": int(params["P"]), "points": [],
                   "weights": [], "knots": [], "start": list(self.pos), "knot_only": False}
        self._g6_point(params, scale)
        first = self.g6["points"][0]
        if max(abs(first[a] - self.pos[a]) for a in range(3)) > 1e-3:
            raise _Fail("G6.2: the first control point must be the current position "
                        f"({', '.join(_fmt(v / scale) for v in self.pos)})")
        self.g6["points"][0] = list(self.pos)

    def _g6_point(self, params, scale):
        g6 = self.g6
        if "X" in params or "Y" in params or "Z" in params:
            if g6["knot_only"]:
                raise _Fail("G6.2: control point after the closing knot lines")
            if "K" not in params:
                raise _Fail("G6.2: every control point line needs a knot K")
            prev = g6["points"][-1] if g6["points"] else self.pos
            pt = [params[AXES[a]] * scale if AXES[a] in params else prev[a] for a in range(3)]
            w = params.get("R", 1.0)
            if w <= 0:
                raise _Fail("G6.2: weight R must be positive")
            g6["points"].append(pt)
            g6["weights"].append(w)
            g6["knots"].append(params["K"])
        elif "K" in params:
            if "R" in params:
                raise _Fail("G6.2: R (weight) without a control point")
            g6["knot_only"] = True
            g6["knots"].append(params["K"])
        else:
            raise _Fail("G6.2: a NURBS line needs X Y [Z] [R] K or a knot K")

    def _g6_line(self, src, groups, mgroups, params) -> bool:
        """Returns True when the line belonged to the open G6.2 block."""
        g6 = self.g6
        motion = groups.get("motion")
        need = len(g6["points"]) + g6["order"]
        is_cont = (motion in (None, 62) and not mgroups and len(groups) == (1 if motion else 0)
                   and set(params) <= set("XYZRK") and "K" in params
                   and not (motion == 62 and "P" in params))
        if is_cont and len(g6["knots"]) < need:
            g6["lines"].append(src)
            self._g6_point(params, self._scale())
            if len(g6["knots"]) == len(g6["points"]) + g6["order"] and g6["knot_only"]:
                self._g6_finish(src)
            return True
        self._g6_finish(src)
        return False

    def _g6_finish(self, src):
        g6 = self.g6
        self.g6 = None
        k = g6["order"]
        n = len(g6["points"])
        where = g6["src"].line
        if n < k:
            raise GCodeError(self.name, where, f"G6.2: a NURBS of order P = {k} needs at least {k} "
                             f"control points (got {n})")
        if len(g6["knots"]) != n + k:
            raise GCodeError(self.name, where, f"G6.2: {n} control points of order {k} need {n + k} "
                             f"knots; the block has {len(g6['knots'])}")
        knots = np.array(g6["knots"], dtype=float)
        if np.any(np.diff(knots) < 0):
            raise GCodeError(self.name, where, "G6.2: knots must not decrease")
        if np.any(knots[:k] != knots[0]) or np.any(knots[-k:] != knots[-1]) or knots[-1] <= knots[0]:
            raise GCodeError(self.name, where, "G6.2: only clamped knot vectors (first and last knot "
                             f"repeated P = {k} times) are supported")
        ctrl = np.array(g6["points"], dtype=float)
        geom = Nurbs(ctrl, np.array(g6["weights"]), knots, k - 1)
        self.pos = list(ctrl[-1])
        self.blocks.append(Motion("nurbs", geom, self.feed / 60.0, g6["src"], self.modal,
                                  extra_lines=tuple(g6["lines"])))


_PLANE_NAME = {17: "XY", 18: "ZX", 19: "YZ"}


def _centre_from_r(code, s1, s2, e1, e2, radius):
    """Centre of an R-format arc, as LinuxCNC's arc_data_r computes it (R < 0: the long way)."""
    abs_r = abs(radius)
    m1, m2 = 0.5 * (e1 + s1), 0.5 * (e2 + s2)
    half = math.hypot(m1 - e1, m2 - e2)
    if half - abs_r > RADIUS_TOL_MM:
        raise _Fail(f"{'G2' if code == 20 else 'G3'}: arc radius R too small to reach the end point")
    if half / abs_r > 1.0 - 1e-12:
        half = abs_r
    if (code == 20 and radius > 0) or (code == 30 and radius < 0):
        theta = math.atan2(e2 - s2, e1 - s1) - 0.5 * math.pi
    else:
        theta = math.atan2(e2 - s2, e1 - s1) + 0.5 * math.pi
    turn2 = math.asin(half / abs_r)
    offset = abs_r * math.cos(turn2)
    return m1 + offset * math.cos(theta), m2 + offset * math.sin(theta)


def nurbs_knot_vector(count: int, order: int) -> list[int]:
    """LinuxCNC's G5.2 knot vector (nurbs_G5_knot_vector_creator) for ``count``
    control points of order ``order``: clamped and uniform, integer knots."""
    n, k = count - 1, order
    return [0 if i < k else (i - k + 1 if i <= n else n - k + 2) for i in range(n + k + 1)]


def read_program(text: str, name: str = "<stdin>") -> Program:
    """Read G-code text; raises GCodeError("NAME:LINE: cause") on bad input."""
    return _Reader(name).run(text)


def read_file(path) -> Program:
    """Read a G-code file (bytes decoded as UTF-8, else Latin-1; CRLF handled)."""
    name = str(path)
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(name, None, f"cannot read the file: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    if text.startswith("\ufeff"):
        text = text[1:]
    return read_program(text, name)
