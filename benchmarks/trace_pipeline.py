"""When each run of feed moves of a program is given to a worker, and fitted and planned (run by hand).

    python3 benchmarks/trace_pipeline.py PROGRAM [--jobs 2] [--machine linuxcnc_scurve]
                                         [--min-blocks 10]

Reads the program, then runs ``retime(jobs=...)`` once and prints, in seconds from the
start of retime: each task (consecutive runs of feed moves) of at least ``--min-blocks``
moves as it is submitted to the worker pool and when its segments are fitted and planned
(or when the main process took it back), when the last run was handed out, and when
planning ended.  The first retime of the process
is the one traced: the compiled kernels load inside it, as in a command-line run.
"""

from __future__ import annotations

import argparse
import time
import warnings
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--machine", default="linuxcnc_scurve")
    ap.add_argument("--min-blocks", type=int, default=10)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from jerkpost.postproc import api
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    limits = merge_limits(load_profile(resolve_profile_path(a.machine)))
    program = api.read_program_input(Path(a.program))
    t0 = [0.0]

    def now() -> float:
        return time.perf_counter() - t0[0]

    send, results = api._Planning._send, api._Planning.results

    def traced_send(self, items):
        send(self, items)
        k = len(self.tasks) - 1
        fut = self.futures.get(k)
        n = sum(len(w.blocks) for w in items)
        if fut is not None and n >= a.min_blocks:
            sent = now()
            fut.add_done_callback(lambda f, k=k, n=n, runs=len(items), sent=sent: print(
                f"task {k:4d}: {runs:4d} runs, {n:6d} blocks, to the pool at {sent:6.2f}, "
                f"{'taken back' if f.cancelled() else 'fitted and planned'} at {now():6.2f}", flush=True))

    def traced_results(self, progress):
        print(f"every run handed out at {now():6.2f}", flush=True)
        out = results(self, progress)
        print(f"planning done at {now():6.2f}", flush=True)
        return out

    api._Planning._send, api._Planning.results = traced_send, traced_results
    t0[0] = time.perf_counter()
    job = api.retime(program, limits, jobs=a.jobs)
    print(f"retime {now():.2f} s for {job.duration:.1f} s of motion, {len(job.segments)} segments, jobs {a.jobs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
