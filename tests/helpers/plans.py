"""Test helpers for plans: curves the engines are tried on, and the dense check of a
returned plan against every limit."""

from dataclasses import dataclass, replace

import numpy as np
from scipy.interpolate import make_interp_spline

from jerkpost.planner import AxisLimits, PathConstraints, PiecewisePolyPath
from jerkpost.planner.plan import ParamState
from jerkpost.planner.tolerances import LIMIT_RTOL

T_PAPER = 3.6808806  # the paper's example, exact optimum (docs/design/exact-engine.md)


def spline_path(points, k=3):
    """Interpolating cubic B-spline through ``points`` with chord-length parameter."""
    p = np.asarray(points, dtype=float)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    sp = make_interp_spline(chord / chord[-1], p, k=k)
    return PiecewisePolyPath.from_bspline(sp.t, sp.c, k)


def circle_path(R, turns, n=None):
    n = n or int(120 * turns)
    th = np.linspace(0.0, 2 * np.pi * turns, n + 1)
    return spline_path(np.stack([R * np.cos(th), R * np.sin(th)], axis=1))


def assert_holds(plan, limits, constraints=PathConstraints(), n=40_001):
    """Every limit on every axis, the feed and the chord error, densely in time."""
    t = np.linspace(0.0, plan.duration, n)
    # add the node times so that nothing between samples hides a jump
    if hasattr(plan.timing, "t"):
        t = np.unique(np.concatenate([t, plan.timing.t]))
    k = plan.kinematics(t)
    stt = plan.state(t)
    assert np.all(np.isfinite(k.jerk))
    for name, q, lim in (("jerk", k.jerk, limits.jerk), ("acceleration", k.acceleration, limits.acceleration),
                         ("velocity", k.velocity, limits.velocity)):
        worst = np.max(np.abs(q) / lim, axis=0)
        assert np.all(worst <= 1 + LIMIT_RTOL), (name, worst)
    speed = np.linalg.norm(k.velocity, axis=1)
    if constraints.feed is not None:
        # at a boundary the lower of the two feeds applies
        cap = np.minimum(constraints.feed_at(stt.u, "left"), constraints.feed_at(stt.u, "right"))
        assert np.all(speed <= cap * (1 + LIMIT_RTOL)), np.max(speed / cap)
    if constraints.chord_error is not None:
        r1, r2 = plan.path(stt.u, 1), plan.path(stt.u, 2)
        kappa = np.linalg.norm(np.cross(r1, r2), axis=1) / np.linalg.norm(r1, axis=1) ** 3
        chord = speed**2 * constraints.period**2 * kappa / 8
        assert np.all(chord <= constraints.chord_error * (1 + LIMIT_RTOL)), np.max(chord)
    # rest to rest, u monotone from 0 to 1
    assert stt.u[0] == 0.0 and stt.u[-1] == 1.0
    assert stt.v[0] == 0.0 and abs(stt.v[-1]) < 1e-12 and abs(stt.a[0]) < 1e-12 and abs(stt.a[-1]) < 1e-12
    assert np.all(np.diff(stt.u) >= 0)


def random_case(seed):
    """A random 3-D spline with every limit, two feeds and a chord-error bound."""
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-10, 10, size=(7, 3)), axis=0)
    path = spline_path(pts)
    lim = AxisLimits(jerk=2e4, acceleration=1e3, velocity=150.0)
    pc = PathConstraints(feed_breaks=[0, 0.5, 1], feed=[100.0, 60.0], chord_error=1e-3, period=1e-3)
    return path, lim, pc


@dataclass(frozen=True)
class JumpTiming:
    """A timing law whose u jumps by ``du`` at time ``at``: the axes step in one
    period, as the stream did before 707dc26."""

    inner: object
    at: float
    du: float

    @property
    def duration(self):
        return self.inner.duration

    def state(self, t):
        st = self.inner.state(t)
        u = np.clip(st.u + np.where(np.asarray(t) >= self.at, self.du, 0.0), 0.0, 1.0)
        return ParamState(u, st.v, st.a, st.s)

    def time_at(self, u):
        return self.inner.time_at(u)


def make_plans_jump(monkeypatch, mm: float) -> None:
    """From now on (``monkeypatch``'s scope), every planned segment jumps by ``mm``
    along its path half-way through: a corrupted plan that the self-check must refuse."""
    import jerkpost.planner.engines as engines

    real = engines.plan_segment

    def jumping(path, *args, **kwargs):
        plan = real(path, *args, **kwargs)
        return replace(plan, timing=JumpTiming(plan.timing, 0.5 * plan.duration, mm / path.length()))

    monkeypatch.setattr(engines, "plan_segment", jumping)
