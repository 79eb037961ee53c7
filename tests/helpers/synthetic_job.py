"""Test-only jobs built by hand: a known timing law on known paths, no reader, no fit,
no planner.  Lets the writers be tested against closed forms.

The timing law is the rest-to-rest septic u(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7,
tau = t / T: u, v, a, s are polynomials, v = a = s = 0 at both ends.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.path import PiecewisePolyPath
from jerkpost.planner.plan import ParamState, Plan, PlanPiece
from jerkpost.postproc.api import JobResult, Options
from jerkpost.postproc.gcode.program import Line, Modal, Motion, Program, Source, Verbatim
from jerkpost.postproc.output.timeline import EventItem, MoveItem, RestItem, build_timeline

_U = np.polynomial.Polynomial([0, 0, 0, 0, 35, -84, 70, -20])


@dataclass(frozen=True)
class SepticTiming:
    duration: float

    def state(self, t):
        tau = np.clip(np.asarray(t, dtype=float) / self.duration, 0.0, 1.0)
        T = self.duration
        return ParamState(_U(tau), _U.deriv(1)(tau) / T, _U.deriv(2)(tau) / T**2, _U.deriv(3)(tau) / T**3)

    def time_at(self, u):
        # u(1 - tau) = 1 - u(tau): solve on the well-conditioned half near tau = 0
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        w = np.minimum(u, 1.0 - u)
        lo, hi = np.zeros_like(w), np.full_like(w, 0.5)
        for _ in range(60):  # bisection: u(tau) is monotone
            mid = 0.5 * (lo + hi)
            below = _U(mid) < w
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        tau = 0.5 * (lo + hi)
        return np.where(u <= 0.5, tau, 1.0 - tau) * self.duration


@dataclass(frozen=True, eq=False)
class FakeSegment:
    kind: str
    path: PiecewisePolyPath
    blocks: tuple
    block_u: np.ndarray
    feed_breaks: np.ndarray | None
    feed: np.ndarray | None


@dataclass(frozen=True, eq=False)
class FakePause:
    blocks: tuple
    dwell: float


def polyline_path(points) -> tuple[PiecewisePolyPath, np.ndarray]:
    """Straight pieces through ``points``, u proportional to length (C0 only: fine for
    writer tests, which never difference across a corner)."""
    p = np.asarray(points, dtype=float)
    seglen = np.linalg.norm(np.diff(p, axis=0), axis=1)
    breaks = np.concatenate([[0.0], np.cumsum(seglen)]) / seglen.sum()
    h = np.diff(breaks)
    coeffs = np.stack([p[:-1], (p[1:] - p[:-1]) / h[:, None]], axis=1)
    return PiecewisePolyPath(breaks, coeffs), breaks


def line_job(lines_text, points, T, feeds_mm_s, units="mm", dwell=None, jerk=500.0, name="t.ngc"):
    """A program: optional header lines, G0 to points[0] (not planned: already there),
    one G1 per consecutive pair of points at the given feeds, all one segment timed by
    SepticTiming(T); then an optional dwell (G4) and M2."""
    modal = Modal(units=units)
    blocks, ln = [], 0
    for text in lines_text:
        ln += 1
        blocks.append(Verbatim("mode" if text.strip() else "comment", Source(name, ln, text), modal))
    motions = []
    p = np.asarray(points, dtype=float)
    scale = 25.4 if units == "inch" else 1.0
    for i in range(len(p) - 1):
        ln += 1
        coords = " ".join(f"{a}{v / scale:g}" for a, v in zip("XYZ", p[i + 1]))
        fword = f" F{feeds_mm_s[i] * 60 / scale:g}" if i == 0 or feeds_mm_s[i] != feeds_mm_s[i - 1] else ""
        m = Motion("line", Line(p[i], p[i + 1]), feeds_mm_s[i], Source(name, ln, f"G1 {coords}{fword}"), modal)
        motions.append(m)
        blocks.append(m)
    path, breaks = polyline_path(p)
    seg = FakeSegment("feed", path, tuple(motions), breaks, breaks, np.asarray(feeds_mm_s, dtype=float))
    plan = Plan(path, SepticTiming(T), "test", (PlanPiece(0.0, T, 0.0, 1.0, 0, 1, "jerk"),))
    items = [MoveItem(plan, breaks, [m.source.line for m in motions], "feed")]
    segments, plans = [seg], [plan]
    block_index = {}
    tb = plan.time_at(breaks)
    for j, m in enumerate(motions):
        block_index[id(m)] = (float(tb[j]), float(tb[j + 1]))
    starts = [0.0]
    if dwell:
        ln += 1
        d = Verbatim("dwell", Source(name, ln, f"G4 P{dwell:g}"), modal, dwell=dwell)
        blocks.append(d)
        segments.append(FakePause((d,), dwell))
        plans.append(None)
        items.append(RestItem(dwell, ln, (d,)))
        starts.append(T)
    ln += 1
    end = Verbatim("stop", Source(name, ln, "M2"), modal)
    blocks.append(end)
    items.append(EventItem(T + (dwell or 0.0), (end,)))
    prog = Program(name, tuple(blocks))
    return JobResult(
        program=prog,
        segments=tuple(segments),
        plans=tuple(plans),
        timeline=build_timeline(items),
        limits=AxisLimits(jerk=[jerk] * 3),
        options=Options(tolerance=0.01, period=0.001),
        warnings=(),
        block_index=block_index,
        starts=tuple(starts),
    )
