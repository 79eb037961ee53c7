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

The closed forms are evaluated by compiled loops (:mod:`.kernels`: ``_stumpff``,
``_interior``, ``time_states``), which every sampling of a plan goes through (the
self-check of blocks-mode G-code samples 524,000 times on the 100,000-block program).
"""

from __future__ import annotations

import numpy as np

from ..plan import ParamState

#: Newton/bisection steps of :meth:`PhaseTiming._interval_time` at most.  The bracket
#: at least halves every second step, so 2 x 64 steps reach the rounding of any float
#: bracket; from the exact start value it takes 2 (every plan of blur_torus).
_ITERATIONS = 160
#: Largest |w(tau) - w_target| / w_target accepted: a 1e-10 miss on a 4 mm interval is
#: 4e-10 mm, whose third difference at Ts = 1 ms is 0.4 mm/s^3.  Measured after the
#: solve: at most 1.1e-14 on the 48,741 interior intervals of blur_torus's plan, 8.9e-13
#: on 168,000 random intervals with sqrt(|b''| / 2) tau up to 16.
_LANDING = 1e-10
#: Relative miss (of w) or Newton correction (of tau) at which the solve has converged.
_SETTLED = 1e-14
#: Newton steps where there is no bracket (b reaches 0 on the interval), as before.
_UNBRACKETED_ITERATIONS = 60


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
        """(w, v, a, s) at times tau into interior intervals i, 1-D arrays of one length
        (kernels._interior)."""
        from . import kernels  # here: a plan of straight lines never loads numba

        i = np.asarray(i)
        return kernels.interior_states(self.v_node[i], self.a_node[i], self._k[i],
                                       np.ascontiguousarray(tau, dtype=float))

    def _interval_time(self, i, w_target):
        """tau with w(tau) = w_target on interior intervals i (1-D arrays of one length).

        Started from the exact time integral_0^w du / sqrt(b) (:func:`.kernels._time_integral`)
        and polished by Newton on the closed form w(tau) (w' = v > 0), so that
        :meth:`state` at t_i + tau lands on u_i + w_target to rounding.  Safeguarded
        (``rtsafe``): kept in the bracket [0, w_target / sqrt(b_min)] (b_min the least b
        on [0, w_target]: there w' = v >= sqrt(b_min)), for b'' < 0 also within half a
        period of the closed form's oscillation; the bracket counts a point with
        v <= 0 as beyond the crossing (the closed form turns there and may come back
        below w_target), and is halved wherever a Newton step leaves it or does not
        halve the step before it, so the bracket shrinks geometrically and the
        iteration ends converged, never at an iteration cap.  An iterate within
        _SETTLED of the root is final (never bisected away from).  Where b reaches 0 on
        [0, w_target] (b_min <= 0: no bracket) plain Newton from the linear-b value
        2 w / (v0 + v(w)) is run for 60 steps as before; such an interval either
        starts at rest or is never crossed (inf: the planner refuses it, or its b < 0
        fails the dense check).  A bracketed time whose closed form misses w_target
        by more than _LANDING is returned as inf (see there)."""
        from . import kernels  # here: a plan of straight lines never loads numba

        i = np.asarray(i)
        return kernels.interval_times(self.b[i], self.d[i], self._k[i], self.v_node[i], self.a_node[i],
                                      np.ascontiguousarray(w_target, dtype=float),
                                      _ITERATIONS, _UNBRACKETED_ITERATIONS, _SETTLED, _LANDING)

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def state(self, t) -> ParamState:
        """(u, v, a, s) at times t, clipped to [0, T] (kernels.time_states)."""
        from . import kernels  # here: a plan of straight lines never loads numba

        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.n - 1)
        out = kernels.time_states(np.ascontiguousarray(t).ravel(), i.ravel(), self.t, self.u, self.v_node,
                                  self.a_node, self._k, float(self._sigma0), float(self._sigma1))
        return ParamState(*(x.reshape(t.shape) for x in out))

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
