"""The program's Line objects: rows of one array, made lazily, read all at once."""

import pickle

import numpy as np
import pytest

from jerkpost.postproc.gcode.program import Line, chord_lengths, line_ends, lines_between
from jerkpost.postproc.geometry.sampling import run_geometry
from jerkpost.postproc.gcode.reader import read_program

RNG = np.random.default_rng(7)
PTS = RNG.uniform(-50, 50, size=(40, 2, 3))


def test_lines_between_are_the_lines_of_their_points():
    lines = lines_between(PTS)
    for line, p in zip(lines, PTS):
        assert line.start.tolist() == p[0].tolist() and line.end.tolist() == p[1].tolist()
        assert line.length == pytest.approx(float(np.linalg.norm(p[1] - p[0])), rel=1e-15)
        assert line.length == Line(p[0], p[1]).length  # one formula, the same bits
        assert not line.start.flags.writeable and not line.end.flags.writeable


def test_lines_are_immutable_and_pickle_their_own_coordinates_only():
    line = lines_between(PTS)[3]
    with pytest.raises(AttributeError, match="immutable"):
        line.start = np.zeros(3)
    with pytest.raises(AttributeError, match="immutable"):
        del line.end
    back = pickle.loads(pickle.dumps(line))
    assert back.start.tolist() == line.start.tolist() and back.end.tolist() == line.end.tolist()
    assert len(pickle.dumps(line)) < PTS.nbytes  # not the whole array it is a row of


@pytest.mark.parametrize("mix", ["one array", "mixed", "own arrays", "empty"])
def test_line_ends_gives_every_lines_coordinates(mix):
    shared = lines_between(PTS)
    if mix == "one array":
        lines = shared[5:30:2]
    elif mix == "mixed":
        lines = [shared[1], Line(PTS[2, 0], PTS[2, 1]), Line.between(PTS[3, 0], PTS[3, 1]), shared[7], shared[0],
                 lines_between(PTS[:2])[1], shared[39]]
    elif mix == "own arrays":
        lines = [Line.between(p[0], p[1]) for p in PTS[:5]]
    else:
        lines = []
    start, end = line_ends(lines)
    assert start.shape == end.shape == (len(lines), 3)
    assert start.tolist() == [g.start.tolist() for g in lines]
    assert end.tolist() == [g.end.tolist() for g in lines]


def test_run_geometry_of_a_read_program_with_lines_and_arcs():
    """The gathered coordinates and lengths are the blocks' own, in a run that mixes
    fast-path lines, general-path lines and arcs."""
    text = "G21 G90 G17\nG0 X0 Y0 Z0\nG1 X1 F100\nG1 X2 Y1\nG2 X4 Y1 I1 J0\nG1 X5 (comment)\nG1 X6 Y2 M8\nX7\n"
    blocks = [b for b in read_program(text, "t.ngc").motions if b.kind != "rapid"]
    geo = run_geometry(blocks)
    assert geo.start.tolist() == [b.start.tolist() for b in blocks]
    assert geo.end.tolist() == [b.end.tolist() for b in blocks]
    lines = [i for i, b in enumerate(blocks) if b.kind == "line"]
    assert geo.lengths[lines].tolist() == [blocks[i].geometry.length for i in lines]
    assert geo.lengths[lines].tolist() == chord_lengths(geo.end[lines] - geo.start[lines]).tolist()


def test_a_quick_motion_is_the_dataclasss_motion():
    import dataclasses

    from jerkpost.postproc.gcode.program import Modal, Motion, Source

    args = ("line", Line(np.zeros(3), np.ones(3)), 2.5, Source("a.ngc", 3, "G1 X1 Y1 Z1", 0), Modal())
    quick, full = Motion.quick(*args), Motion(*args)
    assert quick == full
    assert dataclasses.astuple(quick)[2:] == dataclasses.astuple(full)[2:]
    assert (quick.inverse_time, quick.extra_lines, quick.unknown_axes) == (None, (), "")
    back = pickle.loads(pickle.dumps(quick))  # a Line compares by identity: its ends are compared
    assert dataclasses.replace(back, geometry=full.geometry) == full
    np.testing.assert_array_equal(np.stack([back.start, back.end]), np.stack([full.start, full.end]))
    assert dataclasses.replace(quick, inverse_time=1.5).inverse_time == 1.5
    with pytest.raises(dataclasses.FrozenInstanceError):
        quick.feed = 1.0
