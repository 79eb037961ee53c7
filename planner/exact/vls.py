"""Bounds on the parametric jerk s = d3u/dt3 from per-axis jerk limits (paper section 3.1).

Notation (docs/design/exact-engine.md): r_k', r_k'', r_k''' are the u-derivatives of axis k at u;
v = du/dt, a = d2u/dt2.  The jerk of axis k is (paper eq. 5)

    j_k = r_k''' v^3 + 3 r_k'' v a + r_k' s = c_k + r_k' s,

with the *drift* c_k = r_k''' v^3 + 3 r_k'' v a, the part that does not depend on s.

Every function takes the derivatives as arrays of shape ``(..., 3)`` (axis last), v and a
as arrays of shape ``(...)`` and the per-axis jerk limits J as shape ``(3,)``.  An axis
that is not limited or does not move is passed with J = 0 and zero derivatives: it then
bounds nothing (the caller drops it: an axis that does not move drops out).
"""

from __future__ import annotations

import numpy as np

# ordered pairs (i, k), i != k: axis i gives an upper bound on s, axis k a lower one
_PAIR_I = np.array([0, 0, 1, 1, 2, 2])
_PAIR_K = np.array([1, 2, 0, 2, 0, 1])


def jerk_drift(d2, d3, v, a):
    """c_k = r_k''' v^3 + 3 r_k'' v a: axis jerk less its s-term (paper eq. 5)."""
    v = np.asarray(v, dtype=float)[..., None]
    a = np.asarray(a, dtype=float)[..., None]
    return d3 * v**3 + 3.0 * d2 * v * a


def s_bounds(d1, d2, d3, v, a, J):
    """Per-axis interval [lo_k, hi_k] of s allowed by |j_k| <= J_k (paper eq. 14).

    Where r_k' > 0:  (-J_k - c_k) / r_k'  <=  s  <=  (J_k - c_k) / r_k';
    where r_k' < 0 the two sides swap.  An axis with r_k' = 0 bounds no s (it bounds the
    state instead, :func:`vsc1_margin`): its interval is (-inf, inf).
    """
    c = jerk_drift(d2, d3, v, a)
    sg = np.sign(d1)
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = (sg * J - c) / d1
        lo = (-sg * J - c) / d1
    free = sg == 0
    hi = np.where(free, np.inf, hi)
    lo = np.where(free, -np.inf, lo)
    return lo, hi


def s_limits(d1, d2, d3, v, a, J):
    """(J-, J+) = (max_k lo_k, min_k hi_k): the bounds J- <= s <= J+ (paper eqs. 15-16)."""
    lo, hi = s_bounds(d1, d2, d3, v, a, J)
    return lo.max(axis=-1), hi.min(axis=-1)


def vsc1_margin(d1, d2, d3, v, a, J, rtol: float = 0.0):
    """J_k - |c_k| for axes with r_k' = 0 (|r_k'| <= rtol max|r'|), +inf for the others.

    Where r_k' = 0, |j_k| <= J_k reads |r_k''' v^3 + 3 r_k'' v a| <= J_k: a bound on the
    state (u, v, a), not on s (paper eqs. 17-18; its two boundary curves are the VSC1).
    """
    c = jerk_drift(d2, d3, v, a)
    scale = np.max(np.abs(d1), axis=-1, keepdims=True)
    flat = np.abs(d1) <= rtol * scale
    return np.where(flat, J - np.abs(c), np.inf)


def accel_interval(d1, d2, d3, v, J, flat_rtol: float = 1e-12):
    """Feasible accelerations [a_lo, a_hi] at fixed (u, v): both sides of the VLS.

    At fixed (u, v) each axis confines (a, s) to a strip -J_k <= c_k(a) + r_k' s <= J_k,
    c_k = p_k + q_k a with p_k = r_k''' v^3 and q_k = 3 r_k'' v.  Some s exists iff every
    upper bound on s is >= every lower bound (J+ >= J-, eq. 16); eliminating s pair by
    pair (Fourier-Motzkin) gives, for each ordered pair i != k with r_i', r_k' != 0,

        |r_k'| (J_i - sgn(r_i') c_i) + |r_i'| (J_k + sgn(r_k') c_k) >= 0,

    (multiplied through by |r_i' r_k'|, so it stays regular as r' -> 0), and for each
    axis with r_k' = 0 the VSC1 bound |c_k| <= J_k (eqs. 17-18).  Each is linear in a:
    A + B a >= 0.  The VLS (J+ = J-, section 3.3) is a = a_hi (upper side) or a = a_lo
    (lower side).  Returns (a_lo, a_hi); a_lo > a_hi means no feasible a (v is above the
    velocity limit at this u).
    """
    d1 = np.asarray(d1, dtype=float)
    v = np.asarray(v, dtype=float)[..., None]
    p = d3 * v**3
    q = 3.0 * d2 * v
    sg = np.sign(d1)
    ab = np.abs(d1)
    i, k = _PAIR_I, _PAIR_K
    A = ab[..., k] * (J[i] - sg[..., i] * p[..., i]) + ab[..., i] * (J[k] + sg[..., k] * p[..., k])
    B = -ab[..., k] * sg[..., i] * q[..., i] + ab[..., i] * sg[..., k] * q[..., k]
    scale = np.max(ab, axis=-1, keepdims=True)
    flat = (ab <= flat_rtol * scale) & (J > 0)
    # VSC1 rows: J_k - p_k - q_k a >= 0 and J_k + p_k + q_k a >= 0
    Jf = np.broadcast_to(J, p.shape)
    A1 = np.where(flat, Jf - p, 1.0)
    B1 = np.where(flat, -q, 0.0)
    A2 = np.where(flat, Jf + p, 1.0)
    B2 = np.where(flat, q, 0.0)
    A = np.concatenate([A, A1, A2], axis=-1)
    B = np.concatenate([B, B1, B2], axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = -A / B
    lo = np.where(B > 0, bound, -np.inf).max(axis=-1)
    hi = np.where(B < 0, bound, np.inf).min(axis=-1)
    empty = np.any((B == 0) & (A < 0), axis=-1)
    lo = np.where(empty, np.inf, lo)
    hi = np.where(empty, -np.inf, hi)
    return lo, hi
