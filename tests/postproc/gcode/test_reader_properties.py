"""Property tests of the G-code reader (hypothesis).

1. Random programs (lines, IJK and R arcs in all planes, turns, helices, G5/G5.1/G5.2
   splines, unit and distance-mode switches, G93, comments and lexical variants, and now
   and then an arc whose end is off its circle) are read as rs274 reads them: both
   accept and agree on every move, or both reject at the same line.
2. Random junk lines (characters, and glued pieces of parameters, expressions and
   O-words) give a GCodeError naming file:line, never another exception.
3. Random expressions over random parameter values evaluate as rs274 evaluates them.
"""

import math
import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from jerkpost.postproc.errors import GCodeError
from jerkpost.postproc.gcode.reader import read_program

from tests.helpers.rs274 import RS274, compare, run_rs274

PLANE_AXES = {17: ("X", "Y", "Z", "I", "J"), 18: ("Z", "X", "Y", "K", "I"),
              19: ("Y", "Z", "X", "J", "K")}


def _fmt(v):
    return f"{v:.4f}"


def random_program(rng: random.Random) -> str:
    """A program of mixed features, tracking its own position to stay (mostly) valid."""
    units = rng.choice(["G21", "G20"])
    scale = 1.0 if units == "G21" else 0.05
    pos = {a: round(rng.uniform(-20, 20) * scale, 4) for a in "XYZ"}
    lines = [f"{units} G90 G17 G94", "G0 " + " ".join(f"{a}{_fmt(v)}" for a, v in pos.items()),
             f"F{rng.randint(50, 3000)}"]
    plane = 17
    inverse = False

    def word(a, v, incremental):
        return f"{a}{_fmt(v - pos[a] if incremental else v)}"

    for _ in range(rng.randint(3, 14)):
        r = rng.random()
        incremental = rng.random() < 0.2
        prefix = "G91 " if incremental else "G90 "
        if rng.random() < 0.1:
            units = "G20" if units == "G21" else "G21"
            f = 25.4 if units == "G20" else 1 / 25.4
            pos = {a: round(v / f, 4) for a, v in pos.items()}
            scale = 1.0 if units == "G21" else 0.05
            lines.append(units + (" F%d" % rng.randint(20, 2000) if not inverse else ""))
        if rng.random() < 0.08:
            inverse = not inverse
            lines.append("G93" if inverse else f"G94 F{rng.randint(50, 3000)}")
        feed = f" F{rng.randint(1, 100)}" if inverse else ""
        if r < 0.3:
            tgt = {a: round(pos[a] + rng.uniform(-10, 10) * scale, 4) for a in "XYZ" if rng.random() < 0.7}
            if not tgt:
                tgt = {"X": round(pos["X"] + 1 * scale, 4)}
            g = rng.choice(["G1", "G01", "g1", "G0"])
            text = prefix + g + " " + " ".join(word(a, v, incremental) for a, v in tgt.items())
            lines.append(text + (feed if g != "G0" else ""))
            pos.update(tgt)
        elif r < 0.65:
            new_plane = rng.choice([17, 17, 18, 19])
            if new_plane != plane:
                lines.append(f"G{new_plane}")
                plane = new_plane
            a1, a2, an, o1, o2 = PLANE_AXES[plane]
            g = rng.choice(["G2", "G3"])
            radius = rng.uniform(0.5, 10) * scale
            start_angle = rng.uniform(-math.pi, math.pi)
            c1 = pos[a1] - radius * math.cos(start_angle)
            c2 = pos[a2] - radius * math.sin(start_angle)
            full = rng.random() < 0.2
            sweep = 0.0 if full else rng.uniform(0.2, 2 * math.pi - 0.2)
            e1 = round(c1 + radius * math.cos(start_angle + sweep), 4)
            e2 = round(c2 + radius * math.sin(start_angle + sweep), 4)
            if rng.random() < 0.08:  # off the circle: rs274 may reject, jerkpost must agree
                e1 = round(e1 + rng.uniform(-0.5, 0.5) * scale, 4)
            if full:
                e1, e2 = pos[a1], pos[a2]
            en = round(pos[an] + (rng.uniform(-3, 3) * scale if rng.random() < 0.3 else 0.0), 4)
            words = [word(a1, e1, incremental), word(a2, e2, incremental)]
            if en != pos[an]:
                words.append(word(an, en, incremental))
            use_r = not full and rng.random() < 0.35
            if use_r:
                half = math.hypot(e1 - pos[a1], e2 - pos[a2]) / 2
                if half < 1e-3 * max(scale, 0.05):
                    continue
                rr = max(radius, half * 1.001)
                # the long way for sweeps over pi
                long_way = (sweep > math.pi) == (g == "G3")
                words.append(f"R{_fmt(-rr if long_way else rr)}")
            else:
                words.append(f"{o1}{_fmt(c1 - pos[a1])}")
                words.append(f"{o2}{_fmt(c2 - pos[a2])}")
                if rng.random() < 0.2:
                    words.append(f"P{rng.randint(1, 3)}")
            lines.append(prefix + g + " " + " ".join(words) + feed)
            pos.update({a1: e1, a2: e2, an: en})
            # centre offsets were rounded: the reader's centre is the reference one, and
            # the arc end is where the program says
        elif r < 0.8 and plane == 17 and not inverse:  # jerkpost refuses splines under G93
            g = rng.choice(["G5", "G5.1"])
            ex = round(pos["X"] + rng.uniform(-10, 10) * scale, 4)
            ey = round(pos["Y"] + rng.uniform(-10, 10) * scale, 4)
            i, j = (round(rng.uniform(-5, 5) * scale, 4) for _ in range(2))
            text = (f"{prefix}{g} {word('X', ex, incremental)} {word('Y', ey, incremental)} "
                    f"I{_fmt(i)} J{_fmt(j)}")
            if g == "G5":
                text += f" P{_fmt(rng.uniform(-5, 5) * scale)} Q{_fmt(rng.uniform(-5, 5) * scale)}"
            lines.append(text + feed)
            pos.update({"X": ex, "Y": ey})
        elif r < 0.88 and plane == 17 and not inverse:
            order = rng.choice([3, 4, 5])
            n = rng.randint(order - 1, order + 3)
            lines.append(f"G90 G5.2 P1 L{order}")
            for _ in range(n):
                x = round(pos["X"] + rng.uniform(-10, 10) * scale, 4)
                y = round(pos["Y"] + rng.uniform(-10, 10) * scale, 4)
                lines.append(f"  X{_fmt(x)} Y{_fmt(y)} P{rng.choice(['1', '0.5', '2', '1.5'])}")
                last = (x, y)
            lines.append("G5.3")
            pos.update({"X": last[0], "Y": last[1]})
        else:
            lines.append(rng.choice(["(a comment)", "; another", "G64 P0.01", "G61", "G61.1",
                                     "G64", "S1000 M3", "G4 P0.5", "M8", "M9", "T2 M6",
                                     "N100 (numbered)", "/(deleted?)"]))
            if lines[-1] == "T2 M6":  # the position is unknown after a tool change
                lines.append("G90 G0 " + " ".join(f"{a}{_fmt(v)}" for a, v in pos.items()))
    lines.append("M2")
    return "\n".join(lines) + "\n"


@pytest.mark.skipif(RS274 is None, reason="rs274 (linuxcnc-uspace) is not installed")
@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.randoms(use_true_random=False))
@pytest.mark.slow  # up to 3.7 s (measured 2026-12-21, full suite on 2 cores)
def test_random_programs_read_as_rs274_reads_them(rng):
    text = random_program(rng)
    ref = run_rs274(text)
    try:
        program = read_program(text, "random.ngc")
        mine = None
    except GCodeError as exc:
        program, mine = None, exc
    if not ref.ok:
        assert mine is not None, f"rs274 rejects ({ref.error}) but jerkpost reads:\n{text}"
        assert ref.error_line is None or mine.line == ref.error_line, (str(mine), ref.error, text)
        return
    assert mine is None, f"rs274 accepts but jerkpost refuses: {mine}\n{text}"
    problems = compare(program, ref)
    assert not problems, "\n".join(problems) + "\n" + text


JUNK_ALPHABET = "GXYZIJKFMNPQRSTLABCEOgxyz0123456789.-+ ()#[];/%@\t=<>*_^"
#: pieces of parameters, expressions and O-words, glued at random
FRAGMENTS = ["#1", "#<a>", "#<_b>", "=", "[", "]", "SIN", "ATAN", "/", "**", "MOD", "EQ", "1", "-2.5",
             "o100", "o<s>", " sub", " endsub", " call", " if", " else", " endif", " while",
             " endwhile", " do", " repeat", " endrepeat", " break", " continue", " return",
             "G1 X", "G81 R1 Z", "@", "^", "G10 L2 P", "G92 X", "EXISTS[", "#[", "##"]


@settings(max_examples=300, deadline=None)
@given(st.lists(st.text(alphabet=JUNK_ALPHABET, max_size=30) | st.text(max_size=12)
                | st.lists(st.sampled_from(FRAGMENTS), min_size=1, max_size=7).map("".join),
                min_size=1, max_size=6),
       st.integers(0, 3))
@pytest.mark.slow  # up to 1.4 s (measured 2026-12-21, full suite on 2 cores)
def test_junk_lines_give_a_clear_error_never_a_traceback(junk, where):
    base = ["G21 G90", "G0 X0 Y0 Z0", "F100", "G1 X1"]
    lines = base[:where] + junk + base[where:]
    text = "\n".join(lines) + "\n"
    try:
        read_program(text, "junk.ngc")
    except GCodeError as exc:
        msg = str(exc)
        assert msg.startswith("junk.ngc:"), msg
        line = int(msg.split(":")[1])
        assert 1 <= line <= len(text.split("\n"))
        assert msg.split(":", 2)[2].strip(), msg
        assert "internal error" not in msg, msg


# ------------------------------------------------------------------ expressions vs rs274
_LITERALS = ["0", "1", "2", "3", "0.5", "1.5", "10", "0.0000001", "7.25", "90", "45", "30", "180", "360"]
_FUNCS = ["ABS", "ACOS", "ASIN", "COS", "EXP", "FIX", "FUP", "LN", "ROUND", "SIN", "SQRT", "TAN"]
_OPS = ["**", "*", "/", "MOD", "+", "-", "EQ", "NE", "GT", "GE", "LT", "LE", "AND", "OR", "XOR"]


def _leaf():
    return st.sampled_from(_LITERALS) | st.sampled_from(["#1", "#2", "#3", "#<a>", "#<_bb>"]) \
        | st.sampled_from(_LITERALS).map(lambda s: "-" + s)


def _extend(inner):
    chain = st.tuples(inner, st.lists(st.tuples(st.sampled_from(_OPS), inner), min_size=1, max_size=3)).map(
        lambda t: "[" + t[0] + "".join(f" {op} {v}" for op, v in t[1]) + "]")
    func = st.tuples(st.sampled_from(_FUNCS), inner).map(lambda t: f"{t[0]}[{t[1]}]")
    atan = st.tuples(inner, inner).map(lambda t: f"ATAN[{t[0]}]/[{t[1]}]")
    neg = inner.map(lambda s: "-" + s if not s.startswith("-") else s[1:])
    return chain | func | atan | neg


EXPRESSIONS = st.recursive(_leaf(), _extend, max_leaves=8)
_PARAM_VALUES = st.sampled_from([0.0, 1.0, -1.0, 0.5, -2.5, 3.0, 100.0, 1e-7, 0.25])


def _expression_program(values, exprs) -> str:
    head = ["G21"] + [f"{p} = {v!r}" for p, v in zip(["#1", "#2", "#3", "#<a>", "#<_bb>"], values)]
    body = []
    for e in exprs:
        body += [f"#100 = [{e}]", "(debug, #100)"]
    return "\n".join(head + body + ["M2"]) + "\n"


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_PARAM_VALUES, min_size=5, max_size=5), st.lists(EXPRESSIONS, min_size=1, max_size=12))
@pytest.mark.slow  # up to 1.5 s (measured 2026-12-21, full suite on 2 cores)
def test_random_expressions_evaluate_as_rs274_evaluates_them(values, exprs):
    """Random expressions over random parameter values: the same values (rs274 prints
    them with 6 decimals in DEBUG messages), or an error at the same line."""
    import jerkpost.postproc.gcode.reader as gr

    text = _expression_program(values, exprs)
    ref = run_rs274(text)
    theirs = [float(m.group(1)) for ln in (c.args[0] for c in ref.commands if c.name == "MESSAGE")
              if (m := __import__("re").match(r'"\s*([-+]?\d+\.\d+)', ln))]
    printed = []
    reader = gr._Reader("expr.ngc")
    orig = reader._line

    def spy(src, stripped, code=None, fast=True):
        if stripped.lower().startswith("(debug"):
            printed.append(reader.params.num(100))
        return orig(src, stripped, code, fast)

    reader._line = spy
    try:
        reader.run(text)
        mine = None
    except GCodeError as exc:
        mine = exc
    if not ref.ok:
        assert mine is not None, f"rs274 rejects ({ref.error}) but jerkpost reads:\n{text}"
        assert mine.line == ref.error_line, (str(mine), ref.error, text)
    else:
        assert mine is None, f"rs274 accepts but jerkpost refuses: {mine}\n{text}"
    assert len(printed) == len(theirs), (printed, theirs, text)
    for k, (a, b) in enumerate(zip(printed, theirs)):
        assert abs(a - b) <= 0.5e-6 + 1e-12 * abs(b), (k, a, b, text)
