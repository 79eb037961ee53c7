"""Splines: G5 / G5.1 (Bezier), G5.2 .. G5.3 and G6.2 (NURBS) blocks of the reader
(the rules are in reader.py's docstring)."""

from __future__ import annotations

import numpy as np

from ..errors import GCodeError
from .codes import AXES, LineError as _Fail, fmt as _fmt, gname as _gname
from .program import Bezier, Motion, Nurbs


class SplineBlocks:
    """Mixin of the reader: the spline and NURBS blocks."""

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
        self._note_move(src, "bezier", absolute, depends=[0, 1])
        geom = self._geom(Bezier(ctrl))
        self.blocks.append(Motion("bezier", geom, feed, src, self.modal,
                                  inverse_time=self._duration(f_inv, geom.length)))

    # -------------------------------------------------------------- G5.2 .. G5.3
    def _nurbs_start(self, src, params, scale):
        if self.plane != 17:
            raise _Fail("G5.2: NURBS must be in the XY plane (G17); jerkpost refuses them in G18/G19")
        if self.feed_mode != "per_minute":
            raise _Fail("G5.2: NURBS under inverse time (G93) are not supported")
        if self.feed <= 0.0:
            raise _Fail("G5.2: cannot make a NURBS with zero feed rate (F0, or no F given)")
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
        self._note_move(nb["src"], "nurbs", (0, 1), depends=[0, 1])
        geom = self._geom(Nurbs(ctrl, np.array(nb["weights"], dtype=float), knots, k - 1))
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
            raise _Fail("G6.2: cannot make a NURBS with zero feed rate (F0, or no F given)")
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
        self._note_move(g6["src"], "nurbs", (0, 1, 2), depends=[0, 1, 2])
        geom = self._geom(Nurbs(ctrl, np.array(g6["weights"]), knots, k - 1))
        self.pos = list(ctrl[-1])
        self.blocks.append(Motion("nurbs", geom, self.feed / 60.0, g6["src"], self.modal,
                                  extra_lines=tuple(g6["lines"])))


_PLANE_NAME = {17: "XY", 18: "ZX", 19: "YZ"}



def nurbs_knot_vector(count: int, order: int) -> list[int]:
    """LinuxCNC's G5.2 knot vector (nurbs_G5_knot_vector_creator) for ``count``
    control points of order ``order``: clamped and uniform, integer knots."""
    n, k = count - 1, order
    return [0 if i < k else (i - k + 1 if i <= n else n - k + 2) for i in range(n + k + 1)]
