"""The S-curve's inverse, time_at(s), against 60 bisections of s(t) (run by hand).

    python3 benchmarks/bench_scurve.py [--curves 500] [--points 55]

On seeded random S-curves of every shape (distance 1e-4..1e3 mm, V 1..1e3 mm/s, A
10..1e4 mm/s^2, J 1e2..1e6 mm/s^3), at the ends, at 1e-12 from them, at the middle and
at random distances: the evaluations of s(t) per call (``SCurve._accel_half``), the
largest |s(t(s)) - s| / D of both methods, and the time of both.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def bisection(curve, s):
    """The inverse as it was: 60 halvings of [0, T] on s(t) (exact to rounding)."""
    s = np.clip(np.asarray(s, dtype=float), 0.0, curve.distance)
    lo, hi = np.zeros_like(s), np.full_like(s, curve.duration)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = curve.at(mid)[0] < s
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--curves", type=int, default=500)
    ap.add_argument("--points", type=int, default=50)
    a = ap.parse_args(argv)
    from jerkpost.planner.scurve import SCurve

    rng = np.random.default_rng(0)
    calls = [0]
    half = SCurve._accel_half

    def counted(self, tau):
        calls[0] += 1
        return half(self, tau)

    err = {"newton": 0.0, "bisection": 0.0}
    secs = {"newton": 0.0, "bisection": 0.0}
    evals = 0
    for _ in range(a.curves):
        c = SCurve.plan(10 ** rng.uniform(-4, 3), 10 ** rng.uniform(0, 3), 10 ** rng.uniform(1, 4),
                        10 ** rng.uniform(2, 6))
        D = c.distance
        s = np.concatenate([[0.0, D, 1e-12 * D, (1 - 1e-12) * D, 0.5 * D], rng.uniform(0, D, a.points)])
        t0 = time.perf_counter()
        tb = bisection(c, s)
        t1 = time.perf_counter()
        SCurve._accel_half = counted
        n0 = calls[0]
        tn = c.time_at(s)
        evals += calls[0] - n0
        SCurve._accel_half = half
        t2 = time.perf_counter()
        secs["bisection"] += t1 - t0
        secs["newton"] += t2 - t1
        for name, t in (("newton", tn), ("bisection", tb)):
            err[name] = max(err[name], float(np.max(np.abs(c.at(t)[0] - s)) / D))
    print(f"{a.curves} S-curves x {a.points + 5} distances")
    print(f"time_at: {evals / a.curves:.1f} evaluations a call, max |s(t) - s| / D {err['newton']:.2g}, "
          f"{secs['newton']:.3f} s")
    print(f"60 bisections: 60 evaluations a call, max |s(t) - s| / D {err['bisection']:.2g}, {secs['bisection']:.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
