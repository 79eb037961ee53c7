"""What pausing the garbage collector saves the reader and the G-code writer (run by hand).

    python3 benchmarks/bench_collector.py [--blocks 100000] [--rounds 5]

Reads the seeded surfacing program (gen_surface_program.py) and writes its re-fed G-code
(mode blocks, ``linuxcnc_scurve`` limits), each ``--rounds`` times with
``jerkpost.postproc.collector.paused`` as it is and replaced by a no-op, alternately, in
one process; prints min and median CPU time (time.process_time) of each.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import io
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import gen_surface_program  # noqa: E402

from jerkpost.postproc import api, collector  # noqa: E402
from jerkpost.postproc.gcode import reader  # noqa: E402
from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path  # noqa: E402
from jerkpost.postproc.output import gcode_writer  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args(argv)
    paused = collector.paused
    limits = merge_limits(load_profile(resolve_profile_path("linuxcnc_scurve")))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "surface.ngc")
        gen_surface_program.write(path, blocks=a.blocks, seed=1234)
        job = api.retime(reader.read_file(path), limits)
        times = {(stage, mode): [] for stage in ("read", "write") for mode in ("paused", "running")}
        for _ in range(a.rounds):
            for mode in ("paused", "running"):
                collector.paused = paused if mode == "paused" else contextlib.nullcontext
                gc.collect()
                t = time.process_time()
                prog = reader.read_file(path)
                times[("read", mode)].append(time.process_time() - t)
                del prog
                gc.collect()
                t = time.process_time()
                gcode_writer.write_gcode(job, io.StringIO(), "blocks")
                times[("write", mode)].append(time.process_time() - t)
        collector.paused = paused
    print(f"{a.blocks} blocks, {a.rounds} rounds, load {os.getloadavg()[0]:.1f}")
    for (stage, mode), v in times.items():
        print(f"{stage:5s} collector {mode:8s}: CPU min {min(v):.3f} s, median {statistics.median(v):.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
