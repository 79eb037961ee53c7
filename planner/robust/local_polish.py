"""Sequential LP between two given states: the discrete pass's plan polished window by
window, at a cost linear in the path length.

The discrete pass (:mod:`jerkpost.planner.robust.discrete`) returns a verified plan ``(b, d)`` on its
grid.  Each window [s, e] of the grid is then planned by :func:`jerkpost.planner.robust.slp.solve_window`
from the state already committed at node s to the discrete plan's own state at node e
(``end_state``), and its first COMMIT nodes are committed; the next window starts
there.  The discrete plan is a feasible continuation from node e, so every window's
first LP (its rows linearised at the discrete plan, which meets them) is feasible, as
the windows of :mod:`jerkpost.planner.robust.windowing` are by ending at rest; but no window has to
brake to rest, so the look-ahead needs only to cover the slowdowns the discrete plan
already holds.  Only the stretches where the pass struggled are polished
(:func:`busy_runs`).  Cost: 2-5 LPs per window of WINDOW intervals (measured on the
reference curves' 330-460 intervals: 0.1-0.5 s, 0.3-2 x the discrete pass); memory
that of one window.  :mod:`jerkpost.planner.robust.engine` uses it on grids of at most
``LOCAL_POLISH_MAX_INTERVALS`` (on the 100,000-block program's 12,000-interval
segments a window's LP could stall HiGHS for minutes).
"""

from __future__ import annotations

import numpy as np

from .constraints import eval_points, tightened
from .discrete import runs
from ..limits import AxisLimits, PathConstraints
from ..path import PiecewisePolyPath
from .phase_timing import PhaseTiming
from .slp import solve_window

#: intervals per window and, of those, committed per window
WINDOW = 240
COMMIT = 160


def polish(path: PiecewisePolyPath, limits: AxisLimits, constraints: PathConstraints,
           timing: PhaseTiming, factor: np.ndarray, margin: float, runs=None):
    """(b, d, info) on ``timing``'s grid: the SLP window by window between the states of
    ``timing`` over each run ``(s, e)`` of nodes in ``runs`` (default: all of it but
    the start and end pieces, intervals 0 and N-1), or None if a window's LP fails."""
    grid, N = timing.u, timing.n
    b, d = timing.b.copy(), timing.d.copy()
    h = np.diff(grid)
    jerk = limits.jerk * (1.0 - margin)
    acc = limits.acceleration * (1.0 - margin)
    info = {"windows": 0, "lp_solves": 0, "converged": True, "intervals": 0}
    for s, last in (runs if runs is not None else [(1, N - 1)]):
        info["intervals"] += last - s
        while s < last:
            e = min(s + WINDOW, last)
            if last - e < WINDOW - COMMIT:
                e = last
            ep = eval_points(path, limits, constraints, grid[s:e + 1], start_at_rest=False, end_at_rest=False)
            # the rows are linearised at the current nodes: the last window's solution
            # up to its end, ``timing`` from there on (one C1 motion within the limits)
            x = np.concatenate([b[s:e], d[s:e + 1], [b[e]]])
            res = solve_window(ep, h[s:e], jerk, acc, factor[s:e], None, start_state=(b[s], d[s]),
                               end_state=(b[e], d[e]), x0=x)
            info["windows"] += 1
            info["lp_solves"] += res.iterations
            info["converged"] &= res.converged
            if res.status != "ok" or not np.all(res.b[1:] > 0) or not np.all(np.isfinite(res.d)):
                # (an LP "optimum" with b = 0 at a node: HiGHS's rounding on a window
                # whose speeds span many decades, measured next to sharp corners)
                return None
            b[s + 1:e] = res.b[1:]
            d[s + 1:e] = res.d[1:]
            s = e if e == last else s + COMMIT
    return b, d, info


#: a node is polished where the discrete passes blocked at least this often per node,
#: on average over the WINDOW nodes around it (where they chatter along a jerk limit),
#: or where they ran under a lowered ceiling
BUSY = 1.0
#: nodes added on both sides of each polished stretch
PAD = 40


def busy_runs(grid: np.ndarray, info: dict):
    """The runs (s, e) of nodes where the discrete pass's plan is worth polishing."""
    N = grid.size - 1
    hits = np.asarray(info.get("hits", np.zeros(N + 1)), dtype=float)
    k = min(WINDOW, N)
    density = np.convolve(hits, np.ones(k) / k, mode="same")
    want = density >= BUSY
    for u0, u1, _ in info.get("stretches", ()):
        want |= (grid >= u0) & (grid <= u1)
    # padded by PAD nodes, then the runs of wanted nodes within 1 .. N-1
    want = np.convolve(want, np.ones(2 * PAD + 1))[PAD:PAD + want.size] > 0
    want[0] = want[-1] = False
    return [(int(a), int(z)) for a, z in zip(*runs(want, want)) if z - a >= 4]


#: polishing sweeps (each anchored on the previous one's plan)
SWEEPS = 2
#: rounds of local tightening of a polished plan that breaks a limit between rows
TIGHTEN_ROUNDS = 3


def polish_timing(path: PiecewisePolyPath, limits: AxisLimits, constraints: PathConstraints,
                  timing: PhaseTiming, factor: np.ndarray, info: dict, margin: float, check):
    """``timing`` (a verified plan of the discrete pass, planned with the tightening
    ``factor`` and its solve ``info``) polished on :func:`busy_runs` by up to SWEEPS
    sweeps of :func:`polish`, then checked with ``check(timing, previous)`` (the
    dense check, :func:`jerkpost.planner.robust.engine.measure`): the runs holding intervals that
    break a limit are polished again from ``timing`` with those intervals' limits
    tightened, up to TIGHTEN_ROUNDS times.  Returns (timing, its check, notes), or
    None if nothing was polished, a window failed, or the plan is no shorter."""
    grid = timing.u
    runs = busy_runs(grid, info)
    if not runs:
        return None
    best, windows, lps, sweeps = timing, 0, 0, 0
    for _ in range(SWEEPS):
        out = polish(path, limits, constraints, best, factor, margin, runs)
        if out is None:
            break
        cand = PhaseTiming(grid, out[0], out[1])
        if not (np.isfinite(cand.duration) and cand.duration < best.duration):
            break
        best, windows, lps, sweeps = cand, windows + out[2]["windows"], lps + out[2]["lp_solves"], sweeps + 1
    if best is timing:
        return None
    share = sum(e - s for s, e in runs) / timing.n
    notes = [f"then SLP between its states on {len(runs)} stretches ({100 * share:.2g} % of the intervals): "
             f"{sweeps} sweeps, {windows} windows, {lps} LP solves"]
    f = factor.copy()
    measured = check(best)
    for round_ in range(TIGHTEN_ROUNDS):
        ratio = measured[0]
        bad = ratio > 1.0
        if not np.any(bad):
            break
        f = tightened(f, ratio, margin)
        redo = [(s, e) for s, e in runs if np.any(bad[s:e])]
        # those runs from ``timing`` again (the runs' end nodes are ``timing``'s)
        b, d = best.b.copy(), best.d.copy()
        for s, e in redo:
            b[s:e + 1], d[s:e + 1] = timing.b[s:e + 1], timing.d[s:e + 1]
        out = polish(path, limits, constraints, PhaseTiming(grid, b, d), f, margin, redo)
        if out is None:
            return None
        cand = PhaseTiming(grid, out[0], out[1])
        if not np.isfinite(cand.duration):
            return None
        measured = check(cand, (best,) + tuple(measured))
        best = cand
        notes.append(f"polish: tightened {int(bad.sum())} intervals (round {round_ + 1})")
    if not best.duration < timing.duration:
        return None
    return best, measured, notes
