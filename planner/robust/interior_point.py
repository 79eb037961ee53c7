"""Barrier interior point on b = v^2 with conservative jerk rows.

Minimise the time proxy T(x) (:mod:`.rows`) over the B-spline unknowns x
(:mod:`.profile`) subject to the rows of :mod:`.rows`.  The jerk row
|sqrt(b) L.x| <= J reads +-L.x <= J b^(-1/2); b^(-1/2) is convex, so its tangent at
the current iterate c = b(x_k),

    +-L.x + (J / 2) c^(-3/2) b <= (3 J / 2) c^(-1/2),

lies below it: the linear row is conservative and exact at b = c (fast-planner.md).
Each Newton step minimises the log-barrier function

    phi_mu(x) = T(x) - mu sum_r log(slack_r(x))

with every jerk row linearised at x_k.  Since the linearised slack is at most the
true slack, with equality at x_k, the linearised barrier majorises the true one and
touches it at x_k: a step that decreases it decreases the true phi_mu, and every
iterate is strictly feasible for the true rows.  Rows touch three consecutive
unknowns, so the Hessian is pentadiagonal and each step is O(N)
(:func:`.kernels.solve_penta`).

Path following: mu starts at MU_START T / m (m rows) and is divided by MU_FACTOR each
time the Newton decrement lambda^2 / mu falls below CENTRED, the iterate first moved
to the next centre extrapolated from the last two (:func:`_predicted`); it stops once
mu m <= GAP T (the barrier's bound on the distance to the optimum of the rows,
relative) and the iterate is centred.  Measured on benchmarks/bench_robust.py's
2,000-span case: the time proxy is within 5e-5 of the optimum of the rows at
mu m = 1e-4 T, 3e-6 at 1e-5 T.  The step length: the largest step keeping
every slack positive, shortened by STEP_BACK, then the minimum of the convex
line function phi(alpha) by safeguarded Newton on phi'(alpha).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .rows import Rows

#: initial barrier weight, times T / m
MU_START = 0.1
#: factor of each barrier reduction
MU_FACTOR = 5.0
#: a centred iterate: Newton decrement lambda^2 / mu below this.  Loose on purpose:
#: the linearised jerk rows change every step, so the Newton steps converge only
#: linearly near a centre; measured on benchmarks/bench_robust.py's 2,000-span case
#: (Newton steps from the cold start / from a restart; final proxy within 3e-6):
#: CENTRED 0.5, MU_FACTOR 10: 61 / 24; 50, 5: 36 / 12; 200, 5: 32 / 11; 1000, 5: 31 / 11
CENTRED = 200.0
#: initial barrier weight of a restart from an earlier solution (times T / m)
RESTART_MU = 1e-3
#: stop when the barrier's gap bound mu m is below this fraction of T
GAP = 1e-4
#: fraction of the largest feasible step taken at most
STEP_BACK = 0.99
#: Newton steps at most
MAX_STEPS = 300


@dataclass(frozen=True)
class IPResult:
    """The solver's answer: unknowns x (strictly feasible), its time proxy, the
    Newton steps taken, the final barrier weight, whether the gap target was met."""

    x: np.ndarray
    T_proxy: float
    steps: int
    mu: float
    converged: bool


def n_rows(rows: Rows) -> int:
    """Rows of the barrier (each sign of a jerk or acceleration row counts)."""
    return int(2 * np.isfinite(rows.Jl).sum() + 2 * np.isfinite(rows.Al).sum() + np.isfinite(rows.U).sum()
               + np.isfinite(rows.Ut).sum())


class _LineCache:
    """Per-step arrays of :func:`.kernels.line_rows`, allocated once per solve."""

    def __init__(self, rows: Rows, m: int):
        P = rows.base.size
        self.s0 = np.empty(m)
        self.de = np.empty(m)
        self.c = np.empty(P)
        self.dc = np.empty(P)
        self.wr = np.empty(m)


def _step_length(x, dx, rows, mu, cache) -> float:
    """alpha in (0, 1]: the minimiser of phi along dx within STEP_BACK of the
    boundary (phi' is increasing: phi is convex along a line)."""
    nr, amax = kernels.line_rows(x, dx, *rows.args, cache.s0, cache.de, cache.c, cache.dc, cache.wr)
    hi = min(1.0, STEP_BACK * amax)

    def deriv(a):
        return kernels.line_derivs(a, nr, cache.s0, cache.de, cache.wr, rows.w, cache.c, cache.dc, mu)

    d1, d2 = deriv(hi)
    if d1 <= 0.0:
        return hi
    lo, a = 0.0, hi
    for _ in range(30):
        # Newton on phi' from the side where phi' > 0, bisection as the safeguard
        nxt = a - d1 / d2 if d2 > 0 else 0.5 * (lo + hi)
        if d1 > 0:
            hi = a
        else:
            lo = a
        a = nxt if lo < nxt < hi else 0.5 * (lo + hi)
        d1, d2 = deriv(a)
        if abs(d1) * a <= 1e-3 * mu or hi - lo <= 1e-6 * hi:
            break
    return a if d1 <= 0 or lo == 0.0 else lo


def _predicted(x, centre_before, rows, cache):
    """The next centre extrapolated from the last two, x(mu / f) - x(mu) ~
    (x(mu) - x(f mu)) / f (the central path is about linear in mu near the optimum),
    cut back to STEP_BACK of the boundary of the rows linearised at x."""
    d = (x - centre_before) / MU_FACTOR
    _, amax = kernels.line_rows(x, d, *rows.args, cache.s0, cache.de, cache.c, cache.dc, cache.wr)
    return x + min(1.0, STEP_BACK * amax) * d


def solve(rows: Rows, x0: np.ndarray, gap: float = GAP, max_steps: int = MAX_STEPS,
          mu_start: float = MU_START) -> IPResult:
    """Path-following barrier method from the strictly feasible ``x0``."""
    x = np.array(x0, dtype=float)
    n = x.size
    g = np.empty(n); H0 = np.empty(n); H1 = np.empty(n); H2 = np.empty(n); dx = np.empty(n)
    m = max(n_rows(rows), 1)
    args = rows.args
    T = kernels.assemble(x, *args, 1.0, g, H0, H1, H2)
    if not np.isfinite(T):
        raise ValueError("interior point: the start is not strictly feasible")
    mu = mu_start * T / m
    cache = _LineCache(rows, m)
    centre = None
    steps = 0
    while steps < max_steps:
        T = kernels.assemble(x, *args, mu, g, H0, H1, H2)
        kernels.solve_penta(H0, H1, H2, -g, dx)
        if -float(g @ dx) / mu < CENTRED:
            if mu * m <= gap * T:
                return IPResult(x, T, steps, mu, True)
            before, centre = centre, x.copy()
            if before is not None:
                x = _predicted(x, before, rows, cache)
            mu /= MU_FACTOR
            continue
        x = x + _step_length(x, dx, rows, mu, cache) * dx
        steps += 1
    T = kernels.assemble(x, *args, mu, g, H0, H1, H2)
    return IPResult(x, T, steps, mu, False)
