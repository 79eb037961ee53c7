"""The command line: exit codes, messages, atomic writes, determinism, batch, pipes.

The programs here are straight lines so that planning is quick; the golden tests run
the curved programs.
"""

from tests.helpers.repo import REPO as REPO_PATH
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from jerkpost.planner.tolerances import LIMIT_RTOL
from jerkpost.postproc.cli import main

LINE = "G21 G90\nG0 X0 Y0\nG1 X10 Y5 F600\nG1 X20 Y10 F300\nM2\n"
BAD = "G21 G90\nG0 X0 Y0\nG1 X10 A1 F600\nM2\n"
LIMITS = ["--jx", "500", "--jy", "500", "--jz", "500"]
REPO = str(REPO_PATH)


@pytest.fixture
def prog(tmp_path):
    p = tmp_path / "part.ngc"
    p.write_text(LINE)
    return p


def _run(args, input=None):
    return CliRunner().invoke(main, [str(a) for a in args], input=input, catch_exceptions=False)


def test_gcode_output_report_and_summary(prog, tmp_path):
    out, rep = tmp_path / "o" / "out.ngc", tmp_path / "o" / "r.json"
    r = _run([prog, "-o", out, *LIMITS, "--report", rep])
    assert r.exit_code == 0, r.output
    text = out.read_text().splitlines()
    src = LINE.splitlines()
    assert text[0] == src[0] and text[1] == src[1] and text[-1] == "M2"
    assert text[2].startswith("G1 X10 Y5 F")
    report = json.loads(rep.read_text())
    assert report["cycle_time"]["planned_s"] > report["cycle_time"]["programmed_s"] > 0
    assert report["axes"]["X"]["jerk_ratio"] <= 1 + LIMIT_RTOL
    assert "planned" in r.stderr  # the human summary


def test_quiet_prints_nothing(prog, tmp_path):
    r = _run([prog, "-o", tmp_path / "o.ngc", *LIMITS, "--quiet"])
    assert r.exit_code == 0 and r.stderr == "" and r.stdout == ""


@pytest.mark.slow  # up to 1.8 s (measured 2026-12-21, full suite on 2 cores)
def test_format_from_suffix_and_override(prog, tmp_path):
    assert _run([prog, "-o", tmp_path / "s.csv", *LIMITS, "-q"]).exit_code == 0
    assert (tmp_path / "s.csv").read_text().startswith("t,x,y,z\n")
    assert _run([prog, "-o", tmp_path / "s.npy", *LIMITS, "-q", "--columns", "velocity,line"]).exit_code == 0
    arr = np.load(tmp_path / "s.npy")
    assert arr.dtype.names == ("t", "x", "y", "z", "vx", "vy", "vz", "line")
    assert _run([prog, "-o", tmp_path / "s.txt", *LIMITS, "-q", "--format", "csv"]).exit_code == 0
    assert (tmp_path / "s.txt").read_text().startswith("t,x,y,z\n")
    r = _run([prog, "-o", tmp_path / "s.txt", *LIMITS])
    assert r.exit_code == 2 and "cannot tell the output format" in r.stderr


def test_bad_gcode_is_exit_2_with_file_and_line(tmp_path):
    p = tmp_path / "bad.ngc"
    p.write_text(BAD)
    r = _run([p, "-o", tmp_path / "o.ngc", *LIMITS])
    assert r.exit_code == 2
    assert r.stderr.startswith(f"{p}:3: ")
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "o.ngc").exists()


def test_missing_jerk_limit_names_the_line(prog, tmp_path):
    r = _run([prog, "-o", tmp_path / "o.ngc", "--jx", "500"])
    assert r.exit_code == 2
    assert r.stderr.startswith(f"{prog}:3: ") and "no jerk limit" in r.stderr and "Y" in r.stderr


@pytest.mark.parametrize("value", ["0", "-5", "nan", "inf", "fast"])
def test_bad_limit_option_is_usage_error(prog, tmp_path, value):
    r = _run([prog, "-o", tmp_path / "o.ngc", "--jx", value, "--jy", "500"])
    assert r.exit_code == 2 and "--jx" in r.stderr


def test_machine_profile_and_override(prog, tmp_path):
    rep = tmp_path / "r.json"
    r = _run([prog, "-o", tmp_path / "o.ngc", "--machine", "linuxcnc_scurve", "--jy", "777", "-q", "--report", rep])
    assert r.exit_code == 0, r.stderr
    report = json.loads(rep.read_text())
    assert report["machine"] == "LinuxCNC S-curve sample configuration"
    assert report["axes"]["Y"]["jerk_limit"] == 777 and report["axes"]["X"]["jerk_limit"] == 10000
    bad = tmp_path / "m.toml"
    bad.write_text('name = "m"\n[units]\nlength = "mm"\n[axis.x]\njerk = -1\n')
    r = _run([prog, "-o", tmp_path / "o2.ngc", "--machine", bad])
    assert r.exit_code == 2 and r.stderr.startswith(f"{bad}:5: axis.x.jerk = -1")


def test_out_equal_to_in_is_refused(prog):
    before = prog.read_bytes()
    r = _run([prog, "-o", prog, *LIMITS])
    assert r.exit_code == 2 and "is the input file" in r.stderr
    assert prog.read_bytes() == before


@pytest.mark.slow  # up to 1.2 s (measured 2026-12-21, full suite on 2 cores)
def test_failure_leaves_existing_output_untouched_and_no_temp_files(prog, tmp_path, monkeypatch):
    out = tmp_path / "out.ngc"
    out.write_text("precious\n")
    import jerkpost.postproc.output.gcode_writer as gw

    def broken(job, f, mode="blocks"):
        f.write("partial output")
        raise RuntimeError("disk on fire")

    monkeypatch.setattr(gw, "write_gcode", broken)
    r = _run([prog, "-o", out, *LIMITS])
    assert r.exit_code == 1
    assert "internal error: RuntimeError: disk on fire" in r.stderr and "Traceback" not in r.stderr
    assert out.read_text() == "precious\n"
    assert sorted(os.listdir(tmp_path)) == ["out.ngc", "part.ngc"]
    r = _run([prog, "-o", out, *LIMITS, "--debug"])
    assert r.exit_code == 1 and "Traceback" in r.stderr


def test_report_failure_leaves_no_main_output(prog, tmp_path, monkeypatch):
    import jerkpost.postproc.output.report as rp

    monkeypatch.setattr(rp, "write_report", lambda rep, f: (_ for _ in ()).throw(ValueError("boom")))
    r = _run([prog, "-o", tmp_path / "o.ngc", *LIMITS, "--report", tmp_path / "r.json"])
    assert r.exit_code == 1
    assert sorted(os.listdir(tmp_path)) == ["part.ngc"]


@pytest.mark.parametrize("suffix", [".ngc", ".csv", ".npy"])
@pytest.mark.slow  # up to 1.1 s (measured 2026-12-21, full suite on 2 cores)
def test_byte_identical_outputs(prog, tmp_path, suffix):
    a, b = tmp_path / f"a{suffix}", tmp_path / f"b{suffix}"
    ra, rb = tmp_path / "a.json", tmp_path / "b.json"
    assert _run([prog, "-o", a, *LIMITS, "-q", "--report", ra]).exit_code == 0
    assert _run([prog, "-o", b, *LIMITS, "-q", "--report", rb]).exit_code == 0
    assert a.read_bytes() == b.read_bytes()
    assert ra.read_bytes() == rb.read_bytes()


def test_stdin_to_stdout(tmp_path):
    r = CliRunner().invoke(main, ["-", "-o", "-", *LIMITS, "-q"], input=LINE)
    assert r.exit_code == 0, r.stderr
    assert r.stdout.splitlines()[2].startswith("G1 X10 Y5 F")
    r = CliRunner().invoke(main, ["-", "-o", "-", "--format", "csv", *LIMITS, "-q"], input=LINE)
    assert r.stdout.startswith("t,x,y,z\n")
    r = CliRunner().invoke(main, ["-", "-o", "-", *LIMITS], input=BAD)
    assert r.exit_code == 2 and r.stderr.startswith("<stdin>:3: ")


def test_usage_errors_are_exit_2(prog, tmp_path):
    assert _run([prog, *LIMITS]).exit_code == 2  # no -o
    assert _run([prog, prog, "-o", tmp_path / "x.ngc"]).exit_code == 2  # several inputs need --out-dir
    assert _run(["--no-such-option"]).exit_code == 2
    r = _run([tmp_path / "missing.ngc", "-o", tmp_path / "x.ngc", *LIMITS])
    assert r.exit_code == 2 and "missing.ngc: no such file" in r.stderr
    # a directory exists: it is named as what it is, not as missing
    r = _run([tmp_path, "-o", tmp_path / "x.ngc", *LIMITS])
    assert r.exit_code == 2 and f"{tmp_path}: is a directory, not a G-code program" in r.stderr
    assert not (tmp_path / "x.ngc").exists()


def test_batch_with_one_bad_file(tmp_path):
    good1, good2, bad = tmp_path / "a.ngc", tmp_path / "b.nc", tmp_path / "c.ngc"
    good1.write_text(LINE)
    good2.write_text(LINE.replace("F600", "F900"))
    bad.write_text(BAD)
    out = tmp_path / "out"
    r = _run([good1, bad, good2, "--out-dir", out, *LIMITS, "--jobs", "2"])
    assert r.exit_code == 2
    lines = r.stdout.splitlines()
    assert lines[0].startswith(f"ok     {good1}") and lines[2].startswith(f"ok     {good2}")
    assert lines[1].startswith(f"FAILED {bad}: {bad}:3: ")
    assert sorted(os.listdir(out)) == ["a.json", "a.ngc", "b.json", "b.nc"]
    assert "2 of 3 programs re-timed" in r.stderr


def test_batch_all_good_exit_0_and_format(tmp_path):
    a = tmp_path / "a.ngc"
    a.write_text(LINE)
    r = _run([a, "--out-dir", tmp_path / "o", "--format", "npy", *LIMITS])
    assert r.exit_code == 0 and "1 of 1 programs re-timed" in r.stderr
    assert sorted(os.listdir(tmp_path / "o")) == ["a.json", "a.npy"]
    r = _run([a, "--out-dir", tmp_path / "q", "--format", "npy", *LIMITS, "-q"])
    assert r.exit_code == 0 and r.stderr == ""  # -q: nothing when every file succeeded


def test_verify_subcommand_is_registered():
    r = _run(["--help"])
    assert "verify" in r.output and "run" in r.output


@pytest.mark.parametrize("extra", [["--report", "{out}"], ["--report", "{d}/r.json", "--plot", "{d}/r.json"]])
def test_two_outputs_on_one_path_are_refused(prog, tmp_path, extra):
    # the report written over the G-code (exit 0, the G-code gone) before
    out = tmp_path / "same.ngc"
    r = _run([prog, "-o", out, *LIMITS, *[a.format(out=out, d=tmp_path) for a in extra]])
    assert r.exit_code == 2 and "are the same file" in r.output, r.output
    assert not out.exists() and not (tmp_path / "r.json").exists()


def test_a_batch_whose_reports_would_collide_is_refused(tmp_path):
    # a.ngc and a.tap both write DIR/a.json: the first report was replaced by the second
    for name in ("a.ngc", "a.tap"):
        (tmp_path / name).write_text(LINE)
    r = _run([tmp_path / "a.ngc", tmp_path / "a.tap", "--out-dir", tmp_path / "o", *LIMITS])
    assert r.exit_code == 2 and "would both write" in r.output and "a.json" in r.output
    assert not (tmp_path / "o" / "a.ngc").exists()


@pytest.mark.parametrize("args", [["-o", "-", *LIMITS, "--format", "csv", "-q"], ["--machine", "linuxcnc_scurve"]],
                         ids=["run", "filter"])
def test_a_full_or_closed_stdout_is_one_line_and_exit_1(prog, args):
    """A stdout that is full, or closed by its reader (``| head``), was an internal error
    ("this is a bug"; the filter printed a traceback)."""
    command = ["filter"] if "--machine" in args else []
    run = [sys.executable, "-m", "jerkpost.postproc.cli", *command, str(prog), *args]
    with open("/dev/full", "wb") as full:
        p = subprocess.run(run, stdout=full, stderr=subprocess.PIPE, text=True, cwd=REPO, timeout=300)
    assert p.returncode == 1 and "stdout: cannot write: No space left on device" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and "this is a bug" not in p.stderr
    p = subprocess.Popen(run, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO)
    p.stdout.close()  # the reader is gone before anything was written
    err = p.stderr.read()
    assert p.wait(timeout=300) == 1 and "the reader closed the pipe" in err, err
    assert "Traceback" not in err and "this is a bug" not in err


def test_a_period_shorter_than_the_self_check_can_check_is_a_usage_error(prog, tmp_path):
    r = _run([prog, "-o", tmp_path / "o.csv", *LIMITS, "--period", "1e-7"])
    assert r.exit_code == 2 and "--period" in r.output and "1e-06 s" in r.output
    assert not (tmp_path / "o.csv").exists()


def test_columns_are_for_streams_and_all_combines(prog, tmp_path):
    # --columns with G-code output was ignored in silence; "all,line" was refused
    r = _run([prog, "-o", tmp_path / "o.ngc", *LIMITS, "--columns", "all"])
    assert r.exit_code == 2 and "--columns is for csv/npy streams" in r.output
    r = _run([prog, "-o", tmp_path / "o.csv", *LIMITS, "--columns", "all,line", "-q"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "o.csv").read_text().splitlines()[0] == "t,x,y,z,vx,vy,vz,ax,ay,az,jx,jy,jz,line"


def test_a_latin1_program_keeps_its_bytes(tmp_path):
    """A program that is not UTF-8 is read as Latin-1 and written back in it: its
    comments keep their bytes (found by a sweep: they came back as UTF-8), from a file
    and from stdin."""
    data = b"G21 G90\nG0 X0 Y0\nG1 X10 F600 (Durchmesser \xd86)\nG1 Y10 (Gr\xfc\xdfe)\nM2\n"
    src = tmp_path / "lat.ngc"
    src.write_bytes(data)
    out = tmp_path / "out.ngc"
    assert _run([src, "-o", out, *LIMITS, "-q"]).exit_code == 0
    p = subprocess.run([sys.executable, "-m", "jerkpost.postproc.cli", "-", "-o", "-", *LIMITS, "-q"], input=data,
                       capture_output=True, cwd=REPO, timeout=300)
    assert p.returncode == 0, p.stderr
    for written in (out.read_bytes(), p.stdout):
        lines, given = written.split(b"\n"), data.split(b"\n")
        assert len(lines) == len(given)
        changed = [(a, b) for a, b in zip(given, lines) if a != b]
        assert [b.split(b"F")[0] for _, b in changed] == [b"G1 X10 "]  # only the F word changed
        assert lines[3] == given[3] and lines[2].endswith(b"(Durchmesser \xd86)")


@pytest.mark.parametrize("suffix", [".ngc", ".csv"])
def test_a_plan_of_centuries_is_refused_before_it_is_sampled(prog, tmp_path, suffix):
    # --vx 1e-9 plans the 11 mm line to last 317 years: 1e13 samples to write and check
    out = tmp_path / f"out{suffix}"
    r = _run([prog, "-o", out, *LIMITS, "--vx", "1e-9"])
    assert r.exit_code == 2, r.output
    assert "part.ngc: the plan lasts" in r.output and "check the limits and the feeds" in r.output
    assert not out.exists() and not list(tmp_path.glob("*.tmp*"))


@pytest.mark.parametrize("text", ["%\n%\n", "G21 G90\nM2\n"])
def test_program_without_moves_writes_a_stream_that_verify_accepts(tmp_path, text):
    src = tmp_path / "none.ngc"
    src.write_text(text)
    out = tmp_path / "none.csv"
    r = _run([src, "-o", out, *LIMITS])
    assert r.exit_code == 0, r.output
    assert "warning: " in r.output and "none.ngc: the program has no moves" in r.output
    assert out.read_text().splitlines() == ["t,x,y,z", "0,0,0,0"]
    r = _run(["verify", out, "--program", src, *LIMITS])
    assert r.exit_code == 0, r.output
    assert "every limit holds" in r.output


@pytest.mark.slow  # up to 2.6 s (measured 2026-12-21, full suite on 2 cores)
def test_console_script_in_a_pipe_has_no_progress_bar(prog, tmp_path):
    p = subprocess.run([sys.executable, "-m", "jerkpost.postproc.cli", str(prog), "-o", str(tmp_path / "o.ngc"), *LIMITS],
                       capture_output=True, text=True, cwd=REPO, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "planning" not in p.stderr and "planned" in p.stderr


@pytest.mark.slow  # four start-ups of the command, about 0.6 s each
def test_console_script_keeps_the_status_and_every_byte_it_prints(prog, tmp_path):
    """The console script leaves the process without Python's teardown (cli.console):
    the exit status is still the command's, and what it printed reaches the pipes whole
    (the help text ends with its last option; the re-timed file is complete)."""
    def run(*args):
        return subprocess.run([sys.executable, "-m", "jerkpost.postproc.cli", *map(str, args)], capture_output=True,
                              text=True, cwd=REPO, timeout=300)

    ok = run(prog, "-o", tmp_path / "o.ngc", *LIMITS)
    assert ok.returncode == 0 and ok.stderr.startswith(f"{prog}: planned")
    assert (tmp_path / "o.ngc").read_text().rstrip().endswith("M2")
    helped = run("run", "--help")
    assert helped.returncode == 0 and helped.stdout.rstrip().endswith("Show this message and exit.")
    bad = run(tmp_path / "missing.ngc", "-o", tmp_path / "m.ngc", *LIMITS)
    assert bad.returncode == 2 and bad.stderr.strip() == f"{tmp_path / 'missing.ngc'}: no such file"
    usage = run(prog, "-o", tmp_path / "u.ngc", "--bogus")
    assert usage.returncode == 2 and "No such option '--bogus'" in usage.stderr


def test_planner_failure_is_internal_error_naming_the_segment(prog, tmp_path, monkeypatch):
    import jerkpost.planner.engines as engines

    def failing(path, limits, constraints, engine="auto"):
        raise RuntimeError("LP infeasible")

    monkeypatch.setattr(engines, "plan_segment", failing)
    r = _run([prog, "-o", tmp_path / "o.ngc", *LIMITS])
    assert r.exit_code == 1
    assert f"planning the feed segment at {prog}:3 failed: RuntimeError: LP infeasible" in r.stderr
    assert not (tmp_path / "o.ngc").exists()


def test_forced_exact_engine_without_plan_is_exit_2(prog, tmp_path):
    r = _run([prog, "-o", tmp_path / "o.ngc", *LIMITS, "--planner", "exact"])
    assert r.exit_code == 2
    assert r.stderr.startswith(f"{prog}:3: cannot plan the segment starting here: exact engine")


def test_stream_refusal_comes_before_planning(tmp_path, monkeypatch):
    """A program that cannot be streamed is refused after reading, without planning:
    the refusal names the opaque line even if the planner would fail first."""
    import jerkpost.planner.engines

    def boom(*a, **kw):
        raise AssertionError("the planner ran before the stream refusal")

    monkeypatch.setattr(jerkpost.planner.engines, "plan_segment", boom)
    src = tmp_path / "probe.ngc"
    src.write_text("G21 G90\nG0 X0 Y0\nG1 X10 Y5 F600\nG38.2 Z-5 F100\nM2\n")
    r = _run([src, "-o", tmp_path / "out.csv", *LIMITS, "-q"])
    assert r.exit_code == 2
    assert "probe.ngc:4: cannot write a stream" in r.output
    assert not (tmp_path / "out.csv").exists()


_IMPORTED = """
import sys
from jerkpost.postproc.cli import main
try:
    main(sys.argv[1:])
except SystemExit as e:
    assert not e.code, e.code
print(" ".join(m for m in ("numba", "scipy.interpolate", "scipy.optimize") if m in sys.modules))
"""


@pytest.mark.parametrize("program, absent", [
    # straight moves (no corner to blend): no compiled planner
    ("G21 G90\nG0 X0 Y0\nG1 X100 F6000\nG0 Z5\nM2\n", ("numba", "scipy.interpolate", "scipy.optimize")),
    ("G21 G90\nG0 X0 Y0\nG2 X10 Y0 I5 J0 F600\nM2\n", ("scipy.interpolate", "scipy.optimize")),
])
def test_start_up_imports_only_what_the_program_needs(tmp_path, program, absent):
    """Start-up is most of a small program's wall time: a program of straight moves
    never imports numba (about 0.8 s with its registries), and a curved one never
    imports scipy.interpolate (0.3 s with scipy.optimize under it)."""
    p = tmp_path / "p.ngc"
    p.write_text(program)
    r = subprocess.run([sys.executable, "-c", _IMPORTED, str(p), "-o", str(tmp_path / "o.ngc"), *LIMITS, "-q"],
                       capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 0, r.stderr
    loaded = r.stdout.split()
    assert not set(absent) & set(loaded), loaded
