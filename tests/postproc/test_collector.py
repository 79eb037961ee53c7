"""jerkpost.postproc.collector: the garbage collector paused for a phase, restored after."""

from __future__ import annotations

import gc

import pytest

from jerkpost.postproc import collector
from jerkpost.postproc.gcode.reader import read_program


def test_paused_inside_restored_after_also_on_an_error():
    assert gc.isenabled()
    with collector.paused():
        assert not gc.isenabled()
    assert gc.isenabled()
    with pytest.raises(ZeroDivisionError):
        with collector.paused():
            1 / 0
    assert gc.isenabled()


def test_a_collector_disabled_before_stays_disabled():
    gc.disable()
    try:
        with collector.paused():
            pass
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_reading_bad_gcode_leaves_the_collector_on():
    with pytest.raises(Exception):
        read_program("G1 X1 F100\nG1 Q?\n", "bad.ngc")
    assert gc.isenabled()


def test_freeze_leaves_what_the_phase_made_out_of_later_collections_and_not_after_an_error():
    gc.collect()
    before = gc.get_freeze_count()
    try:
        with pytest.raises(ZeroDivisionError):
            with collector.paused(freeze=True):
                made = [[] for _ in range(100)]
                1 / 0
        assert gc.isenabled() and gc.get_freeze_count() == before  # no freeze after an error
        with collector.paused(freeze=True):
            made = [[] for _ in range(100)]
            assert not gc.isenabled()
        assert gc.isenabled()
        assert gc.get_freeze_count() >= before + len(made)
    finally:
        gc.unfreeze()


def test_the_command_line_freezes_the_program_it_read(tmp_path, monkeypatch):
    from jerkpost.postproc import cli

    calls = []
    real = collector.paused

    def spy(freeze=False):
        calls.append(freeze)
        return real(freeze)

    monkeypatch.setattr(collector, "paused", spy)
    src = tmp_path / "one.ngc"
    src.write_text("G21 G90\nG0 X0 Y0 Z0\nG1 X10 F600\nM2\n")
    src.with_name("two.ngc").write_text("G21 G90\nG0 X0 Y0 Z0\nG1 Y10 F600\nM2\n")
    try:
        from click.testing import CliRunner

        res = CliRunner().invoke(cli.main, [str(src), "-o", str(tmp_path / "out.ngc"), "--jx", "500", "--jy", "500",
                                            "--jz", "500"])
        assert res.exit_code == 0, res.output
        assert True in calls
        # a batch worker goes on to the next file: it never freezes
        calls.clear()
        res = CliRunner().invoke(cli.main, [str(src), str(src.with_name("two.ngc")), "--out-dir", str(tmp_path / "d"),
                                            "--jx", "500", "--jy", "500", "--jz", "500", "--jobs", "1"])
        assert res.exit_code == 0, res.output
        assert calls and True not in calls
    finally:
        gc.unfreeze()
