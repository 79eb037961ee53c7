"""The robust timing law's interval times land on the next node (a stream that jumped).

An interior interval's time (``PhaseTiming._interval_time``) that is not the crossing time
of its own closed form makes ``state(t)`` miss the next node: u, and the axis position,
jump when the next interval starts, and the u-domain dense check (``param_state_u``) cannot
see it.  Before the fix the safeguarded Newton stopped at a 60-iteration cap without
having converged and returned its last iterate:

* SHORT: the cap fell while bisecting back from an exact root the bracket update had
  discarded (an iterate on the root became the upper end with the lower end still 0):
  duration 0.99871 x the crossing time (0.341408 s instead of 0.341850 s as tested);
  state(t) at the end of the interval reached w = 0.992365 h, so u jumped by 0.76 % of the
  interval at the next node (0.153 mm on the 100 mm move below); verify saw 25.9 x the
  acceleration limit and 603 x the jerk limit;
* LONG: Newton jumped far past the crossing (inside the loose bracket
  [0, h / sqrt(b_min)]) and crawled back ~1/sqrt(k) per step: 57.79 x the crossing time;
* OSCILLATING: b'' < 0 with a near-stop at the far node (the closed form oscillates); no
  failure before the fix, but a bracket without the half-period cap lands about 195
  periods later: kept as a guard.

The node values were found by sampling random intervals (4.6 % of 169,000 random interior
intervals failed before the fix, 1,818 short and 5,997 long); they are scaled (b -> lam b,
lam a power of 4) so the plan lasts about a second, which changes every time by the exact
factor 1/sqrt(lam) and nothing else.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.path import PiecewisePolyPath
from jerkpost.planner.robust.phase_timing import PhaseTiming
from jerkpost.planner.plan import Plan
from jerkpost.postproc.verify.check import Stream, verify_stream

CASES = {
    # h, b_i, b_{i+1}, d_i of the interval under test (d_{i+1} = 2 (b_{i+1} - b_i) / h - d_i)
    "short": (0.0015887195819372446, 4.2777618597502516e-06, 0.7749830622046342, 3.0381735375513452),
    "long": (0.00516356, 1.05791e-05, 11.7024, -3.99117),
    "oscillating": (0.00011488531831035835, 60.73451071397773, 3.116605327377336e-05, 1102179.0942393756),
}


def _chain(h, b0, b1, d0):
    """(u, b, d, j): a rest-to-rest PhaseTiming node set, C1 at every node, with the
    interval under test at index j.  Before it: a start piece (and, where d0 <= 0, a
    concave take-off interval from b = 10 b0 + 1e-3); after it, if d1 >= 0, a concave
    landing interval, then the end piece."""
    d1 = 2.0 * (b1 - b0) / h - d0
    if d0 > 0:
        us = 4.0 * b0 / (3.0 * d0)
        lens, bs, ds = [us, h], [0.0, b0, b1], [0.0, d0, d1]
    else:
        bp, hp = 10.0 * b0 + 1e-3, 1e-3
        dp = 2.0 * (b0 - bp) / hp - d0
        assert dp > 0
        lens, bs, ds = [4.0 * bp / (3.0 * dp), hp, h], [0.0, bp, b0, b1], [0.0, dp, d0, d1]
    j = len(lens) - 1
    if d1 >= 0:
        hb = ue = 2.0 * h
        b2 = (b1 + hb * d1 / 2.0) / (1.0 + 2.0 * hb / (3.0 * ue))
        lens += [hb]
        bs += [b2]
        ds += [-4.0 * b2 / (3.0 * ue)]
    else:
        ue = -4.0 * b1 / (3.0 * d1)
    lens += [ue]
    bs += [0.0]
    ds += [0.0]
    L = float(np.sum(lens))
    u = np.concatenate([[0.0], np.cumsum(lens)]) / L
    u[-1] = 1.0
    b = np.array(bs) / L**2
    d = np.array(ds) / L
    return u, b, d, j


def _timing(name):
    u, b, d, j = _chain(*CASES[name])
    tm = PhaseTiming(u, b, d)
    # b > 0 on every interior interval (the law is a real motion: no stop, no turn)
    for i in range(1, tm.n - 1):
        uu = np.linspace(tm.u[i], tm.u[i + 1], 20001)
        assert tm.b_form(uu, np.full(uu.size, i))[0].min() > 0
    # durations scale as 1 / sqrt(lam); a power of 4 keeps every float operation of
    # the time solve exact up to the scale (bit-for-bit the same iterates)
    lam = 4.0 ** np.round(np.log(tm.duration**2) / np.log(4.0))
    return tm.scaled(lam), j


def _reference_time(tm, j):
    """integral du / sqrt(b) over interval j, by adaptive quadrature."""
    b0, d0, k, h = tm.b[j], tm.d[j], tm._k[j], tm.h[j]
    pts = [p for p in (-d0 / (2 * k),) if 0 < p < h]
    val, _ = quad(lambda w: 1.0 / np.sqrt(b0 + d0 * w + k * w * w), 0.0, h, points=pts or None,
                  epsabs=0.0, epsrel=1e-12, limit=500)
    return val


@pytest.mark.parametrize("name", sorted(CASES))
def test_interval_time_is_the_crossing_time(name):
    tm, j = _timing(name)
    assert tm.durations[j] == pytest.approx(_reference_time(tm, j), rel=1e-9)


@pytest.mark.parametrize("name", sorted(CASES))
def test_state_lands_on_the_next_node(name):
    """u(t) is continuous at the node: the interval's own closed form reaches u_{j+1}
    at t_{j+1} and never passes it before."""
    tm, j = _timing(name)
    t_end = np.nextafter(tm.t[j + 1], 0.0)
    u_end = tm.state(np.array([t_end])).u[0]
    assert abs(u_end - tm.u[j + 1]) <= 1e-9 * tm.h[j]
    t = np.linspace(tm.t[j], t_end, 4001)
    u = tm.state(t).u
    assert np.all(np.diff(u) >= -1e-12 * tm.h[j])
    assert u.max() <= tm.u[j + 1] + 1e-9 * tm.h[j]


@pytest.mark.parametrize("name", sorted(CASES))
def test_stream_of_the_plan_verifies(name):
    """End to end: a 100 mm move along X with this timing law, sampled every 1 ms as
    the stream writer does (exact evaluation r(u(t))), checked by ``jerkpost verify``'s
    estimator against limits 3 % above the plan's own u-domain figures (what the
    planner's dense check sees)."""
    tm, j = _timing(name)
    path = PiecewisePolyPath([0.0, 1.0], np.array([[[0.0], [100.0]]]))  # X = 100 u mm
    plan = Plan(path, tm, "robust")
    # u-domain figures, as the dense check computes them (r' = 100 mm, r'' = r''' = 0)
    uu = np.concatenate([np.linspace(tm.u[i], tm.u[i + 1], 2001) for i in range(tm.n)])
    iv = np.repeat(np.arange(tm.n), 2001)
    v, a, s = tm.param_state_u(uu, iv)
    peak = 100.0 * np.array([np.nanmax(np.abs(v)), np.nanmax(np.abs(a)), np.nanmax(np.abs(s))])
    limits = AxisLimits(jerk=[1.03 * peak[2]] * 3, acceleration=[1.03 * peak[1]] * 3,
                        velocity=[1.03 * peak[0]] * 3)
    Ts = 1e-3
    t = np.arange(int(np.ceil(tm.duration / Ts)) + 1) * Ts
    pos = plan(t)
    rep = verify_stream(Stream("arrays", t, pos, (0, 1, 2), (0.0, 0.0, 0.0), 0.0), limits)
    worst = {q: rep.worst(q) for q in ("velocity", "acceleration", "jerk")}
    assert rep.ok, f"{name}: verify finds ratios {worst} on a plan whose u-domain check holds"


def test_time_domain_state_agrees_with_the_u_domain_law():
    """The compiled time-domain closed forms (kernels.time_states: start piece,
    interior intervals in both regimes of S and C, end piece) give, at every sampled
    time, the v, a and s that the u-domain b-form gives at the u they reach: two
    formulas of one law, written apart."""
    rng = np.random.default_rng(5)
    n = 60
    u = np.concatenate([[0.0], np.sort(rng.uniform(0.0, 1.0, n - 1)), [1.0]])
    h = np.diff(u)
    # a C1 law: random node slopes d_i, b chained by b_{i+1} = b_i + h (d_i + d_{i+1}) / 2
    # (kept above 3), the start and end pieces' slopes from their own nodes
    b = np.zeros(n + 1)
    d = np.zeros(n + 1)
    b[1] = 10.0
    d[1] = 4.0 * b[1] / (3.0 * h[0])
    for i in range(1, n - 2):
        d[i + 1] = 200.0 if b[i] < 5.0 else rng.uniform(-200.0, 200.0)
        b[i + 1] = b[i] + h[i] * (d[i] + d[i + 1]) / 2.0
    b[n - 1] = (b[n - 2] + h[n - 2] * d[n - 2] / 2.0) / (1.0 + 2.0 * h[n - 2] / (3.0 * h[n - 1]))
    d[n - 1] = -4.0 * b[n - 1] / (3.0 * h[n - 1])
    assert b[1:n].min() > 0
    tm = PhaseTiming(u, b, d)
    z = tm._k[1:-1] * tm.durations[1:-1] ** 2
    assert (np.abs(z) < 0.05).any() and (z > 0.05).any() and (z < -0.05).any()  # every branch of S, C
    t = np.concatenate([rng.uniform(0.0, tm.duration, 20000), tm.t])
    st = tm.state(t)
    i = np.clip(np.searchsorted(tm.u, st.u, side="right") - 1, 0, tm.n - 1)
    ti = np.clip(np.searchsorted(tm.t, t, side="right") - 1, 0, tm.n - 1)
    inside = (i == ti) & (st.u > tm.u[i] + 1e-9) & (st.u < tm.u[i + 1] - 1e-9)  # away from the nodes
    v, a, s = tm.param_state_u(st.u[inside], i[inside])
    vmax = np.sqrt(b.max())
    assert np.allclose(st.v[inside], v, rtol=1e-9, atol=1e-9 * vmax)
    assert np.allclose(st.a[inside], a, rtol=1e-8, atol=1e-8 * np.abs(a).max())
    assert np.allclose(st.s[inside], s, rtol=1e-7, atol=1e-7 * np.abs(s).max())
    assert st.u.min() == 0.0 and tm.state(np.array([tm.duration])).u[0] == 1.0


def test_interval_times_of_random_intervals():
    """The compiled solve (kernels.interval_times) on random interior intervals, both
    signs of b'', near-stops and intervals where b reaches 0: a crossed interval's
    time is integral du / sqrt(b) (adaptive quadrature) and its closed form lands on
    the next node; one that b does not cross is inf."""
    rng = np.random.default_rng(11)
    n = 300
    h = 10 ** rng.uniform(-4, -1, n)
    b0 = 10 ** rng.uniform(-6, 2, n)
    b1 = 10 ** rng.uniform(-6, 2, n)
    d0 = rng.normal(0.0, 1.0, n) * 10 ** rng.uniform(-2, 4, n)
    d1 = 2.0 * (b1 - b0) / h - d0
    k = 0.5 * (d1 - d0) / h
    tm = object.__new__(PhaseTiming)
    tm.b, tm.d, tm._k = b0, d0, k
    tm.v_node, tm.a_node = np.sqrt(b0), 0.5 * d0
    tau = tm._interval_time(np.arange(n), h)
    # b's least value on the interval: the ends, or the vertex of the parabola inside
    wv = -d0 / (2.0 * k)
    vertex = np.where((k > 0) & (wv > 0) & (wv < h), b0 - d0 * d0 / (4.0 * k), np.inf)
    crossed = np.minimum(np.minimum(b0, b1), vertex) > 0
    assert crossed.sum() > 100 and (~crossed).sum() > 20 and (k < 0).sum() > 50 and (k > 0).sum() > 50
    assert np.all(np.isinf(tau[~crossed]))
    assert np.all(np.isfinite(tau[crossed]))
    w, _, _, _ = tm._interior_state(np.arange(n)[crossed], tau[crossed])
    assert np.all(np.abs(w - h[crossed]) <= 1e-10 * h[crossed])
    compared = 0
    for j in np.nonzero(crossed)[0][:150]:
        pts = [p for p in (wv[j],) if 0 < p < h[j]]
        res = quad(lambda x: 1.0 / np.sqrt(b0[j] + d0[j] * x + k[j] * x * x), 0.0, h[j],
                   points=pts or None, epsabs=0.0, epsrel=1e-12, limit=500, full_output=True)
        ref, err = res[0], res[1]
        if len(res) > 3 or not err <= 1e-11 * ref:  # a message: the quadrature itself did not converge
            continue
        assert tau[j] == pytest.approx(ref, rel=1e-8)
        compared += 1
    assert compared >= 100
