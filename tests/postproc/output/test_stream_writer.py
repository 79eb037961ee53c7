"""The fixed-period stream, on hand-built jobs with a known timing law (no planner)."""

import io

import numpy as np
import pytest

from jerkpost.postproc.errors import InputError
from jerkpost.postproc.gcode.program import Modal, Source, Verbatim
from jerkpost.postproc.output.stream_writer import field_names, iter_records, parse_columns, write_stream
from tests.helpers.synthetic_job import _U, line_job

T = 0.8
PTS = [[0, 0, 0], [3, 0, 0], [3, 4, 1]]


@pytest.fixture
def job():
    return line_job(["G21 G90"], PTS, T, [20.0, 10.0], dwell=0.25)


def _csv(job, cols=()):
    b = io.BytesIO()
    n = write_stream(job, b, "csv", cols)
    return n, b.getvalue().decode()


def test_header_and_columns(job):
    _, text = _csv(job)
    assert text.splitlines()[0] == "t,x,y,z"
    _, text = _csv(job, parse_columns("line,jerk,velocity"))
    assert text.splitlines()[0] == "t,x,y,z,vx,vy,vz,jx,jy,jz,line"
    assert parse_columns("all") == ("velocity", "acceleration", "jerk", "line")
    with pytest.raises(ValueError, match="unknown stream column 'speed'"):
        parse_columns("speed")


def test_sample_grid_covers_whole_program_at_fixed_period(job):
    n, text = _csv(job)
    rows = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    total = T + 0.25
    assert n == rows.shape[0] == int(np.ceil(total / 0.001 - 1e-9)) + 1
    np.testing.assert_allclose(np.diff(rows[:, 0]), 0.001, rtol=0, atol=1e-12)
    assert rows[-1, 0] >= total - 1e-12


def test_positions_are_the_exact_plan_with_12_significant_digits(job):
    _, text = _csv(job)
    rows = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    t = rows[:, 0]
    u = _U(np.clip(t / T, 0, 1))  # the timing law, written independently of the plan
    path_len = 3 + np.sqrt(17)
    s = u * path_len
    expect = np.where(
        (s <= 3)[:, None],
        np.stack([s, 0 * s, 0 * s], 1),
        np.array([3, 0, 0]) + ((s - 3) / np.sqrt(17))[:, None] * np.array([0, 4, 1]),
    )
    np.testing.assert_allclose(rows[:, 1:4], expect, rtol=0, atol=1e-12)
    # a mid-program value has at least 12 significant digits
    mid = text.splitlines()[600].split(",")[2]
    assert len(mid.replace(".", "").replace("-", "").lstrip("0")) >= 12


def test_dwell_is_samples_at_rest_with_its_line(job):
    b = io.BytesIO()
    write_stream(job, b, "npy", ("velocity", "line"))
    arr = np.load(io.BytesIO(b.getvalue()))
    rest = arr[arr["t"] > T + 1e-9]
    assert rest.size >= 249
    for ax in "xyz":
        assert np.all(rest[ax] == rest[ax][0])
        assert np.all(rest["v" + ax] == 0)
    assert np.all(rest["line"] == 4)  # the G4 line
    moving = arr[(arr["t"] > 0.01) & (arr["t"] < T - 0.01)]
    assert set(np.unique(moving["line"])) == {2, 3}


def test_npy_is_byte_identical_to_numpy_save_of_the_whole_array(job):
    cols = ("velocity", "acceleration", "jerk", "line")
    b = io.BytesIO()
    write_stream(job, b, "npy", cols)
    whole = np.concatenate(list(iter_records(job, cols)))
    ref = io.BytesIO()
    np.save(ref, whole)
    assert b.getvalue() == ref.getvalue()
    assert whole.dtype.names == field_names(cols)


def test_chunks_are_bounded_and_seamless(job):
    chunks = list(job.timeline.chunks(0.001, derivatives=1, chunk=100))
    assert max(c.t.size for c in chunks) == 100
    t = np.concatenate([c.t for c in chunks])
    np.testing.assert_allclose(t, np.arange(t.size) * 0.001, atol=1e-12)
    whole = job.timeline.sample(t, derivatives=1)
    np.testing.assert_array_equal(np.concatenate([c.position for c in chunks]), whole.position)


def test_csv_and_npy_agree(job):
    _, text = _csv(job, ("velocity",))
    rows = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1)
    b = io.BytesIO()
    write_stream(job, b, "npy", ("velocity",))
    arr = np.load(io.BytesIO(b.getvalue()))
    for i, name in enumerate(arr.dtype.names):
        np.testing.assert_allclose(rows[:, i], arr[name], rtol=1e-11, atol=1e-13)


def test_deterministic(job):
    assert _csv(job, ("jerk",)) == _csv(job, ("jerk",))


def test_refuses_opaque_blocks_naming_the_line():
    job = line_job(["G21"], PTS, T, [20.0, 10.0])
    opaque = Verbatim("opaque", Source("t.ngc", 7, "G81 R1 Z-2"), Modal())
    prog = job.program.__class__(job.program.name, job.program.blocks + (opaque,))
    object.__setattr__(job, "program", prog)
    with pytest.raises(InputError, match=r"^t\.ngc:7: cannot write a stream: the motion of 'G81 R1 Z-2'"):
        write_stream(job, io.BytesIO(), "csv")


def test_refusal_gives_the_readers_cause():
    job = line_job(["G21"], PTS, T, [20.0, 10.0])
    opaque = Verbatim("opaque", Source("t.ngc", 3, "G1 X1"), Modal(),
                      reason="feed move from an unknown position (Y not known yet)")
    prog = job.program.__class__(job.program.name, job.program.blocks + (opaque,))
    object.__setattr__(job, "program", prog)
    with pytest.raises(InputError, match=r"^t\.ngc:3: .*\(feed move from an unknown position \(Y not known yet\)\)"):
        write_stream(job, io.BytesIO(), "csv")
