"""Worker processes: pools that start with the workers' signal handling, stop at once
when the run is interrupted, and say clearly when a worker died.

A worker killed from outside (SIGKILL, the kernel's out-of-memory killer) breaks its
pool: ``concurrent.futures`` raises BrokenProcessPool for every task that was running or
waiting in it.  The callers turn that into :class:`WorkerDied`, one line naming what
the worker was doing.
"""

from __future__ import annotations

import gc
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from .interrupts import held, worker_init

#: Seconds a worker is given to end after SIGTERM before it is killed.
STOP_GRACE_S = 5.0

__all__ = ["BrokenProcessPool", "WorkerDied", "new_pool", "shared", "stop_pool", "submit"]


class WorkerDied(RuntimeError):
    """A worker process ended abruptly (killed, or crashed) while it had work."""


#: what the pool this process is a worker of was given to share (:func:`new_pool`)
_shared = None


def _start(shared) -> None:
    global _shared
    _shared = shared
    # the objects inherited from the parent are left out of the cyclic collector: its
    # collections would walk them again, and write into every one of them (copying the
    # pages the fork shares)
    gc.freeze()
    worker_init()


def new_pool(workers: int, shared=None) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes (started on the first submit); each has
    ``shared`` as :func:`shared`.  Under the fork start method (Linux's) a worker
    inherits ``shared`` with the parent's memory: nothing is copied through a pipe,
    which is what lets a worker fit a program's blocks (pickling 100,000 of them
    takes seconds); under spawn it is pickled once per worker."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_start, initargs=(shared,))


def shared():
    """The object this worker's pool was made to share (None outside a worker)."""
    return _shared


def submit(pool: ProcessPoolExecutor, fn, *args):
    """``pool.submit(fn, *args)`` with SIGINT and SIGTERM held: a submit may fork the
    workers, and a signal handled inside fork's own callbacks would be lost (Python
    prints "Exception ignored" and goes on); held, it acts right after."""
    with held():
        return pool.submit(fn, *args)


def stop_pool(pool: ProcessPoolExecutor, now: bool) -> None:
    """Shut ``pool`` down; ``now``: without waiting for its running tasks (SIGTERM to
    each worker, SIGKILL after STOP_GRACE_S)."""
    if now:
        # ProcessPoolExecutor has no public way to stop running tasks before Python 3.14
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:
            if p.is_alive():
                p.terminate()
        for p in procs:
            p.join(STOP_GRACE_S)
            if p.is_alive():
                p.kill()
                p.join()
    pool.shutdown(wait=True, cancel_futures=True)
