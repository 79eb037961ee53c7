"""The blend-or-stop rule on whole programs: planned cycle time with the rule of
``corners.STOP_ANGLES`` / ``CURVED_STOP_ANGLE`` and with other thresholds.

    python3 benchmarks/bench_corner_rule.py [--corpus DIR]

Run by hand (figures in docs/results/corners.md).  Each program of PROGRAMS (LinuxCNC tp
performance programs with corners between 60 and 125 degrees) is read, fitted and planned
with the ``linuxcnc_scurve`` profile once per rule; a line per run: program, the straight-leg
stop angle at 0.01 mm, the curved-leg stop angle, planned time, motion segments.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
PROGRAMS = ("linuxcnc__tp__performance__arc_parabolic.ngc", "linuxcnc__tp__performance__short_segments_0.001.ngc",
            "linuxcnc__tp__performance__spiral-circular-segments.ngc")
#: (STOP_ANGLES, CURVED_STOP_ANGLE in degrees): the rule in force first
RULES = ((((0.01, 68.0), (0.1, 125.0)), 90.0), (((0.01, 122.0), (0.1, 126.0)), 90.0),
         (((0.01, 122.0), (0.1, 126.0)), 100.0))


def main(argv=None) -> int:
    import jerkpost.postproc.geometry.corners as corners
    from jerkpost import retime
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corpus", default=str(REPO.parent / "shared" / "corpus"))
    args = ap.parse_args(argv)
    lim = merge_limits(load_profile(resolve_profile_path("linuxcnc_scurve")))
    rule = (corners.STOP_ANGLES, corners.CURVED_STOP_ANGLE)
    try:
        for name in PROGRAMS:
            for stops, curved in RULES:
                corners.STOP_ANGLES, corners.CURVED_STOP_ANGLE = stops, float(np.radians(curved))
                job = retime(Path(args.corpus) / name, lim)
                moving = sum(1 for s in job.segments if hasattr(s, "path"))
                print(f"{name}  straight {stops[0][1]:g}  curved {curved:g}  planned {job.duration:.4f} s  "
                      f"segments {moving}", flush=True)
    finally:
        corners.STOP_ANGLES, corners.CURVED_STOP_ANGLE = rule
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
