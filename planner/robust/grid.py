"""The robust engine's grid in u.

The grid holds every knot of the path (VSC2: r''' jumps there) and every block
boundary of the programmed feed, so that each interval lies in one polynomial piece
and under one feed.  Between them it is spaced at most ``hmax``; near the ends it is
graded: the first interval [0, u_s] is the start piece (constant parametric jerk from
rest, :mod:`jerkpost.planner.robust.phase_timing`) and the next intervals grow geometrically
(ratio ``GRADE``: spacing (GRADE - 1) u), because b ~ u^(4/3) near rest changes by a large factor
over any interval of fixed width.  The same at the far end.
"""

from __future__ import annotations

import numpy as np

#: growth ratio of the graded intervals next to the start and end pieces
GRADE = 1.05


def even_points(lo: np.ndarray, hi: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """The interior points that split each [lo_i, hi_i] into parts_i equal pieces."""
    many = np.nonzero(parts > 1)[0]
    reps = parts[many] - 1
    which = np.repeat(many, reps)
    step = np.arange(reps.sum()) - np.repeat(np.cumsum(reps) - reps, reps) + 1
    return lo[which] + (hi[which] - lo[which]) * step / parts[which]


def build_grid(mandatory: np.ndarray, hmax: float, u_start: float, u_end: float,
               grade_neighbours: bool = False) -> np.ndarray:
    """Nodes from 0 to 1: ``mandatory`` (sorted, 0 and 1 included), a start piece of
    length ``u_start`` and an end piece of length ``u_end`` (each clipped to the
    first/last mandatory interval), graded spacing next to them, ``hmax`` elsewhere;
    with ``grade_neighbours``, no interior interval more than NEIGHBOUR_TRIGGER times
    as long as a neighbour (:func:`_graded_neighbours`).
    """
    m = np.unique(np.clip(np.asarray(mandatory, dtype=float), 0.0, 1.0))
    us = min(u_start, 0.5 * (m[1] - m[0]) if m.size == 2 else m[1] - m[0], 0.3)
    ue = min(u_end, 0.5 * (m[-1] - m[-2]) if m.size == 2 else m[-1] - m[-2], 0.3)
    if m.size == 2:
        us, ue = min(us, 0.3), min(ue, 0.3)
    us = max(us, 1e-9)
    ue = max(ue, 1e-9)
    inner = m[(m > us) & (m < 1 - ue)]
    fixed = np.unique(np.concatenate([[0.0, us], inner, [1 - ue, 1.0]]))

    # graded nodes u_s GRADE^k (and their mirror at the far end) until the spacing
    # (GRADE - 1) u reaches hmax; a graded node closer than 0.3 of the local spacing to
    # a fixed node is dropped, so no interval is much shorter than its neighbours.
    top = min(hmax / (GRADE - 1.0), 0.5)
    def ladder(first):
        k = np.arange(int(np.ceil(np.log(max(top / first, 1.0)) / np.log(GRADE))) + 1)
        g = first * GRADE ** k
        return g[(g > first) & (g < top)]
    graded = np.concatenate([ladder(us), 1.0 - ladder(ue)])
    j = np.clip(np.searchsorted(fixed, graded), 1, fixed.size - 1)
    gap = np.minimum(graded - fixed[j - 1], fixed[j] - graded)
    local = (GRADE - 1.0) * np.minimum(graded, 1.0 - graded)
    nodes = np.unique(np.concatenate([fixed, graded[gap > 0.3 * local]]))

    # fill: each interval split evenly to at most the target spacing at its near end
    lo, hi = nodes[:-1], nodes[1:]
    target = np.minimum((GRADE - 1.0) * np.maximum(np.minimum(lo, 1.0 - hi), np.minimum(us, ue)), hmax)
    # (1e-6: near u = 1 the widths carry rounding of order 1e-16 / width)
    n_sub = np.maximum(1, np.ceil((hi - lo) / target - 1e-6)).astype(int)
    n_sub[0] = n_sub[-1] = 1  # the start and end pieces stay whole
    if np.any(n_sub > 1):
        nodes = np.unique(np.concatenate([nodes, even_points(lo, hi, n_sub)]))
    return _graded_neighbours(nodes) if grade_neighbours else nodes


#: with ``grade_neighbours``, an interior interval more than NEIGHBOUR_TRIGGER times
#: as long as a neighbour has a piece NEIGHBOUR_RATIO times that neighbour split off
#: next to it, until none is
NEIGHBOUR_TRIGGER = 20.0
NEIGHBOUR_RATIO = 2.5
#: ... and no node is added closer than this (in u) to another one
MIN_GAP = 1e-12


def _graded_neighbours(nodes: np.ndarray) -> np.ndarray:
    """Split intervals that are more than NEIGHBOUR_TRIGGER times as long as a
    neighbour, next to that neighbour (a piece NEIGHBOUR_RATIO times as long), until
    none is (a tiny knot span, e.g. the
    fitted rounding of a corner, then sits in a geometric ladder rather than next to
    an interval thousands of times its length, which the discrete pass cannot brake
    over: FLOOR bounds the fall of b per interval).  The start and end pieces are
    not split."""
    for _ in range(200):
        h = np.diff(nodes)
        if h.size < 4:
            return nodes
        i = np.arange(1, h.size - 1)  # interior intervals
        grow_l = h[i] > NEIGHBOUR_TRIGGER * h[i - 1]
        grow_r = h[i] > NEIGHBOUR_TRIGGER * h[i + 1]
        new = np.concatenate([nodes[i[grow_l]] + NEIGHBOUR_RATIO * h[i[grow_l] - 1],
                              nodes[i[grow_r] + 1] - NEIGHBOUR_RATIO * h[i[grow_r] + 1]])
        # a new node within MIN_GAP of another one (or a tiny fraction of the interval
        # it falls in) is dropped: it would leave an interval of a few ulp
        if new.size == 0:
            return nodes
        new = np.unique(new)
        new = new[np.concatenate([[True], np.diff(new) > MIN_GAP])]
        j = np.clip(np.searchsorted(nodes, new), 1, nodes.size - 1)
        gap = np.minimum(new - nodes[j - 1], nodes[j] - new)
        new = new[gap > np.maximum(1e-9 * (nodes[j] - nodes[j - 1]), MIN_GAP)]
        if new.size == 0:
            return nodes
        nodes = np.unique(np.concatenate([nodes, new]))
    return nodes
