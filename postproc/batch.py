"""Batch mode: several programs, each re-timed into DIR on its own, one line per file.

Each file gets a line on stdout, in input order: ``ok``, ``FAILED`` (bad input, exit 2)
or ``ERROR`` (an internal error, an output that could not be written, a worker that
died: exit 1); a file that fails never stops the others, and the last line (stderr)
names the files that failed.  With ``--jobs N`` the files run in N worker processes,
each its own single-worker pool, so that a worker killed from outside (SIGKILL, the
out-of-memory killer) fails exactly the file it was re-timing: its temporary files are
removed, the others go on in a fresh worker.  SIGINT / SIGTERM stop every worker (each
removes the temporary files of the file it was writing) and the run.
"""

from __future__ import annotations

import os
import traceback
from collections import deque
from concurrent.futures import FIRST_COMPLETED, wait
from dataclasses import dataclass

from . import interrupts
from .errors import InputError
from .output.commit import OutputError, remove_leftovers
from .verify.self_check import SelfCheckFailure
from .workers import BrokenProcessPool, WorkerDied, new_pool, stop_pool, submit


@dataclass(frozen=True)
class BatchTask:
    """One file of a batch: where it goes, and how (a ``cli.RunSettings``)."""

    in_path: str
    out_path: str
    report_path: str
    settings: object
    debug: bool = False


@dataclass(frozen=True)
class BatchResult:
    """Exit status of one file (0, 1 or 2) and its line for stdout."""

    in_path: str
    status: int
    line: str


def run_task(task: BatchTask) -> BatchResult:
    """Re-time one file (in this process or in a worker); never raises but for an
    interruption, which in a worker ends the worker once its temporary files are gone."""
    from .cli import UsageProblem, run_one

    try:
        with interrupts.task():
            report = run_one(task.in_path, task.out_path, task.settings, report_path=task.report_path)
    except interrupts.Interrupted as e:
        if interrupts.in_worker():
            os._exit(e.exit_status)
        raise
    except (InputError, UsageProblem) as e:
        return BatchResult(task.in_path, 2, f"FAILED {task.in_path}: {e}")
    except (OutputError, WorkerDied) as e:
        return BatchResult(task.in_path, 1, f"ERROR  {task.in_path}: {e}")
    except SelfCheckFailure as e:
        return BatchResult(task.in_path, 1, f"ERROR  {task.in_path}: internal error: {e}")
    except Exception as e:  # noqa: BLE001 - one file's bug must not stop the others
        tb = traceback.format_exc() if task.debug else ""
        return BatchResult(task.in_path, 1, f"ERROR  {task.in_path}: internal error: {type(e).__name__}: {e}\n{tb}".rstrip())
    ct = report["cycle_time"]
    return BatchResult(task.in_path, 0, f"ok     {task.in_path} -> {task.out_path} (planned {ct['planned_s']:.6g} s)")


def _died(task: BatchTask) -> BatchResult:
    for p in (task.out_path, task.report_path):
        remove_leftovers(p)
    return BatchResult(task.in_path, 1, f"ERROR  {task.in_path}: the worker process re-timing it died (killed by a signal, "
                          f"or out of memory); nothing was written for it")


class _Slots:
    """``n`` single-worker pools; a slot whose worker died gets a fresh one."""

    def __init__(self, n: int):
        self.pools = [None] * n
        self.busy = set()

    def submit(self, s: int, task: BatchTask):
        for attempt in (0, 1):
            if self.pools[s] is None:
                self.pools[s] = new_pool(1)
            try:
                fut = submit(self.pools[s], run_task, task)
                self.busy.add(s)
                return fut
            except BrokenProcessPool:  # its worker died while idle: nothing was lost
                self.drop(s)
                if attempt:
                    raise

    def drop(self, s: int) -> None:
        stop_pool(self.pools[s], now=True)
        self.pools[s] = None

    def stop(self, now: bool) -> None:
        for s, pool in enumerate(self.pools):
            if pool is not None:
                stop_pool(pool, now)
                self.pools[s] = None


def _parallel(tasks, jobs: int, emit) -> None:
    slots = _Slots(min(jobs, len(tasks)))
    todo, running, results, printed = deque(range(len(tasks))), {}, {}, 0
    finished = False
    try:
        while todo or running:
            for s in range(len(slots.pools)):
                if todo and s not in slots.busy:
                    i = todo.popleft()
                    running[slots.submit(s, tasks[i])] = (s, i)
            done, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in done:
                s, i = running.pop(fut)
                slots.busy.discard(s)
                try:
                    results[i] = fut.result()
                except BrokenProcessPool:
                    results[i] = _died(tasks[i])
                    slots.drop(s)
            while printed in results:
                emit(results.pop(printed))
                printed += 1
        finished = True
    finally:
        slots.stop(now=not finished)


def run_batch(tasks, jobs: int, emit) -> list[BatchResult]:
    """Run ``tasks`` (:class:`BatchTask`), ``jobs`` at a time; ``emit(result)`` is called
    for each file in input order as soon as it and those before it are done.  Returns
    the results of the files that failed."""
    failed = []

    def note(r: BatchResult) -> None:
        if r.status:
            failed.append(r)
        emit(r)

    if jobs == 1 or len(tasks) == 1:
        for t in tasks:
            note(run_task(t))
    else:
        _parallel(tasks, jobs, note)
    return failed
