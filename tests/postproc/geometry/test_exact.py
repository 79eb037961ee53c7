"""Exact polynomial geometry: G1 lines, G5 cubic and G5.1 quadratic Beziers become pieces
of the segment's cubic with no error (jerkpost.postproc.geometry.exact, .pieces)."""

from __future__ import annotations

import numpy as np
import pytest

from jerkpost.planner.limits import AxisLimits
from jerkpost.postproc.api import retime
from jerkpost.postproc.gcode import reader as gcode_reader
from jerkpost.postproc.geometry import exact
from jerkpost.postproc.geometry.fit import clamped_knots
from jerkpost.postproc.geometry.toolpath import SPEED_BAND, Segment, build_segments
from tests.helpers.path_deviation import bezier, deviation_both_ways, line, polyline, program
from tests.helpers.repo import FIXTURES

PAPER = FIXTURES / "paper" / "paper_example.ngc"
PAPER_SWITCHES = [0.05, 0.1893031, 0.4335903, 0.9579592]
PAPER_T = 3.6808806
#: the paper prints T to 8 digits; the exact engine reproduces it to about 1e-12
PAPER_RTOL = 1e-5


def feed_segments(items):
    return [s for s in items if isinstance(s, Segment) and s.kind == "feed"]


def block_error(seg: Segment, samples: int = 2001) -> float:
    """Largest distance (mm) between each block's programmed point at s and the curve at
    the u affine in s over the block's interval of u: zero for exact pieces."""
    worst = 0.0
    s = np.linspace(0.0, 1.0, samples)
    for i, b in enumerate(seg.blocks):
        u = seg.block_u[i] + s * (seg.block_u[i + 1] - seg.block_u[i])
        worst = max(worst, float(np.max(np.linalg.norm(seg.path(u) - b.geometry.evaluate(s), axis=1))))
    return worst


def c2_jumps(seg: Segment) -> float:
    p = seg.path
    if p.knots.size == 0:
        return 0.0
    return max(float(p.continuity_jumps(nu).max() / (np.abs(p(np.linspace(0, 1, 2001), nu)).max() + 1.0))
               for nu in range(3))


# ----------------------------------------------------------------------------------
# the paper's example from G-code
# ----------------------------------------------------------------------------------
@pytest.mark.parametrize("tol", [None, 1e-5])
def test_paper_example_is_the_parabola_itself(tol):
    seg, = feed_segments(build_segments(gcode_reader.read_file(str(PAPER)), tol))
    assert seg.path.n_pieces == 1
    u = np.linspace(0.0, 1.0, 1001)
    np.testing.assert_allclose(seg.path(u), np.c_[u, u * u, np.zeros_like(u)], rtol=0, atol=1e-14)


@pytest.mark.slow
@pytest.mark.parametrize("tol", [None, 1e-5])
def test_paper_example_from_gcode_plans_with_the_exact_engine(tol):
    """Through the library call: one segment, planned by the exact engine, with the
    paper's T, arcs and switch points."""
    job = retime(PAPER, AxisLimits(jerk=[1.0, 1.0, np.inf]), tolerance=tol, planner="exact")
    plan, = [p for p in job.plans if p is not None]
    assert plan.engine == "exact"
    assert abs(plan.duration / PAPER_T - 1) < PAPER_RTOL
    assert [(p.axis, p.sign) for p in plan.pieces] == [(0, 1), (1, 1), (0, -1), (1, -1), (1, 1)]
    np.testing.assert_allclose([p.u1 for p in plan.pieces[:-1]], PAPER_SWITCHES, rtol=0, atol=1e-6)


# ----------------------------------------------------------------------------------
# G5 / G5.1 chains
# ----------------------------------------------------------------------------------
def _split_cubic(ctrl, at):
    """The Bezier ``ctrl`` split at the parameters ``at`` (de Casteljau): a C-infinity
    chain of Beziers that together are the one cubic."""
    out, rest, done = [], np.asarray(ctrl, float), 0.0
    for a in at:
        s = (a - done) / (1.0 - done)
        p = rest
        left, right = [p[0]], [p[-1]]
        while p.shape[0] > 1:
            p = (1 - s) * p[:-1] + s * p[1:]
            left.append(p[0])
            right.append(p[-1])
        out.append(np.array(left))
        rest = np.array(right[::-1])
        done = a
    out.append(rest)
    return out


CHAINS = {
    # one cubic split in four uneven parts: C2 (indeed C-infinity) in the program
    "g5_split_cubic": lambda: [bezier(c, n=i + 1) for i, c in enumerate(
        _split_cubic([[0, 0, 0], [4, 6, 0], [9, -3, 0], [14, 2, 0]], [0.2, 0.45, 0.8]))],
    # a 3-D cubic, split in two
    "g5_split_3d": lambda: [bezier(c, n=i + 1) for i, c in enumerate(
        _split_cubic([[0, 0, 0], [3, 5, 2], [7, -4, 1], [10, 0, -1]], [0.6]))],
    # the paper's parabola as two G5.1 blocks (u in [0, 1/2], [1/2, 1])
    "g51_parabola": lambda: [bezier([[0, 0, 0], [0.25, 0, 0], [0.5, 0.25, 0]], n=1),
                             bezier([[0.5, 0.25, 0], [0.75, 0.5, 0], [1, 1, 0]], n=2)],
}


@pytest.mark.parametrize("name", sorted(CHAINS))
@pytest.mark.parametrize("tol", [0.01, 1e-5])
@pytest.mark.slow  # up to 1.3 s (measured 2026-12-21, full suite on 2 cores)
def test_c2_spline_chain_is_the_programmed_curve(name, tol):
    """A chain of G5 / G5.1 blocks that is C2 in the program: one segment, one piece per
    block (knots at the block boundaries), equal to the program to 1e-9 mm at dense
    samples, and C2."""
    blocks = CHAINS[name]()
    seg, = feed_segments(build_segments(program(blocks), tol))
    assert seg.path.n_pieces == len(blocks)
    np.testing.assert_allclose(seg.path.breaks, seg.block_u, rtol=0, atol=1e-12)
    assert block_error(seg) <= 1e-9
    assert c2_jumps(seg) <= 1e-9


def test_g51_chain_through_the_reader_is_exact():
    text = "G21 G17 G90\nG0 X0 Y0\nG5.1 X0.5 Y0.25 I0.25 J0 F600\nG5.1 X1 Y1 I0.25 J0.25\nM2\n"
    seg, = feed_segments(build_segments(gcode_reader.read_program(text, "t.ngc")))
    assert seg.path.n_pieces == 2
    u = np.linspace(0.0, 1.0, 1001)
    # the two halves of the parabola, each its own cubic piece: together (x, x^2)
    x = seg.path(u)[:, 0]
    np.testing.assert_allclose(seg.path(u)[:, 1], x * x, rtol=0, atol=1e-12)
    assert block_error(seg) <= 1e-9


def test_tangent_chain_that_is_not_c2_is_one_segment_within_tolerance():
    """Two G5.1 parabolas of different curvature meeting tangentially: the program's
    curvature jumps there, which a C2 curve cannot follow exactly; the chain stays one
    segment, C2, within the tolerance, and exact away from the joint."""
    blocks = [bezier([[0, 0, 0], [2, 0, 0], [4, 1, 0]], n=1), bezier([[4, 1, 0], [6, 2, 0], [7, 5, 0]], n=2)]
    tol = 0.01
    seg, = feed_segments(build_segments(program(blocks), tol))
    d_out, d_in = deviation_both_ways(seg, tol / 20)
    assert max(d_out, d_in) <= tol * (1 + 1 / 40)
    assert c2_jumps(seg) <= 1e-9
    # away from the joint the first block is the program: compare at its first 60 %
    s = np.linspace(0.0, 0.6, 601)
    g = blocks[0].geometry
    pts = g.evaluate(s)
    # the block is exact in its own parameter: the curve passes through every sample
    u = np.linspace(0.0, seg.block_u[1], 20001)
    curve = seg.path(u)
    dist = np.min(np.linalg.norm(curve[None, :, :] - pts[::20, None, :], axis=2), axis=1)
    assert dist.max() <= 1e-4 * tol


# ----------------------------------------------------------------------------------
# lines
# ----------------------------------------------------------------------------------
def test_single_line_is_affine():
    seg, = feed_segments(build_segments(program([line([1, 2, 3], [11, -4, 5])])))
    assert seg.path.degree == 1 and seg.path.n_pieces == 1


def test_collinear_lines_are_one_affine_line():
    x = np.linspace(0, 50, 6)
    seg, = feed_segments(build_segments(program(polyline(np.c_[x, 0.5 * x, -0.2 * x]))))
    assert seg.path.degree == 1
    np.testing.assert_allclose(np.diff(seg.block_u), 0.2, atol=1e-12)


def test_long_lines_of_a_polyline_are_exact_between_the_corners():
    """Each leg is its line exactly (zero curvature, the program's points) outside its
    corner blends."""
    pts = np.array([[0, 0, 0], [20, 0, 0], [32, 10, 0], [40, 25, 3]], float)  # turns of 40 and 24 degrees
    tol = 0.01
    seg, = feed_segments(build_segments(program(polyline(pts)), tol))
    for i in range(3):
        a, b = pts[i], pts[i + 1]
        u0, u1 = seg.block_u[i], seg.block_u[i + 1]
        # the middle 80 % of each leg
        u = np.linspace(u0 + 0.1 * (u1 - u0), u1 - 0.1 * (u1 - u0), 501)
        p = seg.path(u)
        d = b - a
        off = np.cross(p - a, d / np.linalg.norm(d))
        assert np.abs(off).max() <= 1e-9
        assert np.abs(seg.path(u, 2)).max() <= 1e-6


# ----------------------------------------------------------------------------------
# the blossom (B1, B2)
# ----------------------------------------------------------------------------------
def test_control_points_reproduce_the_polynomial_on_any_knots():
    rng = np.random.default_rng(4)
    coeffs = rng.normal(size=(4, 3))
    piece = exact.ExactPiece(0.0, 1.0, 0.3, 0.7, coeffs)
    t = clamped_knots(np.sort(rng.uniform(0.05, 0.95, 6)))
    idx, vals = exact.control_points(t, [piece])
    assert np.array_equal(idx, np.arange(t.size - 4))
    from scipy.interpolate import BSpline

    u = np.linspace(0.0, 1.0, 501)
    np.testing.assert_allclose(BSpline(t, vals, 3)(u), piece(u), rtol=0, atol=1e-12)


def test_degree_elevation_of_a_quadratic():
    ctrl = np.array([[0.0, 0, 0], [1.0, 2, 0], [3.0, 1, 1]])
    piece = exact.bezier_piece(0.0, 1.0, 0.0, 1.0, ctrl)
    s = np.linspace(0, 1, 101)[:, None]
    quad = (1 - s) ** 2 * ctrl[0] + 2 * (1 - s) * s * ctrl[1] + s**2 * ctrl[2]
    np.testing.assert_allclose(piece(s[:, 0]), quad, rtol=0, atol=1e-14)
    assert np.abs(piece.coeffs[3]).max() < 1e-14


def test_speed_band_of_the_paper_example_is_the_parabolas_own():
    """(u, u^2) has |r'| from 1 to sqrt(5) against a mean of 1.4789: within SPEED_BAND."""
    seg, = feed_segments(build_segments(gcode_reader.read_file(str(PAPER))))
    u = np.linspace(0, 1, 2001)
    speed = np.linalg.norm(seg.path(u, 1), axis=1) / seg.path.length()
    assert SPEED_BAND[0] < speed.min() and speed.max() < SPEED_BAND[1]
