"""The dense check of a robust plan between its nodes, and the guarantee built on it.

The grid certifies the nodes only.  :func:`measure_kinds` samples every interval at
CHECK_POINTS points (and zooms three times around every local maximum of a kind's
samples that comes within ZOOM_FROM of its limit), for every axis and every limit,
from the u-domain b-form of the timing law
(:meth:`.phase_timing.PhaseTiming.param_state_u`).  It also evaluates the
time-domain law at the node times and compares it with the nodes
(:func:`node_mismatch`): an interval whose time was solved on a wrong branch fails
the check, so a u/t inconsistency can never pass.

:func:`scaled_to_limits` is the last resort: b scaled uniformly by lam (velocity x
sqrt(lam), acceleration x lam, jerk x lam^1.5 on every axis, exactly) until every
figure of the check is at most 1, so a returned plan never breaks a limit (and every
output is checked again from its sampled positions: jerkpost.postproc.verify.self_check).
"""

from __future__ import annotations

import numpy as np

from ..errors import PlanningError
from ..plan import PlanPiece
from . import kernels
from .rows import derivatives

#: dense check: points per interval
CHECK_POINTS = 17
#: the dense check zooms into intervals whose samples reach this ratio
ZOOM_FROM = 0.9
#: intervals per block of the dense check (bounds its memory)
CHUNK = 4000
#: the time-domain state at a node time must give the node's u and v to this
#: relative accuracy (:func:`node_mismatch`)
NODE_RTOL = 1e-7

LIMIT_KINDS = ("jerk", "acceleration", "velocity", "feed", "chord")


def scaled_to_limits(timing, kinds, notes, name):
    """``timing`` scaled down uniformly until its dense check ``kinds`` (:func:`measure_kinds`)
    is at most 1 everywhere, with a note.

    b x lam scales velocity and feed by sqrt(lam), acceleration and chord error by lam
    and jerk by lam^1.5 on every axis, exactly (:meth:`PhaseTiming.scaled`), so the
    check's figures at every sample scale by the same powers: the scaled plan's check is
    ``kinds`` x lam^p, and lam is chosen from every kind of every interval (not only each
    interval's worst), so one scaling brings all of them to at most (1 - 1e-7)^p.  The
    nodes are checked again against the scaled time-domain law (:func:`node_mismatch`)."""
    worst = float(np.max(kinds))
    if worst <= 1.0:
        return timing
    if not np.isfinite(worst):
        raise PlanningError(f"robust planner ({name}): the time-domain law disagrees with the nodes")
    lam = uniform_scale(kinds) * (1.0 - 1e-7)
    timing = timing.scaled(lam)
    scaled = kinds * lam ** _SCALE_POWER
    if np.any(node_mismatch(timing)) or not float(np.max(scaled)) <= 1.0:
        raise PlanningError(f"robust planner ({name}): a limit still fails after uniform scaling")
    notes.append(f"scaled b by {lam:.9f} to hold every limit (worst ratio {worst:.9f})")
    return timing


def uniform_scale(kinds: np.ndarray) -> float:
    """The largest lam <= 1 for which b x lam brings every ratio of ``kinds`` (intervals
    x LIMIT_KINDS, :func:`measure_kinds`) to at most 1: the ratio of kind k scales as
    lam^p_k (:data:`_SCALE_POWER`), so lam = min ratio^(-1/p_k) over the ratios above
    1; 0 if one is infinite."""
    with np.errstate(divide="ignore"):
        return float(np.min(np.where(kinds > 1.0, kinds ** (-1.0 / _SCALE_POWER), 1.0), initial=1.0))


def _ratios(path, timing, limits, constraints, rho, ivs=None):
    """Ratios |quantity| / limit at points rho of the intervals ``ivs`` (default all):
    arrays of shape (intervals, points, 5 kinds, 3 axes) (feed and chord on axis 0),
    and the axes' jerk, acceleration and velocity themselves (signed), shape
    (points, 3 kinds, 3 axes), flattened over the points."""
    ivs = np.arange(timing.n) if ivs is None else np.asarray(ivs)
    n = ivs.size
    rho = np.broadcast_to(np.asarray(rho, dtype=float), (n, np.shape(rho)[-1]))
    m = rho.shape[1]
    iv = np.repeat(ivs, m)
    u = timing.u[iv] + np.clip(rho, 0.0, 1.0).ravel() * timing.h[iv]
    piece = path.piece_index(0.5 * (timing.u[iv] + timing.u[iv + 1]))
    r1, r2, r3 = derivatives(path, u, piece)
    v, a, s = timing.param_state_u(u, iv)
    b = v**2
    vv, aa, ss = v[:, None], a[:, None], s[:, None]
    # paper eq. (5): each axis's jerk, acceleration and velocity along the path
    axes = np.stack([r3 * vv**3 + 3 * r2 * vv * aa + r1 * ss, r2 * vv**2 + r1 * aa, r1 * vv], axis=1)
    out = np.zeros((u.size, 5, 3))
    with np.errstate(divide="ignore", invalid="ignore"):
        out[:, 0] = np.abs(axes[:, 0]) / limits.jerk
        out[:, 1] = np.abs(axes[:, 1]) / limits.acceleration
        out[:, 2] = np.abs(axes[:, 2]) / limits.velocity
        speed2 = np.sum(r1**2, axis=1)
        feed = constraints.feed_at(0.5 * (timing.u[iv] + timing.u[iv + 1]))
        out[:, 3, 0] = np.sqrt(speed2) * v / feed
        if constraints.chord_error is not None:
            kappa = np.linalg.norm(np.cross(r1, r2), axis=1) / speed2**1.5
            out[:, 4, 0] = speed2 * b * constraints.period**2 * kappa / 8 / constraints.chord_error
    out = np.nan_to_num(out, nan=0.0, posinf=np.inf)
    # b < 0 between the nodes (v is NaN: no motion there) is never a plan
    out[np.isnan(v)] = np.inf
    return out.reshape(n, m, 5, 3), axes


#: how each kind scales when b is scaled by lam: ratio -> ratio * lam^p
_SCALE_POWER = np.array([1.5, 1.0, 0.5, 0.5, 1.0])


def measure_kinds(path, timing, limits, constraints, previous=None) -> np.ndarray:
    """Worst ratio |quantity| / limit per interval and kind (shape (intervals, 5): the
    order of LIMIT_KINDS; every axis), over CHECK_POINTS points per interval and the
    zooms of :func:`_measure_chunk`; inf in every kind where the time-domain law
    disagrees with the nodes (:func:`node_mismatch`).

    ``previous``: ``(timing, kinds)`` of an earlier check of the same path and
    constraints; its figures are reused for the interior intervals that are unchanged
    (:func:`_unchanged`), so a re-solve that moved b only near a few tightened
    intervals is re-checked only there."""
    todo = np.arange(timing.n)
    kinds = np.empty((timing.n, len(LIMIT_KINDS)))
    if previous is not None:
        old, same = _unchanged(previous[0], timing)
        kinds[same] = previous[1][old[same]]
        todo = np.nonzero(~same)[0]
    if todo.size:
        kinds[todo] = np.concatenate([_measure_chunk(path, timing, limits, constraints, todo[i:i + CHUNK])
                                      for i in range(0, todo.size, CHUNK)])
    kinds[node_mismatch(timing)] = np.inf
    return kinds


def worst(kinds: np.ndarray):
    """(ratio, exponent) per interval from :func:`measure_kinds`: the worst kind's ratio
    and the exponent 1/p that undoes it by scaling b (ratio x lam^p)."""
    kind = np.argmax(kinds, axis=1)
    return kinds[np.arange(kinds.shape[0]), kind], 1.0 / _SCALE_POWER[kind]


def measure(path, timing, limits, constraints):
    """Worst ratio per interval over every axis and limit, and its exponent
    (:func:`worst` of :func:`measure_kinds`)."""
    return worst(measure_kinds(path, timing, limits, constraints))


def node_mismatch(timing) -> np.ndarray:
    """Per interval, whether the time-domain law disagrees with the nodes: the closed
    form of each interior interval, run from its start node for its duration, must
    end on the next node (u and v = sqrt(b) to NODE_RTOL of the interval width and
    of the largest v).  An interval whose time was solved on a wrong branch fails."""
    bad = ~np.isfinite(timing.durations)
    i = np.arange(1, timing.n - 1)
    w, v, _, _ = timing._interior_state(i, timing.durations[i])
    vmax = float(np.max(timing.v_node)) or 1.0
    bad[i] |= np.abs(w - timing.h[i]) > NODE_RTOL * timing.h[i] + 1e-15
    bad[i] |= np.abs(v - timing.v_node[i + 1]) > NODE_RTOL * vmax
    return bad


def tightened(factor: np.ndarray, ratio: np.ndarray, margin: float) -> np.ndarray:
    """Per-interval limit factors after a dense check found ``ratio`` > 1 (the
    intervals' worst |quantity| / limit): those intervals' factors divided by their
    ratio, with the planning ``margin`` below it, or just below the limit where the
    excess is smaller than the margin (a bound met at the rows and crossed between);
    an interval that failed for another reason (ratio inf) is halved."""
    bad = ratio > 1.0
    out = np.array(factor, dtype=float)
    r = np.where(np.isfinite(ratio), ratio, 2.0)
    out[bad] *= np.where(r[bad] - 1.0 < margin, 1.0 - 1e-7, 1.0 - margin) / r[bad]
    return out


def _unchanged(old, new):
    """(index into ``old``, mask over ``new``'s intervals): the interior intervals of
    ``new`` whose nodes (u, b, d at both ends) equal those of an interior interval of
    ``old`` exactly.  An interior interval's motion in u depends on nothing else
    (:mod:`jerkpost.planner.robust.phase_timing`), so its dense check gives the same figures; the
    start and end pieces (which depend on their neighbours' nodes) never match."""
    j = np.clip(np.searchsorted(old.u, new.u[:-1]), 0, old.n - 1)
    same = ((old.u[j] == new.u[:-1]) & (old.u[j + 1] == new.u[1:])
            & (old.b[j] == new.b[:-1]) & (old.b[j + 1] == new.b[1:])
            & (old.d[j] == new.d[:-1]) & (old.d[j + 1] == new.d[1:])
            & (j > 0) & (j < old.n - 1))
    same[0] = same[-1] = False
    return j, same


def _measure_chunk(path, timing, limits, constraints, ivs):
    """Worst ratio per kind, shape (len(ivs), 5), for the intervals ivs
    (:func:`.kernels.dense_ratios`: CHECK_POINTS samples, then three zooms around
    every local maximum of a kind that comes within ZOOM_FROM of its limit: a peak
    between samples is found to about 1e-9 relative)."""
    u = timing.u
    mid = 0.5 * (u[:-1] + u[1:])
    pieces_ = path.piece_index(mid).astype(np.int64)
    feed = constraints.feed_at(mid).astype(float)
    eps = np.inf if constraints.chord_error is None else float(constraints.chord_error)
    Ts = 0.0 if constraints.period is None else float(constraints.period)
    h = timing.h
    K0 = timing.b[1] / h[0] ** (4.0 / 3.0)
    K1 = timing.b[-2] / h[-1] ** (4.0 / 3.0)
    return kernels.dense_ratios(path.coeffs, path.breaks, pieces_, np.asarray(ivs, dtype=np.int64), u,
                                timing.b, timing.d, timing._k, K0, K1, timing._sigma0, timing._sigma1,
                                *reciprocals(limits, feed), eps, Ts, CHECK_POINTS, ZOOM_FROM, 3)


def reciprocals(limits, feed):
    """1 / J, 1 / A, 1 / V per axis and 1 / feed per interval, 0 where there is no limit,
    as the compiled ratios take them (:func:`.kernels.dense_ratios`)."""
    with np.errstate(divide="ignore"):
        return tuple(1.0 / np.asarray(x, dtype=float)
                     for x in (limits.jerk, limits.acceleration, limits.velocity, feed))


def pieces(path, timing, limits, constraints):
    """PlanPiece per run of intervals sharing the active constraint at their middle."""
    # the signed axis quantities at the middles come back with the ratios
    r, axes = _ratios(path, timing, limits, constraints, np.array([0.5]))
    r = r[:, 0]  # (n, 5, 3)
    n = r.shape[0]
    flat = r.reshape(n, 15)
    best = np.argmax(flat, axis=1)
    val = flat[np.arange(n), best]
    kind, axis = best // 3, best % 3
    # sign of the active quantity (feed and chord: +1)
    sign = np.where(kind < 3, np.sign(axes[np.arange(n), np.minimum(kind, 2), axis]), 1.0).astype(int)
    active = val >= 0.98
    # each interval's label (axis or -1, sign, kind or none) as three integer columns;
    # a piece per run of equal labels
    lab = np.stack([np.where(active & (kind < 3), axis, -1), np.where(active, sign, 0),
                    np.where(active, kind, -1)], axis=1)
    starts = np.concatenate([[0], np.flatnonzero(np.any(lab[1:] != lab[:-1], axis=1)) + 1])
    ends = np.concatenate([starts[1:], [n]])
    # Python floats and ints gathered first (one tolist each, not a conversion per field)
    t0, t1 = timing.t[starts].tolist(), timing.t[ends].tolist()
    u0, u1 = timing.u[starts].tolist(), timing.u[ends].tolist()
    names = LIMIT_KINDS + ("",)  # kind -1: none
    return tuple(PlanPiece(a, b, c, d, axis, sign, names[kind])
                 for a, b, c, d, (axis, sign, kind) in zip(t0, t1, u0, u1, lab[starts].tolist()))


