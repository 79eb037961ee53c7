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
iterate is strictly feasible for the true rows.  Every coefficient is kept positive
too (x_i > 0: b > 0 on the whole path, not only at the rows' points;
:func:`.kernels._coefficient_rows`).  Rows touch three consecutive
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
    """Rows of the barrier (each sign of a jerk or acceleration row counts, and each
    coefficient row x_i > 0)."""
    return int(2 * np.isfinite(rows.Jl).sum() + 2 * np.isfinite(rows.Al).sum() + np.isfinite(rows.U).sum()
               + np.isfinite(rows.Ut).sum() + rows.profile.n)


def solve(rows: Rows, x0: np.ndarray, gap: float = GAP, max_steps: int = MAX_STEPS,
          mu_start: float = MU_START) -> IPResult:
    """Path-following barrier method from the strictly feasible ``x0``
    (:func:`.kernels.barrier_solve`: the whole loop in one compiled call)."""
    x = np.array(x0, dtype=float)
    m = max(n_rows(rows), 1)
    T0 = time_proxy(rows, x)
    if not np.isfinite(T0):
        raise ValueError("interior point: the start is not strictly feasible")
    status, T, steps, mu = kernels.barrier_solve(x, *rows.args, m, mu_start * T0 / m, gap, max_steps, CENTRED,
                                                 MU_FACTOR, STEP_BACK)
    if status == -2:
        raise ValueError("interior point: no Newton direction (the Hessian is singular in rounding)")
    if status < 0:
        raise ValueError("interior point: an iterate left the rows")
    return IPResult(x, T, int(steps), mu, status == 1)


def time_proxy(rows: Rows, x: np.ndarray) -> float:
    """T(x), inf where x is not strictly feasible."""
    n = x.size
    return kernels.assemble(x, *rows.args, 1.0, np.empty(n), np.empty(n), np.empty(n), np.empty(n))
