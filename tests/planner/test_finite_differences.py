"""The derivative estimator: exactness, the weighted-mean property, and the rounding
noise bound it chooses its window from (planner/finite_differences.py)."""

import math

import numpy as np
import pytest

from jerkpost.planner import finite_differences as fd
from tests.helpers.jerk_profiles import jerk_only_phases, piecewise_jerk, scurve_phases


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("m", [2, 3, 7, 30])
def test_exact_on_polynomials_of_degree_d_plus_1(d, m):
    T = 1e-3
    t = np.arange(200) * T
    # a polynomial of degree d + 1 with all coefficients present
    c = np.array([0.3, -1.2, 2.5, 4.0, -3.0])[: d + 2]
    x = np.polynomial.polynomial.polyval(t, c)
    exact = np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c, d))
    est = fd.estimate(x, T, d, m, ends="trim")
    inner = slice(m, -m)
    assert np.all(np.isnan(est[:m])) and np.all(np.isnan(est[-m:]))
    np.testing.assert_allclose(est[inner], exact[inner], rtol=1e-6, atol=1e-6 * np.max(np.abs(exact)))


@pytest.mark.parametrize("d", [1, 2, 3])
@pytest.mark.parametrize("m", [1, 2, 5, 40, 300])
def test_kernel_is_a_weighted_mean(d, m):
    m = max(m, fd.min_half_width(d))
    k = fd.equivalent_kernel(m, d)
    assert k.sum() == pytest.approx(1.0, abs=1e-9)
    assert k.min() >= -1e-12 * k.max()


def test_estimate_is_the_weighted_mean_of_the_difference_quotient():
    # the identity behind the no-overshoot property, checked on arbitrary data
    rng = np.random.default_rng(42)
    x = rng.normal(size=300)
    m, d, T = 6, 3, 0.01
    est = fd.estimate(x, T, d, m, ends="trim")
    dq = np.diff(x, d) / T**d
    k = fd.equivalent_kernel(m, d)
    i = 150
    # window of sample i covers x[i-m .. i+m]; its d-th differences start at i - m
    np.testing.assert_allclose(est[i], k @ dq[i - m : i - m + k.size], rtol=1e-9)


@pytest.mark.parametrize("d", [1, 2, 3])
def test_noise_bound_holds_and_is_attained(d):
    m, T, delta = 9, 1e-3, 5e-5
    bound = fd.noise_bound(m, d, T, delta)
    c = fd.sg_coefficients(m, d)
    # the worst rounding pattern attains the bound exactly
    worst = delta * np.sign(c)
    assert abs(c @ worst) / T**d == pytest.approx(bound, rel=1e-12)
    # random rounding errors stay inside it
    rng = np.random.default_rng(7)
    e = rng.uniform(-delta, delta, size=5000)
    err = fd.estimate(e, T, d, m, ends="trim")
    assert np.nanmax(np.abs(err)) <= bound


@pytest.mark.parametrize("d", [1, 2, 3])
def test_noise_gain_falls_as_m_to_the_minus_d(d):
    g = np.array([fd.noise_gain(m, d) * m**d for m in (50, 100, 200, 400)])
    # converges to the continuous constant: 1.5, 5.7..5.8, 34.1 (module docstring)
    assert np.all(np.diff(g) > 0)
    assert g[-1] == pytest.approx({1: 1.5, 2: 5.77, 3: 34.1}[d], rel=0.02)


def test_choose_half_width_is_the_smallest_sufficient():
    T, delta, target = 1e-3, 5e-5, 2.5
    m = fd.choose_half_width(3, T, delta, target, 10_000)
    assert fd.noise_bound(m, 3, T, delta) <= target < fd.noise_bound(m - 1, 3, T, delta)
    # the asymptotic formula of the docstring: 34 delta / (m T)^3 = target
    assert m == pytest.approx((34.1 * delta / target) ** (1 / 3) / T, rel=0.05)
    assert fd.choose_half_width(3, T, delta, target, 20) == 20  # capped
    assert fd.choose_half_width(3, T, 0.0, target, 20) == fd.min_half_width(3)
    assert fd.choose_half_width(3, T, delta, np.inf, 20) == fd.min_half_width(3)


def _printed(x, how):
    if how == "4 decimals":
        return np.round(x, 4), 0.5e-4
    # 12 significant digits, as "%.12g" prints
    q = 10.0 ** (np.floor(np.log10(np.max(np.abs(x)))) - 11)
    return np.array([float("%.12g" % v) for v in x]), 0.5 * q


@pytest.mark.parametrize("how", ["4 decimals", "12 digits"])
@pytest.mark.parametrize("d", [1, 2, 3])
def test_rounding_noise_below_half_a_percent_on_a_sinusoid(how, d):
    """The claim: with the window chosen for a budget of 0.5 % of the limit, printed
    rounding moves the estimate by less than that.  The window's smoothing of the
    sinusoid is an under-estimate of relative size (w h)^2 / 18 (the second moment of
    the (1 - s^2)^d kernel is 1 / (2 d + 3)), here at most 0.25 %."""
    T, R, w = 1e-3, 40.0, 2.0
    t = np.arange(0, 6.0, T)
    x = R * np.sin(w * t) + 7.0
    amp = R * w**d
    xp, delta = _printed(x, how)
    m = fd.choose_half_width(d, T, delta, 0.005 * amp, 2000)
    exact_d = amp * np.sin(w * t + d * np.pi / 2)
    est_exact = fd.estimate(x, T, d, m, ends="trim")
    est_printed = fd.estimate(xp, T, d, m, ends="trim")
    noise = np.nanmax(np.abs(est_printed - est_exact))
    assert noise <= fd.noise_bound(m, d, T, delta) <= 0.005 * amp
    bias = np.nanmax(np.abs(est_exact - exact_d))
    # the filter's response to exp(i w t), relative to the true derivative's:
    # 1 - (w h)^2 / (2 (2 d + 3)) for long windows
    c = fd.sg_coefficients(m, d)
    j = np.arange(-m, m + 1)
    gain = abs(np.sum(c * np.exp(1j * w * j * T))) / (w * T) ** d
    float_noise = fd.noise_bound(m, d, T, 4e-16 * np.max(np.abs(x)))  # float64 rounding of x
    assert bias <= (1 - gain) * amp * 1.001 + float_noise
    if m > 20:
        assert 1 - gain == pytest.approx((w * m * T) ** 2 / (2 * (2 * d + 3)), rel=0.1)
    assert bias <= 0.0025 * amp
    assert np.nanmax(np.abs(est_exact)) <= amp * (1 + 1e-9)
    if how == "4 decimals" and d == 3:
        # without the window, plain differences would drown the jerk in noise
        raw = np.diff(xp, 3) / T**3
        assert np.max(np.abs(raw - amp * np.sin(w * (t[1:-2] + T / 2) + 3 * np.pi / 2))) > 10 * amp


@pytest.mark.parametrize("how", ["4 decimals", "12 digits"])
def test_scurve_jerk_steps_never_overshoot(how):
    J, A, V, D = 500.0, 200.0, 100.0, 150.0
    dur, jerks = scurve_phases(D, V, A, J)
    T = 1e-3
    t = np.arange(0, sum(dur) + 0.3, T)
    x, v, a, j = piecewise_jerk(dur, jerks, t)
    xp, delta = _printed(x + 3.0, how)
    m = fd.choose_half_width(3, T, delta, 0.005 * J, 2000)
    est = fd.estimate(xp, T, 3, m, ends="rest")
    noise = fd.noise_bound(m, 3, T, delta)
    assert np.max(np.abs(est)) <= J + noise
    # on the middle of each jerk plateau (longer than the window) the estimate is J
    mids = np.cumsum(dur) - np.array(dur) / 2
    for mid, jk, h in zip(mids, jerks, dur):
        if jk != 0 and h > 2 * m * T:
            i = int(round(mid / T))
            assert est[i] == pytest.approx(jk, abs=noise + 1e-9 * J)


def test_rest_padding_is_exact_for_a_motion_from_rest():
    J, D, T = 1000.0, 5.0, 1e-3
    dur, jerks = jerk_only_phases(D, J)
    t = np.arange(-0.05, sum(dur) + 0.05, T)
    x, v, a, j = piecewise_jerk(dur, jerks, np.maximum(t, 0))
    m = 20
    full = fd.estimate(x, T, 2, m, ends="rest")
    cut = fd.estimate(x[t >= -1e-12], T, 2, m, ends="rest")
    np.testing.assert_allclose(cut, full[t >= -1e-12], atol=1e-9)


def test_regular_times_from_rounded_stamps():
    t = np.round(0.25 + np.arange(5000) * 0.000999, 6)
    reg = fd.regular_times(t)
    assert reg.period == pytest.approx(0.000999, rel=1e-9)
    assert reg.jitter <= 0.5e-6 + 1e-12
    with pytest.raises(ValueError, match="increase"):
        fd.regular_times([0.0, 0.001, 0.001])
    with pytest.raises(ValueError, match="at least 2"):
        fd.regular_times([0.0])


def test_bad_arguments_raise():
    with pytest.raises(ValueError, match="derivative"):
        fd.estimate(np.zeros(10), 1e-3, 4, 3)
    with pytest.raises(ValueError, match="too small"):
        fd.estimate(np.zeros(10), 1e-3, 3, 1)
    with pytest.raises(ValueError, match="ends"):
        fd.estimate(np.zeros(10), 1e-3, 1, 1, ends="mirror")


def test_vectorised_over_columns():
    T = 1e-3
    t = np.arange(500) * T
    X = np.column_stack([np.sin(t), np.cos(2 * t), t**3])
    est = fd.estimate(X, T, 2, 10, ends="trim")
    assert est.shape == X.shape
    for k in range(3):
        np.testing.assert_array_equal(est[:, k], fd.estimate(X[:, k], T, 2, 10, ends="trim"))


def test_coefficients_are_scipys_savitzky_golay():
    """sg_coefficients computes eq. (1)'s weights itself (scipy.signal costs 0.5 s of
    start-up); they are scipy.signal.savgol_coeffs's to rounding."""
    from scipy.signal import savgol_coeffs

    from jerkpost.planner.finite_differences import sg_coefficients

    for d in (1, 2, 3):
        for m in range(max(1, d - 1), 129):
            if 2 * m + 1 <= d:
                continue
            want = savgol_coeffs(2 * m + 1, d, deriv=d, use="dot")
            c = sg_coefficients(m, d)
            np.testing.assert_allclose(c, want, rtol=0, atol=1e-10 * np.max(np.abs(want)))
            # exact moments, to the rounding of each weight: sum_j c_j j^k = d! [k == d]
            j = np.arange(-m, m + 1.0)
            for k in range(d + 2):
                scale = np.sum(np.abs(c) * np.abs(j) ** k)
                assert abs(np.sum(c * j ** k) - math.factorial(d) * (k == d)) <= 1e-14 * scale, (m, d, k)
