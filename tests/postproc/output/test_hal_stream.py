"""``--format hal``: the stream LinuxCNC's halstreamer plays, written and then played.

The format tests run everywhere.  The tests marked ``linuxcnc`` start HAL under
``halrun``: ``streamer`` plays jerkpost's stream into three float pins, ``sampler``
records them in the same thread, and the recording must be the stream, sample for
sample, to halsampler's printed precision; ``jerkpost verify`` must pass it.  They need
LinuxCNC's realtime in user space (tests/helpers/realtime.py: they skip without it,
and fail in CI, where JERKPOST_REQUIRE_LINUXCNC=1).
"""

import io
import subprocess

import numpy as np
import pytest
from click.testing import CliRunner

from jerkpost.postproc.cli import main
from jerkpost.postproc.errors import InputError
from jerkpost.postproc.machine_profile import load_profile, merge_limits
from jerkpost.postproc.output.stream_writer import write_hal_stream, write_stream
from tests.helpers.realtime import (SAMPLE_CONFIGS, jerkpost_command, need, play_and_record, printed_like_halsampler,
                                    stream_lines, write_verify_csv)
from tests.helpers.repo import FIXTURES
from tests.helpers.synthetic_job import line_job

PROGRAM = FIXTURES / "linuxcnc" / "short_3d.ngc"
MILL = FIXTURES / "linuxcnc" / "mill_mm.ini"
#: a sample configuration with its own servo period (200 us) and inch units, X Y Z A
BOSS = SAMPLE_CONFIGS / "by_machine" / "boss" / "boss.ini"
#: jerk limits for BOSS, which has none (LinuxCNC 2.9): mm/s^3 on the command line
BOSS_JERK = ["--jx", "5000", "--jy", "5000", "--jz", "5000"]


def _job():
    return line_job(["G21 G90"], [[0, 0, 0], [3, 0, 0], [3, 4, -1]], 0.8, [20.0, 10.0], dwell=0.25)


def test_hal_stream_is_xyz_per_period_in_machine_units():
    job = _job()
    csv = io.BytesIO()
    n = write_stream(job, csv, "csv")
    ref = np.loadtxt(io.StringIO(csv.getvalue().decode()), delimiter=",", skiprows=1)[:, 1:4]
    for scale, units in ((1.0, "mm"), (25.4, "inch")):
        out = io.BytesIO()
        assert write_hal_stream(job, out, mm_per_unit=scale, units=units) == n
        lines = out.getvalue().decode().splitlines()
        comments = [ln for ln in lines if ln.startswith("#")]
        data = np.array([[float(w) for w in ln.split()] for ln in lines if not ln.startswith("#")])
        assert lines[: len(comments)] == comments  # the comments come first: halstreamer skips them
        assert "cfg=fff" in comments[0] and f"in {units}" in comments[1] and f"{n} lines" in comments[2]
        assert data.shape == (n, 3)
        np.testing.assert_allclose(data * scale, ref, rtol=1e-13, atol=1e-12)
        assert not any(w == "-0" for ln in lines for w in ln.split())


def test_hal_stream_refuses_what_cannot_be_streamed():
    from jerkpost.postproc.gcode.program import Modal, Source, Verbatim

    job = _job()
    probe = Verbatim("opaque", Source("p.ngc", 7, "G38.2 Z-5 F100"), Modal(), reason="probing")
    object.__setattr__(job, "program", job.program.__class__(job.program.name, job.program.blocks + (probe,)))
    with pytest.raises(InputError, match=r"p\.ngc:7: cannot write a stream"):
        write_hal_stream(job, io.BytesIO())


def test_command_line_hal_stream_takes_the_ini_period_and_units(tmp_path):
    inch = tmp_path / "inch.ini"
    inch.write_text(MILL.read_text().replace("LINEAR_UNITS = mm", "LINEAR_UNITS = inch")
                    .replace("SERVO_PERIOD = 1000000", "SERVO_PERIOD = 250000"))
    out = tmp_path / "s.txt"
    r = CliRunner().invoke(main, [str(PROGRAM), "-o", str(out), "--format", "hal", "--machine", str(inch),
                                  "-q"])
    assert r.exit_code == 0, r.output
    text = out.read_text()
    assert "one line per 0.00025 s" in text and "in inch" in text
    data = np.array(stream_lines(out), dtype=float)
    # the arc reaches X12 mm: in inch, to the fitted curve's tolerance (0.01 mm)
    assert np.abs(data).max() == pytest.approx(12 / 25.4, abs=0.01 / 25.4)
    r = CliRunner().invoke(main, [str(PROGRAM), "-o", str(out), "--format", "hal", "--columns", "velocity",
                                  "--machine", str(inch)])
    assert r.exit_code == 2 and "--columns is for csv/npy streams" in r.output


# ----------------------------------------------------------------------------------
# played by halstreamer, recorded by sampler, under halrun
# ----------------------------------------------------------------------------------
def _stream(tmp_path, machine, extra=()):
    out = tmp_path / "stream.txt"
    proc = subprocess.run([*jerkpost_command(), str(PROGRAM), "-o", str(out), "--format", "hal", "--machine",
                           str(machine), "-q", *extra], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out


@pytest.mark.linuxcnc
@pytest.mark.slow
@pytest.mark.parametrize("machine, extra", [(MILL, []), (BOSS, BOSS_JERK)], ids=["1kHz-mm", "boss-200us-inch"])
def test_halstreamer_plays_the_stream_sample_for_sample(tmp_path, machine, extra):
    need("halrun", "halcmd", "halstreamer", "halsampler", paths=[machine])
    profile = load_profile(machine)
    period = profile.servo_period
    stream = _stream(tmp_path, machine, extra)
    assert f"one line per {period:.9g} s" in stream.read_text()
    played = stream_lines(stream)
    rec = play_and_record(stream, round(period * 1e9), tmp_path, depth=1024)
    # every sample once, in order: consecutive sample numbers, no underrun of the streamer
    np.testing.assert_array_equal(rec.numbers, np.arange(len(played)))
    assert not np.any(rec.underruns), f"the streamer ran dry at sample {int(np.argmax(rec.underruns > 0))}"
    mismatch = [k for k, (a, b) in enumerate(zip(played, rec.tokens)) if printed_like_halsampler(a) != b]
    assert not mismatch, f"{len(mismatch)} samples differ, first {mismatch[0]}: {played[mismatch[0]]} -> {rec.tokens[mismatch[0]]}"
    # the recording, in the machine's units, holds the machine's limits in those units
    limits = merge_limits(profile, _overrides(extra))
    opts = [f"--{q[0]}{a}={float(v) / profile.mm_per_unit!r}" for q in ("jerk", "acceleration", "velocity")
            for a, v in zip("xyz", getattr(limits, q)) if np.isfinite(v)]
    csv = write_verify_csv(rec, period, tmp_path / "recorded.csv")
    proc = subprocess.run([*jerkpost_command(), "verify", str(csv), *opts], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "every limit holds" in proc.stdout


def _overrides(extra):
    return {("jerk", "xyz".index(extra[i][3])): float(extra[i + 1]) for i in range(0, len(extra), 2)}
