"""The one rs274 harness of the tests: run LinuxCNC's ``rs274 -g`` on G-code, parse its
canonical moves, compare them with jerkpost's reader (:func:`compare`), or turn them into
a polyline (:func:`canonical_path`) to compare two programs' paths.

To tie every canonical command to a source line, each line is given an ``N`` word equal
to its line number (after a block-delete ``/``; blank and ``%`` lines are left alone);
rs274 prints the N word of the block beside each command.  Its numbers have 4 decimals
in the program's units (USE_LENGTH_UNITS says which).  Subroutine files (``files``) are
written beside the program with their lines numbered from ``SUB_LINE_BASE * k``.

rs274 prints PROGRAM coordinates and the offsets as separate commands (SET_G5X_OFFSET,
SET_G92_OFFSET, SET_XY_ROTATION, USE_TOOL_LENGTH_OFFSET); each command here carries the
frame in force, and :func:`compare` maps rs274's points to machine coordinates
(machine = rotate(program + g92) + g5x + tool), which is where jerkpost's geometry is.
A ``var_file`` is copied beside the program (rs274 rewrites it at the end) and read by
``rs274 -v``; standalone rs274 reads its lengths as inches.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field

import numpy as np
import pytest

RS274 = shutil.which("rs274")
#: CI installs LinuxCNC (``linuxcnc-uspace``); elsewhere these tests skip, saying why
requires_rs274 = pytest.mark.skipif(
    RS274 is None,
    reason="LinuxCNC's rs274 interpreter is not installed (Debian package linuxcnc-uspace)",
)
MM_PER_INCH = 25.4
#: rs274 prints 4 decimals: half a unit in the last place, plus float noise
TOL = 0.5e-4 + 1e-9
#: rs274 reports this at the end of a program without M2/M30 or closing '%', after
#: executing everything; jerkpost reads such programs (documented in gcode_reader)
END_WARNING = "File ended with no percent sign or program end"

_CMD = re.compile(r"^\s*\d+\s+N(\d+|\.+)\s*([A-Z][A-Z0-9_]*)\((.*)\)\s*$")
#: N numbers of the k-th subroutine file start at SUB_LINE_BASE * k
SUB_LINE_BASE = 100000
_NWORD = re.compile(r"^(\s*/?\s*)[Nn]\s*\d+")


def number_lines(text: str, base: int = 0) -> str:
    out = []
    for k, line in enumerate(text.replace("\r\n", "\n").replace("\r", "\n").split("\n"), start=1):
        k += base
        s = line.strip()
        if not s or s == "%":
            out.append(line)
            continue
        m = _NWORD.match(line)
        if m:
            out.append(f"{m.group(1)}N{k}" + line[m.end():])
            continue
        lead = len(line) - len(line.lstrip())
        rest = line[lead:]
        if rest.startswith("/"):
            out.append(line[:lead] + "/N%d " % k + rest[1:])
        else:
            out.append(line[:lead] + "N%d " % k + rest)
    return "\n".join(out)


@dataclass
class Canon:
    line: int | None
    name: str
    args: list
    units: str  # "mm" or "inch" at the time of the command
    feed: float | None  # last SET_FEED_RATE, mm/min (or inverse time number)
    frame: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0))  # g92, g5x, R, tool (mm)

    def machine(self, p):
        """A point rs274 printed (program units) -> machine coordinates in mm."""
        g92, g5x, rot, tool = self.frame
        sc = MM_PER_INCH if self.units == "inch" else 1.0
        x, y, z = (float(p[a]) * sc + g92[a] for a in range(3))
        c, s = np.cos(np.radians(rot)), np.sin(np.radians(rot))
        x, y = c * x - s * y, s * x + c * y
        return [x + g5x[0] + tool[0], y + g5x[1] + tool[1], z + g5x[2] + tool[2]]


@dataclass
class Rs274Result:
    ok: bool
    error: str | None
    error_line: int | None
    commands: list = field(default_factory=list)
    #: every line rs274 printed that is not a canonical command (its errors and warnings)
    messages: list = field(default_factory=list)

    def motions(self):
        return [c for c in self.commands
                if c.name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED", "NURBS_FEED")]

    def dwells(self):
        return [c for c in self.commands if c.name == "DWELL"]


def _frame_update(name, args, units, frame):
    """The new (g92, g5x, rotation, tool) after an offset command, in mm."""
    g92, g5x, rot, tool = frame
    sc = MM_PER_INCH if units == "inch" else 1.0
    nums = [float(a) for a in re.findall(r"[-+]?\d+\.?\d*(?:[eE][-+]?\d+)?", args)]
    if name == "SET_G5X_OFFSET":
        g5x = tuple(v * sc for v in nums[1:4])
    elif name == "SET_G92_OFFSET":
        g92 = tuple(v * sc for v in nums[0:3])
    elif name == "SET_XY_ROTATION":
        rot = nums[0]
    elif name == "USE_TOOL_LENGTH_OFFSET":
        tool = tuple(v * sc for v in nums[0:3])
    return g92, g5x, rot, tool


_FRAME_COMMANDS = ("SET_G5X_OFFSET", "SET_G92_OFFSET", "SET_XY_ROTATION", "USE_TOOL_LENGTH_OFFSET")


def run_rs274(text, timeout: float = 60.0, files: dict | None = None, var_file=None,
              tool_table=None) -> Rs274Result:
    """rs274 -g on the numbered text (or the text of the file at a ``Path``); parse its
    commands and its error, if any.  ``files``: {file name: text} written beside the
    program (subroutine files); ``var_file``: a parameter file given to ``rs274 -v``;
    ``tool_table``: a tool table for ``rs274 -t`` (without it rs274 2.9 reads LinuxCNC's
    sample table, sample-configs/common/tool.tbl, in inches)."""
    if isinstance(text, os.PathLike):
        with open(text, encoding="utf-8", errors="replace") as f:
            text = f.read()
    numbered = number_lines(text)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "prog.ngc")
        with open(path, "w") as fh:
            fh.write(numbered + ("\n" if not numbered.endswith("\n") else ""))
        for k, (fname, ftext) in enumerate(sorted((files or {}).items()), start=1):
            with open(os.path.join(tmp, fname), "w") as fh:
                fh.write(number_lines(ftext, SUB_LINE_BASE * k) + "\n")
        cmd = [RS274, "-g"]
        if var_file is not None:
            shutil.copy(var_file, os.path.join(tmp, "given.var"))
            cmd += ["-v", os.path.join(tmp, "given.var")]
        if tool_table is not None:
            cmd += ["-t", str(tool_table)]
        proc = subprocess.run(cmd + [path], stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, timeout=timeout, cwd=tmp)
    commands, units, feed = [], "mm", None
    frame = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0, (0.0, 0.0, 0.0))
    for raw in proc.stdout.splitlines():
        m = _CMD.match(raw)
        if not m:
            continue
        n, name, args = m.groups()
        if name == "USE_LENGTH_UNITS":
            units = "inch" if "INCHES" in args else "mm"
            continue
        if name == "SET_FEED_RATE":
            feed = float(args) * (MM_PER_INCH if units == "inch" else 1.0)
            continue
        if name in _FRAME_COMMANDS:
            frame = _frame_update(name, args, units, frame)
            continue
        parts = [a.strip() for a in args.split(",")] if args else []
        commands.append(Canon(None if n.startswith(".") else int(n), name, parts, units, feed, frame))
    err_lines = [ln for ln in (proc.stderr + "\n" + proc.stdout).splitlines()
                 if ln.strip() and ln.strip() != "executing" and not _CMD.match(ln)]
    error = None
    error_line = None
    if proc.returncode != 0:
        error = err_lines[0] if err_lines else f"rs274 exit status {proc.returncode}"
        for ln in err_lines[1:]:
            m = re.match(r"^\s*/?\s*N(\d+)", ln)
            if m:
                error_line = int(m.group(1))
                break
        if error.strip() == END_WARNING:
            return Rs274Result(True, None, None, commands, err_lines)
    return Rs274Result(proc.returncode == 0, error, error_line, commands, err_lines)


def _num(s: str) -> float:
    return float(s)


def _line_of(block, files) -> int:
    """The N number rs274 prints for a jerkpost block (subroutine files: offset)."""
    src = block.extra_lines[-1] if isinstance(block, Motion_t()) and block.kind == "nurbs" \
        and block.extra_lines else block.source
    names = sorted(files or {})
    base = os.path.basename(src.file)
    if base in names:
        return SUB_LINE_BASE * (names.index(base) + 1) + src.line
    return src.line


def Motion_t():
    from jerkpost.postproc.gcode.program import Motion

    return Motion


def compare(program, ref: Rs274Result, files: dict | None = None) -> list[str]:
    """Differences between jerkpost's Program and rs274's commands (empty: agree).

    Walks jerkpost's Motions and rs274's motion commands in order, one for one (loops,
    subroutines and canned cycles make several per line): each pair must come from the
    same line and agree in kind, end point and arc centre (in machine coordinates, to
    rs274's 4 printed decimals), turns, NURBS control-point count and feed.  rs274's
    commands on lines jerkpost passes through as opaque are skipped.  Dwells (G4 and
    canned cycles) are compared in order too."""
    from jerkpost.postproc.gcode.program import Verbatim

    problems = []
    opaque_lines = {_line_of(b, files) for b in program.blocks
                    if isinstance(b, Verbatim) and b.kind == "opaque"}
    theirs = [c for c in ref.motions() if c.line not in opaque_lines]
    mine = list(program.motions)
    if len(theirs) != len(mine):
        problems.append(f"rs274 printed {len(theirs)} motion commands, jerkpost has {len(mine)} motions")
    for m, c in zip(mine, theirs):
        problems.extend(_compare_one(m, c, _line_of(m, files)))
        if len(problems) > 20:
            break
    my_dwells = [b.dwell for b in program.blocks if isinstance(b, Verbatim) and b.dwell is not None
                 and _line_of(b, files) not in opaque_lines]
    their_dwells = [float(c.args[0]) for c in ref.dwells() if c.line not in opaque_lines]
    if len(my_dwells) != len(their_dwells) or any(abs(x - y) > TOL for x, y in zip(my_dwells, their_dwells)):
        problems.append(f"dwells {my_dwells[:10]} != rs274 {their_dwells[:10]}")
    return problems


_EXPECT_NAME = {"rapid": "STRAIGHT_TRAVERSE", "line": "STRAIGHT_FEED", "arc": "ARC_FEED",
                "bezier": "NURBS_FEED", "nurbs": "NURBS_FEED"}


def _compare_one(m, c, line) -> list[str]:
    from jerkpost.postproc.gcode.program import PLANES

    where = f"line {line} ({m.source.text.strip()!r})"
    if c.line != line:
        return [f"{where}: rs274's command in its place is from line {c.line} ({c.name})"]
    if c.name != _EXPECT_NAME[m.kind]:
        return [f"{where}: rs274 {c.name}, jerkpost {m.kind}"]
    scale = MM_PER_INCH if c.units == "inch" else 1.0
    tol = TOL * scale * 1.000001 + 1e-9
    g92, g5x, rot, tool = c.frame
    # rs274 prints each offset rounded to 4 decimals too (and R in degrees)
    tol += TOL * scale * sum(1 for v in (g92, g5x, tool) if any(v)) * 1.5
    if rot:
        tol += np.radians(0.5e-4) * (float(np.linalg.norm(m.end)) + 1.0)
    known = [ax not in m.unknown_axes for ax in "XYZ"]
    problems = []
    if c.name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
        ref_end = c.machine(c.args[:3])
        for a in range(3):
            if known[a] and abs(m.end[a] - ref_end[a]) > tol:
                problems.append(f"{where}: end {'XYZ'[a]} {m.end[a]:.6f} mm != rs274 {ref_end[a]:.6f} mm")
    elif c.name == "ARC_FEED":
        problems.extend(_compare_arc(m, c, where, tol, PLANES))
    elif c.name == "NURBS_FEED":
        count = int(c.args[0])
        if count != len(m.geometry.control):
            problems.append(f"{where}: {len(m.geometry.control)} control points != rs274 {count}")
    if m.kind != "rapid":
        problems.extend(_compare_feed(m, c, where, PLANES))
    return problems


def _compare_arc(m, c, where, tol, PLANES):
    g = m.geometry
    i, j, n = PLANES[g.plane]
    e1, e2, c1, c2 = (_num(v) for v in c.args[:4])
    rot = int(c.args[4])
    en = _num(c.args[5])
    prog_end, prog_centre = [0.0] * 3, [0.0] * 3
    prog_end[i], prog_end[j], prog_end[n] = e1, e2, en
    prog_centre[i], prog_centre[j], prog_centre[n] = c1, c2, en
    ref_end, ref_centre = c.machine(prog_end), c.machine(prog_centre)
    problems = []
    checks = [("end " + "XYZ"[a], m.end[a], ref_end[a]) for a in range(3)]
    checks += [("centre " + "XYZ"[a], g.center[a], ref_centre[a]) for a in (i, j)]
    for label, mine, theirs in checks:
        if abs(mine - theirs) > tol:
            problems.append(f"{where}: {label} {mine:.6f} mm != rs274 {theirs:.6f} mm")
    if rot != g.turns:
        problems.append(f"{where}: turns {g.turns} != rs274 {rot}")
    return problems


def _compare_feed(m, c, where, PLANES):
    problems = []
    if m.inverse_time is not None and m.geometry.length < 1e-9:
        return problems  # zero-length move: rs274 prints a nominal feed, nothing to compare
    if m.inverse_time is not None:
        # under G93 rs274 prints the equivalent feed: path length / duration
        g = m.geometry
        if m.kind == "arc":  # LinuxCNC's find_arc_length (start radius)
            n = PLANES[g.plane][2]
            length = float(np.hypot(g.r0 * g.sweep, g.end[n] - g.start[n]))
        else:
            length = g.length
        equiv = length * 60.0 / m.inverse_time
        scale = MM_PER_INCH if c.units == "inch" else 1.0
        full_circle = m.kind == "arc" and abs(abs(g.sweep) / (2 * np.pi) % 1.0) < 1e-12
        # LinuxCNC keeps positions in program units: a full circle's start reached
        # by sums or unit switches (0.1 + 0.3875 = 0.48750000000000004 in; 0.075 in
        # = 1.9049999999999998 mm) differs from its absolute end by ~1e-16, so
        # find_arc_length sees a near-zero sweep (only the helix rise remains) and
        # G93 clamps the rate at 0.1 units/min.  jerkpost reads the full circle the
        # program means; rs274's feed may then be that degenerate reading.
        rise = abs(g.end[PLANES[g.plane][2]] - g.start[PLANES[g.plane][2]]) if m.kind == "arc" else 0.0
        degenerate = max(0.1 * scale, rise * 60.0 / m.inverse_time)

        def agrees(x):
            return abs(x - c.feed) <= TOL * MM_PER_INCH + 1e-6 * c.feed

        if c.feed is None or not (agrees(equiv) or full_circle and agrees(degenerate)):
            problems.append(f"{where}: inverse time {m.inverse_time} s (feed {equiv:.4f}) "
                            f"!= rs274 feed {c.feed}")
    elif c.feed is None or abs(m.feed * 60.0 - c.feed) > TOL * MM_PER_INCH + 1e-9 * c.feed:
        problems.append(f"{where}: feed {m.feed * 60.0:.6f} mm/min != rs274 {c.feed}")
    return problems


_PLANES = {"CANON_PLANE_XY": (0, 1, 2), "CANON_PLANE_XZ": (2, 0, 1), "CANON_PLANE_YZ": (1, 2, 0)}


def canonical_path(ref: Rs274Result, arc_step: float = 0.01):
    """(points (n, 3), kinds 'rapid'/'feed' per point, NURBS_FEED count, feeds) of
    rs274's canonical moves, in the program's units; arcs sampled every ``arc_step``.
    rs274 does not print the points of a NURBS_FEED: it is counted so the caller can
    skip."""
    pos = np.zeros(3)
    plane = _PLANES["CANON_PLANE_XY"]
    pts, kinds, feeds = [pos.copy()], ["start"], []
    nurbs = 0
    last_feed = None
    for c in ref.commands:
        if c.feed != last_feed and c.feed is not None:
            feeds.append(c.feed)
            last_feed = c.feed
        if c.name == "SELECT_PLANE":
            plane = _PLANES[c.args[0]]
        elif c.name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
            pos = np.array([float(a) for a in c.args[:3]])
            pts.append(pos.copy())
            kinds.append("rapid" if c.name == "STRAIGHT_TRAVERSE" else "feed")
        elif c.name == "ARC_FEED":
            e1, e2, c1, c2, rot, en = (float(x) for x in c.args[:6])
            i, j, n = plane
            r0 = np.hypot(pos[i] - c1, pos[j] - c2)
            r1 = np.hypot(e1 - c1, e2 - c2)
            th0 = np.arctan2(pos[j] - c2, pos[i] - c1)
            th1 = np.arctan2(e2 - c2, e1 - c1)
            turns = int(rot)
            if turns > 0:
                sweep = (th1 - th0) % (2 * np.pi)
                if sweep <= 1e-12:
                    sweep += 2 * np.pi
                sweep += 2 * np.pi * (turns - 1)
            else:
                sweep = -((th0 - th1) % (2 * np.pi))
                if sweep >= -1e-12:
                    sweep -= 2 * np.pi
                sweep -= 2 * np.pi * (-turns - 1)
            k = max(8, int(np.ceil(abs(sweep) * max(r0, r1) / arc_step)))
            s = np.linspace(0, 1, k + 1)[1:]
            th = th0 + s * sweep
            rho = r0 + s * (r1 - r0)
            seg = np.empty((s.size, 3))
            seg[:, i] = c1 + rho * np.cos(th)
            seg[:, j] = c2 + rho * np.sin(th)
            seg[:, n] = pos[n] + s * (en - pos[n])
            pts.extend(seg)
            kinds.extend(["feed"] * s.size)
            pos = seg[-1].copy()
        elif c.name == "NURBS_FEED":
            nurbs += 1
    return np.array(pts), kinds, nurbs, feeds


def point_to_polyline(points: np.ndarray, poly: np.ndarray, chunk: int = 512) -> np.ndarray:
    """Distance of each point to the polyline ``poly`` (vectorised, chunked)."""
    a, d = poly[:-1], np.diff(poly, axis=0)
    dd = np.maximum(np.einsum("ij,ij->i", d, d), 1e-300)
    out = np.empty(points.shape[0])
    for c0 in range(0, points.shape[0], chunk):
        p = points[c0 : c0 + chunk]
        rel = p[:, None, :] - a[None]
        t = np.clip(np.einsum("mij,ij->mi", rel, d) / dd, 0.0, 1.0)
        foot = a[None] + t[..., None] * d[None]
        out[c0 : c0 + chunk] = np.min(np.linalg.norm(p[:, None, :] - foot, axis=-1), axis=1)
    return out


def densify(poly: np.ndarray, step: float) -> np.ndarray:
    out = [poly[:1]]
    for a, b in zip(poly[:-1], poly[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        s = np.linspace(0, 1, n + 1)[1:, None]
        out.append(a + s * (b - a))
    return np.concatenate(out)


def near_distance(points: np.ndarray, poly: np.ndarray, step: float) -> np.ndarray:
    """Distance of each point to the polyline ``poly`` densified to vertices at most
    ``step`` apart, measured to the nearest vertex (k-d tree): at most the true distance
    plus step / 2, never less than the true distance."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(densify(poly, step)).query(points)
    return d


def hausdorff(p: np.ndarray, q: np.ndarray, step: float) -> float:
    """Symmetric distance between two polylines, each densified to ``step``: an upper
    bound, at most step larger than the true value."""
    return float(max(near_distance(densify(p, step), q, step).max(), near_distance(densify(q, step), p, step).max()))
