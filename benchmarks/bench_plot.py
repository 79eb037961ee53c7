"""How long the plot of a long program takes to render (run by hand; figures in
docs/results/plot.md).

    python3 benchmarks/bench_plot.py [--program surface|zigzag] [--hours 2] [--blocks 100000]
                                     [--repeat 3] [--png FILE]

surface  the 100,000-block surfacing raster of ``gen_surface_program.py`` (seed 1234) with
         its feed lowered so that it runs about ``--hours`` hours: a 3-D program with
         helical turn-arounds, sharp step-overs and rapids;
zigzag   the slow zig-zag of ``bench_end_to_end.py stream`` (F120, 100 mm passes reversing
         at each end) of about ``--hours`` hours.

The program is planned once (``--machine linuxcnc_scurve``); then ``write_plot`` is timed
``--repeat`` times, split into sampling (``collect``) and the whole plot, and the medians are
printed.  Target: a 2-hour program in seconds.
"""

from __future__ import annotations

import argparse
import io
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "benchmarks"))


def _program(path: Path, blocks: int, hours: float) -> float:
    """Write the program; its feed (mm/min), chosen from the length of its feed moves
    (a half-circle turn-around counted as pi / 2 its chord)."""
    import numpy as np

    import gen_surface_program as gen

    gen.write(str(path), blocks=blocks, seed=1234)
    moves = gen.moves(blocks, 1234)
    pts = np.array([m[1:4] for m in moves], dtype=float)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    kind = [m[0] for m in moves[1:]]
    length = sum(d * (np.pi / 2 if k in ("G2", "G3") else 1.0) for d, k in zip(step, kind) if k != "G0")
    feed = length / (hours * 3600.0) * 60.0
    text = path.read_text()
    path.write_text(text.replace(f"F{gen.FEED:.0f}", f"F{feed:.4g}", 1))
    return feed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--program", choices=("surface", "zigzag"), default="surface")
    ap.add_argument("--hours", type=float, default=2.0)
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--png", default=None, help="also save the figure here")
    a = ap.parse_args(argv)

    from jerkpost.postproc.api import retime
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path
    from jerkpost.postproc.output.plot import collect, make_figure

    prof = load_profile(resolve_profile_path("linuxcnc_scurve"))
    with tempfile.TemporaryDirectory() as tmp:
        if a.program == "surface":
            src = Path(tmp) / "surface_slow.ngc"
            feed = _program(src, a.blocks, a.hours)
        else:
            from bench_end_to_end import _zigzag_program

            src = Path(tmp) / "zigzag.ngc"
            src.write_text(_zigzag_program(a.hours))
            feed = 120.0
        t = time.perf_counter()
        job = retime(src, merge_limits(prof), machine=prof.name)
        plan_s = time.perf_counter() - t
    runs = []
    for _ in range(a.repeat):
        t0 = time.perf_counter()
        d = collect(job)
        t1 = time.perf_counter()
        fig = make_figure(job)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", metadata={"Software": None})
        t2 = time.perf_counter()
        runs.append({"collect_s": t1 - t0, "plot_s": t2 - t1})
    if a.png:
        Path(a.png).write_bytes(buf.getvalue())
    out = {
        "program_hours": job.duration / 3600.0,
        "program": a.program,
        "blocks": len(job.program.blocks),
        "feed_mm_min": feed,
        "plan_s": plan_s,
        "plan_pieces": int(sum(len(p.pieces) for p in job.plans if p is not None)),
        "path_points": int(d.path.shape[0]),
        "collect_s_median": statistics.median(r["collect_s"] for r in runs),
        "write_plot_s_median": statistics.median(r["plot_s"] for r in runs),
        "runs": runs,
    }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
