"""The gate before any output is renamed into place: the timed motion, sampled at the
output's clock, checked from the positions alone with the estimator of ``jerkpost verify``.

What is sampled is what is written:

* a stream (csv, npy): every sample of the stream, t_k = k Ts over the whole program, as
  the writer produces it (the writer hands each chunk of positions to a
  :class:`ClockCheck` before it formats it);
* inverse-time G-code: each resampled feed segment, at the positions r(u(k Ts)) the
  writer turns into G1 moves (before they are rounded to the printed decimals), one run
  per segment (each runs from rest to rest; rapids between them are the controller's);
* blocks-mode G-code: the plan, i.e. the whole timeline at :data:`PLAN_CHECK_PERIOD`.

The estimates are those of :mod:`jerkpost.postproc.verify.check` (the same windows, the same
Savitzky-Golay fits of :mod:`jerkpost.planner.finite_differences`, the machine at rest
before and after each run: ``ends="rest"``).  The samples are float64 with no printed
rounding, so the windows chosen for them are the shortest (3 samples for velocity and
acceleration, 5 for jerk at any ordinary period and coordinate size): the estimator's
rounding term is below 1e-7 of any limit and the allowance decides.

The allowance, :data:`SELF_CHECK_ALLOWANCE`
-------------------------------------------
Each estimate is a weighted mean of the true derivative over its window (the kernel is
non-negative, ``finite_differences`` docstring), so a plan that holds a limit to
``LIMIT_RTOL`` (1e-6) densely shows at most limit * (1 + 1e-6) plus the rounding term.
0.1 % leaves a margin of three orders of magnitude over that, and is ten times tighter
than ``jerkpost verify``'s default 1 %, so what passes here passes ``verify`` of the
stream.  A real fault is far above it: a position step of e in one period Ts adds about
e / Ts to a velocity, e / Ts^2 to an acceleration and e / Ts^3 to a jerk estimate (0.1 mm
at 1 ms: 100 mm/s, 1e5 mm/s^2, 1e8 mm/s^3, i.e. 10^4 times a jerk limit of 10^4 mm/s^3).
A motion over the allowance is an internal error (:class:`SelfCheckFailure`): the
command writes nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from jerkpost.planner import finite_differences as fd
from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.path import AXES
from jerkpost.planner.tolerances import PEAK_TIE_RTOL

from ..errors import InputError
from .check import ORDER, QUANTITIES, Extreme, axis_windows, noise_budget

#: A ratio to a limit up to 1 + SELF_CHECK_ALLOWANCE passes (module docstring).
SELF_CHECK_ALLOWANCE = 1e-3
#: Blocks-mode G-code has no clock of its own: its plan is checked at 1 kHz.
PLAN_CHECK_PERIOD = 1e-3
#: Longest window, in samples each side (only reached for absurdly large coordinates or
#: tiny periods; as in ``jerkpost verify``).
MAX_HALF_WIDTH = 64
UNITS = {"velocity": "mm/s", "acceleration": "mm/s^2", "jerk": "mm/s^3"}


class SelfCheckFailure(RuntimeError):
    """The motion about to be written breaks a limit: an internal error (a bug in the
    planner or a writer), one line naming the program line and the limit."""


@dataclass(frozen=True)
class ClockCheckResult:
    """What the gate found: ``what`` was sampled (``"stream"``, ``"inverse-time
    G-code"``, ``"plan"``) every ``period`` s, ``samples`` in all, in ``runs`` runs from
    rest to rest; per axis and quantity the largest estimate (:class:`Extreme`, its
    ``time`` on the program's clock, ``line`` once :func:`locate` has filled it)."""

    what: str
    period: float
    samples: int
    runs: int
    allowance: float
    extremes: tuple

    @property
    def ok(self) -> bool:
        return all(e.ratio is None or e.ratio <= 1.0 + self.allowance for e in self.extremes)

    def worst(self) -> Extreme | None:
        """The extreme with the largest ratio to its limit (None: no limit at all)."""
        rated = [e for e in self.extremes if e.ratio is not None]
        return max(rated, key=lambda e: e.ratio) if rated else None

    def peak(self, axis: str, quantity: str) -> Extreme:
        return next(e for e in self.extremes if e.axis == axis and e.quantity == quantity)


def position_extent(job) -> np.ndarray:
    """Bound on |position| per axis over the whole program (mm): on each path piece
    |sum_p c_p w^p| <= sum_p |c_p| h^p.  Sets the rounding of float64 samples."""
    ext = np.abs(np.asarray(job.timeline.sample(np.array([0.0])).position[0], dtype=float))
    for plan in job.plans:
        if plan is None:
            continue
        h = np.diff(plan.path.breaks)
        powers = h[:, None] ** np.arange(plan.path.coeffs.shape[1])[None, :]
        bound = np.einsum("ipk,ip->ik", np.abs(plan.path.coeffs), powers)
        ext = np.maximum(ext, bound.max(axis=0))
    return ext


class ClockCheck:
    """Positions every ``period`` s fed in chunks (:meth:`add`), in one or more runs
    (:meth:`begin` ... :meth:`end`), each from rest to rest; :meth:`result` gives the
    largest estimate of each axis and quantity.  Chunked so that a long stream is
    checked in bounded memory: each chunk is estimated with the last samples of the one
    before as its left context, which gives exactly the estimates of the whole run."""

    def __init__(self, limits: AxisLimits, period: float, extent, what: str = "stream",
                 allowance: float = SELF_CHECK_ALLOWANCE):
        self.limits, self.period, self.what, self.allowance = limits, float(period), what, allowance
        # float64 samples: half a unit in the last place of the largest coordinate
        self._delta = 0.5 * np.asarray(extent, dtype=float) * 2.0**-52
        budget = noise_budget(allowance)
        self._windows = [axis_windows(limits, k, self.period, float(self._delta[k]), budget, MAX_HALF_WIDTH)
                         for k in range(3)]
        self._M = max(max(w.values()) for w in self._windows)
        self._best = {(k, q): (-1.0, 0.0, 0) for k in range(3) for q in QUANTITIES}  # value, time, sample
        self._samples = self._runs = 0
        self._buf = None

    def begin(self, t0: float = 0.0) -> None:
        """A new run: its first sample is at time ``t0`` on the program's clock."""
        if self._buf is not None:
            raise RuntimeError("ClockCheck.begin: the run before has not ended")
        self._t0, self._run_start, self._buf = float(t0), self._samples, np.empty((0, 3))
        self._g0 = -self._M  # run index of self._buf[0] (the first M are the rest before)
        self._runs += 1

    def add(self, positions) -> None:
        pos = np.asarray(positions, dtype=float).reshape(-1, 3)
        if pos.shape[0] == 0:
            return
        if self._buf.shape[0] == 0 and self._g0 == -self._M:
            self._buf = np.repeat(pos[:1], self._M, axis=0)  # at rest before the run
        self._samples += pos.shape[0]
        self._estimate(np.concatenate([self._buf, pos]))

    def end(self) -> None:
        if self._buf.shape[0]:
            self._estimate(np.concatenate([self._buf, np.repeat(self._buf[-1:], self._M, axis=0)]))
        self._buf = None

    def _estimate(self, buf: np.ndarray) -> None:
        """Estimates at the samples of ``buf`` with a full window; keep the tail."""
        M, n = self._M, buf.shape[0]
        if n < 2 * M + 1:
            self._buf = buf
            return
        for k in range(3):
            col = buf[:, k]
            if col[0] == col.min() == col.max():
                continue  # an axis at rest: every estimate is 0 (and none is larger so far)
            windows = self._windows[k]
            if all(windows[q] == fd.SHORTEST[ORDER[q]] for q in QUANTITIES):
                found = fd.shortest_peaks(col, self.period, M, n - M)
            else:
                found = {ORDER[q]: fd.peak(col, self.period, ORDER[q], windows[q], M, n - M) for q in QUANTITIES}
            for q in QUANTITIES:
                self._keep(k, q, *found[ORDER[q]])
        self._g0 += n - 2 * M
        self._buf = buf[n - 2 * M :]

    def _keep(self, k: int, q: str, c: int, value: float) -> None:
        """A chunk's largest ``value`` of axis k, quantity q, first reached at buffer
        index c: a new peak if it beats the one so far by more than PEAK_TIE_RTOL (else
        the earlier sample stays where the peak is)."""
        best, t, sample = self._best[(k, q)]
        if value > best * (1.0 + PEAK_TIE_RTOL) or (best <= 0 < value):
            run_index = self._g0 + c
            self._best[(k, q)] = (value, self._t0 + run_index * self.period, self._run_start + run_index)
        elif value > best:
            self._best[(k, q)] = (value, t, sample)

    def result(self) -> ClockCheckResult:
        if self._buf is not None:
            raise RuntimeError("ClockCheck.result: a run has not ended")
        extremes = []
        for k in range(3):
            for q in QUANTITIES:
                value, t, sample = self._best[(k, q)]
                value = max(value, 0.0)
                lim = float(getattr(self.limits, q)[k])
                m = self._windows[k][q]
                extremes.append(Extreme(
                    axis=AXES[k], quantity=q, limit=lim if math.isfinite(lim) else None, value=value,
                    ratio=value / lim if math.isfinite(lim) else None, time=t, sample=sample, line=None,
                    window=m, noise=fd.noise_bound(m, ORDER[q], self.period, float(self._delta[k])),
                ))
        return ClockCheckResult(self.what, self.period, self._samples, self._runs, self.allowance, tuple(extremes))


#: samples of a timeline at most: the self-check takes about 0.4 us a sample (measured
#: 2026-12-22: 1e8 samples, a 1e5 s line at --vx 1e-4, in 41 s), so 2e9 (23 days of
#: motion at 1 ms) is about a quarter of an hour.  A plan longer than that comes from
#: limits or feeds that are off by orders of magnitude (--vx 1e-9 planned a 11 mm line
#: to last 317 years, and its check would have run for 150 years)
MAX_SAMPLES = 2e9


def for_job(job, period: float, what: str) -> ClockCheck:
    """A :class:`ClockCheck` for the outputs of ``job`` at ``period``; an
    :class:`InputError` if that is more than :data:`MAX_SAMPLES` samples."""
    duration = job.timeline.duration
    if duration / period > MAX_SAMPLES:
        raise InputError(job.name, None, (
            f"the plan lasts {duration:.4g} s ({duration / 86400:.3g} days): {duration / period:.3g} samples "
            f"at Ts = {period * 1e3:g} ms for the {what} and its self-check, more than the {MAX_SAMPLES:.0e} "
            f"jerkpost takes ({MAX_SAMPLES * period / 86400:.3g} days at that period); check the limits and the "
            "feeds"))
    return ClockCheck(job.limits, period, position_extent(job), what)


def check_plan(job, period: float = PLAN_CHECK_PERIOD, what: str = "plan") -> ClockCheckResult:
    """The whole timeline of ``job`` sampled every ``period`` s and checked: the gate of
    outputs that have no clock of their own (blocks-mode G-code)."""
    check = for_job(job, period, what)
    check.begin(0.0)
    for smp in job.timeline.chunks(period):
        check.add(smp.position)
    check.end()
    return check.result()


def locate(result: ClockCheckResult, job) -> ClockCheckResult:
    """``result`` with the source line of each extreme (the block running at its time)."""
    times = np.array([e.time for e in result.extremes])
    lines = job.timeline.sample(times, lines=True).line
    return replace(result, extremes=tuple(replace(e, line=int(n)) for e, n in zip(result.extremes, lines)))


def describe(e: Extreme, result: ClockCheckResult, program: str) -> str:
    """One line naming the program line and the limit that ``e`` breaks."""
    unit = UNITS[e.quantity]
    return (
        f"{program}:{e.line}: the {result.what} breaks the {e.axis} {e.quantity} limit: "
        f"{e.value:.4g} {unit} is {e.ratio:.4g} x the limit {e.limit:g} {unit} at t = {e.time:.4f} s "
        f"(self-check every {result.period * 1e3:g} ms, allowance {result.allowance:.2%}); nothing was written"
    )


def gate(result: ClockCheckResult, job) -> ClockCheckResult:
    """``result`` with its lines; raises :class:`SelfCheckFailure` when a limit is broken
    by more than the allowance."""
    result = locate(result, job)
    if not result.ok:
        raise SelfCheckFailure(describe(result.worst(), result, job.name))
    return result
