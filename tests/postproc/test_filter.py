"""``jerkpost filter``: LinuxCNC's [FILTER] protocol.

The protocol tests run the command as LinuxCNC does (``sh -c "PROGRAM 'FILE'"``,
nothing on stdin): the re-timed G-code on stdout, ``FILTER_PROGRESS=N`` on stderr, and
on any failure a non-zero exit, one line on stderr and nothing on stdout.

The end-to-end test (marked ``linuxcnc``) starts a headless LinuxCNC whose [FILTER]
runs jerkpost; its display program opens files with AXIS's own filter code
(tests/helpers/linuxcnc_display.py).  LinuxCNC must then run jerkpost's output, shown
by the file task loaded and by the commanded positions it recorded; a bad program must
give LinuxCNC the exit status and the one-line message, and no program.
"""

import re
import shlex
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

from jerkpost.postproc.cli import main
from tests.helpers.plans import make_plans_jump
from tests.helpers.realtime import SimAxis, jerkpost_command, need, read_recording, run_linuxcnc, sim_machine_ini
from tests.helpers.repo import FIXTURES
from tests.helpers.rs274 import canonical_path, near_distance, requires_rs274, run_rs274

PROGRAM = FIXTURES / "linuxcnc" / "short_3d.ngc"
BAD = FIXTURES / "linuxcnc" / "bad_arc.ngc"
MILL = FIXTURES / "linuxcnc" / "mill_mm.ini"
#: the filter as a machine's INI file would name it
FILTER = [*jerkpost_command(), "filter", "--machine"]


def _as_linuxcnc_runs_it(command: list, program) -> subprocess.CompletedProcess:
    """``sh -c "COMMAND 'FILE'"`` with nothing on stdin, as AXIS's filter_program runs it."""
    line = " ".join(shlex.quote(str(c)) for c in command) + " '%s'" % str(program).replace("'", "'\\''")
    return subprocess.run(["sh", "-c", line], stdin=subprocess.DEVNULL, capture_output=True, timeout=600)


def _progress(stderr: str):
    lines = stderr.splitlines()
    return [int(ln.split("=")[1]) for ln in lines if ln.startswith("FILTER_PROGRESS=")], \
        [ln for ln in lines if not ln.startswith("FILTER_PROGRESS=")]


@pytest.mark.slow
def test_filter_writes_the_retimed_program_and_its_progress(tmp_path):
    proc = _as_linuxcnc_runs_it([*FILTER, MILL], PROGRAM)
    assert proc.returncode == 0, proc.stderr
    progress, other = _progress(proc.stderr.decode())
    assert other == []
    assert progress[0] == 0 and progress[-1] == 100 and progress == sorted(set(progress)) and len(progress) > 3
    out = tmp_path / "run.ngc"
    r = CliRunner().invoke(main, [str(PROGRAM), "-o", str(out), "--machine", str(MILL), "-q"])
    assert r.exit_code == 0, r.output
    assert proc.stdout == out.read_bytes()  # what `jerkpost run` writes, byte for byte


def test_filter_writes_a_latin1_program_back_in_latin1(tmp_path):
    """The filter's G-code is what `jerkpost run` writes, in the program's own encoding
    (it wrote UTF-8 whatever the program's)."""
    src = tmp_path / "lat.ngc"
    src.write_bytes(b"G21 G90\nG0 X0 Y0\nG1 X10 F600 (Durchmesser \xd86)\nM2\n")
    proc = _as_linuxcnc_runs_it([*FILTER, MILL], src)
    assert proc.returncode == 0, proc.stderr
    out = tmp_path / "run.ngc"
    r = CliRunner().invoke(main, [str(src), "-o", str(out), "--machine", str(MILL), "-q"])
    assert r.exit_code == 0, r.output
    assert proc.stdout == out.read_bytes() and b"(Durchmesser \xd86)" in proc.stdout


@pytest.mark.parametrize("case, program, machine, status, message", [
    ("bad program", BAD, MILL, 2, r"bad_arc\.ngc:5: "),
    ("missing program", FIXTURES / "linuxcnc" / "nope.ngc", MILL, 2, r"nope\.ngc: no such file"),
    ("missing INI", PROGRAM, FIXTURES / "linuxcnc" / "nope.ini", 2, r"nope\.ini: machine profile not found"),
    ("no jerk for Z", PROGRAM, "NOJERK", 2, r"short_3d\.ngc:4: this move drives axis Z but no jerk limit"),
    ("bad INI value", PROGRAM, "BADVALUE", 2, r"machine\.ini:\d+: \[AXIS_Y\] MAX_ACCELERATION = -1 mm/s\^2 must be > 0"),
])
@pytest.mark.slow  # up to 1.2 s (measured 2026-12-21, full suite on 2 cores)
def test_a_failing_filter_writes_one_line_and_no_program(tmp_path, case, program, machine, status, message):
    if machine in ("NOJERK", "BADVALUE"):
        text = MILL.read_text()
        text = text.replace("MAX_JERK = 10000", "") if machine == "NOJERK" else \
            text.replace("MAX_ACCELERATION = 1000\nMAX_JERK = 20000\n\n[AXIS_Z]",
                         "MAX_ACCELERATION = -1\nMAX_JERK = 20000\n\n[AXIS_Z]")
        machine = tmp_path / "machine.ini"
        machine.write_text(text)
    proc = _as_linuxcnc_runs_it([*FILTER, machine], program)
    assert proc.returncode == status, (case, proc.stderr)
    assert proc.stdout == b""
    _, other = _progress(proc.stderr.decode())
    assert len(other) == 1 and re.search(message, other[0]), (case, other)


def test_filter_usage_error_is_one_line():
    proc = _as_linuxcnc_runs_it([*jerkpost_command(), "filter", "--bogus"], PROGRAM)
    assert proc.returncode == 2 and proc.stdout == b""
    assert proc.stderr.decode().strip().count("\n") == 0 and "no such option" in proc.stderr.decode().lower()


@pytest.mark.parametrize("mode", ["blocks", "inverse-time"])
def test_a_plan_that_breaks_a_limit_is_never_written(monkeypatch, mode):
    """The self-check runs before the first byte goes out: a plan whose motion jumps
    0.1 mm in one period is an internal error, one line naming the program line and the
    limit, no program."""
    make_plans_jump(monkeypatch, 0.1)
    r = CliRunner().invoke(main, ["filter", "--machine", str(MILL), "--mode", mode, str(PROGRAM)])
    assert r.exit_code == 1 and r.stdout == ""
    _, other = _progress(r.stderr)
    assert len(other) == 1 and "Traceback" not in r.stderr, other
    assert re.match(r"jerkpost filter: internal error: .*short_3d\.ngc:\d+: the (plan|inverse-time G-code) "
                    r"breaks the [XYZ] (velocity|acceleration|jerk) limit: .* nothing was written \(this is a bug\)$",
                    other[0]), other


def test_a_good_program_passes_the_self_check_with_its_peaks_at_the_limits():
    from jerkpost.postproc.cli import RunSettings, plan_job
    from jerkpost.postproc.verify import self_check

    settings = RunSettings(overrides={}, machine=str(MILL), tolerance=None, period=None, planner="auto",
                           chord_error=None, fmt="gcode", mode="blocks", columns=(), quiet=True, progress=False)
    job = plan_job(str(PROGRAM), settings)
    check = self_check.check_plan(job, job.options.period)
    assert check.ok and 0.9 < max(e.ratio for e in check.extremes) <= 1 + self_check.SELF_CHECK_ALLOWANCE


# ----------------------------------------------------------------------------------
# a headless LinuxCNC opens files through the filter
# ----------------------------------------------------------------------------------
AXES = {"X": SimAxis(100, 1000, 20000), "Y": SimAxis(100, 1000, 20000), "Z": SimAxis(50, 500, 10000)}


@pytest.fixture(scope="module")
def linuxcnc_session(tmp_path_factory):
    need("linuxcnc", "halcmd", "halsampler", paths=["/usr/bin/axis"])
    work = tmp_path_factory.mktemp("linuxcnc")
    ini = sim_machine_ini(work / "machine", AXES, "")
    command = " ".join(shlex.quote(c) for c in [*FILTER, str(ini)])
    ini.write_text(ini.read_text().replace("ngc = \n", f"ngc = {command}\n"))
    programs = [work / "bad.ngc", work / "part.ngc"]
    programs[0].write_bytes(BAD.read_bytes())
    # exact path (G61): LinuxCNC's own corner blending would cut corners by more than G64's P
    programs[1].write_text(PROGRAM.read_text().replace("G64 P0.01", "G61"))
    return ini, programs, run_linuxcnc(ini, programs, work)


@pytest.mark.linuxcnc
@pytest.mark.slow
@requires_rs274
def test_linuxcnc_runs_what_the_filter_wrote(linuxcnc_session):
    ini, programs, result = linuxcnc_session
    good = result["opened"][1]
    assert good["exit"] == 0 and good["stderr"] == "", result["log"]
    assert good["progress"][0] == 0 and good["progress"][-1] == 100
    # task loaded the filter's output, and that is jerkpost's re-timed program
    assert good["loaded"] == good["task_file"] == good["filtered"]
    direct = _as_linuxcnc_runs_it([*FILTER, ini], programs[1])
    filtered = open(good["filtered"], "rb").read()
    assert filtered == direct.stdout and filtered != programs[1].read_bytes()
    # the motion LinuxCNC commanded, every servo period: jerkpost's path at jerkpost's feeds
    rec = read_recording(good["record"])
    np.testing.assert_array_equal(rec[:, 0], np.arange(rec.shape[0]))
    pos = rec[:, 1:]
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.001
    feeds = [float(w[1:]) / 60 for ln in filtered.decode().splitlines() for w in ln.split() if w.startswith("F")]
    programmed = [float(w[1:]) / 60 for ln in programs[1].read_text().splitlines() for w in ln.split()
                  if w.startswith("F")]
    assert max(feeds) < max(programmed)  # jerkpost slowed the program down ...
    assert speed.max() <= max(feeds) * 1.001  # ... and LinuxCNC ran at jerkpost's feeds
    assert speed.max() > 0.9 * max(feeds)
    canon, _, _, _ = canonical_path(run_rs274(filtered.decode()))
    assert near_distance(pos, canon, 0.002).max() <= 0.001 + 1e-6  # nearest vertex of a 0.002 mm polyline
    np.testing.assert_allclose(pos[-1], canon[-1], atol=1e-6)


@pytest.mark.linuxcnc
@pytest.mark.slow
def test_linuxcnc_gets_the_failure_and_no_program(linuxcnc_session):
    _, programs, result = linuxcnc_session
    bad = result["opened"][0]
    assert bad["program"] == str(programs[0])
    assert bad["exit"] == 2
    lines = bad["stderr"].splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{programs[0]}:5: "), bad["stderr"]
    assert open(bad["filtered"], "rb").read() == b""  # no partial program
    assert "loaded" not in bad and bad["task_file"] == ""  # LinuxCNC opened nothing
