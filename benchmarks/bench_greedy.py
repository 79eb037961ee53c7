"""Time to plan with the exact greedy engine against the number of knot spans.

Curve: the paper's example r(u) = (u, u^2), Jx = Jy = 1, given as a cubic B-spline that
interpolates it exactly at N + 1 evenly spaced parameters (not-a-knot reproduces the
quadratic), so the plan is the same for every N (T = 3.6808806 s) and only the number of
knot spans (VSC2 sections) grows.  Also a straight line as a B-spline with N spans.

    python3 benchmarks/bench_greedy.py                 # table, 100 .. 20000 spans
    python3 benchmarks/bench_greedy.py --profile 1000  # cProfile of one plan
    python3 benchmarks/bench_greedy.py --eval          # 10^6 evaluations of a plan
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import sys
import time
from pathlib import Path

import numpy as np
from scipy.interpolate import make_interp_spline

# run from a checkout without installing: the repository root first
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from jerkpost.planner import AxisLimits, PiecewisePolyPath  # noqa: E402
from jerkpost.planner.exact.greedy import plan_exact


def parabola(n_spans: int) -> PiecewisePolyPath:
    u = np.linspace(0.0, 1.0, n_spans + 3)
    sp = make_interp_spline(u, np.c_[u, u**2], k=3)
    p = PiecewisePolyPath.from_bspline(sp.t, sp.c, 3)
    return p


def line(n_spans: int) -> PiecewisePolyPath:
    u = np.linspace(0.0, 1.0, n_spans + 3)
    sp = make_interp_spline(u, np.c_[3.0 * u, 1.0 * u], k=3)
    return PiecewisePolyPath.from_bspline(sp.t, sp.c, 3)


def bench(sizes, repeat=1):
    print("| curve | knot spans | arcs | T (s) | plan time (s) |")
    print("|---|---|---|---|---|")
    for name, make in (("parabola (u, u^2)", parabola), ("line 3:1", line)):
        for n in sizes:
            p = make(n)
            best = np.inf
            for _ in range(repeat):
                t0 = time.perf_counter()
                out = plan_exact(p, AxisLimits(jerk=1.0))
                best = min(best, time.perf_counter() - t0)
            T = f"{out.duration:.10f}" if out else f"no plan: {out.reason[:60]}"
            arcs = len(out.pieces) if out else "-"
            print(f"| {name} | {p.n_pieces} | {arcs} | {T} | {best:.2f} |", flush=True)


def bench_eval():
    out = plan_exact(parabola(100), AxisLimits(jerk=1.0))
    t = np.random.default_rng(0).uniform(0, out.duration, 1_000_000)
    t0 = time.perf_counter()
    st = out.state(t)
    dt = time.perf_counter() - t0
    t1 = time.perf_counter()
    out.time_at(st.u)
    dt2 = time.perf_counter() - t1
    print(f"state() at 10^6 times: {dt:.3f} s; time_at() at 10^6 u: {dt2:.3f} s")


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--profile", type=int, default=0, help="profile one plan with this many spans")
    ap.add_argument("--eval", action="store_true")
    ap.add_argument("--sizes", type=int, nargs="*", default=[100, 300, 1000, 3000, 10000, 20000])
    a = ap.parse_args()
    if a.profile:
        p = parabola(a.profile)
        cProfile.run("plan_exact(p, AxisLimits(jerk=1.0))", "/tmp/bench_greedy.prof")
        pstats.Stats("/tmp/bench_greedy.prof").sort_stats("tottime").print_stats(15)
    elif a.eval:
        bench_eval()
    else:
        bench(a.sizes)
