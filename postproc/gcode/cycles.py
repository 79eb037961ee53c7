"""Canned cycles G73, G81-G83, G85-G89 as the moves rs274 makes of them (interp_cycles.cc).

In the plane of the cycle (G17: X Y with Z the drilling axis; G18: Z X with Y; G19:
Y Z with X) each repeat (L, default 1) is: a rapid to the hole in the plane at the
clearance level (the first repeat: at the current level when it is above R), a rapid
to R when the clearance level is above it, the cycle's own moves, and the retract to
the clearance level: the initial level (where the drilling axis was when the cycle
started, G98) or R (G99).  If the tool starts below R it first rapids up to R.

Under G91, X Y (and polar @ ^) are increments applied at every repeat, R is relative
to the initial level and the bottom Z relative to R.  G73 pecks by Q and backs off by
``PECK_CLEARANCE``; G83 pecks by Q, rapids out to R and back down to ``PECK_CLEARANCE``
above the last depth; G82/G86/G88/G89 dwell P seconds at the bottom; G85/G89 feed out;
G86 stops the spindle for a rapid out; G87 is the back-boring cycle with I J K;
G88 stops the program at the bottom for a manual retract.

Moves are returned as (kind, point) in program coordinates: kind "rapid", "feed",
"dwell" (point = seconds) or "stop" (point = reason).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: LinuxCNC 2.9 G73/G83 peck clearance: 0.010 in, 0.254 mm (measured with rs274 -g)
PECK_CLEARANCE = {"mm": 0.254, "inch": 0.254}

#: in-plane axes and the drilling axis of each plane: (first, second, normal)
CYCLE_AXES = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}
_DWELL = {820, 860, 880, 890}


class CycleError(Exception):
    pass


@dataclass
class CycleState:
    """What LinuxCNC remembers between cycle blocks (settings->cycle_*)."""

    motion: int | None = None  # the cycle in force (G code * 10)
    r: float = 0.0
    cc: float = 0.0
    p: float = 0.0
    q: float = 0.0
    ijk: tuple = (0.0, 0.0, 0.0)
    initial: float | None = None  # initial level (cycle_il), None when not set


def _polar_step(aa, bb, dr, dth):
    if dr:
        if aa == 0 and bb == 0:
            raise CycleError("incremental motion with polar coordinates is indeterminate at the origin")
        th, rad = math.atan2(bb, aa), math.hypot(bb, aa) + dr
        aa, bb = rad * math.cos(th), rad * math.sin(th)
    if dth:
        if aa == 0 and bb == 0:
            raise CycleError("incremental motion with polar coordinates is indeterminate at the origin")
        th, rad = math.atan2(bb, aa) + dth, math.hypot(bb, aa)
        aa, bb = rad * math.cos(th), rad * math.sin(th)
    return aa, bb


def expand(code, words, st: CycleState, pos, plane, incremental, retract_r, scale, units):
    """The moves of one cycle block.  ``words``: letter -> value in program units;
    ``pos``: current position (mm, program coordinates); returns (moves, new pos)."""
    i, j, n = CYCLE_AXES[plane]
    ax = "XYZ"
    name = f"G{code // 10}"
    if plane != 17 and ("@" in words or "^" in words):
        raise CycleError(f"{name}: polar coordinates are only for the XY plane")
    if ax[n] not in words and st.motion != code:
        raise CycleError(f"{name}: {ax[n]} missing (the depth) in the first block of the cycle")
    if "R" not in words and st.motion != code:
        raise CycleError(f"{name}: R clearance plane missing in the first block of the cycle")
    lnum = words.get("L", 1.0)
    if lnum != int(lnum) or lnum < 1:
        raise CycleError(f"{name}: L (repeats) must be a positive integer")
    r_word = words["R"] * scale if "R" in words else None
    cc_word = words[ax[n]] * scale if ax[n] in words else st.cc
    current_cc = pos[n]
    if st.initial is None:
        st.initial = current_cc
    old_cc = st.initial
    r_in = r_word if r_word is not None else st.r
    da = db = dr = dth = 0.0
    if incremental:
        da = words.get(ax[i], 0.0) * scale
        db = words.get(ax[j], 0.0) * scale
        dr = words.get("@", 0.0) * scale
        dth = math.radians(words.get("^", 0.0))
        r = r_in + old_cc
        cc = r + cc_word
        aa, bb = pos[i], pos[j]
    else:
        r, cc = r_in, cc_word
        if "@" in words or "^" in words:
            rad = words["@"] * scale if "@" in words else math.hypot(pos[j], pos[i])
            th = math.radians(words["^"]) if "^" in words else math.atan2(pos[j], pos[i])
            aa, bb = rad * math.cos(th), rad * math.sin(th)
        else:
            aa = words[ax[i]] * scale if ax[i] in words else pos[i]
            bb = words[ax[j]] * scale if ax[j] in words else pos[j]
    if r < cc:
        raise CycleError(f"{name}: R clearance plane below the bottom {ax[n]} of the cycle")
    args = _cycle_args(code, name, words, st, scale, incremental, cc)
    moves = []

    def pt(a, b, c):
        p = [0.0, 0.0, 0.0]
        p[i], p[j], p[n] = a, b, c
        return p

    if old_cc < r:
        moves.append(("rapid", pt(pos[i], pos[j], r)))
        old_cc = r
        current_cc = r
    clear = r if retract_r else old_cc
    for rep in range(int(lnum)):
        aa, bb = aa + da, bb + db
        aa, bb = _polar_step(aa, bb, dr, dth)
        if rep == 0 and current_cc > r:
            moves.append(("rapid", pt(aa, bb, current_cc)))
            moves.append(("rapid", pt(aa, bb, r)))
        else:
            moves.append(("rapid", pt(aa, bb, clear)))
            if clear > r:
                moves.append(("rapid", pt(aa, bb, r)))
        _body(code, moves, pt, aa, bb, r, clear, cc, args, st, units)
    st.motion, st.r, st.cc = code, r_in, cc_word
    final = pt(aa, bb, clear if code != 880 else cc)
    return moves, final


def _cycle_args(code, name, words, st, scale, incremental, cc):
    if code in _DWELL:
        if "P" not in words and st.motion != code:
            raise CycleError(f"{name}: dwell time P missing")
        st.p = words.get("P", st.p)
        if st.p < 0:
            raise CycleError(f"{name}: negative dwell time P")
    if code in (730, 830):
        if "Q" not in words and st.motion != code:
            raise CycleError(f"{name}: Q (peck depth) missing")
        st.q = words["Q"] * scale if "Q" in words else st.q
        if st.q <= 0:
            raise CycleError(f"{name}: Q (peck depth) must be positive")
    if code == 870:
        if st.motion != code and not all(c in words for c in "IJK"):
            raise CycleError(f"{name}: I, J and K are needed by the back-boring cycle")
        st.ijk = tuple(words[c] * scale if c in words else st.ijk[m] for m, c in enumerate("IJK"))
        k = st.ijk[2] + cc if incremental else st.ijk[2]
        return st.ijk[0], st.ijk[1], k
    return None


def _body(code, moves, pt, aa, bb, r, clear, cc, args, st, units):
    def feed(c):
        moves.append(("feed", pt(aa, bb, c)))

    def rapid(c):
        moves.append(("rapid", pt(aa, bb, c)))

    if code == 810:
        feed(cc), rapid(clear)
    elif code == 820:
        feed(cc), moves.append(("dwell", st.p)), rapid(clear)
    elif code in (730, 830):
        back = PECK_CLEARANCE[units]
        depth = r - st.q
        while depth > cc:
            feed(depth)
            if code == 830:
                rapid(r)
            rapid(depth + back)
            depth -= st.q
        feed(cc), rapid(clear)
    elif code == 850:
        feed(cc), feed(r), rapid(clear)
    elif code == 860:
        feed(cc), moves.append(("dwell", st.p)), moves.append(("stop", "G86 spindle stop"))
        rapid(clear), moves.append(("stop", "G86 spindle restart"))
    elif code == 870:
        _back_bore(moves, pt, aa, bb, r, clear, cc, args)
    elif code == 880:
        feed(cc), moves.append(("dwell", st.p)), moves.append(("stop", "G88 program stop"))
    elif code == 890:
        feed(cc), moves.append(("dwell", st.p)), feed(clear)


def _back_bore(moves, pt, aa, bb, r, clear, cc, args):
    oi, oj, k = args
    ox, oy = aa + oi, bb + oj
    moves += [("rapid", pt(ox, oy, r)), ("stop", "G87 spindle stop and orient"),
              ("rapid", pt(ox, oy, cc)), ("rapid", pt(aa, bb, cc)), ("stop", "G87 spindle start"),
              ("feed", pt(aa, bb, k)), ("feed", pt(aa, bb, cc)), ("stop", "G87 spindle stop and orient"),
              ("rapid", pt(ox, oy, cc)), ("rapid", pt(ox, oy, clear)), ("rapid", pt(aa, bb, clear)),
              ("stop", "G87 spindle start")]
