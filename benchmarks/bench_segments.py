"""Where a program's planning time goes, segment by segment (run by hand).

    python3 benchmarks/bench_segments.py PROGRAM [--jerk 5e4 --acceleration 3000 --velocity 200]
                                         [--machine PROFILE] [--top 10] [--split 2000]

Reads PROGRAM, fits and plans it once (``retime(jobs=1)``, which also loads the compiled
kernels), then plans each of its curved segments again in this process, timed, and prints
the totals (segments, wall time, Newton steps, grid intervals, the solver's work as
unknowns x Newton steps, the sum of the planned times) and the ``--top`` slowest segments
with their engine notes; with ``--split N`` the same totals apart for the segments of
fewer than N knot spans and for the others.  The garbage collector is paused while the
segments are planned, as the command line pauses it (``collector.paused``; with it
running, its collections walk the retime's objects: blur_torus's segments took 23.7-24.7 s
in two trees whose segments take 22.9 and 18.3 s without them).  The default limits
are ``bench_rasters.py``'s for blur_torus.ngc (the same on every axis); ``--machine``
takes a profile instead.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path


def plan_tasks(program, limits, **retime_options) -> list:
    """The segments ``retime`` plans for ``program`` (its PlanTasks, in order), recorded
    as it plans them in this process."""
    from jerkpost.postproc import api

    tasks = []
    plan_one = api._plan_one

    def keep(task):
        tasks.append(task)
        return plan_one(task)

    api._plan_one = keep
    try:
        api.retime(program, limits, jobs=1, **retime_options)
    finally:
        api._plan_one = plan_one
    return tasks


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program")
    ap.add_argument("--jerk", type=float, default=5e4)
    ap.add_argument("--acceleration", type=float, default=3000.0)
    ap.add_argument("--velocity", type=float, default=200.0)
    ap.add_argument("--machine", help="a machine profile (overrides the three limits)")
    ap.add_argument("--top", type=int, default=10)
    ap.add_argument("--split", type=int, help="totals apart below and from this many knot spans")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    import jerkpost.postproc.api as api
    from jerkpost.planner import AxisLimits
    from jerkpost.planner.engines import plan_segment
    from jerkpost.planner.robust import interior_point
    from jerkpost.planner.robust.engine import affine_direction
    from jerkpost.postproc import collector
    from jerkpost.postproc.gcode import reader

    if a.machine:
        from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

        limits = merge_limits(load_profile(resolve_profile_path(a.machine)))
    else:
        limits = AxisLimits(jerk=a.jerk, acceleration=a.acceleration, velocity=a.velocity)
    tasks = plan_tasks(reader.read_file(Path(a.program)), limits)
    curved = [t for t in tasks if affine_direction(t.path) is None]

    work = [0]
    solve = interior_point.solve

    def counted(rows, x0, **kw):
        res = solve(rows, x0, **kw)
        work[0] += x0.size * res.steps
        return res

    interior_point.solve = counted
    rows = []
    try:
        with collector.paused():
            for i, task in enumerate(curved):
                before = work[0]
                t0 = time.perf_counter()
                plan = plan_segment(task.path, task.limits, task.constraints, engine=task.planner)
                rows.append((time.perf_counter() - t0, i, plan.duration, plan.notes[0], work[0] - before,
                             task.path.n_pieces))
    finally:
        interior_point.solve = solve
    print(f"{a.program}: {len(tasks)} segments, {len(curved)} curved")
    groups = [("curved segments", rows)]
    if a.split:
        groups += [(f"of fewer than {a.split} knot spans", [r for r in rows if r[5] < a.split]),
                   (f"of {a.split} knot spans or more", [r for r in rows if r[5] >= a.split])]
    for label, group in groups:
        steps = intervals = 0
        for r in group:
            words = r[3].replace(",", "").split()
            if "Newton" in words:
                steps += int(words[words.index("Newton") - 1])
                intervals += int(words[words.index("intervals") - 1])
        print(f"{label} ({len(group)}) planned in {sum(r[0] for r in group):.2f} s: {steps} Newton steps, "
              f"{intervals} intervals, work {sum(r[4] for r in group) / 1e6:.2f}M unknown-steps, "
              f"planned T {sum(r[2] for r in group):.5f} s")
    print("| wall s | segment | T s | notes |")
    print("|---|---|---|---|")
    for wall, i, T, note, _, _ in sorted(rows, reverse=True)[: a.top]:
        print(f"| {wall:.3f} | {i} | {T:.6g} | {note} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
