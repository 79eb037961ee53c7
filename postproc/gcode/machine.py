"""The machine's coordinate state as LinuxCNC keeps it: work offsets, G92/G52, rotation,
tool length, stored positions; and the map from program to machine coordinates.

rs274 prints canonical moves in PROGRAM coordinates and hands the offsets to the canon
layer (SET_G5X_OFFSET, SET_G92_OFFSET, SET_XY_ROTATION, USE_TOOL_LENGTH_OFFSET), which
turns them into machine positions (LinuxCNC emccanon.cc, rotate_and_offset_pos):

    machine = rotate_R(program + g92) + g5x + tool

with rotate_R the rotation by R degrees about Z of the active coordinate system (G10 L2
R).  jerkpost's geometry is in MACHINE coordinates (mm): the path the axes follow, one
continuous curve however the offsets change; with no offset set (rs274's default) they
are the program coordinates.  Offsets are kept in mm (a parameter file's values are read
as mm, rs274's default units).

G52 and G92 share one offset (LinuxCNC); G53 moves take machine coordinates; G28/G30
go to the positions stored in #5161-#5163 / #5181-#5183 (machine coordinates).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .program import Arc, Bezier, Line, Nurbs, RotatedArc

#: first parameter of each coordinate system's block of 20 (G54 = 1 .. G59.3 = 9)
def wcs_base(index: int) -> int:
    return 5221 + 20 * (index - 1)


@dataclass(frozen=True)
class Frame:
    """program -> machine: rotate(p + g92, rotation degrees) + g5x + tool (mm)."""

    g92: tuple = (0.0, 0.0, 0.0)
    g5x: tuple = (0.0, 0.0, 0.0)
    rotation: float = 0.0
    tool: tuple = (0.0, 0.0, 0.0)

    @property
    def identity(self) -> bool:
        return (self.rotation == 0.0 and not any(self.g92) and not any(self.g5x)
                and not any(self.tool))

    @property
    def _cs(self):
        r = math.radians(self.rotation)
        return math.cos(r), math.sin(r)

    def to_machine(self, p) -> list:
        x, y, z = p[0] + self.g92[0], p[1] + self.g92[1], p[2] + self.g92[2]
        if self.rotation:
            c, s = self._cs
            x, y = c * x - s * y, s * x + c * y
        return [x + self.g5x[0] + self.tool[0], y + self.g5x[1] + self.tool[1],
                z + self.g5x[2] + self.tool[2]]

    def from_machine(self, m) -> list:
        x = m[0] - self.g5x[0] - self.tool[0]
        y = m[1] - self.g5x[1] - self.tool[1]
        z = m[2] - self.g5x[2] - self.tool[2]
        if self.rotation:
            c, s = self._cs
            x, y = c * x + s * y, -s * x + c * y
        return [x - self.g92[0], y - self.g92[1], z - self.g92[2]]

    def _points(self, pts: np.ndarray) -> np.ndarray:
        out = np.asarray(pts, dtype=float) + np.asarray(self.g92)
        if self.rotation:
            c, s = self._cs
            x, y = out[..., 0].copy(), out[..., 1].copy()
            out[..., 0], out[..., 1] = c * x - s * y, s * x + c * y
        return out + np.asarray(self.g5x) + np.asarray(self.tool)

    def geometry(self, g):
        """The geometry ``g`` (program coordinates) in machine coordinates."""
        if self.identity:
            return g
        if isinstance(g, Line):
            return Line(self.to_machine(g.start), self.to_machine(g.end))
        if isinstance(g, Arc):
            if self.rotation and g.plane != 17:  # turned rigidly out of its axis plane
                moved = Arc(np.add(g.start, self.g92), np.add(g.end, self.g92), np.add(g.center, self.g92),
                            g.plane, g.sweep, g.r0, g.r1, g.theta0, g.turns)
                return RotatedArc(moved, math.radians(self.rotation), np.add(self.g5x, self.tool))
            return Arc(self.to_machine(g.start), self.to_machine(g.end), self.to_machine(g.center),
                       g.plane, g.sweep, g.r0, g.r1, g.theta0 + (math.radians(self.rotation)
                                                                if g.plane == 17 else 0.0), g.turns)
        if isinstance(g, Bezier):
            return Bezier(self._points(g.control))
        if isinstance(g, Nurbs):
            return Nurbs(self._points(g.control), g.weights, g.knots, g.degree)
        raise TypeError(type(g))  # pragma: no cover


class Offsets:
    """Offsets and stored positions, on top of the parameter store (``params.values``),
    with LinuxCNC's rules for when a table entry takes effect."""

    def __init__(self, params):
        self.params = params
        v = params.values
        self.wcs = int(v.get(5220, 1.0)) if 1 <= v.get(5220, 1.0) <= 9 else 1
        self.g92 = [v.get(5211 + a, 0.0) for a in range(3)] if v.get(5210, 0.0) else [0.0, 0.0, 0.0]
        self.tool = [0.0, 0.0, 0.0]
        self.frame = Frame()
        self.identity = True  # frame.identity, kept for the reader's fast path
        self._load_wcs()

    def _load_wcs(self):
        v = self.params.values
        base = wcs_base(self.wcs)
        self.g5x = [v.get(base + a, 0.0) for a in range(3)]
        self.rotation = v.get(base + 9, 0.0)
        self._refresh()

    def _refresh(self):
        self.frame = Frame(tuple(self.g92), tuple(self.g5x), self.rotation, tuple(self.tool))
        self.identity = self.frame.identity

    def change(self, pos, update):
        """Apply ``update()`` (which changes offsets) keeping the machine still: returns
        the program position after it."""
        m = self.frame.to_machine(pos)
        update()
        self._refresh()
        return self.frame.from_machine(m)

    # ------------------------------------------------------------ G54 .. G59.3
    def select(self, index: int):
        self.wcs = index
        self.params.values[5220] = float(index)
        self._load_wcs()

    def set_table(self, index: int, values: dict, rotation: float | None):
        """G10 L2: table entry ``index`` (0 = active): axis -> mm; R in degrees."""
        index = index or self.wcs
        base = wcs_base(index)
        for a, val in values.items():
            self.params.values[base + a] = val
        if rotation is not None:
            self.params.values[base + 9] = rotation
        if index == self.wcs:
            self._load_wcs()

    def set_table_here(self, index: int, pos, values: dict, rotation: float | None):
        """G10 L20: make the current point read ``values`` in system ``index``."""
        index = index or self.wcs
        base = wcs_base(index)
        v = self.params.values
        rot = v.get(base + 9, 0.0) if rotation is None else rotation
        m = self.frame.to_machine(pos)
        target = [values.get(a, pos[a]) for a in range(3)]
        q = [target[a] + self.g92[a] for a in range(3)]
        if rot:
            c, s = math.cos(math.radians(rot)), math.sin(math.radians(rot))
            q[0], q[1] = c * q[0] - s * q[1], s * q[0] + c * q[1]
        for a in values:
            v[base + a] = m[a] - self.tool[a] - q[a]
        if rotation is not None:
            v[base + 9] = rotation
        if index == self.wcs:
            self._load_wcs()

    # ------------------------------------------------------------ G92 family, G52
    def g92_set(self, pos, values: dict):
        for a, val in values.items():
            self.g92[a] = pos[a] + self.g92[a] - val
        self._store_g92()

    def g52_set(self, values: dict):
        for a, val in values.items():
            self.g92[a] = val
        self._store_g92()

    def _store_g92(self):
        v = self.params.values
        v[5210] = 1.0
        for a in range(3):
            v[5211 + a] = self.g92[a]

    def g92_reset(self, keep_parameters: bool):
        self.g92 = [0.0, 0.0, 0.0]
        v = self.params.values
        v[5210] = 0.0
        if not keep_parameters:
            for a in range(3):
                v[5211 + a] = 0.0

    def g92_restore(self):
        v = self.params.values
        self.g92 = [v.get(5211 + a, 0.0) for a in range(3)]
        v[5210] = 1.0

    # ------------------------------------------------------------ stored positions
    def stored(self, base: int) -> list:
        v = self.params.values
        return [v.get(base + a, 0.0) for a in range(3)]

    def store(self, base: int, pos):
        m = self.frame.to_machine(pos)
        for a in range(3):
            self.params.values[base + a] = m[a]
