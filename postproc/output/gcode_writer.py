"""Re-fed G-code: the input program with feeds that carry the plan's timing.

Two modes:

``blocks`` (default)
    Every block of the input is written back in order, as it was.  Each feed move
    (G1, G2/G3, G5/G5.1, G5.2, G6.2) keeps its geometry and gets the feed
    F = L / dt: its programmed length L over the time dt the plan spends on it, i.e.
    the block's *mean path speed* in the plan, so that a controller that runs the
    block at F takes exactly the planned time over it.  F is written in the
    program's own units (mm/min under G21, inch/min under G20); under G93 (inverse
    time) the block gets F = 60 / dt, in 1/min.  A block's text changes only when the
    F in force would change: the F word is replaced in place, or added before the
    block's comment; every other character is kept.  Rapids (G0) are left as
    they are: the controller runs them at its own rapid rate.

``inverse-time``
    Each fitted feed segment is resampled at the interpolation period Ts: short G1
    moves through r(u(k Ts)), k = 1 .. ceil(T / Ts), each under G93 with F = 60 / dt so
    that its duration dt is exact (moves too short to show at the printed precision
    are merged into the next).  The segment is framed by a comment naming its source
    lines, ``G90 G93`` before and the program's own modes (``G94 F..`` and G91 if it
    was incremental) after.  Non-motion blocks that fell inside the segment are
    written at their instants.  Rapids, pauses and every other block are as in the
    input.

Numbers are formatted deterministically: F with 6 significant digits, coordinates
with 6 decimals in mm and 7 in inches, trailing zeros removed, never in exponent
form.  Lines end in "\\n".
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from jerkpost.planner.tolerances import CLOCK_RTOL

from .. import collector
from ..errors import InputError
from ..gcode.lexer import code_spans, comments_of
from ..gcode.program import Line, Motion
from ..gcode.reader import MAX_LINE_CHARS
from ..geometry.sampling import block_length
from ..units import LENGTH_SCALE

MODES = ("blocks", "inverse-time")
_F_DIGITS = 6


def format_feed(value: float) -> str:
    """6 significant digits, positional, trailing zeros trimmed: 1234.56, 60000, 0.25.
    Between 1e-4 and 1e5 Python's ``.6g`` gives that text, positional, faster than
    numpy's formatter (the same text on 30,000 values and the edges of the range:
    tests/postproc/output/test_gcode_writer.py); outside it, numpy's positional form."""
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"feed {value!r} is not a positive number")
    if 1e-4 <= value < 1e5:
        return f"{value:.6g}"
    return np.format_float_positional(value, precision=_F_DIGITS, unique=False, fractional=False, trim="-")


def coord_digits(units: str) -> int:
    return 7 if units == "inch" else 6


def quantise(values, units: str) -> np.ndarray:
    """Coordinates as integers of the last printed decimal (6 in mm, 7 in inch)."""
    return np.rint(np.asarray(values, dtype=float) * 10.0 ** coord_digits(units)).astype(np.int64)


def format_quantised(q: int, units: str) -> str:
    """Integer of the last decimal -> fixed-point text, trailing zeros trimmed, no "-0"."""
    digits = coord_digits(units)
    q = int(q)
    sign = "-" if q < 0 else ""
    whole, frac = divmod(abs(q), 10**digits)
    frac_text = f"{frac:0{digits}d}".rstrip("0")
    return f"{sign}{whole}.{frac_text}" if frac_text else f"{sign}{whole}"


def format_coord(value: float, units: str) -> str:
    """Fixed decimals (6 in mm, 7 in inch), trailing zeros trimmed, no "-0"."""
    return format_quantised(quantise(value, units), units)


#: a word's number as LinuxCNC reads it, spaces inside it allowed ("X1 0" is X10,
#: "F 3 00" F300, "Y 1 . 5" Y1.5), from its sign to its last digit or point
_NUMBER = (r"[-+]?[ \t]*(?:\d(?:[\d \t]*\d)?(?:[ \t]*\.(?:[ \t]*\d(?:[\d \t]*\d)?)?)?"
           r"|\.[ \t]*\d(?:[\d \t]*\d)?)")
_F_WORD = re.compile(r"[Ff][ \t]*(" + _NUMBER + ")")
_NUMBER_RE = re.compile(_NUMBER)


def feed_value(m) -> float:
    """The value of an F word matched by :func:`find_feed_words` (its spaces dropped)."""
    return float(re.sub(r"[ \t]", "", m.group(1)))


def find_feed_words(text: str):
    """Matches of F words outside comments, in order (group 1: the number, as written:
    :func:`feed_value`).  The whole number, spaces inside it included, so that a new
    value replaces all of it."""
    if "F" not in text and "f" not in text:
        return []
    out = []
    for a, b in code_spans(text):
        for m in _F_WORD.finditer(text, a, b):
            out.append(m)
    return out


def _comment_start(text: str) -> int:
    spans = code_spans(text)
    return spans[0][1] if spans else len(text)


def set_feed(text: str, feed: str) -> str:
    """``text`` with its (last) F word set to ``feed``, or an F word added before the
    comment / at the end of the code."""
    words = find_feed_words(text)
    if words:
        m = words[-1]
        return text[: m.start(1)] + feed + text[m.end(1) :]
    cut = _comment_start(text) if "(" in text or ";" in text else len(text)
    code, rest = text[:cut].rstrip(), text[cut:]
    sep = " " if rest else ""
    return f"{code} F{feed}{sep}{rest}" if code else f"F{feed}{sep}{rest}"


def _units_scale(block) -> float:
    return LENGTH_SCALE[block.modal.units]


def planned_feed(block, timing: dict) -> float | None:
    """The F a feed move gets (in the program's units per minute, or 1/min under G93):
    its programmed length L over the time dt the plan spends on it, F = 60 L / dt
    (G93: F = 60 / dt), and never above the block's own programmed F.  ``timing`` is
    the job's id(block) -> (start, end) of the plan (``JobResult.block_index``).  None
    for a rapid, a move without a planned time or without length.  L is
    :func:`jerkpost.postproc.geometry.sampling.block_length`, the lengths the fit works
    from.

    The cap: the plan's path speed holds the programmed feed along the fitted curve,
    which is shorter than the blocks where it rounds their corners, so L / dt can be
    above it (by up to 1 % at the default 0.01 mm tolerance on a raster, 25 % on
    1 mm square corners with ``--tolerance 1``: found by a sweep of generated
    programs, 2026-12-22), and a controller running the blocks would then feed faster
    than the program asks."""
    if block.kind == "rapid":
        return None
    t = timing.get(id(block))
    if t is None:
        return None
    dt = t[1] - t[0]
    if not dt > 0:
        return None
    modal = block.modal
    if modal.feed_mode == "inverse_time":
        programmed = block.inverse_time
        return 60.0 / (max(dt, programmed) if programmed else dt)
    g = block.geometry
    length = g.length if g.__class__ is Line else block_length(block)
    if not length > 0:
        return None
    scale = LENGTH_SCALE[modal.units]
    feed = length / scale / dt * 60.0
    return min(feed, block.feed / scale * 60.0) if block.feed else feed


def _feed_in(text: str, before: str | None) -> str | None:
    """The F in force after a line of ``text`` is run (as printed), ``before`` it."""
    if "F" not in text and "f" not in text:
        return before
    words = find_feed_words(text)
    return format_feed(feed_value(words[-1])) if words else before


class _FeedState:
    """The F in force in the output, as printed text (or None before any)."""

    def __init__(self):
        self.text: str | None = None

    def observe(self, text: str):
        self.text = _feed_in(text, self.text)


def _refed(text: str, block, timing: dict, in_force: str | None) -> tuple[str, str | None]:
    """``text`` with the F the plan gives ``block`` (:func:`planned_feed`), unchanged
    when the F in force (``in_force``, or the line's own F word) already is that
    value; and the F written (None when the text is unchanged).  An F written is the
    line's last F word (set_feed)."""
    f = planned_feed(block, timing)
    if f is None:
        return text, None
    f_text = format_feed(f)
    own = find_feed_words(text)
    if own:
        change = format_feed(feed_value(own[-1])) != f_text
    else:
        change = block.modal.feed_mode == "inverse_time" or in_force != f_text
    return (set_feed(text, f_text), f_text) if change else (text, None)


_FEED_MODE_WORD = re.compile(r"[Gg]\s*0*9\s*[345](?![.\d])")


def _feed_apart(text: str, f_text: str, block, src) -> list[str]:
    """A line that its new F word takes past MAX_LINE_CHARS (``text``, which LinuxCNC
    would refuse) as two lines: ``F<value>`` alone, then the source line without its F
    words; the same program, since F is modal and set before the line's motion.  Under
    G93 (an F on every move line) or with a G93/G94/G95 word on the line (an F read
    before the mode changes means another thing) it is not: refused at its line."""
    code = "".join(text[a:b] for a, b in code_spans(text))
    if block.modal.feed_mode == "inverse_time" or _FEED_MODE_WORD.search(code):
        raise InputError(src.file, src.line, f"with its planned feed (F{f_text}) the line is {len(text)} characters "
                                             f"long, and LinuxCNC reads at most {MAX_LINE_CHARS}: shorten it")
    text = src.text
    for m in reversed(find_feed_words(text)):
        text = text[: m.start()] + text[m.end():].lstrip(" ")
    # a block-deleted line's feed is block-deleted with it
    skip = "/" if text.lstrip().startswith("/") else ""
    return [f"{skip}F{f_text}", text.rstrip(" ")]


#: lines written to the output at once by write_blocks
_CHUNK_LINES = 8192


def write_blocks(job, out: TextIO) -> None:
    """Mode ``blocks``: see the module docstring.  The blocks read from one source
    line (the reader splits a line such as ``M3 S1000 G1 X1`` into a Verbatim and a
    Motion sharing its Source; a loop gives each pass its own visit, so its own
    Source) give one output line, followed by their extra lines (a multi-line
    spline's)."""
    timing = job.block_index
    blocks = job.program.blocks
    n = len(blocks)
    in_force = None  # the F in force in the output, as printed
    lines: list[str] = []
    i = 0
    while i < n:
        b = blocks[i]
        src = b.source
        j = i + 1
        while j < n and (blocks[j].source is src or blocks[j].source == src):
            j += 1
        text = src.text
        written = None
        moved = None
        extra = []
        for k in range(i, j):
            b = blocks[k]
            if b.__class__ is Motion:
                text, f_text = _refed(text, b, timing, in_force)
                written = f_text or written
                moved = b
                if b.extra_lines:
                    extra.extend(s.text for s in b.extra_lines)
        in_force = written if written is not None else _feed_in(text, in_force)
        if written is not None and len(text) > MAX_LINE_CHARS:
            lines.extend(_feed_apart(text, written, moved, src))
        else:
            lines.append(text)
        for e in extra:
            in_force = _feed_in(e, in_force)
            lines.append(e)
        if len(lines) >= _CHUNK_LINES:
            out.write("\n".join(lines) + "\n")
            lines.clear()
        i = j
    if lines:
        out.write("\n".join(lines) + "\n")


_MOTION_WORD = re.compile(r"^[Gg]0*(?:0|1|2|3|5|5\.1|5\.2|5\.3|6\.2|53)$")


def _words_in(text: str, a: int, b: int):
    """(letter, value or None, start, end) of the words of text[a:b] (code, no
    comments): a number (with the spaces LinuxCNC allows inside it), or a bracketed
    expression (value None: a constant expression, as a line the reader did not have to
    evaluate keeps it)."""
    i = a
    while i < b:
        c = text[i]
        if not c.isalpha():
            i += 1
            continue
        j = i + 1
        while j < b and text[j] in " \t":
            j += 1
        if j < b and text[j] == "[":
            depth, k = 0, j
            while k < b:
                depth += {"[": 1, "]": -1}.get(text[k], 0)
                if depth == 0:
                    break
                k += 1
            yield c.upper(), None, i, min(k + 1, b)
            i = k + 1
            continue
        m = _NUMBER_RE.match(text, j, b)
        if m is not None:
            yield c.upper(), re.sub(r"[ \t]", "", m.group(0)), i, m.end()
            i = m.end()
            continue
        i = j


def strip_motion(text: str) -> str:
    """The line without its motion: motion G codes (G53 with them: it only modifies the
    line's move), axis, arc and spline words and F are removed, everything else (M, S,
    T, mode G codes, comments) is kept.  Empty when nothing but the motion was there; a
    line whose code was all motion keeps its comments."""
    code_words = []
    for a, b in code_spans(text):
        code_words.extend(_words_in(text, a, b))
    gs = {float(value) for letter, value, _, _ in code_words if letter == "G" and value is not None}
    # P is G4's dwell and G64's tolerance (Q too); elsewhere P, Q, L, E belong to the motion
    drop = set("XYZIJKRF") | (set() if 4.0 in gs else set("LE") | (set() if 64.0 in gs else set("PQ")))
    pieces, cut = [], 0
    for letter, value, start, end in code_words:
        if letter in drop or (letter == "G" and value is not None and _MOTION_WORD.match("G" + value.lstrip("+"))):
            pieces.append(text[cut:start])
            cut = end
    pieces.append(text[cut:])
    kept = re.sub(r"[ \t]+", " ", "".join(pieces)).strip()
    spans = code_spans(kept)
    code = "".join(kept[a:b] for a, b in spans).strip()
    if re.sub(r"^/?\s*[Nn]\d+", "", code).strip().lstrip("/").strip():
        return kept
    # nothing but the motion (and a line number): its comments, if any
    return comments_of(kept)


def _has_code(text: str) -> bool:
    """Whether ``text`` has words outside its comments."""
    return bool("".join(text[a:b] for a, b in code_spans(text)).strip())


def check_resamplable(program) -> None:
    """Raise InputError at the first line whose motion ``inverse-time`` cannot write
    back faithfully (``Program.not_resamplable``): moves under a work offset, G92/G52,
    a rotation or a tool length offset (the resampled G1 moves are machine
    coordinates, and the offset stays in force in the output: the path would move by
    it), or a canned cycle (its line would stay without its motion).  Found by a sweep
    of generated programs (2026-12-22): rs274 ran such outputs 8-25 mm off the input's
    path, or refused them."""
    for src, reason in sorted(program.not_resamplable, key=lambda r: (r[0].file != program.name, r[0].line)):
        raise InputError(src.file, src.line, f"cannot write inverse-time G-code: {reason}; write blocks-mode "
                                             "G-code (--mode blocks) or a stream instead")


def _segment_program_ranges(job):
    """For each feed segment: first program index -> (item index, last program index)."""
    pos = {id(b): i for i, b in enumerate(job.program.blocks)}
    ranges = {}
    for k, seg in enumerate(job.segments):
        plan = job.plans[k]
        if plan is None or getattr(seg, "kind", "") != "feed":
            continue
        idx = [pos[id(b)] for b in seg.blocks if id(b) in pos]
        if idx:
            ranges[min(idx)] = (k, max(idx))
    return ranges


def write_inverse_time(job, out: TextIO, period: float | None = None, monitor=None) -> None:
    """Mode ``inverse-time``: see the module docstring.  ``monitor`` (a
    :class:`jerkpost.postproc.verify.self_check.ClockCheck`) is given the positions of each
    resampled segment, one run per segment, before they are rounded to the printed
    decimals."""
    check_resamplable(job.program)
    period = job.options.period if period is None else period
    blocks = job.program.blocks
    ranges = _segment_program_ranges(job)
    resampled = set()
    for k, last in ranges.values():
        resampled.update(id(b) for b in job.segments[k].blocks)
    # lines whose Motion is resampled: their other blocks keep only the non-motion words
    shared = {(b.source.file, b.source.line) for b in blocks if id(b) in resampled}
    feed = _FeedState()
    written_lines = set()
    i = 0
    while i < len(blocks):
        if i in ranges:
            k, last = ranges[i]
            _write_resampled(job, k, blocks[i : last + 1], _Resampling(out, period, feed, written_lines, monitor))
            i = last + 1
            continue
        b = blocks[i]
        key = (b.source.file, b.source.line)
        if key not in written_lines:
            written_lines.add(key)
            text = strip_motion(b.source.text) if key in shared else b.source.text
            if text or key not in shared:
                feed.observe(text)
                out.write(text + "\n")
            if isinstance(b, Motion):
                for e in b.extra_lines:
                    out.write(e.text + "\n")
        i += 1


def _units_word(units: str) -> str:
    return "G20" if units == "inch" else "G21"


@dataclass
class _Resampling:
    """What every resampled segment of one output shares."""

    out: TextIO
    period: float
    feed: "_FeedState"
    written_lines: set
    monitor: object = None


class _Moves:
    """The G1 moves of one resampled segment, each written once the next one (or the
    end) is known, so that its F = 60 / dt carries its whole duration."""

    def __init__(self, out: TextIO, start_words: list):
        self.out = out
        self.prev = list(start_words)
        self.held = None  # (axis words, start time) of the last move, not written yet
        self.t_prev = 0.0
        self.t_end_held = 0.0

    def flush(self, t_end: float) -> None:
        if self.held is not None:
            axes, t0 = self.held
            self.out.write(f"G1 {axes} F{format_feed(60.0 / (t_end - t0))}\n")
            self.held = None

    def sample(self, t: float, words: list, units: str) -> None:
        """The position (quantised ``words``) at time t of the segment."""
        moved = [a for a in range(3) if words[a] != self.prev[a]]
        if not moved or not t > self.t_prev:
            return  # too short to show: its time goes to the next visible move
        self.flush(self.t_end_held)
        self.held = (" ".join(f"{'XYZ'[a]}{format_quantised(words[a], units)}" for a in moved), self.t_prev)
        self.t_end_held = t
        for a in moved:
            self.prev[a] = words[a]
        self.t_prev = t


def _interleaved_texts(job, k, span_blocks, written_lines) -> tuple[list, list]:
    """Text inside segment k: ``pending``, the non-motion blocks, each with the segment
    time at which the plan passes the end of the motion block before it (latest first);
    ``after``, the non-motion words of the resampled lines (modes such as G20 or G64
    written on a motion line), which go out after the run."""
    pending, after = [], []
    last_motion_end = 0.0
    t_start = job.segment_start(k)
    for b in span_blocks:
        key = (b.source.file, b.source.line)
        if isinstance(b, Motion):
            tb = job.block_timing(b)
            if tb is not None:
                last_motion_end = tb[1] - t_start
            if key not in written_lines:
                written_lines.add(key)
                rest = strip_motion(b.source.text)
                if rest:
                    after.append(rest)
        elif key not in written_lines:
            written_lines.add(key)
            pending.append((last_motion_end, [b.source.text]))
    pending.reverse()
    return pending, after


def _write_pending(pending, t: float, rs: _Resampling, reassert: str | None) -> None:
    """The pending texts due at segment time t (all of them for t = inf), each mode
    line followed by ``reassert`` (a mode line may have changed G90 G93 or the units)."""
    while pending and pending[-1][0] <= t:
        for text in pending.pop()[1]:
            rs.feed.observe(text)
            rs.out.write(text + "\n")
            if reassert and _has_code(strip_motion(text)):
                rs.out.write(reassert + "\n")


def _restore_modes(first, last) -> str:
    """The program's own modes after a resampled run: units, G94 with its F, G91."""
    restore = []
    if last.modal.units != first.modal.units:
        restore.append(_units_word(last.modal.units))
    if last.modal.feed_mode == "per_minute":
        restore.append("G94")
        fprog = last.feed
        if fprog is not None and fprog > 0:
            restore.append(f"F{format_feed(fprog * 60.0 / _units_scale(last))}")
    if last.modal.distance == "incremental":
        restore.append("G91")
    return " ".join(restore)


def _write_resampled(job, k, span_blocks, rs: _Resampling) -> None:
    """Segment k resampled every period: the framing comment and modes, the G1 moves
    with the segment's other blocks at their instants, the program's modes after."""
    plan = job.plans[k]
    motions = [b for b in span_blocks if isinstance(b, Motion)]
    first, last = motions[0], motions[-1]
    units = first.modal.units
    lo, hi = first.source.line, (last.extra_lines[-1].line if last.extra_lines else last.source.line)
    T = plan.duration
    rs.out.write(
        f"(jerkpost: lines {lo}-{hi} resampled every {format_feed(rs.period * 1000.0)} ms, "
        f"{format_feed(T) if T > 0 else 0} s, engine {plan.engine})\n"
    )
    rs.out.write("G90 G93\n")
    pending, after = _interleaved_texts(job, k, span_blocks, rs.written_lines)
    _resample_moves(plan, job.segment_start(k), units, pending, rs)
    _write_pending(pending, math.inf, rs, None)
    restore = _restore_modes(first, last)
    if restore:
        rs.out.write(restore + "\n")
    for text in after:  # after the restored modes: an M2 written on the last line ends the program
        rs.out.write(text + "\n")


def _resample_moves(plan, t_start: float, units: str, pending, rs: _Resampling) -> None:
    """The positions r(u(k Ts)), k = 1 .. ceil(T / Ts) (the last one at T), as G1 moves;
    the pending texts go out at their instants.  The monitor sees every position, from
    t = 0, on the program's clock from ``t_start``."""
    scale = LENGTH_SCALE[units]
    T = plan.duration
    n = max(1, int(math.ceil(T / rs.period - CLOCK_RTOL)))
    start = plan.path(np.array(0.0))
    moves = _Moves(rs.out, quantise(start / scale, units).tolist())
    reassert = f"G90 G93 {_units_word(units)}"
    if rs.monitor is not None:
        rs.monitor.begin(t_start)
        rs.monitor.add(start)
    chunk = 65536
    for k0 in range(1, n + 1, chunk):
        kk = np.arange(k0, min(k0 + chunk, n + 1), dtype=np.float64)
        tt = np.minimum(kk * rs.period, T)
        pos = plan(tt)
        if rs.monitor is not None:
            rs.monitor.add(pos)
        q = quantise(pos / scale, units).tolist()
        for j in range(tt.size):
            t = float(tt[j])
            if pending and pending[-1][0] <= t:
                moves.flush(moves.t_end_held)
                _write_pending(pending, t, rs, reassert)
            moves.sample(t, q[j], units)
    moves.flush(T)  # the last move absorbs any time at the end too short to show
    if rs.monitor is not None:
        rs.monitor.end()


def write_gcode(job, out: TextIO, mode: str = "blocks", monitor=None) -> None:
    """Write the re-fed program of ``job`` to the text stream ``out``.  ``monitor``: see
    :func:`write_inverse_time` (blocks mode has no clock: the caller checks its plan).
    The garbage collector is paused while writing (:mod:`jerkpost.postproc.collector`)."""
    if mode not in MODES:
        raise ValueError(f"G-code mode must be one of {', '.join(MODES)}, not {mode!r}")
    with collector.paused():
        if mode == "blocks":
            write_blocks(job, out)
        else:
            write_inverse_time(job, out, monitor=monitor)
