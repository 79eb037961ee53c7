"""jerkpost against the tangential S-curve baseline, side by side.

    python3 benchmarks/compare.py [--out benchmarks/results] [--only NAME ...] [--no-reference]

For each program, with the same limits and the same fitted geometry
(``jerkpost.postproc.geometry.toolpath.build_segments``: same corner blends, same tolerance, same stops):

1. jerkpost (``jerkpost.postproc.api.retime``) and the baseline
   (``benchmarks/baselines/tangential_scurve.py``) each plan the program;
2. each plan goes through the same stream writer (``jerkpost.postproc.output.stream_writer``, .npy at
   Ts = 1 ms) and is checked by ``jerkpost verify`` (``jerkpost.postproc.verify.check.verify_stream``,
   with the program for the deviation from the programmed path);
3. the table shows cycle time, the largest |jerk| / limit, |acceleration| / limit and
   |velocity| / limit over the axes as verify measured them, the deviation from the
   programmed path, and compute time; for small programs also T_plan / T_reference,
   the reference optimum of ``benchmarks/reference_optimum.py`` (direct transcription
   with CasADi/IPOPT, Richardson-extrapolated) summed over the feed segments.

Writes ``OUT/compare.md`` (the table), ``OUT/compare.json`` and
``OUT/butterfly_speed.png`` (path speed against time for both planners on the butterfly).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks" / "baselines"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from jerkpost.planner.limits import AxisLimits  # noqa: E402
from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path  # noqa: E402

CORPUS = ROOT.parent / "shared" / "corpus"
PERIOD = 0.001
#: table rows: jerkpost, the baseline cut at every block (acceleration zero at each block
#: boundary), and the idealised baseline that runs tangent block chains as one curve
PLANNERS = ("jerkpost", "baseline", "baseline-merged")

PAPER_LIMITS = AxisLimits(jerk=[1.0, 1.0, 1.0])


def _machine(name: str) -> AxisLimits:
    return merge_limits(load_profile(resolve_profile_path(name)))


CIRCLE = """(jerkpost benchmark: a full circle of radius 10 mm at 3000 mm/min)
G21 G17 G90
G0 X10 Y0 Z0
G2 X10 Y0 I-10 J0 F3000
M2
"""


def cases(tmp: Path):
    """(name, program file, limits, limits label, want reference)."""
    circle = tmp / "circle.ngc"
    circle.write_text(CIRCLE)
    surface = tmp / "surface_100k.ngc"
    butterfly = CORPUS / "linuxcnc__nc_files__nurbs__G6__Curva_Farfalla_n1.ngc"
    # the same curve with its cutting feed overridden to 6000 mm/min (as a feed override
    # would), so that the machine's limits rather than the feed set the speed
    fast_butterfly = tmp / "butterfly_F6000.ngc"
    fast_butterfly.write_text(butterfly.read_text().replace("F290", "F6000"))
    mill = "linuxcnc_scurve"
    return [
        ("paper example", ROOT / "fixtures/paper/paper_example.ngc", PAPER_LIMITS, "J = 1 (paper)", True),
        ("circle R10 F3000", circle, _machine(mill), mill, True),
        ("butterfly NURBS (F290 as programmed)", butterfly, _machine(mill), mill, False),
        ("butterfly NURBS at F6000", fast_butterfly, _machine(mill), mill, False),
        ("circle, 10k segments", CORPUS / "linuxcnc__tp__performance__circle_small_segments_ncd.ngc", _machine(mill), mill, False),
        ("short segments 0.001", CORPUS / "linuxcnc__tp__performance__short_segments_0.001.ngc", _machine(mill), mill, False),
        ("CAMotics wave (3D)", CORPUS / "camotics__wave__wave.gcode", _machine(mill), mill, False),
        ("surface, 100k blocks", surface, _machine(mill), mill, False),
    ]


def _ensure_surface(path: Path) -> None:
    if path.exists():
        return
    import subprocess

    subprocess.run([sys.executable, str(ROOT / "benchmarks/gen_surface_program.py"), str(path)], check=True)


def _verify(job, program, limits, tmp: Path, tag: str):
    from jerkpost.postproc.output.stream_writer import write_stream
    from jerkpost.postproc.verify.check import read_stream, verify_stream

    f = tmp / f"{tag}.npy"
    with open(f, "wb") as out:
        write_stream(job, out, fmt="npy", columns=("line",), period=PERIOD)
    t0 = time.perf_counter()
    rep = verify_stream(read_stream(str(f)), limits, program=program)
    return rep, time.perf_counter() - t0


def _feed_time(job) -> float:
    return sum(p.duration for s, p in zip(job.segments, job.plans) if p is not None and s.kind == "feed")


def _reference(segments, limits) -> tuple[float, float]:
    from jerkpost.postproc.geometry import toolpath
    from reference_optimum import extrapolated_reference

    T, err = 0.0, 0.0
    for s in segments:
        if isinstance(s, toolpath.Segment) and s.kind == "feed":
            ref = extrapolated_reference(s.path, limits, s.constraints())
            if not ref.success:
                return math.nan, math.nan
            T += ref.T
            err += abs(ref.error)
    return T, err


def _row(rep, cycle, compute, feed_time, t_ref):
    return {
        "cycle_time": cycle,
        "jerk": rep.worst("jerk"),
        "acceleration": rep.worst("acceleration"),
        "velocity": rep.worst("velocity"),
        "per_axis": {f"{e.axis}.{e.quantity}": e.ratio for e in rep.extremes if e.ratio is not None},
        "worst_jerk_line": max((e for e in rep.extremes if e.quantity == "jerk" and e.ratio is not None),
                               key=lambda e: e.ratio).line,
        "deviation": rep.deviation,
        "ok": rep.ok,
        "start_rest": rep.start.at_rest,
        "end_rest": rep.end.at_rest,
        "compute": compute,
        "feed_time": feed_time,
        "T_over_ref": feed_time / t_ref if t_ref and math.isfinite(t_ref) else None,
    }


class _Timeout(Exception):
    pass


def _with_timeout(seconds, fn, *args, **kw):
    """Run fn, raising _Timeout after ``seconds`` (SIGALRM; main thread only)."""
    import signal

    def on_alarm(signum, frame):
        raise _Timeout(f"no plan within {seconds} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.alarm(int(seconds))
    try:
        return fn(*args, **kw)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def run_case(name, prog_path, limits, label, want_ref, tmp: Path, reference: bool, timeout: float):
    from jerkpost.postproc.geometry import toolpath
    from jerkpost.postproc.api import retime
    from jerkpost.postproc.gcode.reader import read_file
    from tangential_scurve import plan_program

    program = read_file(str(prog_path))
    t0 = time.perf_counter()
    segs = tuple(toolpath.build_segments(program, toolpath.DEFAULT_TOLERANCE))
    t_fit = time.perf_counter() - t0
    result = {
        "name": name,
        "program": str(prog_path.name),
        "blocks": len(program.motions),
        "limits": label,
        "fit_seconds": t_fit,
        "T_reference": None,
        "T_reference_error": None,
    }
    jobs = [None, None]  # jerkpost, (unused), then the two baselines
    t_ref = None
    if reference and want_ref:
        t0 = time.perf_counter()
        t_ref, err_ref = _reference(segs, limits)
        result["T_reference"], result["T_reference_error"] = t_ref, err_ref
        print(f"  reference optimum {t_ref:.6g} s (+- {err_ref:.1g}) in {time.perf_counter() - t0:.0f} s", flush=True)
    try:
        t0 = time.perf_counter()
        job = _with_timeout(timeout, retime, program, limits)
        t_jp = time.perf_counter() - t0
        rep_jp, _ = _verify(job, program, limits, tmp, "jerkpost")
        result["jerkpost"] = _row(rep_jp, job.duration, t_jp, _feed_time(job), t_ref)
        result["engines"] = sorted({p.engine for p in job.plans if p is not None})
        jobs[0] = job
        segs = job.segments  # the very same geometry for the baseline
    except Exception as e:  # noqa: BLE001 -- a benchmark reports, it does not stop
        result["jerkpost"] = {"error": f"{type(e).__name__}: {str(e)[:200]}"}
    for who, split in (("baseline", True), ("baseline-merged", False)):
        t0 = time.perf_counter()
        base = plan_program(program, limits, segments=segs, period=PERIOD, split_blocks=split)
        t_base = time.perf_counter() - t0
        rep_b, _ = _verify(base, program, limits, tmp, who)
        result[who] = _row(rep_b, base.duration, t_base + t_fit, _feed_time(base), t_ref)
        jobs.append(base)
    result["jobs"] = (jobs[0], jobs[2], jobs[3])
    return result


def _f(x, fmt="{:.3f}"):
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def table(results) -> str:
    head = (
        "| program | blocks | planner | cycle time (s) | max jerk/limit | max acc/limit | max vel/limit "
        "| deviation (mm) | verify | compute (s) | T_plan/T_ref |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---|---:|---:|\n"
    )
    rows = []
    for r in results:
        for who in PLANNERS:
            x = r[who]
            first = f"| {r['name'] if who == 'jerkpost' else ''} | {r['blocks'] if who == 'jerkpost' else ''} | {who} "
            if "error" in x:
                rows.append(first + f"| no plan: {x['error'][:90]} | | | | | | | |")
                continue
            rows.append(
                f"| {r['name'] if who == 'jerkpost' else ''} | {r['blocks'] if who == 'jerkpost' else ''} | {who} "
                f"| {x['cycle_time']:.4g} | {_f(x['jerk'])} | {_f(x['acceleration'])} | {_f(x['velocity'])} "
                f"| {_f(x['deviation'], '{:.4f}')} | {'pass' if x['ok'] else 'FAIL'} | {x['compute']:.2f} "
                f"| {_f(x['T_over_ref'], '{:.4f}')} |"
            )
    return head + "\n".join(rows) + "\n"


def plot_speed(results, out: Path) -> None:
    """Path speed against time on the butterfly: one panel per butterfly run (as
    programmed, and at F6000), every planner that produced a plan."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in results if r["name"].startswith("butterfly")]
    if not runs:
        return
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 3.6 * len(runs)), squeeze=False)
    labels = ("jerkpost", "baseline: tangential S-curve", "baseline, block chains merged")
    for ax, r in zip(axes[:, 0], runs):
        top = 0.0
        for job, who, style in zip(r["jobs"], labels, ("-", "-", "--")):
            if job is None:
                continue
            t = np.arange(0.0, job.timeline.duration, PERIOD)
            speed = np.linalg.norm(job.timeline.sample(t, derivatives=1).velocity, axis=1)
            ax.plot(t, speed, style, lw=0.9, label=f"{who}: {job.timeline.duration:.2f} s")
            feed = [float(np.max(s.feed)) for s in job.segments if getattr(s, "kind", "") == "feed"]
            top = max(top, max(feed, default=0.0))
        if "error" in r["jerkpost"]:
            ax.plot([], [], " ", label=f"jerkpost: no plan ({r['jerkpost']['error'][:60]})")
        ax.set_ylim(0, 1.15 * top if top > 0 else None)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("path speed (mm/s)")
        ax.set_title(f"{r['name']}; rapids clipped; LinuxCNC S-curve sample limits "
                     "(per axis J 10000 mm/s^3, A 1000 mm/s^2, V 300 mm/s)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="lower center")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="jerkpost vs the tangential S-curve baseline")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results"))
    ap.add_argument("--only", nargs="*", default=None, help="run only cases whose name contains one of these")
    ap.add_argument("--no-reference", action="store_true", help="skip the reference optimum (CasADi)")
    ap.add_argument("--timeout", type=float, default=900, help="seconds jerkpost may plan one program")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        for name, prog, limits, label, want_ref in cases(tmp):
            if a.only and not any(o.lower() in name.lower() for o in a.only):
                continue
            if "100k" in name:
                _ensure_surface(prog)
            print(f"{name} ({prog.name})", flush=True)
            try:
                r = run_case(name, prog, limits, label, want_ref, tmp, not a.no_reference, a.timeout)
            except Exception as e:  # a benchmark reports, it does not stop
                print(f"  failed: {type(e).__name__}: {e}", flush=True)
                results.append({"name": name, "program": prog.name, "error": f"{type(e).__name__}: {e}"})
                continue
            for who in PLANNERS:
                x = r[who]
                if "error" in x:
                    print(f"  {who:9} no plan: {x['error']}", flush=True)
                    continue
                print(f"  {who:9} T = {x['cycle_time']:.4f} s  jerk {_f(x['jerk'])}  acc {_f(x['acceleration'])}  "
                      f"vel {_f(x['velocity'])}  dev {_f(x['deviation'], '{:.4f}')}  "
                      f"{'pass' if x['ok'] else 'FAIL'}  {x['compute']:.2f} s", flush=True)
            results.append(r)
        ok = [r for r in results if "error" not in r]
        (out / "compare.md").write_text(table(ok) + "".join(f"\n{r['name']}: {r['error']}\n" for r in results if "error" in r))
        plot_speed(ok, out / "butterfly_speed.png")
    for r in ok:
        r.pop("jobs", None)
    (out / "compare.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    print(table(ok))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
