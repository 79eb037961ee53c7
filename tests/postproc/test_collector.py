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
