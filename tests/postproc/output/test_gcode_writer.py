"""Re-fed G-code on hand-built jobs (known timing law), both modes, rs274-checked."""

import io
import re
from dataclasses import dataclass

import numpy as np
import pytest

from tests.helpers.rs274 import canonical_path, hausdorff, requires_rs274, run_rs274
from jerkpost.planner.plan import ParamState, Plan
from jerkpost.postproc.output.gcode_writer import find_feed_words, format_coord, format_feed, set_feed, write_gcode
from tests.helpers.synthetic_job import line_job

PTS = [[0, 0, 0], [10, 0, 0], [10, 5, -1], [4, 5, -1]]
#: programmed feeds (mm/s) above the synthetic plan's speeds (its peak is 15.4 mm/s), as
#: a real plan's are; SLOW_FEEDS are below them on the last two blocks
FEEDS = [40.0, 20.0, 20.0]
SLOW_FEEDS = [20.0, 10.0, 10.0]


def _out(job, mode="blocks"):
    s = io.StringIO()
    write_gcode(job, s, mode)
    return s.getvalue()


@pytest.fixture
def job():
    return line_job(["(header comment)", "G21 G90 G17", "G0 X0 Y0 Z0"], PTS, 3.0, FEEDS, dwell=0.5)


def test_feed_words_outside_comments_only():
    assert [m.group(1) for m in find_feed_words("G1 X1 F300 (F100) ; F5")] == ["300"]
    # LinuxCNC reads "F 3 00" as F300: the new value replaces the whole number (it left
    # "F250 00", which reads as F25000)
    assert set_feed("G1 X1 0 F 3 00 (c)", "250") == "G1 X1 0 F 250 (c)"
    assert set_feed("G1 X5 F1 . 5 M8", "2") == "G1 X5 F2 M8"
    assert set_feed("G1 X1 F300 (keep F9)", "12.5") == "G1 X1 F12.5 (keep F9)"
    assert set_feed("G1 X1 (cut)", "12.5") == "G1 X1 F12.5 (cut)"
    assert set_feed("G1 X1 ; cut", "7") == "G1 X1 F7 ; cut"
    assert set_feed("n10 g1 x1 f.5", "2") == "n10 g1 x1 f2"


def test_number_formats_are_deterministic_and_plain():
    assert format_feed(60000.0) == "60000"
    assert format_feed(1234.5678) == "1234.57"
    assert format_feed(0.000123456789) == "0.000123457"
    assert format_feed(1.5e7) == "15000000"
    assert format_coord(-0.0000001, "mm") == "0"
    assert format_coord(1.23456789, "inch") == "1.2345679"
    with pytest.raises(ValueError):
        format_feed(0.0)


def test_feed_text_is_numpys_positional_six_digits_everywhere():
    # format_feed's fast path (Python's .6g between 1e-4 and 1e5) against numpy's
    # positional form, on random values, values at two decimals, halves and the edges
    rng = np.random.default_rng(7)
    values = np.concatenate([10 ** rng.uniform(-5, 8, 20000), np.round(rng.uniform(0, 60000, 5000), 2),
                             np.arange(1, 5001) * 0.5 + 0.05, [1e-4, 9.99995e-5, 99999.95, 99999.949, 1e5, 999999.5]])
    for v in values[values > 0]:
        want = np.format_float_positional(v, precision=6, unique=False, fractional=False, trim="-")
        assert format_feed(float(v)) == want, v


def test_blocks_mode_feed_is_mean_speed_and_nothing_else_changes(job):
    out = _out(job).splitlines()
    src = [b.source.text for b in job.program.blocks]
    assert len(out) == len(src)
    motions = {b.source.line: b for b in job.program.motions}
    for ln, (a, b) in enumerate(zip(src, out), start=1):
        if ln not in motions:
            assert a == b
            continue
        m = motions[ln]
        assert re.sub(r"\s*F\S+", "", a) == re.sub(r"\s*F\S+", "", b)
        t0, t1 = job.block_timing(m)
        f = float(find_feed_words(b)[-1].group(1))
        assert f == pytest.approx(m.geometry.length / (t1 - t0) * 60.0, rel=1e-5)


def test_blocks_mode_durations_add_up_to_the_plan(job):
    out = _out(job)
    total, feed = 0.0, None
    for b, line in zip(job.program.blocks, out.splitlines()):
        w = find_feed_words(line)
        if w:
            feed = float(w[-1].group(1))
        if b in job.program.motions:
            total += b.geometry.length / feed * 60.0
    assert total == pytest.approx(job.plans[0].duration, rel=1e-5)


@dataclass(frozen=True)
class _Cruise:
    """u = t / T: constant path speed (not rest to rest; enough for the writer)."""

    duration: float

    def state(self, t):
        t = np.asarray(t, dtype=float)
        return ParamState(t / self.duration, np.full(t.shape, 1 / self.duration), 0 * t, 0 * t)

    def time_at(self, u):
        return np.asarray(u, dtype=float) * self.duration


def test_blocks_mode_never_feeds_faster_than_programmed():
    """F = L / dt is capped at the block's programmed F: a plan holds the feed along its
    fitted curve, which is shorter than the blocks where it rounds their corners, so a
    block's mean speed over its own length can be above it (25 % with ``--tolerance 1``
    on 1 mm corners, found by a sweep of generated programs).  Here the synthetic plan
    runs the last two blocks faster than their 10 mm/s: they get F600, and the blocks
    then take longer than the plan."""
    job = line_job(["(header comment)", "G21 G90 G17", "G0 X0 Y0 Z0"], PTS, 3.0, SLOW_FEEDS, dwell=0.5)
    out = _out(job).splitlines()
    feed, total, capped = None, 0.0, 0
    for b, line in zip(job.program.blocks, out):
        w = find_feed_words(line)
        if w:
            feed = float(w[-1].group(1))
        if b in job.program.motions:
            t0, t1 = job.block_timing(b)
            mean = b.geometry.length / (t1 - t0) * 60.0
            assert feed == pytest.approx(min(mean, b.feed * 60.0), rel=1e-5)
            assert feed <= b.feed * 60.0
            capped += mean > b.feed * 60.0
            total += b.geometry.length / feed * 60.0
    assert capped >= 1
    assert total > job.plans[0].duration


def test_blocks_mode_leaves_blocks_the_plan_did_not_change():
    # every block at its programmed 10 mm/s: the output must be the input, byte for byte
    pts = [[0, 0, 0], [6, 0, 0], [6, 8, 0]]
    job = line_job(["G21"], pts, 1.4, [10.0, 10.0])
    plan = Plan(job.plans[0].path, _Cruise(1.4), "test")
    object.__setattr__(job, "plans", (plan,))
    object.__setattr__(job, "block_index", {id(m): tuple(1.4 * u for u in (a, b))
                                            for m, a, b in zip(job.program.motions, [0, 6 / 14], [6 / 14, 1])})
    src = "".join(b.source.text + "\n" for b in job.program.blocks)
    assert _out(job) == src


def test_inch_program_keeps_inches_and_inch_per_minute():
    job = line_job(["G20 G90"], [[0, 0, 0], [25.4, 0, 0], [25.4, 50.8, 0]], 2.0, [40.0, 40.0], units="inch")
    out = _out(job).splitlines()
    assert out[1].startswith("G1 X1 Y0 Z0 F")
    t0, t1 = job.block_timing(job.program.motions[0])
    assert float(find_feed_words(out[1])[-1].group(1)) == pytest.approx(1.0 / (t1 - t0) * 60, rel=1e-5)
    inv = _out(job, "inverse-time")
    xs = [float(m) for m in re.findall(r"X(-?[\d.]+)", inv)]
    assert max(xs) == pytest.approx(1.0, abs=1e-7)  # inches, not mm
    assert "G94 F94.4882" in inv  # 40 mm/s in inch/min, restored after the segment


def test_inverse_time_moves_add_up_and_lie_on_the_path(job):
    out = _out(job, "inverse-time")
    lines = out.splitlines()
    i = lines.index("G90 G93")
    moves = [ln for ln in lines if ln.startswith("G1 ")]
    total = sum(60.0 / float(find_feed_words(ln)[-1].group(1)) for ln in moves)
    assert total == pytest.approx(job.plans[0].duration, rel=1e-5)
    assert lines[i - 1].startswith("(jerkpost: lines 4-6 resampled every 1 ms")
    assert "G94 F1200" in lines  # the last block's 20 mm/s, restored after the segment
    assert lines[-2:] == ["G4 P0.5", "M2"]
    pos = np.zeros(3)
    pts = []
    for ln in moves:
        for a, v in re.findall(r"([XYZ])(-?[\d.]+)", ln):
            pos["XYZ".index(a)] = float(v)
        pts.append(pos.copy())
    pts = np.array(pts)
    from tests.helpers.rs274 import point_to_polyline

    assert point_to_polyline(pts, np.array(PTS, dtype=float)).max() < 1e-6
    np.testing.assert_allclose(pts[-1], PTS[-1], atol=1e-6)
    # at most one move per period: the time of each move is a multiple of Ts
    dts = np.array([60.0 / float(find_feed_words(ln)[-1].group(1)) for ln in moves[:-1]])
    np.testing.assert_allclose(dts / 0.001, np.rint(dts / 0.001), atol=1e-3)


def test_deterministic(job):
    assert _out(job) == _out(job)
    assert _out(job, "inverse-time") == _out(job, "inverse-time")


@requires_rs274
@pytest.mark.parametrize("mode", ["blocks", "inverse-time"])
def test_rs274_accepts_output_and_path_matches_input(job, mode, tmp_path):
    src = tmp_path / "in.ngc"
    src.write_text("".join(b.source.text + "\n" for b in job.program.blocks))
    dst = tmp_path / "out.ngc"
    dst.write_text(_out(job, mode))
    ref_in, ref_out = run_rs274(src), run_rs274(dst)
    assert ref_in.ok and not ref_in.messages, ref_in.messages[:5]
    assert ref_out.ok and not ref_out.messages, ref_out.messages[:5]
    p_in, *_ = canonical_path(ref_in)
    p_out, *_ = canonical_path(ref_out)
    # within the tolerance (0.01 mm; the synthetic job passes its corners moving, so the
    # resampled chords cut them by up to v Ts / 2), rs274's 4 decimals, and the hausdorff
    # bound's own step (0.001 mm)
    assert hausdorff(p_in, p_out, 0.001) <= 0.01 + 1e-4 + 0.001


def _pad(n):
    return "(" + "x" * (n - 2) + ")"


LIMITS_LONG = dict(jerk=[500.0, 500.0, 500.0], acceleration=[1000.0, 1000.0, 1000.0])


def _long_job(text):
    from jerkpost.planner.limits import AxisLimits
    from jerkpost.postproc.api import retime

    return retime(text, AxisLimits(**LIMITS_LONG), name="long.ngc")


#: a 248-character move without an F word after one with F1000, then one with its own F
LONG = f"G21 G90\nG0 X0 Y0\nG1 X10 Y0 F1000\nG1 X10 Y3 {_pad(238)}\nG1 X12 Y3 F1000 {_pad(234)}\nG1 X20 Y3 F1000\nM2\n"


def test_a_line_its_new_feed_takes_past_252_characters_gets_its_feed_on_a_line_before():
    """LinuxCNC reads lines of 252 characters at most (the reader refuses longer ones).
    A move whose planned F would take it past that gets the F on a line of its own
    before it, and the line loses its own F word (F is modal); a block-deleted line's
    F line is block-deleted with it."""
    src = LONG.splitlines()
    assert [len(s) for s in src][3:5] == [248, 250]
    lines = _out(_long_job(LONG)).splitlines()
    assert max(map(len, lines)) <= 252
    assert re.fullmatch(r"F[\d.]+", lines[3]) and lines[4] == src[3]
    assert re.fullmatch(r"F[\d.]+", lines[5]) and lines[6] == f"G1 X12 Y3 {_pad(234)}"
    assert lines[:3] == [src[0], src[1], set_feed(src[2], lines[2].split("F")[1])] and lines[7:] != src[5:]
    deleted = LONG.replace("G1 X12 Y3", "/G1 X12 Y3")
    lines = _out(_long_job(deleted)).splitlines()
    assert re.fullmatch(r"/F[\d.]+", lines[5]) and lines[6] == f"/G1 X12 Y3 {_pad(234)}"


@requires_rs274
def test_rs274_runs_a_feed_on_a_line_of_its_own_as_planned(tmp_path):
    lines = _out(_long_job(LONG)).splitlines()
    src, dst = tmp_path / "in.ngc", tmp_path / "out.ngc"
    src.write_text(LONG)
    dst.write_text("\n".join(lines) + "\n")
    # rs274 itself, on the lines as written (run_rs274 numbers them, which would take
    # these past 252)
    import subprocess

    from tests.helpers.rs274 import RS274

    def canon(path):
        p = subprocess.run([RS274, "-g", str(path)], capture_output=True, text=True, timeout=60,
                           stdin=subprocess.DEVNULL)
        assert p.returncode == 0 and "too long" not in p.stdout + p.stderr, p.stdout + p.stderr
        return [c.split("N.....")[1].strip() for c in p.stdout.splitlines()
                if re.search(r"STRAIGHT_|SET_FEED_RATE", c)]

    ref_in, ref_out = canon(src), canon(dst)
    assert [c for c in ref_out if "STRAIGHT" in c] == [c for c in ref_in if "STRAIGHT" in c]
    # each feed move at the F the writer gave its block
    feeds = [float(c[14:-1]) for c in ref_out if c.startswith("SET_FEED_RATE")][:4]
    assert feeds == pytest.approx([float(lines[2].split("F")[1]), float(lines[3][1:]), float(lines[5][1:]),
                                   float(lines[7].split("F")[1])], abs=1e-4)


@pytest.mark.parametrize("text", [
    f"G21 G90\nG0 X0 Y0\nG93\nG1 X10 Y0 F30 {_pad(238)}\nG94\nM2\n",  # G93: an F on every move line
    f"G21 G90\nG0 X0 Y0\nG94 G1 X10 Y0 F9999 {_pad(230)}\nM2\n",  # F before the line's G94 is not the same
])
def test_a_line_its_feed_cannot_leave_past_252_characters_is_refused_at_its_line(text):
    from jerkpost.postproc.errors import InputError

    job = _long_job(text)
    line = next(k + 1 for k, s in enumerate(text.splitlines()) if len(s) > 200)
    with pytest.raises(InputError, match=f"^long.ngc:{line}: with its planned feed .* LinuxCNC reads at most 252"):
        _out(job)


@pytest.mark.parametrize("text, kept", [
    ("G1 X1 M8 S100 (c)", "M8 S100 (c)"),
    ("G1 X1 0 F 3 00", ""),  # spaces inside numbers, as LinuxCNC reads them: X10 F300
    ("G1 Y 1 . 5 M9", "M9"),
    ("G1 Y[5 NE 4] X[1 + [2 * 3]] M8", "M8"),  # constant expressions, kept raw by the reader
    ("G53 G1 X0 Y0 F200", ""),  # G53 modifies the line's move only
    ("G1 X1 (feed)", "(feed)"),  # nothing but motion: its comment stays
    ("N10 G1 X1", ""),
    ("G64 P0.01 Q0.02 G1 X1", "G64 P0.01 Q0.02"),  # G64's P and Q are not the move's
    ("G4 P0.5", "G4 P0.5"),
    ("/G1 X1 M8", "/ M8"),
    ("G1 X5 F99 M8 S1200 ; semi", "M8 S1200 ; semi"),
])
def test_strip_motion_keeps_every_word_but_the_motion(text, kept):
    """Inverse-time G-code keeps the non-motion words of a resampled line; what is left
    must read as LinuxCNC reads it (found by a sweep: 'G1 X1 0' left '0', 'Y[5 NE 4]'
    left 'Y[5 N]', 'G53 G1 ..' left 'G53', and rs274 refused each)."""
    from jerkpost.postproc.output.gcode_writer import strip_motion

    assert strip_motion(text) == kept


@pytest.mark.parametrize("text, line, what", [
    ("G21 G90 G0 X0 Y0 Z5\nG81 X5 Y0 Z-2 R1 F100\nG80\nM2\n", 2, "canned cycle"),
    ("G21 G90 G0 X0 Y0 Z0\nG52 X10 Y5\nG0 X0 Y0\nG1 X5 F200\nG52 X0 Y0\nM2\n", 4, "work offset"),
    ("G21 G90\nG10 L2 P1 R30\nG0 X0 Y0 Z0\nG1 X5 F200\nM2\n", 4, "rotation"),
])
def test_inverse_time_refuses_what_it_cannot_write_back(tmp_path, text, line, what):
    """A canned cycle would be left without its motion, and moves under an offset
    would be written in machine coordinates with the offset still in force (rs274 ran
    such outputs 10-25 mm off the path): refused at the line, before planning, and by
    the writer itself; blocks mode writes them."""
    from click.testing import CliRunner

    from jerkpost.planner.limits import AxisLimits
    from jerkpost.postproc.api import retime
    from jerkpost.postproc.cli import main
    from jerkpost.postproc.errors import InputError

    src = tmp_path / "p.ngc"
    src.write_text(text)
    lim = ["--jx", "500", "--jy", "500", "--jz", "500"]
    r = CliRunner().invoke(main, [str(src), "-o", str(tmp_path / "o.ngc"), "--mode", "inverse-time", *lim])
    assert r.exit_code == 2 and f"p.ngc:{line}: cannot write inverse-time G-code" in r.output and what in r.output
    assert not (tmp_path / "o.ngc").exists()
    job = retime(text, AxisLimits(jerk=[500.0] * 3), name="p.ngc")
    with pytest.raises(InputError, match=f"^p.ngc:{line}: cannot write inverse-time"):
        _out(job, "inverse-time")
    assert _out(job, "blocks")


@requires_rs274
def test_rs274_reads_the_inverse_time_output_of_unusual_words(tmp_path):
    text = ("G21 G90 G0 X0 Y0 Z0\nG1 X1 0 F 3 00 M8 (spaces in numbers)\nG1 Y[5 NE 4] (an expression)\n"
            "G53 G1 X0 Y0\nG64 P0.01 G1 X2 (modes on a move)\nM9\nM2\n")
    from jerkpost.planner.limits import AxisLimits
    from jerkpost.postproc.api import retime

    job = retime(text, AxisLimits(jerk=[5e4] * 3, acceleration=[3000.0] * 3), name="w.ngc")
    src, dst = tmp_path / "in.ngc", tmp_path / "out.ngc"
    src.write_text(text)
    dst.write_text(_out(job, "inverse-time"))
    ref_in, ref_out = run_rs274(src), run_rs274(dst)
    assert ref_in.ok and ref_out.ok and not ref_out.messages, (ref_out.error, ref_out.messages[:5])
    p_in, *_ = canonical_path(ref_in)
    p_out, *_ = canonical_path(ref_out)
    assert hausdorff(p_in, p_out, 0.001) <= 0.01 + 1e-4 + 0.001
    names = [c.name for c in ref_out.commands]
    assert "FLOOD_ON" in names and "FLOOD_OFF" in names and names.count("COMMENT") >= 3
