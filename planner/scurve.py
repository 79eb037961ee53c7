"""The classic 1-D jerk-limited S-curve, rest to rest, in closed form.

A distance D is covered from rest to rest under |jerk| <= J, |acceleration| <= A and
|velocity| <= V (A and V may be inf).  The time-optimal motion is the 7-phase profile

    jerk   +J   0   -J   0   -J   0   +J
    time   Tj   Ta  Tj   Tv  Tj   Ta  Tj

(Tj jerk phases, Ta constant acceleration, Tv cruise).  Which phases exist depends on
which limits are reached (the peak velocity vp and the phase times follow from the
acceleration half, a symmetric profile, whose distance is vp * (2 Tj + Ta) / 2):

* 7 phases: A and V reached (vp = V >= A^2 / J): Tj = A/J, Ta = V/A - A/J, Tv > 0.
* 5 phases: V reached, A not (V < A^2 / J): Tj = sqrt(V/J), Ta = 0, Tv > 0.
* 5 phases (no cruise, the two middle jerk phases merge): A reached, V not:
  vp = (-A^2/J + sqrt(A^4/J^2 + 4 D A)) / 2 (root of vp^2/A + vp A/J = D), Tv = 0.
* 4 phases (3 when the two middle -J phases are counted as one): neither reached,
  vp = (D sqrt(J) / 2)^(2/3), Tj = sqrt(vp/J) = (D / (2 J))^(1/3), T = 4 Tj
  = (32 D / J)^(1/3) (docs/design/exact-engine.md, "Answers known in advance").

Straight segments and rapids use it: a line's axes move in proportion to the unit
direction t, so the path limits are min over axes of limit_k / |t_k|
(:func:`line_limits`).  :class:`LineTiming` turns the S-curve into a
:class:`jerkpost.planner.plan.TimingLaw` on an affine path r(u) = p0 + u (p1 - p0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import LimitError
from .plan import ParamState

#: jerk sign of each of the 7 phases
PHASE_JERK_SIGN = np.array([1.0, 0.0, -1.0, 0.0, -1.0, 0.0, 1.0])


@dataclass(frozen=True)
class SCurve:
    """Rest-to-rest S-curve over distance D with limits V, A, J (V, A may be inf).

    ``phases`` holds the 7 phase durations (zeros where a phase is absent), ``peak``
    the cruise (or peak) velocity, ``limits_reached`` a subset of {"V", "A"}.
    Evaluation (:meth:`at`) is vectorised; the second half is the mirror image of the
    first (s(t) = D - s_acc(T - t)), so s(T) = D and v = a = 0 at both ends exactly.
    """

    distance: float
    velocity: float
    acceleration: float
    jerk: float
    phases: tuple
    peak: float

    @classmethod
    def plan(cls, distance: float, velocity: float = np.inf, acceleration: float = np.inf,
             jerk: float = np.inf) -> "SCurve":
        D, V, A, J = (float(x) for x in (distance, velocity, acceleration, jerk))
        for name, x in (("velocity", V), ("acceleration", A), ("jerk", J)):
            if np.isnan(x) or not x > 0:
                raise LimitError(f"S-curve {name} = {x!r} must be > 0")
        if not np.isfinite(J):
            raise LimitError("S-curve needs a finite jerk limit")
        if np.isnan(D) or D < 0 or not np.isfinite(D):
            raise LimitError(f"S-curve distance = {D!r} must be finite and >= 0")
        if D == 0.0:
            return cls(D, V, A, J, (0.0,) * 7, 0.0)

        def accel_times(vp):
            """(Tj, Ta) of the acceleration half reaching vp from rest."""
            if vp * J <= A * A:  # A not reached
                return np.sqrt(vp / J), 0.0
            return A / J, vp / A - A / J

        vp = V
        if np.isfinite(V):
            tj, ta = accel_times(V)
            d_acc = V * (2 * tj + ta) / 2
        if not np.isfinite(V) or 2 * d_acc > D:
            # V not reached: 2 * d_acc(vp) = D
            vp = (D * np.sqrt(J) / 2) ** (2.0 / 3.0)
            if vp * J > A * A:
                vp = 0.5 * (-A * A / J + np.sqrt((A * A / J) ** 2 + 4.0 * D * A))
            vp = min(vp, V)
            tj, ta = accel_times(vp)
            tv = 0.0
        else:
            tv = (D - 2 * d_acc) / V
        return cls(D, V, A, J, (tj, ta, tj, tv, tj, ta, tj), float(vp))

    # -- read-only data -------------------------------------------------------------
    @property
    def duration(self) -> float:
        tj, ta, _, tv = self.phases[:4]
        return 4 * tj + 2 * ta + tv

    @property
    def limits_reached(self) -> frozenset:
        out = set()
        if self.phases[1] > 0:
            out.add("A")
        if self.phases[3] > 0:
            out.add("V")
        return frozenset(out)

    @property
    def n_phases(self) -> int:
        """Number of phases of nonzero duration (the two middle -J phases counted
        apart when a cruise separates them, together otherwise)."""
        tj, ta, _, tv = self.phases[:4]
        if self.distance == 0:
            return 0
        n = 4 + (2 if ta > 0 else 0) + (1 if tv > 0 else 0)
        return n if tv > 0 else n - 1

    # -- evaluation -----------------------------------------------------------------
    def _accel_half(self, tau):
        """(s, v, a, j) of the acceleration half (phases 1-3, then cruise) at tau >= 0."""
        tj, ta = self.phases[0], self.phases[1]
        J = self.jerk
        t1, t2 = tj, tj + ta
        a_max = J * tj
        # states at the phase starts
        v1, s1 = 0.5 * J * tj**2, J * tj**3 / 6.0
        v2, s2 = v1 + a_max * ta, s1 + v1 * ta + 0.5 * a_max * ta**2
        tau = np.asarray(tau, dtype=float)
        s = np.empty_like(tau); v = np.empty_like(tau); a = np.empty_like(tau); j = np.empty_like(tau)
        p1 = tau < t1
        p2 = (~p1) & (tau < t2)
        p3 = (~p1) & (~p2) & (tau < t2 + tj)
        p4 = ~(p1 | p2 | p3)
        x = tau[p1]
        j[p1], a[p1], v[p1], s[p1] = J, J * x, 0.5 * J * x**2, J * x**3 / 6.0
        x = tau[p2] - t1
        j[p2], a[p2], v[p2], s[p2] = 0.0, a_max, v1 + a_max * x, s1 + v1 * x + 0.5 * a_max * x**2
        x = tau[p3] - t2
        j[p3] = -J
        a[p3] = a_max - J * x
        v[p3] = v2 + a_max * x - 0.5 * J * x**2
        s[p3] = s2 + v2 * x + 0.5 * a_max * x**2 - J * x**3 / 6.0
        # cruise at the peak velocity, from the end of phase 3
        x = tau[p4] - (t2 + tj)
        s3 = s2 + v2 * tj + 0.5 * a_max * tj**2 - J * tj**3 / 6.0
        j[p4], a[p4], v[p4], s[p4] = 0.0, 0.0, self.peak, s3 + self.peak * x
        return s, v, a, j

    def at(self, t):
        """(s, v, a, j) at times t (clipped to [0, T]), vectorised."""
        T = self.duration
        t = np.clip(np.asarray(t, dtype=float), 0.0, T)
        if T == 0.0:
            z = np.zeros_like(t)
            return z, z.copy(), z.copy(), z.copy()
        first = t <= 0.5 * T
        s, v, a, j = self._accel_half(np.where(first, t, T - t))
        # mirror: s(t) = D - s_acc(T - t), v even, a and j odd... in the sense
        # a(t) = -a_acc(T - t), j(t) = +j_acc(T - t) (jerk is even under time reversal).
        s = np.where(first, s, self.distance - s)
        a = np.where(first, a, -a)
        return s, v, a, j

    def time_at(self, s):
        """Time at which the motion has covered distance s, vectorised.  By symmetry,
        a distance q = min(s, D - s) from the nearer rest, covered in the acceleration
        half at tau (t = tau, or T - tau): in phase 1, q = J tau^3 / 6 exactly
        (tau = (6 q / J)^(1/3)); later, where v >= J Tj^2 / 2 > 0, Newton's method on
        s(tau) = q (ds/dtau = v) inside the bracket [Tj, T/2] that every evaluation
        narrows, a step that leaves it bisecting instead, until the step is a few ulps of
        T.  D - s is exact for s >= D/2 (Sterbenz).  Measured (benchmarks/bench_scurve.py):
        5.6 evaluations a call where bisection on s(t) took 60, |s(t(s)) - s| <= 4.1e-16 D
        (bisection: 5.7e-16 D); bisection was 15.5 s of tiny_cat_outline.ngc's 20.9 s
        retime under cProfile (benchmarks/profile_retime.py, docs/results/planner.md)."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.distance)
        T, D, J = self.duration, self.distance, self.jerk
        if T == 0.0 or s.size == 0:
            return np.zeros_like(s)
        first = s <= 0.5 * D
        q = np.where(first, s, D - s)
        tj = self.phases[0]
        s1 = J * tj**3 / 6.0
        tau = np.cbrt(6.0 * q / J)
        later = q > s1
        if later.any():
            x = q[later]
            lo = np.full_like(x, tj)
            hi = np.full_like(x, 0.5 * T)
            t = tj + (0.5 * T - tj) * (x - s1) / max(0.5 * D - s1, 1e-300)
            step = 4.0 * np.finfo(float).eps * T
            for _ in range(100):
                st, vt = self._accel_half(t)[:2]
                f = st - x
                lo = np.where(f < 0, t, lo)
                hi = np.where(f > 0, t, hi)
                new = t - f / vt
                new = np.where((new >= lo) & (new <= hi), new, 0.5 * (lo + hi))
                moved = np.abs(new - t)
                t = new
                if np.all((moved <= step) | (hi - lo <= step)):
                    break
            tau[later] = t
        return np.where(first, tau, T - tau)


def line_limits(direction, velocity, acceleration, jerk, feed: float = np.inf):
    """Path limits (V, A, J) of a straight move along ``direction``.

    The axes move in proportion: axis k has x_k = t_k s with t the unit direction, so
    |t_k| q <= Q_k for every axis gives q <= min_k Q_k / |t_k| (axes with t_k = 0 do
    not bound).  ``feed`` caps V as well.
    """
    t = np.asarray(direction, dtype=float)
    n = np.linalg.norm(t)
    if not n > 0:
        raise LimitError("a straight move needs a nonzero direction")
    t = np.abs(t / n)
    moving = t > 1e-15

    def path_limit(q):
        q = np.asarray(q, dtype=float)
        return float(np.min(np.where(moving, q / np.where(moving, t, 1.0), np.inf)))

    return min(path_limit(velocity), float(feed)), path_limit(acceleration), path_limit(jerk)


class LineTiming:
    """Timing law of an S-curve on an affine path r(u) = p0 + u (p1 - p0): u = s / L."""

    def __init__(self, curve: SCurve):
        self.curve = curve
        self._L = curve.distance

    @property
    def duration(self) -> float:
        return self.curve.duration

    def state(self, t) -> ParamState:
        s, v, a, j = self.curve.at(t)
        L = self._L
        if L == 0:
            return ParamState(s, v, a, j)
        return ParamState(s / L, v / L, a / L, j / L)

    def time_at(self, u):
        return self.curve.time_at(np.asarray(u, dtype=float) * self._L)
