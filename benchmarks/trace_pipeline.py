"""When each task of a program's runs of feed moves is fitted and planned, and where (run by hand).

    python3 benchmarks/trace_pipeline.py PROGRAM [--jobs 2] [--machine linuxcnc_scurve]
                                         [--min-blocks 10] [--warm]

Reads the program, then runs ``retime(jobs=...)`` once and prints, in seconds from the
start of retime, for each task (consecutive runs of feed moves) of at least
``--min-blocks`` moves: when it was submitted to the worker pool and when the worker
finished it, or when the main process started and finished it (its own tasks and those
it took back); then when every run was handed out and when planning ended.  A worker's
idle gap is the time from one of its tasks finishing to the next one's submission.  The
first retime of the process is the one traced (the compiled kernels load inside it, as
in a command-line run), unless ``--warm`` plans a small curved program first.  Runs with
any checkout's interpreter that has jerkpost installed, to trace that tree.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("program")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--machine", default="linuxcnc_scurve")
    ap.add_argument("--min-blocks", type=int, default=10)
    ap.add_argument("--warm", action="store_true", help="plan a small curved program first (kernels loaded)")
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    from jerkpost.postproc import api
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    limits = merge_limits(load_profile(resolve_profile_path(a.machine)))
    from jerkpost.postproc import collector

    with collector.paused(freeze=True):  # as the command line reads (cli.plan_job)
        program = api.read_program_input(Path(a.program))
    t0 = [0.0]

    def now() -> float:
        return time.perf_counter() - t0[0]

    feed, here, results = api._Planning._feed_pool, api._Planning._here, api._Planning.results
    fit_and_plan, main_pid, tracing = api._fit_and_plan, os.getpid(), [False]

    def traced_fit_and_plan(item, limits, options):
        # in a worker (forked after this is set: the same clock, perf_counter being
        # system-wide): when it ends a run, before its result travels back
        out = fit_and_plan(item, limits, options)
        if tracing[0] and os.getpid() != main_pid and len(item.blocks) >= a.min_blocks:
            print(f"      {len(item.blocks):6d} blocks fitted and planned in the worker by {now():6.3f}", flush=True)
        return out

    def blocks_of(self, k) -> int:
        return sum(len(w.blocks) for w in self.tasks[k] if hasattr(w, "blocks"))

    def traced_feed(self):
        before = set(self.futures)
        feed(self)
        for k in sorted(set(self.futures) - before):
            fut, n = self.futures[k], blocks_of(self, k)
            if fut is None or n < a.min_blocks:
                continue
            sent = now()
            fut.add_done_callback(lambda f, k=k, n=n, sent=sent: print(
                f"task {k:4d}: {n:6d} blocks, to the pool at {sent:6.3f}, done by the worker at {now():6.3f}",
                flush=True))

    def traced_here(self, k):
        start = now()
        out = here(self, k)
        n = blocks_of(self, k)
        if n >= a.min_blocks:
            print(f"task {k:4d}: {n:6d} blocks, in the main process {start:6.3f} - {now():6.3f}", flush=True)
        return out

    def traced_results(self, progress):
        if tracing[0]:
            print(f"every run handed out at {now():6.3f}", flush=True)
        out = results(self, progress)
        if tracing[0]:
            print(f"planning done at {now():6.3f}", flush=True)
        return out

    api._Planning._feed_pool, api._Planning._here, api._Planning.results = traced_feed, traced_here, traced_results
    api._fit_and_plan = traced_fit_and_plan
    if a.warm:
        api.retime(api.read_program_input("G21 G90\nG0 X0 Y0 Z0\nG2 X10 Y0 I5 J0 F3000\nG1 X20 Y5\nM2\n",
                                          "warm-up.ngc"), limits, jobs=1)
    tracing[0] = True
    t0[0] = time.perf_counter()
    job = api.retime(program, limits, jobs=a.jobs)
    print(f"retime {now():.2f} s for {job.duration:.1f} s of motion, {len(job.segments)} segments, jobs {a.jobs}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
