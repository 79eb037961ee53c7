"""Corner blend shapes: curves that leave one straight leg, turn, and join the next.

A corner is the vertex V where a path arriving along the unit tangent a leaves along
the unit tangent b, turning by theta (0 < theta < pi).  Each shape here is symmetric
about the bisector, tangent to both legs at the points T1 = V - L a and T2 = V + L b,
with zero curvature there (so that it joins the straight legs with continuous
curvature: G2), and cuts the corner by its depth d = |B_mid - V|, the distance of its
middle from the vertex.  That depth is the blend's deviation both ways: the vertex is
at distance d from the curve, and the curve's middle at d cos(theta / 2) from the legs.

Each shape is given by ``tangent_length(theta, d)`` (L for the depth d) and
``points(theta, n)``: n points from T1 to T2 of the blend with L = 1, in the corner's
own frame (T1 at the origin, a = +x, the turn towards +y).  :func:`blend_points` maps
them onto corners in space.

Shapes (compared by the corner time the planner achieves: docs/design/geometry.md,
benchmarks/bench_corners.py):

- ``bezier``: the cubic Bezier T1, V, V, T2 (zero curvature at both ends).  Its middle
  is (T1 + T2) / 8 + 3 V / 4, so d = L sin(theta / 2) / 4.
- ``quintic``: the quintic Bezier T1, V - L a / 2, V, V, V + L b / 2, T2: three control
  points on each leg give zero curvature AND zero curvature derivative at both ends
  (G3 with the legs; the middle pair at V keeps it inside the corner).  Its middle is
  V + 7 L (b - a) / 64, so d = 7 L sin(theta / 2) / 32.
- ``clothoid``: two Euler spirals, curvature rising linearly in arc length from 0 to
  kappa_m over S and back (the pair of least largest curvature rate for its turn and
  length).  Heading phi(s) = theta s^2 / (2 S^2) up to the middle; with the Fresnel
  integrals X, Y of the middle (S = 1), L = X + Y tan(theta / 2) and d = Y / cos(theta / 2).
- ``bspline``: the uniform cubic B-spline on the control points V - 2h a, V - h a, V,
  V + h b, V + 2h b (knots h apart): it is straight on the legs, and between T1 = V - h a
  and T2 = V + h b it is two cubic spans whose middle is V + h (b - a) / 6, so L = h and
  d = h sin(theta / 2) / 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

#: terms of the Fresnel series in :func:`_fresnel`: the first left out is below 1e-18
#: of the sum for |x| <= 1
_FRESNEL_TERMS = 13
_N = np.arange(_FRESNEL_TERMS)
_C_SERIES = (-1.0) ** _N / (np.cumprod(np.r_[1.0, np.arange(1.0, 2 * _FRESNEL_TERMS - 1)])[2 * _N] * (4 * _N + 1))
_S_SERIES = (-1.0) ** _N / (np.cumprod(np.r_[1.0, np.arange(1.0, 2 * _FRESNEL_TERMS)])[2 * _N + 1] * (4 * _N + 3))


def _fresnel(x):
    """(S(x), C(x)), the Fresnel integrals S(x) = int_0^x sin(pi t^2 / 2) dt and
    C(x) = int_0^x cos(pi t^2 / 2) dt, as ``scipy.special.fresnel`` returns them.  For
    |x| <= 1 (every clothoid blend: x = sqrt(theta / pi) s, theta < pi, s <= 1) by
    their power series (Abramowitz and Stegun 7.3.11 and 7.3.13)

        C(x) = sum_n (-1)^n (pi/2)^(2n) x^(4n+1) / ((2n)! (4n+1)),
        S(x) = sum_n (-1)^n (pi/2)^(2n+1) x^(4n+3) / ((2n+1)! (4n+3)),

    in Horner's form in t = (pi/2)^2 x^4, compiled (``spline_kernels.fresnel_series``;
    within 4e-16 of scipy's: tests); beyond, scipy's, which costs 0.12-0.24 s to import
    (scipy.special)."""
    from . import spline_kernels  # numba: loaded by the fit of the blended run anyway

    x = np.asarray(x, dtype=float)
    s, c, ok = spline_kernels.fresnel_series(np.ascontiguousarray(x).reshape(-1), _C_SERIES, _S_SERIES)
    if not ok:
        from scipy.special import fresnel

        return fresnel(x)
    return s.reshape(x.shape), c.reshape(x.shape)


SHAPES = ("bezier", "quintic", "clothoid", "bspline")


def _bernstein(ctrl: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Points of the Bezier curve with control points ctrl (m, 2) at s (n,), de Casteljau."""
    pts = np.broadcast_to(ctrl, s.shape + ctrl.shape).copy()
    ss = s[:, None, None]
    for m in range(ctrl.shape[0] - 1, 0, -1):
        pts = (1.0 - ss) * pts[:, :m, :] + ss * pts[:, 1 : m + 1, :]
    return pts[:, 0, :]


def _frame(theta: float):
    """Vertex and unit tangents of the corner with L = 1 in its own frame."""
    a = np.array([1.0, 0.0])
    b = np.array([np.cos(theta), np.sin(theta)])
    return np.array([1.0, 0.0]), a, b


def _bezier_points(theta: float, s: np.ndarray) -> np.ndarray:
    v, a, b = _frame(theta)
    return _bernstein(np.stack([v - a, v, v, v + b]), s)


def _quintic_points(theta: float, s: np.ndarray) -> np.ndarray:
    v, a, b = _frame(theta)
    return _bernstein(np.stack([v - a, v - 0.5 * a, v, v, v + 0.5 * b, v + b]), s)


def _clothoid_unit(theta: float):
    """Middle (X, Y) of the clothoid half turning theta / 2 over arc length 1."""
    c = np.sqrt(theta / np.pi)  # phi = theta s^2 / 2 = (pi / 2) (c s)^2
    fs, fc = _fresnel(c)
    return fc / c, fs / c


def _clothoid_points(theta: float, s: np.ndarray) -> np.ndarray:
    """s in [0, 1] over the whole pair (arc length fraction), scaled to L = 1."""
    c = np.sqrt(theta / np.pi)
    X, Y = _clothoid_unit(theta)
    scale = 1.0 / (X + Y * np.tan(0.5 * theta))
    w = 2.0 * np.minimum(s, 1.0 - s)  # arc length from the nearer end, S = 1
    fs, fc = _fresnel(c * w)
    first = np.stack([fc / c, fs / c], axis=1)
    # second half: mirror of the first about the bisector through the middle
    mid = np.array([X, Y])
    n = np.array([-np.sin(0.5 * theta), np.cos(0.5 * theta)])  # bisector direction
    t = np.array([np.cos(0.5 * theta), np.sin(0.5 * theta)])  # tangent at the middle
    rel = first - mid
    mirrored = mid - (rel @ t)[:, None] * t + (rel @ n)[:, None] * n
    out = np.where((s <= 0.5)[:, None], first, mirrored)
    return out * scale


def _bspline_points(theta: float, s: np.ndarray) -> np.ndarray:
    """The two spans between T1 and T2 (s in [0, 1/2] the first)."""
    v, a, b = _frame(theta)
    ctrl = np.stack([v - 2 * a, v - a, v, v + b, v + 2 * b])
    out = np.empty((s.size, 2))
    for j, sel in enumerate((s <= 0.5, s > 0.5)):
        w = (2.0 * s[sel] - j)[:, None]
        p = ctrl[j : j + 4]
        # uniform cubic B-spline span: basis (1-w)^3/6, (3w^3-6w^2+4)/6, (-3w^3+3w^2+3w+1)/6, w^3/6
        out[sel] = ((1 - w) ** 3 * p[0] + (3 * w**3 - 6 * w**2 + 4) * p[1]
                    + (-3 * w**3 + 3 * w**2 + 3 * w + 1) * p[2] + w**3 * p[3]) / 6.0
    return out


def _clothoid_ratio(theta):
    theta = np.asarray(theta, dtype=float)
    c = np.sqrt(theta / np.pi)
    fs, fc = _fresnel(c)
    X, Y = fc / c, fs / c
    return (Y / np.cos(0.5 * theta)) / (X + Y * np.tan(0.5 * theta))


@dataclass(frozen=True)
class Shape:
    """A blend shape: ``depth_ratio(theta)`` = d / L, ``points(theta, s)`` at the
    parameters s in [0, 1] (increasing) with L = 1 in the corner's frame."""

    name: str
    depth_ratio: Callable
    points: Callable

    def tangent_length(self, theta, depth):
        """L for the depth d (vectorised over corners)."""
        return np.asarray(depth, dtype=float) / self.depth_ratio(np.asarray(theta, dtype=float))


SHAPE = {
    "bezier": Shape("bezier", lambda th: 0.25 * np.sin(0.5 * th), _bezier_points),
    "quintic": Shape("quintic", lambda th: 7.0 / 32.0 * np.sin(0.5 * th), _quintic_points),
    "clothoid": Shape("clothoid", _clothoid_ratio, _clothoid_points),
    "bspline": Shape("bspline", lambda th: np.sin(0.5 * th) / 3.0, _bspline_points),
}


def blend_points(shape, vertex, t_in, t_out, theta, length, m: int):
    """Points of each corner's blend, T1 to T2, mapped into space.

    shape: a :class:`Shape`, or one per corner; vertex, t_in, t_out (K, 3); theta,
    length (K,); m points per blend at parameters
    spaced uniformly in the shape's own parameter.  Returns (points (K, m, 3), phase (K, m)
    in [0, 1], the chord-length fraction along each blend)."""
    s = np.linspace(0.0, 1.0, m)
    k = vertex.shape[0]
    pts = np.empty((k, m, 3))
    shapes = [shape] * k if isinstance(shape, Shape) else list(shape)
    for i in range(k):
        local = shapes[i].points(float(theta[i]), s)  # (m, 2), T1 at origin, a = x
        a = t_in[i]
        perp = t_out[i] - np.dot(t_out[i], a) * a
        nrm = np.linalg.norm(perp)
        e2 = perp / nrm if nrm > 0 else np.zeros(3)
        origin = vertex[i] - length[i] * a
        pts[i] = origin + length[i] * (local[:, :1] * a + local[:, 1:] * e2)
    chord = np.linalg.norm(np.diff(pts, axis=1), axis=2)
    cum = np.concatenate([np.zeros((k, 1)), np.cumsum(chord, axis=1)], axis=1)
    return pts, cum / np.maximum(cum[:, -1:], 1e-300)
