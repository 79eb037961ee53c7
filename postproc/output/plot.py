"""Plot of a run (PNG): speed and programmed feed, per-axis jerk with its limits, and
the path coloured by speed.

matplotlib is imported only when a plot is asked for (optional extra ``plot``).  The
figure stays readable for a two-second program as for a two-hour one: the time axis is
cut into ``BINS`` bins and each curve is drawn as the min/max envelope of its samples in
each bin (with the samples themselves when there are few), and the path is drawn from
at most ``PATH_POINTS`` samples.  Samples are taken every ``max(period, T / MAX_SAMPLES)``
seconds on each planned segment, plus its start and end.
"""

from __future__ import annotations

import math

import numpy as np

from jerkpost.planner.path import AXES

from ..errors import InputError

BINS = 1500
MAX_SAMPLES = 400_000
PATH_POINTS = 20_000
_COLORS = ("tab:red", "tab:green", "tab:blue")


class _Envelope:
    """Running min / max of a quantity per time bin (memory: a few arrays of BINS)."""

    def __init__(self, duration: float, bins: int, width: int = 1):
        self.duration = max(duration, 1e-12)
        self.bins = bins
        self.lo = np.full((bins, width), np.inf)
        self.hi = np.full((bins, width), -np.inf)

    def add(self, t: np.ndarray, values: np.ndarray):
        values = values.reshape(t.size, -1)
        b = np.clip((t / self.duration * self.bins).astype(np.int64), 0, self.bins - 1)
        for c in range(values.shape[1]):
            np.minimum.at(self.lo[:, c], b, values[:, c])
            np.maximum.at(self.hi[:, c], b, values[:, c])

    def centres(self):
        return (np.arange(self.bins) + 0.5) * self.duration / self.bins


def collect(job):
    """Sampled data for the figure: envelopes of speed, feed, jerk, and a path subsample."""
    T = max(job.duration, 1e-12)
    dt = max(job.options.period, T / MAX_SAMPLES)
    speed = _Envelope(T, BINS)
    feed = _Envelope(T, BINS)
    jerk = _Envelope(T, BINS, 3)
    raw = {"t": [], "speed": [], "feed": [], "jerk": []}
    path_pts, path_speed = [], []
    n_total = int(T / dt) + 2 * sum(p is not None for p in job.plans)
    keep_every = max(1, int(math.ceil(n_total / PATH_POINTS)))
    few = n_total <= 4 * BINS
    counter = 0
    for k, (seg, plan) in enumerate(zip(job.segments, job.plans)):
        if plan is None or plan.duration <= 0:
            continue
        t0 = job.segment_start(k)
        n = max(2, int(math.ceil(plan.duration / dt)) + 1)
        for c0 in range(0, n, 65536):
            tl = np.linspace(0.0, plan.duration, n)[c0 : c0 + 65536]
            st = plan.state(tl)
            kin = plan.kinematics(tl)
            sp = np.linalg.norm(kin.velocity, axis=1)
            if seg.kind == "feed" and getattr(seg, "feed", None) is not None:
                fb = np.asarray(seg.feed_breaks, dtype=float)
                fv = np.asarray(seg.feed, dtype=float)
                fi = np.clip(np.searchsorted(fb, st.u, side="right") - 1, 0, fv.size - 1)
                fd = fv[fi]
            else:
                fd = np.full(tl.shape, np.nan)
            tg = t0 + tl
            speed.add(tg, sp)
            ok = np.isfinite(fd)
            if np.any(ok):
                feed.add(tg[ok], fd[ok])
            jerk.add(tg, kin.jerk)
            if few:
                raw["t"].append(tg)
                raw["speed"].append(sp)
                raw["feed"].append(fd)
                raw["jerk"].append(kin.jerk)
                raw["t"].append([np.nan])  # break lines between segments
                raw["speed"].append([np.nan])
                raw["feed"].append([np.nan])
                raw["jerk"].append(np.full((1, 3), np.nan))
            idx = np.arange(counter, counter + tl.size)
            sel = (idx % keep_every) == 0
            sel[-1] = True
            path_pts.append(kin.position[sel])
            path_speed.append(sp[sel])
            counter += tl.size
    data = {"T": T, "speed": speed, "feed": feed, "jerk": jerk, "few": few}
    if few and raw["t"]:
        data["raw"] = {k: np.concatenate([np.asarray(x) for x in v]) for k, v in raw.items()}
    data["path"] = np.concatenate(path_pts) if path_pts else np.zeros((0, 3))
    data["path_speed"] = np.concatenate(path_speed) if path_speed else np.zeros(0)
    return data


def _time_unit(T: float):
    if T >= 2 * 3600:
        return 3600.0, "h"
    if T >= 120:
        return 60.0, "min"
    return 1.0, "s"


def _band(ax, env, col, tscale, color, label):
    x = env.centres() / tscale
    lo, hi = env.lo[:, col], env.hi[:, col]
    ok = np.isfinite(lo) & np.isfinite(hi)
    lo = np.where(ok, lo, np.nan)
    hi = np.where(ok, hi, np.nan)
    ax.fill_between(x, lo, hi, color=color, alpha=0.35, linewidth=0, step="mid")
    ax.plot(x, hi, color=color, linewidth=0.6, drawstyle="steps-mid", label=label)
    ax.plot(x, lo, color=color, linewidth=0.6, drawstyle="steps-mid")


def write_plot(job, out) -> None:
    """Render the figure of ``job`` as PNG into the binary file ``out``."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
    except ImportError:
        raise InputError("--plot", None, "needs matplotlib: pip install 'jerkpost[plot]'") from None

    d = collect(job)
    tscale, tunit = _time_unit(d["T"])
    fig = plt.figure(figsize=(11, 8.5), dpi=110)
    gs = fig.add_gridspec(2, 2, height_ratios=(1, 1), width_ratios=(1.5, 1))
    ax_v = fig.add_subplot(gs[0, 0])
    ax_j = fig.add_subplot(gs[1, 0], sharex=ax_v)
    ax_p = fig.add_subplot(gs[:, 1])

    if d["few"] and "raw" in d:
        r = d["raw"]
        ax_v.plot(r["t"] / tscale, r["speed"], color="tab:blue", linewidth=1.0, label="path speed")
        ax_v.plot(r["t"] / tscale, r["feed"], color="black", linewidth=0.8, linestyle="--", label="programmed feed")
        for k in range(3):
            if np.any(np.abs(r["jerk"][:, k][np.isfinite(r["jerk"][:, k])]) > 0):
                ax_j.plot(r["t"] / tscale, r["jerk"][:, k], color=_COLORS[k], linewidth=0.9, label=f"j{AXES[k].lower()}")
    else:
        _band(ax_v, d["speed"], 0, tscale, "tab:blue", "path speed (min/max per bin)")
        _band(ax_v, d["feed"], 0, tscale, "black", "programmed feed")
        for k in range(3):
            if np.nanmax(np.abs(np.where(np.isfinite(d["jerk"].hi[:, k]), d["jerk"].hi[:, k], 0))) > 0 or \
               np.nanmax(np.abs(np.where(np.isfinite(d["jerk"].lo[:, k]), d["jerk"].lo[:, k], 0))) > 0:
                _band(ax_j, d["jerk"], k, tscale, _COLORS[k], f"j{AXES[k].lower()} (min/max per bin)")
    for k in range(3):
        J = float(job.limits.jerk[k])
        if math.isfinite(J):
            for sgn in (1, -1):
                ax_j.axhline(sgn * J, color=_COLORS[k], linestyle=":", linewidth=1.0,
                             label=f"±J{AXES[k].lower()} = {J:g}" if sgn == 1 else None)
    ax_v.set_ylabel("speed (mm/s)")
    ax_v.set_title(f"{job.name}: planned {job.duration:.4g} s")
    ax_v.legend(loc="upper right", fontsize=8)
    ax_v.grid(alpha=0.3)
    ax_j.set_ylabel("axis jerk (mm/s³)")
    ax_j.set_xlabel(f"time ({tunit})")
    ax_j.legend(loc="upper right", fontsize=8, ncol=2)
    ax_j.grid(alpha=0.3)

    P, S = d["path"], d["path_speed"]
    if P.shape[0] >= 2:
        spans = P.max(axis=0) - P.min(axis=0)
        a, b = sorted(np.argsort(spans)[-2:])
        seg = np.stack([P[:-1][:, [a, b]], P[1:][:, [a, b]]], axis=1)
        lc = LineCollection(seg, cmap="viridis", linewidths=1.2)
        lc.set_array(0.5 * (S[:-1] + S[1:]))
        ax_p.add_collection(lc)
        ax_p.autoscale()
        ax_p.set_aspect("equal", adjustable="datalim")
        fig.colorbar(lc, ax=ax_p, label="path speed (mm/s)", shrink=0.8)
        ax_p.set_xlabel(f"{AXES[a]} (mm)")
        ax_p.set_ylabel(f"{AXES[b]} (mm)")
    ax_p.set_title("path coloured by speed")
    fig.tight_layout()
    fig.savefig(out, format="png", metadata={"Software": None})
    plt.close(fig)
