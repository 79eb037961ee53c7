"""``jerkpost filter``: a program for LinuxCNC's ``[FILTER]`` section.

LinuxCNC's GUIs pass every file they open through the filter program named for its
extension in the machine's INI file::

    [FILTER]
    PROGRAM_EXTENSION = .ngc Jerk-limited G-code
    ngc = jerkpost filter --machine /path/machine.ini

The GUI runs ``sh -c "<program> '<file>'"`` with nothing on stdin, loads what the
program writes to stdout as the program it runs, drives its progress bar from the
``FILTER_PROGRESS=N`` lines (percent) on stderr, and when the program exits non-zero
shows the user the other stderr lines and loads nothing (``filter_program`` in AXIS).

jerkpost keeps that protocol strictly:

1. read and plan the program (progress 0 .. ``PLANNED`` %), render the re-timed G-code
   into memory, then check the plan's axis velocity, acceleration and jerk every
   period against the machine's limits (``PLANNED`` .. 99 %): nothing reaches stdout
   before all of it is known to be good;
2. write the G-code to stdout, then ``FILTER_PROGRESS=100``.

Any failure writes nothing to stdout and exactly one line to stderr: exit 2 for bad
input (``FILE:LINE: cause``: the program, the INI file, a missing jerk limit), 1 for an
internal error (a bug: the plan failed or broke a limit).
"""

from __future__ import annotations

import io
import sys
from dataclasses import dataclass

import numpy as np

from jerkpost.planner.path import AXES

from .errors import InputError
from .verify.check import DEFAULT_ALLOWANCE

#: progress (percent) reported when planning is done; the limit check takes the rest
PLANNED = 80


class _Progress:
    """``FILTER_PROGRESS=N`` lines on ``err``, each percentage once, in order."""

    def __init__(self, err):
        self.err = err
        self.last = -1

    def __call__(self, percent: float) -> None:
        n = int(max(0, min(100, percent)))
        if n > self.last:
            self.last = n
            self.err.write(f"FILTER_PROGRESS={n}\n")
            self.err.flush()


@dataclass(frozen=True)
class Excess:
    """The largest ratio of an axis quantity to its limit in a sampled plan."""

    quantity: str
    axis: str
    ratio: float
    time: float


def worst_ratio(job, period: float, progress=None) -> Excess | None:
    """The largest |value| / limit over the axes and quantities (velocity,
    acceleration, jerk) of the plan of ``job`` at t_k = k ``period``, from the plan's
    exact derivatives; None when no quantity is limited.  ``progress(fraction)``."""
    limits = {"velocity": job.limits.velocity, "acceleration": job.limits.acceleration, "jerk": job.limits.jerk}
    total = job.timeline.n_samples(period)
    worst, done = None, 0
    for smp in job.timeline.chunks(period, derivatives=3):
        for q, values in (("velocity", smp.velocity), ("acceleration", smp.acceleration), ("jerk", smp.jerk)):
            ratio = np.abs(values) / np.asarray(limits[q])[None, :]  # inf limit -> 0
            i, k = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
            if worst is None or ratio[i, k] > worst.ratio:
                worst = Excess(q, AXES[k], float(ratio[i, k]), float(smp.t[i]))
        done += smp.t.size
        if progress is not None:
            progress(done / total)
    return worst if worst is not None and worst.ratio > 0 else None


def filtered_gcode(in_path: str, settings, progress) -> tuple[str, tuple[str, ...]]:
    """Plan ``in_path``, render and check it: the G-code text (module docstring) and
    the warnings for the user (the INI file's, the job's)."""
    from .cli import load_machine, plan_job
    from .output.gcode_writer import write_gcode

    job = plan_job(in_path, settings, progress=lambda done, total: progress(PLANNED * done / max(total, 1)))
    progress(PLANNED)
    buf = io.StringIO(newline="\n")
    write_gcode(job, buf, settings.mode)
    worst = worst_ratio(job, job.options.period, lambda f: progress(PLANNED + (99 - PLANNED) * f))
    if worst is not None and worst.ratio > 1.0 + DEFAULT_ALLOWANCE:
        raise RuntimeError(
            f"the plan exceeds the {worst.axis} {worst.quantity} limit ({worst.ratio:.4g} x at t = {worst.time:.6g} s)"
        )
    profile = load_machine(settings.machine)
    return buf.getvalue(), (profile.warnings if profile else ()) + tuple(job.warnings)


def run_filter(in_path: str, settings, out=None, err=None) -> int:
    """The filter protocol (module docstring); returns the exit status."""
    from jerkpost.planner.errors import JerkpostError

    out = sys.stdout.buffer if out is None else out
    err = sys.stderr if err is None else err
    progress = _Progress(err)
    progress(0)
    try:
        text, warnings = filtered_gcode(in_path, settings, progress)
    except InputError as e:
        err.write(f"{_one_line(str(e))}\n")
        return 2
    except JerkpostError as e:  # a LimitError or PathError that escaped: still bad input
        err.write(f"{in_path}: {_one_line(str(e))}\n")
        return 2
    except KeyboardInterrupt:
        err.write("jerkpost filter: interrupted\n")
        return 130
    except Exception as e:  # noqa: BLE001 - LinuxCNC shows this line to the user
        err.write(f"jerkpost filter: internal error: {type(e).__name__}: {_one_line(str(e))} (this is a bug)\n")
        return 1
    out.write(text.encode("utf-8"))
    out.flush()
    for w in warnings:
        err.write(f"jerkpost: warning: {_one_line(w)}\n")
    progress(100)
    return 0


def _one_line(text: str) -> str:
    return " ".join(text.split())
