"""cProfile of ``retime`` on one program (run by hand): where its planning time goes.

    python3 benchmarks/profile_retime.py PROGRAM [--machine linuxcnc_scurve] [--top 25]
                                         [--sort cumulative|tottime]

Reads the program, plans it once untimed (start-up: imports, the compiled kernels), then
profiles a second ``retime`` (``--jobs 1``: one process, so that the profile sees the
planning) and prints the total and the top functions.  Runs with any checkout's
interpreter that has jerkpost installed (``/path/to/checkout/.venv/bin/python
benchmarks/profile_retime.py ...``) to profile that tree.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import warnings
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program")
    ap.add_argument("--machine", default="linuxcnc_scurve")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--sort", default="cumulative", choices=("cumulative", "tottime"))
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from jerkpost.postproc.api import retime
    from jerkpost.postproc.gcode import reader
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    limits = merge_limits(load_profile(resolve_profile_path(a.machine)))
    program = reader.read_file(Path(a.program))
    retime(program, limits, jobs=1)
    prof = cProfile.Profile()
    prof.enable()
    retime(program, limits, jobs=1)
    prof.disable()
    pstats.Stats(prof).sort_stats(a.sort).print_stats(a.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
