"""Plot of a run (PNG), for a machinist to read at a glance.

Left, on one time axis:

* the path speed, on a scale set by the planned speed; the programmed feed as a dashed
  line (where it is above the scale, a row of triangles at the top and its value in
  the legend) and shading where the feed (or the machine's path speed cap) binds;
* per-axis velocity, acceleration and jerk with their limits as dotted lines, and a
  strip per axis at the top of each panel wherever that limit binds (the value within
  ``BIND`` of the limit).

Right: the path, coloured by speed (rapids in grey), in 3-D when the cutting travels in
all three axes (``FLAT``), else in the plane of the cut's two largest extents.  The title names the
program, the planned time and the machine, on a line of its own.

The figure reads the same for a two-second program as for a two-hour one: the time
axis is cut into ``BINS`` bins and each curve is drawn as the min/max envelope of its
samples in each bin (the samples themselves when there are few).  Each planned segment
is sampled every ``max(period, T / MAX_SAMPLES)`` seconds, on both sides of every piece
boundary of its plan and in the middle of every piece (the engine's phases), so that
short phases at a limit are seen however long the program; the path is drawn from at
most ``PATH_POINTS`` samples.

matplotlib is imported only here (optional extra ``plot``), through its object API
(``Figure`` and the Agg canvas): drawing a plot never changes the backend or the global
state of a program that uses jerkpost as a library.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from jerkpost.planner.path import AXES
from jerkpost.planner.plan import axis_kinematics

from ..errors import InputError

BINS = 1500
MAX_SAMPLES = 400_000
PATH_POINTS = 20_000
#: a limit binds where |value| >= BIND x limit: a planned value at its limit reaches it
#: to within the engines' 1e-3 tolerance; 2 % marks the time spent at a limit, not the
#: approach to it
BIND = 0.98
#: the path is drawn in 3-D when the axis that travels least along the feed moves travels
#: at least this fraction of the one that travels most (a plunge into a spiral pocket keeps
#: the pocket's plane; a helix or a 3-D surface with real relief is drawn in 3-D)
FLAT = 0.15
#: samples per evaluation call
CHUNK = 65536
QUANTITIES = ("velocity", "acceleration", "jerk")
UNITS = {"velocity": "mm/s", "acceleration": "mm/s²", "jerk": "mm/s³"}
SYMBOL = {"velocity": "V", "acceleration": "A", "jerk": "J"}
COLORS = ("tab:red", "tab:green", "tab:blue")


# ----------------------------------------------------------------------------------
# sampled data
# ----------------------------------------------------------------------------------
class Envelope:
    """Running min / max per time bin of ``width`` columns (a few arrays of ``bins``)."""

    def __init__(self, duration: float, bins: int, width: int = 1):
        self.duration = max(duration, 1e-12)
        self.bins = bins
        self.lo = np.full((bins, width), np.inf)
        self.hi = np.full((bins, width), -np.inf)

    def runs(self, t: np.ndarray):
        """(first sample of each bin's run, the bin) for samples at increasing times ``t``:
        computed once per chunk and shared by every envelope of the same bins."""
        b = np.clip((t / self.duration * self.bins).astype(np.int64), 0, self.bins - 1)
        starts = np.flatnonzero(np.r_[True, b[1:] != b[:-1]])
        return starts, b[starts]

    def add(self, runs, values: np.ndarray) -> None:
        """Fold in one chunk's samples (``runs`` from :meth:`runs`); NaN values are left out."""
        starts, idx = runs
        values = np.asarray(values, dtype=float)  # (n, width)
        self.lo[idx] = np.fmin(self.lo[idx], np.fmin.reduceat(values, starts, axis=0))
        self.hi[idx] = np.fmax(self.hi[idx], np.fmax.reduceat(values, starts, axis=0))

    def centres(self) -> np.ndarray:
        return (np.arange(self.bins) + 0.5) * self.duration / self.bins

    def band(self, col: int = 0):
        lo, hi = self.lo[:, col], self.hi[:, col]
        ok = np.isfinite(lo) & np.isfinite(hi)
        return np.where(ok, lo, np.nan), np.where(ok, hi, np.nan)


@dataclass
class PlotData:
    """What the figure shows.  ``speed``/``feed``/``kin[q]`` are envelopes; ``binds[q]``
    (bins, 3) and ``feed_binds`` (bins, 1) say in which bins a limit binds; ``raw``
    holds the samples themselves when there are few (NaN between segments)."""

    T: float
    speed: Envelope
    feed: Envelope
    kin: dict
    binds: dict
    feed_binds: Envelope
    limits: dict
    path_speed_cap: float | None = None
    raw: dict | None = None
    path: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    path_speed: np.ndarray = field(default_factory=lambda: np.zeros(0))
    path_rapid: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: largest path speed on feed moves (the cutting), 0 without any
    cut_peak: float = 0.0

    @property
    def few(self) -> bool:
        return self.raw is not None


def _sample_times(plan, dt: float) -> np.ndarray:
    """Local times of one plan: its dense-check times (``Plan.sample_times``: every
    ``dt`` or closer, and both sides of each piece boundary) and the middle of each
    piece, where a robust plan names its active limit."""
    t = plan.sample_times(max(2, int(math.ceil(plan.duration / dt)) + 1))
    if not plan.pieces:
        return t
    mid = np.array([0.5 * (pc.t0 + pc.t1) for pc in plan.pieces], dtype=float)
    return np.union1d(t, np.clip(mid, 0.0, plan.duration))


def _feed_of(seg, u: np.ndarray, cap: float | None):
    """(programmed feed, effective cap) at u: NaN / the cap for a rapid."""
    feed = getattr(seg, "feed", None)
    if seg.kind == "feed" and feed is not None:
        fb, fv = np.asarray(seg.feed_breaks, dtype=float), np.asarray(feed, dtype=float)
        fd = fv[np.clip(np.searchsorted(fb, u, side="right") - 1, 0, fv.size - 1)]
    else:
        fd = np.full(u.shape, np.nan)
    eff = fd if cap is None else np.fmin(fd, cap)
    return fd, eff


def collect(job) -> PlotData:
    """Sample the job for the figure (module docstring)."""
    T = max(job.duration, 1e-12)
    dt = max(job.options.period, T / MAX_SAMPLES)
    cap = getattr(job.options, "path_speed", None)
    limits = {q: np.asarray(getattr(job.limits, q), dtype=float) for q in QUANTITIES}
    work = [(job.segment_start(k), seg, plan) for k, (seg, plan) in enumerate(zip(job.segments, job.plans))
            if plan is not None and plan.duration > 0]
    times = [_sample_times(plan, dt) for _, _, plan in work]
    total = sum(t.size for t in times)
    d = PlotData(T, Envelope(T, BINS), Envelope(T, BINS), {q: Envelope(T, BINS, 3) for q in QUANTITIES},
                 {q: Envelope(T, BINS, 3) for q in QUANTITIES}, Envelope(T, BINS), limits, cap,
                 raw={k: [] for k in ("t", "speed", "feed", *QUANTITIES, "bind_feed", *[f"bind_{q}" for q in QUANTITIES])}
                 if total <= 4 * BINS else None)
    keep_every = max(1, int(math.ceil(total / PATH_POINTS)))
    path, pspeed, prapid, counter = [], [], [], 0
    for (t0, seg, plan), tl in zip(work, times):
        for c0 in range(0, tl.size, CHUNK):
            tc = tl[c0 : c0 + CHUNK]
            st = plan.state(tc)
            kin = axis_kinematics(plan.path, st)
            _add_chunk(d, t0 + tc, st.u, kin, seg, cap)
            sel = (np.arange(counter, counter + tc.size) % keep_every) == 0
            sel[-1] = True
            path.append(kin.position[sel])
            pspeed.append(np.linalg.norm(kin.velocity[sel], axis=1))
            prapid.append(np.full(int(sel.sum()), seg.kind == "rapid"))
            counter += tc.size
    if d.raw is not None:
        d.raw = {k: np.concatenate(v) if v else np.zeros(0) for k, v in d.raw.items()}
    if path:
        d.path, d.path_speed, d.path_rapid = np.concatenate(path), np.concatenate(pspeed), np.concatenate(prapid)
    return d


def _add_chunk(d: PlotData, t, u, kin, seg, cap) -> None:
    speed = np.linalg.norm(kin.velocity, axis=1)
    if seg.kind != "rapid":
        d.cut_peak = max(d.cut_peak, float(np.max(speed)))
    feed, eff = _feed_of(seg, u, cap)
    runs = d.speed.runs(t)
    d.speed.add(runs, speed[:, None])
    d.feed.add(runs, feed[:, None])
    feed_bind = (speed >= BIND * eff) & np.isfinite(eff) & (speed > 0)
    d.feed_binds.add(runs, feed_bind[:, None].astype(float))
    binds = {}
    for q, values in zip(QUANTITIES, (kin.velocity, kin.acceleration, kin.jerk)):
        d.kin[q].add(runs, values)
        binds[q] = np.abs(values) >= BIND * d.limits[q][None, :]  # inf limit: never
        d.binds[q].add(runs, binds[q].astype(float))
    if d.raw is not None:
        gap = np.full((1, 3), np.nan)
        for key, val in (("t", t), ("speed", speed), ("feed", feed), ("bind_feed", feed_bind.astype(float))):
            d.raw[key] += [val, [np.nan]]
        for q, values in zip(QUANTITIES, (kin.velocity, kin.acceleration, kin.jerk)):
            d.raw[q] += [values, gap]
            d.raw[f"bind_{q}"] += [binds[q].astype(float), gap]


# ----------------------------------------------------------------------------------
# drawing
# ----------------------------------------------------------------------------------
def _time_unit(T: float):
    if T >= 2 * 3600:
        return 3600.0, "h"
    if T >= 120:
        return 60.0, "min"
    return 1.0, "s"


def _runs(x: np.ndarray, on: np.ndarray, width: float):
    """(start, length) of the runs where ``on`` holds, for samples at ``x`` each
    covering ``width`` (bins) or up to the next sample (raw samples: width 0)."""
    on = np.asarray(on, dtype=bool) & np.isfinite(x)
    if not np.any(on):
        return []
    edges = np.diff(np.r_[0, on.astype(np.int8), 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    half = width / 2
    return [(x[a] - half, max(x[b] - x[a] + 2 * half, width or 1e-9)) for a, b in zip(starts, ends)]


def _curves(d: PlotData, key: str, col: int, tscale: float):
    """(x, lo, hi) of one column for drawing: the raw samples (lo = hi) or the bands."""
    if d.few:
        vals = d.raw[key] if key in ("speed", "feed") else d.raw[key][:, col]
        return d.raw["t"] / tscale, vals, vals
    env = {"speed": d.speed, "feed": d.feed}.get(key) or d.kin[key]
    lo, hi = env.band(col)
    return d.speed.centres() / tscale, lo, hi


def _bind_mask(d: PlotData, key: str, col: int) -> np.ndarray:
    if d.few:
        m = d.raw["bind_feed"] if key == "feed" else d.raw[f"bind_{key}"][:, col]
        return np.nan_to_num(m) > 0.5
    env = d.feed_binds if key == "feed" else d.binds[key]
    return env.hi[:, col] > 0.5


def _draw(ax, x, lo, hi, color, label, few, **kw):
    if few:
        ax.plot(x, hi, color=color, linewidth=kw.pop("linewidth", 0.9), label=label, **kw)
        return
    ax.fill_between(x, lo, hi, color=color, alpha=0.3, linewidth=0, step="mid")
    ax.plot(x, hi, color=color, linewidth=0.6, drawstyle="steps-mid", label=label, **kw)
    ax.plot(x, lo, color=color, linewidth=0.6, drawstyle="steps-mid", **kw)


def _draw_speed(ax, d: PlotData, tscale: float) -> None:
    """Path speed on the scale of the cutting (feed moves), the programmed feed, the
    machine's path speed cap, and a strip where the feed binds."""
    x, lo, hi = _curves(d, "speed", 0, tscale)
    peak = float(np.nanmax(hi)) if np.any(np.isfinite(hi)) else 0.0
    top = 1.15 * max(d.cut_peak if d.cut_peak > 0 else peak, 1e-9)
    label = "planned path speed" + (f" (rapids up to {peak:.4g} mm/s, above the scale)" if peak > top else "")
    _draw(ax, x, np.minimum(lo, top), np.minimum(hi, top), "tab:blue", label, d.few)
    fx, _, fhi = _curves(d, "feed", 0, tscale)
    finite = np.isfinite(fhi)
    above = finite & (fhi > top)
    if np.any(finite):
        fmax = float(np.nanmax(fhi))
        note = f" (▲ above the scale, up to {fmax:.4g} mm/s)" if np.any(above) else ""
        ax.plot(fx, np.where(finite, np.minimum(fhi, top * 0.985), np.nan), color="black", linestyle="--",
                linewidth=0.9, drawstyle="default" if d.few else "steps-mid", label="programmed feed" + note)
    if np.any(above):
        step = max(1, int(np.sum(above) // 40))
        ax.plot(fx[above][::step], np.full(int(np.sum(above)), top * 0.985)[::step], linestyle="none",
                marker="^", markersize=4, color="black")
    if d.path_speed_cap is not None and d.path_speed_cap <= top:
        ax.axhline(d.path_speed_cap, color="tab:purple", linestyle=":", linewidth=1.0,
                   label=f"machine path speed cap {d.path_speed_cap:g} mm/s")
    width = 0.0 if d.few else d.T / d.speed.bins / tscale
    runs = _runs(x, _bind_mask(d, "feed", 0), width)
    if runs:
        ax.broken_barh(runs, (0.955, 0.03), transform=ax.get_xaxis_transform(), color="tab:orange", linewidth=0,
                       label="strip: the feed binds")
    ax.set_ylim(0, top / 0.9)
    ax.set_ylabel("speed (mm/s)")
    ax.set_title("speed along the path, and the programmed feed", loc="left", fontsize=10)
    ax.legend(loc="lower right", fontsize=7, framealpha=0.85)


def _draw_quantity(ax, d: PlotData, q: str, tscale: float, moving) -> None:
    """Per-axis values of one quantity, their limits and where each binds."""
    peak = 0.0
    x = None
    for k in range(3):
        if not moving[k]:
            continue
        x, lo, hi = _curves(d, q, k, tscale)
        peak = max(peak, float(np.nanmax(np.abs(np.r_[lo, hi]))) if np.any(np.isfinite(hi)) else 0.0)
        _draw(ax, x, lo, hi, COLORS[k], AXES[k], d.few)
    lims = [(k, float(d.limits[q][k])) for k in range(3) if moving[k] and math.isfinite(d.limits[q][k])]
    shown = [(k, L) for k, L in lims if L <= 3 * peak] if peak > 0 else lims
    scale = max([peak] + [L for _, L in shown] + [1e-12])
    for k, L in shown:
        ax.axhline(L, color=COLORS[k], linestyle=":", linewidth=1.0)
        ax.axhline(-L, color=COLORS[k], linestyle=":", linewidth=1.0)
    off = [f"{SYMBOL[q]}{AXES[k].lower()} {L:g}" for k, L in lims if (k, L) not in shown]
    width = 0.0 if d.few else d.T / d.speed.bins / tscale
    tr = ax.get_xaxis_transform()
    for row, k in enumerate(k for k in range(3) if moving[k]):
        runs = _runs(x, _bind_mask(d, q, k), width) if x is not None else []
        if runs:
            ax.broken_barh(runs, (0.955 - 0.04 * row, 0.03), transform=tr, color=COLORS[k], linewidth=0)
    ax.set_ylim(-1.45 * scale, 1.45 * scale)
    ax.set_ylabel(f"{q} ({UNITS[q]})")
    title = f"axis {q}, dotted: ±limit, strips at the top: where the limit binds (≥ {BIND:.0%})"
    if off:
        title += f"; off the scale: {', '.join(off)}"
    ax.set_title(title, loc="left", fontsize=9)
    ax.legend(loc="lower right", fontsize=7, ncol=3, framealpha=0.85)
    ax.grid(alpha=0.3)


def _draw_path(fig, spec, d: PlotData):
    """The path coloured by speed: 3-D, or the plane of the cut's two largest extents."""
    P, S, R = d.path, d.path_speed, d.path_rapid
    if P.shape[0] < 2:
        ax = fig.add_subplot(spec)
        ax.set_title("path (no motion)", loc="left", fontsize=10)
        return ax
    # 3-D when every axis travels along the feed moves (rapids do not count), else the
    # plane of the cut's two largest extents
    step = np.abs(np.diff(P, axis=0))
    cutting = ~(R[:-1] | R[1:])
    travel = step[cutting].sum(axis=0) if np.any(cutting) else step.sum(axis=0)
    cut = P[~R] if np.count_nonzero(~R) >= 2 else P
    ext = P.max(axis=0) - P.min(axis=0)
    three_d = bool(travel.min() >= FLAT * travel.max() and travel.max() > 0)
    cols = [0, 1, 2] if three_d else sorted(np.argsort(np.ptp(cut, axis=0))[1:].tolist())
    seg = np.stack([P[:-1][:, cols], P[1:][:, cols]], axis=1)
    both_rapid = R[:-1] & R[1:]
    cut_speed = S[~R] if np.any(~R) else S
    vmax = max(float(np.max(cut_speed)), 1e-9)
    # the colours span the cut's speeds from their 2nd percentile: a slow-down shows on a
    # cut that runs at one speed, not only the stops at its ends (from 0 when the cut has
    # one speed within 5 %)
    vmin = float(np.percentile(cut_speed, 2))
    if vmin > 0.95 * vmax:  # one speed all along: no colour scale of noise
        vmin = 0.0
    if three_d:
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        ax = fig.add_subplot(spec, projection="3d")
        feed_lc = Line3DCollection(seg[~both_rapid], cmap="viridis", linewidths=1.2)
        if np.any(both_rapid):
            ax.add_collection3d(Line3DCollection(seg[both_rapid], colors="0.6", linewidths=0.6, linestyles="--"))
        if np.any(~both_rapid):
            ax.add_collection3d(feed_lc)
        lo, hi = P.min(axis=0), P.max(axis=0)
        pad = 0.02 * max(ext.max(), 1e-9)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_zlim(lo[2] - pad, hi[2] + pad)
        ax.set_box_aspect(np.maximum(ext, 0.05 * ext.max()), zoom=1.0)
        ax.set_xlabel("X (mm)")
        ax.set_ylabel("Y (mm)")
        ax.set_zlabel("Z (mm)")
    else:
        from matplotlib.collections import LineCollection

        ax = fig.add_subplot(spec)
        feed_lc = LineCollection(seg[~both_rapid], cmap="viridis", linewidths=1.2)
        ax.add_collection(LineCollection(seg[both_rapid], colors="0.6", linewidths=0.6, linestyles="--"))
        ax.add_collection(feed_lc)
        ax.autoscale()
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(f"{AXES[cols[0]]} (mm)")
        ax.set_ylabel(f"{AXES[cols[1]]} (mm)")
    feed_lc.set_array(0.5 * (S[:-1] + S[1:])[~both_rapid])
    feed_lc.set_clim(vmin, vmax)
    fig.colorbar(feed_lc, ax=ax, label="path speed (mm/s)", orientation="horizontal", shrink=0.7,
                 pad=0.06 if three_d else 0.1, fraction=0.04, extend="min" if vmin > 0 else "neither")
    view = "3-D" if three_d else f"{AXES[cols[0]]}{AXES[cols[1]]} plane"
    ax.set_title(f"path coloured by speed ({view}; rapids dashed grey)", loc="left", fontsize=10)
    return ax


def _duration_text(T: float) -> str:
    if T < 120:
        return f"{T:.4g} s"
    h, rest = divmod(T, 3600)
    m, s = divmod(rest, 60)
    return f"{int(h)} h {int(m):02d} min {s:04.1f} s" if h else f"{int(m)} min {s:04.1f} s"


def make_figure(job):
    """The :class:`matplotlib.figure.Figure` of ``job`` (module docstring), on its own
    Agg canvas."""
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError:
        raise InputError("--plot", None, "needs matplotlib: pip install 'jerkpost[plot]'") from None

    d = collect(job)
    tscale, tunit = _time_unit(d.T)
    moving = np.ptp(d.path, axis=0) > 1e-9 if d.path.shape[0] >= 2 else np.zeros(3, dtype=bool)
    fig = Figure(figsize=(15, 10), dpi=100)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(4, 2, width_ratios=(1.45, 1), height_ratios=(1.15, 1, 1, 1), left=0.06, right=0.98,
                          bottom=0.06, top=0.9, wspace=0.12, hspace=0.38)
    ax_v = fig.add_subplot(gs[0, 0])
    panels = [fig.add_subplot(gs[r, 0], sharex=ax_v) for r in (1, 2, 3)]
    _draw_speed(ax_v, d, tscale)
    ax_v.grid(alpha=0.3)
    for ax, q in zip(panels, QUANTITIES):
        _draw_quantity(ax, d, q, tscale, moving)
    for ax in (ax_v, *panels[:-1]):
        ax.tick_params(labelbottom=False)
    panels[-1].set_xlabel(f"time ({tunit})")
    _draw_path(fig, gs[:, 1], d)
    machine = f" — machine: {job.options.machine}" if getattr(job.options, "machine", None) else ""
    fig.suptitle(f"{os.path.basename(job.name)}: planned {_duration_text(job.duration)}{machine}", x=0.06, y=0.975, ha="left",
                 fontsize=13)
    return fig


def write_plot(job, out) -> None:
    """Render the figure of ``job`` as PNG into the binary file ``out``."""
    make_figure(job).savefig(out, format="png", metadata={"Software": None})
