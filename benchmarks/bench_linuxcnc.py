"""Side by side with LinuxCNC 2.9's own trajectory planner, run headless in simulation.

    python3 benchmarks/bench_linuxcnc.py [--corpus DIR] [--traj profile|axes] [--work DIR]
                                         [--out FILE.json] [NAME...]

For each program of a short list (fixtures of this repository and a few of LinuxCNC's
tp performance programs from the corpus, default ``../shared/corpus`` next to the
repository), with the limits of the bundled ``linuxcnc_scurve`` profile:

1. LinuxCNC 2.9 runs it in simulation (tests/helpers/realtime.py: a trivkins XYZ mill,
   per axis and [TRAJ] V 300 mm/s, A 1000 mm/s^2, servo period 1 ms, no jerk limit: 2.9
   has none), its display opening the file with AXIS's own filter code (the filter is
   ``cat``: the program runs as written) and HAL's sampler recording ``axis.N.pos-cmd``
   every servo period while the program runs.  Sample numbers must run 0, 1, 2, ...
   without a gap (a gap is a lost sample).  The recording is cut to the first and last
   sample at which the position changes (the machine is not homed: NO_FORCE_HOMING, so
   there are no homing moves; the cut removes the idle periods before AUTO_RUN starts
   motion and after it ends).
2. ``jerkpost PROGRAM -o OUT.npy --machine linuxcnc_scurve`` writes the 1 kHz stream.
3. ``jerkpost verify`` checks both with the same limits (J 10,000 mm/s^3 as well) and
   ``--program`` for the deviation.

Blending: LinuxCNC gets G64 with the tolerance jerkpost uses for a program without a P
word (toolpath.DEFAULT_TOLERANCE, 0.01 mm; LinuxCNC's own default, P0, blends as far as
the segments allow): every ``G64`` without P (``G64``, ``G64 Q...``) in the copy
LinuxCNC runs becomes ``G64 P<0.01 mm in the program's units>`` (same lines), and a
program that never says G64 gets a first line ``G64 P0.01`` (RS274NGC_STARTUP_CODE did
not hold: a helix run with it deviated 0.48 mm at a corner, 0.009 mm with the line).  A
G64 P the program writes itself is kept (jerkpost reads it too).

Prints a markdown table; ``--out`` also writes the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from jerkpost.postproc.geometry.toolpath import DEFAULT_TOLERANCE  # noqa: E402
from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path  # noqa: E402
from tests.helpers.realtime import (  # noqa: E402
    SimAxis, jerkpost_command, read_recording, run_linuxcnc, sim_machine_ini,
)

CORPUS = ROOT.parent / "shared" / "corpus"
MACHINE = "linuxcnc_scurve"
LIMITS = merge_limits(load_profile(resolve_profile_path(MACHINE)))
PERIOD_NS = 1_000_000
PERIOD = PERIOD_NS * 1e-9
FIXTURES = {name: ROOT / "fixtures" / "golden" / f"{name}.ngc"
            for name in ("lines", "arcs", "helix", "splines", "nurbs", "micro")}
#: LinuxCNC tp performance programs of the corpus whose machine time is a few seconds
CORPUS_PROGRAMS = {name: f"linuxcnc__tp__performance__{name}.ngc"
                   for name in ("arc_parabolic", "circle_small_segments_ncd", "short_segments_0.001",
                                "wheels", "spiral-circular-segments")}
#: a program's own run in LinuxCNC: its machine time plus start-up, at most
LINUXCNC_TIMEOUT = 240.0
JERKPOST_TIMEOUT = 900.0
MM_PER_INCH = 25.4


@dataclass(frozen=True)
class Row:
    """One planner on one program, as ``jerkpost verify`` measured it."""

    program: str
    planner: str
    cycle_time: float
    worst_jerk: float
    worst_jerk_axis: str
    acceleration: float
    velocity: float
    jerk_window: int
    raw_jerk: float
    deviation: float | None
    ok: bool
    compute: float


# ----------------------------------------------------------------------------------
# LinuxCNC
# ----------------------------------------------------------------------------------
_UNITS = re.compile(r"G0*2([01])(?![\d.])", re.I)
_G64 = re.compile(r"G0*64(?![\d.])", re.I)
_P_WORD = re.compile(r"P\s*[-+.\d]", re.I)
_COMMENT = re.compile(r"\([^)]*\)|;.*")


def with_blend_tolerance(text: str, tolerance_mm: float) -> str:
    """``text`` with every G64 that has no P given ``P<tolerance_mm>`` in the units
    active on its line (a G20/G21 on the same line applies first, as in LinuxCNC's
    order of execution); a program without G64 gets a first line ``G64 P<tolerance_mm>``
    (the machine starts in mm), after a leading ``%`` line."""
    inch, out = False, []
    for line in text.splitlines(keepends=True):
        code = _COMMENT.sub("", line)
        for m in _UNITS.finditer(code):
            inch = m.group(1) == "0"
        p = tolerance_mm / MM_PER_INCH if inch else tolerance_mm
        if _G64.search(code) and not _P_WORD.search(code):
            line = _G64.sub(lambda m: f"{m.group(0)} P{p:.6g}", line, count=1)
        out.append(line)
    if not any(_G64.search(_COMMENT.sub("", line)) for line in out):
        at = 1 if out and out[0].strip() == "%" else 0
        out.insert(at, f"G64 P{tolerance_mm:g}\n")
    return "".join(out)


def linuxcnc_machine(folder: Path, traj: str) -> Path:
    """The simulated mill (realtime.sim_machine_ini) with the profile's V and A per axis
    (no MAX_JERK: 2.9 has no jerk limit), the filter ``cat``, and in [TRAJ] (path speed
    and acceleration caps) for ``traj`` "profile" the smallest axis V and A, for "axes"
    sqrt(3) times the largest (no path vector within the axis limits exceeds it: only
    the axis limits bind, as in jerkpost's profile, which has no path caps)."""
    axes = {a: SimAxis(float(LIMITS.velocity[k]), float(LIMITS.acceleration[k]), None) for k, a in enumerate("XYZ")}
    if traj == "profile":
        velocity, acceleration = float(min(LIMITS.velocity)), float(min(LIMITS.acceleration))
    else:
        velocity, acceleration = (float(np.sqrt(3) * max(v)) for v in (LIMITS.velocity, LIMITS.acceleration))
    ini = sim_machine_ini(folder, axes, "cat", servo_period_ns=PERIOD_NS, path_velocity=velocity)
    text = ini.read_text()
    text = text.replace("[TRAJ]\n", f"[TRAJ]\nMAX_LINEAR_ACCELERATION = {acceleration:g}\n"
                                    f"DEFAULT_LINEAR_ACCELERATION = {acceleration:g}\n", 1)
    ini.write_text(text)
    return ini


def moving_span(positions: np.ndarray) -> tuple[int, int]:
    """First and last sample index of the motion: the sample before the first change of
    position and the sample of the last change."""
    moved = np.flatnonzero(np.any(np.diff(positions, axis=0) != 0.0, axis=1))
    if moved.size == 0:
        raise SystemExit("LinuxCNC recorded no motion")
    return int(moved[0]), int(moved[-1]) + 1


def run_in_linuxcnc(program: Path, work: Path, traj: str) -> tuple[Path, float, int]:
    """Run ``program`` in LinuxCNC 2.9; the recording cut to the motion as a verify CSV,
    the wall time, the number of samples recorded."""
    work.mkdir(parents=True, exist_ok=True)
    copy = work / program.name
    copy.write_text(with_blend_tolerance(program.read_text(), DEFAULT_TOLERANCE))
    ini = linuxcnc_machine(work / "machine", traj)
    t0 = time.perf_counter()
    result = run_linuxcnc(ini, [copy], work, timeout=LINUXCNC_TIMEOUT)
    wall = time.perf_counter() - t0
    entry = result["opened"][0]
    if entry.get("exit") != 0 or "record" not in entry:
        raise SystemExit(f"{program.name}: LinuxCNC did not run it: {entry}\n{result['log']}")
    rec = read_recording(entry["record"])
    numbers = rec[:, 0].astype(np.int64)
    if not np.array_equal(numbers, np.arange(numbers.size)):
        gaps = np.flatnonzero(np.diff(numbers) != 1)
        raise SystemExit(f"{program.name}: sample numbers not consecutive (first gap after sample {numbers[gaps[0]]})")
    k0, k1 = moving_span(rec[:, 1:])
    csv = work / "linuxcnc.csv"
    with open(csv, "w") as f:
        f.write("t,x,y,z\n")
        for k in range(k0, k1 + 1):
            x, y, z = rec[k, 1:]
            f.write(f"{(k - k0) * PERIOD:.12g},{x:.6f},{y:.6f},{z:.6f}\n")  # as halsampler printed them (%f)
    return csv, wall, numbers.size


# ----------------------------------------------------------------------------------
# jerkpost and verify
# ----------------------------------------------------------------------------------
def run_jerkpost(program: Path, work: Path) -> tuple[Path, float]:
    work.mkdir(parents=True, exist_ok=True)
    out = work / "jerkpost.npy"
    t0 = time.perf_counter()
    proc = subprocess.run([*jerkpost_command(), str(program), "-o", str(out), "--machine", MACHINE, "-q"],
                          capture_output=True, text=True, timeout=JERKPOST_TIMEOUT)
    if proc.returncode != 0:
        raise SystemExit(f"{program.name}: jerkpost exit {proc.returncode}: {proc.stderr.strip()}")
    return out, time.perf_counter() - t0


def verify(stream: Path, program: Path) -> dict:
    """``jerkpost verify`` of ``stream``; its JSON report (also written next to it)."""
    report = stream.with_suffix(".verify.json")
    proc = subprocess.run([*jerkpost_command(), "verify", str(stream), "--machine", MACHINE,
                           "--program", str(program), "--json", str(report)],
                          capture_output=True, text=True, timeout=JERKPOST_TIMEOUT)
    if proc.returncode not in (0, 3):
        raise SystemExit(f"verify {stream}: exit {proc.returncode}: {proc.stderr.strip()}")
    return json.loads(report.read_text())


def raw_jerk_ratio(positions: np.ndarray) -> float:
    """Largest |third difference| / Ts^3 over the axes, over the jerk limit: the jerk of
    one servo period, unsmoothed (printed to 1e-6 mm, rounding alone can give up to
    8 * 0.5e-6 mm / Ts^3 = 4000 mm/s^3, 0.4 of the limit)."""
    jerk = np.abs(np.diff(positions, n=3, axis=0)).max(axis=0) / PERIOD**3
    return float((jerk / LIMITS.jerk[:positions.shape[1]]).max())


def stream_positions(stream: Path) -> np.ndarray:
    if stream.suffix == ".npy":
        a = np.load(stream)
        return np.column_stack([a[c] for c in "xyz"])
    return np.loadtxt(stream, delimiter=",", skiprows=1)[:, 1:]


def row(name: str, planner: str, stream: Path, report: dict, compute: float) -> Row:
    """The verify report of one stream as a table row (cycle time: the stream's duration)."""
    ext = report["extremes"]
    worst = max((e for e in ext if e["quantity"] == "jerk"), key=lambda e: e["ratio"])
    top = {q: max(e["ratio"] for e in ext if e["quantity"] == q) for q in ("acceleration", "velocity")}
    return Row(program=name, planner=planner, cycle_time=report["duration"], worst_jerk=worst["ratio"],
               worst_jerk_axis=worst["axis"], acceleration=top["acceleration"], velocity=top["velocity"],
               jerk_window=worst["window"], raw_jerk=raw_jerk_ratio(stream_positions(stream)), deviation=report.get("deviation"), ok=bool(report["ok"]),
               compute=compute)


def measure(name: str, program: Path, work: Path, traj: str) -> list[Row]:
    lc_csv, lc_wall, n = run_in_linuxcnc(program, work / "linuxcnc", traj)
    print(f"# {name}: LinuxCNC recorded {n} samples in {lc_wall:.1f} s wall", file=sys.stderr, flush=True)
    jp_npy, jp_wall = run_jerkpost(program, work / "jerkpost")
    print(f"# {name}: jerkpost planned in {jp_wall:.1f} s wall", file=sys.stderr, flush=True)
    return [row(name, "LinuxCNC 2.9", lc_csv, verify(lc_csv, program), lc_wall),
            row(name, "jerkpost", jp_npy, verify(jp_npy, program), jp_wall)]


# ----------------------------------------------------------------------------------
# the table
# ----------------------------------------------------------------------------------
def table(rows: list[Row]) -> str:
    lines = ["| program | planner | cycle time (s) | worst jerk/limit (axis) | verify's jerk window (samples each side) | "
             "raw servo-period jerk/limit | acc/limit | vel/limit | deviation (mm) | verify |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        dev = "-" if r.deviation is None else f"{r.deviation:.4f}"
        lines.append(f"| {r.program} | {r.planner} | {r.cycle_time:.3f} | {r.worst_jerk:.3g} ({r.worst_jerk_axis}) | {r.jerk_window} | "
                     f"{r.raw_jerk:.3g} | {r.acceleration:.3f} | {r.velocity:.3f} | {dev} | {'pass' if r.ok else 'FAIL'} |")
    return "\n".join(lines)


def time_ratios(rows: list[Row]) -> str:
    """Per program: both cycle times, their ratio, and the median and worst ratio."""
    by = {}
    for r in rows:
        by.setdefault(r.program, {})[r.planner] = r.cycle_time
    lines = ["| program | LinuxCNC 2.9 (s) | jerkpost (s) | jerkpost / LinuxCNC |", "|---|---:|---:|---:|"]
    ratios = []
    for name, t in by.items():
        ratios.append(t["jerkpost"] / t["LinuxCNC 2.9"])
        lines.append(f"| {name} | {t['LinuxCNC 2.9']:.3f} | {t['jerkpost']:.3f} | {ratios[-1]:.3f} |")
    lines.append(f"\nmedian ratio {np.median(ratios):.3f}, largest {max(ratios):.3f}, smallest {min(ratios):.3f}")
    return "\n".join(lines)


def programs(corpus: Path, names) -> dict:
    every = {**FIXTURES, **{n: corpus / f for n, f in CORPUS_PROGRAMS.items()}}
    unknown = [n for n in names if n not in every]
    if unknown:
        raise SystemExit(f"unknown programs {unknown}; known: {', '.join(every)}")
    chosen = {n: every[n] for n in (names or every)}
    missing = [str(p) for p in chosen.values() if not p.exists()]
    if missing:
        raise SystemExit(f"missing programs: {missing}")
    return chosen


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("names", nargs="*", help=f"programs (default all): {', '.join([*FIXTURES, *CORPUS_PROGRAMS])}")
    ap.add_argument("--corpus", type=Path, default=CORPUS)
    ap.add_argument("--out", type=Path, help="write the rows as JSON")
    ap.add_argument("--traj", choices=("profile", "axes"), default="profile",
                    help="LinuxCNC's [TRAJ] caps: the profile's axis V and A (default), or none that binds")
    ap.add_argument("--work", type=Path, help="keep the streams, recordings and reports in this folder")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-linuxcnc-") as tmp:
        work = args.work or Path(tmp)
        for name, program in programs(args.corpus, args.names).items():
            try:
                rows += measure(name, program, work / name, args.traj)
            except pytest.fail.Exception as e:  # the harness's failures (it is the tests' harness)
                raise SystemExit(f"{name}: {e}") from None
    print(table(rows))
    print()
    print(time_ratios(rows))
    if args.out:
        args.out.write_text(json.dumps([asdict(r) for r in rows], indent=1) + "\n")


if __name__ == "__main__":
    main()
