"""The Plan: one timed motion along one path, shared by every planning engine.

A plan is the path r(u) together with a timing law u(t), 0 <= t <= T, u(0) = 0,
u(T) = 1.  Engines differ only in how they represent the timing law:

* the exact greedy engine (``jerkpost.planner.exact.greedy``): closed-form arcs, on each of which one
  control axis moves as a cubic in time (paper eqs. 19-27);
* the robust engine (``jerkpost.planner.robust.engine``): a smooth b(u) = v^2.

Both implement :class:`TimingLaw`; :class:`Plan` turns the parametric state
(u, v, a, s) = (u, du/dt, d2u/dt2, d3u/dt3) into axis positions and derivatives with
the chain rule written once, in :func:`axis_kinematics`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from .path import PiecewisePolyPath
from .tolerances import EDGE_SAMPLE_RTOL


class ParamState(NamedTuple):
    """Parametric state at given times: u, v = du/dt, a = d2u/dt2, s = d3u/dt3."""

    u: np.ndarray
    v: np.ndarray
    a: np.ndarray
    s: np.ndarray


class AxisState(NamedTuple):
    """Axis position, velocity, acceleration and jerk, each of shape t.shape + (3,)."""

    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


@runtime_checkable
class TimingLaw(Protocol):
    """u(t) on [0, duration].  Vectorised over arrays of t; exact to rounding."""

    @property
    def duration(self) -> float: ...

    def state(self, t: np.ndarray) -> ParamState: ...

    def time_at(self, u: np.ndarray) -> np.ndarray:
        """Inverse: the time at which the plan is at parameter u (paper section 5,
        k dt = integral_0^{u_k} du / v)."""
        ...


def axis_kinematics(path: PiecewisePolyPath, st: ParamState) -> AxisState:
    """Axis derivatives from the parametric state by the chain rule.

    velocity      r' v
    acceleration  r'' v^2 + r' a
    jerk          r''' v^3 + 3 r'' v a + r' s          (paper eq. 5)
    """
    r0, r1, r2, r3 = path.jet(st.u, 3)
    v, a, s = (x[..., None] for x in (st.v, st.a, st.s))
    return AxisState(
        position=r0,
        velocity=r1 * v,
        acceleration=r2 * v**2 + r1 * a,
        jerk=r3 * v**3 + 3.0 * r2 * v * a + r1 * s,
    )


@dataclass(frozen=True)
class PlanPiece:
    """One piece of a plan, as plain data for reports and golden files.

    For the exact engine a piece is one bang-bang arc: ``axis`` (0, 1, 2 for X, Y, Z)
    holds j_axis = sign * J_axis over [t0, t1].  For the robust engine a piece is a
    stretch of the grid; ``axis`` and ``sign`` name the active constraint at its
    middle where one is active (-1 and 0 otherwise), and ``limit`` says which kind
    ("jerk", "acceleration", "velocity", "feed", "chord", or "" when none is).
    """

    t0: float
    t1: float
    u0: float
    u1: float
    axis: int = -1
    sign: int = 0
    limit: str = "jerk"


@dataclass(frozen=True)
class Plan:
    """A timed motion along ``path``: plain, immutable data.

    ``engine`` is "exact" or "robust"; ``pieces`` lists the arcs (or grid stretches)
    in time order; ``notes`` carries anything the engine wants the report to say;
    ``lower_bound`` is a certified lower bound on the time of any plan of the same
    segment under the same limits (:mod:`jerkpost.planner.robust.lower_bound`), or
    None when it was not computed.
    """

    path: PiecewisePolyPath
    timing: TimingLaw
    engine: str
    pieces: tuple[PlanPiece, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)
    lower_bound: float | None = None

    @property
    def duration(self) -> float:
        return float(self.timing.duration)

    @property
    def gap(self) -> float | None:
        """T / T_lower (>= 1), None without a lower bound."""
        if not self.lower_bound:
            return None
        return self.duration / self.lower_bound

    def state(self, t) -> ParamState:
        """(u, v, a, s) at times t (clipped to [0, T])."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        return self.timing.state(t)

    def kinematics(self, t) -> AxisState:
        """Axis position, velocity, acceleration and jerk at times t."""
        return axis_kinematics(self.path, self.state(t))

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        """The nu-th time derivative of the axis positions (nu = 0..3) at times t."""
        if nu == 0:
            return self.path(self.state(t).u)
        return self.kinematics(t)[nu]

    def time_at(self, u) -> np.ndarray:
        return self.timing.time_at(np.clip(np.asarray(u, dtype=float), 0.0, 1.0))

    def sample_times(self, n: int) -> np.ndarray:
        """Times for a dense check: n uniform samples over [0, T] plus both sides of every
        piece boundary (EDGE_SAMPLE_RTOL T from it), where a quantity may jump or peak."""
        T = self.duration
        t = np.linspace(0.0, T, n)
        if self.pieces:
            edges = np.array([p.t0 for p in self.pieces] + [T])
            eps = EDGE_SAMPLE_RTOL * T
            t = np.union1d(t, np.clip(np.concatenate([edges - eps, edges + eps]), 0.0, T))
        return t


@dataclass(frozen=True)
class NoPlan:
    """An engine's answer when it cannot plan a path: never an exception, never a
    plan that breaks a limit.  ``u`` is where it got stuck, when known."""

    engine: str
    reason: str
    u: float | None = None

    def __bool__(self) -> bool:  # `if outcome:` reads as "a plan came back"
        return False
