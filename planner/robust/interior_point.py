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
time the Newton decrement lambda^2 / mu falls below CENTRED; it stops once
mu m <= GAP T (the barrier's bound on the distance to the optimum of the rows,
relative) and the iterate is centred.  The step length: the largest step keeping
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
MU_FACTOR = 10.0
#: a centred iterate: Newton decrement lambda^2 / mu below this
CENTRED = 0.5
#: stop when the barrier's gap bound mu m is below this fraction of T
GAP = 1e-6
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
    return int(2 * np.isfinite(rows.Jl).sum() + 2 * np.isfinite(rows.Al).sum() + np.isfinite(rows.U).sum())


def _step_length(x, dx, rows, mu) -> float:
    """alpha in (0, 1]: the minimiser of phi along dx within STEP_BACK of the
    boundary (phi' is increasing: phi is convex along a line)."""
    args = rows.args
    _, _, amax = kernels.line_terms(x, dx, 0.0, *args, mu)
    hi = min(1.0, STEP_BACK * amax)
    d1, d2, _ = kernels.line_terms(x, dx, hi, *args, mu)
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
        d1, d2, _ = kernels.line_terms(x, dx, a, *args, mu)
        if abs(d1) * a <= 1e-3 * mu or hi - lo <= 1e-6 * hi:
            break
    return a if d1 <= 0 or lo == 0.0 else lo


def solve(rows: Rows, x0: np.ndarray, gap: float = GAP, max_steps: int = MAX_STEPS) -> IPResult:
    """Path-following barrier method from the strictly feasible ``x0``."""
    x = np.array(x0, dtype=float)
    n = x.size
    g = np.empty(n); H0 = np.empty(n); H1 = np.empty(n); H2 = np.empty(n); dx = np.empty(n)
    m = max(n_rows(rows), 1)
    args = rows.args
    T = kernels.assemble(x, *args, 1.0, g, H0, H1, H2)
    if not np.isfinite(T):
        raise ValueError("interior point: the start is not strictly feasible")
    mu = MU_START * T / m
    steps = 0
    while steps < max_steps:
        T = kernels.assemble(x, *args, mu, g, H0, H1, H2)
        kernels.solve_penta(H0, H1, H2, -g, dx)
        lam2 = -float(g @ dx) / mu
        centred = lam2 < CENTRED
        if centred and mu * m <= gap * T:
            return IPResult(x, T, steps, mu, True)
        a = _step_length(x, dx, rows, mu)
        x = x + a * dx
        steps += 1
        if centred:
            mu /= MU_FACTOR
    T = kernels.assemble(x, *args, mu, g, H0, H1, H2)
    return IPResult(x, T, steps, mu, False)
