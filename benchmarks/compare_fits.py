"""This tree's curve fits against another checkout's, program by program (run by hand).

    git worktree add /tmp/base main        # or any commit to compare with
    python3 -m venv --system-site-packages /tmp/base/.venv
    /tmp/base/.venv/bin/python -m pip install --no-deps -e /tmp/base
    python3 benchmarks/compare_fits.py /tmp/base/.venv/bin/python [FILES...] [--rounds 3]

FILES default to the corpus (``../shared/corpus`` next to the repository; programs the
reader refuses are skipped) and, when it is there, ``../shared/repro/blur_torus.ngc``.
Each interpreter (the other checkout's, then this one's, alternately, ``--rounds``
times) reads every program and runs ``toolpath.build_segments`` on it in a fresh
process; the fit time is the least of the rounds (CPU time, time.process_time), after
one untimed fit of the same program (compilation and caches are start-up, not fitting).
Printed per program: both fit times and their ratio, whether the segments are the same,
how many segments' knot counts differ, the largest difference of knots (in u), of control
points (mm) and of the measured deviation both ways (mm).
"""

from __future__ import annotations

import argparse
import pickle
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
SHARED = REPO.parent / "shared"

_CHILD = textwrap.dedent("""
    import pickle, sys, time, warnings
    warnings.simplefilter("ignore")
    from jerkpost.postproc.gcode import reader
    from jerkpost.postproc.geometry import toolpath
    out = {}
    for path in sys.argv[2:]:
        try:
            prog = reader.read_file(path)
            toolpath.build_segments(prog, None)
        except Exception as exc:  # refused or failing: reported, not timed
            out[path] = repr(exc)
            continue
        t = time.process_time()
        segs = toolpath.build_segments(prog, None)
        dt = time.process_time() - t
        out[path] = (dt, [None if getattr(s, "spline", None) is None else
                          (s.spline[0], s.spline[1], s.to_program, s.from_program) for s in segs])
    pickle.dump(out, open(sys.argv[1], "wb"))
""")


def _run(python: str, files: list[str], dest: Path) -> dict:
    subprocess.run([python, "-c", _CHILD, str(dest), *files], check=True, cwd="/")
    return pickle.loads(dest.read_bytes())


def _compare(a, b):
    if isinstance(a, str) or isinstance(b, str):
        return None
    same_segments = len(a[1]) == len(b[1])
    counts_differ, dk, dc, dd = 0, 0.0, 0.0, 0.0
    if same_segments:
        for x, y in zip(a[1], b[1]):
            if x is None or y is None:
                counts_differ += (x is None) != (y is None)
                continue
            if x[0].shape != y[0].shape:
                counts_differ += 1
                continue
            dk = max(dk, float(np.abs(x[0] - y[0]).max()))
            dc = max(dc, float(np.abs(x[1] - y[1]).max()))
            dd = max(dd, abs(x[2] - y[2]), abs(x[3] - y[3]))
    return same_segments, counts_differ, dk, dc, dd


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other_python", help="the other checkout's interpreter (jerkpost installed from it)")
    ap.add_argument("files", nargs="*")
    ap.add_argument("--rounds", type=int, default=3)
    a = ap.parse_args(argv)
    files = a.files or sorted(str(p) for p in (SHARED / "corpus").glob("*") if p.suffix in (".ngc", ".nc", ".gcode"))
    torus = SHARED / "repro" / "blur_torus.ngc"
    if not a.files and torus.exists():
        files.append(str(torus))
    best = {"other": {}, "this": {}}
    kept = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(a.rounds):
            for who, python in (("other", a.other_python), ("this", sys.executable)):
                res = _run(python, files, Path(tmp) / f"{who}{r}.pkl")
                kept[who] = res
                for f, v in res.items():
                    if not isinstance(v, str):
                        best[who][f] = min(best[who].get(f, np.inf), v[0])
    print("| program | other s | this s | this / other | segments same | knot counts differing | knots max diff (u) | control points max diff mm | deviation max diff mm |")
    print("|---|---:|---:|---:|---|---:|---:|---:|---:|")
    tot = [0.0, 0.0]
    for f in files:
        c = _compare(kept["other"].get(f, "missing"), kept["this"].get(f, "missing"))
        name = Path(f).name
        if c is None:
            print(f"| {name} | - | - | - | refused or failed | | | | |")
            continue
        o, t = best["other"][f], best["this"][f]
        tot[0] += o
        tot[1] += t
        print(f"| {name} | {o:.3f} | {t:.3f} | {t / o if o > 0 else float('nan'):.2f} | {'yes' if c[0] else 'NO'} | "
              f"{c[1]} | {c[2]:.2g} | {c[3]:.2g} | {c[4]:.2g} |")
    print(f"| all | {tot[0]:.2f} | {tot[1]:.2f} | {tot[1] / tot[0]:.2f} | | | | | |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
