"""End to end: G-code in, every output out, checked by tools that know nothing of the
planner.

1. Random programs (lines, arcs and helices, G5 / G5.1 splines, rapids, dwells, feed
   changes) with random limits: the stream passes ``jerkpost verify`` (every limit within
   its 1 % allowance, at rest at both ends, on the programmed path within the
   tolerance), and both G-code modes pass rs274 with the same path as the input.
2. The outputs are byte-identical across ``--jobs 1/2/4`` and across runs in separate
   processes, on a program of many segments (fixtures/determinism/many_segments.ngc).
3. The regression fixture of the jump (fixtures/regression/corner_jump.ngc): its stream
   passes ``jerkpost verify``.
"""

from __future__ import annotations

import math
import random
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jerkpost.planner.limits import AxisLimits
from jerkpost.postproc import cli
from jerkpost.postproc.api import POOL_MIN_BLOCKS
from jerkpost.postproc.verify.check import DEFAULT_ALLOWANCE, verify_files
from tests.helpers.repo import FIXTURES, REPO
from tests.helpers.rs274 import canonical_path, hausdorff, requires_rs274, run_rs274
from tests.regen_golden import _settings

TOLERANCE = 0.01  # mm: the path tolerance given to jerkpost
#: feed segments of a random program (each short, separated by a rapid or a dwell)
GROUPS = (9, 11)


def _point(rng, pos, lo, hi):
    d = rng.uniform(lo, hi)
    th, z = rng.uniform(0, 2 * math.pi), rng.uniform(-0.3, 0.3) * d
    return np.round(pos + [d * math.cos(th), d * math.sin(th), z], 4)


def _xyz(p) -> str:
    return " ".join(f"{a}{v:.4f}" for a, v in zip("XYZ", p))


def _feed_move(rng, pos) -> tuple[str, np.ndarray]:
    """One feed move from ``pos``: a line, an arc or helix (I J), a G5 or a G5.1 spline."""
    kind = rng.choice(["line", "arc", "arc", "g5", "g51"])
    if kind == "line":
        end = _point(rng, pos, 2, 20)
        return f"G1 {_xyz(end)}", end
    if kind == "arc":
        r, phi = rng.uniform(2, 10), rng.uniform(0, 2 * math.pi)
        centre = np.round(pos[:2] - r * np.array([math.cos(phi), math.sin(phi)]), 4)
        r = float(np.hypot(*(pos[:2] - centre)))
        sweep = rng.choice([-1, 1]) * rng.uniform(0.4, 5.5)
        th = math.atan2(pos[1] - centre[1], pos[0] - centre[0]) + sweep
        end = np.round([centre[0] + r * math.cos(th), centre[1] + r * math.sin(th),
                        pos[2] + rng.choice([0.0, rng.uniform(-2, 2)])], 4)
        i, j = centre - pos[:2]
        return f"{'G3' if sweep > 0 else 'G2'} {_xyz(end)} I{i:.4f} J{j:.4f}", end
    end = np.concatenate([_point(rng, pos, 4, 15)[:2], pos[2:]])
    if kind == "g5":
        i, j, p, q = (round(rng.uniform(-4, 4), 4) for _ in range(4))
        return f"G5 X{end[0]:.4f} Y{end[1]:.4f} I{i:.4f} J{j:.4f} P{p:.4f} Q{q:.4f}", end
    mid = 0.5 * (pos[:2] + end[:2]) + np.array([rng.uniform(-3, 3), rng.uniform(-3, 3)])
    i, j = np.round(mid - pos[:2], 4)
    return f"G5.1 X{end[0]:.4f} Y{end[1]:.4f} I{i:.4f} J{j:.4f}", end


def random_program(rng: random.Random) -> str:
    """Groups of one or two feed moves, each group after a rapid or a dwell (G4 P0: a
    stop), so that each group is a segment of its own; feeds change now and then."""
    pos = np.zeros(3)
    lines = ["G21 G90 G17 G94", "G0 X0 Y0 Z0", f"F{rng.choice([300, 1200, 3000, 9000])}"]
    for _ in range(rng.randint(*GROUPS)):
        sep = rng.choice(["rapid", "dwell", "stop"])
        if sep == "rapid":
            pos = _point(rng, pos, 3, 30)
            lines.append(f"G0 {_xyz(pos)}")
        else:
            lines.append(f"G4 P{rng.choice([0.05, 0.2]) if sep == 'dwell' else 0}")
        if rng.random() < 0.3:
            lines.append(f"F{rng.choice([300, 1200, 3000, 9000])}")
        for _ in range(rng.randint(1, 2)):
            text, pos = _feed_move(rng, pos)
            lines.append(text)
    lines.append("M2")
    return "\n".join(lines) + "\n"


def random_limits(rng: random.Random) -> list[str]:
    args = []
    for ax in "xyz":
        args += [f"--j{ax}", f"{rng.choice([300, 2000, 10000, 50000]) * rng.uniform(0.8, 1.2):.6g}"]
        if rng.random() < 0.7:
            args += [f"--a{ax}", f"{rng.choice([100, 500, 2000]) * rng.uniform(0.8, 1.2):.6g}"]
        if rng.random() < 0.7:
            args += [f"--v{ax}", f"{rng.choice([30, 100, 400]) * rng.uniform(0.8, 1.2):.6g}"]
    return args


def _limits_of(args) -> AxisLimits:
    vals = {"jerk": [math.inf] * 3, "acceleration": [math.inf] * 3, "velocity": [math.inf] * 3}
    names = {"j": "jerk", "a": "acceleration", "v": "velocity"}
    for flag, v in zip(args[::2], args[1::2]):
        vals[names[flag[2]]]["xyz".index(flag[3])] = float(v)
    return AxisLimits(**vals)


def _canonical(path):
    ref = run_rs274(path)
    assert ref.ok and not ref.messages, (ref.error, ref.messages[:3])
    return canonical_path(ref)


@pytest.mark.slow
@requires_rs274
@settings(max_examples=5)
@given(seed=st.integers(0, 2**31 - 1))
def test_random_programs_pass_verify_and_rs274(tmp_path_factory, seed):
    rng = random.Random(seed)
    folder = tmp_path_factory.mktemp("e2e")
    src = folder / "p.ngc"
    src.write_text(random_program(rng))
    opts = [*random_limits(rng), "--tolerance", str(TOLERANCE)]
    assert run_rs274(src).ok, src.read_text()
    job = cli.plan_job(str(src), _settings(opts))
    out = {k: folder / n for k, n in (("stream", "s.npy"), ("blocks", "b.ngc"), ("inverse", "i.ngc"))}
    cli.write_outputs(job, str(out["stream"]), _settings(opts))
    cli.write_outputs(job, str(out["blocks"]), _settings(opts))
    cli.write_outputs(job, str(out["inverse"]), _settings(opts, mode="inverse-time"))
    # the stream: jerkpost verify, from the positions alone
    rep = verify_files(str(out["stream"]), _limits_of(opts[:-2]), DEFAULT_ALLOWANCE, str(src))
    assert rep.ok, [(e.axis, e.quantity, e.ratio) for e in rep.extremes if e.ratio and e.ratio > 1 + DEFAULT_ALLOWANCE]
    assert rep.start.at_rest and rep.end.at_rest
    assert rep.deviation <= TOLERANCE + 1e-3
    # the G-code: rs274 reads the same path
    p_in, _, nurbs_in, _ = _canonical(src)
    p_blocks, _, nurbs_blocks, _ = _canonical(out["blocks"])
    assert nurbs_blocks == nurbs_in
    np.testing.assert_allclose(p_blocks, p_in, atol=1e-4)
    p_inv, _, _, _ = _canonical(out["inverse"])
    if nurbs_in == 0:  # rs274 -g does not print the points of a spline
        step = 0.002
        assert hausdorff(p_in, p_inv, step) <= TOLERANCE + 2e-4 + step


# ----------------------------------------------------------------------------------
# determinism
# ----------------------------------------------------------------------------------
MANY = FIXTURES / "determinism" / "many_segments.ngc"
MACHINE = ["--machine", "linuxcnc_scurve"]


def _all_outputs(folder, jobs: int) -> dict[str, bytes]:
    opts = [*MACHINE, "--jobs", str(jobs)]
    job = cli.plan_job(str(MANY), _settings(opts, jobs=jobs))
    # the pool has work: runs of POOL_MIN_BLOCKS moves are fitted and planned there
    assert sum(len(getattr(s, "blocks", ())) >= POOL_MIN_BLOCKS for s in job.segments) >= 4
    names = {"npy": "s.npy", "csv": "s.csv", "blocks": "b.ngc", "inverse": "i.ngc"}
    for kind, name in names.items():
        mode = "inverse-time" if kind == "inverse" else "blocks"
        rep = folder / f"{kind}.json"
        cli.write_outputs(job, str(folder / name), _settings(opts, jobs=jobs, mode=mode), report_path=str(rep))
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.mark.slow
def test_outputs_are_byte_identical_across_jobs_and_runs(tmp_path, monkeypatch):
    from jerkpost.postproc import api

    monkeypatch.setattr(api, "POOL_MIN_PROGRAM", 0)  # the fixture's 400 blocks go to the workers too
    (tmp_path / "1").mkdir()
    ref = _all_outputs(tmp_path / "1", 1)
    for jobs in (2, 4):
        (tmp_path / str(jobs)).mkdir()
        got = _all_outputs(tmp_path / str(jobs), jobs)
        assert got.keys() == ref.keys()
        for name in ref:
            assert got[name] == ref[name], f"{name} differs between --jobs 1 and --jobs {jobs}"
    # a run in a fresh process (its own hash seed, its own imports)
    out = tmp_path / "again.npy"
    p = subprocess.run([sys.executable, "-m", "jerkpost.postproc.cli", str(MANY), "-o", str(out), *MACHINE,
                        "--jobs", "2", "-q"], cwd=REPO, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    assert out.read_bytes() == ref["s.npy"]


# ----------------------------------------------------------------------------------
# the jump: a regression fixture
# ----------------------------------------------------------------------------------
CORNER_JUMP = FIXTURES / "regression" / "corner_jump.ngc"
#: the limits it was found with (a random search over programs and limits on 707dc26~1)
JUMP_LIMITS = {"j": 47911.494420342744, "a": 3130.718753489242, "v": 303.93716751221996}


@pytest.mark.slow
def test_corner_jump_fixture_stream_passes_verify(tmp_path):
    """On 707dc26~1 (the interval times of the robust timing law from a capped Newton)
    this stream jumped at line 11, t = 4.857 s: Z velocity 2.23 x its limit, Z jerk
    14,988 x, X and Y accelerations 203 x and 160 x (``jerkpost verify``); the same code
    with the self-check refuses to write it (exit 1, line 11, the Z jerk limit)."""
    args = [f"--{q}{ax}" if i == 0 else repr(v) for q, v in JUMP_LIMITS.items() for ax in "xyz" for i in (0, 1)]
    out = tmp_path / "s.npy"
    p = subprocess.run([sys.executable, "-m", "jerkpost.postproc.cli", str(CORNER_JUMP), "-o", str(out), *args, "-q"],
                       cwd=REPO, capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    rep = verify_files(str(out), _limits_of(args), DEFAULT_ALLOWANCE, str(CORNER_JUMP))
    assert rep.ok, [(e.axis, e.quantity, e.ratio, e.line) for e in rep.extremes if e.ratio > 1 + DEFAULT_ALLOWANCE]
    assert rep.start.at_rest and rep.end.at_rest
