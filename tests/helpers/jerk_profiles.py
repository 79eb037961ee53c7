"""Exact motions with known derivatives, for the estimator and verify tests.

Written independently of the planners: a piecewise-constant jerk profile integrated in
closed form (each phase a cubic in time), and sinusoids.
"""

from __future__ import annotations

import numpy as np


def piecewise_jerk(durations, jerks, t):
    """Position, velocity, acceleration, jerk at times ``t`` of a motion from rest at 0
    whose jerk is ``jerks[i]`` for ``durations[i]`` seconds (rest after the end)."""
    d = np.asarray(durations, dtype=float)
    j = np.asarray(jerks, dtype=float)
    edges = np.concatenate([[0.0], np.cumsum(d)])
    # state at each phase start
    n = d.size
    x = np.zeros(n + 1)
    v = np.zeros(n + 1)
    a = np.zeros(n + 1)
    for i in range(n):
        h = d[i]
        x[i + 1] = x[i] + v[i] * h + a[i] * h**2 / 2 + j[i] * h**3 / 6
        v[i + 1] = v[i] + a[i] * h + j[i] * h**2 / 2
        a[i + 1] = a[i] + j[i] * h
    t = np.asarray(t, dtype=float)
    i = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, n)
    tau = t - edges[i]
    jj = np.where(i < n, j[np.minimum(i, n - 1)], 0.0)
    last = i == n
    tau = np.where(last, t - edges[-1], tau)
    vv = np.where(last, 0.0, v[i])
    aa = np.where(last, 0.0, a[i])
    # after the end the motion rests where it stopped (a true rest-to-rest profile)
    pos = x[i] + vv * tau + aa * tau**2 / 2 + jj * tau**3 / 6
    vel = vv + aa * tau + jj * tau**2 / 2
    acc = aa + jj * tau
    return pos, vel, acc, jj


def scurve_phases(distance, V, A, J):
    """Phase durations and jerks of the rest-to-rest 7-phase S-curve (V >= A^2/J and a
    distance long enough to cruise), computed from the textbook formulas."""
    tj = A / J
    ta = V / A - A / J
    d_acc = V * (2 * tj + ta) / 2
    tv = (distance - 2 * d_acc) / V
    if ta < 0 or tv < 0:
        raise ValueError("limits do not give a 7-phase profile")
    durations = [tj, ta, tj, tv, tj, ta, tj]
    jerks = [J, 0, -J, 0, -J, 0, J]
    return durations, jerks


def jerk_only_phases(distance, J):
    """Rest-to-rest time-optimal motion under a jerk limit only: +J, -J, +J for T/4,
    T/2, T/4 with T = (32 D / J)^(1/3) (docs/design/exact-engine.md)."""
    T = (32 * distance / J) ** (1 / 3)
    return [T / 4, T / 2, T / 4], [J, -J, J]


# The straight test line of the verify and self-check tests: every axis moves, in
# irrational-looking proportion, from an offset start, as a rest-to-rest S-curve.
LINE_PERIOD = 1e-3
LINE_DIRECTION = np.array([0.48, 0.6, 0.64])
LINE_START = np.array([12.3456789, -7.654321, 3.1415926])
LINE_J, LINE_A, LINE_V, LINE_D = 500.0, 150.0, 100.0, 150.0


def line_scurve_samples(extra=0.3):
    """(t, positions (n, 3), phase durations) of the test line's S-curve sampled every
    LINE_PERIOD, with ``extra`` s at rest after it."""
    dur, jerks = scurve_phases(LINE_D, LINE_V, LINE_A, LINE_J)
    t = np.arange(0.0, sum(dur) + extra, LINE_PERIOD)
    s, *_ = piecewise_jerk(dur, jerks, t)
    return t, LINE_START + np.outer(s, LINE_DIRECTION), dur
