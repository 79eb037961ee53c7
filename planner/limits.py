"""Machine limits, as explicit per-axis arrays (after Ruckig's ``InputParameter``).

Units: mm/s (velocity), mm/s^2 (acceleration), mm/s^3 (jerk), s (period), mm (chord
error).  ``inf`` means "no limit on this quantity for this axis"; every finite value
given is honoured by every engine.  Zero, negative or NaN values raise
:class:`jerkpost.planner.errors.LimitError` naming the quantity, the axis and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import LimitError
from .path import AXES, N_AXES
from .tolerances import UNIT_INTERVAL_TOL


def _axis_array(name: str, value) -> np.ndarray:
    """Validate one per-axis limit: None -> no limit; scalar -> all axes; else 3 values."""
    if value is None:
        arr = np.full(N_AXES, np.inf)
    else:
        arr = np.array(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(N_AXES, float(arr))
        if arr.shape != (N_AXES,):
            raise LimitError(f"{name} needs one value per axis X, Y, Z; got {np.shape(value)}")
    for k, v in enumerate(arr):
        if np.isnan(v):
            raise LimitError(f"{name}[{AXES[k]}] is not a number")
        if not v > 0:
            raise LimitError(f"{name}[{AXES[k]}] = {v:g} must be > 0")
    arr.setflags(write=False)
    return arr


def _positive_or_none(name: str, value):
    if value is None:
        return None
    v = float(value)
    if np.isnan(v) or not v > 0:
        raise LimitError(f"{name} = {value!r} must be > 0")
    return v


@dataclass(frozen=True)
class AxisLimits:
    """Per-axis bounds |r_k'(u) v| <= velocity[k], |accel_k| <= acceleration[k],
    |j_k| <= jerk[k] (paper eq. 7 for jerk).  Each is a read-only array of 3."""

    jerk: np.ndarray = field(default=None)
    acceleration: np.ndarray = field(default=None)
    velocity: np.ndarray = field(default=None)

    def __post_init__(self):
        object.__setattr__(self, "jerk", _axis_array("jerk", self.jerk))
        object.__setattr__(self, "acceleration", _axis_array("acceleration", self.acceleration))
        object.__setattr__(self, "velocity", _axis_array("velocity", self.velocity))

    @property
    def jerk_only(self) -> bool:
        """True when only jerk is limited: the paper's problem (section 2.1)."""
        return bool(np.all(np.isinf(self.acceleration)) and np.all(np.isinf(self.velocity)))

    def within_path_caps(self, moving, acceleration: float | None = None,
                         jerk: float | None = None) -> "AxisLimits":
        """These limits lowered so that the path's acceleration and jerk vectors stay
        within ``acceleration`` (mm/s^2) and ``jerk`` (mm/s^3) on a path that moves
        the axes ``moving`` (booleans of 3); None: no cap.

        With n moving axes, |a|_2 <= sqrt(n) max_k |a_k|, so |a_k| <= A / sqrt(n) on
        every axis gives |a|_2 <= A, and the same for jerk.  Conservative: exact on a
        move along one axis or along a diagonal of the moving axes, up to sqrt(n) too
        strict where one axis carries the motion.  The velocity limits are unchanged
        (the path speed cap is a feed, :class:`PathConstraints`)."""
        n = max(int(np.count_nonzero(moving)), 1)
        acc, jrk = self.acceleration, self.jerk
        if acceleration is not None:
            acc = np.minimum(acc, _positive_or_none("path acceleration", acceleration) / np.sqrt(n))
        if jerk is not None:
            jrk = np.minimum(jrk, _positive_or_none("path jerk", jerk) / np.sqrt(n))
        if acc is self.acceleration and jrk is self.jerk:
            return self
        return AxisLimits(jerk=jrk, acceleration=acc, velocity=self.velocity)

    def require_jerk(self, moving) -> None:
        """Raise unless every axis in ``moving`` (booleans of 3) has a finite jerk limit."""
        for k in range(N_AXES):
            if moving[k] and not np.isfinite(self.jerk[k]):
                raise LimitError(f"jerk[{AXES[k]}] is needed: the path moves axis {AXES[k]}")


@dataclass(frozen=True)
class PathConstraints:
    """Constraints along the path rather than per axis.

    feed_breaks, feed : the programmed feed (path speed cap, mm/s) is ``feed[i]`` for
        u in [feed_breaks[i], feed_breaks[i + 1]); ``feed_breaks`` runs from 0 to 1 and
        holds the block boundaries mapped into the segment's u.  None: no feed cap.
        A feed that drops at a boundary must already hold at the boundary; a feed that
        rises applies from the boundary on.
    chord_error, period : a controller that interpolates linearly between samples taken
        every ``period`` seconds cuts a chord of sagitta about v^2 period^2 kappa / 8;
        it must stay <= ``chord_error`` (mm).  Both or neither.
    """

    feed_breaks: np.ndarray | None = None
    feed: np.ndarray | None = None
    chord_error: float | None = None
    period: float | None = None

    def __post_init__(self):
        if (self.feed is None) != (self.feed_breaks is None):
            raise LimitError("feed and feed_breaks go together")
        if self.feed is not None:
            f = np.array(self.feed, dtype=float).reshape(-1)
            b = np.array(self.feed_breaks, dtype=float).reshape(-1)
            if b.size != f.size + 1:
                raise LimitError("feed_breaks must have one more value than feed")
            if np.any(np.diff(b) < 0) or abs(b[0]) > UNIT_INTERVAL_TOL or abs(b[-1] - 1) > UNIT_INTERVAL_TOL:
                raise LimitError("feed_breaks must run non-decreasing from 0 to 1")
            bad = np.nonzero(~(f > 0))[0]  # NaN too
            if bad.size:
                raise LimitError(f"feed[{bad[0]}] = {f[bad[0]]:g} mm/s must be > 0")
            f.setflags(write=False)
            b.setflags(write=False)
            object.__setattr__(self, "feed", f)
            object.__setattr__(self, "feed_breaks", b)
            # feed_at's table: consecutive blocks of one feed merged (a boundary between
            # two equal feeds gives that feed from either side), so that a 20,000-block
            # run at one F is searched in 2 breaks, not 20,001
            keep = np.concatenate([[True], f[1:] != f[:-1]])
            object.__setattr__(self, "_feed_table", (np.append(b[:-1][keep], b[-1]), f[keep]))
        object.__setattr__(self, "chord_error", _positive_or_none("chord_error", self.chord_error))
        object.__setattr__(self, "period", _positive_or_none("period", self.period))
        if (self.chord_error is None) != (self.period is None):
            raise LimitError("chord_error and period go together")

    @property
    def empty(self) -> bool:
        return self.feed is None and self.chord_error is None

    @property
    def feed_changes(self) -> np.ndarray:
        """The u where the feed changes (block boundaries between equal feeds left
        out), with 0 and 1; an empty array without a feed cap."""
        if self.feed is None:
            return np.zeros(0)
        inner = self.feed_breaks[1:-1][self.feed[1:] != self.feed[:-1]]
        return np.concatenate([[0.0], inner, [1.0]])

    def feed_at(self, u, side: str = "right") -> np.ndarray:
        """Feed cap (mm/s) at u; inf where there is none.  At a block boundary
        ``side='right'`` gives the next block's feed."""
        u = np.asarray(u, dtype=float)
        if self.feed is None:
            return np.full(u.shape, np.inf)
        breaks, feed = self._feed_table
        idx = np.minimum(np.maximum(np.searchsorted(breaks, u, side=side) - 1, 0), feed.size - 1)
        return feed[idx]
