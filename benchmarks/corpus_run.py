"""Run every program of a corpus of real G-code (default: ``../shared/corpus`` next to the
repository, programs written by others) as a user would, and check what comes out.

    python3 benchmarks/corpus_run.py [--timeout 600] [--machine linuxcnc_scurve] [FILES...]

For each program: ``jerkpost FILE -o OUT.ngc --report OUT.json`` (re-fed G-code,
mode blocks), then ``jerkpost FILE -o OUT.npy`` (the stream) and ``jerkpost verify
OUT.npy --program FILE`` (limits from positions, rest at the ends, deviation from the
programmed path), and ``rs274 -g OUT.ngc`` when rs274 is installed.  Prints one line per
program: refused (exit 2, with jerkpost's FILE:LINE message), ok (with the planned and
programmed cycle times and the verify verdict), ERROR (exit 1) or TIMEOUT.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CORPUS = REPO.parent / "shared" / "corpus"


def _jerkpost(args, timeout):
    cmd = [sys.executable, "-W", "ignore", "-m", "jerkpost.postproc.cli", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=REPO)


def run_one(path: Path, machine: str, timeout: float, tmp: Path) -> str:
    name = path.name
    out = tmp / (path.stem + ".ngc")
    rep = tmp / (path.stem + ".json")
    t0 = time.perf_counter()
    try:
        p = _jerkpost([path, "-o", out, "--machine", machine, "--report", rep, "-q"], timeout)
    except subprocess.TimeoutExpired:
        return f"{name}: TIMEOUT after {timeout:.0f} s (G-code)"
    wall = time.perf_counter() - t0
    if p.returncode == 2:
        return f"{name}: refused: {p.stderr.strip().splitlines()[-1]}"
    if p.returncode != 0:
        return f"{name}: ERROR (exit {p.returncode}): {p.stderr.strip().splitlines()[-1][:300]}"
    r = json.loads(rep.read_text())
    ct = r["cycle_time"]
    bound = f", lower bound {ct['T_lower_s']:.4g} s (gap {ct['gap']:.4f})" if ct.get("gap") else ""
    parts = [f"{name}: ok in {wall:.1f} s: planned {ct['planned_s']:.4g} s{bound}, programmed {ct['programmed_s']:.4g} s, "
             f"{r['segments']['feed']} feed + {r['segments']['rapid']} rapid segments, "
             f"max deviation {r['max_deviation']['mm']:.3g} mm"]
    if shutil.which("rs274"):
        g = subprocess.run(["rs274", "-g", str(out)], capture_output=True, text=True, timeout=300)
        bad = [ln for ln in (g.stdout + g.stderr).splitlines() if ln.strip() and "N....." not in ln
               and ln.strip() != "executing"]
        parts.append("rs274 accepts" if g.returncode == 0 and not bad else f"rs274: {bad[:1]}")
    npy = tmp / (path.stem + ".npy")
    try:
        s = _jerkpost([path, "-o", npy, "--machine", machine, "-q"], timeout)
    except subprocess.TimeoutExpired:
        return "; ".join(parts + ["stream TIMEOUT"])
    if s.returncode != 0:
        parts.append(f"stream refused: {s.stderr.strip().splitlines()[-1]}")
        return "; ".join(parts)
    v = _jerkpost(["verify", npy, "--machine", machine, "--program", path], timeout)
    verdict = [ln for ln in v.stdout.splitlines() if ln.startswith("verdict") or ln.startswith("largest deviation")]
    parts.append(f"verify exit {v.returncode}: {' | '.join(verdict)}")
    return "; ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--timeout", type=float, default=600)
    ap.add_argument("--machine", default="linuxcnc_scurve")
    a = ap.parse_args(argv)
    files = [Path(f) for f in a.files] or sorted(p for p in CORPUS.iterdir() if p.suffix in (".ngc", ".nc", ".gcode"))
    with tempfile.TemporaryDirectory() as tmp:
        for f in files:
            print(run_one(f, a.machine, a.timeout, Path(tmp)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
