"""The plot: what it shows (speed on the planned scale, limits and where they bind, the
path in the view that carries the motion, a title with room), that it keeps the
extremes of long programs, and that it leaves a library caller's matplotlib alone."""

import dataclasses
import io

import numpy as np
import pytest

from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.plan import Plan, PlanPiece
from jerkpost.postproc.output.plot import BIND, BINS, _sample_times, collect, make_figure, write_plot
from tests.helpers.synthetic_job import _U, SepticTiming, line_job

matplotlib = pytest.importorskip("matplotlib")

L = 3.0
T = 0.8
#: peaks of the septic law's derivatives, from a fine grid
_TAU = np.linspace(0, 1, 400001)
PEAK = {n: float(np.max(np.abs(_U.deriv(n)(_TAU)))) for n in (1, 2, 3)}


def _x_job(feed=20.0, limits=None):
    job = line_job(["G21"], [[0, 0, 0], [L, 0, 0]], T, [feed])
    return dataclasses.replace(job, limits=limits) if limits is not None else job


def _path_axes(fig):
    return next(ax for ax in fig.axes if ax.get_title(loc="left").startswith("path"))


@pytest.mark.slow  # up to 1.1 s (measured 2026-12-21, full suite on 2 cores)
def test_png_for_a_short_job():
    job = line_job(["G21"], [[0, 0, 0], [3, 0, 0], [3, 4, 1]], 0.8, [20.0, 10.0], dwell=0.2)
    buf = io.BytesIO()
    write_plot(job, buf)
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n"
    d = collect(job)
    assert d.few and d.speed.hi.shape == (BINS, 1)
    # the envelope holds the true peak speed of the septic law: 35/16 * L / T
    assert np.nanmax(d.speed.hi) == pytest.approx(35 / 16 * (3 + np.sqrt(17)) / 0.8, rel=1e-3)


def test_envelope_keeps_extremes_when_decimating():
    job = line_job(["G21"], [[0, 0, 0], [3, 0, 0]], 600.0, [20.0])  # 600 s at 1 ms: decimated
    d = collect(job)
    assert not d.few
    # the largest (signed) jerk of the septic law, found on a fine grid
    assert np.nanmax(d.kin["jerk"].hi[:, 0]) == pytest.approx(3 * np.max(_U.deriv(3)(_TAU)) / 600.0**3, rel=1e-3)
    assert d.path.shape[0] <= 20_001


def test_short_phases_of_a_long_plan_are_sampled():
    """A 2-hour plan sampled every T / MAX_SAMPLES (18 ms) still gets samples inside
    a 4 ms piece of its plan: just after its start, in its middle, just before its end."""
    pieces = (PlanPiece(0.0, 100.0, 0.0, 0.1), PlanPiece(100.0, 100.004, 0.1, 0.2, 0, 1, "jerk"),
              PlanPiece(100.004, 7200.0, 0.2, 1.0))
    plan = Plan(None, SepticTiming(7200.0), "test", pieces)
    t = _sample_times(plan, 7200.0 / 400_000)
    inside = t[(t > 100.0) & (t < 100.004)]
    assert inside.size >= 3 and np.any(np.isclose(inside, 100.002, rtol=0, atol=1e-9))
    assert inside.min() - 100.0 < 1e-3 and 100.004 - inside.max() < 1e-3
    assert np.all(np.diff(t) > 0) and t[0] == 0 and t[-1] == 7200.0


def test_where_each_limit_binds_is_marked():
    speed = L * PEAK[1] / T
    jerk = L * PEAK[3] / T**3
    # the X jerk limit is the plan's peak jerk; velocity and acceleration have room
    job = _x_job(feed=speed, limits=AxisLimits(jerk=[jerk, 1, 1], acceleration=[1e9] * 3, velocity=[2 * speed] * 3))
    d = collect(job)
    j = d.raw["jerk"][:, 0]
    ok = np.isfinite(j)
    want = np.abs(j[ok]) >= BIND * jerk
    got = d.raw["bind_jerk"][ok, 0] > 0.5
    assert 0 < want.sum() < want.size and np.array_equal(got, want)
    assert not np.any(d.raw["bind_velocity"][ok] > 0.5) and not np.any(d.raw["bind_acceleration"][ok] > 0.5)
    # the feed is the peak speed: it binds around the middle of the move, and only there
    s, bf = d.raw["speed"][ok], d.raw["bind_feed"][ok] > 0.5
    assert 0 < bf.sum() < bf.size and np.array_equal(bf, s >= BIND * speed)
    # the bins say the same in a decimated plot
    assert np.any(d.binds["jerk"].hi[:, 0] > 0.5) and not np.any(d.binds["jerk"].hi[:, 1:] > 0.5)


def test_speed_axis_is_scaled_to_the_planned_speed_not_the_feed():
    peak = L * PEAK[1] / T
    fig = make_figure(_x_job(feed=100 * peak))  # a feed far above anything the plan reaches
    ax = fig.axes[0]
    assert ax.get_ylabel() == "speed (mm/s)"
    assert peak < ax.get_ylim()[1] < 1.5 * peak
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("above the scale" in t and f"{100 * peak:.4g}" in t for t in legend)


def test_limits_are_drawn_where_they_can_be_read():
    jerk = L * PEAK[3] / T**3
    fig = make_figure(_x_job(limits=AxisLimits(jerk=[jerk * 1.01, 1, 1], velocity=[1e6] * 3)))
    jerk_ax = next(ax for ax in fig.axes if ax.get_ylabel().startswith("jerk"))
    levels = sorted(round(line.get_ydata()[0], 6) for line in jerk_ax.get_lines() if line.get_linestyle() == ":")
    assert levels == pytest.approx([-jerk * 1.01, jerk * 1.01])
    vel_ax = next(ax for ax in fig.axes if ax.get_ylabel().startswith("velocity"))
    assert "off the scale: Vx 1e+06" in vel_ax.get_title(loc="left")  # a far limit is named, not drawn


def test_rapids_neither_scale_the_speed_nor_make_a_flat_cut_3d():
    """A planar cut between rapids that move Z: the speed axis follows the cut, the
    path is drawn in the plane of the cut."""
    cut = line_job(["G21"], [[0, 0, 0], [20, 0, 0], [20, 10, 0]], 4.0, [10.0, 10.0])
    rapid = line_job(["G21"], [[20, 10, 0], [0, 0, 40]], 0.5, [500.0])
    rapid_seg = dataclasses.replace(rapid.segments[0], kind="rapid", feed=None, feed_breaks=None)
    from jerkpost.postproc.output.timeline import MoveItem, build_timeline

    items = [MoveItem(cut.plans[0], cut.segments[0].block_u, np.array([3, 4]), "feed"),
             MoveItem(rapid.plans[0], rapid_seg.block_u, np.array([5]), "rapid")]
    job = dataclasses.replace(cut, segments=(cut.segments[0], rapid_seg), plans=(cut.plans[0], rapid.plans[0]),
                              timeline=build_timeline(items), starts=(0.0, 4.0))
    fig = make_figure(job)
    d = collect(job)
    assert d.cut_peak < 0.2 * np.nanmax(d.speed.hi)  # the rapid is much faster than the cut
    assert fig.axes[0].get_ylim()[1] < 1.5 * d.cut_peak
    assert "rapids up to" in " ".join(t.get_text() for t in fig.axes[0].get_legend().get_texts())
    ax = _path_axes(fig)
    assert ax.name == "rectilinear" and (ax.get_xlabel(), ax.get_ylabel()) == ("X (mm)", "Y (mm)")


def test_path_is_drawn_in_the_view_that_carries_the_motion():
    helix = line_job(["G21"], [[0, 0, 0], [10, 0, -3], [10, 8, -6], [0, 8, -9]], 1.0, [30.0] * 3)
    assert _path_axes(make_figure(helix)).name == "3d"
    xz = line_job(["G21"], [[0, 0, 0], [10, 0, -3], [20, 0.01, 0], [30, 0, -5]], 1.0, [30.0] * 3)
    ax = _path_axes(make_figure(xz))
    assert ax.name == "rectilinear" and (ax.get_xlabel(), ax.get_ylabel()) == ("X (mm)", "Z (mm)")


def test_a_plunge_into_a_planar_pocket_keeps_the_pocket_plane():
    """The Z extent of the plunge (10 mm) is 20 % of the pocket's (50 mm), but the cut
    travels in XY: the plane view, not 3-D."""
    square = [[0, 0, 10], [0, 0, 0]]
    for r in (25, 20, 15, 10, 5):
        square += [[r, -r, 0], [r, r, 0], [-r, r, 0], [-r, -r, 0], [r, -r, 0]]
    ax = _path_axes(make_figure(line_job(["G21"], square, 5.0, [30.0] * (len(square) - 1))))
    assert ax.name == "rectilinear" and (ax.get_xlabel(), ax.get_ylabel()) == ("X (mm)", "Y (mm)")


def test_a_surfacing_raster_is_seen_from_above():
    """Passes along X over a relief: Z travels more than Y (the step-overs), yet the
    raster's footprint is the XY plane, and that is the view."""
    pts = []
    for i in range(6):
        xs = np.linspace(0, 50, 26) if i % 2 == 0 else np.linspace(50, 0, 26)
        pts += [[x, 2.0 * i, 0.5 * np.sin(x / 4)] for x in xs]
    ax = _path_axes(make_figure(line_job(["G21"], pts, 20.0, [20.0] * (len(pts) - 1))))
    assert ax.name == "rectilinear" and (ax.get_xlabel(), ax.get_ylabel()) == ("X (mm)", "Y (mm)")


def test_the_title_has_room():
    job = line_job(["G21"], [[0, 0, 0], [10, 0, -3], [10, 8, -6]], 1.0, [30.0] * 2, name="a_program_name_" * 4 + ".ngc")
    fig = make_figure(job)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    title = fig._suptitle.get_window_extent(r)
    for ax in fig.axes:
        assert not title.overlaps(ax.get_window_extent(r)), ax.get_title(loc="left")
        for loc in ("left", "center"):
            t = ax.title if loc == "center" else ax._left_title
            if t.get_text():
                assert not title.overlaps(t.get_window_extent(r)), t.get_text()


def test_write_plot_leaves_a_library_callers_matplotlib_alone():
    """write_plot once switched the backend to Agg (matplotlib.use) and drew through
    pyplot's global figure manager; it must do neither."""
    import matplotlib.pyplot as plt

    before = matplotlib.get_backend()
    matplotlib.use("pdf", force=True)
    try:
        figs = plt.get_fignums()
        write_plot(_x_job(), io.BytesIO())
        assert matplotlib.get_backend() == "pdf"
        assert plt.get_fignums() == figs
    finally:
        matplotlib.use(before, force=True)
