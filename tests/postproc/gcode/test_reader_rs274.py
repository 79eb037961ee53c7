"""jerkpost's reader against LinuxCNC's interpreter (rs274 -g) on every fixture.

Programs rs274 accepts must read the same (end points, arc centres, turns, NURBS
control-point counts, feeds, to rs274's 4 printed decimals in the program's units);
programs rs274 rejects must be rejected by jerkpost too, at the same line.  Where
jerkpost deliberately differs, DELIBERATE says why.
"""


import pytest

from jerkpost.postproc.errors import GCodeError
from jerkpost.postproc.gcode.reader import ReadOptions, read_program

from tests.helpers.repo import FIXTURES as FIXTURE_DIR
from tests.helpers.rs274 import RS274, compare, run_rs274

READER_FIXTURES = sorted((FIXTURE_DIR / "reader").glob("*.ngc"))
#: subroutine files called by fixtures (o<name> call finds name.ngc beside the program)
SUB_FILES = {name: (FIXTURE_DIR / "reader" / name).read_text() for name in ("hole.ngc",)}

pytestmark = pytest.mark.skipif(RS274 is None, reason="rs274 (Debian package linuxcnc-uspace) "
                                "is not installed; it is LinuxCNC's reference interpreter")

#: programs rs274 2.9 accepts and jerkpost refuses on purpose
DELIBERATE = {
    "bad_axis_a.ngc": "axes other than X Y Z are refused",
    "bad_cutter_comp.ngc": "cutter compensation G41/G42 is refused",
    "bad_nurbs_unclosed.ngc": "rs274 silently drops a G5.2 block ended by M2; jerkpost refuses",
    "bad_unclosed_if.ngc": "rs274 runs into an unclosed o-if to the end of the file; jerkpost "
                           "checks every O-word structure of the file and refuses",
    "bad_unclosed_sub.ngc": "rs274 runs into an unclosed o-sub to the end of the file; jerkpost refuses",
    "g62_fanuc.ngc": "G6.2 is LinuxCNC 2.10 syntax; rs274 2.9 does not know it",
}
#: rejected by both, but rs274 names another line
OTHER_LINE = {"bad_m98.ngc": "rs274 looks for the subroutine and fails at end of file",
              "bad_missing_sub_file.ngc": "rs274 looks for the subroutine and fails at end of file"}


def test_fixtures_exist():
    names = {p.name for p in READER_FIXTURES}
    assert len([n for n in names if not n.startswith("bad_")]) >= 10
    assert len([n for n in names if n.startswith("bad_")]) >= 20
    assert set(DELIBERATE) <= names and set(OTHER_LINE) <= names


@pytest.mark.parametrize("path", READER_FIXTURES, ids=lambda p: p.name)
def test_fixture_against_rs274(path):
    text = path.read_bytes().decode("utf-8")  # keeps CRLF: the reader handles it
    var = path.with_suffix(".var")
    var = var if var.exists() else None
    ref = run_rs274(text, files=SUB_FILES, var_file=var)
    # standalone rs274 reads a parameter file's lengths as inches
    options = ReadOptions(var_file=var and str(var), var_units="inch")
    try:
        program = read_program(text, path.name, options, path=path)
        mine = None
    except GCodeError as exc:
        program, mine = None, exc
    if path.name.startswith("bad_"):
        assert mine is not None, f"{path.name} must be refused"
        assert str(mine).startswith(f"{path.name}:{mine.line}: ")
    else:
        assert mine is None, f"{path.name} must be read: {mine}"
    if path.name in DELIBERATE:
        # the documented difference is real: exactly one of the two readers accepts
        assert ref.ok != (mine is None), DELIBERATE[path.name]
        return
    if mine is not None:
        assert not ref.ok, f"rs274 accepts {path.name} but jerkpost refuses it: {mine}"
        if path.name not in OTHER_LINE and ref.error_line is not None:
            assert mine.line == ref.error_line, (mine, ref.error)
        return
    assert ref.ok, f"rs274 rejects {path.name} ({ref.error}) but jerkpost reads it"
    problems = compare(program, ref, SUB_FILES)
    assert not problems, "\n".join(problems)


def test_compare_reports_differences():
    """The comparison can fail: shift one arc centre, drop one move, change a feed."""
    from dataclasses import replace

    from jerkpost.postproc.gcode.program import Arc, Program

    path = next(p for p in READER_FIXTURES if p.name == "arcs_xy.ngc")
    text = path.read_text()
    ref = run_rs274(text)
    program = read_program(text, path.name)
    assert compare(program, ref) == []
    blocks = list(program.blocks)
    k = next(i for i, b in enumerate(blocks) if getattr(b, "kind", "") == "arc")
    g = blocks[k].geometry
    moved = Arc(g.start, g.end, g.center + [0.001, 0, 0], g.plane, g.sweep, g.r0, g.r1, g.theta0,
                g.turns)
    blocks[k] = replace(blocks[k], geometry=moved)
    assert any("centre X" in p for p in compare(Program(program.name, tuple(blocks)), ref))
    blocks = list(program.blocks)
    del blocks[k]
    assert any("motion commands" in p for p in compare(Program(program.name, tuple(blocks)), ref))
    blocks = list(program.blocks)
    blocks[k] = replace(blocks[k], feed=blocks[k].feed * 1.01)
    assert any("feed" in p for p in compare(Program(program.name, tuple(blocks)), ref))
    blocks = list(program.blocks)
    blocks[k] = replace(blocks[k], geometry=Arc(g.start, g.end, g.center, g.plane, g.sweep, g.r0,
                                                g.r1, g.theta0, g.turns + 1))
    assert any("turns" in p for p in compare(Program(program.name, tuple(blocks)), ref))


FLATTENED = """(a loop over a parameterised subroutine, a canned cycle, offsets)
G21 G90 G17
G0 X0 Y0 Z5
F600
o<zig> sub
  G1 Z-1
  G1 X[#1 + 10] Y#2 (MSG, zig)
  G0 Z5
o<zig> endsub
#1 = 0
o1 while [#1 LT 3]
  o<zig> call [#1] [#1 * 2]
  G0 X#1
  #1 = [#1 + 1]
o1 endwhile
o2 repeat [3]
  G91 G1 X1 Y0.5
o2 endrepeat
G90
G92 X0 Y0
G81 X5 Y5 Z-2 R1
X10
G80
G10 L2 P1 X2 R15
G1 X1 Y1
G28
M2
"""


@pytest.mark.slow
def test_blocks_output_of_an_interpreted_program_runs_the_same_path_in_rs274():
    """The blocks-mode G-code of a program with a loop, a subroutine, a cycle and offsets
    (written flattened, see docs/design/reader.md) is read by rs274 with the same
    canonical moves as the input."""
    import io

    from jerkpost import AxisLimits, retime
    from jerkpost.postproc.output.gcode_writer import write_gcode
    from tests.helpers.rs274 import canonical_path

    job = retime(FLATTENED, AxisLimits(jerk=(2000.0, 2000.0, 2000.0)), name="flat.ngc")
    out = io.StringIO()
    write_gcode(job, out, "blocks")
    text = out.getvalue()
    assert "o<zig>" not in text and "#" not in text
    a, b = run_rs274(FLATTENED), run_rs274(text)
    assert a.ok and b.ok, (a.error, b.error, text)
    pa, ka, _, _ = canonical_path(a)
    pb, kb, _, _ = canonical_path(b)
    assert ka == kb and pa.shape == pb.shape
    assert abs(pa - pb).max() <= 1e-4, text
    # an evaluated line keeps its comments: rs274 gives the operator the same messages
    messages = [[c.args for c in r.commands if c.name == "MESSAGE"] for r in (a, b)]
    assert len(messages[0]) == 3 and messages[0] == messages[1]
