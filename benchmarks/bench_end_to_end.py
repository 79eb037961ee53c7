"""End-to-end benchmarks of the command line's work (run by hand; figures in docs/results/).

    python3 benchmarks/bench_end_to_end.py                 # both parts
    python3 benchmarks/bench_end_to_end.py gcode [--blocks 100000] [--jobs 2]
    python3 benchmarks/bench_end_to_end.py stream [--hours 1]

gcode   the 100,000-block surfacing program (benchmarks/gen_surface_program.py, seed
        1234) read, fitted, planned (``--machine linuxcnc_scurve``) and written as
        re-fed G-code; targets: under 30 s wall, planned motion >= 100 x faster than the
        machine runs it (ratio = planned cycle time / wall time).  The self-check of
        blocks-mode G-code (the plan sampled at 1 kHz, ``self_check.check_plan``) is
        timed apart and counted in the wall time; target: under 10 % of it.
stream  a program of about ``--hours`` hours (slow zig-zag passes, F120, reversing at
        each end) streamed at 1 kHz to .npy; targets: under 30 s for the stream, peak
        memory under 2 GB.  The stream is written twice, without and with the
        self-check fed by the writer; the difference is the check's cost (target: under
        10 % of the wall time with it).

Each part runs in a fresh subprocess so that its peak resident memory (ru_maxrss) is
its own (with ``--jobs``, the largest of it and its workers).  Start-up is timed apart
first (``start_up_s``: a small curved program planned once, which imports scipy's and
numba's modules and loads the compiled kernels; the workers are forked afterwards and
inherit them), then the stages: read, fit, plan, write; the wall time is read + retime
(fit and plan) + write + self-check, start-up not included (the command line's figure,
with it, is measured by timing ``jerkpost`` itself).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))


def _peak_mb() -> float:
    """Peak resident memory (MB) of this process and, separately counted, of the
    largest worker process it waited for (``--jobs``)."""
    own = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return max(own, child) / 1024.0


def _limits():
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    return merge_limits(load_profile(resolve_profile_path("linuxcnc_scurve")))


_WARM_UP = "G21 G90 G17\nG0 X0 Y0 Z0\nG2 X10 Y0 I5 J0 F3000\nG1 X20 Y5\nG1 X30 Y0\nM2\n"


def _start_up() -> float:
    """Start-up apart (s): a small curved program read, fitted and planned once in this
    process (imports of scipy's and numba's modules, the compiled kernels' load from
    numba's cache), so that the timed stages below are the work itself.  The worker
    processes of ``--jobs`` are forked from this process afterwards and inherit what it
    loaded."""
    from jerkpost.postproc import api

    t = time.perf_counter()
    api.retime(api.read_program_input(_WARM_UP, "warm-up.ngc"), _limits(), jobs=1)
    return time.perf_counter() - t


def _timed_job(path: Path, jobs: int):
    """read, then retime (fit + plan), with stage times (s); the fit alone is timed
    apart beforehand in this process (not part of the wall time), so ``plan_s`` =
    retime - fit is the planning only with ``jobs`` 1."""
    from jerkpost.postproc import api, collector
    from jerkpost.postproc.gcode import reader as gcode_reader
    from jerkpost.postproc.geometry import toolpath

    start_up = _start_up()
    t0 = time.perf_counter()
    with collector.paused(freeze=True):  # as the command line reads (cli.plan_job)
        prog = gcode_reader.read_file(str(path))
    t1 = time.perf_counter()
    segs = toolpath.build_segments(prog, None)
    t2 = time.perf_counter()
    job = api.retime(prog, _limits(), jobs=jobs)
    t3 = time.perf_counter()
    fit = t2 - t1
    return job, {"start_up_s": start_up, "read_s": t1 - t0, "fit_s": fit, "retime_s": t3 - t2,
                 "plan_s": (t3 - t2) - fit, "segments": len(segs), "jobs": jobs}, (t1 - t0) + (t3 - t2)


def part_gcode(blocks: int, jobs: int) -> dict:
    sys.path.insert(0, str(REPO / "benchmarks"))
    import gen_surface_program

    from jerkpost.postproc.output.gcode_writer import write_gcode
    from jerkpost.postproc.verify import self_check

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "surface.ngc"
        gen_surface_program.write(str(src), blocks=blocks, seed=1234)
        job, stages, wall = _timed_job(src, jobs)
        t = time.perf_counter()
        with open(Path(tmp) / "out.ngc", "w", newline="\n") as f:
            write_gcode(job, f, "blocks")
        stages["write_s"] = time.perf_counter() - t
        t = time.perf_counter()
        check = self_check.check_plan(job)
        stages["self_check_s"] = time.perf_counter() - t
        stages["self_check_samples"] = check.samples
        wall += stages["write_s"] + stages["self_check_s"]
        stages["self_check_share"] = stages["self_check_s"] / wall
    return {
        "part": "gcode",
        "blocks": blocks,
        "wall_s": wall,
        **stages,
        "planned_cycle_s": job.duration,
        "faster_than_machine": job.duration / wall,
        "engines": sorted({p.engine for p in job.plans if p is not None}),
        "peak_rss_mb": _peak_mb(),
    }


def _zigzag_program(hours: float) -> str:
    feed = 120.0  # mm/min = 2 mm/s
    pass_len = 100.0
    n = max(1, int(round(hours * 3600 * feed / 60.0 / pass_len)))
    lines = ["(bench: slow zig-zag)", "G21 G90 G17", "G0 X0 Y0 Z0", f"G1 X0 Y0 F{feed:g}"]
    for i in range(1, n + 1):
        x = pass_len if i % 2 else 0.0
        lines.append(f"G1 X{x:g} Y{0.5 * i:g}")
    lines.append("M2")
    return "\n".join(lines) + "\n"


class _Timed:
    """A self-check that counts the time spent in it."""

    def __init__(self, check):
        self.check, self.seconds = check, 0.0

    def __getattr__(self, name):
        fn = getattr(self.check, name)

        def timed(*args):
            t = time.perf_counter()
            try:
                return fn(*args)
            finally:
                self.seconds += time.perf_counter() - t

        return timed


def part_stream(hours: float, jobs: int) -> dict:
    from jerkpost.postproc.output.stream_writer import write_stream
    from jerkpost.postproc.verify import self_check

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "zigzag.ngc"
        src.write_text(_zigzag_program(hours))
        job, stages, wall = _timed_job(src, jobs)
        out = Path(tmp) / "stream.npy"
        t = time.perf_counter()
        with open(out, "wb") as f:
            write_stream(job, f, "npy")
        plain = time.perf_counter() - t
        t = time.perf_counter()
        monitor = _Timed(self_check.for_job(job, job.options.period, "stream"))
        with open(out, "wb") as f:
            n = write_stream(job, f, "npy", monitor=monitor)
        monitor.result()
        stages["stream_s"] = time.perf_counter() - t
        stages["self_check_s"] = monitor.seconds
        stages["stream_difference_s"] = stages["stream_s"] - plain
        size = out.stat().st_size
        wall += stages["stream_s"]
        stages["self_check_share"] = stages["self_check_s"] / wall
    return {
        "part": "stream",
        "program_hours": job.duration / 3600.0,
        "samples": n,
        "npy_mb": size / 1e6,
        "wall_s": wall,
        **stages,
        "engines": sorted({p.engine for p in job.plans if p is not None}),
        "peak_rss_mb": _peak_mb(),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("part", nargs="?", choices=("gcode", "stream", "all"), default="all")
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--hours", type=float, default=1.0)
    ap.add_argument("--jobs", type=int, default=1, help="worker processes for the segments (retime(jobs=...))")
    ap.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.inner:
        import warnings

        warnings.simplefilter("ignore")
        res = part_gcode(a.blocks, a.jobs) if a.part == "gcode" else part_stream(a.hours, a.jobs)
        print(json.dumps(res))
        return 0
    parts = ("gcode", "stream") if a.part == "all" else (a.part,)
    for part in parts:
        cmd = [sys.executable, __file__, part, "--inner", "--blocks", str(a.blocks), "--hours", str(a.hours),
               "--jobs", str(a.jobs)]
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, env={**os.environ, "PYTHONWARNINGS": "ignore"})
        if p.returncode != 0:
            print(f"{part}: FAILED\n{p.stderr[-2000:]}")
            continue
        res = json.loads(p.stdout.strip().splitlines()[-1])
        print(f"{part}:")
        for k, v in res.items():
            print(f"  {k:22s} {v:.4g}" if isinstance(v, float) else f"  {k:22s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
