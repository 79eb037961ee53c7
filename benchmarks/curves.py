"""The benchmark curve set: curves and limits on which the planners are checked
against the reference optimum (``benchmarks/reference_optimum.py``).

Importable by tests too (add ``benchmarks/`` to ``sys.path``).  Every curve is a
:class:`jerkpost.planner.path.PiecewisePolyPath`: the paper's example exactly, a few exact
polynomials, and arcs, an ellipse, a helix and a wave as cubic B-splines with explicit
knots (interpolating, not-a-knot, through points sampled uniformly in angle, so that u
is proportional to the angle and |r'(u)| is nearly constant on a circle).

Two limit sets per curve (``cases()``):

* ``J``: per-axis jerk only, the paper's problem;
* ``J+V+A+F``: the same jerk with per-axis velocity and acceleration limits and a
  feed cap (on some curves a feed that changes inside the segment).

Machine-scale curves (mm) use the LinuxCNC S-curve sample configuration of
``docs/design/machines.md`` (J 10,000 mm/s^3, A 1,000 mm/s^2) with the Y and Z axes lighter than X so that
the axes differ, axis velocities of 200/150/100 mm/s and a feed of 180 mm/s
(F10800), so that on the larger curves the feed and the axis velocities bind at
different places; the paper's dimensionless example keeps Jx = Jy = 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline

from jerkpost.planner.limits import AxisLimits, PathConstraints
from jerkpost.planner.path import PiecewisePolyPath

# -- limits ----------------------------------------------------------------------------
#: Machine-scale limits (mm, s): LinuxCNC axis_mm_scurve.ini-like, Y and Z lighter.
MACHINE_JERK = (10_000.0, 8_000.0, 5_000.0)
MACHINE_ACCEL = (1_000.0, 800.0, 500.0)
MACHINE_VEL = (200.0, 150.0, 100.0)
MACHINE_FEED = 180.0  # mm/s (F10800 mm/min)

#: The paper's dimensionless example: Jx = Jy = 1 (section 4); V, A, F chosen so that
#: each binds somewhere on r(u) = (u, u^2).
PAPER_JERK = (1.0, 1.0, np.inf)
PAPER_ACCEL = (0.25, 0.25, np.inf)
PAPER_VEL = (0.45, 0.45, np.inf)
PAPER_FEED = 0.55


@dataclass(frozen=True)
class Curve:
    """A named path.  ``units`` is "mm" (machine limits) or "1" (dimensionless)."""

    name: str
    path: PiecewisePolyPath
    description: str
    units: str = "mm"
    #: feed blocks for the J+V+A+F case: (feed_breaks, feed) in u, or None for one
    #: constant feed.
    feed_blocks: tuple | None = None


@dataclass(frozen=True)
class Case:
    """A curve with one limit set."""

    curve: Curve
    limits_name: str
    limits: AxisLimits
    constraints: PathConstraints | None

    @property
    def name(self) -> str:
        return f"{self.curve.name} [{self.limits_name}]"

    @property
    def jerk_only(self) -> bool:
        return self.limits.jerk_only and (self.constraints is None or self.constraints.empty)


# -- constructions ---------------------------------------------------------------------
def bspline_through(points: np.ndarray) -> PiecewisePolyPath:
    """Cubic interpolating B-spline (not-a-knot) through ``points`` (n, d), sampled at
    uniform parameter values; knots explicit (scipy ``make_interp_spline``)."""
    points = np.asarray(points, dtype=float)
    x = np.linspace(0.0, 1.0, points.shape[0])
    spl = make_interp_spline(x, points, k=3)
    return PiecewisePolyPath.from_bspline(spl.t, spl.c, spl.k)


def _spans(sweep_rad: float, per_quarter: int = 8) -> int:
    return max(4, int(np.ceil(abs(sweep_rad) / (np.pi / 2) * per_quarter)))


def arc(radius: float, sweep_deg: float, start_deg: float = 0.0, per_quarter: int = 8) -> PiecewisePolyPath:
    """Circular arc of ``radius`` centred at the origin, from angle ``start_deg``,
    counter-clockwise through ``sweep_deg``; ``per_quarter`` spans per 90 degrees
    (8: radial error about 4e-5 R, largest near the not-a-knot ends)."""
    sweep = np.radians(sweep_deg)
    n = _spans(sweep, per_quarter)
    th = np.radians(start_deg) + np.linspace(0.0, sweep, n + 1)
    return bspline_through(np.column_stack([radius * np.cos(th), radius * np.sin(th)]))


def helix(radius: float, pitch: float, turns: float, per_quarter: int = 8) -> PiecewisePolyPath:
    """Helix about Z: (R cos th, R sin th, pitch th / 2 pi), th from 0 to 2 pi turns."""
    sweep = 2 * np.pi * turns
    n = _spans(sweep, per_quarter)
    th = np.linspace(0.0, sweep, n + 1)
    return bspline_through(np.column_stack([radius * np.cos(th), radius * np.sin(th), pitch * th / (2 * np.pi)]))


def ellipse(a: float, b: float, start_deg: float = 90.0, sweep_deg: float = 360.0, per_quarter: int = 10):
    """Ellipse (a cos th, b sin th) from ``start_deg``: from the end of the minor axis
    a full turn passes both curvature peaks (kappa = a / b^2 at (+-a, 0))."""
    sweep = np.radians(sweep_deg)
    n = _spans(sweep, per_quarter)
    th = np.radians(start_deg) + np.linspace(0.0, sweep, n + 1)
    return bspline_through(np.column_stack([a * np.cos(th), b * np.sin(th)]))


def wave(length: float, amplitude: float, periods: int, spans_per_period: int = 12) -> PiecewisePolyPath:
    """y = amplitude sin(2 pi periods x / length), 0 <= x <= length: a curvature
    peak at every crest and an inflection between crests."""
    n = periods * spans_per_period
    x = np.linspace(0.0, length, n + 1)
    return bspline_through(np.column_stack([x, amplitude * np.sin(2 * np.pi * periods * x / length)]))


def s_two_arcs(radius: float, per_quarter: int = 8) -> PiecewisePolyPath:
    """Two quarter circles of opposite turn joined tangentially (an S with an
    inflection at the join; the interpolating spline smooths the curvature jump)."""
    n = _spans(np.pi / 2, per_quarter)
    th = np.linspace(0.0, np.pi / 2, n + 1)
    # first quarter: centre (0, R), from (0, 0) heading +x, turning left (CCW) to (R, R)
    p1 = np.column_stack([radius * np.sin(th), radius - radius * np.cos(th)])
    # second quarter: centre (2R, R), from (R, R) heading +y, turning right (CW) to (2R, 2R)
    p2 = np.column_stack([2 * radius - radius * np.cos(th), radius + radius * np.sin(th)])
    return bspline_through(np.vstack([p1, p2[1:]]))


def smoothstep_s(width: float, height: float) -> PiecewisePolyPath:
    """Exact cubic S: (w u, h (3 u^2 - 2 u^3)); inflection at u = 1/2."""
    return PiecewisePolyPath.polynomial([[0.0, 0.0], [width, 0.0], [0.0, 3 * height], [0.0, -2 * height]])


def paper_example() -> PiecewisePolyPath:
    """The paper's r(u) = (u, u^2) (section 4; LinuxCNC G5.1 X1 Y1 I0.5 J0 from 0,0)."""
    return PiecewisePolyPath.polynomial([[0, 0], [1, 0], [0, 1]])


def line(dx: float, dy: float = 0.0, dz: float = 0.0) -> PiecewisePolyPath:
    """Straight line from the origin to (dx, dy, dz), u proportional to length."""
    return PiecewisePolyPath.polynomial([[0.0, 0.0, 0.0], [dx, dy, dz]])


# -- the set ---------------------------------------------------------------------------
def curve_set() -> list[Curve]:
    """The curves of the reference table (docs/results/reference-optimum.md), in order."""
    cs = [
        Curve("paper (u, u^2)", paper_example(), "the paper's example, Jx = Jy = 1", units="1"),
        Curve("line 50 mm diagonal", line(40.0, 30.0), "straight line, both axes"),
    ]
    for r in (2.0, 10.0, 50.0):
        for sweep, label in ((90, "quarter"), (180, "half"), (360, "full")):
            cs.append(Curve(f"circle R{r:g} {label}", arc(r, sweep), f"arc R = {r:g} mm, {sweep} deg CCW from (R, 0)"))
    cs += [
        Curve("arc R10 sweep 45 (from 30)", arc(10.0, 45.0, start_deg=30.0), "arc R10, 45 deg from 30 deg"),
        Curve("arc R10 sweep 270 (from 45)", arc(10.0, 270.0, start_deg=45.0), "arc R10, 270 deg from 45 deg"),
        Curve("helix R10 pitch 5, 2 turns", helix(10.0, 5.0, 2.0), "3D helix, 2 turns, pitch 5 mm"),
        Curve(
            "ellipse 20x5 full",
            ellipse(20.0, 5.0),
            "full ellipse from (0, 5): two curvature peaks (kappa 0.8 /mm) mid-path",
        ),
        Curve(
            "wave 60x5, 3 periods",
            wave(60.0, 5.0, 3),
            "sine wave: six curvature peaks, five inflections; feed 180/60/180 mm/s in thirds",
            feed_blocks=((0.0, 1 / 3, 2 / 3, 1.0), (MACHINE_FEED, 60.0, MACHINE_FEED)),
        ),
        Curve("S cubic 30x10", smoothstep_s(30.0, 10.0), "exact cubic S, inflection at u = 1/2"),
        Curve(
            "S two arcs R10",
            s_two_arcs(10.0),
            "two opposite quarter circles R10; feed 180 then 80 mm/s from the join",
            feed_blocks=((0.0, 0.5, 1.0), (MACHINE_FEED, 80.0)),
        ),
    ]
    return cs


def limits_for(curve: Curve, full: bool) -> tuple[AxisLimits, PathConstraints | None]:
    """Jerk-only limits (``full=False``) or jerk with V, A and F (``full=True``)."""
    if curve.units == "1":
        jerk, acc, vel, feed = PAPER_JERK, PAPER_ACCEL, PAPER_VEL, PAPER_FEED
    else:
        jerk, acc, vel, feed = MACHINE_JERK, MACHINE_ACCEL, MACHINE_VEL, MACHINE_FEED
    if not full:
        return AxisLimits(jerk=jerk), None
    lim = AxisLimits(jerk=jerk, acceleration=acc, velocity=vel)
    if curve.feed_blocks is not None:
        breaks, feeds = curve.feed_blocks
    else:
        breaks, feeds = (0.0, 1.0), (feed,)
    return lim, PathConstraints(feed_breaks=np.array(breaks), feed=np.array(feeds))


def cases() -> list[Case]:
    """Every curve with both limit sets: ``J`` then ``J+V+A+F``."""
    out = []
    for c in curve_set():
        for full, name in ((False, "J"), (True, "J+V+A+F")):
            lim, con = limits_for(c, full)
            out.append(Case(c, name, lim, con))
    return out


#: (curve name, limits name) -> (T_reference, its error estimate) in s: docs/results/reference-optimum.md
#: "Reference optimum" table, measured by ``python3 benchmarks/reference_optimum.py``
#: on 2026-12-13 (direct transcription, independent of both engines)
REFERENCE = {
    ("paper (u, u^2)", "J"): (3.6808807, 1.7e-06),
    ("paper (u, u^2)", "J+V+A+F"): (5.0255552, 5.7e-06),
    ("line 50 mm diagonal", "J"): (0.5039684, 2.9e-08),
    ("line 50 mm diagonal", "J+V+A+F"): (0.5217777, 1.5e-07),
    ("circle R2 quarter", "J"): (0.2381217, 5.2e-07),
    ("circle R2 half", "J"): (0.3476237, 1.0e-06),
    ("circle R2 full", "J"): (0.5359269, 9.8e-06),
    ("circle R10 quarter", "J"): (0.4071823, 8.9e-07),
    ("circle R10 full", "J"): (0.9164221, 1.7e-05),
    ("circle R10 full", "J+V+A+F"): (0.9325602, 7.3e-06),
    ("circle R50 quarter", "J"): (0.6962720, 1.5e-06),
    ("circle R50 full", "J"): (1.5670597, 2.9e-05),
    ("circle R50 full", "J+V+A+F"): (2.1201200, 5.7e-05),
    ("arc R10 sweep 45 (from 30)", "J"): (0.3011819, 1.5e-08),
    ("arc R10 sweep 270 (from 45)", "J"): (0.7352094, 2.2e-05),
    ("helix R10 pitch 5, 2 turns", "J"): (1.5549619, 4.1e-05),
    ("helix R10 pitch 5, 2 turns", "J+V+A+F"): (1.6070909, 6.9e-05),
    ("ellipse 20x5 full", "J"): (1.0580383, 2.1e-05),
    ("wave 60x5, 3 periods", "J"): (1.7050802, 9.7e-05),
    ("wave 60x5, 3 periods", "J+V+A+F"): (1.7931649, 2.0e-04),
    ("S cubic 30x10", "J"): (0.4800277, 3.0e-06),
    ("S two arcs R10", "J"): (0.6552764, 1.1e-05),
}
