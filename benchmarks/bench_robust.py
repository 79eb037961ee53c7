"""Robust engine: planning time and peak memory against path length (knot spans).

Run by hand:  python3 benchmarks/bench_robust.py [--method discrete|slp|auto] [spans ...]
Each size runs in a fresh subprocess so that its peak RSS is its own.  The default
method is "discrete" (the fast path, jerkpost.planner.robust.discrete); "slp" times the sequential LP.  The curve is
a seeded smooth 3-D wiggle through points 1 mm apart (cubic interpolating B-spline,
chord-length parameter); all limits on: jerk 5e4 mm/s^3, acceleration 2e3 mm/s^2,
velocity 300 mm/s per axis, a programmed feed that changes every 1/5 of the path
(60, 120, 40, 100, 80 mm/s), chord error 1 um at Ts = 1 ms.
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

DEFAULT_SIZES = (100, 1000, 5000, 20000, 100000)


def make_case(spans: int, seed: int = 1234):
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
    limits = AxisLimits(jerk=5e4, acceleration=2e3, velocity=300.0)
    pc = PathConstraints(feed_breaks=np.linspace(0, 1, 6), feed=[60.0, 120.0, 40.0, 100.0, 80.0],
                         chord_error=1e-3, period=1e-3)
    return path, limits, pc


def run_one(spans: int, method: str = "discrete") -> dict:
    from jerkpost.planner.robust.engine import plan_robust

    path, limits, pc = make_case(spans)
    t0 = time.perf_counter()
    plan = plan_robust(path, limits, pc, method=method)
    t_plan = time.perf_counter() - t0
    t0 = time.perf_counter()
    plan.state(np.linspace(0, plan.duration, 10**6))
    t_eval = time.perf_counter() - t0
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"spans": path.n_pieces, "length_mm": round(path.length(), 1), "plan_s": round(t_plan, 2),
            "eval_1e6_s": round(t_eval, 2), "T_s": round(plan.duration, 4), "peak_rss_mb": round(peak_mb, 1),
            "notes": plan.notes[0]}


def main(argv):
    method = "discrete"
    if argv[:1] == ["--method"]:
        method, argv = argv[1], argv[2:]
    if argv and argv[0] == "--one":
        print(json.dumps(run_one(int(argv[1]), argv[2] if len(argv) > 2 else method)))
        return
    sizes = [int(a) for a in argv] or DEFAULT_SIZES
    print(f"method: {method}")
    print("| spans | length mm | plan s | s per 1000 spans | 10^6 samples s | T s | peak RSS MB |")
    print("|---|---|---|---|---|---|---|")
    for n in sizes:
        out = subprocess.run([sys.executable, __file__, "--one", str(n), method], capture_output=True,
                             text=True)
        if out.returncode != 0:
            print(f"| {n} | failed: {out.stderr.strip().splitlines()[-1]} |")
            continue
        r = json.loads(out.stdout)
        print(f"| {r['spans']} | {r['length_mm']} | {r['plan_s']} | {1000 * r['plan_s'] / r['spans']:.2f} | "
              f"{r['eval_1e6_s']} | {r['T_s']} | {r['peak_rss_mb']} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
