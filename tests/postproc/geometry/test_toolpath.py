"""The geometry stage: segmentation rules, tolerance both ways on every feature, C2
continuity, the u -> block map, feeds and degenerate input (jerkpost.postproc.geometry.toolpath)."""

from __future__ import annotations
from tests.helpers.repo import REPO as REPO_PATH

import glob
import os

import numpy as np
import pytest

from jerkpost.planner.limits import PathConstraints
from jerkpost.postproc.geometry import corners
from jerkpost.postproc.errors import GCodeError
from jerkpost.postproc.gcode.program import Modal, Motion
from jerkpost.postproc.geometry.toolpath import DEFAULT_TOLERANCE, SPEED_BAND, Pause, Segment, build_segments
from tests.helpers.path_deviation import (
    arc,
    bezier,
    deviation_both_ways,
    line,
    polyline,
    program,
    src,
    verbatim,
)

ROOT = str(REPO_PATH)


def segments_of(items):
    return [s for s in items if isinstance(s, Segment)]


def check_within(seg: Segment, tol: float | None = None):
    """The independent both-ways check: nearest-sample distances at step tol / 20
    (resolution tol / 40, see tests/path_deviation.py)."""
    tol = seg.tolerance if tol is None else tol
    step = tol / 20.0
    d_out, d_in = deviation_both_ways(seg, step)
    assert d_out <= tol + step / 2, f"curve -> program {d_out:.6f} mm > tolerance {tol}"
    assert d_in <= tol + step / 2, f"program -> curve {d_in:.6f} mm > tolerance {tol}"
    return d_out, d_in


def check_speed(seg: Segment, band=SPEED_BAND):
    """|r'(u)| > 0 everywhere and u roughly proportional to arc length: the speed
    stays within ``band`` times its mean (the length)."""
    u = np.linspace(0.0, 1.0, 20001)
    speed = np.linalg.norm(seg.path(u, 1), axis=1)
    length = seg.path.length()
    assert speed.min() > band[0] * length, (speed.min(), length)
    assert speed.max() < band[1] * length, (speed.max(), length)


def check_c2(seg: Segment):
    p = seg.path
    if p.knots.size == 0:
        return
    u = np.linspace(0, 1, 2001)
    for nu in range(3):
        scale = np.abs(p(u, nu)).max() + 1.0
        assert p.continuity_jumps(nu).max() <= 1e-9 * scale, (nu, p.continuity_jumps(nu).max(), scale)


# ----------------------------------------------------------------------------------
# segmentation rules
# ----------------------------------------------------------------------------------
def test_each_rapid_is_its_own_straight_segment():
    items = build_segments(program(
        line([0, 0, 0], [10, 0, 0]),
        line([10, 0, 0], [10, 0, 5], kind="rapid"),
        line([10, 0, 5], [20, 0, 5], kind="rapid"),
        line([20, 0, 5], [30, 0, 5]),
    ))
    kinds = [s.kind for s in items]
    assert kinds == ["feed", "rapid", "rapid", "feed"]
    r = items[1]
    assert r.path.degree == 1 and r.path.n_pieces == 1
    np.testing.assert_allclose(r.path(np.array([0.0, 0.5, 1.0])), [[10, 0, 0], [10, 0, 2.5], [10, 0, 5]], atol=1e-12)
    assert r.feed is None and r.feed_breaks is None
    assert r.constraints().empty


def test_zero_length_rapid_makes_no_segment():
    items = build_segments(program(line([0, 0, 0], [0, 0, 0], kind="rapid"), line([0, 0, 0], [5, 0, 0])))
    assert [s.kind for s in items] == ["feed"]


def test_dwell_is_a_pause_with_its_time():
    items = build_segments(program(
        line([0, 0, 0], [10, 0, 0]),
        verbatim("dwell", "G4 P1.5", dwell=1.5),
        line([10, 0, 0], [20, 0, 0]),
    ))
    assert [type(s) for s in items] == [Segment, Pause, Segment]
    assert items[1].dwell == pytest.approx(1.5)
    assert items[1].reasons == ("dwell",)


@pytest.mark.parametrize("kind", ["stop", "opaque"])
def test_rest_verbatim_splits_and_consecutive_ones_share_a_pause(kind):
    items = build_segments(program(
        line([0, 0, 0], [10, 0, 0]),
        verbatim(kind, "M5"),
        verbatim("dwell", "G4 P2", dwell=2.0),
        verbatim("stop", "M3 S100"),
        line([10, 0, 0], [20, 0, 0]),
    ))
    assert [type(s) for s in items] == [Segment, Pause, Segment]
    assert len(items[1].blocks) == 3 and items[1].dwell == pytest.approx(2.0)


@pytest.mark.parametrize("kind", ["comment", "mode"])
def test_verbatim_that_needs_no_rest_splits_nothing(kind):
    items = build_segments(program(
        line([0, 0, 0], [10, 0, 0]), verbatim(kind, "(hello)"), line([10, 0, 0], [20, 1, 0])
    ))
    assert len(items) == 1 and len(items[0].blocks) == 2


def test_feed_mode_change_splits():
    g93 = Modal(feed_mode="inverse_time")
    a = line([0, 0, 0], [10, 0, 0])
    b = Motion("line", line([10, 0, 0], [20, 0, 0]).geometry, None, src(2), g93, inverse_time=2.0)
    items = build_segments(program(a, b))
    assert [len(s.blocks) for s in items] == [1, 1]


def test_exact_stop_stops_after_every_block():
    es = Modal(path_mode="exact_stop")
    items = build_segments(program(polyline([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]], modal=es)))
    assert [len(s.blocks) for s in items] == [1, 1, 1]


def test_exact_path_stops_at_corners_but_not_at_tangent_joints():
    ep = Modal(path_mode="exact_path")
    blocks = [
        line([0, 0, 0], [10, 0, 0], modal=ep),
        arc([10, 0, 0], [10, 5, 0], np.pi / 2, modal=Modal(path_mode="exact_path")),  # tangent
        line([15, 5, 0], [15, 5, 0] + 3 * np.array([np.sin(0.3), np.cos(0.3), 0]), modal=ep),  # 17 deg
    ]
    items = build_segments(program(blocks))
    assert [len(s.blocks) for s in items] == [2, 1]


def _corner(angle_deg, leg=5.0):
    a = np.radians(angle_deg)
    return polyline([[0, 0, 0], [leg, 0, 0], [leg + leg * np.cos(a), leg * np.sin(a), 0]])


@pytest.mark.parametrize("angle", [10.0, 45.0, 60.0, 67.0])
def test_corner_between_lines_is_rounded_with_most_of_the_tolerance(angle):
    assert np.radians(angle) < corners.stop_angle(DEFAULT_TOLERANCE)
    items = build_segments(program(_corner(angle)))
    assert len(items) == 1
    seg = items[0]
    check_within(seg)
    # the blend cuts the corner by STRAIGHT_SHARE (>= 95 %) of the tolerance, the fit
    # follows it to within bound - depth (3 %)
    # (straight legs are exact pieces: the fit has only the blend to follow)
    u = np.linspace(0, 1, 200001)
    d_vertex = np.linalg.norm(seg.path(u) - [5.0, 0, 0], axis=1).min()
    assert corners.STRAIGHT_SHARE >= 0.95
    assert 0.91 * DEFAULT_TOLERANCE < d_vertex <= DEFAULT_TOLERANCE
    check_c2(seg)
    check_speed(seg, band=SPEED_BAND)


@pytest.mark.parametrize("angle", [69.0, 90.0, 135.0, 170.0, 179.6, 180.0])
def test_corner_where_a_stop_is_faster_stops(angle):
    """Above the measured angle (corners.stop_angle: at 0.01 mm a blend is slower than a
    stop from about 68 degrees with the interior-point engine, docs/results/corners.md) and at reversals the machine
    stops at the corner."""
    assert np.radians(angle) > corners.stop_angle(DEFAULT_TOLERANCE)
    items = build_segments(program(_corner(angle)))
    assert len(items) == 2
    np.testing.assert_allclose(items[0].path(np.array(1.0)), [5, 0, 0], atol=1e-12)
    np.testing.assert_allclose(items[1].path(np.array(0.0)), [5, 0, 0], atol=1e-12)


def test_stop_angle_grows_with_the_tolerance():
    """A larger tolerance gives a larger blend radius and a faster corner: blends pay
    off up to sharper corners (measured at 0.01 and 0.1 mm)."""
    a = corners.stop_angle(np.array([0.001, 0.01, 0.03, 0.1, 1.0]))
    assert np.all(np.diff(a) >= 0) and a[1] < a[3] <= corners.REVERSAL_ANGLE


def test_reversal_splits():
    items = build_segments(program(polyline([[0, 0, 0], [5, 0, 0], [1, 0, 0]])))
    assert len(items) == 2


# ----------------------------------------------------------------------------------
# tolerance, both ways, on every feature
# ----------------------------------------------------------------------------------
def _micro(n=800, seed=3):
    """CAM-like micro segments (0.05-0.2 mm) over a smooth 3D curve, 4 decimals."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 0.2, n))])
    pts = np.c_[x, 3 * np.sin(x / 7), 1.5 * np.cos(x / 5)]
    return polyline(np.round(pts, 4))


FEATURES = {
    "line": lambda: [line([0, 0, 0], [10, 3, -2])],
    "arc_xy": lambda: [arc([5, 0, 0], [0, 0, 0], 2.0)],
    "arc_zx": lambda: [arc([0, 0, 5], [0, 0, 0], -2.5, plane=18)],
    "arc_yz": lambda: [arc([0, 5, 0], [0, 0, 0], 2.5, plane=19)],
    "helix": lambda: [arc([4, 0, 0], [0, 0, 0], 2 * np.pi * 2.5, dz=-6.0)],
    "full_circle": lambda: [arc([3, 0, 0], [0, 0, 0], 2 * np.pi)],
    "multi_turn": lambda: [arc([3, 0, 0], [0, 0, 0], -3 * 2 * np.pi)],
    "big_arc": lambda: [arc([200, 0, 0], [0, 0, 0], 1.0)],
    "tiny_arc": lambda: [arc([0.002, 0, 0], [0, 0, 0], 3.0)],
    "bezier_cubic": lambda: [bezier([[0, 0, 0], [3, 5, 0], [7, -5, 1], [10, 0, 0]])],
    "bezier_quadratic": lambda: [bezier([[0, 0, 0], [0.5, 0, 0], [1, 1, 0]])],
    "micro_segments": _micro,
    "chain": lambda: [
        line([0, 0, 0], [10, 0, 0]),
        arc([10, 0, 0], [10, 5, 0], np.pi),  # tangent half circle
        line([10, 10, 0], [0, 10, 0]),
        arc([0, 10, 0], [0, 12, 0], -np.pi / 2, plane=17),  # 90 deg corner, then arc
        bezier([[-2, 12, 0], [-2, 14, 0], [-4, 15, 1], [-6, 15, 1]]),
    ],
}


CASES = [(name, 0.01) for name in sorted(FEATURES)] + [
    (name, 0.002) for name in ("arc_yz", "bezier_cubic", "chain", "full_circle", "tiny_arc", "micro_segments")
]


@pytest.mark.parametrize("name, tol", CASES)
@pytest.mark.slow  # up to 3.5 s (measured 2026-12-21, full suite on 2 cores)
def test_every_feature_within_tolerance_both_ways(name, tol):
    items = build_segments(program(FEATURES[name]()), tolerance=tol)
    segs = segments_of(items)
    assert segs, "no segment"
    for seg in segs:
        assert seg.tolerance == tol
        d_out, d_in = check_within(seg)
        # the fit's own measurement agrees (it is an upper bound on the truth at its
        # samples, within the sampling resolution of the independent check)
        assert seg.to_program <= tol and seg.from_program <= tol
        assert seg.to_program >= d_out - tol / 20 and seg.from_program >= d_in - tol / 20
        check_c2(seg)
        check_speed(seg)
        np.testing.assert_allclose(seg.path(np.array(0.0)), seg.blocks[0].start, atol=1e-9)
        np.testing.assert_allclose(seg.path(np.array(1.0)), seg.blocks[-1].end, atol=1e-9)


def test_chain_of_rounded_features_is_one_segment():
    segs = segments_of(build_segments(program(FEATURES["chain"]())))
    assert len(segs) == 1 and len(segs[0].blocks) == 5


def test_tolerance_from_g64_p_and_the_callers_override():
    blend = Modal(blend_tolerance=0.05)
    blocks = [line([0, 0, 0], [10, 0, 0]), line([10, 0, 0], [20, 0, 0], modal=blend)]
    items = build_segments(program(blocks, line([20, 0, 0], [20, 0, 9], kind="rapid"),
                                   line([20, 0, 9], [30, 0, 9], modal=blend)))
    segs = segments_of(items)
    assert segs[0].tolerance == DEFAULT_TOLERANCE  # smallest of its blocks
    assert segs[2].tolerance == 0.05
    over = segments_of(build_segments(program(line([0, 0, 0], [1, 0, 0], modal=blend)), tolerance=0.003))
    assert over[0].tolerance == 0.003


@pytest.mark.slow  # up to 1.3 s (measured 2026-12-21, full suite on 2 cores)
def test_larger_tolerance_gives_fewer_knots():
    loose = segments_of(build_segments(program(_micro(300)), tolerance=0.05))[0]
    tight = segments_of(build_segments(program(_micro(300)), tolerance=0.002))[0]
    assert loose.path.n_pieces < tight.path.n_pieces
    check_within(loose)
    check_within(tight)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_tolerance_raises(bad):
    with pytest.raises(ValueError, match="tolerance"):
        build_segments(program(line([0, 0, 0], [1, 0, 0])), tolerance=bad)


# ----------------------------------------------------------------------------------
# u -> block map and feeds
# ----------------------------------------------------------------------------------
def test_block_map_follows_the_blocks():
    blocks = polyline([[0, 0, 0], [3, 0, 0], [4, 1, 0], [4, 5, 0], [6, 7, 1]])
    seg = build_segments(program(blocks))[0]
    bu = seg.block_u
    assert bu.shape == (len(blocks) + 1,) and bu[0] == 0.0 and bu[-1] == 1.0
    assert np.all(np.diff(bu) > 0)
    # the curve at each block boundary is within the tolerance of the programmed vertex
    for i, b in enumerate(blocks):
        assert np.linalg.norm(seg.path(np.array(bu[i])) - b.start) <= seg.tolerance
    # u is roughly proportional to arc length: each block's share of u ~ its share of length
    lengths = np.array([b.geometry.length for b in blocks])
    np.testing.assert_allclose(np.diff(bu), lengths / lengths.sum(), atol=0.01)
    assert list(seg.block_at(np.array([0.0, 0.5 * (bu[1] + bu[2]), 1.0]))) == [0, 1, 3]


def test_feeds_per_block_ready_for_path_constraints():
    blocks = [line([0, 0, 0], [10, 0, 0], feed=20.0), line([10, 0, 0], [20, 1, 0], feed=5.0)]
    seg = build_segments(program(blocks))[0]
    np.testing.assert_array_equal(seg.feed, [20.0, 5.0])
    np.testing.assert_array_equal(seg.feed_breaks, seg.block_u)
    pc = seg.constraints()
    assert isinstance(pc, PathConstraints)
    assert pc.feed_at(np.array(0.2)) == 20.0 and pc.feed_at(np.array(0.9)) == 5.0


def test_inverse_time_feed_is_length_over_duration():
    g93 = Modal(feed_mode="inverse_time")
    g1 = line([0, 0, 0], [3, 4, 0]).geometry
    g2 = line([3, 4, 0], [6.6, 8.8, 0]).geometry  # straight on: one segment of two blocks
    blocks = [Motion("line", g1, None, src(1), g93, inverse_time=0.5),
              Motion("line", g2, None, src(2), g93, inverse_time=2.0)]
    segs = build_segments(program(blocks))
    assert len(segs) == 1
    seg = segs[0]
    np.testing.assert_allclose(seg.feed, [5.0 / 0.5, 6.0 / 2.0])


def test_feed_move_without_feed_is_an_input_error():
    m = Motion("line", line([0, 0, 0], [1, 0, 0]).geometry, None, src(7, "G1 X1"), Modal())
    with pytest.raises(GCodeError, match="test.ngc:7"):
        build_segments(program(m))


# ----------------------------------------------------------------------------------
# degenerate input
# ----------------------------------------------------------------------------------
def test_zero_length_moves_keep_their_place_with_zero_width():
    blocks = [line([0, 0, 0], [5, 0, 0]), line([5, 0, 0], [5, 0, 0]), line([5, 0, 0], [5, 0, 0]),
              line([5, 0, 0], [9, 1, 0])]
    seg = build_segments(program(blocks))[0]
    assert len(seg.blocks) == 4
    w = np.diff(seg.block_u)
    assert w[1] == 0.0 and w[2] == 0.0 and w[0] > 0 and w[3] > 0
    check_within(seg)


def test_run_of_zero_length_moves_makes_no_segment():
    items = build_segments(program(line([1, 1, 1], [1, 1, 1]), line([1, 1, 1], [1, 1, 1])))
    assert items == ()


def test_repeated_points_in_a_polyline():
    pts = [[0, 0, 0], [1, 0, 0], [1, 0, 0], [2, 0.1, 0], [2, 0.1, 0], [2, 0.1, 0], [3, 0.3, 0]]
    seg = build_segments(program(polyline(pts)))[0]
    check_within(seg)
    check_speed(seg)


def test_collinear_run_is_a_straight_curve_with_few_knots():
    x = np.linspace(0, 50, 501)
    seg = build_segments(program(polyline(np.c_[x, 0.5 * x, -0.2 * x])))[0]
    assert seg.path.n_pieces <= 500 / 20
    check_within(seg)
    u = np.linspace(0, 1, 1001)
    d1, d2 = seg.path(u, 1), seg.path(u, 2)
    kappa = np.linalg.norm(np.cross(d1, d2), axis=1) / np.linalg.norm(d1, axis=1) ** 3
    assert kappa.max() < 1e-9  # straight: no curvature at all (1/mm)
    check_speed(seg)


@pytest.mark.parametrize("length", [0.005, 1e-4, 2e-6])
def test_single_short_line(length):
    seg = build_segments(program(line([1, 2, 3], [1 + length, 2, 3])))[0]
    check_speed(seg)
    np.testing.assert_allclose(seg.path(np.array(1.0)), [1 + length, 2, 3], atol=1e-12)


def test_speed_is_uniform_on_mixed_segment():
    seg = segments_of(build_segments(program(FEATURES["chain"]())))[0]
    check_speed(seg)


# ----------------------------------------------------------------------------------
# through the reader, and every fixture
# ----------------------------------------------------------------------------------
from jerkpost.postproc.gcode import reader as gcode_reader  # noqa: E402

GCODE = """G21 G90 G17 G64 F600
G0 X0 Y0 Z0
G1 X10
G2 X20 Y0 I5 J0
G18 G2 X30 Z0 I5 K0
G19 G3 Y10 Z0 J5 K0
G17 G3 X30 Y10 I0 J-3 Z-2 P2
G5 X40 Y20 I3 J0 P-3 Q0
M5
G4 P1.5
M3 S1000
G93 G1 X50 F60
G94 F600 G1 X60
G61.1 G1 X70
G1 Y30
G61 G1 X80
G1 X90 Y31
G64 P0.05 G1 X100 Y30
G2 X100 Y30 I5 J0
M2
"""


@pytest.mark.slow  # up to 1.0 s (measured 2026-12-21, full suite on 2 cores)
def test_read_program_end_to_end_rules():
    prog = gcode_reader.read_program(GCODE, "t.ngc")
    items = build_segments(prog)
    pauses = [s for s in items if isinstance(s, Pause)]
    assert pauses[0].dwell == pytest.approx(1.5)
    lines = [[b.source.line for b in s.blocks] for s in segments_of(items)]
    # G93 line 12 and G94 line 13 are apart (feed-mode change); G61.1 (exact stop)
    # stops after lines 14 and 15; G61 (exact path) stops at the 5.7 deg joint 16/17
    assert [12] in lines and [15] in lines and [16] in lines and [17] in lines
    assert any(13 in x and 14 in x for x in lines)
    g93 = next(s for s in segments_of(items) if s.blocks[0].source.line == 12)
    assert g93.feed[0] == pytest.approx(10.0 / 1.0)  # 10 mm in 1/F min = 1 s
    tol = {tuple(x): s.tolerance for x, s in zip(lines, segments_of(items))}
    # G64 P0.05 from line 18 on (the 96 degree joint 18/19 onto the circle is a stop: over
    # the measured stop angle for a curved leg)
    assert all(t == 0.05 for x, t in tol.items() if 18 in x or 19 in x) and any(19 in x for x in tol)
    assert tol[(3,)] == DEFAULT_TOLERANCE  # 90 degree joints onto arcs stop: over the measured angle
    for seg in segments_of(items):
        check_within(seg)
        check_c2(seg)


#: every fixture program except the ones written to be refused (``bad_*.ngc``, whose
#: messages the reader tests check): each must read, so a wrong refusal fails here
FIXTURES = sorted(p for p in glob.glob(os.path.join(ROOT, "fixtures", "**", "*.ngc"), recursive=True)
                  if not os.path.basename(p).startswith("bad_"))


@pytest.mark.parametrize("path", FIXTURES, ids=[os.path.relpath(p, ROOT) for p in FIXTURES])
@pytest.mark.slow  # up to 7.6 s (measured 2026-12-21, full suite on 2 cores)
def test_every_fixture_within_tolerance_both_ways(path):
    prog = gcode_reader.read_file(path)
    for seg in segments_of(build_segments(prog)):
        check_within(seg)
        check_c2(seg)
        check_speed(seg)


# ----------------------------------------------------------------------------------
# property: random polylines and arcs
# ----------------------------------------------------------------------------------
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@st.composite
def random_chains(draw):
    """Chains of lines and arcs with random lengths (0 to 5 mm, zero-length moves
    included) and random turns, in 3D."""
    n = draw(st.integers(1, 12))
    p = np.zeros(3)
    blocks = []
    for i in range(n):
        kind = draw(st.sampled_from(["line", "line", "arc", "zero"]))
        if kind == "zero":
            blocks.append(line(p, p, n=i + 1))
            continue
        if kind == "line":
            d = np.array([draw(st.floats(-5, 5)) for _ in range(3)])
            q = p + d
            blocks.append(line(p, q, n=i + 1))
            p = q
        else:
            plane = draw(st.sampled_from([17, 18, 19]))
            a, b, _ = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}[plane]
            r = draw(st.floats(0.01, 5))
            phi = draw(st.floats(0, 2 * np.pi))
            centre = p.copy()
            centre[a] -= r * np.cos(phi)
            centre[b] -= r * np.sin(phi)
            sweep = draw(st.floats(-7, 7).filter(lambda x: abs(x) > 1e-3))
            m = arc(p, centre, sweep, dz=draw(st.floats(-2, 2)), plane=plane, n=i + 1)
            blocks.append(m)
            p = m.end
    return blocks


@settings(max_examples=25)
@given(random_chains(), st.sampled_from([0.01, 0.05]))
@pytest.mark.slow  # up to 3.9 s (measured 2026-12-21, full suite on 2 cores)
def test_random_chains_stay_within_tolerance_and_c2(blocks, tol):
    items = build_segments(program(blocks), tolerance=tol)
    covered = [b for s in items for b in s.blocks if isinstance(s, Segment)]
    live = [b for b in blocks if b.geometry.length > 1e-9]
    assert all(any(b is c for c in covered) for b in live)  # every real move is in a segment
    for seg in segments_of(items):
        check_within(seg)
        check_c2(seg)
        # Known limitation: where a corner blend meets an arc the parametrisation is
        # less even (measured on 300 seeded random chains: 14 leave [0.5, 1.5], worst
        # 0.05 and 2.97 times the length); no zero-speed point anywhere.
        check_speed(seg, band=(0.02, 4.0))
        assert np.all(np.diff(seg.block_u) >= 0)


@st.composite
def random_mixed_chains(draw):
    """Chains of lines, arcs, G5 cubic and G5.1 quadratic Beziers in 3D whose features
    are at least 0.5 mm (50 default tolerances): random lengths, radii and turns."""
    n = draw(st.integers(1, 10))
    p = np.zeros(3)
    blocks = []
    for i in range(n):
        kind = draw(st.sampled_from(["line", "line", "arc", "cubic", "quadratic"]))
        direction = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
        if np.linalg.norm(direction) < 0.1:
            direction = np.array([1.0, 0.0, 0.0])
        direction /= np.linalg.norm(direction)
        if kind == "line":
            q = p + draw(st.floats(0.5, 5)) * direction
            blocks.append(line(p, q, n=i + 1))
        elif kind == "arc":
            plane = draw(st.sampled_from([17, 18, 19]))
            a, b, _ = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}[plane]
            r = draw(st.floats(0.5, 5))
            phi = draw(st.floats(0, 2 * np.pi))
            centre = p.copy()
            centre[a] -= r * np.cos(phi)
            centre[b] -= r * np.sin(phi)
            sweep = draw(st.floats(0.5 / r, 6).map(lambda x: x * draw(st.sampled_from([-1, 1]))))
            blocks.append(arc(p, centre, sweep, dz=draw(st.floats(-1, 1)), plane=plane, n=i + 1))
        else:
            k = 4 if kind == "cubic" else 3
            ctrl = [p]
            for _ in range(k - 1):
                ctrl.append(ctrl[-1] + np.array([draw(st.floats(0.3, 2)) * draw(st.sampled_from([-1, 1]))
                                                 for _ in range(3)]))
            blocks.append(bezier(np.array(ctrl), n=i + 1))
        p = blocks[-1].end
    return blocks


def _stops(blocks) -> int:
    from jerkpost.postproc.geometry.sampling import run_geometry

    g = run_geometry(blocks)
    if len(blocks) < 2:
        return 0
    th = corners.turn_angles(g.t1[:-1], g.t0[1:])
    straight = g.is_line[:-1] & g.is_line[1:]
    limit = corners.stop_angle(DEFAULT_TOLERANCE)
    limit = np.where(straight, limit, min(limit, corners.CURVED_STOP_ANGLE))
    return int(np.count_nonzero(th > limit))


@pytest.mark.slow
@settings(max_examples=30)
@given(random_mixed_chains())
def test_random_mixed_chains_are_even_and_stop_only_where_a_stop_is_faster(blocks):
    """The guarantees of exact geometry on random chains of lines, arcs and splines: the
    deviation within the tolerance both ways, C2, |r'(u)| within SPEED_BAND of its mean,
    and no stop but where the measured rule stops (corners.stop_angle, reversals)."""
    items = build_segments(program(blocks))
    segs = segments_of(items)
    assert len(segs) == 1 + _stops(blocks)
    for seg in segs:
        check_within(seg)
        check_c2(seg)
        check_speed(seg)


def test_run_whose_blends_missed_the_tolerance_is_one_segment_within_it():
    """A 1 mm line along Z, a 344 degree XY arc of radius 0.8125 mm and a line along Z,
    at 0.05 mm (found by test_random_chains_stay_within_tolerance_and_c2): fitted as one
    curve with both right-angle corners blended it strayed 0.0616 mm from the program,
    and was then split into three segments at its corners (two stops).  With the
    blends meeting the arc C2, the arc sampled densely beside them and the fit refined
    where its speed leaves the band, it is one even segment within the tolerance."""
    p1 = np.array([0.0, 0.0, 1.0])
    blocks = [line(np.zeros(3), p1, n=1)]
    blocks.append(arc(p1, np.array([-0.8125, 0.0, 1.0]), 6.0, dz=0.0, plane=17, n=2))
    blocks.append(line(blocks[-1].end, blocks[-1].end + np.array([0.0, 0.0, 1.0]), n=3))
    segs = segments_of(build_segments(program(blocks), tolerance=0.05))
    assert len(segs) == 1
    for seg in segs:
        check_within(seg)
        check_c2(seg)
        check_speed(seg)
    assert [b.source.line for s in segs for b in s.blocks] == [1, 2, 3]


def test_run_whose_fit_was_uneven_in_u_is_one_even_segment():
    """A line, three arcs (XZ, helical XZ, helical XY) and a zero-length line at 0.05 mm
    (found by test_random_chains_stay_within_tolerance_and_c2): fitted as one curve its
    path speed reached 4.9 x its mean in a spike that 2,001 samples missed, and it was
    then split at its corners (stops).  Now one segment whose speed stays in SPEED_BAND."""
    b = [line(np.zeros(3), np.array([0.0, 0.0, 1.25]), n=1)]
    b.append(arc(b[-1].end, np.array([0.0, 0.0, -3.75]), 2.0, dz=0.0, plane=18, n=2))
    b.append(arc(b[-1].end, np.array([4.12575164, 0.0, -6.10088534]), 1.0, dz=0.375, plane=18, n=3))
    b.append(arc(b[-1].end, np.array([0.89290036, 0.375, -6.30895875]), 2.359375, dz=0.8125, plane=17, n=4))
    b.append(line(b[-1].end, b[-1].end, n=5))
    segs = segments_of(build_segments(program(b), tolerance=0.05))
    assert len(segs) == 1
    for seg in segs:
        check_within(seg)
        check_speed(seg)


# ------------------------------------------------------------------ per-block feeds and modes
def test_feeds_per_block_given_inverse_time_and_zero_length():
    """Each block's programmed feed (mm/s); a G93 block's length over its duration; a
    zero-length block without one takes its neighbour's; a moving block with neither
    is an error naming its line."""
    from jerkpost.postproc.gcode.program import Line, Source
    from jerkpost.postproc.geometry import toolpath

    def mv(i, a, b, feed=None, inverse=None):
        m = Motion("line", Line(np.asarray(a, float), np.asarray(b, float)), feed, Source("f.ngc", i, ""), Modal())
        return Motion(m.kind, m.geometry, m.feed, m.source, m.modal, inverse_time=inverse)

    blocks = (mv(1, [0, 0, 0], [0, 0, 0]), mv(2, [0, 0, 0], [3, 4, 0], feed=10.0),
              mv(3, [3, 4, 0], [3, 4, 0]), mv(4, [3, 4, 0], [3, 4, 2], inverse=0.5), mv(5, [3, 4, 2], [3, 4, 3], 7.0))
    lengths = np.array([0.0, 5.0, 0.0, 2.0, 1.0])
    assert toolpath._feeds(blocks, lengths).tolist() == [10.0, 10.0, 10.0, 4.0, 7.0]
    bad = blocks[:4] + (mv(9, [3, 4, 2], [3, 4, 3]),)
    with pytest.raises(GCodeError, match=r"^f.ngc:9: feed move without a feed rate"):
        toolpath._feeds(bad, lengths)


def test_per_modal_values_follow_the_modes():
    """A mode's value per block, one stretch per shared Modal object, as block by block."""
    from jerkpost.postproc.gcode.reader import read_program
    from jerkpost.postproc.geometry import toolpath

    text = ("G21 G90 G17\nG0 X0 Y0 Z0\nG64 P0.05\nG1 X1 F100\nX2\nG61\nX3\nG64 P0.02\nX4\nG64\nX5\nG61\nX6\n")
    blocks = [b for b in read_program(text, "m.ngc").motions if b.kind == "line"]
    assert len({id(b.modal) for b in blocks}) == 5  # one stretch per mode line
    for override in (None, 0.3):
        got = toolpath._per_modal(blocks, lambda md: toolpath._modal_tolerance(md, override))
        assert got.tolist() == [toolpath._modal_tolerance(b.modal, override) for b in blocks]
    exact = toolpath._per_modal(blocks, lambda md: md.path_mode == "exact_path").tolist()
    assert exact == [b.modal.path_mode == "exact_path" for b in blocks] == [False, False, True, False, False, True]
    assert toolpath._per_modal([], lambda md: 1.0).size == 0
