"""Signals during a run: SIGINT and SIGTERM stop it cleanly.

The command line runs inside :func:`handled`: SIGTERM raises :class:`Interrupted` (SIGINT
raises KeyboardInterrupt, as Python does), so that the temporary files of the outputs
are removed on the way out and the exit status is 128 + the signal number (130, 143).
(SIGXFSZ, sent by a write past ``ulimit -f``, is ignored by Python from its start, so
that write fails with EFBIG and is reported like a full disk.)  :func:`held` holds both
signals while outputs are renamed into place, so a run is never stopped half-way
through its commit; a signal that arrives then acts right after it.

Worker processes (:func:`worker_init`) ignore SIGINT (a Ctrl-C at the terminal reaches
the whole process group; the main process decides) and on SIGTERM raise
:class:`Interrupted` inside a task (:func:`task`: a batch worker then removes the
temporary files of the file it was writing) or exit at once outside one.
"""

from __future__ import annotations

import os
import signal
import threading
from contextlib import contextmanager

_STOP = (signal.SIGINT, signal.SIGTERM)
_in_task = False
_worker = False


class Interrupted(BaseException):
    """A signal asked the run to stop (a BaseException, like KeyboardInterrupt: no
    ``except Exception`` swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def exit_status(self) -> int:
        return 128 + self.signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def _raise(signum, frame):
    raise Interrupted(signum)


@contextmanager
def handled():
    """SIGTERM raises :class:`Interrupted` within the block (the handler before is put
    back after it).  Outside the main thread: no change."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


@contextmanager
def held():
    """SIGINT and SIGTERM are held (blocked, then delivered) within the block."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _STOP)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def exit_status(exc: BaseException) -> int:
    """The exit status for an interruption: 130 for SIGINT / KeyboardInterrupt."""
    return exc.exit_status if isinstance(exc, Interrupted) else 128 + signal.SIGINT


def _worker_term(signum, frame):
    if _in_task:
        raise Interrupted(signum)
    os._exit(128 + signum)


def worker_init() -> None:
    """Initializer of a worker process (module docstring)."""
    global _worker
    _worker = True
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _worker_term)
    # a worker forked while its parent held the signals (:func:`held`) starts with them blocked
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP)


def in_worker() -> bool:
    """Whether this process is a worker started with :func:`worker_init`."""
    return _worker


@contextmanager
def task():
    """Within the block a worker's SIGTERM raises :class:`Interrupted` (module docstring)."""
    global _in_task
    _in_task = True
    try:
        yield
    finally:
        _in_task = False
