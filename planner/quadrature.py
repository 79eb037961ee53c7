"""Gauss-Legendre quadrature on a partition, and arc length by it.

On each interval [a, b] the n-point rule integrates polynomials of degree 2n - 1 exactly:
int_a^b f = (b - a)/2 sum_j w_j f((a + b)/2 + (b - a)/2 x_j), with (x_j, w_j) the
Legendre nodes and weights on [-1, 1] (Abramowitz and Stegun 25.4.29).  Arc length
int |r'(s)| ds has a smooth, not polynomial, integrand: callers split the parameter range
where r' is smooth (knot spans, their quarters) so that the rule converges fast.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=None)
def legendre_rule(n: int):
    """The n Legendre nodes and weights on [-1, 1] (read-only arrays)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def gauss_legendre(edges, n: int):
    """Nodes and weights of the n-point rule on every interval [edges[i], edges[i+1]]:
    arrays of shape (intervals, n), so that sum(w * f(x)) = int_{edges[0]}^{edges[-1]} f."""
    e = np.asarray(edges, dtype=float)
    a, b = e[:-1, None], e[1:, None]
    xg, wg = legendre_rule(n)
    half = 0.5 * (b - a)
    return 0.5 * (a + b) + half * xg[None, :], half * wg[None, :]


def arc_length(derivative, edges, n: int = 16) -> float:
    """int |derivative(s)| ds over [edges[0], edges[-1]], the n-point rule on each interval
    of ``edges``; ``derivative`` maps an array of s to vectors of shape s.shape + (dim,)."""
    x, w = gauss_legendre(edges, n)
    return float(np.sum(w * np.linalg.norm(derivative(x), axis=-1)))
