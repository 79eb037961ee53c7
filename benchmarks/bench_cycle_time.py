"""Planned cycle time and stops of every corpus program, for a before/after comparison.

    python3 benchmarks/bench_cycle_time.py [--corpus DIR] [--machine linuxcnc_scurve]
        [--timeout 900] [--json OUT.json] [FILES...]
    python3 benchmarks/bench_cycle_time.py --compare BEFORE.json AFTER.json [--markdown]

Each program is re-timed through the library call (``jerkpost.retime``, default options,
the machine profile's limits) in its own process.  Per program it records the planned
cycle time, the feed and rapid segments, the stops (every motion segment runs from rest
to rest: the machine is at rest between any two of them, so stops = segments - 1), the
largest deviation from the programmed path and the wall time.  Programs the reader
refuses are listed with its message.  ``--compare`` prints the table of two such runs.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CORPUS = REPO.parent / "shared" / "corpus"


def measure(path: str, machine: str) -> dict:
    """One program, in this process."""
    from jerkpost import InputError, retime
    from jerkpost.postproc.geometry.toolpath import Segment
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    limits = merge_limits(load_profile(resolve_profile_path(machine)))
    t0 = time.perf_counter()
    try:
        job = retime(Path(path), limits)
    except InputError as e:
        return {"program": Path(path).name, "refused": str(e)}
    segs = [s for s in job.segments if isinstance(s, Segment)]
    feed = [s for s in segs if s.kind == "feed"]
    return {
        "program": Path(path).name,
        "cycle_s": job.duration,
        "feed_segments": len(feed),
        "rapid_segments": len(segs) - len(feed),
        "stops": max(len(segs) - 1, 0),
        "deviation_mm": max((s.deviation for s in feed), default=0.0),
        "wall_s": time.perf_counter() - t0,
    }


def run_all(files, machine: str, timeout: float) -> list[dict]:
    out = []
    for f in files:
        cmd = [sys.executable, "-W", "ignore", __file__, "--one", str(f), "--machine", machine]
        try:
            p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=REPO)
        except subprocess.TimeoutExpired:
            row = {"program": Path(f).name, "error": f"timeout after {timeout:.0f} s"}
        else:
            if p.returncode == 0:
                row = json.loads(p.stdout.strip().splitlines()[-1])
            else:
                row = {"program": Path(f).name, "error": (p.stderr.strip().splitlines() or ["?"])[-1][:300]}
        print(json.dumps(row), flush=True)
        out.append(row)
    return out


def compare(before: list[dict], after: list[dict], markdown: bool) -> str:
    b = {r["program"]: r for r in before}
    rows = []
    head = ("program", "cycle before (s)", "cycle after (s)", "after/before", "stops before", "stops after",
            "deviation after (mm)")
    for r in after:
        o = b.get(r["program"], {})
        if "cycle_s" not in r or "cycle_s" not in o:
            continue
        rows.append((r["program"], f"{o['cycle_s']:.4f}", f"{r['cycle_s']:.4f}", f"{r['cycle_s'] / o['cycle_s']:.4f}",
                     str(o["stops"]), str(r["stops"]), f"{r['deviation_mm']:.4g}"))
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(x) + " |" for x in rows]
        return "\n".join(lines)
    return "\n".join("  ".join(x) for x in [head, *rows])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--corpus", default=str(CORPUS))
    ap.add_argument("--machine", default="linuxcnc_scurve")
    ap.add_argument("--timeout", type=float, default=900)
    ap.add_argument("--json", default=None)
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--compare", nargs=2, default=None)
    ap.add_argument("--markdown", action="store_true")
    a = ap.parse_args(argv)
    if a.one:
        print(json.dumps(measure(a.one, a.machine)))
        return 0
    if a.compare:
        before, after = (json.loads(Path(p).read_text()) for p in a.compare)
        print(compare(before, after, a.markdown))
        return 0
    files = a.files or sorted(str(p) for p in Path(a.corpus).iterdir() if p.suffix in (".ngc", ".nc", ".gcode"))
    rows = run_all(files, a.machine, a.timeout)
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
