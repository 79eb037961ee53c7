"""Faults: a plan that breaks a limit, a full disk, a folder that disappears, a worker
killed, SIGINT / SIGTERM.  Each leaves no partial output, an existing output untouched,
one clear line on stderr and a non-zero exit status; a batch goes on with the other files.

The command runs in a child process (tests/helpers/programs.py) so that it can be
limited, signalled and watched; the corrupted plan runs in this process.
"""

from __future__ import annotations

import os
import resource
import shutil
import signal
import subprocess

import pytest
from click.testing import CliRunner

from jerkpost.postproc.cli import main
from tests.helpers.plans import make_plans_jump
from tests.helpers.programs import (
    JERK_ONLY, children, long_dwell, open_files, start_cli, temp_files, wait_for, wavy_passes,
)

PRECIOUS = "precious output of an earlier run\n"
MACHINE = ["--machine", "linuxcnc_scurve"]


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


def _finish(proc, timeout=300):
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def _temp_appears(folder, name):
    return lambda: [p for p in temp_files(folder) if p.startswith(f".{name}.")]


# ----------------------------------------------------------------------------------
# a corrupted plan: the self-check refuses to write it
# ----------------------------------------------------------------------------------
@pytest.fixture
def corrupted(monkeypatch):
    """Every planned segment jumps by 0.1 mm along its path half-way through."""
    make_plans_jump(monkeypatch, 0.1)


@pytest.mark.parametrize("name, extra", [("out.npy", []), ("out.csv", []), ("out.txt", ["--format", "hal"]),
                                         ("out.ngc", ["--mode", "inverse-time"]), ("out.ngc", [])])
def test_a_plan_that_jumps_is_never_written(tmp_path, corrupted, name, extra):
    src = tmp_path / "part.ngc"
    src.write_text("G21 G90\nG0 X0 Y0\nG1 X10 Y5 F6000\nM2\n")
    out, rep = tmp_path / name, tmp_path / "r.json"
    out.write_text(PRECIOUS)
    r = CliRunner().invoke(main, [str(src), "-o", str(out), "--report", str(rep), *JERK_ONLY, *extra])
    assert r.exit_code == 1, r.output
    line = _one_line(r.stderr)
    assert line.startswith(f"jerkpost: internal error: {src}:3: the ")
    assert "breaks the X jerk limit" in line or "breaks the Y jerk limit" in line
    assert "nothing was written" in line
    assert out.read_text() == PRECIOUS
    assert sorted(os.listdir(tmp_path)) == sorted(["part.ngc", name])


# ----------------------------------------------------------------------------------
# a full disk: a file-size limit, a small tmpfs
# ----------------------------------------------------------------------------------
def _fsize_limit(nbytes):
    def limit():
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))

    return limit


@pytest.mark.slow
def test_file_size_limit(tmp_path):
    (tmp_path / "p.ngc").write_text(long_dwell(5.0))
    out = tmp_path / "out.csv"
    out.write_text(PRECIOUS)
    proc = start_cli(["p.ngc", "-o", out, *JERK_ONLY], tmp_path, preexec_fn=_fsize_limit(64 * 1024))
    status, _, err = _finish(proc)
    assert status == 1
    assert _one_line(err) == f"jerkpost: {out}: cannot write: the file is larger than the file-size limit (ulimit -f)"
    assert out.read_text() == PRECIOUS and temp_files(tmp_path) == []


def _mount_tmpfs(folder, size):
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)],
                          capture_output=True).returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if not _mount_tmpfs(disk, "64k"):
        pytest.skip("mounting a tmpfs needs root (the file-size-limit test covers a full disk without it)")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


@pytest.mark.slow
def test_full_disk(tmp_path, small_disk):
    (tmp_path / "p.ngc").write_text(long_dwell(5.0))
    out = small_disk / "out.csv"
    out.write_text(PRECIOUS)
    proc = start_cli(["p.ngc", "-o", out, *JERK_ONLY], tmp_path)
    status, _, err = _finish(proc)
    assert status == 1
    assert _one_line(err) == f"jerkpost: {out}: cannot write: No space left on device"
    assert out.read_text() == PRECIOUS and temp_files(small_disk) == []


# ----------------------------------------------------------------------------------
# an output folder that disappears
# ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_output_folder_removed_while_writing(tmp_path):
    (tmp_path / "p.ngc").write_text(long_dwell())
    folder = tmp_path / "out"
    folder.mkdir()
    proc = start_cli(["p.ngc", "-o", folder / "s.csv", *JERK_ONLY], tmp_path)
    wait_for(_temp_appears(folder, "s.csv"), proc=proc)
    shutil.rmtree(folder)
    status, _, err = _finish(proc)
    assert status == 1
    assert _one_line(err) == (f"jerkpost: {folder / 's.csv'}: cannot write: the output folder {folder} "
                              f"disappeared during the run")
    assert not folder.exists()


@pytest.mark.slow
def test_report_folder_removed_leaves_the_main_output_untouched(tmp_path):
    """All or nothing: the stream is complete when the report's folder is found gone,
    and it is not renamed into place either."""
    (tmp_path / "p.ngc").write_text(long_dwell())
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    out = a / "s.csv"
    out.write_text(PRECIOUS)
    proc = start_cli(["p.ngc", "-o", out, "--report", b / "r.json", *JERK_ONLY], tmp_path)
    wait_for(_temp_appears(a, "s.csv"), proc=proc)
    shutil.rmtree(b)
    status, _, err = _finish(proc)
    assert status == 1
    assert "disappeared during the run" in _one_line(err) and str(b) in err
    assert out.read_text() == PRECIOUS and temp_files(a) == [] and not b.exists()


# ----------------------------------------------------------------------------------
# a worker killed during --jobs
# ----------------------------------------------------------------------------------
@pytest.mark.slow
def test_worker_killed_while_planning(tmp_path):
    (tmp_path / "p.ngc").write_text(wavy_passes(passes=6, blocks=200))  # workers start
    out = tmp_path / "out.ngc"
    out.write_text(PRECIOUS)
    proc = start_cli(["p.ngc", "-o", out, *MACHINE, "--jobs", "2"], tmp_path)
    victim = wait_for(lambda: children(proc.pid), proc=proc)[0]
    os.kill(victim, signal.SIGKILL)
    status, _, err = _finish(proc)
    assert status == 1
    line = _one_line(err)
    assert line.startswith("jerkpost: planning the feed segment at p.ngc:")
    assert "the worker process planning it died" in line and line.endswith("nothing was written")
    assert out.read_text() == PRECIOUS and temp_files(tmp_path) == []
    assert not children(proc.pid)


@pytest.mark.slow
def test_batch_goes_on_when_a_worker_is_killed(tmp_path):
    """The worker writing the long stream is killed: that file fails (its temporary
    file removed), the files before and after it are re-timed."""
    for name in ("a", "c"):
        (tmp_path / f"{name}.ngc").write_text("G21 G90\nG0 X0 Y0\nG1 X10 Y5 F6000\nM2\n")
    (tmp_path / "long.ngc").write_text(long_dwell())
    outdir = tmp_path / "o"
    proc = start_cli(["a.ngc", "long.ngc", "c.ngc", "--out-dir", outdir, "--format", "csv", *JERK_ONLY,
                      "--jobs", "2"], tmp_path)

    def writer_of_long():
        for pid in children(proc.pid):
            if any(os.path.basename(f).startswith(".long.csv.") for f in open_files(pid)):
                return pid

    os.kill(wait_for(writer_of_long, proc=proc), signal.SIGKILL)
    status, out, err = _finish(proc)
    assert status == 1
    lines = out.splitlines()
    assert lines[0].startswith("ok     a.ngc") and lines[2].startswith("ok     c.ngc")
    assert lines[1].startswith("ERROR  long.ngc: the worker process re-timing it died")
    assert err.splitlines()[-1] == "2 of 3 programs re-timed; failed: long.ngc"
    assert sorted(os.listdir(outdir)) == ["a.csv", "a.json", "c.csv", "c.json"]


# ----------------------------------------------------------------------------------
# SIGINT / SIGTERM
# ----------------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_while_writing(tmp_path, sig, status):
    (tmp_path / "p.ngc").write_text(long_dwell())
    out = tmp_path / "s.csv"
    out.write_text(PRECIOUS)
    proc = start_cli(["p.ngc", "-o", out, *JERK_ONLY], tmp_path)
    wait_for(_temp_appears(tmp_path, "s.csv"), proc=proc)
    proc.send_signal(sig)
    code, _, err = _finish(proc)
    assert code == status
    assert _one_line(err) == f"jerkpost: interrupted by {signal.Signals(sig).name}: stopped, temporary files removed"
    assert out.read_text() == PRECIOUS and temp_files(tmp_path) == []


@pytest.mark.slow
def test_sigterm_while_planning_with_workers(tmp_path):
    (tmp_path / "p.ngc").write_text(wavy_passes(passes=6, blocks=200))  # workers start
    out = tmp_path / "out.ngc"
    out.write_text(PRECIOUS)
    proc = start_cli(["p.ngc", "-o", out, *MACHINE, "--jobs", "2"], tmp_path)
    workers = wait_for(lambda: children(proc.pid), proc=proc)
    proc.send_signal(signal.SIGTERM)
    code, _, err = _finish(proc, timeout=60)
    assert code == 143 and "interrupted by SIGTERM" in _one_line(err)
    assert out.read_text() == PRECIOUS and temp_files(tmp_path) == []
    for w in workers:  # no worker is left running
        assert not os.path.exists(f"/proc/{w}") or "zombie" in open(f"/proc/{w}/status").read()


@pytest.mark.slow
def test_sigterm_stops_a_batch_and_its_workers(tmp_path):
    (tmp_path / "a.ngc").write_text("G21 G90\nG0 X0 Y0\nG1 X10 Y5 F6000\nM2\n")
    (tmp_path / "long.ngc").write_text(long_dwell())
    outdir = tmp_path / "o"
    proc = start_cli(["long.ngc", "a.ngc", "--out-dir", outdir, "--format", "csv", *JERK_ONLY, "--jobs", "2"],
                     tmp_path)
    wait_for(lambda: outdir.is_dir() and _temp_appears(outdir, "long.csv")(), proc=proc)
    workers = children(proc.pid)
    proc.send_signal(signal.SIGTERM)
    code, _, err = _finish(proc, timeout=60)
    assert code == 143 and err.splitlines()[-1].startswith("jerkpost: interrupted by SIGTERM")
    assert temp_files(outdir) == [] and "long.csv" not in os.listdir(outdir)
    for w in workers:
        assert not os.path.exists(f"/proc/{w}") or "zombie" in open(f"/proc/{w}/status").read()
