"""The library call behind the command line: re-time a G-code program.

>>> from pathlib import Path
>>> from jerkpost.planner.limits import AxisLimits
>>> from jerkpost.postproc.api import retime
>>> job = retime(Path("fixtures/paper/paper_example.ngc"), AxisLimits(jerk=[500, 500, 500]))
>>> round(job.duration, 3) > 0
True

:func:`retime` reads the program, splits it into segments and fits each one
(``jerkpost.postproc.geometry.toolpath``), plans every segment from rest to rest (``jerkpost.planner.engines``),
and lays the plans and the pauses out on one clock (:class:`jerkpost.postproc.output.timeline.Timeline`).
The :class:`JobResult` it returns is exactly what the command line writes out: the
writers (``stream_writer``, ``gcode_writer``, ``report``, ``plot``) take it as their
only input.  Units inside: mm, s.
"""

from __future__ import annotations

import os
import threading
import traceback
from collections import deque
from dataclasses import dataclass, field, replace
from functools import cached_property
from itertools import repeat
from typing import Callable

import numpy as np

from jerkpost.planner.errors import LimitError
from jerkpost.planner.limits import AxisLimits, PathConstraints
from jerkpost.planner.path import AXES
from jerkpost.planner.plan import Plan

from .errors import InputError
from .gcode.program import Motion, Program, Verbatim
from .output.timeline import EventItem, MoveItem, RestItem, Timeline, build_timeline

#: Default interpolation period of the stream and of inverse-time G-code (s).
DEFAULT_PERIOD = 0.001
#: the shortest period (s): the self-check estimates a jerk from positions Ts apart, and
#: a float64 position's rounding (1e-14 mm on 100 mm) is 1e-14 / Ts^3 mm/s^3 in it: at
#: 1e-7 s a plan that held its limits failed its own check (1.005 x a jerk limit, found
#: by a sweep of the command line, 2026-12-22); 1e-6 s passed it
MIN_PERIOD = 1e-6
PLANNERS = ("auto", "exact", "robust")


class PlanningFailure(RuntimeError):
    """A planning engine failed on a segment (an internal error, not bad input): the
    message names the segment's first source line."""


@dataclass(frozen=True)
class Options:
    """How a job was run (kept in the report): tolerance in mm (None: G64 P of each
    block, else the geometry stage's default), period in s, planner choice, chord-error bound in mm (None: off)."""

    tolerance: float | None = None
    period: float = DEFAULT_PERIOD
    planner: str = "auto"
    chord_error: float | None = None
    machine: str | None = None
    #: cap on the path speed of every move (mm/s), e.g. a LinuxCNC machine's MAX_LINEAR_VELOCITY
    path_speed: float | None = None
    #: caps on the path's acceleration (mm/s^2) and jerk (mm/s^3) vectors, e.g. a LinuxCNC
    #: machine's MAX_LINEAR_ACCELERATION and MAX_LINEAR_JERK (AxisLimits.within_path_caps)
    path_acceleration: float | None = None
    path_jerk: float | None = None


@dataclass(frozen=True, eq=False)
class JobResult:
    """Everything a run produced, as plain data.

    program   : the :class:`jerkpost.postproc.gcode.program.Program` read from the input;
    segments  : what ``toolpath.build_segments`` returned (Segment and Pause items);
    plans     : one entry per item of ``segments``: the segment's Plan, None for a Pause;
    timeline  : the whole program on one clock;
    limits    : the AxisLimits used; options: :class:`Options`;
    warnings  : messages for the user (also in the report).
    """

    program: Program
    segments: tuple
    plans: tuple
    timeline: Timeline
    limits: AxisLimits
    options: Options
    warnings: tuple[str, ...] = ()
    block_index: dict = field(default_factory=dict, repr=False)
    starts: tuple = ()

    def segment_start(self, k: int) -> float:
        """Global time at which item k of ``segments`` begins."""
        return self.starts[k]

    @property
    def name(self) -> str:
        return self.program.name

    @property
    def duration(self) -> float:
        """Planned cycle time (s)."""
        return self.timeline.duration

    @cached_property
    def report(self) -> dict:
        """The report as a JSON-ready dict (``jerkpost.postproc.output.report.build_report``)."""
        from .output.report import build_report

        return build_report(self)

    def opaque_blocks(self) -> tuple[Verbatim, ...]:
        return self.program.opaque

    def block_timing(self, block: Motion) -> tuple[float, float] | None:
        """Global (start, end) time of a motion block in the plan, None if it was not
        planned (a zero-length move)."""
        return self.block_index.get(id(block))


def read_program_input(program, name: str | None = None, reader_options=None) -> Program:
    """The :class:`Program` of ``program`` as :func:`retime` accepts it (text, a path,
    or a Program, returned as is).  ``reader_options``: a
    :class:`jerkpost.postproc.gcode.reader.ReadOptions` (subroutine path, parameter file,
    start position)."""
    from .gcode import reader as gcode_reader

    if isinstance(program, Program):
        return program
    if isinstance(program, os.PathLike):
        path = os.fspath(program)
        if name is None:
            return gcode_reader.read_file(path, reader_options)
        return gcode_reader.read_program(_read_text(path), name, reader_options, path=path)
    if isinstance(program, bytes):
        program = program.decode("utf-8", errors="replace")
    if isinstance(program, str):
        return gcode_reader.read_program(program, name or "<string>", reader_options)
    raise TypeError(f"program must be G-code text, a path or a Program, not {type(program).__name__}")


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return f.read()
    except OSError as e:
        raise InputError(path, None, f"cannot read: {e.strerror}") from None


#: with ``jobs`` > 1, consecutive runs of feed moves are gathered into a task for the
#: worker processes until it holds this many moves (a task is sent, and its result
#: comes back, as one message)
POOL_MIN_BLOCKS = 16
#: programs of fewer blocks than this start no worker: a worker's start (fork, loading
#: the compiled kernels) takes longer than they take to fit and plan
POOL_MIN_PROGRAM = 1000
#: ``retime(jobs=None)`` plans with this many worker processes (docs/results/planner.md)
DEFAULT_JOBS = 1
#: the command line's default --jobs: this many processes at most, never more than the
#: CPUs this process may run on (:func:`auto_jobs`).  Measured on 2 cores (2026-12-21,
#: retime with its kernels loaded, jobs 1 -> 2): the 100,000-block program 4.3-4.5 ->
#: 2.9-3.1 s, tiny_cat_outline.ngc's 2,817 segments 5.1 -> 3.7 s; programs of fewer
#: than POOL_MIN_PROGRAM blocks start no worker and run as with 1
AUTO_JOBS = 2


def auto_jobs() -> int:
    """min(AUTO_JOBS, the CPUs available to this process)."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(AUTO_JOBS, cpus))


@dataclass(frozen=True)
class PlanTask:
    """One segment to plan, as plain data that crosses a process boundary."""

    path: object
    limits: AxisLimits
    constraints: PathConstraints
    planner: str


@dataclass(frozen=True)
class PlanOutcome:
    """What planning one segment gave: the plan, or the failure.  ``failure`` is
    "input" (a missing limit; a forced engine without a plan) or "bug"; ``message`` and,
    for a bug, the worker's ``trace`` say what happened."""

    plan: Plan | None = None
    failure: str | None = None  # "input", "bug"
    message: str = ""
    trace: str | None = None


def _tolerance_misses(segments, plans) -> tuple[str, ...]:
    """A warning for every planned segment whose fit ended with its measured deviation
    above its tolerance (the fit stops refining when no span can be split).  The
    measure is an upper bound (:func:`jerkpost.postproc.geometry.fit.deviation`), so the
    path may well be closer: ``jerkpost verify --program`` measures the stream itself."""
    out = []
    for seg, plan in zip(segments, plans):
        tol = getattr(seg, "tolerance", None)
        dev = float(getattr(seg, "deviation", 0.0) or 0.0)
        if plan is None or tol is None or not dev > tol:
            continue
        first, last = seg.blocks[0].source, seg.blocks[-1].source
        out.append(f"{first.file}:{first.line}-{last.line}: the fitted path's deviation bound {dev:.3g} mm is above "
                   f"the tolerance {tol:.3g} mm (the fit could not show it within; `jerkpost verify --program` "
                   "measures the stream)")
    return tuple(out)


def _plan_one(task: PlanTask) -> PlanOutcome:
    """Plan one segment; never raises (a worker process reports failures as data)."""
    from jerkpost.planner.engines import ExactEngineError, plan_segment

    try:
        return PlanOutcome(plan_segment(task.path, task.limits, task.constraints, engine=task.planner))
    except (LimitError, ExactEngineError) as e:
        return PlanOutcome(failure="input", message=str(e))
    except Exception as e:  # noqa: BLE001  the planner failed: a bug, reported where it happened
        return PlanOutcome(failure="bug", message=f"{type(e).__name__}: {e}", trace=traceback.format_exc())


# --- fitting and planning, here and in worker processes -----------------------------
@dataclass(frozen=True)
class _Done:
    """What fitting and planning one item (a run of feed moves, or a rapid) gave: its
    segments and their outcomes, in order, up to the first failure; ``error`` =
    (kind, file, line, message, trace) if its fit or a segment's limits failed or its
    worker died: kind "input" or "gcode" (bad input), "bug", "worker"."""

    segments: tuple = ()
    outcomes: tuple = ()
    error: tuple | None = None

    @property
    def failed(self) -> bool:
        return self.error is not None or any(o.failure is not None for o in self.outcomes)


def _fit_and_plan(item, limits: AxisLimits, options: Options) -> _Done:
    """Fit ``item`` (a toolpath.FitWork; a rapid's Segment is final already) and plan
    its segments, in order.  Failures are returned, not raised, so that the caller
    reports the first in program order whichever process met it: bad input, and a fit
    that failed otherwise (a "bug", with its traceback)."""
    from .errors import GCodeError
    from .geometry import toolpath

    segs, outcomes = [], []
    try:
        for seg in (toolpath.fit_work(item) if isinstance(item, toolpath.FitWork) else (item,)):
            task = _segment_task(seg, limits, options)
            segs.append(seg)
            outcomes.append(_plan_one(task))
            if outcomes[-1].failure is not None:
                break
    except InputError as e:
        kind = "gcode" if isinstance(e, GCodeError) else "input"
        return _Done(tuple(segs), tuple(outcomes), (kind, e.file, e.line, e.message, None))
    except Exception as e:  # noqa: BLE001  the fit failed: a bug, reported where it happened
        first = item.blocks[0].source
        return _Done(tuple(segs), tuple(outcomes),
                     ("bug", first.file, first.line, f"{type(e).__name__}: {e}", traceback.format_exc()))
    return _Done(tuple(segs), tuple(outcomes))


@dataclass(frozen=True)
class _PooledWork:
    """A toolpath.FitWork for a worker process: its blocks as their positions in the
    program's blocks (the worker has those: workers.shared), the rest as arrays."""

    index: np.ndarray
    geo: object
    prev: np.ndarray
    nxt: np.ndarray
    theta: np.ndarray
    exact: np.ndarray
    override: float | None
    limits: AxisLimits
    options: Options


def _pooled_fit_and_plan(works: tuple[_PooledWork, ...]) -> list:
    """:func:`_fit_and_plan` of each work in a worker, in order, up to the first that
    failed.  Each result is the _Done with the segments' blocks left out (the main
    process has them) and each segment's (start, stop) in the work's blocks."""
    from .geometry import toolpath
    from .workers import shared

    program_blocks = shared()
    out = []
    for work in works:
        blocks = tuple(program_blocks[i] for i in work.index)
        item = toolpath.FitWork(blocks, work.geo, work.prev, work.nxt, work.theta, work.exact, work.override)
        done = _fit_and_plan(item, work.limits, work.options)
        where = {id(b): i for i, b in enumerate(blocks)}
        spans = tuple((where[id(s.blocks[0])], where[id(s.blocks[0])] + len(s.blocks)) for s in done.segments)
        out.append((_Done(tuple(replace(s, blocks=()) for s in done.segments), done.outcomes, done.error), spans))
        if done.failed:
            break
    return out


class _Planning:
    """Fits and plans the items of a program (toolpath.iter_work's runs of feed moves
    to fit, and its rapids) as they are added.  With ``jobs`` > 1, ``jobs`` - 1
    worker processes fit and plan while this process makes the next items:
    consecutive runs are gathered into a task until it holds POOL_MIN_BLOCKS moves,
    and the task is meant for the pool (the pool starts with the first one; its
    workers share the program's ``blocks``, workers.new_pool; a program of fewer than
    POOL_MIN_PROGRAM blocks starts none).  A pool task is submitted only when a worker
    is free (the first of those waiting, from a completed task's callback): inside the
    pool a task could be queued behind a running one where this process cannot take it
    back (concurrent.futures moves one task per worker ahead into its call queue; the
    100,000-block program's last two runs waited there 0.5 s while this process was
    idle).  Rapids, and runs too few for a task, are done here by :meth:`results`,
    which also takes waiting pool tasks back, the last first, while it waits, so that
    ``jobs`` processes work at once to the end.  Use as a context manager: leaving it
    stops the workers, at once if it is left by an exception (an interruption, bad
    input) or after a failure."""

    def __init__(self, jobs: int, blocks: tuple = (), limits: AxisLimits | None = None,
                 options: Options | None = None, position: dict | None = None):
        self.jobs = jobs
        self.blocks = blocks
        #: id(block) -> its index in ``blocks``
        self.position = position if position is not None else {}
        self.limits = limits
        self.options = options
        #: each task a tuple of items, consecutive in program order
        self.tasks: list[tuple] = []
        self.futures: dict = {}
        self.pool = None
        self.clean = False
        #: a worker died: fitting the rest is of no use
        self.broken = False
        # runs gathered for the next task, and their moves
        self._gathered: list = []
        self._gathered_blocks = 0
        # where the scan of :meth:`_take_back` resumes
        self._light = 0
        #: indices of the tasks meant for the pool
        self._pool_tasks: set = set()
        # pool tasks not submitted yet, in program order, as (index, works); the pool's
        # callbacks (its own thread) and this process take them out under the lock
        self._waiting: deque = deque()
        self._lock = threading.RLock()
        self._in_flight = 0
        self._closing = False

    def add(self, item) -> None:
        from .geometry import toolpath

        if self.jobs > 1 and len(self.blocks) >= POOL_MIN_PROGRAM and isinstance(item, toolpath.FitWork):
            self._gathered.append(item)
            self._gathered_blocks += len(item.blocks)
            if self._gathered_blocks >= POOL_MIN_BLOCKS:
                self._send(tuple(self._gathered))
                self._gathered, self._gathered_blocks = [], 0
            return
        self._keep()
        self.tasks.append((item,))

    def _keep(self) -> None:
        """The runs gathered so far, too few moves for the pool, become a task done here."""
        if self._gathered:
            self.tasks.append(tuple(self._gathered))
            self._gathered, self._gathered_blocks = [], 0

    def _send(self, items: tuple) -> None:
        from .workers import new_pool

        k = len(self.tasks)
        self.tasks.append(items)
        self._pool_tasks.add(k)
        if self.pool is None:
            self.pool = new_pool(self.jobs - 1, shared=self.blocks)
        works = tuple(_PooledWork(np.fromiter(map(self.position.__getitem__, map(id, w.blocks)), np.int64,
                                              count=len(w.blocks)),
                                  w.geo, w.prev, w.nxt, w.theta, w.exact, w.override, self.limits, self.options)
                      for w in items)
        with self._lock:
            self._waiting.append((k, works))
            self._feed_pool()

    def _feed_pool(self) -> None:
        """Submit the first waiting tasks while a worker is free (the lock held)."""
        from .workers import BrokenProcessPool, submit

        while self._waiting and self._in_flight < self.jobs - 1 and not self._closing and not self.broken:
            k, works = self._waiting.popleft()
            try:
                future = submit(self.pool, _pooled_fit_and_plan, works)
            except BrokenProcessPool:  # a worker died: the earliest task it held says so
                self.futures[k] = None
                self.broken = True
                return
            except Exception:  # the pool is shut down (RuntimeError): the task stays for this process
                self._waiting.appendleft((k, works))
                self._closing = True
                return
            self.futures[k] = future
            self._in_flight += 1
            future.add_done_callback(self._pool_task_done)

    def _pool_task_done(self, future) -> None:
        """A pool task ended (called in the pool's thread): the next waiting one goes in."""
        from .workers import BrokenProcessPool

        try:
            with self._lock:
                self._in_flight -= 1
                if not future.cancelled() and isinstance(future.exception(), BrokenProcessPool):
                    self.broken = True
                self._feed_pool()
        except Exception:  # never a traceback from the pool's thread: this process does the rest
            self._closing = True

    def _claim(self, k: int) -> bool:
        """Whether task k is this process's to do: never meant for the pool, or still
        waiting for it (then taken out).  Tasks before k are done or claimed, so a
        waiting k is the first of those waiting."""
        if k not in self._pool_tasks:
            return True
        with self._lock:
            if self._waiting and self._waiting[0][0] == k:
                self._waiting.popleft()
                return True
        return False

    def _here(self, k: int) -> list[_Done]:
        out = []
        for item in self.tasks[k]:
            out.append(_fit_and_plan(item, self.limits, self.options))
            if out[-1].failed:
                break
        return out

    def _take_back(self, after: int, done: dict):
        """A task after index ``after`` that this process can do now: not done here
        yet and either never meant for the pool (the first such) or still waiting for
        it (the last such, taken out); None if there is none.  The first scan resumes
        where it stopped, so the calls of a whole run cost O(tasks)."""
        self._light = max(self._light, after + 1)
        while self._light < len(self.tasks):
            j = self._light
            self._light += 1
            if j not in done and j not in self._pool_tasks:
                return j
        with self._lock:
            if self._waiting and self._waiting[-1][0] > after:
                return self._waiting.pop()[0]
        return None

    def results(self, progress) -> list[_Done]:
        """The :class:`_Done` of each item, in order, up to the first that failed;
        ``progress(done, total)`` after each item, in order."""
        self._keep()
        total = sum(len(t) for t in self.tasks)
        out = []
        done: dict[int, list] = {}  # tasks done here ahead of their turn
        for k, task in enumerate(self.tasks):
            if k in done:
                got = done.pop(k)
            elif self._claim(k):
                got = self._here(k)
            else:
                future = self.futures[k]
                while future is not None and not future.done():
                    j = self._take_back(k, done)
                    if j is None:
                        break
                    done[j] = self._here(j)
                got = self._pooled(task, future)
            for d in got:
                out.append(d)
                if d.failed:
                    return out
                if progress is not None:
                    progress(len(out), total)
        self.clean = True
        return out

    def _pooled(self, items: tuple, future) -> list[_Done]:
        """The worker's results with the segments' blocks put back; "worker" if the
        worker died (``future`` None: the pool was already broken when the task came)."""
        from .workers import BrokenProcessPool

        try:
            if future is None:
                raise BrokenProcessPool
            got = future.result()
        except BrokenProcessPool:
            first = items[0].blocks[0].source
            return [_Done(error=("worker", first.file, first.line, "the worker process planning it died "
                                 "(killed by a signal, or out of memory)", None))]
        return [_Done(tuple(replace(s, blocks=item.blocks[a:b]) for s, (a, b) in zip(bare.segments, spans)),
                      bare.outcomes, bare.error) for item, (bare, spans) in zip(items, got)]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        from .workers import stop_pool

        with self._lock:
            self._closing = True
        if self.pool is not None:
            stop_pool(self.pool, now=not self.clean)
        return False


def _raise_error(error: tuple) -> None:
    """Raise the failure in a _Done's ``error`` as the exception it stands for."""
    from .errors import GCodeError
    from .workers import WorkerDied

    kind, file, line, message, trace = error
    if kind == "gcode":
        raise GCodeError(file, line, message)
    if kind == "input":
        raise InputError(file, line, message)
    if kind == "worker":
        raise WorkerDied(f"planning the feed segment at {file}:{line}: {message}; nothing was written")
    raise PlanningFailure(f"fitting the moves at {file}:{line} failed: {message}") from RuntimeError(
        f"in the fit:\n{trace}")


# --- end fitting and planning ---------------------------------------------------------------


def _is_number(x) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_))


def _check_arguments(planner, period, tolerance, jobs, **positive) -> None:
    """retime's arguments, each named in its error: ValueError for a bad value, TypeError
    for a value that is not a number (``positive``: optional numbers that must be > 0)."""
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {', '.join(PLANNERS)}, not {planner!r}")
    if not _is_number(period):
        raise TypeError(f"period must be a number (s), not {type(period).__name__}")
    if not (period >= MIN_PERIOD and np.isfinite(period)):
        raise ValueError(f"period = {period!r} s must be >= {MIN_PERIOD:g} s")
    for key, value in (("tolerance", tolerance), *positive.items()):
        if value is None:
            continue
        if not _is_number(value):
            raise TypeError(f"{key} must be a number or None, not {type(value).__name__}")
        if not (value > 0 and np.isfinite(value)):
            raise ValueError(f"{key} = {value!r} must be > 0")
    if not (_is_number(jobs) and int(jobs) == jobs and jobs >= 1):
        raise ValueError(f"jobs = {jobs!r} must be an integer >= 1")


def _segment_task(seg, limits: AxisLimits, options: Options) -> PlanTask:
    """The :class:`PlanTask` of a segment; a moving axis without a jerk limit is bad
    input, named at the segment's first line."""
    first = seg.blocks[0].source
    moving = seg.path.moving_axes()
    for k in range(3):
        if moving[k] and not np.isfinite(limits.jerk[k]):
            raise InputError(first.file, first.line,
                             f"this move drives axis {AXES[k]} but no jerk limit is given for it "
                             f"(--j{AXES[k].lower()} or a --machine profile)")
    if seg.kind == "rapid":
        constraints = PathConstraints()
    else:
        chord = options.chord_error
        constraints = seg.constraints(chord, options.period if chord is not None else None)
    constraints = _capped(constraints, options.path_speed)
    seg_limits = limits.within_path_caps(moving, options.path_acceleration, options.path_jerk)
    return PlanTask(seg.path, seg_limits, constraints, options.planner)


# --- path speed cap (LinuxCNC [TRAJ] MAX_LINEAR_VELOCITY) ---------------------------
def _capped(constraints: PathConstraints, path_speed: float | None) -> PathConstraints:
    """``constraints`` with the feed cap lowered to ``path_speed`` (mm/s) everywhere;
    a move without a feed (a rapid) gets ``path_speed`` as its only feed."""
    if path_speed is None:
        return constraints
    if not (path_speed > 0 and np.isfinite(path_speed)):
        raise ValueError(f"path_speed = {path_speed!r} mm/s must be > 0")
    if constraints.feed is None:
        breaks, feed = np.array([0.0, 1.0]), np.array([path_speed])
    else:
        breaks, feed = constraints.feed_breaks, np.minimum(constraints.feed, path_speed)
    return PathConstraints(feed_breaks=breaks, feed=feed, chord_error=constraints.chord_error,
                           period=constraints.period)
# --- end path speed cap ----------------------------------------------------------------


def _checked_plan(seg, outcome: PlanOutcome) -> Plan:
    """The outcome's plan, or the error that names the segment's first source line."""
    first = seg.blocks[0].source
    if outcome.failure == "input":
        raise InputError(first.file, first.line, f"cannot plan the segment starting here: {outcome.message}")
    if outcome.failure is not None:
        raise PlanningFailure(
            f"planning the {seg.kind} segment at {first.file}:{first.line} failed: {outcome.message}"
        ) from RuntimeError(f"in the planner:\n{outcome.trace}")
    plan = outcome.plan
    if not isinstance(plan, Plan):
        raise PlanningFailure(f"planner returned {plan!r} for the segment at {first.file}:{first.line}")
    if not (np.isfinite(plan.duration) and plan.duration > 0):
        raise PlanningFailure(f"{plan.engine} engine returned a plan of duration {plan.duration!r} s for the "
                              f"{seg.kind} segment at {first.file}:{first.line}")
    return plan


class _Clock:
    """Lays the segments and pauses of a program out on one clock, in program order, and
    puts each verbatim block at the instant the motion reaches it (between two segments
    at the boundary; inside a segment where the plan passes the blocks around it)."""

    def __init__(self, program: Program, position: dict):
        self.program = program
        self.items: list = []
        self.block_index: dict = {}
        self.starts: list[float] = []
        self.t = 0.0
        self._pos = position  # id(block) -> its index in program.blocks
        self._placed = -1  # index in program.blocks of the last block placed on the clock

    def _events(self, t: float, upto: int, exclude=frozenset()) -> None:
        """Verbatim blocks not placed yet, before program.blocks[upto], happen at t."""
        between = tuple(x for x in self.program.blocks[self._placed + 1: upto]
                        if isinstance(x, Verbatim) and id(x) not in exclude)
        if between:
            self.items.append(EventItem(t, between))

    def move(self, seg, plan: Plan) -> None:
        self.starts.append(self.t)
        u_blocks = np.asarray(seg.block_u, dtype=float)
        span_t = np.empty(u_blocks.size)
        span_t[1:-1] = plan.time_at(u_blocks[1:-1]) if u_blocks.size > 2 else ()
        span_t[0], span_t[-1] = 0.0, plan.duration
        span_t = np.minimum(np.maximum.accumulate(span_t), plan.duration)
        ids = list(map(id, seg.blocks))
        pos = np.fromiter(map(self._pos.get, ids, repeat(-1)), np.int64, count=len(ids))
        at = (self.t + span_t).tolist()
        # a block's verbatim blocks not placed yet (between the last placed and it) happen
        # as the motion reaches it: only where its position jumps past the last placed + 1
        placed = np.maximum.accumulate(np.concatenate([[self._placed], pos]))
        for j in np.nonzero((pos >= 0) & (pos > placed[:-1] + 1))[0]:
            self._placed = int(placed[j])
            self._events(at[j], int(pos[j]))
        self._placed = int(placed[-1])
        spans = zip(ids, zip(at[:-1], at[1:]))
        self.block_index.update(spans if pos.size == 0 or pos.min() >= 0 else
                                (x for x, known in zip(spans, (pos >= 0).tolist()) if known))
        self.items.append(MoveItem(plan, u_blocks, [b.source.line for b in seg.blocks], seg.kind))
        self.t += plan.duration

    def rest(self, pause) -> None:
        self.starts.append(self.t)
        blocks = tuple(pause.blocks)
        pos = max((self._pos.get(id(b), -1) for b in blocks), default=-1)
        self._events(self.t, pos + 1, exclude={id(b) for b in blocks})
        self._placed = max(self._placed, pos)
        self.items.append(RestItem(float(pause.dwell or 0.0), blocks[0].source.line if blocks else 0, blocks))
        self.t += float(pause.dwell or 0.0)

    def timeline(self) -> Timeline:
        self._events(self.t, len(self.program.blocks))
        return build_timeline(self.items)


def retime(
    program,
    limits: AxisLimits,
    *,
    tolerance: float | None = None,
    period: float = DEFAULT_PERIOD,
    planner: str = "auto",
    chord_error: float | None = None,
    name: str | None = None,
    machine: str | None = None,
    progress: Callable[[int, int], None] | None = None,
    jobs: int | None = None,
    path_speed: float | None = None,
    path_acceleration: float | None = None,
    path_jerk: float | None = None,
    reader_options=None,
) -> JobResult:
    """Re-time a G-code program so that every axis stays within its limits.

    Parameters
    ----------
    program : G-code text (``str``), a path (``pathlib.Path`` or any ``os.PathLike``),
        or an already read :class:`jerkpost.postproc.gcode.program.Program`.  A ``str`` is always text.
    limits : per-axis :class:`jerkpost.planner.limits.AxisLimits` in mm and s; every axis the
        program moves needs a jerk limit.  Acceleration and velocity limits are
        optional; velocity limits also set the rapid speed.
    tolerance : largest distance (mm) the fitted curves may stray from the programmed
        path; None: each block's G64 P, else ``toolpath.DEFAULT_TOLERANCE`` (0.01 mm).
    period : interpolation period Ts (s) of the stream and of inverse-time output.
    planner : "auto" (the robust engine: ``jerkpost.planner.engines``), "robust", or
        "exact" (the paper's greedy engine: jerk limits only, and its plan must stay
        within the programmed feed).
    chord_error : bound (mm) on the chord error v^2 Ts^2 kappa / 8 of a controller
        interpolating linearly every ``period``; None: not constrained.
    name : file name used in messages (default: the path, or "<string>").
    progress : called as ``progress(done, total)`` after each planned segment.
    jobs : worker processes that plan the segments (they are independent: each one
        runs rest to rest); None (default): :data:`DEFAULT_JOBS`; 1 plans them in this
        process.  The result does not depend on it.
    path_speed : cap (mm/s) on the path speed of every move, rapids included, on top
        of the programmed feed (a LinuxCNC machine's [TRAJ] MAX_LINEAR_VELOCITY);
        None: no cap.
    path_acceleration, path_jerk : caps (mm/s^2, mm/s^3) on the length of the path's
        acceleration and jerk vectors (a LinuxCNC machine's [TRAJ] MAX_LINEAR_ACCELERATION
        and MAX_LINEAR_JERK), met conservatively by lowering each moving axis's limit to
        cap / sqrt(moving axes) in that segment (:meth:`AxisLimits.within_path_caps`);
        None: no cap.
    reader_options : :class:`jerkpost.postproc.gcode.reader.ReadOptions` for reading
        text or a path (subroutine folders, LinuxCNC parameter file, start position);
        the reader's warnings (defaults it assumed) come first in ``warnings``.

    Returns
    -------
    JobResult.  Raises :class:`jerkpost.postproc.errors.InputError` (``FILE:LINE: message``) for
    bad input or missing limits.
    """
    from .geometry import toolpath

    jobs = DEFAULT_JOBS if jobs is None else jobs
    if not isinstance(limits, AxisLimits):
        raise TypeError(f"limits must be an AxisLimits, not {type(limits).__name__}")
    _check_arguments(planner, period, tolerance, jobs, chord_error=chord_error, path_speed=path_speed,
                     path_acceleration=path_acceleration, path_jerk=path_jerk)
    jobs = int(jobs)
    prog = read_program_input(program, name, reader_options)
    options = Options(tolerance=tolerance, period=period, planner=planner, chord_error=chord_error, machine=machine,
                      path_speed=path_speed, path_acceleration=path_acceleration, path_jerk=path_jerk)
    order = []  # the program's items: a Pause, or the index of a run or rapid among the planned
    position = dict(zip(map(id, prog.blocks), range(len(prog.blocks))))
    with _Planning(jobs, prog.blocks, limits, options, position) as planning:
        planned = 0
        for item in toolpath.iter_work(prog, tolerance):
            if isinstance(item, toolpath.Pause):
                order.append(item)
            else:
                order.append(planned)
                planned += 1
                planning.add(item)
                if planning.broken:
                    break
        results = planning.results(progress)
    clock = _Clock(prog, position)
    segments, plans = [], []
    for item in order:
        if isinstance(item, toolpath.Pause):
            segments.append(item)
            plans.append(None)
            clock.rest(item)
            continue
        done = results[item]
        for seg, outcome in zip(done.segments, done.outcomes):
            segments.append(seg)
            plans.append(_checked_plan(seg, outcome))
            clock.move(seg, plans[-1])
        if done.error is not None:
            _raise_error(done.error)
    segments = tuple(segments)
    warnings = tuple(prog.warnings) + tuple(
        f"{b.source.file}:{b.source.line}: '{b.source.text.strip()}' is passed through unplanned: "
        "its motion cannot be known from the program (G-code output only, no stream)"
        for b in prog.opaque) + _tolerance_misses(segments, plans)
    if not prog.motions:  # an empty file from a CAM stage that failed would pass unnoticed
        warnings += (f"{prog.name}: the program has no moves",)
    return JobResult(program=prog, segments=segments, plans=tuple(plans), timeline=clock.timeline(), limits=limits,
                     options=options, warnings=warnings, block_index=clock.block_index, starts=tuple(clock.starts))
