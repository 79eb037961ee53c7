"""Worker processes: pools that start with the workers' signal handling, stop at once
when the run is interrupted, and say clearly when a worker died.

A worker killed from outside (SIGKILL, the kernel's out-of-memory killer) breaks its
pool: ``concurrent.futures`` raises BrokenProcessPool for every task that was running or
waiting in it.  The callers turn that into :class:`WorkerDied`, one line naming what
the worker was doing.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool

from .interrupts import held, worker_init

#: Seconds a worker is given to end after SIGTERM before it is killed.
STOP_GRACE_S = 5.0

__all__ = ["BrokenProcessPool", "WorkerDied", "new_pool", "stop_pool", "submit"]


class WorkerDied(RuntimeError):
    """A worker process ended abruptly (killed, or crashed) while it had work."""


def new_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, initializer=worker_init)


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
