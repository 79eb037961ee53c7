"""What the cyclic garbage collector costs the main process after a large read, with the
read's objects frozen (as the command line reads) and without (run by hand).

    python3 benchmarks/bench_gc_freeze.py [--blocks 100000] [--rounds 2] [--jobs 2]

Each round runs two fresh processes, one without and one with
``collector.paused(freeze=True)`` around the read, in turn; each reads the seeded
surfacing program (gen_surface_program.py), re-times it (``linuxcnc_scurve``), writes
its re-fed G-code and runs the self-check, and records with ``gc.callbacks`` the time
of every collection of the main process, by phase and generation.  Start-up (a small
curved program planned once) comes first and is not counted.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _one(path: str, freeze: bool, jobs: int) -> dict:
    import gc
    import io
    import time

    sys.path.insert(0, str(REPO / "benchmarks"))
    from bench_end_to_end import _limits, _start_up

    from jerkpost.postproc import api, collector
    from jerkpost.postproc.gcode import reader
    from jerkpost.postproc.output.gcode_writer import write_gcode
    from jerkpost.postproc.verify import self_check

    spent: dict = {}
    phase = ["start-up"]
    began = [0.0]

    def watch(event, info):
        if event == "start":
            began[0] = time.perf_counter()
        else:
            key = f"{phase[0]} gen{info['generation']}"
            n, s = spent.get(key, (0, 0.0))
            spent[key] = (n + 1, s + time.perf_counter() - began[0])

    gc.callbacks.append(watch)
    _start_up()
    stages = {}
    t = time.perf_counter()
    phase[0] = "read"
    with collector.paused(freeze=freeze):
        prog = reader.read_file(path)
    stages["read"] = time.perf_counter() - t
    phase[0] = "retime"
    t = time.perf_counter()
    job = api.retime(prog, _limits(), jobs=jobs)
    stages["retime"] = time.perf_counter() - t
    phase[0] = "write"
    t = time.perf_counter()
    write_gcode(job, io.StringIO(), "blocks")
    stages["write"] = time.perf_counter() - t
    phase[0] = "self-check"
    t = time.perf_counter()
    self_check.check_plan(job)
    stages["self-check"] = time.perf_counter() - t
    gc.callbacks.remove(watch)
    return {"freeze": freeze, "stages": stages,
            "collections": {k: v for k, v in spent.items() if not k.startswith("start-up")}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--child", nargs=2, metavar=("PROGRAM", "FREEZE"), help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(json.dumps(_one(a.child[0], a.child[1] == "1", a.jobs)))
        return 0
    sys.path.insert(0, str(REPO / "benchmarks"))
    import gen_surface_program

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "surface.ngc"
        gen_surface_program.write(str(src), blocks=a.blocks, seed=1234)
        for r in range(a.rounds):
            for freeze in (False, True):
                out = subprocess.run([sys.executable, __file__, "--jobs", str(a.jobs), "--child", str(src),
                                      "1" if freeze else "0"], capture_output=True, text=True, check=True).stdout
                got = json.loads(out.strip().splitlines()[-1])
                total = sum(s for _, s in got["collections"].values())
                stages = ", ".join(f"{k} {v:.3f}" for k, v in got["stages"].items())
                print(f"round {r + 1}, {'frozen' if freeze else 'plain '}: collections {total:.3f} s "
                      f"({', '.join(f'{k}: {n} in {s:.3f} s' for k, (n, s) in sorted(got['collections'].items()))}); "
                      f"stages {stages}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
