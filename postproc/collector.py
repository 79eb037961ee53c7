"""Python's cyclic garbage collector paused around a phase that makes many objects.

The reader makes several objects per block and every one of them lives on; the writer
makes a few per block while all of them exist.  Each collection the allocations trigger
walks the objects of its generation again, and with a program of 100,000 blocks in memory
they cost about a third of the read and of writing re-fed G-code (median CPU time of 5,
collector paused / running: read 0.94 / 1.38 s, write 0.68 / 0.99 s;
``benchmarks/bench_collector.py``, docs/results/planner.md).  Pausing is local: the collector is re-enabled as it was when the
phase ends, also on an error, and then collects whatever cycles the phase left.
"""

from __future__ import annotations

import gc
from contextlib import contextmanager


@contextmanager
def paused(freeze: bool = False):
    """Disable the cyclic collector for the ``with`` block (reference counting goes on).

    ``freeze``: when the block ends without an error, every object that exists then is
    moved to the collector's permanent generation (``gc.freeze``) before it is
    re-enabled, so that no later collection walks them again (objects are still freed
    when their last reference goes; only a reference cycle among them would now live
    until the process ends).  For a process that reads one program and ends, as the
    command line does (cli.plan_job): after reading the 100,000-block program the
    collections that age its 1.6 million objects (a first one of every object made
    while paused, then the middle and the oldest generation) took 0.26 s of the main
    process's time, measured with ``gc.callbacks`` (docs/results/planner.md); a library
    call never freezes the caller's objects."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    except BaseException:
        if was:
            gc.enable()
        raise
    if freeze:
        gc.freeze()
    if was:
        gc.enable()
