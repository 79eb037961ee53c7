"""`jerkpost verify`: streams known to hold their limits pass, streams that break one by
2 % fail, and bad input gets FILE:LINE: message and exit status 2 (postproc/verify.py)."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from jerkpost.planner.limits import AxisLimits
from jerkpost.postproc.gcode.program import Line, Modal, Motion, Program, Source
from jerkpost.postproc.cli import verify_command
from jerkpost.postproc.verify.check import DEFAULT_ALLOWANCE, read_stream, verify_stream
from tests.helpers.jerk_profiles import (
    LINE_A, LINE_D, LINE_DIRECTION, LINE_J, LINE_PERIOD, LINE_START, LINE_V, line_scurve_samples,
)

T = LINE_PERIOD
DIRECTION, START = LINE_DIRECTION, LINE_START
J, A, V, D = LINE_J, LINE_A, LINE_V, LINE_D
_scurve_samples = line_scurve_samples


def _write_csv(path, t, pos, fmt, header="t,x,y,z", extra_cols=None):
    rows = [header]
    for i in range(t.size):
        vals = [fmt % t[i]] + [fmt % p for p in pos[i]]
        if extra_cols is not None:
            vals += [str(c) for c in extra_cols[i]]
        rows.append(",".join(vals))
    path.write_text("\n".join(rows) + "\n")
    return path


FORMATS = {"12 digits": "%.12g", "4 decimals": "%.4f"}


def _limit_args(scale_j=1.0, scale_a=1.0, scale_v=1.0):
    """Limits at which the true axis peaks are the given fractions of the limit."""
    args = []
    for k, ax in enumerate("xyz"):
        args += [f"--j{ax}", repr(float(DIRECTION[k] * J / scale_j))]
        args += [f"--a{ax}", repr(float(DIRECTION[k] * A / scale_a))]
        args += [f"--v{ax}", repr(float(DIRECTION[k] * V / scale_v))]
    return args


def _run(args):
    return CliRunner().invoke(verify_command, args)


@pytest.fixture(params=list(FORMATS))
def scurve_csv(request, tmp_path):
    t, pos, _ = _scurve_samples()
    return _write_csv(tmp_path / "scurve.csv", t, pos, FORMATS[request.param])


def test_exact_scurve_at_its_limits_passes(scurve_csv):
    # the true peaks sit exactly at every limit: rounding must not fail it
    r = _run([str(scurve_csv)] + _limit_args())
    assert r.exit_code == 0, r.output
    assert "every limit holds" in r.output
    assert "starts at rest: yes" in r.output and "ends at rest: yes" in r.output


@pytest.mark.parametrize("quantity", ["jerk", "acceleration", "velocity"])
def test_scurve_two_percent_over_one_limit_fails(scurve_csv, tmp_path, quantity):
    scale = {"scale_j": 1.0, "scale_a": 1.0, "scale_v": 1.0}
    scale["scale_" + quantity[0]] = 1.02
    out = tmp_path / "rep.json"
    r = _run([str(scurve_csv), "--json", str(out)] + _limit_args(**scale))
    assert r.exit_code == 3, r.output
    rep = json.loads(out.read_text())
    assert rep["ok"] is False and rep["exit_status"] == 3
    for e in rep["extremes"]:
        if e["quantity"] == quantity:
            assert 1.0 + DEFAULT_ALLOWANCE < e["ratio"] < 1.03, e
        else:
            assert e["ratio"] <= 1.0 + DEFAULT_ALLOWANCE, e


def test_where_the_jerk_peak_happens(tmp_path):
    t, pos, dur = _scurve_samples()
    lines = np.where(t < sum(dur) / 2, 10, 20)
    csv = _write_csv(tmp_path / "s.csv", t, pos, "%.12g", header="t,x,y,z,line", extra_cols=lines[:, None])
    rep = verify_stream(read_stream(str(csv)), AxisLimits(jerk=DIRECTION * J, acceleration=DIRECTION * A))
    for e in rep.extremes:
        if e.quantity == "jerk":
            edges = np.cumsum([0.0] + list(dur))
            phase = np.searchsorted(edges, e.time) - 1
            assert phase in (0, 2, 4, 6), e  # a jerk phase
            assert e.line == (10 if e.time < sum(dur) / 2 else 20)
        if e.quantity == "acceleration":
            assert dur[0] <= e.time <= dur[0] + dur[1] or e.time >= sum(dur[:5])
    assert rep.ok


@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.parametrize("factor, expect", [(0.995, 0), (1.02, 3)])
def test_sinusoid_with_known_derivatives(tmp_path, fmt, factor, expect):
    # x = R sin(w t): |v| = R w, |a| = R w^2, |j| = R w^3; a fragment, so --ends trim
    R, w = 30.0, 2.5
    t = np.arange(0, 5.0, T)
    pos = np.column_stack([17.2 + R * np.sin(w * t), -3.3 + 0.5 * R * np.cos(w * t)])
    csv = _write_csv(tmp_path / "sin.csv", t, pos, FORMATS[fmt], header="T,X,Y")
    args = [str(csv), "--ends", "trim"]
    for k, ax in enumerate("xy"):
        amp = R * (1.0 if k == 0 else 0.5)
        args += [f"--v{ax}", repr(float(amp * w / factor)), f"--a{ax}", repr(float(amp * w**2 / factor)),
                 f"--j{ax}", repr(float(amp * w**3 / factor))]
    r = _run(args)
    assert r.exit_code == (0 if factor < 1 else 3), r.output
    # the fail is about every quantity: all exceed by ~2 %
    if expect == 3:
        assert r.output.count("EXCEEDS") == 6
    else:
        assert "EXCEEDS" not in r.output


def test_motion_that_does_not_start_at_rest(tmp_path):
    t, pos, dur = _scurve_samples()
    cut = t >= dur[0] + 0.5 * dur[1]  # start while accelerating
    csv = _write_csv(tmp_path / "cut.csv", t[cut] - t[cut][0], pos[cut], "%.12g")
    r = _run([str(csv)] + _limit_args())
    assert "starts at rest: no" in r.output and "ends at rest: yes" in r.output
    # taken as a whole program, starting at speed is a step the machine cannot make
    assert r.exit_code == 3
    # as a fragment of a longer trace, only the limits inside it are checked
    r = _run([str(csv), "--ends", "trim"] + _limit_args())
    assert r.exit_code == 0, r.output


def test_npy_structured_and_plain(tmp_path):
    t, pos, _ = _scurve_samples()
    rec = np.zeros(t.size, dtype=[("t", "<f8"), ("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("line", "<i8")])
    rec["t"], rec["x"], rec["y"], rec["z"], rec["line"] = t, pos[:, 0], pos[:, 1], pos[:, 2], 7
    np.save(tmp_path / "s.npy", rec)
    np.save(tmp_path / "p.npy", np.column_stack([t, pos]))
    for name in ("s.npy", "p.npy"):
        r = _run([str(tmp_path / name)] + _limit_args())
        assert r.exit_code == 0, r.output
        r = _run([str(tmp_path / name)] + _limit_args(scale_j=1.02))
        assert r.exit_code == 3, r.output
    s = read_stream(str(tmp_path / "s.npy"))
    assert s.axes == (0, 1, 2) and s.line is not None and set(s.line) == {7}
    # 4-decimal data stored as float64 is recognised as such
    np.save(tmp_path / "r.npy", np.column_stack([t, np.round(pos, 4)]))
    assert read_stream(str(tmp_path / "r.npy")).quantum == pytest.approx((1e-4,) * 3)


def test_csv_precision_is_read_from_the_text(tmp_path):
    t, pos, _ = _scurve_samples()
    s4 = read_stream(str(_write_csv(tmp_path / "a.csv", t, pos, "%.4f")))
    assert s4.quantum == pytest.approx((1e-4,) * 3)
    s12 = read_stream(str(_write_csv(tmp_path / "b.csv", t, pos, "%.12g")))
    # largest |x| is below 100, |y| below 100, |z| below 100: 12 digits -> 1e-10
    assert all(q <= 1e-9 for q in s12.quantum)


def test_subset_of_axes_and_extra_columns(tmp_path):
    t, pos, _ = _scurve_samples()
    extra = np.column_stack([np.arange(t.size), np.zeros(t.size)])
    csv = _write_csv(tmp_path / "xy.csv", t, pos[:, :2], "%.12g", header="t,x,y,foo,bar", extra_cols=extra)
    s = read_stream(str(csv))
    assert s.axes == (0, 1)
    r = _run([str(csv), "--jx", repr(float(DIRECTION[0] * J / 1.02)), "--jy", repr(float(DIRECTION[1] * J))])
    assert r.exit_code == 3 and r.output.count("EXCEEDS") == 1


def test_machine_profile(tmp_path):
    t, pos, _ = _scurve_samples()
    csv = _write_csv(tmp_path / "s.csv", t, pos, "%.12g")
    # bundled LinuxCNC S-curve sample: 10000 / 1000 / 300 -- far above this motion
    r = _run([str(csv), "--machine", "linuxcnc_scurve"])
    assert r.exit_code == 0, r.output
    # an option overrides the profile on one axis
    r = _run([str(csv), "--machine", "linuxcnc_scurve", "--jz", repr(float(DIRECTION[2] * J / 1.02))])
    assert r.exit_code == 3, r.output
    prof = tmp_path / "m.toml"
    prof.write_text('name = "m"\n[units]\nlength = "mm"\n[axis.x]\njerk = -1\n')
    r = _run([str(csv), "--machine", str(prof)])
    assert r.exit_code == 2 and "jerk" in r.output and "Traceback" not in r.output


def test_json_to_stdout(tmp_path):
    t, pos, _ = _scurve_samples()
    csv = _write_csv(tmp_path / "s.csv", t, pos, "%.12g")
    r = _run([str(csv), "--json", "-"] + _limit_args())
    rep = json.loads(r.output)
    assert rep["ok"] is True and rep["samples"] == t.size
    assert rep["period"] == pytest.approx(T)
    jx = next(e for e in rep["extremes"] if e["axis"] == "X" and e["quantity"] == "jerk")
    assert jx["ratio"] == pytest.approx(1.0, abs=0.005)


def _line_program(points, name="prog.ngc"):
    blocks = []
    for i in range(len(points) - 1):
        g = Line(points[i], points[i + 1])
        blocks.append(Motion("line", g, 10.0, Source(name, 5 + i, f"G1 ({i})"), Modal()))
    return Program(name, tuple(blocks))


def test_deviation_from_the_programmed_path():
    t, pos, _ = _scurve_samples()
    end = START + D * DIRECTION
    mid = START + 0.5 * D * DIRECTION
    stream = read_stream_from_arrays(t, pos)
    limits = AxisLimits(jerk=DIRECTION * J)
    # the programmed line itself, in two blocks: deviation is rounding only
    rep = verify_stream(stream, limits, program=_line_program([START, mid, end]))
    assert rep.deviation < 1e-9
    # a programmed path bent sideways by 0.2 mm at its middle: the motion deviates by 0.2
    side = np.cross(DIRECTION, [0.0, 0.0, 1.0])
    side /= np.linalg.norm(side)
    rep = verify_stream(stream, limits, program=_line_program([START, mid + 0.2 * side, end]))
    assert rep.deviation == pytest.approx(0.2 * np.sqrt(1 - 0.0), rel=0.02)
    assert rep.deviation_line in (5, 6)
    assert abs(rep.deviation_time - t[np.argmin(np.linalg.norm(pos - mid, axis=1))]) < 0.01
    # without a line column the source line of each maximum comes from the program
    assert all(e.line in (5, 6) for e in rep.extremes)


def read_stream_from_arrays(t, pos):
    from jerkpost.postproc.verify.check import Stream

    return Stream("arrays", t, pos, (0, 1, 2), (0.0, 0.0, 0.0), 0.0)


@pytest.mark.parametrize(
    "text, where, message",
    [
        ("x,y,z\n1,2,3\n", ":1:", "no 't' column"),
        ("t,foo\n0,1\n0.001,2\n", ":1:", "no axis column"),
        ("t,x\n0,1\n0.001,zz\n0.002,3\n", ":3:", "not a number"),
        ("t,x\n0,1\n0.001\n", ":3:", "columns"),
        ("t,x\n0,1\n0.001,1\n0.0015,1\n0.0025,1\n", ":4:", "fixed period"),
        ("t,x\n", ":2:", "no samples"),
        ("", ":1:", "empty"),
        ("t,x\n0,1\n0,1\n", "", "increase"),
    ],
)
def test_bad_streams(tmp_path, text, where, message):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    r = _run([str(p), "--jx", "100"])
    assert r.exit_code == 2, r.output
    assert message in r.output
    assert f"bad.csv{where}" in r.output
    assert "Traceback" not in r.output


def test_one_sample_holds_one_position(tmp_path):
    # jerkpost writes one sample for a program with no moves: no motion, every limit holds
    p = tmp_path / "one.csv"
    p.write_text("t,x,y,z\n0,1.5,2,3\n")
    r = _run([str(p), "--json", "-"] + _limit_args())
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["samples"] == 1 and rep["ok"] and rep["start"]["at_rest"] and rep["end"]["at_rest"]
    assert {e["value"] for e in rep["extremes"]} == {0.0}
    empty = tmp_path / "empty.ngc"
    empty.write_text("%\n(no moves)\n%\n")
    assert _run([str(p), "--program", str(empty)] + _limit_args()).exit_code == 0
    moves = tmp_path / "moves.ngc"
    moves.write_text("G21 G90\nG1 X10 F600\nM2\n")
    r = _run([str(p), "--program", str(moves)] + _limit_args())
    assert r.exit_code == 2 and "one.csv:2:" in r.output and "does not follow" in r.output, r.output
    np.save(tmp_path / "one.npy", np.array([[0.0, 1.0, 2.0]]))
    assert _run([str(tmp_path / "one.npy")] + _limit_args()).exit_code == 0
    np.save(tmp_path / "none.npy", np.zeros((0, 3)))
    r = _run([str(tmp_path / "none.npy")] + _limit_args())
    assert r.exit_code == 2 and "no samples" in r.output


def test_bad_options(tmp_path):
    t, pos, _ = _scurve_samples()
    csv = _write_csv(tmp_path / "s.csv", t, pos, "%.12g")
    r = _run([str(csv)])
    assert r.exit_code == 2 and "no limits given" in r.output
    r = _run([str(csv), "--jx", "-5"])
    assert r.exit_code == 2 and "--jx" in r.output and "positive" in r.output  # validated like run's options
    r = _run([str(csv), "--jx", "5", "--allowance", "-0.1"])
    assert r.exit_code == 2 and "allowance" in r.output and r.output.count("jerkpost verify") == 1
    r = _run([str(tmp_path / "missing.csv"), "--jx", "5"])
    assert r.exit_code == 2 and "missing.csv" in r.output and "Traceback" not in r.output
    np.save(tmp_path / "w.npy", np.zeros((5, 7)))
    r = _run([str(tmp_path / "w.npy"), "--jx", "5"])
    assert r.exit_code == 2 and "shape" in r.output


def test_program_option_reads_gcode(tmp_path):
    t, pos, _ = _scurve_samples()
    csv = _write_csv(tmp_path / "s.csv", t, pos, "%.12g")
    end = START + D * DIRECTION
    prog = tmp_path / "line.ngc"
    prog.write_text(
        "G21 G90\n"
        f"G0 X{START[0]:.7f} Y{START[1]:.7f} Z{START[2]:.7f}\n"
        f"G1 X{end[0]:.7f} Y{end[1]:.7f} Z{end[2]:.7f} F6000\n"
        "M2\n"
    )
    r = _run([str(csv), "--program", str(prog), "--json", "-"] + _limit_args())
    assert r.exit_code == 0, r.output
    rep = json.loads(r.output)
    assert rep["deviation"] < 1e-6
    assert {e["line"] for e in rep["extremes"]} <= {2, 3}


def test_deviation_from_a_programmed_arc():
    from jerkpost.postproc.gcode.program import Arc

    R, c = 8.0, np.array([1.0, 2.0, 0.0])
    arc = Arc(start=c + [R, 0, 0], end=c + [R, 0, 0], center=c, plane=17, sweep=2 * np.pi, r0=R, r1=R, theta0=0.0)
    prog = Program("arc.ngc", (Motion("arc", arc, 10.0, Source("arc.ngc", 3, "G3 I-8"), Modal()),))
    t = np.arange(0.0, 4.0, T)
    th = 2 * np.pi * (t / 4.0) ** 2 * (3 - 2 * t / 4.0)  # 0 .. 2 pi, smooth start and stop
    for radius, expect in ((R, 0.0), (R + 0.05, 0.05)):
        pos = c + radius * np.column_stack([np.cos(th), np.sin(th), 0 * th])
        rep = verify_stream(read_stream_from_arrays(t, pos), AxisLimits(jerk=[1e4, 1e4, 1e4]), program=prog)
        assert rep.deviation == pytest.approx(expect, abs=1e-5)
        assert rep.deviation_line == 3


def test_windows_follow_the_printed_precision(tmp_path):
    """Coarser printing -> longer windows; every estimate's rounding bound stays within
    half the allowance of its limit (the claim verify's verdict rests on)."""
    t, pos, _ = _scurve_samples()
    limits = AxisLimits(jerk=DIRECTION * J, acceleration=DIRECTION * A, velocity=DIRECTION * V)
    windows = {}
    for how, fmt in FORMATS.items():
        rep = verify_stream(read_stream(str(_write_csv(tmp_path / "w.csv", t, pos, fmt))), limits)
        for e in rep.extremes:
            assert e.noise <= 0.5 * DEFAULT_ALLOWANCE * e.limit * (1 + 1e-9), e
        windows[how] = {(e.axis, e.quantity): e.window for e in rep.extremes}
        assert not rep.warnings
    for key, m4 in windows["4 decimals"].items():
        assert m4 >= windows["12 digits"][key]
    assert windows["4 decimals"][("X", "jerk")] > 10 * windows["12 digits"][("X", "jerk")]


def test_verify_reads_the_program_with_its_context(tmp_path):
    """--program is read with the same context as the run (--tool-table, --var-file,
    --start, --subroutine-path): without the tool table a G43 program's path is
    another, and the deviation measured against it was 10 mm (found by a sweep)."""
    from jerkpost.postproc.cli import main

    (tmp_path / "tools.tbl").write_text("T1 P1 Z10.0 D6.0 ;ten mm\n")
    prog = tmp_path / "g43.ngc"
    prog.write_text("G21 G90 G0 X0 Y0 Z20\nT1 M6\nG43 H1\nG0 Z5\nG1 X10 Y5 Z0 F600\nG49\nM2\n")
    lim = ["--jx", "5e4", "--jy", "5e4", "--jz", "5e4"]
    out = tmp_path / "g43.csv"
    r = CliRunner().invoke(main, [str(prog), "-o", str(out), "--tool-table", str(tmp_path / "tools.tbl"), *lim])
    assert r.exit_code == 0, r.output
    devs = []
    for extra in ([], ["--tool-table", str(tmp_path / "tools.tbl")]):
        r = _run([str(out), "--program", str(prog), "--json", "-", *lim, *extra])
        assert r.exit_code == 0, r.output
        devs.append(json.loads(r.output)["deviation"])
    assert devs[0] > 5.0 and devs[1] < 1e-6


def test_max_deviation_makes_the_path_part_of_the_verdict(tmp_path):
    """--max-deviation: a stream further from --program's path than that fails (exit 3;
    without it a stream checked against the wrong program passed, its 5 mm deviation only
    reported)."""
    t, pos, _ = _scurve_samples()
    csv = _write_csv(tmp_path / "s.csv", t, pos, "%.12g")
    end = START + D * DIRECTION
    right, wrong = tmp_path / "line.ngc", tmp_path / "other.ngc"
    right.write_text(f"G21 G90\nG0 X{START[0]:.7f} Y{START[1]:.7f} Z{START[2]:.7f}\n"
                     f"G1 X{end[0]:.7f} Y{end[1]:.7f} Z{end[2]:.7f} F6000\nM2\n")
    wrong.write_text(f"G21 G90\nG0 X{START[0] + 5:.7f} Y{START[1]:.7f} Z{START[2]:.7f}\n"
                     f"G1 X{end[0] + 5:.7f} Y{end[1]:.7f} Z{end[2]:.7f} F6000\nM2\n")
    assert _run([str(csv), "--program", str(wrong)] + _limit_args()).exit_code == 0  # reported only
    r = _run([str(csv), "--program", str(wrong), "--max-deviation", "0.01"] + _limit_args())
    assert r.exit_code == 3 and "off the programmed path" in r.output, r.output
    r = _run([str(csv), "--program", str(right), "--max-deviation", "0.01", "--json", "-"] + _limit_args())
    assert r.exit_code == 0 and json.loads(r.output)["max_deviation"] == 0.01
    r = _run([str(csv), "--max-deviation", "0.01"] + _limit_args())
    assert r.exit_code == 2 and "needs --program" in r.output
