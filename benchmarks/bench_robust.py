"""Robust engine: planning time, Newton steps and peak memory against grid size.

Run by hand:  python3 benchmarks/bench_robust.py [--case all|jerk] [spans ...]

Each size runs in a fresh subprocess, so that its start-up and its peak RSS are its
own.  Start-up is reported apart from planning: ``import`` (jerkpost with numba),
``first plan`` (a 50-span plan: loading the cached numba kernels, or compiling them
the first time) and then ``plan`` (the timed plan).  The curve is a seeded smooth 3-D
wiggle through points 1 mm apart (cubic interpolating B-spline, chord-length
parameter); all limits on: jerk 5e4 mm/s^3, acceleration 2e3 mm/s^2, velocity 300
mm/s per axis, a programmed feed that changes every 1/5 of the path (60, 120, 40, 100,
80 mm/s), chord error 1 um at Ts = 1 ms (case "all": the feed binds most of the time);
case "jerk": jerk 2e3 mm/s^3, feeds 250 and 200 mm/s (the jerk binds most of the
time).  ``jerk share``: the share of the planned
time during which a jerk limit is the active one (PlanPiece.limit).
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

# run from a checkout without installing: the repository root first
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

DEFAULT_SIZES = (500, 2000, 12000, 50000, 200000, 500000)


def make_case(spans: int, seed: int = 1234, case: str = "all"):
    from scipy.interpolate import make_interp_spline

    from jerkpost.planner import AxisLimits, PathConstraints, PiecewisePolyPath

    rng = np.random.default_rng(seed)
    n = spans + 3  # an interpolating cubic through n points has n - 3 spans
    s = np.arange(n, dtype=float)
    k1, k2 = rng.uniform(0.02, 0.08, 2)
    pts = np.stack([s, 8 * np.sin(k1 * s) + 3 * np.sin(2.7 * k1 * s), 2 * np.sin(k2 * s)], axis=1)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    chord = np.concatenate([[0.0], np.cumsum(seg)])
    sp = make_interp_spline(chord / chord[-1], pts, k=3)
    path = PiecewisePolyPath.from_bspline(sp.t, sp.c, 3)
    if case == "jerk":
        # jerk binding along most of the path: a feed that rarely binds, a low jerk
        limits = AxisLimits(jerk=2e3, acceleration=2e3, velocity=300.0)
        pc = PathConstraints(feed_breaks=np.linspace(0, 1, 3), feed=[250.0, 200.0], chord_error=1e-3, period=1e-3)
        return path, limits, pc
    limits = AxisLimits(jerk=5e4, acceleration=2e3, velocity=300.0)
    pc = PathConstraints(feed_breaks=np.linspace(0, 1, 6), feed=[60.0, 120.0, 40.0, 100.0, 80.0],
                         chord_error=1e-3, period=1e-3)
    return path, limits, pc


def run_one(spans: int, case: str = "all") -> dict:
    t0 = time.perf_counter()
    from jerkpost.planner.robust.engine import plan_robust
    from jerkpost.planner.robust.lower_bound import bound_grid, lower_bound

    t_import = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan_robust(*make_case(50))
    t_first = time.perf_counter() - t0
    path, limits, pc = make_case(spans, case=case)
    t0 = time.perf_counter()
    plan = plan_robust(path, limits, pc)
    t_plan = time.perf_counter() - t0
    t0 = time.perf_counter()
    bound = lower_bound(path, limits, pc, bound_grid(plan.timing.u)).T_lower
    t_bound = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    jerk_time = sum(p.t1 - p.t0 for p in plan.pieces if p.limit == "jerk")
    note = plan.notes[0]
    steps = int(note.split(" Newton steps")[0].rsplit(" ", 1)[1]) if "Newton" in note else 0
    return {"spans": path.n_pieces, "intervals": plan.timing.n, "import_s": round(t_import, 2),
            "first_plan_s": round(t_first, 2), "plan_s": round(t_plan, 3), "bound_s": round(t_bound, 3),
            "steps": steps, "T_s": round(plan.duration, 4), "gap": round(plan.duration / bound, 4),
            "jerk_share": round(jerk_time / plan.duration, 3), "peak_rss_mb": round(peak_mb, 1),
            "notes": "; ".join(plan.notes)}


def main(argv):
    if argv[:1] in (["-h"], ["--help"]):
        print(__doc__)
        return
    case = "all"
    if argv[:1] == ["--case"]:
        case, argv = argv[1], argv[2:]
    if argv and argv[0] == "--one":
        print(json.dumps(run_one(int(argv[1]), argv[2] if len(argv) > 2 else case)))
        return
    sizes = [int(a) for a in argv] or DEFAULT_SIZES
    print(f"case: {case}")
    print("| spans | intervals | import s | first plan s | plan s | us per interval | Newton steps | "
          "T s | T / T_lower | jerk share | peak RSS MB |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for n in sizes:
        out = subprocess.run([sys.executable, __file__, "--one", str(n), case], capture_output=True, text=True)
        if out.returncode != 0:
            print(f"| {n} | failed: {out.stderr.strip().splitlines()[-1]} |")
            continue
        r = json.loads(out.stdout)
        print(f"| {r['spans']} | {r['intervals']} | {r['import_s']} | {r['first_plan_s']} | {r['plan_s']} | "
              f"{1e6 * r['plan_s'] / r['intervals']:.1f} | {r['steps']} | {r['T_s']} | {r['gap']} | "
              f"{r['jerk_share']} | {r['peak_rss_mb']} |", flush=True)
        print(f"<!-- {r['notes']} -->", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
