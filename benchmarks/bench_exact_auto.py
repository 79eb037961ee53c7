"""Does the exact engine earn a place in "auto"?  (Run by hand.)

    python3 benchmarks/bench_exact_auto.py [--scans 120]

Short curved programs of the kind a jerk-only run (``--jx 500 --jy 500``) meets: single
arcs of 45-270 degrees, G5 and G5.1 cubics, two G5.1 blocks, two semicircles joined by
a line, and the paper's example.  Each curved segment is fitted as the command line
fits it, then planned by the robust engine and by the exact engine within ``--scans``
arc scans (the budget "auto" gave it until 2026-12-22: 120); the table gives, per
segment, the exact engine's outcome and time, the robust engine's time, and the T of
both.  Start-up (imports, numba's cache) is taken before the clock starts.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

REPO = Path(__file__).resolve().parent.parent


def programs() -> dict:
    out = {}
    for ang in (45, 90, 180, 270):
        a = math.radians(ang)
        out[f"arc {ang} deg"] = f"G21 G90\nG0 X5 Y0\nG3 X{5 * math.cos(a):.6f} Y{5 * math.sin(a):.6f} I-5 J0 F6000\nM2\n"
    out["G5.1 a"] = "G21 G90\nG0 X0 Y0\nG5.1 X10 Y5 I5 J-3 F6000\nM2\n"
    out["G5.1 b"] = "G21 G90\nG0 X0 Y0\nG5.1 X10 Y0 I5 J5 F6000\nM2\n"
    out["G5 a"] = "G21 G90\nG0 X0 Y0\nG5 X10 Y0 I3 J4 P-3 Q4 F6000\nM2\n"
    out["G5 b (S)"] = "G21 G90\nG0 X0 Y0\nG5 X10 Y0 I3 J4 P-3 Q-4 F6000\nM2\n"
    out["two G5.1"] = "G21 G90\nG0 X0 Y0\nG5.1 X5 Y5 I2 J0 F6000\nG5.1 X10 Y0 I2 J-3\nM2\n"
    out["semicircles, F600"] = "G21 G90\nG0 X0 Y0\nG2 X10 Y0 I5 J0 F600\nG1 X10 Y-5\nG3 X0 Y-5 I-5 J0\nM2\n"
    out["paper's example"] = (REPO / "fixtures" / "paper" / "paper_example.ngc").read_text()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=120)
    a = ap.parse_args(argv)
    from jerkpost.planner import AxisLimits, Plan
    from jerkpost.planner.engines import _within_feed
    from jerkpost.planner.exact.greedy import plan_exact
    from jerkpost.planner.robust.engine import affine_direction, plan_robust
    from jerkpost.postproc import api
    from bench_segments import plan_tasks

    lim = AxisLimits(jerk=[500.0, 500.0, 500.0])
    api.retime(programs()["arc 90 deg"], lim, planner="robust")  # start-up outside the clock
    print("| program | segment | knot spans | exact engine | exact s | robust s | T exact | T robust |")
    print("|---|---|---|---|---|---|---|---|")
    for name, text in programs().items():
        for k, task in enumerate(plan_tasks(text, lim, planner="robust")):
            path = task.path
            if affine_direction(path) is not None:
                continue
            t0 = time.perf_counter()
            robust = plan_robust(path, lim, task.constraints)
            t_r = time.perf_counter() - t0
            t0 = time.perf_counter()
            out = plan_exact(path, lim, a.scans)
            t_e = time.perf_counter() - t0
            if isinstance(out, Plan):
                ok = "plan" if _within_feed(out, task.constraints) else "plan above the feed"
                T_e = f"{out.duration:.6g}"
            else:
                ok, T_e = f"no plan: {out.reason[:70]}", "-"
            print(f"| {name} | {k} | {path.n_pieces} | {ok} | {t_e:.2f} | {t_r:.2f} | {T_e} | {robust.duration:.6g} |",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
