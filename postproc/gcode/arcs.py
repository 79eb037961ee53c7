"""Arcs (G2/G3) of the reader: centre, radius checks and geometry (rules in reader.py)."""

from __future__ import annotations

import math

from .codes import (ARC_ABS_TOL_MM, ARC_REL_TOL, AXES, FULL_CIRCLE_FUZZ, RADIUS_TOL_MM,
                    TWO_PI as _TWO_PI, LineError as _Fail, fmt as _fmt)
from .program import PLANES, Arc, Motion

_PLANE_NAME = {17: "XY", 18: "ZX", 19: "YZ"}


class ArcBlocks:
    """Mixin of the reader: G2/G3."""

    def _arc(self, src, code, params, scale, f_inverse):
        name = "G2" if code == 20 else "G3"
        start = list(self.pos)
        end, absolute = self._end_point(params, scale)
        c1, c2 = self._arc_centre(name, code, params, scale, start, end)
        feed, f_inv = self._feed(f_inverse, name)
        i, j, n = PLANES[self.plane]
        unknown = self._unknown_str()
        r0, r1 = self._arc_radii(name, params, scale, start, end, c1, c2)
        for a in absolute:
            self.known[a] = True
        self.pos = end
        self._note_move(src, "arc", absolute, depends=[i, j] + ([n] if n in absolute else []))
        if any(AXES[a] in unknown for a in (i, j)) or (AXES[n] in unknown and n in absolute):
            self._verbatim("opaque", src,
                           reason=f"arc from where a probe stopped ({unknown} not known)")
            return
        s1, s2, e1, e2 = start[i], start[j], end[i], end[j]
        turns_abs = int(params.get("P", 1.0))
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
        geom = self._geom(Arc(start=start, end=end, center=centre, plane=self.plane, sweep=sweep,
                              r0=r0, r1=r1, theta0=th0, turns=sign * turns_abs))
        # LinuxCNC's find_arc_length: start radius times the sweep, with the helix rise
        inv = self._duration(f_inv, math.hypot(r0 * sweep, end[n] - start[n]))
        self.blocks.append(Motion("arc", geom, feed, src, self.modal, inverse_time=inv,
                                  unknown_axes=unknown))

    def _arc_centre(self, name, code, params, scale, start, end):
        """Centre (in the plane) from IJK or R, with LinuxCNC's checks."""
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
        s1, s2, e1, e2 = start[i], start[j], end[i], end[j]
        if "R" in params:
            polar = self.plane == 17 and ("@" in params or "^" in params)
            if AXES[i] not in params and AXES[j] not in params and not polar:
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
        return c1, c2

    def _arc_radii(self, name, params, scale, start, end, c1, c2):
        i, j, _ = PLANES[self.plane]
        s1, s2, e1, e2 = start[i], start[j], end[i], end[j]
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
        return r0, r1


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

