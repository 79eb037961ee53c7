"""The reader's options from outside the program, through the library and the command
line: --subroutine-path, --var-file, --tool-table, --start; the warnings they silence."""

import numpy as np
from click.testing import CliRunner

from jerkpost.postproc.api import read_program_input
from jerkpost.postproc.cli import main
from jerkpost.postproc.gcode.reader import ReadOptions

LIMITS = ["--jx", "500", "--jy", "500", "--jz", "500"]


def test_subroutine_path_var_file_and_tool_table(tmp_path):
    subs = tmp_path / "lib"
    subs.mkdir()
    (subs / "step.ngc").write_text("o<step> sub\nG91 G1 X#1 F600\nG90\no<step> endsub\n")
    var = tmp_path / "m.var"
    var.write_text("5161 10.0\n5162 0.0\n5163 5.0\n5241 100.0\n")
    tbl = tmp_path / "t.tbl"
    tbl.write_text("T3 P3 D6 Z2.5 ;drill\n")
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z0\no<step> call [2]\nG28\nG55 G0 X0\nT3 M6 G43\nG0 Z0\nM2\n")
    opts = ReadOptions(subroutine_path=(str(subs),), var_file=str(var), tool_table=str(tbl))
    p = read_program_input(prog, reader_options=opts)
    ends = [list(map(float, m.end)) for m in p.motions]
    assert ends[1] == [2.0, 0.0, 0.0]  # the subroutine file ran
    assert ends[-3] == [10.0, 0.0, 5.0]  # G28 to #5161-#5163 (machine)
    assert ends[-2] == [100.0, 0.0, 5.0]  # G55 X0 at #5241
    assert ends[-1] == [100.0, 0.0, 2.5]  # Z0 with tool 3's length
    assert p.warnings == ()
    bare = read_program_input(prog, reader_options=ReadOptions(subroutine_path=(str(subs),)))
    text = "\n".join(bare.warnings)
    assert "--var-file" in text and "--tool-table" in text and "p.ngc:4:" in text


def test_cli_start_and_warnings(tmp_path):
    prog = tmp_path / "p.ngc"
    prog.write_text("G1 X10 F600\nM2\n")
    out = tmp_path / "o.csv"
    r = CliRunner().invoke(main, [str(prog), "-o", str(out), *LIMITS], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert r.output.count("--start X Y Z sets it") == 1
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.allclose(rows[0, 1:4], 0.0)
    r = CliRunner().invoke(main, [str(prog), "-o", str(out), *LIMITS, "--start", "2", "1", "3"],
                           catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert "--start X Y Z sets it" not in r.output
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.allclose(rows[0, 1:4], [2.0, 1.0, 3.0]) and np.allclose(rows[-1, 1:4], [10.0, 1.0, 3.0])


def test_cli_missing_subroutine_is_exit_2(tmp_path):
    prog = tmp_path / "p.ngc"
    prog.write_text("G21\no<nowhere> call\nM2\n")
    r = CliRunner().invoke(main, [str(prog), "-o", str(tmp_path / "o.ngc"), *LIMITS,
                                  "--subroutine-path", str(tmp_path)])
    assert r.exit_code == 2
    assert f"{prog}:2: o<nowhere> call" in r.output and "Traceback" not in r.output
    assert not (tmp_path / "o.ngc").exists()
