"""Time the G-code reader on the 100,000-block surfacing program (run by hand).

    python3 benchmarks/bench_reader.py [--blocks 100000] [--repeat 3]

Generates the program with gen_surface_program.py (seeded), then reads it with
jerkpost.postproc.gcode.reader.read_file, with and without the plain-G0/G1 fast path, and
prints the best wall time of ``--repeat`` runs and the lines per second.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import gen_surface_program  # noqa: E402

from jerkpost.postproc.gcode import reader as gcode_reader  # noqa: E402


def best_time(path, repeat):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        program = gcode_reader.read_file(path)
        best = min(best, time.perf_counter() - t0)
    return best, program


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "surface.ngc")
        gen_surface_program.write(path, args.blocks)
        with open(path) as fh:
            lines = sum(1 for _ in fh)
        t_fast, program = best_time(path, args.repeat)
        fast = gcode_reader._Reader._fast
        gcode_reader._Reader._fast = lambda self, src, m: False
        try:
            t_general, _ = best_time(path, args.repeat)
        finally:
            gcode_reader._Reader._fast = fast
    print(f"{lines} lines, {len(program.motions)} motions, {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.1f}")
    print(f"read_file (fast path):    {t_fast:6.2f} s  {lines / t_fast:9.0f} lines/s")
    print(f"read_file (general only): {t_general:6.2f} s  {lines / t_general:9.0f} lines/s")


if __name__ == "__main__":
    main()
