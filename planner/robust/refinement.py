"""Where a grid costs time, and the grid refined there (a posteriori, from a plan).

A time-optimal motion is bang-bang: at almost every instant some limit is active
(the jerk of some axis at +-J, or an acceleration, velocity, feed or chord limit).
On a grid, b'' is constant per interval, so inside an interval the active quantity
cannot follow the optimum: it touches its limit at one row and falls below it
between (jerk on a jerk-bound arc, a switch of the jerk's sign inside an interval,
a box whose bound varies faster than a quadratic).  Where it falls below, b could be
higher on a finer grid.

The *utilisation* of a point is the largest ratio |quantity| / limit there, raised
to 1/p for each kind (jerk ~ b^1.5, acceleration ~ b, velocity, feed ~ b^0.5, chord
~ b): the factor by which b would have to grow for a limit to become active; at
most 1.  The loss estimate of interval i is

    e_i = (dt_i / 2) (max_p util_p - mean_p util_p)        over UTIL_POINTS points

(raising b by the relative amount delta shortens the time by delta / 2; the largest
utilisation of the interval, not 1, is the reference, so a stretch where no limit is
active anywhere, e.g. a singular arc, costs nothing).  sum_i e_i / T estimates the
relative time the grid loses.  Measured on the reference rows (benchmarks/curves.py,
uniform grids 1/250 .. 1/2000 in u): the estimate is 0.6 to 1.7 times the loss
against the direct-transcription optimum; refined to EPS = 1e-3 from a grid of
1/64 every row but one ends within 1e-3 of the optimum (the 270 degree arc 1.6e-3,
which loses most in its start piece), with 400 to 3,200 intervals where the uniform
1/2000 grid used 2,000 to 2,300 and lost up to 1.5e-3.

:func:`refined_grid` splits each interval into k_i = ceil(e_i / e_target) parts
(at most MAX_PARTS), e_target = EPS T / N: since e_i ~ dt_i x (the spread of the
utilisation) ~ h_i^2, k parts cut an interval's loss about k times.  When that
exceeds the grid's budget, the parts go where each gains most
(:func:`_within_budget`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .dense_check import reciprocals
from .grid import even_points

#: the relative loss estimate at which the grid is fine enough
EPS = 1e-3
#: points per interval at which the utilisation is taken (the rows' RHO)
UTIL_POINTS = 5
#: an interval is split into at most this many parts per round
MAX_PARTS = 8
#: ... and into at most this many where the budget binds (:func:`_within_budget`:
#: the parts go where each gains most, and a lossy interval can take more than
#: MAX_PARTS of them).  Measured (2026-12-22, `benchmarks/bench_segments.py
#: blur_torus.ngc --split 2000`, with the engine's BUDGET_FLOOR 2000, against 8 and a
#: floor of 3000 before): its 95 small curved segments, every one at the budget, the
#: solver's work (unknowns x Newton steps) 10.09M -> 6.91M, the sum of their T
#: 49.95810 -> 49.94856 s (8 at 2000: 49.99352 s; 16: 49.96283 s; 64: 49.94531 s); its
#: two rasters, at their budget of 2x the first grid, T 65.22459 -> 64.76353 s;
#: scorpion's segments T +4.5e-5 at J 5e4, A 3000, V 200; Pasta's T +1e-6; the
#: reference rows as before (worst 1.00166); the 100,000-block program, flowsnake and
#: bench_robust's cases (their budget is not reached) unchanged.  With the floor kept at
#: 3000, 32 parts lengthen no corpus program (six under linuxcnc_scurve: equal or
#: shorter; the micro fixture +1.3e-6).  MAX_PARTS 16 in every round instead: the
#: 100,000-block program's work +22 %
BUDGET_MAX_PARTS = 32
#: a round expected to gain less than this share of T is not done (a round near the
#: budget can add a few dozen intervals: on blur_torus's segments 2,972 -> 3,000
#: intervals, predicted 9e-5, gained 3e-5 of T for 18 Newton steps)
MIN_GAIN = EPS / 2
#: how each kind's ratio scales with b (jerk, acceleration, velocity, feed, chord)
POWER = np.array([1.5, 1.0, 0.5, 0.5, 1.0])


@dataclass(frozen=True)
class Refinement:
    """A refined grid and the relative time its refinement is expected to gain."""

    grid: np.ndarray
    predicted: float


def interval_losses(path, timing, limits, constraints) -> np.ndarray:
    """e_i of the module docstring for every interval of ``timing`` (0 on the start
    and end pieces, whose shape is fixed)."""
    u = timing.u
    mid = 0.5 * (u[:-1] + u[1:])
    eps = np.inf if constraints.chord_error is None else float(constraints.chord_error)
    Ts = 0.0 if constraints.period is None else float(constraints.period)
    h = timing.h
    out = np.empty((timing.n, 2))
    kernels.utilisation(path.coeffs, path.breaks, path.piece_index(mid).astype(np.int64), u, timing.b, timing.d,
                        timing._k, timing.b[1] / h[0] ** (4.0 / 3.0), timing.b[-2] / h[-1] ** (4.0 / 3.0),
                        timing._sigma0, timing._sigma1, *reciprocals(limits, constraints.feed_at(mid)),
                        eps, Ts, UTIL_POINTS, POWER, out)
    e = 0.5 * timing.durations * (out[:, 0] - out[:, 1])
    e[0] = e[-1] = 0.0
    return np.where(np.isfinite(e), e, 0.0)


def refined_grid(grid: np.ndarray, losses: np.ndarray, duration: float, budget: int,
                 eps: float = EPS) -> Refinement | None:
    """``grid`` with its lossy intervals split (module docstring), at most ``budget``
    intervals in all; None when the estimate is within ``eps`` of the duration, the
    budget is spent or the round would gain less than MIN_GAIN of it."""
    N = grid.size - 1
    total = float(np.sum(losses))
    if not total > eps * duration or N >= budget:
        return None
    parts = np.clip(np.ceil(losses / (eps * duration / N)), 1, MAX_PARTS).astype(np.int64)
    if parts.sum() - N > budget - N:
        parts = _within_budget(losses, budget - N)
    parts[0] = parts[-1] = 1
    if parts.sum() == N:
        return None
    gained = float(np.sum(losses * (1.0 - 1.0 / parts)))
    if gained < MIN_GAIN * duration:
        return None
    new = np.unique(np.concatenate([grid, even_points(grid[:-1], grid[1:], parts)]))
    return Refinement(new, gained / duration)


def _within_budget(losses: np.ndarray, room: int) -> np.ndarray:
    """Parts per interval that add at most ``room`` intervals for the largest
    estimated gain: the k-th part of interval i gains about e_i / (k (k - 1))
    (e_i / k against e_i / (k - 1)), so every interval gets the parts whose gain is
    above one threshold lam, k_i = floor((1 + sqrt(1 + 4 e_i / lam)) / 2), with lam
    the least for which they fit (bisection on log lam); at most BUDGET_MAX_PARTS each."""
    def parts_at(lam):
        k = np.floor(0.5 * (1.0 + np.sqrt(1.0 + 4.0 * losses / lam)))
        return np.clip(k, 1, BUDGET_MAX_PARTS).astype(np.int64)

    top = float(np.max(losses))
    lo, hi = top * 1e-12, top  # at hi nothing is split beyond 1 part
    for _ in range(60):
        mid = np.sqrt(lo * hi)
        if np.sum(parts_at(mid) - 1) > room:
            lo = mid
        else:
            hi = mid
    return parts_at(hi)
