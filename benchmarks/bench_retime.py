"""CPU and wall time of ``retime`` in one process, per program (run by hand).

    python3 benchmarks/bench_retime.py PROGRAM... [--machine linuxcnc_scurve] [--rounds 1]

For each program: read once, planned once untimed (start-up: imports, the compiled
kernels), then ``retime(program, limits, jobs=1)`` ``--rounds`` times, each timed by
``time.process_time()`` (the CPU of this one process: steadier than wall time on a shared
machine) and ``time.perf_counter()``; prints the planned cycle time, the curved segments and
their Newton steps in all (from each plan's note).  Runs with any checkout's interpreter
that has jerkpost installed (``/path/to/checkout/.venv/bin/python
benchmarks/bench_retime.py ...``) to time that tree, so two trees can be run alternately.
"""

from __future__ import annotations

import argparse
import re
import time
import warnings
from pathlib import Path

_STEPS = re.compile(r"(\d+) Newton steps")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("programs", nargs="+")
    ap.add_argument("--machine", default="linuxcnc_scurve")
    ap.add_argument("--rounds", type=int, default=1)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from jerkpost.postproc.api import retime
    from jerkpost.postproc.gcode import reader
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    limits = merge_limits(load_profile(resolve_profile_path(a.machine)))
    print("| program | CPU s | wall s | planned T s | curved segments | Newton steps |")
    print("|---|---|---|---|---|---|")
    for name in a.programs:
        program = reader.read_file(Path(name))
        retime(program, limits, jobs=1)
        cpu, wall = [], []
        for _ in range(a.rounds):
            c0, w0 = time.process_time(), time.perf_counter()
            job = retime(program, limits, jobs=1)
            cpu.append(time.process_time() - c0)
            wall.append(time.perf_counter() - w0)
        notes = [p.notes[0] for p in job.plans if p is not None]
        steps = [int(m[1]) for n in notes for m in [_STEPS.search(n)] if m]
        print(f"| {Path(name).name} | {' / '.join(f'{c:.2f}' for c in cpu)} | "
              f"{' / '.join(f'{w:.2f}' for w in wall)} | {job.report['cycle_time']['planned_s']:.6f} | "
              f"{len(steps)} | {sum(steps)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
