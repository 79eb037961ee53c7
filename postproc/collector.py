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
def paused():
    """Disable the cyclic collector for the ``with`` block (reference counting goes on)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
