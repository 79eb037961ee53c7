"""Dense micro-segment programs and the LinuxCNC raster, end to end (run by hand).

    python3 benchmarks/bench_rasters.py [--torus PATH] [--jobs N]

* the 3-D rasters of tests/helpers/rasters.py (0.02-0.5 mm steps, 90 and 180 degree
  turns) at sizes from the tests' to thousands of blocks, limits V 200/200/100 mm/s,
  A 3000/3000/1500 mm/s^2, J 5e4/5e4/2e4 mm/s^3;
* with ``--torus``: LinuxCNC's blur_torus.ngc (3-D, G18 arcs, many short moves) at
  V 200 mm/s, A 3000 mm/s^2, J 50,000 mm/s^3 per axis (the issue's settings; the file
  is read where it lies, never copied into the repository).

For each: blocks, segments, planned cycle time T, its certified lower bound and
T / T_lower, the wall time of retime (read, fit, plan) and T / wall (the speed-up over
real time), and the reader's time alone (the least of three reads of the text) with
T / read: the most T / wall could be with fitting and planning free.  Start-up
(imports, the numba cache) is taken before the clock starts.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

RASTERS = {
    "0.5 mm, 4 rows": dict(rows=4, row_length=10.0, step=0.5, pitch=1.0),
    "0.1 mm, 3 rows": dict(rows=3, row_length=4.0, step=0.1),
    "0.02 mm, 2 rows": dict(rows=2, row_length=1.0, step=0.02, pitch=0.2, depth=0.05),
    "0.05 mm, 20 rows x 20 mm": dict(rows=20, row_length=20.0, step=0.05, pitch=0.5, depth=1.0),
    "0.01 mm, 10 rows x 5 mm": dict(rows=10, row_length=5.0, step=0.01, pitch=0.2, depth=0.2),
}


def _row(name, text, limits, jobs):
    from jerkpost.postproc.api import retime
    from jerkpost.postproc.gcode.reader import read_program

    t0 = time.perf_counter()
    job = retime(text, limits, name=name, jobs=jobs)
    wall = time.perf_counter() - t0
    # the read alone, apart (the least of three): T / read bounds T / wall from above
    read = min(_timed(read_program, text, name) for _ in range(3))
    ct = job.report["cycle_time"]
    n_blocks = sum(1 for ln in text.splitlines() if ln.startswith(("G1", "G2", "G3", "G0")))
    n_seg = sum(1 for p in job.plans if p is not None)
    return (f"| {name} | {n_blocks} | {n_seg} | {ct['planned_s']:.4g} | {ct['T_lower_s']:.4g} | "
            f"{ct['gap']:.4f} | {wall:.2f} | {ct['planned_s'] / wall:.1f} | {read * 1e3:.1f} | "
            f"{ct['planned_s'] / read:.0f} |")


def _timed(fn, *args) -> float:
    t = time.perf_counter()
    fn(*args)
    return time.perf_counter() - t


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--torus", help="path of blur_torus.ngc")
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args(argv)
    from jerkpost.planner import AxisLimits
    from jerkpost.postproc.api import retime
    from tests.helpers.rasters import raster_gcode

    lim = AxisLimits(jerk=[5e4, 5e4, 2e4], acceleration=[3000, 3000, 1500], velocity=[200, 200, 100])
    retime(raster_gcode(rows=2, row_length=1.0, step=0.2), lim)  # start-up outside the clock
    print("| program | blocks | segments | T s | T_lower s | T / T_lower | wall s | T / wall | read ms | T / read |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, kw in RASTERS.items():
        print(_row(name, raster_gcode(**kw), lim, a.jobs), flush=True)
    if a.torus:
        torus = AxisLimits(jerk=5e4, acceleration=3000.0, velocity=200.0)
        print(_row("blur_torus", Path(a.torus).read_text(), torus, a.jobs), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
