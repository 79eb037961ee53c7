"""This tree's G-code reader against another checkout's, interleaved in ONE process
(run by hand; a loaded machine moves both alike).

    git worktree add /tmp/base main        # or any commit to compare with
    python3 benchmarks/bench_reader_compare.py /tmp/base [--blocks 100000] [--rounds 8]

Reads the seeded 100,000-block surfacing program (gen_surface_program.py) with both
readers in turn, ``--rounds`` times, and prints min and median CPU time
(time.process_time) of each and their ratio.  The other checkout's
``postproc/gcode`` package is loaded under another name; only its ``errors`` module is
shared with this tree.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import sys
import tempfile
import time
import types

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import gen_surface_program  # noqa: E402

import jerkpost.postproc.errors  # noqa: E402

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def load_reader(root: str, alias: str):
    pkg = types.ModuleType(alias)
    pkg.__path__ = [os.path.join(root, "postproc")]
    sys.modules[alias] = pkg
    sub = types.ModuleType(alias + ".gcode")
    sub.__path__ = [os.path.join(root, "postproc", "gcode")]
    sys.modules[alias + ".gcode"] = sub
    sys.modules[alias + ".errors"] = jerkpost.postproc.errors
    spec = importlib.util.spec_from_file_location(alias + ".gcode.reader",
                                                  os.path.join(root, "postproc", "gcode", "reader.py"))
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("baseline", help="root of the checkout to compare with")
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=8)
    a = ap.parse_args(argv)
    readers = {"baseline": load_reader(a.baseline, "_reader_baseline"), "this tree": load_reader(HERE, "_reader_here")}
    times: dict = {k: [] for k in readers}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "surface.ngc")
        gen_surface_program.write(path, a.blocks)
        for _ in range(a.rounds):
            for name, mod in readers.items():
                t0 = time.process_time()
                mod.read_file(path)
                times[name].append(time.process_time() - t0)
    print(f"{a.blocks} blocks, {a.rounds} rounds, load {os.getloadavg()[0]:.1f}")
    for name, v in times.items():
        print(f"{name:10s}: CPU min {min(v):.3f} s, median {statistics.median(v):.3f} s")
    print(f"this tree / baseline: median {statistics.median(times['this tree']) / statistics.median(times['baseline']):.3f}, "
          f"min {min(times['this tree']) / min(times['baseline']):.3f}")


if __name__ == "__main__":
    main()
