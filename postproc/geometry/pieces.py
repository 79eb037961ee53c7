"""Which parts of a run of blocks are exact pieces of its curve, and the parameter u.

A run's data points (the sampled program, corners replaced by their blends) get the
parameter u = cumulative chord length (mm), so that u is close to arc length and the
curve's speed |r'(u)| close to 1.  Lines are then affine in u already.  A G5 / G5.1
Bezier is a cubic in its own parameter s, so its points get u affine in s instead:
u = u_b + s du_b, du_b = its chord length, or, along a chain of tangent Beziers, the du_b
that make the chain C1 in u (du_{b+1} = du_b |B'_{b+1}(0)| / |B'_b(1)|, scaled so that
the chain keeps its length in u), unless that makes some du_b differ from its chord
length by more than ``CHAIN_BAND``.

Exact pieces (``jerkpost.postproc.geometry.exact``): every line and every Bezier that is
not next to a rounded corner, less a margin at each end where it does not meet its
neighbour C2:

- at a rounded corner, the blend's tangent length L (the blend starts where the line
  ends being exact);
- at a joint the fit smooths (a turn below ``corners.BLEND_MIN_ANGLE``, a tangent joint
  where the curvature or the speed jumps, a joint with an arc or NURBS), the length
  over which the fit can turn the curve within the tolerance:
  max(JOINT_MARGIN tol, TURN_MARGIN tol / theta, sqrt(TRANSITION tol / kappa)), at
  most half the block (a C2 curve that bends by theta, or from curvature 0 to kappa,
  over a length l strays from the corner by about theta l / 8, kappa l^2 / 48);
- none at a joint where two lines are collinear, or two Beziers meet C2 in u
  (``exact.joins_c2`` to ``JOIN_EPS``): the pieces then share control points.

Blocks too short for their margins are fitted whole, as before: the curve through a
polyline of CAM micro-segments is the smooth fit, not the polyline.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..gcode.program import Bezier
from . import corners
from .exact import ExactPiece, bezier_piece, joins_c2, line_piece
from .sampling import end_curvatures

#: Margins at joints the fit smooths, in tolerances (module docstring).
JOINT_MARGIN = 20.0
TURN_MARGIN = 8.0
TRANSITION = 48.0
#: A chain of tangent Beziers is C1 in u only while each du_b stays within these
#: multiples of its chord length (else the speed |r'(u)| would be far from even).
CHAIN_BAND = (2.0 / 3.0, 1.5)
#: A Bezier is exact only while its own speed stays within these multiples of its mean
#: (inside the segment's band toolpath.SPEED_BAND, 0.5-2).
OWN_BAND = (0.6, 1.65)
#: Runs of exact pieces shorter than this (tolerances) are fitted instead.
MIN_EXACT = 40.0
#: Two exact pieces meet C2 when their jets agree to this (mm) (exact.joins_c2).
JOIN_EPS = 1e-9


@dataclass(frozen=True, eq=False)
class Layout:
    """Exact pieces in u order (u in mm), ``joined[k]``: pieces k and k + 1 meet C2 and
    touch; ``groups``: (first, last) piece index of each run of joined pieces;
    ``data_u`` the data points' parameters (mm); ``owners`` the block of each piece."""

    pieces: tuple[ExactPiece, ...]
    joined: tuple[bool, ...]
    groups: tuple[tuple[int, int], ...]
    data_u: np.ndarray
    owners: tuple[int, ...] = ()

    def scaled(self, factor: float) -> "Layout":
        """The layout with u divided by ``factor`` (normalised to [0, 1])."""
        return Layout(tuple(p.mapped(1.0 / factor, 0.0) for p in self.pieces), self.joined, self.groups,
                      self.data_u / factor, self.owners)


@dataclass(frozen=True, eq=False)
class RunJoints:
    """The live joints of a run: block indices either side, turn angle, whether the
    corner is rounded, and the blend's tangent length L there (0 where not rounded)."""

    prev: np.ndarray
    nxt: np.ndarray
    theta: np.ndarray
    blended: np.ndarray
    blend_len: np.ndarray


def _is_bezier(m) -> bool:
    """A G5 / G5.1 Bezier whose own speed |B'(s)| stays within OWN_BAND of its mean (its
    length): exact, its parameter is the segment's, so the segment's speed band holds
    on it too; a Bezier run far from evenly in its own parameter is fitted instead."""
    g = m.geometry
    if not (isinstance(g, Bezier) and g.control.shape[0] in (3, 4)):
        return False
    speed = np.linalg.norm(g.derivative(np.linspace(0.0, 1.0, 65)), axis=-1)
    mean = g.length
    return bool(mean > 0 and speed.min() > OWN_BAND[0] * mean and speed.max() < OWN_BAND[1] * mean)


def layout(blocks, geo, smp, s_raw, joints: RunJoints, data_s, data_u, tol, allow) -> Layout:
    """The exact pieces of a run and the parameters of its data (module docstring).
    ``allow`` (n_blocks,) bool: blocks that may be exact."""
    n = len(blocks)
    # blocks shorter than MIN_EXACT tolerances are fitted (module docstring)
    live = (geo.lengths >= MIN_EXACT * tol) & allow
    line = geo.is_line & live
    bez = np.zeros(n, dtype=bool)
    for i in np.nonzero(live & ~geo.is_line)[0]:
        bez[i] = _is_bezier(blocks[i])
    j = joints
    # Beziers next to a rounded corner are fitted (the blend there is built on their
    # tangent lines, not on them)
    near_blend = np.zeros(n, dtype=bool)
    near_blend[j.prev[j.blended]] = near_blend[j.nxt[j.blended]] = True
    bez &= ~near_blend
    cand = (~j.blended) & (j.theta <= corners.TANGENT_ANGLE)
    margin = _margins(blocks, geo, j, tol)
    for _ in range(3):
        joined = cand & ((line[j.prev] & line[j.nxt]) | (bez[j.prev] & bez[j.nxt]))
        for _ in range(2):
            u = _bezier_parameters(blocks, geo, smp, s_raw, j, joined, bez, data_s, data_u)
            pieces, owner = _pieces(blocks, geo, smp, s_raw, j, joined, margin, line, bez, data_s, u)
            ok = _check_joins(pieces, owner, j, joined, geo)
            if np.array_equal(ok, joined):
                break
            joined = ok
        lay = _ordered(pieces, owner, j, joined, u)
        short = _short_groups(lay, MIN_EXACT * tol)
        if not short:
            return lay
        line[short] = False
        bez[short] = False
    return lay


def _short_groups(lay, least) -> list[int]:
    """Blocks of the runs of joined pieces shorter than ``least`` (mm): too short to be
    worth exact (at a run's end a short exact line would straighten the smooth fit
    through a CAM polyline)."""
    out = []
    for first, last in lay.groups:
        if lay.pieces[last].hi - lay.pieces[first].lo < least:
            out.extend(lay.owners[first : last + 1])
    return out


def _margins(blocks, geo, j: RunJoints, tol) -> np.ndarray:
    """Margin (mm) at each joint where the fit smooths it (module docstring)."""
    if j.prev.size == 0:
        return np.zeros(0)
    curved = np.union1d(j.prev[~geo.is_line[j.prev]], j.nxt[~geo.is_line[j.nxt]])
    k_end = np.zeros(len(blocks))
    k_start = np.zeros(len(blocks))
    if curved.size:
        k0, k1 = end_curvatures([blocks[i] for i in curved])
        k_start[curved], k_end[curved] = k0, k1
    kappa = np.maximum(k_end[j.prev], k_start[j.nxt])
    turn = np.where(j.theta > corners.TANGENT_ANGLE, TURN_MARGIN / np.maximum(j.theta, 1e-300), 0.0)
    curv = np.where(kappa > 0, np.sqrt(TRANSITION / (np.maximum(kappa, 1e-300) * tol)), 0.0)
    return tol * np.maximum(JOINT_MARGIN, np.maximum(turn, curv))


def _block_range(smp, s_raw, i):
    """(s at the block's start, s at its end, its sample indices a..b inclusive)."""
    a, b = int(smp.block_start[i]), int(smp.block_start[i + 1])
    return s_raw[a], s_raw[b], a, b


def _block_params(smp, a, b):
    """The block's own parameter at its samples a..b (1 at b, its end)."""
    par = smp.params[a : b + 1].copy()
    par[-1] = 1.0
    return par


def _bezier_parameters(blocks, geo, smp, s_raw, j, joined, bez, data_s, data_u) -> np.ndarray:
    """data_u with the exact Beziers' points affine in their own parameter, chains of
    joined Beziers C1 (module docstring).  A joint whose chain leaves CHAIN_BAND is
    cleared in ``joined`` (in place)."""
    u = data_u.copy()
    idx = np.nonzero(bez)[0]
    if idx.size == 0:
        return u
    nxt_of = {int(p): k for k, p in enumerate(j.prev)}
    done = set()
    for i in idx:
        if int(i) in done:
            continue
        chain = [int(i)]
        while True:
            k = nxt_of.get(chain[-1])
            if k is None or not joined[k] or not bez[j.nxt[k]]:
                break
            nb = int(j.nxt[k])
            trial = chain + [nb]
            if not _chain_even(blocks, geo, smp, s_raw, trial):
                joined[k] = False
                break
            chain = trial
        done.update(chain)
        _assign_chain(blocks, smp, s_raw, chain, _chain_steps(blocks, smp, s_raw, chain), data_s, u)
    return u


def _chain_steps(blocks, smp, s_raw, chain) -> np.ndarray:
    """du_b along a chain (module docstring)."""
    chord = np.array([_block_range(smp, s_raw, i)[1] - _block_range(smp, s_raw, i)[0] for i in chain])
    d = np.ones(len(chain))
    for m in range(1, len(chain)):
        g0, g1 = blocks[chain[m - 1]].geometry, blocks[chain[m]].geometry
        out = np.linalg.norm(g0.derivative(np.array(1.0)))
        inn = np.linalg.norm(g1.derivative(np.array(0.0)))
        d[m] = d[m - 1] * (inn / out if out > 0 else 1.0)
    d *= chord[0] / d[0] if len(chain) == 1 else chord.sum() / d.sum()
    return d


def _chain_even(blocks, geo, smp, s_raw, chain) -> bool:
    chord = np.array([_block_range(smp, s_raw, i)[1] - _block_range(smp, s_raw, i)[0] for i in chain])
    ratio = _chain_steps(blocks, smp, s_raw, chain) / chord
    return bool(np.all((ratio >= CHAIN_BAND[0]) & (ratio <= CHAIN_BAND[1])))


def _assign_chain(blocks, smp, s_raw, chain, steps, data_s, u) -> None:
    s0 = _block_range(smp, s_raw, chain[0])[0]
    k0 = int(np.searchsorted(data_s, s0 - 1e-12 * max(1.0, s0), side="left"))
    u_b = u[k0]
    for i, du in zip(chain, steps):
        s_lo, s_hi, a, b = _block_range(smp, s_raw, i)
        eps = 1e-12 * max(1.0, s_hi)
        lo = int(np.searchsorted(data_s, s_lo - eps, side="left"))
        hi = int(np.searchsorted(data_s, s_hi + eps, side="right"))
        par = np.interp(data_s[lo:hi], s_raw[a : b + 1], _block_params(smp, a, b))
        u[lo:hi] = u_b + par * du
        u_b += du


def _pieces(blocks, geo, smp, s_raw, j, joined, margin, line, bez, data_s, u):
    """The exact pieces (one per exact block, or none where margins eat it) and the
    block each comes from."""
    n = len(blocks)
    m0 = np.zeros(n)
    m1 = np.zeros(n)
    side = np.where(j.blended, j.blend_len, np.where(joined, 0.0, margin))
    m1[j.prev] = side
    m0[j.nxt] = side
    pieces, owner = [], []
    for i in np.nonzero(line | bez)[0]:
        s_lo, s_hi, a, b = _block_range(smp, s_raw, i)
        half = 0.5 * (s_hi - s_lo)
        lo_m, hi_m = min(m0[i], half), min(m1[i], half)
        sa, sb = s_lo + lo_m, s_hi - hi_m
        if not sb - sa > 1e-9 * max(1.0, s_hi):
            continue
        if line[i]:
            g = blocks[i].geometry
            d = (g.end - g.start) / max(s_hi - s_lo, 1e-300)
            ua, ub = np.interp([sa, sb], data_s, u)
            pieces.append(line_piece(ua, ub, g.start + (sa - s_lo) * d, g.start + (sb - s_lo) * d))
        else:
            par = _block_params(smp, a, b)
            lo = int(np.searchsorted(data_s, s_lo - 1e-12 * max(1.0, s_lo), side="left"))
            hi = int(np.searchsorted(data_s, s_hi + 1e-12 * max(1.0, s_hi), side="right")) - 1
            u0, u1 = u[lo], u[hi]
            pa, pb = np.interp([sa, sb], s_raw[a : b + 1], par)
            pieces.append(bezier_piece(u0 + pa * (u1 - u0), u0 + pb * (u1 - u0), u0, u1, blocks[i].geometry.control))
        owner.append(int(i))
    return pieces, owner


def _check_joins(pieces, owner, j, joined, geo) -> np.ndarray:
    """joined, cleared where the two pieces do not meet C2 (exact.joins_c2)."""
    ok = joined.copy()
    where = {o: k for k, o in enumerate(owner)}
    for k in np.nonzero(joined)[0]:
        a, b = where.get(int(j.prev[k])), where.get(int(j.nxt[k]))
        if a is None or b is None:
            ok[k] = False
            continue
        pa, pb = pieces[a], pieces[b]
        reach = min(pa.hi - pa.lo, pb.hi - pb.lo)
        ok[k] = abs(pa.hi - pb.lo) <= 1e-12 * max(1.0, abs(pb.lo)) and joins_c2(pa, pb, pb.lo, reach, JOIN_EPS)
    return ok


def _ordered(pieces, owner, j, joined, u) -> Layout:
    order = np.argsort([p.lo for p in pieces], kind="stable")
    pieces = [pieces[k] for k in order]
    owner = [owner[k] for k in order]
    pair = {(int(a), int(b)) for a, b, f in zip(j.prev, j.nxt, joined) if f}
    flags = tuple((owner[k], owner[k + 1]) in pair for k in range(len(pieces) - 1))
    groups, start = [], 0
    for k in range(len(pieces)):
        if k == len(pieces) - 1 or not flags[k]:
            groups.append((start, k))
            start = k + 1
    return Layout(tuple(pieces), flags, tuple(groups), u, tuple(owner))


def arc_length_map(lay: Layout, path, samples: int = 20_001):
    """The map from the fitted ``path``'s parameter u to its normalised arc length,
    except that each run of joined exact pieces is mapped affinely between the arc
    length at its ends (an exact piece must stay affine in its own parameter), and the
    layout's pieces under that map.  Returns (grid, mapped grid, pieces)."""
    grid = np.linspace(0.0, 1.0, samples)
    speed = np.linalg.norm(path(grid, 1), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(grid))])
    cum /= cum[-1]
    out = cum.copy()
    pieces = list(lay.pieces)
    for first, last in lay.groups:
        lo, hi = pieces[first].lo, pieces[last].hi
        a_lo, a_hi = np.interp([lo, hi], grid, cum)
        alpha = (a_hi - a_lo) / (hi - lo)
        beta = a_lo - alpha * lo
        sel = (grid >= lo) & (grid <= hi)
        out[sel] = alpha * grid[sel] + beta
        for k in range(first, last + 1):
            pieces[k] = pieces[k].mapped(alpha, beta)
    out = np.maximum.accumulate(out)
    out[0], out[-1] = 0.0, 1.0
    return grid, out, tuple(pieces)
