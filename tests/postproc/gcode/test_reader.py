"""Unit tests of jerkpost.postproc.gcode.reader: every feature and every refusal."""

import math
import random

import numpy as np
import pytest

import jerkpost.postproc.gcode.reader as gr
from jerkpost.postproc.errors import GCodeError, InputError
from jerkpost.postproc.gcode.reader import nurbs_knot_vector, read_file, read_program
from jerkpost.postproc.gcode.program import Arc, Bezier, Motion, Nurbs, Verbatim

HEAD = "G21 G90 G17\nG0 X0 Y0 Z0\n"


def motions(text, name="t.ngc"):
    return read_program(text, name).motions


def only(text):
    ms = motions(HEAD + text)
    assert ms[0].kind == "rapid"
    return ms[1:]


# ------------------------------------------------------------------ lexical
def test_lexical_forms_read_alike():
    plain = HEAD + "G1 X10 Y5 F600\nX20\n"
    forms = [
        HEAD + "g1x10y5f600\nx20\n",
        HEAD + "G 1 X1 0 Y 5 F6 00\nX 2 0\n",
        HEAD + "N10 G01 X10.000 Y+5 F600.\nN20 X20\n",
        HEAD + "(a) G1 X10 (b) Y5 F600 ; c (d)\nX20 ; tail\n",
        HEAD + "G1 X10 Y5 F600\n/X20\n",  # block delete: executed (LinuxCNC default)
        "%\n" + HEAD + "G1 X10 Y5 F600\nX20\n%\nG1 X99\n",
        (HEAD + "G1 X10 Y5 F600\nX20\n").replace("\n", "\r\n"),
    ]
    ref = [m.end.tolist() for m in motions(plain)]
    for text in forms:
        got = [m.end.tolist() for m in motions(text)]
        assert got == ref, text


def test_percent_program_stops_at_closing_percent():
    p = read_program("%\nG0 X1 Y0 Z0\n%\nG0 X5\nthis is never read @@\n", "p.ngc")
    assert [m.end[0] for m in p.motions] == [1.0]
    assert [b.kind for b in p.blocks][-2:] == ["comment", "comment"]


def test_lines_after_m2_are_kept_as_comments():
    p = read_program(HEAD + "G1 X1 F100 M2\nG1 X50\n#1=2\n", "e.ngc")
    kinds = [(type(b).__name__, b.kind) for b in p.blocks]
    assert kinds[-4:] == [("Motion", "line"), ("Verbatim", "stop"), ("Verbatim", "comment"),
                          ("Verbatim", "comment")]
    assert p.motions[-1].end[0] == 1.0


def test_source_keeps_line_and_text():
    p = read_program("G21\r\nG0 X1 Y2 Z3 (go)\r\n", "s.ngc")
    m = p.motions[0]
    assert (m.source.file, m.source.line, m.source.text) == ("s.ngc", 2, "G0 X1 Y2 Z3 (go)")


def test_read_file_crlf_and_latin1(tmp_path):
    f = tmp_path / "x.ngc"
    f.write_bytes("G21\r\n(caf\xe9)\r\nG0 X1 Y1 Z1\r\nM2\r\n".encode("latin-1"))
    p = read_file(f)
    assert p.name == str(f) and p.motions[0].end.tolist() == [1, 1, 1]
    assert p.blocks[1].source.text == "(caf\xe9)"


def test_read_file_missing_names_the_file(tmp_path):
    with pytest.raises(InputError) as e:
        read_file(tmp_path / "none.ngc")
    assert str(e.value).startswith(str(tmp_path / "none.ngc") + ": cannot read")


# ------------------------------------------------------------------ straight moves, units
def test_units_distance_and_feed():
    ms = only("G1 X10 F600\nG91 X5 Y-2\nG90 G20 X1 F10\nG21 Y3\n")
    assert ms[0].feed == pytest.approx(10.0)  # 600 mm/min = 10 mm/s
    assert ms[1].end.tolist() == [15, -2, 0]
    # G20 F10 in a mm program: F is applied before G20 (LinuxCNC order) = 10 mm/min
    assert ms[2].end[0] == pytest.approx(25.4) and ms[2].feed == pytest.approx(10 / 60)
    assert ms[2].modal.units == "inch" and ms[3].modal.units == "mm"
    assert ms[3].end.tolist() == pytest.approx([25.4, 3, 0])


def test_inch_feed_converted_once():
    ms = only("G20\nG1 X1 F10\n")
    assert ms[0].feed == pytest.approx(10 * 25.4 / 60) and ms[0].end[0] == pytest.approx(25.4)


def test_modal_continuation_lines():
    ms = only("G1 X1 F60\nY2\nZ-1\nG0 X0\nY0\n")
    assert [m.kind for m in ms] == ["line", "line", "line", "rapid", "rapid"]
    assert ms[2].end.tolist() == [1, 2, -1]


def test_g0_g1_without_axes_is_zero_length_like_linuxcnc():
    ms = only("G1 F100\n")
    assert ms[0].kind == "line" and ms[0].geometry.length == 0.0


def test_inverse_time():
    ms = only("G93 G1 X10 F30\nG2 X20 Y0 R5 F60\n")
    assert ms[0].feed is None and ms[0].inverse_time == pytest.approx(2.0)
    assert ms[1].inverse_time == pytest.approx(1.0) and ms[1].modal.feed_mode == "inverse_time"


def test_feed_mode_change_resets_feed_and_needs_rest():
    p = read_program(HEAD + "G1 X1 F100\nG93 G1 X2 F2\nG94 G1 X3 F50\n", "f.ngc")
    stops = [b for b in p.blocks if isinstance(b, Verbatim) and b.kind == "stop"]
    assert [s.source.line for s in stops] == [4, 5] and all(s.shares_line for s in stops)
    with pytest.raises(GCodeError, match="zero feed"):
        read_program(HEAD + "G1 X1 F100\nG93 G1 X2 F2\nG94 G1 X3\n", "f.ngc")


def test_path_modes_and_wcs():
    ms = only("G64 P0.02 Q0.01 G1 X1 F60\nG61 X2\nG61.1 X3\nG64 X4\nG20 G64 P0.001 X5\n")
    m = [x.modal for x in ms]
    assert (m[0].path_mode, m[0].blend_tolerance, m[0].naive_tolerance) == ("blend", 0.02, 0.01)
    assert m[1].path_mode == "exact_path" and m[2].path_mode == "exact_stop"
    assert m[3].blend_tolerance is None
    assert m[4].blend_tolerance == pytest.approx(0.0254)
    p = read_program("G55\nG0 X1 Y1 Z1\nG59.3\n", "w.ngc")
    assert p.motions[0].modal.wcs == "G55" and p.blocks[-1].modal.wcs == "G59.3"


# ------------------------------------------------------------------ positions and offsets
def test_start_is_rs274s_with_one_warning():
    p = read_program("G21\nG0 Z5\nG1 X1 F100\nG0 X0 Y0\nG1 X2\n", "u.ngc")
    assert all(m.unknown_axes == "" for m in p.motions)
    assert [m.kind for m in p.motions] == ["rapid", "line", "rapid", "line"]
    assert list(p.motions[1].start) == [0.0, 0.0, 5.0]
    assert len(p.warnings) == 1 and p.warnings[0].startswith("u.ngc:3: ")
    assert "--start X Y Z" in p.warnings[0] and "starts from X0 (machine)" in p.warnings[0]
    p = read_program("G21\nG0 X0 Y0 Z5\nG1 X1 F100\n", "u.ngc")
    assert p.warnings == ()
    opts = gr.ReadOptions(start=(1.0, 2.0, 3.0))
    p = read_program("G21\nG1 X5 F100\n", "u.ngc", opts)
    assert list(p.motions[0].start) == [1.0, 2.0, 3.0] and p.warnings == ()


def test_incremental_move_from_the_start():
    p = read_program("G21 G91\nG1 X1 F100\n", "u.ngc")
    m = p.motions[0]
    assert m.kind == "line" and m.unknown_axes == "" and m.geometry.length == 1.0
    assert list(m.end) == [1.0, 0.0, 0.0]


@pytest.mark.parametrize("block", ["G28", "G30 Z5", "G53 G0 Z0", "G92.1", "G10 L2 P1 X1",
                                   "G10 L2 P2 X1", "G55", "G54", "G43 H1", "G81 X1 Y1 Z-1 R1 F10"])
def test_blocks_that_keep_the_position_known(block):
    p = read_program(HEAD + block + "\nG0 X0\nG80\n", "o.ngc")
    assert not p.opaque
    rapid = [m for m in p.motions if m.source.line == 4][0]
    assert rapid.unknown_axes == ""


def test_probing_loses_the_position():
    p = read_program(HEAD + "G38.2 Z-5 F10\nG0 X0\nG1 Z1\nG91 G1 X1\n", "o.ngc")
    assert [b.source.line for b in p.opaque] == [3, 5]
    assert [m.unknown_axes for m in p.motions if m.source.line > 3] == ["XYZ", "Y"]


def test_g92_sets_position_exactly():
    p = read_program("G21\nG92 X0 Y0 Z0\nG1 X10 F60\n", "g.ngc")
    assert p.blocks[1].kind == "mode" and p.motions[0].kind == "line"
    assert p.motions[0].unknown_axes == "" and p.motions[0].geometry.length == 10.0


def test_offsets_move_the_machine_not_the_program():
    text = HEAD + "G0 X1 Y1 Z1\nG92 X0 Y0\nG1 X1 F60\nG10 L2 P1 X10 R90\nG1 X1 Y0\nG53 G0 X0 Y0\n"
    p = read_program(text, "g.ngc")
    ends = [list(map(float, m.end)) for m in p.motions][1:]
    assert ends[1] == [2.0, 1.0, 1.0]  # G92 shifted the program, the machine went on
    # machine = rotate(program + G92) + G54: (1, 0) + (1, 1) turned 90 deg, + (10, 0)
    assert ends[2] == pytest.approx([9.0, 2.0, 1.0])
    assert ends[3] == pytest.approx([0.0, 0.0, 1.0], abs=1e-12)  # G53: machine coordinates


def test_opaque_blocks_are_only_probing():
    text = HEAD + ("G81 X1 Y1 Z-1 R1 F100\nX2\nG80\nG0 X0 Y0 Z0\nG28\nG30\nG28.1\nG53 G0 Z0\n"
                   "G92 X0\nG92.1\nG10 L2 P1 X0\nG38.2 Z-1 F10\nG73 X1 Y1 Z-1 R1 Q0.5\nG80\n")
    p = read_program(text, "o.ngc")
    assert [b.source.line for b in p.opaque] == [14]


# ------------------------------------------------------------------ mixed M S T lines
def test_mixed_words_follow_linuxcnc_execution_order():
    # after M6 the position is where the program left it (rs274)
    p = read_program(HEAD + "G91 G1 X1 F100 S1000 T2 M6 M3 M8 M2\n", "m.ngc")
    tail = p.blocks[-3:]
    assert [type(b).__name__ for b in tail] == ["Verbatim", "Motion", "Verbatim"]
    before, mot, after = tail
    assert before.kind == "stop" and before.shares_line and "M6" in before.reason and "M3" in before.reason
    assert after.kind == "stop" and after.reason == "M2" and after.shares_line
    assert before.source == mot.source == after.source
    assert mot.unknown_axes == ""
    p = read_program(HEAD + "G1 X1 F100 M6\n", "m.ngc")
    assert p.blocks[-1].kind == "line" and p.blocks[-2].kind == "stop"


def test_verbatim_kinds():
    p = read_program("(c)\n\nG21 G90\nT1\nS100\nM3\nG4 P1.5\nM0\nM9\nF100\nM48\n", "v.ngc")
    kinds = [b.kind for b in p.blocks]
    assert kinds == ["comment", "comment", "mode", "mode", "stop", "stop", "dwell", "stop", "stop",
                     "mode", "mode"]
    assert p.blocks[6].dwell == 1.5


def test_dwell_before_motion_on_same_line():
    p = read_program(HEAD + "G4 P2 G1 X1 F60\n", "d.ngc")
    assert isinstance(p.blocks[-2], Verbatim) and p.blocks[-2].kind == "dwell"
    assert p.blocks[-2].dwell == 2.0 and p.blocks[-2].shares_line


# ------------------------------------------------------------------ arcs
def _pt(arc, s):
    return arc.geometry.evaluate(np.array(s))


def test_arc_ijk_quarter_and_geometry():
    (a,) = [m for m in only("G1 X10 F60\nG3 X20 Y10 I0 J10\n") if m.kind == "arc"]
    g = a.geometry
    assert isinstance(g, Arc) and g.center.tolist() == [10, 10, 0]
    assert g.sweep == pytest.approx(math.pi / 2) and g.turns == 1
    assert _pt(a, 0.0) == pytest.approx([10, 0, 0]) and _pt(a, 1.0) == pytest.approx([20, 10, 0])
    assert g.length == pytest.approx(5 * math.pi)


def test_arc_r_short_and_long_way():
    ms = only("G1 F60\nG2 X10 Y0 R10\nG0 X0 Y0\nG2 X10 Y0 R-10\n")
    short, long_ = [m.geometry for m in ms if m.kind == "arc"]
    assert -math.pi < short.sweep < 0 and short.sweep < 0
    assert long_.sweep < -math.pi
    assert abs(short.sweep) + abs(long_.sweep) == pytest.approx(2 * math.pi)
    for g in (short, long_):
        assert np.linalg.norm(g.evaluate(np.linspace(0, 1, 9))[:, :2] - g.center[:2], axis=1) \
            == pytest.approx(10.0)


def test_full_circle_turns_and_helix():
    ms = only("G1 X10 F60\nG2 X10 Y0 I-5\nG3 X10 Y0 I-5 P3 Z-3\n")
    full, multi = [m.geometry for m in ms if m.kind == "arc"]
    assert full.sweep == pytest.approx(-2 * math.pi) and full.turns == -1
    assert multi.sweep == pytest.approx(6 * math.pi) and multi.turns == 3
    z = multi.evaluate(np.array([0.0, 0.5, 1.0]))[:, 2]
    assert z.tolist() == pytest.approx([0, -1.5, -3])
    assert multi.length == pytest.approx(math.hypot(3 * 2 * math.pi * 5, 3))


def test_arc_absolute_centre_g901():
    ms = only("G1 X10 F60\nG90.1 G2 X20 Y0 I15 J0\n")
    assert ms[-1].geometry.center.tolist() == [15, 0, 0]
    assert ms[-1].modal.arc_distance == "absolute"


@pytest.mark.parametrize("plane,text,centre,end", [
    (18, "G18 G2 X10 Z0 I5 K0", [5, 0, 0], [10, 0, 0]),
    (18, "G18 G3 X0 Z10 K5", [0, 0, 5], [0, 0, 10]),
    (19, "G19 G3 Y10 Z0 J5 K0", [0, 5, 0], [0, 10, 0]),
    (19, "G19 G2 Y10 Z0 R5 X3", [0, 5, 0], [3, 10, 0]),
])
def test_arcs_in_other_planes(plane, text, centre, end):
    (a,) = only("F60\n" + text + "\n")
    g = a.geometry
    assert g.plane == plane and g.center.tolist() == pytest.approx(centre)
    assert a.end.tolist() == pytest.approx(end)
    assert g.evaluate(np.array(1.0)) == pytest.approx(end)
    i, j, n = {18: (2, 0, 1), 19: (1, 2, 0)}[plane]
    mid = g.evaluate(np.array(0.5))
    assert math.hypot(mid[i] - g.center[i], mid[j] - g.center[j]) == pytest.approx(5.0)


def test_g18_g2_turns_clockwise_seen_from_plus_y():
    # G18: first axis Z, second X; G2 from (X0,Z0) to (X10,Z0) about (X5,Z0) passes X=5, Z=+5?
    (a,) = only("F60\nG18 G2 X10 Z0 I5 K0\n")
    mid = a.geometry.evaluate(np.array(0.5))
    # theta0 = atan2(dx, dz) = atan2(-5, 0) = -pi/2; clockwise sweep -pi -> theta -pi at mid:
    # z = cz + 5 cos(-pi) = -5, x = cx + 5 sin(-pi) = 5
    assert mid.tolist() == pytest.approx([5, 0, -5])


def test_radius_tolerance_matches_rs274():
    ok = only("G1 X0 F60\nG2 X20.015 Y0 I10 J0\n")  # abs 0.015 mm < 0.0283: accepted
    assert ok[-1].geometry.r1 == pytest.approx(10.015)
    only("G0 X0 Y0\nG2 X2001 Y0 I1000 J0 F60\n")  # rel 0.0999 %: accepted
    with pytest.raises(GCodeError, match=r"t.ngc:3: G2: radius to end of arc differs"):
        only("G2 X20.05 Y0 I10 J0 F60\n")
    with pytest.raises(GCodeError, match="radius to end"):
        only("G2 X2002 Y0 I1000 J0 F60\n")
    only("G20\nG2 X20.0028 Y0 I10 J0 F60\n")  # inch: 0.0028 in < 0.0028284 in


def test_spiral_arc_radius_interpolates():
    (a,) = only("F60\nG2 X20.015 Y0 I10 J0\n")
    g = a.geometry
    r = np.hypot(*(g.evaluate(np.array(0.5))[:2] - g.center[:2]))
    assert r == pytest.approx(10.0075)


# ------------------------------------------------------------------ splines
def test_g5_cubic_control_points_and_continuation():
    ms = only("G1 F60\nG5 X10 Y10 I5 J0 P0 Q-5\nG5 X20 Y0 P0 Q5\n")
    b1, b2 = ms[1].geometry, ms[2].geometry
    assert isinstance(b1, Bezier)
    assert b1.control.tolist() == [[0, 0, 0], [5, 0, 0], [10, 5, 0], [10, 10, 0]]
    # without I J: I J = -P -Q of the previous G5 (tangent continuity)
    assert b2.control.tolist() == [[10, 10, 0], [10, 15, 0], [20, 5, 0], [20, 0, 0]]


def test_g51_quadratic_is_the_papers_example():
    (b,) = only("F60\nG5.1 X1 Y1 I0.5 J0\n")
    u = np.linspace(0, 1, 11)
    assert b.geometry.control.tolist() == [[0, 0, 0], [0.5, 0, 0], [1, 1, 0]]
    assert b.geometry.evaluate(u)[:, :2] == pytest.approx(np.c_[u, u**2])


def test_nurbs_knot_vector_is_linuxcncs():
    assert nurbs_knot_vector(5, 3) == [0, 0, 0, 1, 2, 3, 3, 3]
    assert nurbs_knot_vector(4, 4) == [0, 0, 0, 0, 1, 1, 1, 1]
    assert nurbs_knot_vector(6, 4) == [0, 0, 0, 0, 1, 2, 3, 3, 3, 3]


def test_g52_nurbs_block():
    text = HEAD + "F100\nG5.2 P1 L3\nX0 Y1 P1\n(c)\nX2 Y2 P1\nX2 Y0 P1\nX0 Y0 P2\nG5.3\nG1 X1\n"
    p = read_program(text, "n.ngc")
    m = [x for x in p.motions if x.kind == "nurbs"][0]
    g = m.geometry
    assert g.control[:, :2].tolist() == [[0, 0], [0, 1], [2, 2], [2, 0], [0, 0]]
    assert g.weights.tolist() == [1, 1, 1, 1, 2] and g.degree == 2
    assert g.knots.tolist() == [0, 0, 0, 1, 2, 3, 3, 3]
    assert m.source.line == 4 and [s.line for s in m.extra_lines] == [5, 6, 7, 8, 9, 10]
    assert g.evaluate(np.array([0.0, 1.0])) == pytest.approx(np.array([[0, 0, 0], [0, 0, 0]]))
    assert p.motions[-1].start.tolist() == [0, 0, 0]


def test_g52_order_l_and_incremental_points_relative_to_start():
    text = HEAD + "G0 X1 Y1\nF100\nG91 G5.2 P1 L4\nX1 Y0 P1\nX2 Y1 P1\nX3 Y0 P1\nG5.3\n"
    g = motions(text)[-1].geometry
    assert g.degree == 3
    assert g.control[:, :2].tolist() == [[1, 1], [2, 1], [3, 2], [4, 1]]


def test_g62_nurbs():
    text = HEAD + ("F600\nG6.2 P3 K0 X0 Y0 R1 Q1\nK0 X10 Y10 R1\nK0 X20 Y0 Z1 R2\nK1 X30 Y10\n"
                   "K2\nG6.2 K2\nK2\nG1 X35\n")
    p = read_program(text, "g6.ngc")
    m = [x for x in p.motions if x.kind == "nurbs"][0]
    g = m.geometry
    assert g.control.tolist() == [[0, 0, 0], [10, 10, 0], [20, 0, 1], [30, 10, 1]]
    assert g.weights.tolist() == [1, 1, 2, 1] and g.knots.tolist() == [0, 0, 0, 1, 2, 2, 2]
    assert m.feed == pytest.approx(10.0) and [s.line for s in m.extra_lines] == [5, 6, 7, 8, 9, 10]
    assert g.evaluate(np.array(1.0)) == pytest.approx([30, 10, 1])
    assert p.motions[-1].start.tolist() == [30, 10, 1]


def test_g62_degree_four_closed_curve_shape():
    """A closed order-5 (degree 4) G6.2 curve with 11 weighted control points, the form of
    the butterfly curve feed-rate planners are benchmarked on: every control point, the
    degree, the clamped knots, and the curve through its first and last control point."""
    ctrl = [(10 * np.cos(a), 6 * np.sin(2 * a), 0.0) for a in np.linspace(0, 2 * np.pi, 11)]
    ctrl[-1] = ctrl[0]
    knots = [0] * 5 + [1, 2, 3, 4, 5, 6] + [7] * 5
    lines = [f"G6.2 P5 K{knots[0]} X{ctrl[0][0]:.6f} Y{ctrl[0][1]:.6f} R1"]
    for k, c in zip(knots[1:], ctrl[1:]):
        lines.append(f"K{k} X{c[0]:.6f} Y{c[1]:.6f} R{1.5 if k % 2 else 1}")
    lines += [f"K{k}" for k in knots[len(ctrl):]]
    text = HEAD + f"G0 X{ctrl[0][0]:.6f} Y{ctrl[0][1]:.6f}\nF600\n" + "\n".join(lines) + "\nG1 X0\n"
    m = [x for x in read_program(text, "g6.ngc").motions if x.kind == "nurbs"][0]
    g = m.geometry
    assert len(g.control) == 11 and g.degree == 4
    assert g.knots.tolist() == knots
    np.testing.assert_allclose(g.evaluate(np.array(1.0)), g.evaluate(np.array(0.0)), atol=1e-6)
    assert g.length > 2 * 12.0  # it goes round: longer than twice the widest chord


# ------------------------------------------------------------------ Nurbs evaluation
def test_nurbs_against_scipy_homogeneous_bspline():
    from scipy.interpolate import BSpline
    rng = np.random.default_rng(7)
    for degree, n in [(2, 5), (3, 7), (4, 9)]:
        # a control polygon that turns gently (a random walk with drift): no cusps, so
        # quadrature converges and the comparison is sharp
        ctrl = np.cumsum(rng.normal(size=(n, 3)) * 0.5 + [1.0, 0.3, 0.0], axis=0)
        w = rng.uniform(0.5, 2.0, n)
        inner = np.sort(rng.uniform(0, 5, n - degree - 1))
        knots = np.r_[[0.0] * (degree + 1), inner, [5.0] * (degree + 1)]
        g = Nurbs(ctrl, w, knots, degree)
        hom = BSpline(knots, np.c_[ctrl * w[:, None], w], degree)
        s = np.linspace(0, 1, 57)
        u = s * 5.0
        h = hom(u)
        ref = h[:, :3] / h[:, 3:]
        assert g.evaluate(s) == pytest.approx(ref, abs=1e-12)
        dh = hom.derivative()(u)
        dref = (dh[:, :3] * h[:, 3:] - h[:, :3] * dh[:, 3:]) / h[:, 3:] ** 2 * 5.0
        assert g.derivative(s) == pytest.approx(dref, rel=1e-9, abs=1e-9)
        # independent length: scipy derivative, 400 Gauss panels over the knot range
        xg, wg = np.polynomial.legendre.leggauss(10)
        edges = np.linspace(0, 5, 401)
        uu = (edges[:-1, None] + 0.5 * (xg + 1) * np.diff(edges)[:, None]).ravel()
        hh, dd = hom(uu), hom.derivative()(uu)
        speed = np.linalg.norm((dd[:, :3] * hh[:, 3:] - hh[:, :3] * dd[:, 3:]) / hh[:, 3:] ** 2, axis=1)
        ref_len = np.sum(speed.reshape(400, 10) * wg * 0.5 * np.diff(edges)[:, None])
        assert g.length == pytest.approx(ref_len, rel=1e-7)
        assert g.evaluate(s.reshape(3, 19)).shape == (3, 19, 3)


def test_nurbs_rejects_bad_data():
    with pytest.raises(ValueError):
        Nurbs(np.zeros((3, 3)), [1, 1, 1], [0, 0, 0, 1, 1], 2)
    with pytest.raises(ValueError):
        Nurbs(np.zeros((3, 3)), [1, -1, 1], [0, 0, 0, 1, 1, 1], 2)


# ------------------------------------------------------------------ refusals
REFUSALS = [
    ("G1 X#<safe> F10", "named parameter #<safe> is not defined"),
    ("G1 X[1+FOO[2]] F10", "unknown function"),
    ("G1 X[1/0] F10", "divide by zero"),
    ("#1 = 0\nG1 X[2/#1] F10", "divide by zero"),
    ("G1 X[SQRT[-1]] F10", "negative argument to SQRT"),
    ("G1 X[ACOS[2]] F10", "ACOS out of range"),
    ("G1 X[LN[0]] F10", "LN"),
    ("G1 X[[-2]**0.5] F10", "negative number to a non-integer power"),
    ("#6000 = 1", "out of range"),
    ("G1 X[1+2 F10", "missing ']'"),
    ("o100 if [1]\nG0 X1", "o100 if is never closed"),
    ("o<s> sub\nG0 X1", "o<s> sub is never closed"),
    ("o100 endif", "without a matching"),
    ("o<nowhere> call", "no nowhere.ngc"),
    ("o100 call", "subroutine not defined"),
    ("o<r> sub\no<r> call\no<r> endsub\no<r> call", "nested calls"),
    ("O100 frobnicate", "cannot read the O-word"),
    ("M98 P100", "M98"),
    ("M99", "M99"),
    ("G41 G1 X1 F10", "cutter radius compensation (G41)"),
    ("G42 G1 X1 F10", "cutter radius compensation (G42)"),
    ("G68 X0 Y0 R30", "coordinate rotation G68"),
    ("G84 X1 Y1 Z-1 R1 F10", "tapping cycle G84"),
    ("G76 P0.05 Z-1 I-0.07 J0.01 K0.1", "threading cycle G76"),
    ("G1 @1 X1 F10", "polar coordinates"),
    ("G16", "polar coordinates"),
    ("G15", "polar coordinates"),
    ("G1 X1 A5 F10", "axis A"),
    ("G1 X1 B5 F10", "axis B"),
    ("G1 X1 C5 F10", "axis C"),
    ("G1 U1 F10", "axis U"),
    ("G1 V1 F10", "axis V"),
    ("G1 W1 F10", "axis W"),
    ("G12 X1", "unsupported G-code G12"),
    ("G1.5 X1", "unsupported G-code G1.5"),
    ("M47", "unsupported M-code M47"),
    ("G95 G1 X1 F1", "feed per revolution"),
    ("G33 Z-1 K1", "G33"),
    ("G7", "diameter mode"),
    ("G17.1", "G17.1"),
    ("M72", "modal state"),
    ("G1 X1e3 F10", "E word"),
    ("G1 X1.5.5 F10", "cannot read"),
    ("G1 X1 @ F10", "cannot read"),
    ("G1 X- F10", "cannot read"),
    ("5 G1 X1", "cannot read"),
    ("G64.05 X1", "unknown G-code G64.05"),  # pygcode alone would read G64.0 and drop the 5
    ("G1 X1 T1.5", "T word must be"),
    ("G1 X1 (open F10", "unclosed comment"),
    ("G1 X1 (a (b) c) F10", "nested comment"),
    ("G1 X1 G0 Y1", "same modal group"),
    ("M3 M4", "same modal group"),
    ("G1 X1 X2 F10", "more than one X"),
    ("G1 N5 X1 F10", "N word"),
    ("M3 M7 M48 M61 M0", "more than four M"),
    ("G1 X1", "zero feed"),
    ("G1 X1 F0", "zero feed rate (F0, or no F given)"),
    ("(" + "a" * 251 + ")", "the line is 253 characters long; LinuxCNC reads at most 252"),
    ("G2 X1 Y1 F10", "R, I, J, K words all missing"),
    ("G2 X1 I1 R1 F10", "mixed radius"),
    ("G2 X1 I0.5 K1 F10", "K word given"),
    ("G2 X1 Y1 I1 P0 F10", "P (turns)"),
    ("G2 X1 Y1 I1 P1.5 F10", "P (turns)"),
    ("G2 X20.05 I10 F10", "radius to end of arc differs"),
    ("G2 X0.002 I0.001 F10", "zero-radius"),
    ("G2 X20 R9.9 F10", "too small"),
    ("G2 X0 Y0 R5 F10", "same as end point"),
    ("G2 Z1 R5 F10", "X and Y words missing"),
    ("G90.1 G2 X1 I0.5 F10", "J word missing"),
    ("G18 G5 X1 Z1 I1 J1 P1 Q1 F10", "XY plane"),
    ("G5 X1 Y1 Z1 I1 J1 P1 Q1 F10", "motion in Z"),
    ("G5 X1 Y1 I1 P1 Q1 F10", "both I and J"),
    ("G5 X1 Y1 I1 J1 F10", "P and Q"),
    ("G5.1 X1 Y1 I1 F10", "I and J"),
    ("G19 G5.2 P1 F10", "XY plane"),
    ("G5.3", "G5.3 without G5.2"),
    ("F10\nG5.2 P1\nX1 Y1 P1\nG1 X3", "close it with G5.3"),
    ("F10\nG5.2 P1\nX1 Y1", "positive weight"),
    ("F10\nG5.2 P1 L4\nX1 Y1 P1\nX2 Y0 P1\nG5.3", "at least 4 control points"),
    ("F10\nG5.2 P1\nX1 Y1 P1\nX2 Y2 Z1 P1", "control point lines take X Y P"),
    ("F10\nG6.2 P3 K0 X0 Y0\nK0 X1 Y1\nK0 X2 Y0\nK1\nK1\nG1 X3", "need 6 knots"),
    ("F10\nG6.2 P3 K0 X5 Y0\nK0 X1 Y1\nK0 X2 Y0\nK1\nK1\nK1", "current position"),
    ("F10\nG6.2 P3 K0 X0 Y0\nK1 X1 Y1\nK0 X2 Y0\nK1\nK1\nK1", "must not decrease"),
    ("F10\nG6.2 P3 K0 X0 Y0\nK0 X1 Y1\nK1 X2 Y0\nK2\nK2\nK2", "clamped"),
    ("G6.2 P3 K0 X0 Y0", "zero feed"),
    ("G93 G1 X1 F10\nG1 X2", "F word missing with inverse time"),
    ("G53 G2 X1 I1 F10", "G53"),
    ("G92", "G92 needs"),
    ("G80\nX1", "axis words without a motion mode"),
    ("I5", "I word with no G2"),
    ("G4", "G4 dwell needs a P"),
    ("G1 X1 F-5", "negative F"),
    ("%", "'%'"),
]


def test_runaway_loop_is_an_error_naming_its_line(monkeypatch):
    import jerkpost.postproc.gcode.owords as ow

    monkeypatch.setattr(ow, "LOOP_BUDGET", 1000)
    for loop in ("o1 while [1]\nG0 X1\no1 endwhile", "o1 do\n#1 = 1\no1 while [#1]",
                 "o1 repeat [5000]\no1 endrepeat"):
        with pytest.raises(GCodeError, match=r"^l\.ngc:3: o1 loop did not end within 1,000 passes"):
            read_program(HEAD + loop + "\nM2\n", "l.ngc")
    p = read_program(HEAD + "o1 repeat [1000]\no1 endrepeat\nM2\n", "l.ngc")
    assert p.blocks[-1].reason == "M2"


@pytest.mark.parametrize("text,cause", REFUSALS, ids=[r[0] for r in REFUSALS])
def test_refusals_name_file_line_and_cause(text, cause):
    program = HEAD + text + "\nM2\n"
    bad_line = 2 + len(text.split("\n"))
    with pytest.raises(GCodeError) as e:
        read_program(program, "prog.ngc")
    msg = str(e.value)
    assert cause in msg
    assert msg.startswith("prog.ngc:")
    line = int(msg.split(":")[1])
    # the error names a line of the offending text (multi-line cases: the last or the start)
    assert 3 <= line <= bad_line, msg
    if "\n" not in text:
        assert line == 3


def test_unclosed_nurbs_at_end_of_file():
    with pytest.raises(GCodeError, match=r"^n.ngc:4: G5.2 NURBS has no closing G5.3"):
        read_program(HEAD + "F10\nG5.2 P1\nX1 Y1 P1\n", "n.ngc")


def test_percent_without_closing():
    with pytest.raises(GCodeError, match=r"^p.ngc:2: program starts with '%'"):
        read_program("%\nG0 X1\n", "p.ngc")


def test_internal_errors_still_name_the_line(monkeypatch):
    def boom(*a, **k):
        raise ZeroDivisionError("x")
    monkeypatch.setattr(gr._Reader, "_arc", boom)
    with pytest.raises(GCodeError, match=r"^i.ngc:3: internal error"):
        read_program(HEAD + "G2 X1 I1 F10\n", "i.ngc")


# ------------------------------------------------------------------ fast path == general path
def _random_program(rng):
    lines = ["G21 G90 G17", "G0 X0 Y0 Z0"]
    for _ in range(60):
        r = rng.random()
        coords = "".join(f"{a}{rng.uniform(-50, 50):.{rng.randint(0, 4)}f}"
                         for a in "XYZ" if rng.random() < 0.6) or "X1"
        if r < 0.3:
            lines.append(f"G1{coords}F{rng.randint(1, 3000)}")
        elif r < 0.5:
            lines.append(f"G0{coords}")
        elif r < 0.6:
            lines.append(f"G01{coords}")
        elif r < 0.7:
            lines.append(coords)
        elif r < 0.75:
            lines.append(rng.choice(["G91", "G90", "G20", "G21", "G93", "G94"]))
        elif r < 0.8:
            lines.append(f"G1{coords}F{rng.randint(1, 99)}")
        elif r < 0.85:
            lines.append(f"/{coords}")
        elif r < 0.87:
            lines.append(rng.choice(["", "  ", "(a comment)", "G1 (comment) " + coords, "G1", "%"]))
        elif r < 0.88:
            lines.append(rng.choice([f"G1{coords}F0", f"G1{coords}F-5", f"G0{coords}F-5", f"G1{coords}F.5",
                                     "G2 X1 I1 F10"]))
        elif r < 0.885:
            lines.append(rng.choice(["M2", "M30", "G61.1", "G64 P0.01"]))
        else:
            lines.append(f"G1 {coords} F{rng.randint(1, 3000)}")
    return "\n".join(lines) + "\n"


def _signature(text):
    try:
        p = read_program(text, "r.ngc")
    except GCodeError as exc:
        return ("error", str(exc))
    out = []
    for b in p.blocks:
        if isinstance(b, Motion):
            out.append((b.kind, b.start.tolist(), b.end.tolist(), b.feed, b.inverse_time,
                        b.unknown_axes, b.modal, b.source))
        else:
            out.append((b.kind, b.source, b.modal, b.reason, b.shares_line))
    return out


_LOOPS = HEAD + """G0 X0 Y0 Z0
G1 X1 F100
o100 repeat [2]
  G1 X2 Y1
  X3
  o200 call
o100 endrepeat
G1 X4 Y4
o200 sub
  G1 Z-1
  G0 Z1
o200 endsub
G1 X5
M2
G1 X9
"""


def test_fast_path_gives_the_general_result(monkeypatch):
    """The same blocks, the same warnings and the same errors whether the plain lines
    are read in one loop (run_lines), one by one (_fast), or by the general path."""
    rng = random.Random(1234)
    texts = [_random_program(rng) for _ in range(60)] + [_LOOPS]
    batch = [_signature(t) for t in texts]
    monkeypatch.setattr(gr._Reader, "run_lines", lambda self, code, k, end, owords: k)
    one_by_one = [_signature(t) for t in texts]
    monkeypatch.setattr(gr._Reader, "_fast", lambda self, src, m: False)
    general = [_signature(t) for t in texts]
    assert batch == one_by_one == general
    assert sum(1 for f in batch if f[0] != "error") >= 10  # not all errors
    assert sum(1 for f in batch if f[0] == "error") >= 5  # and not none: the errors are compared too
    loops = batch[-1]
    assert [b[7].visit for b in loops if b[0] == "line" and b[7].line == 6] == [0, 1]  # each pass its own


def test_fast_paths_are_taken(monkeypatch):
    """The plain lines go through run_lines, those after a line it left through _fast."""
    batch, calls = [], []
    orig_run, orig_fast = gr._Reader.run_lines, gr._Reader._fast

    def run_spy(self, code, k, end, owords):
        r = orig_run(self, code, k, end, owords)
        batch.append(r - k)
        return r

    def fast_spy(self, src, m):
        r = orig_fast(self, src, m)
        calls.append(r)
        return r
    monkeypatch.setattr(gr._Reader, "run_lines", run_spy)
    monkeypatch.setattr(gr._Reader, "_fast", fast_spy)
    read_program(HEAD + "G0 X0 Y0 Z0\nG1X1Y2F100\nX3\nG0Z1\nM3 S100\nG1 X5\n", "f.ngc")
    # the first two lines set the modes and the start (general path); then four lines at
    # once, up to the M3; then the line after it
    assert batch == [0, 0, 4, 1]
    assert calls == [True]  # the G0 that sets the start: _fast, before the state is settled
    monkeypatch.setattr(gr._Reader, "run_lines", lambda self, code, k, end, owords: k)
    read_program(HEAD + "G0 X0 Y0 Z0\nG1X1Y2F100\nX3\nG0Z1\n", "f.ngc")
    assert calls.count(True) >= 3


@pytest.mark.parametrize("cycle", ["G73 X1 Y1 Z-1 R1 Q0.5", "G81 X1 Y1 Z-1 R1", "G82 X1 Y1 Z-1 R1 P1",
                                   "G83 X1 Y1 Z-1 R1 Q0.5", "G85 X1 Y1 Z-1 R1", "G86 X1 Y1 Z-1 R1 P1",
                                   "G87 X1 Y1 Z-1 R1 I1 J1 K1", "G89 X1 Y1 Z-1 R1 P1"])
@pytest.mark.parametrize("retract, level", [("", 1.0), ("G99 ", 1.0), ("G98 ", 5.0)])
def test_every_canned_cycle_becomes_moves_and_is_modal(cycle, retract, level):
    # neither G98 nor G99: LinuxCNC's initial G99, back to R (rs274 does so); G98: back
    # to the level before the cycle
    p = read_program(HEAD + "G0 Z5\nF100 M3 S1000\n" + retract + cycle + "\nX5\nG80\n", "c.ngc")
    assert not p.opaque
    for line in (5, 6):
        kinds = [m.kind for m in p.motions if m.source.line == line]
        assert "rapid" in kinds and "line" in kinds
    hole2 = [m for m in p.motions if m.source.line == 6]
    assert hole2[0].end[0] == 5.0 and hole2[-1].end[2] == level
    assert min(m.end[2] for m in hole2) == -1.0


def test_g80_without_a_cycle_is_a_mode_change():
    """G80 on a setup line (as CAM headers write it) clears the motion mode and is
    not opaque: the program stays streamable.  With axis words it is an error, as in
    LinuxCNC."""
    p = read_program(HEAD + "G17 G90 G21 G40 G80 G64 P0.1\nG0 X0 Y0\nG1 X1 F100\n", "g.ngc")
    assert not [b for b in p.blocks if isinstance(b, Verbatim) and b.kind == "opaque"]
    assert [m.kind for m in p.motions] == ["rapid", "rapid", "line"]
    p = read_program(HEAD + "G81 X1 Y1 Z-1 R1 F100\nG80\n", "g.ngc")
    assert not p.opaque
    with pytest.raises(GCodeError, match=r"g\.ngc:3: axis words with G80"):
        read_program(HEAD + "G80 X1\n", "g.ngc")


def test_word_patterns_match_what_the_backtracking_ones_do():
    """The possessive number quantifiers of the reader's patterns change no match and
    no group: the same patterns with ordinary quantifiers (the oracles) on random
    strings of their alphabet and on plausible lines."""
    import re

    num = r"([+-]?(?:\d+\.?\d*|\.\d+))"
    oracle = re.compile(rf"(?:G0?([01])(?![\d.]))?(?:X{num})?(?:Y{num})?(?:Z{num})?(?:F{num})?")
    words = re.compile(r"(?:[A-Z][+-]?(?:\d+\.?\d*|\.\d+))*")
    word = re.compile(rf"([A-Z]){num}")
    rng = random.Random(3)
    alpha = "GXYZFMN0123456789..+-"
    matched = 0
    for _ in range(40000):
        if rng.random() < 0.5:
            s = "".join(rng.choice(alpha) for _ in range(rng.randint(0, 14)))
        else:
            parts = [rng.choice(["G0", "G1", "G00", "G01", "G10", "G0.", "G1.5"])] if rng.random() < 0.7 else []
            for a in "XYZF":
                if rng.random() < 0.6:
                    parts.append(a + rng.choice(["", "+", "-"])
                                 + rng.choice(["1", "12.5", ".5", "3.", "1.2.3", ".", "0.0001", "-.", "7..", "42"]))
            if rng.random() < 0.2:
                rng.shuffle(parts)
            s = "".join(parts)
        a, b = oracle.fullmatch(s), gr._FAST_RE.fullmatch(s)
        assert (a and a.groups()) == (b and b.groups()), s
        assert (words.fullmatch(s) is None) == (gr._WORDS_RE.fullmatch(s) is None), s
        assert word.findall(s) == gr._WORD_RE.findall(s), s
        matched += a is not None
    assert matched > 4000


def test_the_longest_line_linuxcnc_reads_is_read():
    """252 characters: rs274 reads it (253 is refused, as rs274 refuses it: REFUSALS);
    after the program's end (M2, the closing %) rs274 reads no line, so a longer one
    there is no error (checked with rs274 2.9: both accepted), and it is kept."""
    p = read_program(HEAD + "(" + "a" * 250 + ")\nG1 X1 F100\nM2\n", "long.ngc")
    assert [m.kind for m in p.motions] == ["rapid", "line"]
    tail = "(" + "b" * 298 + ")"
    p = read_program(HEAD + "G1 X1 F100\nM2\n" + tail + "\n", "end.ngc")
    assert p.blocks[-1].source.text == tail
    p = read_program("%\n" + HEAD + "G1 X1 F100\n%\n" + tail + "\n", "pct.ngc")
    assert p.blocks[-1].source.text == tail


def test_an_evaluated_line_keeps_its_comments():
    """A line with parameters or expressions is written from its words with their
    values; its comments stay, in order, a (MSG, ...) with them (found by a sweep:
    blocks-mode G-code dropped them, and with them rs274's COMMENT and MESSAGE)."""
    p = read_program(HEAD + "#1 = 5\nG1 X#1 F100 M8 (coolant, speed) S[#1 * 2] ; the rest\n"
                     "G1 X[#1 * 2] (MSG, param line message)\nG1 Y#1\n", "e.ngc")
    texts = [m.source.text for m in p.motions if m.source.line > 3]
    assert texts == ["G1 X5 F100 M8 S10 (coolant, speed) ; the rest", "G1 X10 (MSG, param line message)", "G1 Y5"]
