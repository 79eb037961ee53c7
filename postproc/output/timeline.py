"""The whole program in time: segment plans back to back, pauses as time at rest.

A :class:`Timeline` is a sequence of spans on one global clock starting at 0:

* :class:`MoveSpan` -- one planned segment (a :class:`jerkpost.planner.plan.Plan`) from ``t0`` to
  ``t0 + plan.duration``, with the block boundaries of its source blocks in the
  segment's parameter u so that each instant knows its source line;
* :class:`RestSpan` -- the machine standing still at ``position`` for ``duration``
  seconds (a dwell, or zero seconds for a stop, a tool change, an opaque block).

Verbatim blocks sit at instants (:attr:`Timeline.events`): a block between two
segments at the boundary time, a block inside a segment at the time the plan passes
the boundary of the motion blocks around it.

Evaluation is vectorised over any array of global times (:meth:`Timeline.sample`);
:meth:`Timeline.chunks` walks the fixed-period grid t_k = k Ts in bounded chunks so a
one-hour program at 1 kHz is never held whole in memory.  Positions come from the
plan's exact evaluation r(u(t)) (and the chain rule for derivatives), never from
re-integration.  Units: mm, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator, NamedTuple

import numpy as np

from jerkpost.planner.plan import Plan
from jerkpost.planner.tolerances import CLOCK_RTOL

#: Samples per chunk when walking the fixed-period grid (about 64k x 14 doubles).
CHUNK = 65536


@dataclass(frozen=True, eq=False)
class MoveSpan:
    """A planned segment on the global clock.

    u_blocks: (n + 1,) boundaries of the segment's n source blocks in u;
    lines: (n,) source line of each block.
    """

    t0: float
    plan: Plan
    u_blocks: np.ndarray
    lines: np.ndarray
    kind: str = "feed"

    @property
    def duration(self) -> float:
        return self.plan.duration

    @property
    def t1(self) -> float:
        return self.t0 + self.plan.duration

    def block_times(self) -> np.ndarray:
        """Global times at which the plan passes the block boundaries (n + 1,)."""
        t = self.plan.time_at(self.u_blocks)
        t = np.asarray(t, dtype=float).copy()
        t[0], t[-1] = 0.0, self.plan.duration
        return self.t0 + np.maximum.accumulate(t)


@dataclass(frozen=True, eq=False)
class RestSpan:
    """The machine at rest at ``position`` from ``t0`` for ``duration`` s; ``line`` is the
    source line of the block that holds it there (the dwell), 0 if none."""

    t0: float
    duration: float
    position: np.ndarray
    line: int = 0

    @property
    def t1(self) -> float:
        return self.t0 + self.duration


class Sample(NamedTuple):
    """Timeline state at times ``t``: arrays of shape (n,) and (n, 3).  Derivatives and
    ``line`` are None when they were not asked for."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray | None
    acceleration: np.ndarray | None
    jerk: np.ndarray | None
    line: np.ndarray | None


class Timeline:
    """Spans back to back from t = 0; see the module docstring."""

    def __init__(self, spans, events=(), start_position=None):
        spans = tuple(spans)
        self._spans = spans
        self._t0 = np.array([s.t0 for s in spans], dtype=float)
        self._duration = float(spans[-1].t1) if spans else 0.0
        self.events = tuple(events)
        if start_position is None:
            start_position = np.zeros(3)
        self._start = np.asarray(start_position, dtype=float)

    @property
    def spans(self) -> tuple:
        return self._spans

    @property
    def duration(self) -> float:
        return self._duration

    def n_samples(self, period: float) -> int:
        """Samples on the fixed grid t_k = k * period, k = 0 .. ceil(T / period): the last
        one at or after the end, where the machine is at rest."""
        if self._duration <= 0:
            return 1
        return int(math.ceil(self._duration / period - CLOCK_RTOL)) + 1

    def sample(self, t, derivatives: int = 0, lines: bool = False) -> Sample:
        """Axis position (and derivatives up to ``derivatives``, 0..3, and source line)
        at global times ``t`` (clipped to [0, T])."""
        t = np.asarray(t, dtype=float).reshape(-1)
        n = t.size
        tc = np.clip(t, 0.0, self._duration)
        pos = np.empty((n, 3))
        ders = [np.zeros((n, 3)) for _ in range(derivatives)]
        line = np.zeros(n, dtype=np.int64) if lines else None
        if not self._spans:
            pos[:] = self._start
            return Sample(t, pos, *_pad(ders), line)
        idx = np.clip(np.searchsorted(self._t0, tc, side="right") - 1, 0, len(self._spans) - 1)
        # spans of zero duration never own a sample: searchsorted picks the last span
        # starting at or before t, which is the one running at t.
        order_breaks = np.flatnonzero(np.diff(idx)) + 1
        if np.all(np.diff(idx) >= 0):
            starts = np.concatenate([[0], order_breaks])
            ends = np.concatenate([order_breaks, [n]])
            groups = ((idx[a], slice(a, b)) for a, b in zip(starts, ends))
        else:
            groups = ((k, np.flatnonzero(idx == k)) for k in np.unique(idx))
        for k, sel in groups:
            span = self._spans[k]
            local = tc[sel] - span.t0
            if isinstance(span, RestSpan):
                pos[sel] = span.position
                if lines:
                    line[sel] = span.line
                continue
            if derivatives == 0:
                st = span.plan.state(local)
                pos[sel] = span.plan.path(st.u)
            else:
                st = span.plan.state(local)
                kin = span.plan.kinematics(local)
                pos[sel] = kin.position
                for d in range(derivatives):
                    ders[d][sel] = kin[d + 1]
            if lines:
                b = np.clip(np.searchsorted(span.u_blocks, st.u, side="right") - 1, 0, span.lines.size - 1)
                line[sel] = span.lines[b]
        return Sample(t, pos, *_pad(ders), line)

    def chunks(self, period: float, derivatives: int = 0, lines: bool = False, chunk: int = CHUNK) -> Iterator[Sample]:
        """The fixed-period grid t_k = k * period in chunks of at most ``chunk`` samples."""
        total = self.n_samples(period)
        for k0 in range(0, total, chunk):
            k = np.arange(k0, min(k0 + chunk, total), dtype=np.float64)
            yield self.sample(k * period, derivatives, lines)


def _pad(ders):
    ders = list(ders) + [None] * (3 - len(ders))
    return ders[:3]


@dataclass(frozen=True, eq=False)
class MoveItem:
    """A planned segment, for :func:`build_timeline`: its plan, the u of its source blocks'
    boundaries, their source lines, and whether it is a "feed" or a "rapid" segment."""

    plan: Plan
    u_blocks: np.ndarray
    lines: np.ndarray
    kind: str = "feed"


@dataclass(frozen=True, eq=False)
class RestItem:
    """The machine at rest for ``duration`` s (a dwell; 0 for a stop), held there by the
    block at ``line``; ``blocks`` are the verbatim blocks that happen at its start."""

    duration: float
    line: int
    blocks: tuple = ()


@dataclass(frozen=True, eq=False)
class EventItem:
    """Verbatim blocks that need no rest, at global time ``t``."""

    t: float
    blocks: tuple


def build_timeline(items) -> Timeline:
    """Lay out planned segments and pauses back to back.

    ``items``: :class:`MoveItem`, :class:`RestItem` and :class:`EventItem` in program
    order.  A rest takes its position from the end of the move before it (or the start of
    the first move).  Returns the :class:`Timeline` with its events.
    """
    items = list(items)
    first_move = next((it for it in items if isinstance(it, MoveItem)), None)
    position = np.asarray(first_move.plan.path(np.array(0.0)), dtype=float) if first_move else np.zeros(3)
    start = position.copy()
    spans, events = [], []
    t = 0.0
    for it in items:
        if isinstance(it, MoveItem):
            span = MoveSpan(t, it.plan, np.asarray(it.u_blocks, dtype=float), np.asarray(it.lines, dtype=np.int64),
                            it.kind)
            spans.append(span)
            t = span.t1
            position = np.asarray(it.plan.path(np.array(1.0)), dtype=float)
        elif isinstance(it, RestItem):
            events.extend((t, b) for b in it.blocks)
            spans.append(RestSpan(t, float(it.duration), position.copy(), int(it.line)))
            t += float(it.duration)
        elif isinstance(it, EventItem):
            events.extend((float(it.t), b) for b in it.blocks)
        else:
            raise TypeError(f"not a timeline item: {it!r}")
    events.sort(key=lambda e: e[0])  # stable: program order among equal times
    return Timeline(spans, events, start)
