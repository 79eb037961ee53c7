"""Outputs all or none (postproc/output/commit.py): a failure before or during the commit
leaves every target as it was and no temporary or backup file behind."""

import errno
import os

import pytest

from jerkpost.postproc.output import commit
from jerkpost.postproc.output.commit import OutputError, OutputSet


def _write(outputs, path, text):
    with outputs.writing(str(path), binary=False) as f:
        f.write(text)


def test_commit_renames_everything_into_place(tmp_path):
    a, b = tmp_path / "a.ngc", tmp_path / "b.json"
    a.write_text("old a\n")
    with OutputSet() as out:
        _write(out, a, "new a\n")
        _write(out, b, "new b\n")
        assert a.read_text() == "old a\n" and not b.exists()  # nothing visible before the commit
        out.commit()
    assert a.read_text() == "new a\n" and b.read_text() == "new b\n"
    assert sorted(os.listdir(tmp_path)) == ["a.ngc", "b.json"]
    assert oct(a.stat().st_mode & 0o777) == "0o644"


def test_a_failure_before_the_commit_removes_the_temporary_files(tmp_path):
    a = tmp_path / "a.ngc"
    a.write_text("old a\n")
    with pytest.raises(RuntimeError):
        with OutputSet() as out:
            _write(out, a, "half")
            raise RuntimeError("planner on fire")
    assert a.read_text() == "old a\n" and os.listdir(tmp_path) == ["a.ngc"]


def test_a_rename_that_fails_puts_back_what_was_renamed(tmp_path, monkeypatch):
    a, b, c = tmp_path / "a.ngc", tmp_path / "b.json", tmp_path / "c.png"
    b.write_text("old b\n")
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(dst)
        if str(dst) == str(c) and os.path.basename(src).startswith(".c.png."):
            raise OSError(errno.EIO, "Input/output error")
        return real(src, dst)

    monkeypatch.setattr(commit.os, "replace", replace)
    with pytest.raises(OutputError, match=r"c\.png: cannot write: Input/output error"):
        with OutputSet() as out:
            for p in (a, b, c):
                _write(out, p, f"new {p.name}\n")
            out.commit()
    assert [os.path.basename(str(d)) for d in calls[:3]] == ["a.ngc", "b.json", "c.png"]
    assert not a.exists()  # there was none before
    assert b.read_text() == "old b\n"  # put back from its backup
    assert not c.exists()
    assert os.listdir(tmp_path) == ["b.json"]


def test_disk_faults_name_the_file(tmp_path, monkeypatch):
    target = tmp_path / "out.csv"

    class Full:
        def __init__(self, *a, **k):
            pass

        def __enter__(self):
            return self

        def __exit__(self, *a):
            return False

        def write(self, _):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    with OutputSet() as out:
        monkeypatch.setattr(out, "_open", lambda final, binary, encoding="utf-8": Full())
        with pytest.raises(OutputError, match=rf"^{target}: cannot write: No space left on device$"):
            _write(out, target, "x")
    gone = tmp_path / "gone" / "out.csv"
    with pytest.raises(OutputError, match=r"the output folder .*gone disappeared during the run"):
        with OutputSet() as out:
            _write(out, gone, "x")
