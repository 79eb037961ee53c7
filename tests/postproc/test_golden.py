"""Golden files: fresh outputs of every case in tests/regen_golden.py against the
stored ones, and checks of the stream that know nothing of the planner.

Comparison rules (docs/design/testing.md, "Golden files"):
* G-code: every line's text with its numbers masked must match exactly; the numbers
  (feeds, coordinates) within a relative 1e-5 (absolute 1e-6), since they come from
  floating-point planning that may differ in the last digits across numpy / HiGHS builds;
* report: the same keys, strings, integers and nulls exactly, floats within a relative
  1e-5 (absolute 1e-9);
* stream excerpt: the same header, row count, times and source lines exactly,
  positions within 1e-6 mm, velocities 1e-4 mm/s, accelerations and jerks within 1e-3 of
  their limit (a jerk switch moved by a rounding error flips one sample).
"""

from __future__ import annotations

import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.interpolate import BSpline

from tests.helpers.path_deviation import program_points
from tests.helpers.rs274 import canonical_path, hausdorff, near_distance, requires_rs274, run_rs274
from jerkpost.postproc.gcode.reader import read_file
from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path
from tests.regen_golden import CASES, EXPECTED, HEADER, REPO, produce, stream_excerpt

PERIOD = 0.001
TOLERANCE = 0.01  # mm: the fixtures' G64 P / the default
STEP = 0.0005  # mm: vertex spacing of the programmed polyline in the path check
_NUM = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)")


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    cache = {}

    def get(case):
        if case not in cache:
            try:
                cache[case] = produce(case, tmp_path_factory.mktemp(case))
            except RuntimeError as e:  # plan once: every test of the case reports the failure
                cache[case] = e
        if isinstance(cache[case], Exception):
            raise cache[case]
        return cache[case]

    return get


def _limits(case):
    opts = CASES[case][1]
    if "--machine" in opts:
        return merge_limits(load_profile(resolve_profile_path(opts[opts.index("--machine") + 1])))
    vals = {}
    for q, letter in (("jerk", "j"), ("acceleration", "a"), ("velocity", "v")):
        for k, ax in enumerate("xyz"):
            flag = f"--{letter}{ax}"
            if flag in opts:
                vals[(q, k)] = float(opts[opts.index(flag) + 1])
    return merge_limits(None, vals)


def _expected(case, name):
    text = (EXPECTED / case / name).read_text()
    first, rest = text.split("\n", 1)
    assert HEADER in first
    return rest


def _compare_numbers_in_lines(got: str, want: str, rtol=1e-5, atol=1e-6):
    g, w = got.splitlines(), want.splitlines()
    assert len(g) == len(w), f"{len(g)} lines, golden has {len(w)}"
    for i, (a, b) in enumerate(zip(g, w), start=1):
        assert _NUM.sub("#", a) == _NUM.sub("#", b), f"line {i}: {a!r} != {b!r}"
        na = [float(x) for x in _NUM.findall(a)]
        nb = [float(x) for x in _NUM.findall(b)]
        np.testing.assert_allclose(na, nb, rtol=rtol, atol=atol, err_msg=f"line {i}: {a!r} vs {b!r}")


#: the instant of a peak ("*_at_s" in a report's axes) is compared to this many
#: seconds: where the peak is a plateau (a jerk-bound arc: the samples of Y's jerk in
#: the inch case are within 2e-7 of each other over several milliseconds) the largest
#: sample moves by one sample with the last bit of the arithmetic: measured 4.811,
#: 4.812 and 4.813 s on one machine with numpy's AVX-512 loops off and on and on
#: another.  The peak's value, its ratio and its line are compared as every number
PEAK_INSTANT_ABS = 2e-3


def _compare_json(a, b, path="report"):
    if isinstance(b, float) and path.endswith("_at_s"):
        assert isinstance(a, (int, float)) and abs(a - b) <= PEAK_INSTANT_ABS, f"{path}: {a} != {b}"
    elif isinstance(b, dict):
        assert isinstance(a, dict) and list(a) == list(b), f"{path}: keys {list(a)} != {list(b)}"
        for k in b:
            _compare_json(a[k], b[k], f"{path}.{k}")
    elif isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            _compare_json(x, y, f"{path}[{i}]")
    elif isinstance(b, float) and not isinstance(b, bool):
        assert isinstance(a, (int, float)) and math.isclose(a, b, rel_tol=1e-5, abs_tol=1e-9), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.slow  # up to 2.9 s (measured 2026-12-21, full suite on 2 cores)
def test_blocks_gcode_matches_golden(outputs, case):
    _compare_numbers_in_lines(outputs(case)["blocks"].read_text(), _expected(case, "blocks.ngc"))


@pytest.mark.parametrize("case", [c for c, v in CASES.items() if v[2]])
@pytest.mark.slow  # up to 1.1 s (measured 2026-12-21, full suite on 2 cores)
def test_inverse_time_gcode_matches_golden(outputs, case):
    _compare_numbers_in_lines(outputs(case)["inverse"].read_text(), _expected(case, "inverse.ngc"))


@pytest.mark.parametrize("case", list(CASES))
def test_report_matches_golden(outputs, case):
    got = json.loads(outputs(case)["report"].read_text())
    want = json.loads((EXPECTED / case / "report.json").read_text())
    assert want["generated"] == HEADER
    _compare_json(got, want["report"])


@pytest.mark.parametrize("case", list(CASES))
def test_stream_excerpt_matches_golden(outputs, case):
    got = stream_excerpt(outputs(case)["stream"].read_text())
    want = _expected(case, "stream.csv").splitlines()
    assert got[0] == want[0] and len(got) == len(want)
    names = want[0].split(",")
    g = np.loadtxt(io.StringIO("\n".join(got[1:])), delimiter=",", ndmin=2)
    w = np.loadtxt(io.StringIO("\n".join(want[1:])), delimiter=",", ndmin=2)
    lim = _limits(case)
    for i, n in enumerate(names):
        if n in ("t", "line"):
            np.testing.assert_array_equal(g[:, i], w[:, i], err_msg=n)
        elif n in "xyz":
            np.testing.assert_allclose(g[:, i], w[:, i], rtol=0, atol=1e-6, err_msg=n)
        elif n[0] == "v":
            np.testing.assert_allclose(g[:, i], w[:, i], rtol=0, atol=1e-4, err_msg=n)
        else:
            k = "xyz".index(n[1])
            bound = (lim.acceleration if n[0] == "a" else lim.jerk)[k]
            scale = bound if np.isfinite(bound) else max(1.0, np.abs(w[:, i]).max())
            close = np.abs(g[:, i] - w[:, i]) <= 1e-3 * scale
            assert np.mean(close) >= 0.98, f"{n}: {np.sum(~close)} samples differ"


# ----------------------------------------------------------------------------------
# the stream, checked from positions alone
# ----------------------------------------------------------------------------------
def _programmed_polyline(program_path: Path, step: float = 0.02) -> np.ndarray:
    """The programmed path as a fine polyline, evaluated here from each block's exact
    geometry (NURBS by scipy's BSpline on weighted control points)."""
    prog = read_file(str(program_path))
    pts = []
    for m in prog.motions:
        g = m.geometry
        n = max(2, int(math.ceil(_rough_length(g) / step)) + 1)
        s = np.linspace(0.0, 1.0, n)
        if hasattr(g, "evaluate"):
            pts.append(g.evaluate(s))
        else:  # Nurbs: control (n, 3), weights, clamped knots, degree
            t = np.asarray(g.knots, dtype=float)
            x = t[g.degree] + s * (t[-g.degree - 1] - t[g.degree])
            w = np.asarray(g.weights, dtype=float)
            num = BSpline(t, np.asarray(g.control) * w[:, None], g.degree)(x)
            den = BSpline(t, w, g.degree)(x)
            pts.append(num / den[:, None])
    return np.concatenate(pts)


def _rough_length(g) -> float:
    c = getattr(g, "control", None)
    if c is not None:
        return float(np.sum(np.linalg.norm(np.diff(np.asarray(c), axis=0), axis=1)))
    return float(getattr(g, "length", np.linalg.norm(np.asarray(g.end) - np.asarray(g.start))))


@pytest.mark.parametrize("case", list(CASES))
def test_stream_from_positions_alone_obeys_limits_rests_and_stays_on_path(outputs, case):
    """Finite differences of the sampled positions: the first difference is the mean
    velocity over one period, the second central difference a positive-kernel average
    of the acceleration, the third a positive-kernel (B-spline) average of the jerk; so
    for any C2 motion they are bounded by the same limits, exactly.  The allowance is
    the plan's LIMIT_RTOL (1e-6 relative) plus the rounding of the printed positions
    (15 significant digits: eps = 1e-15 max|p|) amplified by 2^k / Ts^k."""
    text = outputs(case)["stream"].read_text()
    data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    t, p = data[:, 0], data[:, 1:4]
    np.testing.assert_allclose(np.diff(t), PERIOD, rtol=0, atol=1e-9)
    lim = _limits(case)
    eps = 1e-15 * max(1.0, np.abs(p).max())
    for k, (q, bound) in enumerate((("velocity", lim.velocity), ("acceleration", lim.acceleration), ("jerk", lim.jerk))):
        d = np.diff(p, n=k + 1, axis=0) / PERIOD ** (k + 1)
        peak = np.abs(d).max(axis=0)
        allow = bound * (1 + 1e-6) + 2 ** (k + 1) * eps / PERIOD ** (k + 1)
        assert np.all(peak <= allow), f"{q}: finite-difference peak {peak} > limit {bound}"
    # at rest at both ends: from rest the first period moves at most J Ts^3 / 6
    jmax = np.where(np.isfinite(lim.jerk), lim.jerk, 0.0)
    rest = jmax * PERIOD**3 / 6 * (1 + 1e-6) + eps
    assert np.all(np.abs(p[1] - p[0]) <= rest) and np.all(np.abs(p[-1] - p[-2]) <= rest)
    # on the programmed path, within the tolerance: distance to the nearest vertex of the
    # programmed polyline (chords of 0.02 mm: sagitta <= 2e-5 mm on the fixtures' arcs of
    # radius >= 2.5 mm) densified to STEP (at most the true distance + STEP / 2)
    poly = _programmed_polyline(REPO / CASES[case][0])
    np.testing.assert_allclose(p[-1], poly[-1], atol=1e-9)
    dist = near_distance(p, poly, STEP)
    assert dist.max() <= TOLERANCE + STEP / 2 + 2e-5, f"stream strays {dist.max():.3g} mm from the programmed path"


# ----------------------------------------------------------------------------------
# a real controller reads the output
# ----------------------------------------------------------------------------------
@requires_rs274
@pytest.mark.parametrize("case,mode", [(c, "blocks") for c in CASES] + [(c, "inverse") for c, v in CASES.items() if v[2]])
@pytest.mark.slow  # up to 1.1 s (measured 2026-12-21, full suite on 2 cores)
def test_rs274_accepts_output_and_canonical_path_matches_input(outputs, case, mode):
    out = outputs(case)[mode]
    ref_in, ref_out = run_rs274(REPO / CASES[case][0]), run_rs274(out)
    assert ref_in.ok and ref_out.ok
    assert not ref_out.messages, ref_out.messages[:5]
    p_in, _, nurbs_in, _ = canonical_path(ref_in)
    p_out, _, nurbs_out, _ = canonical_path(ref_out)
    if mode == "blocks":
        # same geometry, only feeds rewritten: the canonical moves are the same
        assert nurbs_out == nurbs_in
        np.testing.assert_allclose(p_out, p_in, atol=1e-4)
    else:
        scale = 25.4 if "G20" in (REPO / CASES[case][0]).read_text() else 1.0
        step = 0.001 / scale
        if nurbs_in:
            # rs274 -g does not print a NURBS_FEED's points: the input's path is jerkpost's
            # reading of it (which agrees with rs274 move for move: test_reader_rs274.py),
            # from rs274's start at the origin
            motions = read_file(REPO / CASES[case][0]).motions
            p_in = np.vstack([np.zeros((1, 3)), program_points(motions, step * scale) / scale])
        assert hausdorff(p_in, p_out, step) <= (TOLERANCE + 2e-4) / scale + step
