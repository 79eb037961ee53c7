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
import traceback
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable

import numpy as np

from jerkpost.planner.errors import LimitError
from jerkpost.planner.limits import AxisLimits, PathConstraints
from jerkpost.planner.path import AXES
from jerkpost.planner.plan import Plan

from .errors import InputError
from .gcode.program import Motion, Program, Verbatim
from .output.timeline import Timeline, build_timeline

#: Default interpolation period of the stream and of inverse-time G-code (s).
DEFAULT_PERIOD = 0.001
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


def read_program_input(program, name: str | None = None) -> Program:
    """The :class:`Program` of ``program`` as :func:`retime` accepts it (text, a path,
    or a Program, returned as is)."""
    from .gcode import reader as gcode_reader

    if isinstance(program, Program):
        return program
    if isinstance(program, os.PathLike):
        return gcode_reader.read_file(os.fspath(program)) if name is None else gcode_reader.read_program(
            _read_text(os.fspath(program)), name
        )
    if isinstance(program, bytes):
        program = program.decode("utf-8", errors="replace")
    if isinstance(program, str):
        return gcode_reader.read_program(program, name or "<string>")
    raise TypeError(f"program must be G-code text, a path or a Program, not {type(program).__name__}")


def _read_text(path: str) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            return f.read()
    except OSError as e:
        raise InputError(path, None, f"cannot read: {e.strerror}") from None


#: with ``jobs`` > 1, segments of fewer knot spans than this are planned in this
#: process (sending them to a worker costs more than planning them)
POOL_MIN_PIECES = 64
#: ``retime(jobs=None)`` plans with this many worker processes (docs/results/planner.md)
DEFAULT_JOBS = 1


def _plan_one(task):
    """Plan one segment: ``(plan, None)``, or ``(None, (kind, message, traceback))``
    with kind "input" (a missing limit; a forced engine without a plan) or "bug".
    Plain data either way, so that it crosses a process boundary unchanged."""
    from jerkpost.planner.engines import ExactEngineError, plan_segment

    path, limits, constraints, planner = task
    try:
        return plan_segment(path, limits, constraints, engine=planner), None
    except (LimitError, ExactEngineError) as e:
        return None, ("input", str(e), None)
    except Exception as e:  # noqa: BLE001  the planner failed: a bug, reported where it happened
        return None, ("bug", f"{type(e).__name__}: {e}", traceback.format_exc())


def _plan_segments(tasks, jobs, progress):
    """The results of :func:`_plan_one` for ``tasks``, in order, up to the first
    failure (a list).  With ``jobs`` > 1 the segments of at least POOL_MIN_PIECES
    knot spans go to a pool of worker processes, largest first, while this process
    plans the small ones; ``progress(done, total)`` is called after each segment, in
    order."""
    heavy = [k for k, t in enumerate(tasks) if t[0].n_pieces >= POOL_MIN_PIECES]
    pool = None
    futures = {}
    if jobs > 1 and len(heavy) > 1:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(max_workers=min(jobs, len(heavy)))
        for k in sorted(heavy, key=lambda k: -tasks[k][0].n_pieces):
            futures[k] = pool.submit(_plan_one, tasks[k])
    out = []
    try:
        for k, task in enumerate(tasks):
            out.append(futures[k].result() if k in futures else _plan_one(task))
            if out[-1][1] is not None:
                break
            if progress is not None:
                progress(k + 1, len(tasks))
        return out
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)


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
    planner : "auto" (exact greedy engine where only jerk binds and it finds a plan,
        the robust engine otherwise), "exact" or "robust".
    chord_error : bound (mm) on the chord error v^2 Ts^2 kappa / 8 of a controller
        interpolating linearly every ``period``; None: not constrained.
    name : file name used in messages (default: the path, or "<string>").
    progress : called as ``progress(done, total)`` after each planned segment.
    jobs : worker processes that plan the segments (they are independent: each one
        runs rest to rest); None (default): :data:`DEFAULT_JOBS`; 1 plans them in this
        process.  The result does not depend on it.

    Returns
    -------
    JobResult.  Raises :class:`jerkpost.postproc.errors.InputError` (``FILE:LINE: message``) for
    bad input or missing limits.
    """
    from .geometry import toolpath

    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {', '.join(PLANNERS)}, not {planner!r}")
    if not (period > 0 and np.isfinite(period)):
        raise ValueError(f"period = {period!r} s must be > 0")
    if tolerance is not None and not (tolerance > 0 and np.isfinite(tolerance)):
        raise ValueError(f"tolerance = {tolerance!r} mm must be > 0")
    prog = read_program_input(program, name)
    segments = tuple(toolpath.build_segments(prog, tolerance))
    options = Options(tolerance=tolerance, period=period, planner=planner, chord_error=chord_error, machine=machine)

    jobs = DEFAULT_JOBS if jobs is None else jobs
    if not (isinstance(jobs, int) and jobs >= 1):
        raise ValueError(f"jobs = {jobs!r} must be an integer >= 1")
    tasks = []
    for seg in segments:
        if isinstance(seg, toolpath.Segment):
            first = seg.blocks[0].source
            moving = seg.path.moving_axes()
            for k in range(3):
                if moving[k] and not np.isfinite(limits.jerk[k]):
                    raise InputError(
                        first.file,
                        first.line,
                        f"this move drives axis {AXES[k]} but no jerk limit is given for it "
                        f"(--j{AXES[k].lower()} or a --machine profile)",
                    )
            if seg.kind == "rapid":
                constraints = PathConstraints()
            else:
                constraints = seg.constraints(chord_error, period if chord_error is not None else None)
            tasks.append((seg.path, limits, constraints, planner))
    planned = iter(_plan_segments(tasks, jobs, progress))

    plans, items, warnings = [], [], []
    block_index: dict = {}
    motion_pos = {id(b): i for i, b in enumerate(prog.blocks)}
    t_now = 0.0
    placed_upto = -1  # index in prog.blocks of the last block placed on the clock
    starts = []
    for seg in segments:
        starts.append(t_now)
        if isinstance(seg, toolpath.Segment):
            first = seg.blocks[0].source
            plan, failure = next(planned)
            if failure is not None:
                kind, text, where = failure
                if kind == "input":  # a missing limit; a forced engine without a plan
                    raise InputError(first.file, first.line, f"cannot plan the segment starting here: {text}")
                raise PlanningFailure(
                    f"planning the {seg.kind} segment at {first.file}:{first.line} failed: {text}"
                ) from RuntimeError(f"in the planner:\n{where}")
            if not isinstance(plan, Plan):
                raise PlanningFailure(f"planner returned {plan!r} for the segment at {first.file}:{first.line}")
            if not (np.isfinite(plan.duration) and plan.duration > 0):
                raise PlanningFailure(
                    f"{plan.engine} engine returned a plan of duration {plan.duration!r} s for the "
                    f"{seg.kind} segment at {first.file}:{first.line}"
                )
            plans.append(plan)
            lines = [b.source.line for b in seg.blocks]
            u_blocks = np.asarray(seg.block_u, dtype=float)
            # verbatim blocks between the blocks of this segment, at their instants
            span_t = np.array(plan.time_at(u_blocks), dtype=float)
            span_t[0], span_t[-1] = 0.0, plan.duration
            span_t = np.minimum(np.maximum.accumulate(span_t), plan.duration)
            for j, b in enumerate(seg.blocks):
                pos = motion_pos.get(id(b))
                if pos is None:
                    continue
                between = [x for x in prog.blocks[placed_upto + 1 : pos] if isinstance(x, Verbatim)]
                if between:
                    items.append(("event_at", t_now + float(span_t[j]), between))
                placed_upto = max(placed_upto, pos)
                block_index[id(b)] = (t_now + float(span_t[j]), t_now + float(span_t[j + 1]))
            items.append(("move", plan, u_blocks, lines, seg.kind))
            t_now += plan.duration
        else:
            plans.append(None)
            blocks = tuple(seg.blocks)
            pos = max((motion_pos.get(id(b), -1) for b in blocks), default=-1)
            own = {id(b) for b in blocks}
            between = [
                x for x in prog.blocks[placed_upto + 1 : pos + 1] if isinstance(x, Verbatim) and id(x) not in own
            ]
            if between:
                items.append(("event_at", t_now, between))
            placed_upto = max(placed_upto, pos)
            line = blocks[0].source.line if blocks else 0
            items.append(("rest", float(seg.dwell or 0.0), line, blocks))
            t_now += float(seg.dwell or 0.0)
    tail = [x for x in prog.blocks[placed_upto + 1 :] if isinstance(x, Verbatim)]
    if tail:
        items.append(("event_at", t_now, tail))
    timeline = build_timeline(items)
    for b in prog.opaque:
        warnings.append(
            f"{b.source.file}:{b.source.line}: '{b.source.text.strip()}' is passed through unplanned: "
            "the motion after it depends on the machine's own state (G-code output only, no stream)"
        )
    return JobResult(
        program=prog,
        segments=segments,
        plans=tuple(plans),
        timeline=timeline,
        limits=limits,
        options=options,
        warnings=tuple(warnings),
        block_index=block_index,
        starts=tuple(starts),
    )
