"""Test helpers for the geometry stage: Program builders and an independent measure of
how far a fitted path strays from the programmed geometry.

The measure does not reuse the fit's own verification (``jerkpost.postproc.geometry.fit``): it
samples the EXACT programmed geometry (each block's ``evaluate``) and the fitted path
every ``step`` mm or finer and takes nearest-neighbour distances with scipy's cKDTree,
both ways.  A nearest-sample distance overestimates the distance to the continuous
curve by at most step / 2 (and never underestimates it): step / 2 is the
measurement's resolution.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from jerkpost.postproc.gcode.program import PLANES, Arc, Bezier, Line, Modal, Motion, Program, Source, Verbatim


def src(line: int = 1, text: str = "") -> Source:
    return Source("test.ngc", line, text)


def line(a, b, feed=10.0, modal=Modal(), kind="line", n=1) -> Motion:
    return Motion(kind, Line(np.asarray(a, float), np.asarray(b, float)), None if kind == "rapid" else feed, src(n), modal)


def arc(start, center, sweep, dz=0.0, plane=17, feed=10.0, modal=None, n=1) -> Motion:
    """Arc / helix from ``start`` about ``center`` by ``sweep`` rad (> 0 counter-clockwise
    seen from the plane's normal), rising ``dz`` along the normal."""
    start = np.asarray(start, float)
    center = np.asarray(center, float)
    i, j, k = PLANES[plane]
    r = float(np.hypot(start[i] - center[i], start[j] - center[j]))
    th0 = float(np.arctan2(start[j] - center[j], start[i] - center[i]))
    end = start.copy()
    end[i] = center[i] + r * np.cos(th0 + sweep)
    end[j] = center[j] + r * np.sin(th0 + sweep)
    end[k] = start[k] + dz
    turns = 1 if sweep > 0 else -1
    return Motion("arc", Arc(start, end, center, plane, sweep, r, r, th0, turns), feed, src(n), modal or Modal(plane=plane))


def bezier(control, feed=10.0, modal=Modal(), n=1) -> Motion:
    return Motion("bezier", Bezier(np.asarray(control, float)), feed, src(n), modal)


def polyline(points, feed=10.0, modal=Modal()) -> list[Motion]:
    pts = np.asarray(points, float)
    return [line(pts[i], pts[i + 1], feed, modal, n=i + 1) for i in range(len(pts) - 1)]


def verbatim(kind, text="", dwell=None, modal=Modal(), n=1) -> Verbatim:
    return Verbatim(kind, src(n, text), modal, dwell=dwell)


def program(*blocks) -> Program:
    flat = []
    for b in blocks:
        flat.extend(b if isinstance(b, (list, tuple)) else [b])
    return Program("test.ngc", tuple(flat))


def program_points(blocks, step: float) -> np.ndarray:
    """Samples of the exact programmed geometry, at most ``step`` mm apart."""
    out = []
    for m in blocks:
        g = m.geometry
        # splines: their speed varies along s, so count by the control polygon (longer)
        if hasattr(g, "control"):
            est = float(np.sum(np.linalg.norm(np.diff(g.control, axis=0), axis=1)))
        else:
            est = float(g.length)
        n = max(2, int(np.ceil(est / step)) + 1)
        out.append(g.evaluate(np.linspace(0.0, 1.0, n)))
    return np.concatenate(out)


def path_points(path, step: float) -> np.ndarray:
    """Samples of a PiecewisePolyPath at most ``step`` mm apart (its speed |r'(u)|
    stays below 1.5 times its length: tests/test_toolpath.py checks it)."""
    n = max(2, int(np.ceil(1.5 * path.length() / step)) + 1)
    return path(np.linspace(0.0, 1.0, n))


def deviation_both_ways(segment, step: float) -> tuple[float, float]:
    """(curve -> program, program -> curve) largest nearest-sample distances (mm)."""
    prog = program_points(segment.blocks, step)
    curve = path_points(segment.path, step)
    d_out = float(cKDTree(prog).query(curve)[0].max())
    d_in = float(cKDTree(curve).query(prog)[0].max())
    return d_out, d_in
