"""The run report: JSON data and a short human summary.

``build_report(job)`` returns a JSON-ready dict:

cycle_time      planned (s): the timeline's duration; programmed (s): what the
                program claims at its programmed feeds with no dynamics (feed moves at
                F, G93 moves at their inverse time, dwells, rapids at the axes' velocity
                limits along the move -- 0 and a note when no velocity limit is given);
axes            per axis X, Y, Z the largest |velocity| (mm/s), |acceleration|
                (mm/s^2), |jerk| (mm/s^3) of the motion as written, estimated from its
                sampled positions alone by the self-check
                (:mod:`jerkpost.postproc.verify.self_check`), the ratio of each to its
                limit (null where there is no limit), and the time (s) and source line
                where each happens;
self_check      what the self-check sampled ("stream", "inverse-time G-code", "plan"),
                its period (s), sample count and allowance;
segments        counts of feed and rapid segments, stops (pauses) and dwell time;
max_deviation   largest distance (mm) between the fitted path and the programmed path,
                both ways, as the geometry stage measured it, with the source lines of
                the segment where it occurs;
plans           per planned segment: kind, source lines, engine, start time, duration
                and its arcs (control axis, jerk sign, limit, times, u and positions);
warnings        messages for the user.

Floats are rounded to 12 significant digits so that the JSON text is stable.
"""

from __future__ import annotations

import json
import math

import numpy as np

from jerkpost.planner.path import AXES

from ..geometry.sampling import run_geometry
from ..gcode.program import Verbatim


def _r(x):
    """Round to 12 significant digits; inf / nan -> None (JSON null)."""
    if x is None:
        return None
    x = float(x)
    if not math.isfinite(x):
        return None
    return 0.0 if x == 0 else float(f"{x:.12g}")


def _vec(v):
    return [_r(c) for c in v]


def max_deviation(job) -> tuple[float, list[int] | None]:
    """(largest deviation in mm between fitted path and programmed path, both ways, as
    measured by the fit of each segment; the source lines of that segment).  Rapids
    are exact lines: 0."""
    worst, where = 0.0, None
    for seg, plan in zip(job.segments, job.plans):
        if plan is None:
            continue
        d = float(getattr(seg, "deviation", 0.0) or 0.0)
        if d > worst:
            lines = [b.source.line for b in seg.blocks]
            worst, where = d, [min(lines), max(lines)]
    return worst, where


def programmed_time(job) -> tuple[float, list[str]]:
    """Cycle time the program claims at its programmed feeds, no dynamics (s): dwells,
    G93 blocks' times, feed moves' length / feed, and rapids at their slowest axis's
    velocity limit.  The moves' lengths all at once (``run_geometry``, as the re-fed
    G-code's feeds: 1.0 s of the report on 100,000 blocks block by block)."""
    notes = []
    vlim = np.asarray(job.limits.velocity, dtype=float)
    total = 0.0
    rapids, feeds = [], []
    for b in job.program.blocks:
        if isinstance(b, Verbatim):
            if b.kind == "dwell" and b.dwell:
                total += float(b.dwell)
        elif b.kind == "rapid":
            rapids.append(b)
        elif b.inverse_time is not None:
            total += float(b.inverse_time)
        elif b.feed:
            feeds.append(b)
    rapid_unknown = False
    if rapids:
        geo = run_geometry(rapids)
        d = np.abs(geo.end - geo.start)
        moving = d > 0
        known = np.all(np.isfinite(vlim)[None, :] | ~moving, axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            t_axes = np.where(moving, d / vlim, 0.0)
        moves = moving.any(axis=1)
        total += float(np.sum(np.max(t_axes[moves & known], axis=1, initial=0.0)))
        rapid_unknown = bool(np.any(moves & ~known))
    if feeds:
        feed = np.fromiter((b.feed for b in feeds), float, count=len(feeds))
        total += float(np.sum(run_geometry(feeds).lengths / feed))
    if rapid_unknown:
        notes.append("rapids count as 0 s in the programmed time: no velocity limit on an axis they move")
    return total, notes


def _plan_entry(k, seg, plan, t0):
    lines = [b.source.line for b in seg.blocks]
    arcs = []
    for p in plan.pieces:
        pos = plan.path(np.array([p.u0, p.u1]))
        arcs.append(
            {
                "axis": AXES[p.axis] if 0 <= p.axis < 3 else None,
                "sign": int(p.sign),
                "limit": p.limit,
                "t0": _r(t0 + p.t0),
                "t1": _r(t0 + p.t1),
                "u0": _r(p.u0),
                "u1": _r(p.u1),
                "start": _vec(pos[0]),
                "end": _vec(pos[1]),
            }
        )
    return {
        "index": k,
        "kind": seg.kind,
        "tolerance_mm": _r(getattr(seg, "tolerance", None)),
        "deviation_mm": _r(getattr(seg, "deviation", 0.0)),
        "lines": [min(lines), max(lines)],
        "blocks": len(lines),
        "engine": plan.engine,
        "t0": _r(t0),
        "duration": _r(plan.duration),
        "T_lower": _r(plan.lower_bound),
        "gap": _r(plan.gap),
        "length_mm": _r(plan.path.length()),
        "arcs": arcs,
        "notes": list(plan.notes),
    }


def _axes(check) -> dict:
    """Per axis and quantity: the largest value found by the self-check ``check`` (a
    :class:`jerkpost.postproc.verify.self_check.ClockCheckResult` with its lines), its
    limit and ratio, and where it happens."""
    axes = {}
    for ax in AXES:
        entry = {}
        for name in ("velocity", "acceleration", "jerk"):
            e = check.peak(ax, name)
            entry[f"max_{name}"] = _r(e.value)
            entry[f"{name}_limit"] = _r(e.limit if e.limit is not None else math.inf)
            entry[f"{name}_ratio"] = _r(e.ratio)
            entry[f"{name}_at_s"] = _r(e.time)
            entry[f"{name}_line"] = e.line
        axes[ax] = entry
    return axes


def build_report(job, check=None) -> dict:
    """The report of ``job``; its per-axis peaks are those of ``check``, the self-check
    of the output it goes with (None: the stream at the job's period is sampled and
    checked here)."""
    from ..verify import self_check

    if check is None:
        check = self_check.locate(self_check.check_plan(job, job.options.period, "stream"), job)
    claimed, notes = programmed_time(job)
    dev, dev_lines = max_deviation(job)
    warnings = list(job.warnings) + notes
    plans, engines = [], {}
    n_feed = n_rapid = n_stops = 0
    # certified lower bound of the cycle: the segments' bounds plus the pauses
    t_lower = 0.0 if all(p is None or p.lower_bound is not None for p in job.plans) else None
    dwell = 0.0
    for k, (seg, plan) in enumerate(zip(job.segments, job.plans)):
        if plan is None:
            n_stops += 1
            dwell += float(getattr(seg, "dwell", 0.0) or 0.0)
            continue
        if seg.kind == "rapid":
            n_rapid += 1
        else:
            n_feed += 1
        engines[plan.engine] = engines.get(plan.engine, 0) + 1
        if t_lower is not None:
            t_lower += plan.lower_bound
        plans.append(_plan_entry(k, seg, plan, job.segment_start(k)))
    opt = job.options
    return {
        "program": job.name,
        "machine": opt.machine,
        "options": {
            "tolerance_mm": _r(opt.tolerance),
            "period_s": _r(opt.period),
            "planner": opt.planner,
            "chord_error_mm": _r(opt.chord_error),
        },
        "cycle_time": {"planned_s": _r(job.duration), "programmed_s": _r(claimed),
                       "T_lower_s": _r(None if t_lower is None else t_lower + dwell),
                       "gap": _r(job.duration / (t_lower + dwell) if t_lower else None)},
        "axes": _axes(check),
        "self_check": {"output": check.what, "period_s": _r(check.period), "samples": check.samples,
                       "allowance": _r(check.allowance)},
        "segments": {
            "feed": n_feed,
            "rapid": n_rapid,
            "stops": n_stops,
            "dwell_s": _r(dwell),
            "engines": dict(sorted(engines.items())),
        },
        "max_deviation": {"mm": _r(dev), "lines": dev_lines},
        "plans": plans,
        "warnings": warnings,
    }


def write_report(report: dict, out) -> None:
    """JSON text, keys in a fixed order, 1-space indent, newline at the end."""
    out.write(json.dumps(report, indent=1, allow_nan=False) + "\n")


def summary(report: dict) -> str:
    """A few lines for stderr."""
    ct = report["cycle_time"]
    seg = report["segments"]
    chk = report["self_check"]
    peaks = []
    for name in ("jerk", "acceleration", "velocity"):
        parts = [f"{ax} {100 * e[f'{name}_ratio']:.1f}%" for ax, e in report["axes"].items()
                 if e[f"{name}_ratio"] is not None and e[f"max_{name}"]]
        if parts:
            peaks.append(f"{name} {' '.join(parts)}")
    eng = ", ".join(f"{n} {k}" for k, n in seg["engines"].items()) or "none"
    lines = [
        f"{report['program']}: planned {ct['planned_s']:.4g} s; at programmed feeds {ct['programmed_s']:.4g} s"
        + (f"; lower bound {ct['T_lower_s']:.4g} s (gap {ct['gap']:.4f})" if ct.get("gap") else ""),
        f"  {seg['feed']} feed + {seg['rapid']} rapid segments ({eng}), {seg['stops']} pause{'' if seg['stops'] == 1 else 's'} (dwells, program stops, blocks run at rest); "
        f"max deviation {report['max_deviation']['mm']:.3g} mm",
        f"  peak / limit of the {chk['output']} sampled every {1e3 * chk['period_s']:g} ms: "
        f"{'; '.join(peaks) or '-'}",
    ]
    lines.extend(f"  warning: {w}" for w in report["warnings"])
    return "\n".join(lines)
