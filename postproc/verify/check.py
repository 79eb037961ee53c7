"""``jerkpost verify``: check any timed motion against a machine's axis limits.

The motion is a stream of samples -- jerkpost's own output, another planner's, or a
controller's recorded trace (LinuxCNC ``halsampler``): a time stamp and the axis
positions every period Ts.  Axis velocity, acceleration and jerk are estimated with
:mod:`jerkpost.planner.finite_differences` (local least-squares polynomial fits whose window is
chosen from Ts and the precision the positions were printed with, so that rounding
moves no estimate by more than half the allowance), and the largest ratio to each limit
is reported per axis with the time -- and, given the program, the source line -- where it
happens.  Also reported: whether the motion starts and ends at rest and, given the
program, the largest distance from the programmed path.

Streams
-------
CSV   : a header naming the columns; ``t`` and any of ``x``, ``y``, ``z`` (any case) are
        used, other columns are ignored except ``line`` (the source line, as jerkpost
        writes it).  Numbers as printed: their precision is read from the text.
.npy  : a structured array with fields ``t`` and any of ``x``, ``y``, ``z`` (and
        ``line``), or a plain 2-D float array whose columns are t, x[, y[, z]].  Its
        precision is found from the data (values that are all multiples of 10^-d were
        printed to d decimals; otherwise float64 rounding).
The samples must be taken at a fixed period (time stamps may be rounded: the period is
fitted, and jitter counts as position error v * jitter).

Verdict (exit status): 0 when every ratio is <= 1 + allowance (default 1 %), 3 when one is
not, 2 for bad input (``FILE:LINE: message``).

The machine is taken to be at rest before the first sample and after the last
(``--ends rest``, right for a whole program); ``--ends trim`` checks only the samples
with a full estimation window on both sides, for a fragment of a trace.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from jerkpost.planner import finite_differences as fd
from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.path import AXES

from ..errors import InputError

#: Default allowance: a ratio to a limit up to 1 + ALLOWANCE passes.
DEFAULT_ALLOWANCE = 0.01
#: Fraction of the allowance given to rounding noise (the window is chosen from it).
NOISE_SHARE = 0.5
#: The windows are chosen as if the allowance were at least this (see verify_stream).
MIN_ALLOWANCE_FOR_WINDOWS = 0.002
#: Longest estimation window, in samples each side.
MAX_HALF_WIDTH = 4000
#: Samples read to find the printed precision of a CSV.
PRECISION_SAMPLE = 20000
QUANTITIES = ("velocity", "acceleration", "jerk")
ORDER = {"velocity": 1, "acceleration": 2, "jerk": 3}


# ----------------------------------------------------------------------------------
# Streams
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Stream:
    """Samples read from a file: t (n,), positions (n, len(axes)) in mm, ``axes`` the
    axis indices present (0, 1, 2), ``quantum[j]`` the printed resolution of column j
    (mm; 0 when exact), ``time_quantum`` that of t, ``line`` the source line column or
    None, ``rows`` the file line (CSV) or row index (npy) of each sample."""

    name: str
    t: np.ndarray
    positions: np.ndarray
    axes: tuple
    quantum: tuple
    time_quantum: float
    line: np.ndarray | None = None
    first_row: int = 2


def _token_precision(tokens) -> tuple[int, int]:
    """(largest number of decimals, largest number of significant digits) of printed
    numbers, exponent notation included ("1.25e-3" has 5 decimals, 3 digits)."""
    max_dec, max_sig = 0, 0
    for tok in tokens:
        s = tok.strip().lower()
        if not s:
            continue
        exp = 0
        if "e" in s:
            s, _, e = s.partition("e")
            try:
                exp = int(e)
            except ValueError:
                continue
        s = s.lstrip("+-")
        whole, _, frac = s.partition(".")
        dec = len(frac) - exp
        digits = (whole + frac).lstrip("0")
        max_dec = max(max_dec, dec)
        max_sig = max(max_sig, len(digits))
    return max_dec, max_sig


def _quantum_from_print(max_abs: float, max_dec: int, max_sig: int) -> float:
    """Resolution of numbers printed with at most ``max_dec`` decimals and ``max_sig``
    significant digits, at the largest magnitude ``max_abs``: fixed-decimal printing
    gives 10^-dec, %g printing 10^(floor(log10 |x|) + 1 - sig); the coarser one holds."""
    q = 10.0 ** (-max_dec)
    if max_abs > 0 and max_sig > 0:
        q = max(q, 10.0 ** (math.floor(math.log10(max_abs)) + 1 - max_sig))
    return q


def _quantum_from_data(x: np.ndarray) -> float:
    """Resolution of float data: 10^-d for the fewest decimals d <= 12 that represent
    every value, else float64 rounding of the largest value."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return 0.0
    big = float(np.max(np.abs(x)))
    if big == 0:
        return 0.0
    for d in range(0, 13):
        scaled = x * 10.0**d
        if big * 10.0**d > 2.0**50:
            break
        if np.all(np.abs(scaled - np.rint(scaled)) <= 1e-6 + 4e-16 * np.abs(scaled)):
            return 10.0 ** (-d)
    return big * 2.0**-52


def read_stream(path: str) -> Stream:
    """Read a CSV or .npy stream; raise :class:`InputError` naming file and line."""
    if str(path).lower().endswith(".npy"):
        return _read_npy(str(path))
    return _read_csv(str(path))


def _read_csv(path: str) -> Stream:
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            header = f.readline()
            body = f.read()
    except OSError as e:
        raise InputError(path, None, f"cannot read stream: {e.strerror}") from None
    if not header.strip():
        raise InputError(path, 1, "empty stream: expected a header such as t,x,y,z")
    names = [h.strip().strip('"').lower() for h in header.strip().split(",")]
    if "t" not in names:
        raise InputError(path, 1, f"no 't' column in the header ({header.strip()!r}); expected e.g. t,x,y,z")
    axes = tuple(k for k, a in enumerate("xyz") if a in names)
    if not axes:
        raise InputError(path, 1, "no axis column (x, y or z) in the header")
    cols = [names.index("t")] + [names.index("xyz"[k]) for k in axes]
    line_col = names.index("line") if "line" in names else None
    lines = body.splitlines()
    # drop trailing blank lines only
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(path, 2, "no samples after the header")
    use = cols + ([line_col] if line_col is not None else [])
    try:
        data = np.loadtxt(lines, delimiter=",", usecols=use, ndmin=2, dtype=float)
    except ValueError:
        _locate_bad_row(path, lines, names, use)
        raise InputError(path, None, "cannot read the samples") from None
    if not np.all(np.isfinite(data)):
        row = int(np.flatnonzero(~np.all(np.isfinite(data), axis=1))[0])
        raise InputError(path, row + 2, "not a finite number")
    # printed precision, from a sample of the rows
    step = max(1, len(lines) // PRECISION_SAMPLE)
    sample = [ln.split(",") for ln in lines[::step]]
    quanta = []
    for j, c in enumerate(cols):
        dec, sig = _token_precision(r[c] for r in sample if c < len(r))
        quanta.append(_quantum_from_print(float(np.max(np.abs(data[:, j]))), dec, sig))
    t_q = quanta[0]
    return Stream(
        name=path,
        t=data[:, 0],
        positions=data[:, 1 : 1 + len(axes)],
        axes=axes,
        quantum=tuple(quanta[1:]),
        time_quantum=t_q,
        line=data[:, -1].astype(np.int64) if line_col is not None else None,
        first_row=2,
    )


def _locate_bad_row(path, lines, names, use) -> None:
    for i, ln in enumerate(lines):
        parts = ln.split(",")
        if len(parts) <= max(use):
            raise InputError(path, i + 2, f"expected {len(names)} columns ({','.join(names)}), found {len(parts)}")
        for c in use:
            try:
                float(parts[c])
            except ValueError:
                raise InputError(path, i + 2, f"column {names[c]!r}: {parts[c].strip()!r} is not a number") from None


def _read_npy(path: str) -> Stream:
    try:
        arr = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise InputError(path, None, "stream not found") from None
    except (OSError, ValueError) as e:
        raise InputError(path, None, f"not a readable .npy array: {e}") from None
    line = None
    if arr.dtype.names:
        names = {n.lower(): n for n in arr.dtype.names}
        if "t" not in names:
            raise InputError(path, None, f"no field 't' (fields: {', '.join(arr.dtype.names)})")
        axes = tuple(k for k, a in enumerate("xyz") if a in names)
        if not axes:
            raise InputError(path, None, "no axis field (x, y or z)")
        t = np.asarray(arr[names["t"]], dtype=float).reshape(-1)
        pos = np.column_stack([np.asarray(arr[names["xyz"[k]]], dtype=float).reshape(-1) for k in axes])
        if "line" in names:
            line = np.asarray(arr[names["line"]]).astype(np.int64).reshape(-1)
    else:
        if arr.ndim != 2 or not 2 <= arr.shape[1] <= 4:
            raise InputError(path, None, f"a plain array must have shape (n, 2..4) = columns t, x[, y[, z]]; got {arr.shape}")
        arr = np.asarray(arr, dtype=float)
        t = arr[:, 0]
        pos = arr[:, 1:]
        axes = tuple(range(pos.shape[1]))
    if t.size < 1:
        raise InputError(path, None, "no samples")
    bad = ~(np.isfinite(t) & np.all(np.isfinite(pos), axis=1))
    if np.any(bad):
        raise InputError(path, None, f"sample {int(np.flatnonzero(bad)[0])} is not finite")
    return Stream(
        name=path,
        t=t,
        positions=pos,
        axes=axes,
        quantum=tuple(_quantum_from_data(pos[:, j]) for j in range(pos.shape[1])),
        time_quantum=_quantum_from_data(t),
        line=line,
        first_row=0,
    )


# ----------------------------------------------------------------------------------
# Programmed path (for --program)
# ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ProgrammedPath:
    """The programmed path as a dense polyline: vertices (n, 3), ``block`` (n - 1,) the
    index into ``lines`` of the block each polyline segment belongs to."""

    vertices: np.ndarray
    block: np.ndarray
    lines: np.ndarray

    @classmethod
    def from_program(cls, program, spacing: float | None = None) -> "ProgrammedPath":
        motions = [m for m in program.motions]
        if not motions:
            raise InputError(program.name, None, "the program has no moves")
        lengths = np.array([_geom_length(m.geometry) for m in motions])
        total = float(lengths.sum())
        if spacing is None:
            spacing = max(total / 2.0e6, 2.0e-3) if total > 0 else 1.0
        verts, owner = [], []
        for i, m in enumerate(motions):
            n = int(min(max(2, math.ceil(lengths[i] / spacing) + 1), 200000))
            verts.append(_geom_eval(m.geometry, np.linspace(0.0, 1.0, n)))
            owner.append(np.full(n, i))
        v = np.concatenate(verts)
        # segment k joins vertex k and k + 1 and belongs to the block of its end vertex
        # (so the joint between two blocks, normally of zero length, goes to the second)
        b = np.concatenate(owner)[1:]
        return cls(v, b, np.array([m.source.line for m in motions], dtype=np.int64))

    def nearest(self, points: np.ndarray, chunk: int = 200000):
        """(distance, source line) of each point to the polyline."""
        from scipy.spatial import cKDTree

        v = self.vertices
        tree = cKDTree(v)
        a, b = v[:-1], v[1:]
        ab = b - a
        ab2 = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300)
        n_seg = ab.shape[0]
        dist = np.empty(points.shape[0])
        line = np.empty(points.shape[0], dtype=np.int64)
        kq = min(4, v.shape[0])
        for c0 in range(0, points.shape[0], chunk):
            p = points[c0 : c0 + chunk]
            _, idx = tree.query(p, k=kq)
            idx = idx.reshape(p.shape[0], -1)
            cand = np.concatenate([idx - 1, idx], axis=1)
            cand = np.clip(cand, 0, n_seg - 1)
            aa, dd = a[cand], ab[cand]
            w = np.einsum("nkj,nkj->nk", p[:, None, :] - aa, dd) / ab2[cand]
            w = np.clip(w, 0.0, 1.0)
            foot = aa + w[..., None] * dd
            d = np.linalg.norm(p[:, None, :] - foot, axis=-1)
            best = np.argmin(d, axis=1)
            dist[c0 : c0 + chunk] = d[np.arange(p.shape[0]), best]
            line[c0 : c0 + chunk] = self.lines[self.block[cand[np.arange(p.shape[0]), best]]]
        return dist, line


def _geom_eval(g, s: np.ndarray) -> np.ndarray:
    return np.asarray(g.evaluate(s), dtype=float).reshape(-1, 3)


def _geom_length(g) -> float:
    length = getattr(g, "length", None)
    if length is not None:
        return float(length)
    pts = _geom_eval(g, np.linspace(0.0, 1.0, 257))
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


# ----------------------------------------------------------------------------------
# The check
# ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class Extreme:
    """The largest |value| of one quantity on one axis, and where it happens."""

    axis: str
    quantity: str
    limit: float | None
    value: float
    ratio: float | None
    time: float
    sample: int
    line: int | None
    window: int  # samples each side of the estimation window
    noise: float  # bound on the rounding error of the estimate (same units)

    @property
    def holds(self) -> bool | None:
        return None if self.ratio is None else bool(self.ratio <= 1.0)


@dataclass(frozen=True)
class RestCheck:
    at_rest: bool
    velocity: float  # largest |axis velocity| at the end, mm/s
    acceleration: float  # largest |axis acceleration| at the end, mm/s^2


@dataclass(frozen=True)
class VerifyReport:
    stream: str
    samples: int
    period: float
    duration: float
    allowance: float
    extremes: tuple
    start: RestCheck
    end: RestCheck
    deviation: float | None = None
    deviation_time: float | None = None
    deviation_line: int | None = None
    warnings: tuple = field(default_factory=tuple)
    #: the largest deviation from the programmed path that passes (mm; None: reported only)
    max_deviation: float | None = None

    @property
    def limits_hold(self) -> bool:
        return all(e.ratio is None or e.ratio <= 1.0 + self.allowance for e in self.extremes)

    @property
    def on_path(self) -> bool:
        return self.max_deviation is None or self.deviation is None or self.deviation <= self.max_deviation

    @property
    def ok(self) -> bool:
        return self.limits_hold and self.on_path

    def worst(self, quantity: str) -> float | None:
        """Largest ratio to the limit of one quantity over the axes (None: no limit)."""
        r = [e.ratio for e in self.extremes if e.quantity == quantity and e.ratio is not None]
        return max(r) if r else None

    def to_dict(self) -> dict:
        d = asdict(self)
        d["ok"] = self.ok
        d["exit_status"] = 0 if self.ok else 3
        return _jsonable(d)


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def noise_budget(allowance: float) -> float:
    """The share of the allowance that rounding may take (the windows are chosen for it):
    NOISE_SHARE of the allowance, and never less than NOISE_SHARE of
    MIN_ALLOWANCE_FOR_WINDOWS (a zero allowance still needs some room)."""
    return NOISE_SHARE * max(allowance, MIN_ALLOWANCE_FOR_WINDOWS)


def axis_windows(limits: AxisLimits, axis: int, period: float, error_bound: float, budget: float,
                 max_half: int) -> dict:
    """Half-width of the estimation window of each quantity on one axis: the shortest
    for which positions off by at most ``error_bound`` (mm) move the estimate by at most
    ``budget`` x the limit (:func:`jerkpost.planner.finite_differences.choose_half_width`);
    the shortest possible where the axis has no such limit."""
    out = {}
    for q in QUANTITIES:
        d = ORDER[q]
        lim = float(getattr(limits, q)[axis])
        if math.isfinite(lim):
            out[q] = fd.choose_half_width(d, period, error_bound, budget * lim, max_half)
        else:
            out[q] = fd.min_half_width(d)
    return out


def largest(estimate: np.ndarray) -> tuple[int, float]:
    """(index, value) of the largest |estimate| (NaN where a window did not fit is
    skipped), the index the first that reaches it to PEAK_TIE_RTOL
    (:func:`jerkpost.planner.finite_differences.first_peak`); index -1 when there is
    none."""
    a = np.abs(estimate)
    if a.size == 0 or np.all(np.isnan(a)):
        return -1, math.nan
    return fd.first_peak(np.where(np.isnan(a), 0.0, a))


@dataclass(frozen=True)
class _Clock:
    """The sample times of a stream read as a regular clock."""

    times: np.ndarray
    period: float
    jitter: float


def _stream_clock(stream: Stream) -> _Clock:
    """t_i = start + i T fitted to the time stamps; a step far from T is bad input."""
    try:
        reg = fd.regular_times(stream.t)
    except ValueError as e:
        raise InputError(stream.name, None, f"time column: {e}") from None
    steps = np.diff(stream.t)
    nominal = float(np.median(steps))
    irregular = np.abs(steps - nominal) > 0.25 * nominal
    if np.any(irregular):
        i = int(np.flatnonzero(irregular)[0])
        raise InputError(
            stream.name,
            stream.first_row + i + 1,
            f"not sampled at a fixed period: t steps by {steps[i]:.6g} s where the period is {nominal:.6g} s",
        )
    return _Clock(reg.start + np.arange(stream.t.size) * reg.period, reg.period, reg.jitter)


@dataclass(frozen=True)
class _Deviation:
    """The largest distance from the programmed path, when there was and when, and the
    source line of every sample (None without a program)."""

    distance: float | None = None
    time: float | None = None
    line: int | None = None
    lines: np.ndarray | None = None


def _deviation(stream: Stream, program, times: np.ndarray) -> _Deviation:
    if program is None:
        return _Deviation(lines=stream.line)
    path = ProgrammedPath.from_program(program)
    full = np.zeros((stream.t.size, 3))
    full[:, list(stream.axes)] = stream.positions
    if len(stream.axes) < 3:
        # axes missing from the stream are taken at the programmed start
        start = _geom_eval(program.motions[0].geometry, np.array([0.0]))[0]
        for k in range(3):
            if k not in stream.axes:
                full[:, k] = start[k]
    dist, near_line = path.nearest(full)
    i = int(np.argmax(dist))
    lines = stream.line if stream.line is not None else near_line
    return _Deviation(float(dist[i]), float(times[i]), int(lines[i]), lines)


def _axis_extremes(stream: Stream, j: int, clock: _Clock, limits: AxisLimits, allowance: float, ends: str,
                   lines) -> tuple[list, dict, dict, list]:
    """Column j of the stream: the :class:`Extreme` of each quantity, the estimates,
    the windows (m, noise) and the warnings."""
    k = stream.axes[j]
    x = stream.positions[:, j]
    n, T = x.size, clock.period
    speed = float(np.max(np.abs(np.diff(x)))) / T if n > 1 else 0.0
    # a column that never changes is exact: its derivatives are 0
    delta = 0.0 if np.ptp(x) == 0 else 0.5 * stream.quantum[j] + speed * clock.jitter
    budget = noise_budget(allowance)
    max_half = max(fd.min_half_width(3), min(MAX_HALF_WIDTH, (n - 1) // 2))
    windows = axis_windows(limits, k, T, delta, budget, max_half)
    extremes, est, win, warnings = [], {}, {}, []
    for q in QUANTITIES:
        m, lim = windows[q], float(getattr(limits, q)[k])
        est[q] = fd.estimate(x, T, ORDER[q], m, ends=ends)
        noise = fd.noise_bound(m, ORDER[q], T, delta)
        win[q] = (m, noise)
        i, value = largest(est[q])
        if i < 0:
            raise InputError(stream.name, None, f"stream too short for a {2 * m + 1}-sample window")
        if math.isfinite(lim) and noise > budget * lim * (1 + 1e-9):
            warnings.append(
                f"{AXES[k]} {q}: the printed precision ({stream.quantum[j]:.3g} mm at Ts = {T:.3g} s) "
                f"leaves a rounding error up to {noise / lim:.2%} of the limit even with a "
                f"{2 * m + 1}-sample window; print more digits to check within {allowance:.2%}"
            )
        extremes.append(Extreme(
            axis=AXES[k], quantity=q, limit=lim if math.isfinite(lim) else None, value=value,
            ratio=value / lim if math.isfinite(lim) else None, time=float(clock.times[i]), sample=i,
            line=int(lines[i]) if lines is not None else None, window=m, noise=noise,
        ))
    return extremes, est, win, warnings


def verify_stream(
    stream: Stream,
    limits: AxisLimits,
    allowance: float = DEFAULT_ALLOWANCE,
    program=None,
    ends: str = "rest",
) -> VerifyReport:
    """Check ``stream`` against ``limits``; returns plain data (see :class:`VerifyReport`).

    ``program`` (a :class:`jerkpost.postproc.gcode.program.Program`) adds source lines and the
    deviation from the programmed path.
    """
    if not (allowance >= 0 and math.isfinite(allowance)):
        raise ValueError(f"allowance = {allowance!r} must be >= 0")
    if stream.t.size == 1:
        return _one_sample(stream, limits, allowance, program)
    clock = _stream_clock(stream)
    dev = _deviation(stream, program, clock.times)
    extremes, warnings = [], []
    rest_start, rest_end = [], []
    for j, k in enumerate(stream.axes):
        axis_ext, est, win, warn = _axis_extremes(stream, j, clock, limits, allowance, ends, dev.lines)
        extremes.extend(axis_ext)
        warnings.extend(warn)
        ev, ea = est["velocity"], est["acceleration"]
        ok_v = np.flatnonzero(np.isfinite(ev) & np.isfinite(ea))
        tol_v, tol_a = _rest_tolerance(k, limits, axis_ext, win, clock.period, allowance)
        for i, out in ((ok_v[0], rest_start), (ok_v[-1], rest_end)):
            out.append((abs(float(ev[i])), abs(float(ea[i])), tol_v, tol_a))
    return VerifyReport(
        stream=stream.name,
        samples=stream.t.size,
        period=clock.period,
        duration=float(clock.times[-1] - clock.times[0]),
        allowance=allowance,
        extremes=tuple(extremes),
        start=_rest(rest_start),
        end=_rest(rest_end),
        deviation=dev.distance,
        deviation_time=dev.time,
        deviation_line=dev.line,
        warnings=tuple(warnings),
    )


def _one_sample(stream: Stream, limits: AxisLimits, allowance: float, program) -> VerifyReport:
    """A stream of one sample holds one position: every derivative is 0, so every
    limit holds, and it is at rest at both ends (jerkpost writes one for a program
    with no moves).  With a program it must have no moves either (a program that moves
    is not followed by a stream that does not), and then there is no deviation."""
    if program is not None and list(program.motions):
        raise InputError(stream.name, stream.first_row, "a stream of one sample does not follow a program with moves")
    line = int(stream.line[0]) if stream.line is not None else None
    extremes = []
    for k in stream.axes:
        for q in QUANTITIES:
            lim = float(getattr(limits, q)[k])
            finite = math.isfinite(lim)
            extremes.append(Extreme(axis=AXES[k], quantity=q, limit=lim if finite else None, value=0.0,
                                    ratio=0.0 if finite else None, time=float(stream.t[0]), sample=0, line=line,
                                    window=0, noise=0.0))
    rest = RestCheck(True, 0.0, 0.0)
    return VerifyReport(stream=stream.name, samples=1, period=math.nan, duration=0.0, allowance=allowance,
                        extremes=tuple(extremes), start=rest, end=rest)


def _rest_tolerance(k, limits, extremes, win, T, allowance):
    """Largest end velocity and acceleration estimates that a motion at rest at the end
    can show.  With ``ends="rest"`` the estimate at the end sample is a mean over a
    window that reaches into the motion; the worst motion from rest, jerk J_ref from the
    first instant (x = J_ref t^3 / 6, J_ref the jerk limit or the largest jerk
    measured), gives the bias, to which the rounding bound and the allowance of the
    velocity (acceleration) scale are added."""

    def scale(q):
        lim = float(getattr(limits, q)[k])
        if math.isfinite(lim):
            return lim
        return next(e.value for e in extremes if e.axis == AXES[k] and e.quantity == q)

    j_ref = scale("jerk")
    tols = []
    for q in ("velocity", "acceleration"):
        m, noise = win[q]
        tt = np.arange(2 * m + 1) * T
        bias = abs(float(fd.estimate(j_ref * tt**3 / 6, T, ORDER[q], m, ends="rest")[0]))
        tols.append(bias + noise + allowance * scale(q) + 1e-12)
    return tols


def _rest(values) -> RestCheck:
    """At rest when every axis's end velocity and acceleration are within tolerance."""
    ok = all(v <= tv and a <= ta for v, a, tv, ta in values)
    return RestCheck(bool(ok), max(v for v, *_ in values), max(a for _, a, *_ in values))


# ----------------------------------------------------------------------------------
# Text output
# ----------------------------------------------------------------------------------
def format_report(rep: VerifyReport) -> str:
    clock = (f"{rep.samples} samples, Ts = {rep.period * 1e3:.6g} ms, {rep.duration:.6g} s" if rep.samples > 1
             else "1 sample (one position held: no motion)")
    out = [
        f"{rep.stream}: {clock}",
        f"{'axis':4} {'quantity':12} {'max |value|':>14} {'limit':>10} {'ratio':>8}  {'at t (s)':>10}  {'line':>6}  window",
    ]
    for e in rep.extremes:
        lim = "-" if e.limit is None else f"{e.limit:g}"
        ratio = "-" if e.ratio is None else f"{e.ratio:.4f}"
        flag = "" if e.ratio is None or e.ratio <= 1 + rep.allowance else "  EXCEEDS"
        line = "-" if e.line is None else str(e.line)
        out.append(
            f"{e.axis:4} {e.quantity:12} {e.value:14.6g} {lim:>10} {ratio:>8}  {e.time:10.4f}  {line:>6}  "
            f"{2 * e.window + 1} (noise <= {e.noise:.3g}){flag}"
        )
    out.append(
        f"starts at rest: {'yes' if rep.start.at_rest else 'no'} (|v| {rep.start.velocity:.3g} mm/s, |a| {rep.start.acceleration:.3g} mm/s^2); "
        f"ends at rest: {'yes' if rep.end.at_rest else 'no'} (|v| {rep.end.velocity:.3g} mm/s, |a| {rep.end.acceleration:.3g} mm/s^2)"
    )
    if rep.deviation is not None:
        out.append(f"largest deviation from the programmed path: {rep.deviation:.6g} mm at t = {rep.deviation_time:.4f} s, line {rep.deviation_line}")
    for w in rep.warnings:
        out.append(f"warning: {w}")
    verdict = f"{'every limit holds' if rep.limits_hold else 'a limit is exceeded'} (allowance {rep.allowance:.2%})"
    if rep.max_deviation is not None and rep.deviation is not None:
        verdict += (f"; on the programmed path (within --max-deviation {rep.max_deviation:g} mm)" if rep.on_path else
                    f"; off the programmed path ({rep.deviation:.4g} mm from it, more than --max-deviation "
                    f"{rep.max_deviation:g} mm)")
    out.append(f"verdict: {verdict}")
    return "\n".join(out)


def verify_files(stream_path: str, limits: AxisLimits, allowance: float = DEFAULT_ALLOWANCE,
                 program_file: str | None = None, ends: str = "rest", reader=None,
                 max_deviation: float | None = None) -> VerifyReport:
    """Read the stream at ``stream_path`` (and the program, for source lines and the
    deviation, with the reader's context ``reader``: a
    :class:`jerkpost.postproc.gcode.reader.ReadOptions`, e.g. its tool table) and check
    it against ``limits``; with ``max_deviation`` (mm, needs the program) a deviation
    above it fails too."""
    if not (allowance >= 0 and math.isfinite(allowance)):
        raise ValueError(f"--allowance {allowance!r} must be >= 0")
    if max_deviation is not None and not program_file:
        raise ValueError("--max-deviation needs --program (the path to measure it from)")
    stream = read_stream(stream_path)
    program = None
    if program_file:
        from ..gcode.reader import read_file

        program = read_file(program_file, reader)
    rep = verify_stream(stream, limits, allowance, program=program, ends=ends)
    return rep if max_deviation is None else replace(rep, max_deviation=max_deviation)
