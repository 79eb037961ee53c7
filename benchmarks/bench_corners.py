"""Corner time against turn angle: each blend shape, and blend against stop.

    python3 benchmarks/bench_corners.py shapes [--out docs/results/corners_shapes.json]
    python3 benchmarks/bench_corners.py pipeline [--out docs/results/corners_pipeline.json]
    python3 benchmarks/bench_corners.py markdown RUN.json ... > docs/results/corners.md

A corner: two straight legs of ``--leg`` mm (the first along +X, the second turned by
theta in the XY plane), at feed ``--feed`` mm/s, under the ``linuxcnc_scurve`` limits
(per axis J 10,000 mm/s^3, A 1,000 mm/s^2, V 300 mm/s), planned rest to rest with
``jerkpost.planner.engines.plan_segment`` (engine "auto").

``shapes``: for each shape of ``jerkpost.postproc.geometry.blends`` cutting the corner by
the same depth d, the path is the shape itself, sampled densely and fitted in arc length
by a C2 cubic with knots every 1/12 of the blend (its largest distance from the shape is
printed: it is far below d), between the exact legs.  Its planned time is compared
with the stop (each leg planned on its own, rest to rest) and with the straight line of
the same length (the corner's cost is T - T_straight).

``pipeline``: the same corners through ``build_segments`` (the geometry jerkpost
really plans, with its tolerance split; the blend-or-stop rule set aside, so that every
corner up to a reversal is blended), and with the corner forced to a stop (exact stop
mode, G61.1), at each tolerance: the measurement ``corners.STOP_ANGLES`` comes from.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

import numpy as np

from jerkpost.planner.engines import plan_segment
from jerkpost.planner.limits import AxisLimits, PathConstraints
from jerkpost.planner.path import PiecewisePolyPath
from jerkpost.postproc.geometry import blends
from jerkpost.postproc.geometry.fit import clamped_knots, lsq_spline, polyline_quadrature

ANGLES = (5, 30, 60, 90, 120, 150, 165, 175, 179)
LIMITS = AxisLimits(jerk=[1e4] * 3, acceleration=[1e3] * 3, velocity=[300.0] * 3)


def _plan_time(path, feed):
    plan = plan_segment(path, LIMITS, PathConstraints(feed_breaks=np.array([0.0, 1.0]), feed=np.array([feed])),
                        engine="auto")
    return plan.duration


def _line(a, b):
    return PiecewisePolyPath([0.0, 1.0], np.stack([a, b - a])[None])


def corner_legs(theta, leg):
    v = np.array([leg, 0.0, 0.0])
    a = np.array([1.0, 0.0, 0.0])
    b = np.array([np.cos(theta), np.sin(theta), 0.0])
    return v, a, b


def shape_path(shape, theta, depth, leg, spans=12):
    """Leg, blend, leg as one C2 cubic in arc length (module docstring); returns the path
    and the largest distance of the fit from the shape's samples (mm)."""
    v, a, b = corner_legs(theta, leg)
    L = float(shape.tangent_length(theta, depth))
    pts, _ = blends.blend_points(shape, v[None], a[None], b[None], np.array([theta]), np.array([L]), 2001)
    bp = pts[0]
    n_leg = 200
    leg1 = np.linspace(0.0, leg - L, n_leg, endpoint=False)[:, None] * a
    leg2 = v + np.linspace(L, leg, n_leg)[1:, None] * b
    data = np.concatenate([leg1, bp, leg2])
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(data, axis=0), axis=1))])
    total = s[-1]
    u = s / total
    s1, s2 = (leg - L) / total, s[n_leg + bp.shape[0] - 1] / total
    interior = np.concatenate([np.linspace(0, s1, 3)[1:], np.linspace(s1, s2, spans + 1)[1:-1],
                               np.linspace(s2, 1.0, 3)[:-1]])
    t = clamped_knots(np.unique(interior))
    qu, qw, qp = polyline_quadrature(t, u, data)
    c = lsq_spline(t, qu, qp, qw, ends=(data[0], data[-1]))
    path = PiecewisePolyPath.from_bspline(t, c, 3)
    sel = slice(n_leg, n_leg + bp.shape[0])
    err = float(np.max(np.linalg.norm(path(u[sel]) - data[sel], axis=1)))
    return path, err


def run_shapes(a) -> dict:
    rows = []
    for tol in a.tolerances:
        depth = 0.95 * tol
        for deg in a.angles:
            theta = np.radians(deg)
            v, ta, tb = corner_legs(theta, a.leg)
            t_stop = _plan_time(_line(np.zeros(3), v), a.feed) + _plan_time(_line(v, v + a.leg * tb), a.feed)
            t_straight = _plan_time(_line(np.zeros(3), np.array([2 * a.leg, 0, 0])), a.feed)
            row = {"tolerance": tol, "depth": depth, "angle": deg, "stop": t_stop, "straight": t_straight}
            for name in a.shapes:
                t0 = time.perf_counter()
                path, err = shape_path(blends.SHAPE[name], theta, depth, a.leg)
                row[name] = _plan_time(path, a.feed)
                row[name + "_fit_error"] = err
                row[name + "_plan_s"] = time.perf_counter() - t0
            print(json.dumps(row), flush=True)
            rows.append(row)
    return {"command": " ".join(sys.argv), "date": datetime.date.today().isoformat(), "leg": a.leg,
            "feed": a.feed, "rows": rows}


def run_pipeline(a) -> dict:
    from jerkpost.postproc.gcode.program import Line, Modal, Motion, Program, Source
    from jerkpost.postproc.geometry import corners
    from jerkpost.postproc.geometry.toolpath import Segment, build_segments

    # measure the blend at every angle up to reversals, whatever the rule it sets says
    corners.STOP_ANGLES = ((1.0, float(np.degrees(corners.REVERSAL_ANGLE))),)

    rows = []
    for tol in a.tolerances:
        for deg in a.angles:
            theta = np.radians(deg)
            v, ta, tb = corner_legs(theta, a.leg)
            out = {"tolerance": tol, "angle": deg}
            for mode, modal in (("blend", Modal()), ("stop", Modal(path_mode="exact_stop"))):
                blocks = (Motion("line", Line(np.zeros(3), v), a.feed, Source("c.ngc", 1, ""), modal),
                          Motion("line", Line(v, v + a.leg * tb), a.feed, Source("c.ngc", 2, ""), modal))
                segs = [s for s in build_segments(Program("c.ngc", blocks), tol) if isinstance(s, Segment)]
                out[mode] = sum(_plan_time(s.path, a.feed) for s in segs)
                out[mode + "_segments"] = len(segs)
                out[mode + "_deviation"] = max(s.deviation for s in segs)
            print(json.dumps(out), flush=True)
            rows.append(out)
    return {"command": " ".join(sys.argv), "date": datetime.date.today().isoformat(), "leg": a.leg,
            "feed": a.feed, "rows": rows}


def _shape_table(shapes: dict) -> list[str]:
    names = [n for n in blends.SHAPES if n in shapes["rows"][0]]
    out = []
    for tol in sorted({r["tolerance"] for r in shapes["rows"]}):
        rows = [r for r in shapes["rows"] if r["tolerance"] == tol]
        out += [f"Depth {rows[0]['depth']:.4g} mm (0.95 of a {tol:g} mm tolerance); `{shapes['command']}`, "
                f"{shapes['date']}.", "",
                "| angle (deg) | stop | " + " | ".join(names) + " | fastest |",
                "|---:|---:|" + "---:|" * len(names) + "---|"]
        for r in rows:
            cost = {n: r[n] - r["straight"] for n in names}
            best = min(cost, key=cost.get)
            out.append(f"| {r['angle']:g} | {r['stop'] - r['straight']:.4f} | "
                       + " | ".join(f"{cost[n]:.4f}" for n in names) + f" | {best} |")
        fe = max(max(r[n + "_fit_error"] for n in names) for r in rows)
        out += ["", f"Largest distance of a fitted shape from the shape itself: {fe:.1e} mm.", ""]
    return out


def _pipeline_table(pipes: list[dict]) -> list[str]:
    out = ["| tolerance (mm) | angle (deg) | blend (s) | stop (s) | blend / stop | deviation (mm) |",
           "|---:|---:|---:|---:|---:|---:|"]
    rows = sorted((r for p in pipes for r in p["rows"]), key=lambda r: (r["tolerance"], r["angle"]))
    for r in rows:
        out.append(f"| {r['tolerance']:g} | {r['angle']:g} | {r['blend']:.4f} | {r['stop']:.4f} | "
                   f"{r['blend'] / r['stop']:.4f} | {r['blend_deviation']:.4g} |")
    return out + [""]


def markdown(shapes: list[dict], pipes: list[dict]) -> str:
    """docs/results/corners.md from the JSON of ``shapes`` and ``pipeline`` runs."""
    out = ["# Corner time against turn angle", "",
           f"`benchmarks/bench_corners.py`: legs {shapes[0]['leg']} mm, feed {shapes[0]['feed']} mm/s, per axis "
           "J 10,000 mm/s^3, A 1,000 mm/s^2, V 300 mm/s, engine auto.", "",
           "## Blend shapes at equal depth", "",
           "Each entry is the planned time through the corner minus that of the straight line of "
           "the same length (s): the corner's cost.  `stop` plans each leg on its own.", ""]
    for sh in shapes:
        out += _shape_table(sh)
    if pipes:
        out += ["## Blend or stop through jerkpost's geometry", "",
                "The same corners through `build_segments` (blend: the default path mode; stop: "
                "G61.1), planned time of the whole two-line program.", ""]
        out += _pipeline_table(pipes)
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("shapes", "pipeline", "markdown"))
    ap.add_argument("files", nargs="*")
    ap.add_argument("--leg", type=float, default=10.0)
    ap.add_argument("--feed", type=float, default=50.0)
    ap.add_argument("--tolerances", type=float, nargs="+", default=[0.01])
    ap.add_argument("--angles", type=float, nargs="+", default=list(ANGLES))
    ap.add_argument("--shapes", nargs="+", default=list(blends.SHAPES))
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    if a.what == "markdown":
        runs = [json.loads(Path(f).read_text()) for f in a.files]
        shapes = [r for r in runs if "stop_segments" not in r["rows"][0]]
        pipes = [r for r in runs if "stop_segments" in r["rows"][0]]
        sys.stdout.write(markdown(shapes, pipes))
        return 0
    res = run_shapes(a) if a.what == "shapes" else run_pipeline(a)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
