"""The library call ``jerkpost.retime``."""

import numpy as np
import pytest

from jerkpost import AxisLimits, retime

XY_AT_Z53 = """G21 G90 G17
G92 X0 Y0 Z5.3
G1 X10 Y0 F600
G2 X20 Y10 I0 J10
G1 X20 Y20
G3 X10 Y30 I-10 J0
M2
"""


def test_xy_program_at_a_z_offset_needs_no_z_limit():
    """Regression: an XY program at Z5.3 (set with G92), given jerk limits for X and Y
    only, was refused with "jerk[Z] is needed: the path moves axis Z" (the robust
    engine counted rounding noise in the fitted z as motion); at Z0 it planned."""
    limits = AxisLimits(jerk=[500.0, 500.0, np.inf])
    at_offset = retime(XY_AT_Z53, limits)
    at_zero = retime(XY_AT_Z53.replace("Z5.3", "Z0"), limits)
    assert at_offset.duration == at_zero.duration > 0


def test_segments_come_out_as_they_are_fitted(monkeypatch):
    """iter_segments gives a segment out before the next feed stretch is fitted (what
    lets the workers plan while the main process fits), and the same items as
    build_segments."""
    from jerkpost.postproc.api import read_program_input
    from jerkpost.postproc.geometry import toolpath

    text = "G21 G90\nG0 X0 Y0\nG1 X10 Y2 F600\nG1 X20 Y0\nG4 P1\nG4 P2\nG0 X30\nG1 X40 Y3 F600\nG1 X50 Y0\nM2\n"
    prog = read_program_input(text)
    fitted = []
    real = toolpath.fit_work
    monkeypatch.setattr(toolpath, "fit_work", lambda work: fitted.append(work.blocks) or real(work))
    items = toolpath.iter_segments(prog)
    first_feed = next(i for i in items if getattr(i, "kind", "") == "feed")
    assert len(fitted) == 1 and first_feed.blocks == fitted[0]
    rest = list(items)
    assert len(fitted) == 2
    # the two dwells are one pause, given out whole (M2 is the other)
    pauses = [i for i in rest if isinstance(i, toolpath.Pause)]
    assert [p.dwell for p in pauses] == [3.0, 0.0]
    kinds = [getattr(i, "kind", "pause") for i in toolpath.build_segments(prog)]
    assert kinds == ["feed", "pause", "rapid", "feed", "pause"]  # G0 X0 Y0 from the origin: no move


def test_planning_takes_back_the_last_waiting_segment_first():
    from collections import deque

    from jerkpost.postproc.api import _Planning

    planning = _Planning(jobs=2)
    planning.tasks = list(range(6))
    # 0, 1 and 3 were submitted to the pool, 2 and 4 wait for a free worker, 5 was never meant for it
    planning._pool_tasks = {0, 1, 2, 3, 4}
    planning._waiting = deque([(2, ()), (4, ())])
    done = {}
    order = []
    while (j := planning._take_back(0, done)) is not None:
        order.append(j)
        done[j] = "planned here"
    assert order == [5, 4, 2]
    assert not planning._waiting


def test_a_pool_task_is_submitted_only_when_a_worker_is_free(monkeypatch):
    """No task waits inside the pool, where it could not be taken back: with one worker,
    one task is in flight; each completion submits the first waiting one; this process
    claims a waiting task at its turn."""
    from collections import deque

    from jerkpost.postproc import api, workers

    class Future:
        def __init__(self):
            self.callbacks = []

        def add_done_callback(self, fn):
            self.callbacks.append(fn)

        def cancelled(self):
            return False

        def exception(self):
            return None

    submitted = []
    monkeypatch.setattr(workers, "submit", lambda pool, fn, works: submitted.append(works) or Future())
    planning = api._Planning(jobs=2)
    planning.pool = object()
    planning.tasks = list(range(4))
    planning._pool_tasks = {0, 1, 2, 3}
    with planning._lock:
        planning._waiting = deque([(0, "a"), (1, "b"), (2, "c"), (3, "d")])
        planning._feed_pool()
    assert submitted == ["a"] and [k for k, _ in planning._waiting] == [1, 2, 3]
    first = planning.futures[0]
    assert not planning._claim(0)  # submitted: its result comes from the pool
    for fn in first.callbacks:
        fn(first)
    assert submitted == ["a", "b"] and planning._in_flight == 1
    assert planning._claim(2) and [k for k, _ in planning._waiting] == [3]
    planning._closing = True  # leaving the context: nothing more goes in
    second = planning.futures[1]
    for fn in second.callbacks:
        fn(second)
    assert submitted == ["a", "b"] and planning._in_flight == 0


# ----------------------------------------------------------------------------------
# runs fitted and planned in worker processes (retime(jobs=...))
# ----------------------------------------------------------------------------------
@pytest.fixture
def pooled(monkeypatch):
    """Small programs through the worker pool too (POOL_MIN_PROGRAM 0); the list of
    tasks sent to it, each a tuple of runs."""
    from jerkpost.postproc import api

    monkeypatch.setattr(api, "POOL_MIN_PROGRAM", 0)
    sent = []
    real = api._Planning._send
    monkeypatch.setattr(api._Planning, "_send", lambda self, items: sent.append(items) or real(self, items))
    return sent


def _wavy_run(n: int, z: bool = False, feed: str = " F1200") -> list[str]:
    """n short G1 moves along a wave from (0, 0, 0) (one run of feed moves), Z moving
    if ``z``; :func:`_program` shifts each run to where its rapids went."""
    out = []
    for i in range(1, n + 1):
        x = 0.5 * i
        out.append(f"G1 X{x:.3f} Y{np.sin(x / 3.0):.4f}" + (f" Z{0.2 * (np.cos(x / 4.0) - 1):.4f}" if z else "")
                   + (feed if i == 1 else ""))
    return out


def _program(*runs) -> str:
    """The runs one after the other, each moved to Y = 10 k and joined by rapids."""
    lines = ["G21 G90 G17 G64 P0.01", "G0 X0 Y0 Z0"]
    for k, run in enumerate(runs):
        if k:
            lines += ["G0 Z5", f"G0 X0 Y{10 * k}", "G0 Z0"]
        lines += [_shift_y(line, 10 * k) for line in run]
    return "\n".join(lines + ["M2"]) + "\n"


def _shift_y(line: str, dy: float) -> str:
    words = line.split()
    return " ".join(f"Y{float(w[1:]) + dy:.4f}" if w.startswith("Y") else w for w in words)


def test_runs_fitted_in_workers_give_the_same_job(pooled):
    """The workers fit what the main process would have fitted: the same segments,
    plans and block times with jobs 2 as with 1 (two runs go to the worker), and the
    segments hold the program's own block objects."""
    from jerkpost.postproc.api import POOL_MIN_BLOCKS, read_program_input

    prog = read_program_input(_program(_wavy_run(POOL_MIN_BLOCKS + 10), _wavy_run(5),
                                       _wavy_run(POOL_MIN_BLOCKS + 30)))
    limits = AxisLimits(jerk=[2e4] * 3, acceleration=[2e3] * 3, velocity=[200.0] * 3)
    one, two = retime(prog, limits, jobs=1), retime(prog, limits, jobs=2)
    assert len(one.segments) == len(two.segments)
    assert sum(len(getattr(s, "blocks", ())) >= POOL_MIN_BLOCKS for s in two.segments) == 2
    for a, b in zip(one.segments, two.segments):
        assert type(a) is type(b) and len(a.blocks) == len(b.blocks)
        assert all(x is y for x, y in zip(a.blocks, b.blocks))
        if hasattr(a, "path"):
            np.testing.assert_array_equal(a.path.coeffs, b.path.coeffs)
            np.testing.assert_array_equal(a.block_u, b.block_u)
    assert [p.duration for p in one.plans if p] == [p.duration for p in two.plans if p]
    assert [one.block_timing(b) for b in prog.blocks] == [two.block_timing(b) for b in prog.blocks]
    assert sum(one.block_timing(b) is not None for b in prog.blocks) >= 2 * POOL_MIN_BLOCKS
    # jobs 2 sent the two long runs to the worker, one task each; the short one stayed here
    assert [[len(w.blocks) for w in task] for task in pooled] == [[POOL_MIN_BLOCKS + 10], [POOL_MIN_BLOCKS + 30]]


def test_small_programs_start_no_worker(monkeypatch):
    """Below POOL_MIN_PROGRAM blocks nothing goes to a pool (a worker's start costs
    more than such a program takes)."""
    from jerkpost.postproc import api

    sent = []
    monkeypatch.setattr(api._Planning, "_send", lambda self, items: sent.append(items))
    text = _program(_wavy_run(api.POOL_MIN_BLOCKS + 10))
    assert len(text.splitlines()) < api.POOL_MIN_PROGRAM
    assert retime(text, AxisLimits(jerk=[2e4] * 3), jobs=2).duration > 0 and sent == []


def test_the_first_bad_run_in_program_order_is_reported_with_workers(pooled):
    """A long run (in the worker) and a short one after it (done here first) both move
    Z without a Z jerk limit: the error names the long run's first line, as with jobs 1."""
    from jerkpost.postproc.api import POOL_MIN_BLOCKS
    from jerkpost.postproc.errors import InputError

    text = _program(_wavy_run(POOL_MIN_BLOCKS + 10, z=True), _wavy_run(5, z=True))
    limits = AxisLimits(jerk=[2e4, 2e4, np.inf])
    messages = []
    for jobs in (1, 2):
        with pytest.raises(InputError) as e:
            retime(text, limits, jobs=jobs)
        messages.append(str(e.value))
    assert len(pooled) == 1  # the long run went to the worker
    assert messages[0] == messages[1] == "<string>:3: this move drives axis Z but no jerk limit is given for it " \
                                         "(--jz or a --machine profile)"


def test_a_gcode_error_met_in_a_worker_keeps_its_kind_and_line(monkeypatch, pooled):
    """Bad G-code found by a worker's fit comes back as the same GCodeError (file,
    line, message) as in the main process (the worker is forked after the patch)."""
    import multiprocessing


    from jerkpost.postproc.api import POOL_MIN_BLOCKS
    from jerkpost.postproc.errors import GCodeError
    from jerkpost.postproc.geometry import toolpath

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the patch reaches the worker only when it is forked")

    def refuse(work):
        src = work.blocks[5].source
        raise GCodeError(src.file, src.line, "a move this fit cannot take")

    monkeypatch.setattr(toolpath, "fit_work", refuse)
    text = _program(_wavy_run(POOL_MIN_BLOCKS + 10))
    got = []
    for jobs in (1, 2):
        with pytest.raises(GCodeError) as e:
            retime(text, AxisLimits(jerk=[2e4] * 3), jobs=jobs)
        got.append((e.value.file, e.value.line, e.value.message))
    assert got[0] == got[1] == ("<string>", 8, "a move this fit cannot take")


def test_a_fit_that_fails_is_an_internal_error_naming_the_run(monkeypatch, pooled):
    """An exception other than bad input in a fit, here or in a worker (forked after
    the patch, so it fits with it): PlanningFailure naming the run's first line, with
    the fit's traceback chained."""
    import multiprocessing


    from jerkpost.postproc import api
    from jerkpost.postproc.geometry import toolpath

    def broken(work):
        raise ZeroDivisionError("in the fit")

    monkeypatch.setattr(toolpath, "fit_work", broken)
    text = _program(_wavy_run(api.POOL_MIN_BLOCKS + 10))
    for jobs in (1, 2) if multiprocessing.get_start_method() == "fork" else (1,):
        with pytest.raises(api.PlanningFailure) as e:
            retime(text, AxisLimits(jerk=[2e4] * 3), jobs=jobs)
        assert str(e.value) == "fitting the moves at <string>:3 failed: ZeroDivisionError: in the fit"
        assert "ZeroDivisionError" in str(e.value.__cause__) and "broken" in str(e.value.__cause__)


def test_pool_workers_share_an_object_without_pickling_it():
    """workers.new_pool(shared=...): a forked worker has the object itself (one that
    cannot be pickled reaches it)."""
    import multiprocessing


    from jerkpost.postproc import workers

    if multiprocessing.get_start_method() != "fork":
        pytest.skip("shared objects are inherited only by forked workers")
    pool = workers.new_pool(1, shared=_Unpicklable(41))
    try:
        assert workers.submit(pool, _shared_value).result() == 42
    finally:
        workers.stop_pool(pool, now=False)


class _Unpicklable:
    def __init__(self, value):
        self.value = value

    def __reduce__(self):
        raise TypeError("not to be pickled")


def _shared_value():
    from jerkpost.postproc import workers

    return workers.shared().value + 1


def _semicircle_wave(radius: float, n: int = 100) -> str:
    """n semicircles of ``radius`` in X, alternately above and below: a wave whose
    amplitude is the default tolerance (0.01 mm) for radius 0.01."""
    lines = ["G21 G90 G17", "G0 X0 Y0", "G1 F2000"]
    lines += [f"G{2 + i % 2} X{2 * radius * (i + 1):.4f} Y0 R{radius:g}" for i in range(n)]
    return "\n".join(lines + ["M2"]) + "\n"


def test_a_fit_that_ends_above_its_tolerance_is_reported_as_a_warning():
    """Found by a sweep of generated programs: a wave of 0.01 mm semicircles (its
    amplitude the tolerance itself) ends with the fit's deviation bound at about 3x the
    tolerance (the monotone feet of fit.deviation on a curve that crosses the program
    every 0.02 mm); the summary printed "max deviation 0.0311 mm" beside a tolerance of
    0.01 mm with no warning.  Every segment above its tolerance is named, with its
    lines; a program whose fit holds its tolerance has no such warning."""
    limits = AxisLimits(jerk=[5e4, 5e4, 2e4], acceleration=[3000, 3000, 1500], velocity=[200, 200, 100])
    job = retime(_semicircle_wave(0.01), limits, name="wave.ngc")
    over = [(s, s.deviation) for s in job.segments if getattr(s, "deviation", 0.0) > getattr(s, "tolerance", np.inf)]
    assert over, "the case no longer misses its tolerance: find another"
    misses = [w for w in job.warnings if "deviation bound" in w]
    assert len(misses) == len(over)
    assert misses[0].startswith("wave.ngc:3-103: ") and f"{over[0][1]:.3g} mm is above the tolerance 0.01 mm" in misses[0]
    held = retime(_semicircle_wave(1.0, 20), limits, name="wide.ngc")
    assert all(s.deviation <= s.tolerance for s in held.segments if hasattr(s, "deviation"))
    assert not [w for w in held.warnings if "deviation bound" in w]


@pytest.mark.parametrize("kw, error, named", [
    (dict(limits=None), TypeError, "limits"),
    (dict(limits={"jerk": 1.0}), TypeError, "limits"),
    (dict(period="0.001"), TypeError, "period"),
    (dict(period=None), TypeError, "period"),
    (dict(period=1e-7), ValueError, "period"),
    (dict(tolerance="0.01"), TypeError, "tolerance"),
    (dict(path_speed="5"), TypeError, "path_speed"),
    (dict(path_jerk=-1.0), ValueError, "path_jerk"),
    (dict(chord_error=-1.0), ValueError, "chord_error"),
    (dict(chord_error=float("nan")), ValueError, "chord_error"),
    (dict(jobs=True), ValueError, "jobs"),
    (dict(jobs=1.5), ValueError, "jobs"),
])
def test_bad_arguments_are_named_before_any_work(kw, error, named):
    """Every argument of retime is checked up front and named in its error (found by a
    sweep of the library: a str period was "'>' not supported", a negative chord error
    an internal PlanningFailure after the read)."""
    args = dict(limits=AxisLimits(jerk=[500.0] * 3))
    args.update(kw)
    with pytest.raises(error, match=named):
        retime("G21 G90\nG0 X0 Y0\nG1 X10 Y5 F600\nM2\n", args.pop("limits"), **args)


def test_a_numpy_integer_is_a_number_of_jobs():
    job = retime("G21 G90\nG0 X0 Y0\nG1 X10 Y5 F600\nM2\n", AxisLimits(jerk=[500.0] * 3), jobs=np.int64(1))
    assert job.duration > 0


def test_a_tolerance_too_fine_to_check_is_refused_at_the_run():
    """A 251 mm circle at 1e-6 mm would take 2.5e8 dense samples to check its fit (an
    800 mm spiral at 1e-6 grew a process to 24 GB): refused at once, naming the run's
    line and the tolerance it could take."""
    from jerkpost.postproc.errors import InputError

    text = "G21 G90\nG0 X40 Y0\nG2 X40 Y0 I-40 J0 F1200\nG1 X50 Y10\nM2\n"
    with pytest.raises(InputError, match=r"^<string>:3: a tolerance of 1e-06 mm .* at least 2.\de-06 mm"):
        retime(text, AxisLimits(jerk=[5e4] * 3), tolerance=1e-6)
