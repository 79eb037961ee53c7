"""Axis velocity, acceleration and jerk from positions sampled at a fixed period.

A stream of positions x_i = x(t0 + i T) is known only to the precision it was printed
with: x_i = x(t_i) + e_i, |e_i| <= delta (half the printed quantum, plus the position
error of any jitter in the time stamps).  Plain differences amplify e by 2^d / T^d (jerk:
8 delta / T^3 -- at T = 1 ms and 4 printed decimals that is 400 mm/s^3, the size of a
slow machine's whole jerk limit).  This module estimates the d-th derivative (d = 1, 2,
3) by a local least-squares polynomial fit (Savitzky & Golay 1964) over 2 m + 1 samples
centred on each sample, and chooses the half-width m from T, delta and the limit so that
the rounding error stays below a stated fraction of the limit.

Estimator
---------
On the window j = -m..m, fit a polynomial of degree d (the lowest that has a d-th
derivative) by least squares and take its d-th derivative at j = 0:

    x^(d)(t_i) ~ (1 / T^d) sum_j c^(d)_j x_{i+j}                                    (1)

``c^(d)`` are the Savitzky-Golay coefficients (:func:`sg_coefficients`).  With a
symmetric window, degree d and degree d + 1 give the same coefficients, so (1) is exact
for polynomials of degree d + 1.

Why degree d and not more: summing (1) by parts d times writes it as

    sum_j K_j  (Delta^d x)_{i+j} / T^d,      K = d-fold cumulative sum of c^(d),

where Delta^d x / T^d is the d-th difference quotient -- a B-spline-weighted mean of the
true d-th derivative over d sample intervals -- and sum K = 1.  For degree d the kernel K
is a discrete form of (1 - s^2)^d (Rodrigues' formula: the d-th derivative of (1 - s^2)^d
is the Legendre polynomial of degree d) and is non-negative, which ``test_kernel_is_a
_weighted_mean`` checks.  So the estimate is a weighted MEAN of the true derivative over
the window: it never exceeds max |x^(d)| (no overshoot at the jerk steps of a bang-bang or
S-curve motion, unlike higher-degree fits), and a feature shorter than the window is
under-reported by about (its duration / window).  Windows are therefore kept as short as
the precision allows.

Noise amplification and the window
----------------------------------
With |e_i| <= delta the error of (1) is bounded, for every sample, with no statistical
assumption, by

    noise_d(m) = delta * ||c^(d)||_1 / T^d,      ||c^(d)||_1 ~ g_d / m^d,            (2)

g_1 -> 1.5, g_2 -> 5.7, g_3 -> 34 for large m (continuous limit of the Legendre weights:
jerk noise ~ 34 delta / (m T)^3 = 272 delta / W^3 for a window of W = 2 m T seconds).  The
half-width is the smallest m for which noise_d(m) <= budget * limit_d
(:func:`choose_half_width`).  If even the longest allowed window cannot reach it, the
longest is used and the achieved bound is reported, so a caller can say the stream is
printed too coarsely to check.

Allowance implied: a stream that holds every limit exactly shows at most
limit * (1 + budget); one that breaks a limit by a fraction f over a stretch longer than
the window shows at least limit * (1 + f - budget).  ``jerkpost.postproc.verify.check`` uses budget =
allowance / 2 with allowance = 1 %, so rounding can neither fail a correct stream nor
hide a 2 % violation.

At the two ends the machine is taken to be at rest before the first sample and after the
last (``ends="rest"``: the stream is padded with its first and last positions), which is
exact for a motion that starts and ends at rest; ``ends="trim"`` leaves NaN where the
window does not fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
from functools import lru_cache

import numpy as np

from .tolerances import PEAK_TIE_RTOL

#: Names of the derivatives by order.
DERIVATIVES = {1: "velocity", 2: "acceleration", 3: "jerk"}


@lru_cache(maxsize=4096)
def _coefficients(half_width: int, derivative: int) -> np.ndarray:
    """c^(d) of eq. (1), in exact rational arithmetic, then rounded once.

    The least-squares polynomial of degree d on j = -m..m has coefficients
    p = G^-1 V^T x, with V the Vandermonde matrix of j (increasing powers) and G = V^T V
    (G_ab = sum_j j^(a+b), integers); its d-th derivative at j = 0 is d! p_d, so
    c^(d)_j = d! sum_k (G^-1)_dk j^k.  These are the weights of
    ``scipy.signal.savgol_coeffs(2m + 1, d, deriv=d, use="dot")`` (tests compare them),
    computed without importing scipy.signal (0.5 s of start-up) and rounded once, so the
    moment conditions sum_j c_j j^k = d! [k = d] hold to the rounding of each weight:
    positions of hundreds of mm times a weight error would otherwise show in a jerk
    estimate (the factor 1 / T^3 = 1e9 at 1 ms)."""
    m, d = half_width, derivative
    n = d + 1
    js = range(-m, m + 1)
    power_sums = [sum(Fraction(j) ** k for j in js) for k in range(2 * n - 1)]
    # solve G y = e_d by Gauss-Jordan (G is symmetric, so y is row d of G^-1)
    rows = [[power_sums[a + b] for b in range(n)] + [Fraction(int(a == d))] for a in range(n)]
    for col in range(n):
        piv = next(r for r in range(col, n) if rows[r][col] != 0)
        rows[col], rows[piv] = rows[piv], rows[col]
        top = rows[col][col]
        rows[col] = [v / top for v in rows[col]]
        for r in range(n):
            if r != col and rows[r][col] != 0:
                f = rows[r][col]
                rows[r] = [v - f * w for v, w in zip(rows[r], rows[col])]
    y = [rows[k][n] for k in range(n)]
    fact = math.factorial(d)
    c = np.array([float(fact * sum(y[k] * Fraction(j) ** k for k in range(n))) for j in js])
    c.setflags(write=False)
    return c


def sg_coefficients(half_width: int, derivative: int) -> np.ndarray:
    """Weights c^(d)_j, j = -m..m, of eq. (1) for unit sample spacing (divide by T^d)."""
    _check(half_width, derivative)
    return _coefficients(int(half_width), int(derivative))


def equivalent_kernel(half_width: int, derivative: int) -> np.ndarray:
    """K with estimate = sum_j K_j (Delta^d x)_j: the weights of the mean (they sum to 1
    and are >= 0, up to rounding)."""
    k = np.array(sg_coefficients(half_width, derivative))
    for _ in range(derivative):
        k = np.cumsum(k)
    k = k[: k.size - derivative]
    return k * np.sign(k.sum())


def noise_gain(half_width: int, derivative: int) -> float:
    """||c^(d)||_1 of eq. (2): rounding error of the estimate per unit delta, times T^d."""
    return float(np.abs(sg_coefficients(half_width, derivative)).sum())


def noise_bound(half_width: int, derivative: int, period: float, error_bound: float) -> float:
    """Largest error of the d-th derivative estimate when every position is off by at
    most ``error_bound`` (eq. 2): error_bound * ||c||_1 / period^d."""
    return float(error_bound) * noise_gain(half_width, derivative) / float(period) ** derivative


def min_half_width(derivative: int) -> int:
    """Fewest samples each side for a degree-d fit (2 m + 1 >= d + 1)."""
    return max(1, (derivative + 1) // 2)


def choose_half_width(derivative: int, period: float, error_bound: float, target: float,
                      max_half_width: int) -> int:
    """Smallest m with noise_bound(m) <= target, within [min_half_width, max_half_width].

    ``target`` is the noise allowed in the derivative's units (e.g. 0.005 * J).  Returns
    ``max_half_width`` when no window within reach meets the target (the caller reports
    the achieved :func:`noise_bound`).  An infinite target or a zero error bound give the
    shortest window.
    """
    lo = min_half_width(derivative)
    hi = max(lo, int(max_half_width))
    if not np.isfinite(target) or error_bound <= 0:
        return lo
    # ||c||_1 falls monotonically with m: bisect on it.
    if noise_bound(lo, derivative, period, error_bound) <= target:
        return lo
    if noise_bound(hi, derivative, period, error_bound) > target:
        return hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if noise_bound(mid, derivative, period, error_bound) <= target:
            hi = mid
        else:
            lo = mid
    return hi


#: Kernels up to this many taps are applied by direct sums of shifted slices (a few
#: multiply-adds per sample, no FFT set-up); longer ones by overlap-add convolution.
DIRECT_TAPS = 17


def _correlate_valid(y: np.ndarray, c: np.ndarray) -> np.ndarray:
    """out[i] = sum_j c[j] y[i + j] for every i with a full window (n - len(c) + 1 rows),
    column by column: eq. (1) without the 1 / T^d."""
    n, w = y.shape[0], c.size
    if n < w:
        return np.empty((0,) + y.shape[1:])
    if w > DIRECT_TAPS:
        from scipy.signal import oaconvolve

        # correlation with c == convolution with reversed c; 'valid' keeps full windows only
        return oaconvolve(y, c[::-1, None], mode="valid", axes=0)
    out = c[0] * y[: n - w + 1]
    for j in range(1, w):
        if c[j] != 0.0:
            out += c[j] * y[j : n - w + 1 + j]
    return out


def estimate_valid(x, period: float, derivative: int, half_width: int) -> np.ndarray:
    """Eq. (1) at the samples of ``x`` ((N,) or (N, k)) that have a full window: rows
    m .. N - m - 1, N - 2 m of them (none if N < 2 m + 1)."""
    _check(half_width, derivative)
    x = np.asarray(x, dtype=float)
    one_d = x.ndim == 1
    y = x[:, None] if one_d else x
    # remove each column's level: the positions can be large, the differences small
    if y.shape[0]:
        y = y - y[:1]
    out = _correlate_valid(y, sg_coefficients(int(half_width), derivative)) / float(period) ** derivative
    return out[:, 0] if one_d else out


#: The shortest windows (half-widths m by derivative d): those of float64 samples.
SHORTEST = {1: 1, 2: 1, 3: 2}


def first_peak(a: np.ndarray) -> tuple[int, float]:
    """(i, value): the largest |a| and the first index where |a| is within PEAK_TIE_RTOL
    of it; a NaN counts as inf (np.argmax finds the first NaN); (-1, -1.0) for no
    values."""
    if a.size == 0:
        return -1, -1.0
    a = np.abs(a)
    i = int(np.argmax(a))
    v = float(a[i])
    if v != v:
        return i, math.inf
    return int(np.argmax(a >= v * (1.0 - PEAK_TIE_RTOL))), v


def peak(x, period: float, derivative: int, half_width: int, first: int, last: int) -> tuple[int, float]:
    """(c, value): the largest |eq. (1)| over the centres first <= c < last of the
    column ``x`` (each with a full window), and its centre; a sample that is not
    finite gives inf."""
    m = int(half_width)
    est = estimate_valid(np.asarray(x)[first - m : last + m], period, derivative, m)
    i, v = first_peak(est)
    return first + i, v


def shortest_peaks(x, period: float, first: int, last: int) -> dict:
    """:func:`peak` at the SHORTEST windows for d = 1, 2, 3 at once: {d: (c, value)},
    first >= 2, last <= len(x) - 2.  The weights of eq. (1) at these windows are sums
    of consecutive differences -- velocity (x_{c+1} - x_{c-1}) / 2 = (D_{c-1} + D_c) / 2,
    acceleration D^2_{c-1}, jerk (x_{c+2} - 2 x_{c+1} + 2 x_{c-1} - x_{c-2}) / 2 =
    (D^3_{c-2} + D^3_{c-1}) / 2 (D^k the k-th forward difference) -- so one chain of
    differences gives all three, each difference of nearby samples exact to rounding."""
    x = np.asarray(x, dtype=float)
    d1 = np.diff(x[first - 2 : last + 2])  # d1[k] = D x at first - 2 + k
    d2 = np.diff(d1)
    d3 = np.diff(d2)
    n = last - first
    out = {}
    i, v = first_peak(d1[1 : n + 1] + d1[2 : n + 2])
    out[1] = (first + i, 0.5 * v / period)
    i, v = first_peak(d2[1 : n + 1])
    out[2] = (first + i, v / period**2)
    i, v = first_peak(d3[0:n] + d3[1 : n + 1])
    out[3] = (first + i, 0.5 * v / period**3)
    return out


def estimate(x, period: float, derivative: int, half_width: int, ends: str = "rest") -> np.ndarray:
    """d-th time derivative of samples ``x`` (shape (N,) or (N, k), one column per axis)
    taken every ``period`` seconds, by eq. (1) (:func:`estimate_valid`), at every sample.

    ends="rest": pad with the first and last sample (machine at rest outside the
    stream); ends="trim": NaN within m samples of either end.
    """
    _check(half_width, derivative)
    if ends not in ("rest", "trim"):
        raise ValueError(f"ends must be 'rest' or 'trim', got {ends!r}")
    x = np.asarray(x, dtype=float)
    one_d = x.ndim == 1
    if one_d:
        x = x[:, None]
    m = int(half_width)
    if ends == "rest":
        x = np.concatenate([np.repeat(x[:1], m, axis=0), x, np.repeat(x[-1:], m, axis=0)], axis=0)
        out = estimate_valid(x, period, derivative, m)
    else:
        out = np.full(x.shape, np.nan)
        valid = estimate_valid(x, period, derivative, m)
        if valid.shape[0] > 0:
            out[m : m + valid.shape[0]] = valid
    return out[:, 0] if one_d else out


@dataclass(frozen=True)
class RegularTimes:
    """Time stamps read as t_i = start + i * period + jitter_i, |jitter_i| <= jitter."""

    start: float
    period: float
    jitter: float


def regular_times(t) -> RegularTimes:
    """Fit t_i = t0 + i T by least squares (the printed time stamps may be rounded).

    Raises ValueError if fewer than 2 samples or the stamps do not increase.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError("need at least 2 samples")
    if np.any(np.diff(t) <= 0):
        raise ValueError("time stamps must increase")
    i = np.arange(t.size, dtype=float)
    period, start = np.polyfit(i, t - t[0], 1)
    start += t[0]
    jitter = float(np.max(np.abs(t - (start + i * period))))
    return RegularTimes(float(start), float(period), jitter)


def _check(half_width, derivative) -> None:
    if derivative not in DERIVATIVES:
        raise ValueError(f"derivative must be 1, 2 or 3, got {derivative!r}")
    if int(half_width) < min_half_width(derivative):
        raise ValueError(
            f"half_width {half_width} is too small for a degree-{derivative} fit "
            f"(need >= {min_half_width(derivative)})"
        )
