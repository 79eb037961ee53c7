"""The robust engine's timing law: b(u) = v^2 piecewise quadratic, C1 in u.

Grid nodes 0 = u_0 < ... < u_N = 1 carry b_i = v_i^2 and d_i = b'(u_i) = 2 a_i (since
a = dv/dt = v dv/du = b'/2).  Three kinds of interval:

* interior, [u_i, u_{i+1}], 0 < i < N - 1: b(w) = b_i + d_i w + c w^2 / 2 with
  w = u - u_i and c = b'' = (d_{i+1} - d_i) / h constant, so that
  b_{i+1} = b_i + h (d_i + d_{i+1}) / 2.  Then a = b'/2 = a_i + (c/2) w is linear in
  u and the motion obeys the linear ODE  w'' = a_i + (c/2) w,  solved in closed form:
  with k = c/2 and z = k tau^2,

      w(tau) = v_i tau S(z) + a_i tau^2 C(z)
      v(tau) = v_i Ch(z) + a_i tau S(z)
      a(tau) = a_i Ch(z) + k v_i tau S(z)
      s(tau) = k v(tau)                        (s = sqrt(b) b'' / 2)

  where S(z) = sinh(sqrt z)/sqrt z, C(z) = (cosh(sqrt z) - 1)/z, Ch(z) = cosh(sqrt z)
  (their trigonometric continuations for z < 0, power series near 0).
* start, [0, u_1]: a constant parametric jerk s = sigma from rest,
  u = sigma t^3 / 6, hence b = K u^(4/3) with K = b_1 / u_1^(4/3), s = (2/9) K^(3/2),
  and d_1 = 4 b_1 / (3 u_1): v = a = 0 at u = 0 exactly and the jerk stays bounded
  (u ~ t^3 absorbs the integrable singularity of t = integral du / sqrt(b)).
* end, [u_{N-1}, 1]: the mirror image, b = K (1 - u)^(4/3), d_{N-1} = -4 b_{N-1} / (3 h).

b and b' are continuous at every node, so u(t) is C2 in time (continuous acceleration);
s may jump at nodes.  Every interval is evaluated from its own start state, and node
times are a cumulative sum of interval durations, so nothing drifts over long plans.
"""

from __future__ import annotations

import numpy as np

from ..plan import ParamState

_SERIES_Z = 0.05


def _stumpff(z):
    """S(z), C(z), Ch(z) as defined in the module docstring, vectorised."""
    z = np.asarray(z, dtype=float)
    S = np.empty_like(z); C = np.empty_like(z); Ch = np.empty_like(z)
    small = np.abs(z) < _SERIES_Z
    zs = z[small]
    # Taylor series: S = sum z^n/(2n+1)!, C = sum z^n/(2n+2)!
    S[small] = 1 + zs / 6 * (1 + zs / 20 * (1 + zs / 42 * (1 + zs / 72 * (1 + zs / 110))))
    C[small] = 0.5 * (1 + zs / 12 * (1 + zs / 30 * (1 + zs / 56 * (1 + zs / 90 * (1 + zs / 132)))))
    pos = (~small) & (z > 0)
    q = np.sqrt(z[pos])
    S[pos] = np.sinh(q) / q
    C[pos] = (np.cosh(q) - 1) / z[pos]
    neg = (~small) & (z < 0)
    q = np.sqrt(-z[neg])
    S[neg] = np.sin(q) / q
    C[neg] = (1 - np.cos(q)) / -z[neg]
    Ch[:] = 1 + z * C
    return S, C, Ch


class PhaseTiming:
    """u(t) from nodes (u_i, b_i, d_i); see the module docstring.

    Parameters are node arrays of length N + 1 (N >= 3 intervals): b_0 = b_N = 0, and
    d_1, d_{N-1} consistent with the start and end pieces (checked).
    """

    def __init__(self, u, b, d):
        u = np.asarray(u, dtype=float)
        b = np.asarray(b, dtype=float).copy()
        d = np.asarray(d, dtype=float).copy()
        n = u.size - 1
        if n < 3:
            raise ValueError("PhaseTiming needs at least 3 intervals")
        h = np.diff(u)
        b[0] = b[-1] = 0.0
        d[0] = d[-1] = 0.0
        self.u, self.b, self.d, self.h = u, b, d, h
        self.n = n
        # interior intervals 1 .. n-2
        self._k = np.zeros(n)
        self._k[1:-1] = 0.5 * (d[2:n] - d[1:n - 1]) / h[1:-1]
        v = np.sqrt(np.maximum(b, 0.0))
        self.v_node = v
        self.a_node = 0.5 * d
        # start / end pieces: s = sigma = (2/9) K^(3/2), K = b1 / h^(4/3)
        K0 = b[1] / h[0] ** (4.0 / 3.0)
        K1 = b[n - 1] / h[n - 1] ** (4.0 / 3.0)
        self._sigma0 = (2.0 / 9.0) * K0**1.5
        self._sigma1 = (2.0 / 9.0) * K1**1.5
        dur = np.empty(n)
        dur[0] = (6.0 * h[0] / self._sigma0) ** (1.0 / 3.0)
        dur[-1] = (6.0 * h[-1] / self._sigma1) ** (1.0 / 3.0)
        idx = np.arange(1, n - 1)
        dur[1:-1] = self._interval_time(idx, h[1:-1])
        self.durations = dur
        self.t = np.concatenate([[0.0], np.cumsum(dur)])

    # -- b-form (u domain) ----------------------------------------------------------
    def b_form(self, u, interval=None):
        """(b, b', b'') at u; ``interval`` (optional) picks the interval of each u."""
        u = np.asarray(u, dtype=float)
        n = self.n
        i = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, n - 1) if interval is None \
            else np.asarray(interval)
        w = u - self.u[i]
        b = np.empty_like(u); db = np.empty_like(u); ddb = np.empty_like(u)
        mid = (i > 0) & (i < n - 1)
        im, wm = i[mid], w[mid]
        k = self._k[im]
        b[mid] = self.b[im] + self.d[im] * wm + k * wm**2
        db[mid] = self.d[im] + 2 * k * wm
        ddb[mid] = 2 * k
        for sel, K, x, sgn in ((i == 0, self.b[1] / self.h[0] ** (4 / 3), u, 1.0),
                               (i == n - 1, self.b[n - 1] / self.h[n - 1] ** (4 / 3), 1.0 - u, -1.0)):
            xs = np.maximum(x[sel], 0.0)
            b[sel] = K * xs ** (4 / 3)
            db[sel] = sgn * (4 / 3) * K * np.cbrt(xs)
            with np.errstate(divide="ignore"):
                ddb[sel] = (4 / 9) * K * np.where(xs > 0, xs, np.inf) ** (-2 / 3)
        return b, db, ddb

    def param_state_u(self, u, interval=None):
        """(v, a, s) at u from the b-form: v = sqrt(b), a = b'/2, s = sqrt(b) b''/2
        (start/end pieces: s = sigma exactly, finite at the ends); v is NaN where
        b < 0 (no motion there)."""
        b, db, ddb = self.b_form(u, interval)
        u = np.asarray(u, dtype=float)
        i = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, self.n - 1) if interval is None \
            else np.asarray(interval)
        v = np.where(b >= 0, np.sqrt(np.abs(b)), np.nan)
        s = 0.5 * v * np.where(np.isfinite(ddb), ddb, 0.0)
        s = np.where(i == 0, self._sigma0, np.where(i == self.n - 1, self._sigma1, s))
        return v, 0.5 * db, s

    # -- time domain ----------------------------------------------------------------
    def _interior_state(self, i, tau):
        v0, a0, k = self.v_node[i], self.a_node[i], self._k[i]
        S, C, Ch = _stumpff(k * tau**2)
        w = v0 * tau * S + a0 * tau**2 * C
        v = v0 * Ch + a0 * tau * S
        a = a0 * Ch + k * v0 * tau * S
        return w, v, a, k * v

    def _interval_time(self, i, w_target):
        """tau with w(tau) = w_target on interior interval(s) i: Newton on the closed
        form (w' = v > 0), started from the linear-b value 2 w / (v0 + v(w)), kept in
        the bracket [0, w_target / sqrt(b_min)] (b_min the least b on [0, w_target]:
        there w' = v >= sqrt(b_min)) and halved where a step leaves it.  Where b
        sinks towards a turning point a plain Newton step can overshoot it (v < 0
        beyond) and diverge, or land on the closed form's second crossing after the
        turning point; the bracket, which counts a point with v <= 0 as beyond the
        crossing, keeps it on the first one."""
        w_target = np.asarray(w_target, dtype=float)
        b0, d0, k = self.b[i], self.d[i], self._k[i]
        bw = np.maximum(b0 + d0 * w_target + k * w_target**2, 0.0)
        # least b on [0, w_target]: an end, or the vertex of the parabola inside
        with np.errstate(divide="ignore", invalid="ignore"):
            wv = -d0 / (2.0 * k)
            inside = (k > 0) & (wv > 0) & (wv < w_target)
            bmin = np.minimum(b0, bw)
            bmin = np.where(inside, np.minimum(bmin, b0 - d0 * d0 / (4.0 * k)), bmin)
        # An interval that starts and ends at rest (b = 0 at both nodes) is never
        # crossed: its time is inf, and the planner refuses a timing law whose duration
        # is not finite (robust.py).  Silence the inf/NaN arithmetic that leads there.
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            lo = np.zeros_like(w_target)
            hi = np.where(bmin > 0, w_target / np.sqrt(np.maximum(bmin, 1e-300)), np.inf)
            tau = 2.0 * w_target / (np.sqrt(b0) + np.sqrt(bw))
            tau = np.where(np.isfinite(hi), np.clip(tau, lo, hi), tau)
            for _ in range(60):
                w, v, _, _ = self._interior_state(i, tau)
                # before the first crossing v > 0 (b > 0 on the interval); beyond it the
                # closed form may turn (v < 0) and come back below w_target: that is
                # "beyond", not "before"
                below = (w < w_target) & (v > 0)
                lo = np.where(below, np.maximum(lo, tau), lo)
                hi = np.where(below, hi, np.minimum(hi, tau))
                new = tau - (w - w_target) / np.maximum(v, 1e-300)
                out = ~((new > lo) & (new < hi)) & np.isfinite(hi)
                new = np.where(out, 0.5 * (lo + hi), new)
                done = np.abs(new - tau) <= 1e-15 * np.maximum(tau, 1e-300)
                tau = new
                if np.all(done | ~np.isfinite(tau)):
                    break
            return np.where(np.isfinite(tau), tau, np.inf)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def state(self, t) -> ParamState:
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        n = self.n
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, n - 1)
        u = np.empty_like(t); v = np.empty_like(t); a = np.empty_like(t); s = np.empty_like(t)
        mid = (i > 0) & (i < n - 1)
        im = i[mid]
        w, vm, am, sm = self._interior_state(im, t[mid] - self.t[im])
        u[mid], v[mid], a[mid], s[mid] = self.u[im] + w, vm, am, sm
        sel = i == 0
        x = t[sel]
        g = self._sigma0
        u[sel], v[sel], a[sel], s[sel] = g * x**3 / 6, g * x**2 / 2, g * x, g
        sel = i == n - 1
        x = self.duration - t[sel]
        g = self._sigma1
        u[sel], v[sel], a[sel], s[sel] = 1.0 - g * x**3 / 6, g * x**2 / 2, -g * x, g
        # u(T) = 1 exactly, u(0) = 0 exactly
        return ParamState(np.clip(u, 0.0, 1.0), v, a, s)

    def time_at(self, u) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        n = self.n
        i = np.clip(np.searchsorted(self.u, u, side="right") - 1, 0, n - 1)
        t = np.empty_like(u)
        mid = (i > 0) & (i < n - 1)
        im = i[mid]
        t[mid] = self.t[im] + self._interval_time(im, u[mid] - self.u[im])
        sel = i == 0
        t[sel] = np.cbrt(6.0 * u[sel] / self._sigma0)
        sel = i == n - 1
        t[sel] = self.duration - np.cbrt(6.0 * (1.0 - u[sel]) / self._sigma1)
        return t

    def scaled(self, lam: float) -> "PhaseTiming":
        """The same profile with b scaled by lam (velocity x sqrt(lam), acceleration
        x lam, jerk x lam^1.5 on every axis: every limit scales uniformly)."""
        return PhaseTiming(self.u, lam * self.b, lam * self.d)
