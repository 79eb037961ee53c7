"""b(u) = v^2 as a quadratic B-spline on the grid: the unknowns of the planner.

Grid 0 = u_0 < ... < u_N = 1.  Interval 0 is the start piece, interval N - 1 the end
piece (b = K u^(4/3): :mod:`.phase_timing`); on [u_1, u_{N-1}] b is a C1 quadratic
B-spline with a knot at every node and coefficients e_0 .. e_{N-1} (clamped at u_1
and u_{N-1}).  The coefficient e_q sits at its Greville point (u_1, the midpoints of
the interior intervals, u_{N-1}), and at each node the spline touches the leg of its
control polygon (a property of quadratic B-splines), so with g_j the width of
interior interval j (g_0 = g_{N-1} = 0):

    b_j = (g_j e_{j-1} + g_{j-1} e_j) / (g_{j-1} + g_j)       (node value)
    d_j = b'(u_j) = 2 (e_j - e_{j-1}) / (g_{j-1} + g_j)        (node slope)

which are exactly the nodes (b_j, d_j) of :class:`.phase_timing.PhaseTiming` (C1 by
construction, b_{j+1} = b_j + h (d_j + d_{j+1}) / 2 on every interior interval).  On
interior interval j, b depends on e_{j-1}, e_j, e_{j+1} only: every row of the
planner touches three consecutive unknowns, so its Newton systems are pentadiagonal.

The start piece needs d_1 = 4 b_1 / (3 h_0): e_0 = gamma_s e_1 with
gamma_s = 1 / (1 + 2 g_1 / (3 h_0)); likewise e_{N-1} = gamma_e e_{N-2}.  The free
unknowns are x = (e_1, ..., e_{N-2}), x_i = e_{i+1}; a coefficient of e_0 (e_{N-1})
is folded into e_1 (e_{N-2}).  All e > 0 gives b > 0 on (0, 1) (convex hull).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PointBasis:
    """Linear maps from the three slots x[base], x[base+1], x[base+2] to b, b', b''
    at points (interval j, position rho in [0, 1]); folded, so a slot outside
    0..n-1 has coefficient 0."""

    base: np.ndarray  # (P,) int
    B: np.ndarray     # (P, 3)
    D: np.ndarray     # (P, 3)
    C: np.ndarray     # (P, 3)


class BProfile:
    """The B-spline form of b on ``grid`` (N + 1 nodes, N >= 4 intervals)."""

    def __init__(self, grid: np.ndarray):
        grid = np.asarray(grid, dtype=float)
        self.grid = grid
        self.h = np.diff(grid)
        N = self.h.size
        if N < 4:
            raise ValueError("BProfile needs at least 4 intervals")
        self.N = N
        g = self.h.copy()
        g[0] = g[-1] = 0.0
        self.g = g
        self.gamma_s = 1.0 / (1.0 + 2.0 * g[1] / (3.0 * self.h[0]))
        self.gamma_e = 1.0 / (1.0 + 2.0 * g[N - 2] / (3.0 * self.h[N - 1]))
        self.n = N - 2

    # -- coefficients <-> nodes ---------------------------------------------------
    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """e_0 .. e_{N-1} from the free unknowns x."""
        e = np.empty(self.N)
        e[1:-1] = x
        e[0] = self.gamma_s * x[0]
        e[-1] = self.gamma_e * x[-1]
        return e

    def nodes(self, x: np.ndarray):
        """(b, d) at the N + 1 nodes (b_0 = b_N = d_0 = d_N = 0)."""
        e = self.coefficients(x)
        g = self.g
        gl, gr = g[:-1], g[1:]  # g_{j-1}, g_j for j = 1..N-1
        b = np.zeros(self.N + 1)
        d = np.zeros(self.N + 1)
        b[1:-1] = (gr * e[:-1] + gl * e[1:]) / (gl + gr)
        d[1:-1] = 2.0 * (e[1:] - e[:-1]) / (gl + gr)
        return b, d

    def from_nodes(self, b_node: np.ndarray) -> np.ndarray:
        """Unknowns x whose control polygon interpolates ``b_node`` at the Greville
        points (the interval midpoints): a smoothed copy, for a warm start."""
        mid = 0.5 * (b_node[1:-2] + b_node[2:-1])  # midpoints of intervals 1..N-2
        return mid.copy()

    # -- point bases ----------------------------------------------------------------
    def basis(self, j: np.ndarray, rho: np.ndarray) -> PointBasis:
        """Bases at points of interior intervals j (1 <= j <= N - 2), rho in [0, 1]."""
        j = np.asarray(j, dtype=np.int64)
        rho = np.asarray(rho, dtype=float)
        g = self.g
        gm, g0, gp = g[j - 1], g[j], g[j + 1]
        s0 = gm + g0
        s1 = g0 + gp
        P = j.size
        bj = np.stack([g0 / s0, gm / s0, np.zeros(P)], axis=1)
        dj = np.stack([-2.0 / s0, 2.0 / s0, np.zeros(P)], axis=1)
        dk = np.stack([np.zeros(P), -2.0 / s1, 2.0 / s1], axis=1)
        w = (rho * g0)[:, None]
        C = (dk - dj) / g0[:, None]
        D = dj + C * w
        B = bj + dj * w + 0.5 * C * w * w
        base = j - 2  # slot 0 is e_{j-1} = x[j - 2]
        for M in (B, D, C):
            first = j == 1       # slot 0 is e_0 = gamma_s x[0] (slot 1)
            M[first, 1] += self.gamma_s * M[first, 0]
            M[first, 0] = 0.0
            last = j == self.N - 2  # slot 2 is e_{N-1} = gamma_e x[n-1] (slot 1)
            M[last, 1] += self.gamma_e * M[last, 2]
            M[last, 2] = 0.0
        return PointBasis(base, B, D, C)
