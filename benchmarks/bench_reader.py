"""Time the G-code reader (run by hand).

    python3 benchmarks/bench_reader.py [--blocks 100000] [--repeat 3] [--loop-lines 100000]

1. The 100,000-block surfacing program (gen_surface_program.py, seeded, no parameters):
   read_file with and without the plain-G0/G1 fast path.
2. A program that runs ``--loop-lines`` lines through a parameterised subroutine called
   from a while loop (:func:`looped_program`): every line evaluates parameters and
   expressions.

Prints the best wall time of ``--repeat`` runs and the lines per second.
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
    """Best wall time and best CPU time (time.process_time) of ``repeat`` reads."""
    best = cpu = float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        program = gcode_reader.read_file(path)
        best = min(best, time.perf_counter() - t0)
        cpu = min(cpu, time.process_time() - c0)
    global LAST_CPU
    LAST_CPU = cpu
    return best, program


LAST_CPU = float("nan")


#: lines the subroutine body runs per call (with the loop's own lines: see looped_program)
SUB_BODY = 8


def looped_program(lines: int) -> str:
    """A zig-zag pocket: a while loop calling o<pass> (8 parameterised lines) until
    ``lines`` lines have run (10 per pass: 8 in the subroutine, the call, the loop)."""
    passes = max(1, lines // (SUB_BODY + 2))
    return "\n".join([
        "G21 G90 G17 G64 P0.01",
        "G0 X0 Y0 Z5",
        "o<pass> sub",
        "  #<y> = [#1 * #2]",
        "  #<x1> = [#3 * [#1 MOD 2]]",
        "  #<x0> = [#3 - #<x1>]",
        "  G1 Z[-#4 - 0.001 * #1] F[#5]",
        "  G1 X#<x1> Y#<y>",
        "  G1 Y[#<y> + #2 / 2]",
        "  G1 X[#<x0> + SIN[#1 * 3] * 0.1]",
        "  G0 Z[#4 + 1]",
        "o<pass> endsub",
        "#10 = 0",
        f"o1 while [#10 LT {passes}]",
        "  o<pass> call [#10] [0.5] [40] [1] [1200]",
        "  #10 = [#10 + 1]",
        "o1 endwhile",
        "M2",
    ]) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--loop-lines", type=int, default=100_000)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "surface.ngc")
        gen_surface_program.write(path, args.blocks)
        with open(path) as fh:
            lines = sum(1 for _ in fh)
        t_fast, program = best_time(path, args.repeat)
        c_fast = LAST_CPU
        loop_path = os.path.join(tmp, "looped.ngc")
        with open(loop_path, "w") as fh:
            fh.write(looped_program(args.loop_lines))
        t_loop, looped = best_time(loop_path, args.repeat) if hasattr(gcode_reader, "ReadOptions") \
            else (float("nan"), None)
        c_loop = LAST_CPU
        fast = gcode_reader._Reader._fast
        gcode_reader._Reader._fast = lambda self, src, m: False
        try:
            t_general, _ = best_time(path, args.repeat)
        finally:
            gcode_reader._Reader._fast = fast
    print(f"{lines} lines, {len(program.motions)} motions, {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.1f}")
    print(f"read_file (fast path):    {t_fast:6.2f} s  {lines / t_fast:9.0f} lines/s  (CPU {c_fast:.2f} s)")
    print(f"read_file (general only): {t_general:6.2f} s  {lines / t_general:9.0f} lines/s")
    if looped is not None:
        ran = (args.loop_lines // (SUB_BODY + 2)) * (SUB_BODY + 2)
        print(f"looped subroutine:        {t_loop:6.2f} s  {ran / t_loop:9.0f} lines/s  (CPU {c_loop:.2f} s; "
              f"{ran} lines run, {len(looped.motions)} motions)")


if __name__ == "__main__":
    main()
