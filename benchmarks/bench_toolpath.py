"""Benchmark of the geometry stage on the generated 3D-surfacing program.

    python3 benchmarks/bench_toolpath.py [--blocks 100000] [--seed 1234] [--tolerance 0.01]
                                        [--file PATH]   # default: a temporary file

Generates the program (``gen_surface_program``), then times each stage separately:

- read    : ``jerkpost.postproc.gcode.reader.read_file`` (skipped, with a note, if the reader is
            not there yet; the Program is then built directly from the generator's moves);
- segment+fit : ``jerkpost.postproc.geometry.toolpath.build_segments`` (splitting, sampling, corner blends,
            fitting with its own dense both-ways verification inside);
- verify  : an independent re-measurement of the deviation of every feed segment,
            curve -> program and program -> curve, at the dense step, plus C2 jumps.

Reports wall and CPU times (the machine is shared: CPU time is what this process
used), knot count vs vertex count, the largest deviation both ways, and peak memory:
the process's max RSS (``resource.getrusage``), and with ``--tracemalloc`` the traced
peak of Python allocations (tracemalloc slows the pure-Python reader a lot, so it is
off by default).
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
import tracemalloc

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import gen_surface_program as gen  # noqa: E402

from jerkpost.postproc.geometry import toolpath  # noqa: E402
from jerkpost.postproc.gcode.program import Arc, Line, Modal, Motion, Program, Source, Verbatim  # noqa: E402


def program_from_moves(mv, name="surface.ngc") -> Program:
    """The generator's moves as a Program, without the reader (feed F1500 mm/min)."""
    modal = Modal()
    feed = gen.FEED / 60.0
    blocks = []
    pos = np.zeros(3)
    for k, m in enumerate(mv):
        src = Source(name, k + 5, "")
        end = np.array(m[1:4], dtype=float)
        if m[0] in ("G0", "G1"):
            kind = "rapid" if m[0] == "G0" else "line"
            blocks.append(Motion(kind, Line(pos, end), None if kind == "rapid" else feed, src, modal))
        else:
            centre = np.array([pos[0] + m[4], pos[1] + m[5], 0.0])
            r0 = float(np.hypot(*(pos[:2] - centre[:2])))
            r1 = float(np.hypot(*(end[:2] - centre[:2])))
            th0 = float(np.arctan2(pos[1] - centre[1], pos[0] - centre[0]))
            th1 = float(np.arctan2(end[1] - centre[1], end[0] - centre[0]))
            sweep = th1 - th0
            if m[0] == "G3" and sweep <= 0:
                sweep += 2 * np.pi
            if m[0] == "G2" and sweep >= 0:
                sweep -= 2 * np.pi
            blocks.append(Motion("arc", Arc(pos, end, centre, 17, sweep, r0, r1, th0, 1 if m[0] == "G3" else -1),
                                 feed, src, modal))
        pos = end
    blocks.append(Verbatim("stop", Source(name, len(mv) + 5, "M2"), modal))
    return Program(name, tuple(blocks))


def _program_samples(blocks, step):
    out = []
    for m in blocks:
        g = m.geometry
        L = float(np.sum(np.linalg.norm(np.diff(g.control, axis=0), axis=1))) if hasattr(g, "control") else g.length
        n = max(2, int(np.ceil(L / step)) + 1)
        out.append(g.evaluate(np.linspace(0.0, 1.0, n)))
    return np.concatenate(out)


def verify(segments, chunk=2000, margin=3):
    """Independent dense re-measurement: nearest-neighbour distances (scipy cKDTree)
    between samples of the EXACT programmed geometry and of the fitted path, both
    ``tol / 10`` apart, so each distance overestimates by at most tol / 20.  Done per
    window of ``chunk`` blocks (with ``margin`` blocks either side) to bound memory.
    Also the largest jumps of r, r', r'' at the knots, relative to max |r^(nu)|."""
    from scipy.spatial import cKDTree

    worst_out = worst_in = 0.0
    worst_rel = 0.0
    jumps = np.zeros(3)
    for seg in segments:
        if not isinstance(seg, toolpath.Segment) or seg.kind != "feed":
            continue
        tol = seg.tolerance
        step = tol / 10.0
        n_b = len(seg.blocks)
        bu = seg.block_u
        length = seg.path.length()
        for a in range(0, n_b, chunk):
            b = min(n_b, a + chunk)
            a0, b0 = max(0, a - margin), min(n_b, b + margin)
            prog_in = _program_samples(seg.blocks[a:b], step)
            prog_wide = _program_samples(seg.blocks[a0:b0], step)

            def curve(u0, u1):
                n = max(2, int(np.ceil(1.5 * (u1 - u0) * length / step)) + 1)
                return seg.path(np.linspace(u0, u1, n))

            c_in = curve(bu[a], bu[b])
            c_wide = curve(bu[a0], bu[b0])
            d_out = cKDTree(prog_wide).query(c_in)[0].max()  # curve -> program
            d_in = cKDTree(c_wide).query(prog_in)[0].max()  # program -> curve
            worst_out, worst_in = max(worst_out, d_out), max(worst_in, d_in)
            worst_rel = max(worst_rel, max(d_out, d_in) / tol)
        if seg.path.knots.size:
            u = np.linspace(0, 1, 100001)
            for nu in range(3):
                scale = np.abs(seg.path(u, nu)).max()
                jumps[nu] = max(jumps[nu], seg.path.continuity_jumps(nu).max() / scale)
    return worst_out, worst_in, worst_rel, jumps


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=1234)
    ap.add_argument("--tolerance", type=float, default=None)
    ap.add_argument("--file", default=None)
    ap.add_argument("--no-verify", action="store_true")
    ap.add_argument("--tracemalloc", action="store_true")
    a = ap.parse_args(argv)

    path = a.file or os.path.join(tempfile.mkdtemp(prefix="jerkpost-bench-"), "surface.ngc")
    t = time.perf_counter()
    n = gen.write(path, a.blocks, a.seed)
    print(f"generated {n} motion blocks -> {path} in {time.perf_counter() - t:.2f} s")

    if a.tracemalloc:
        tracemalloc.start()
    read_time = None
    try:
        from jerkpost.postproc.gcode import reader as gcode_reader  # noqa: F401
    except ImportError:
        gcode_reader = None
    if gcode_reader is not None:
        t, c = time.perf_counter(), time.process_time()
        prog = gcode_reader.read_file(path)
        read_time, read_cpu = time.perf_counter() - t, time.process_time() - c
        print(f"read      {read_time:7.2f} s wall {read_cpu:6.2f} s CPU  ({len(prog.blocks)} blocks, "
              "gcode_reader.read_file)")
    else:
        t = time.perf_counter()
        prog = program_from_moves(gen.moves(a.blocks, a.seed), os.path.basename(path))
        print(f"read      (jerkpost.postproc.gcode.reader not available yet; Program built directly in "
              f"{time.perf_counter() - t:.2f} s)")
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t, c = time.perf_counter(), time.process_time()
    segs = toolpath.build_segments(prog, a.tolerance)
    fit_time, fit_cpu = time.perf_counter() - t, time.process_time() - c
    rss_fit = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    peak = None
    if a.tracemalloc:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
    feeds = [s for s in segs if isinstance(s, toolpath.Segment) and s.kind == "feed"]
    rapids = [s for s in segs if isinstance(s, toolpath.Segment) and s.kind == "rapid"]
    n_motion = sum(len(s.blocks) for s in feeds)
    knots = sum(s.path.knots.size for s in feeds)
    pieces = sum(s.path.n_pieces for s in feeds)
    dev_out = max(s.to_program for s in feeds)
    dev_in = max(s.from_program for s in feeds)
    print(f"segment+fit {fit_time:5.2f} s wall {fit_cpu:6.2f} s CPU  ({len(feeds)} feed segments, {len(rapids)} rapids, "
          f"{sum(isinstance(s, toolpath.Pause) for s in segs)} pauses)")
    print(f"knots     {knots} interior knots ({pieces} pieces) for {n_motion} feed blocks "
          f"({n_motion / max(pieces, 1):.1f} blocks per piece)")
    print(f"deviation (fit's own check) curve->program {dev_out * 1e3:.2f} um, "
          f"program->curve {dev_in * 1e3:.2f} um (tolerance {feeds[0].tolerance * 1e3:.1f} um)")
    lo = hi = 1.0
    for sg in feeds:
        u = np.linspace(0.0, 1.0, 200001)
        sp = np.linalg.norm(sg.path(u, 1), axis=1) / sg.path.length()
        lo, hi = min(lo, sp.min()), max(hi, sp.max())
    print(f"speed     |r'(u)| / length in [{lo:.2f}, {hi:.2f}] over all feed segments")
    if read_time is not None:
        print(f"read+fit  {read_time + fit_time:7.2f} s wall {read_cpu + fit_cpu:6.2f} s CPU")
    print(f"max RSS after read {rss_before:.0f} MiB, after fit {rss_fit:.0f} MiB")
    if peak is not None:
        print(f"peak Python memory (tracemalloc) {peak / 2**20:.0f} MiB")
    if not a.no_verify:
        t, c = time.perf_counter(), time.process_time()
        vo, vi, rel, jumps = verify(segs)
        print(f"verify    {time.perf_counter() - t:7.2f} s wall {time.process_time() - c:6.2f} s CPU  independent: curve->program {vo * 1e3:.2f} um, "
              f"program->curve {vi * 1e3:.2f} um (max {rel:.3f} tolerances; sampling adds <= tol/20); "
              f"C2 jumps at knots relative to max |r^(nu)|: r {jumps[0]:.1e}, r' {jumps[1]:.1e}, "
              f"r'' {jumps[2]:.1e}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"max RSS   {rss:.0f} MiB")


if __name__ == "__main__":
    main()
