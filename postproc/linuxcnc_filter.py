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
   into memory, and pass the motion through the self-check every command's outputs pass
   (:mod:`jerkpost.postproc.verify.self_check`: positions sampled every period, checked
   with ``jerkpost verify``'s estimator against the machine's limits): nothing reaches
   stdout before all of it is known to be good;
2. write the G-code to stdout, then ``FILTER_PROGRESS=100``.

Any failure writes nothing to stdout and exactly one line to stderr: exit 2 for bad
input (``FILE:LINE: cause``: the program, the INI file, a missing jerk limit), 1 for an
internal error (a bug: the plan failed or broke a limit, named with its line).
"""

from __future__ import annotations

import io
import sys

from .errors import InputError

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


def filtered_gcode(in_path: str, settings, progress) -> tuple[bytes, tuple[str, ...]]:
    """Plan ``in_path``, render and check it: the G-code (module docstring), in the
    program's own encoding, and the warnings for the user (the INI file's, the job's)."""
    from .cli import load_machine, plan_job
    from .output.gcode_writer import write_gcode
    from .verify import self_check

    job = plan_job(in_path, settings, progress=lambda done, total: progress(PLANNED * done / max(total, 1)),
                   freeze=True)  # one program, then the process ends
    progress(PLANNED)
    buf = io.StringIO(newline="\n")
    if settings.mode == "blocks":
        check = self_check.check_plan(job, job.options.period)
        write_gcode(job, buf, "blocks")
    else:
        monitor = self_check.for_job(job, job.options.period, "inverse-time G-code")
        write_gcode(job, buf, settings.mode, monitor=monitor)
        check = monitor.result()
    self_check.gate(check, job)
    profile = load_machine(settings.machine)
    return buf.getvalue().encode(job.program.encoding), (profile.warnings if profile else ()) + tuple(job.warnings)


def run_filter(in_path: str, settings, out=None, err=None) -> int:
    """The filter protocol (module docstring); returns the exit status."""
    from jerkpost.planner.errors import JerkpostError

    from .verify.self_check import SelfCheckFailure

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
    except SelfCheckFailure as e:
        err.write(f"jerkpost filter: internal error: {_one_line(str(e))} (this is a bug)\n")
        return 1
    except KeyboardInterrupt:
        err.write("jerkpost filter: interrupted\n")
        return 130
    except Exception as e:  # noqa: BLE001 - LinuxCNC shows this line to the user
        err.write(f"jerkpost filter: internal error: {type(e).__name__}: {_one_line(str(e))} (this is a bug)\n")
        return 1
    try:
        out.write(text)
        out.flush()
    except OSError as e:  # stdout closed or full: one line, as every other failure
        from .output.commit import stdout_error, stdout_lost

        stdout_lost()
        err.write(f"jerkpost filter: {stdout_error(e)}\n")
        return 1
    for w in warnings:
        err.write(f"jerkpost: warning: {_one_line(w)}\n")
    progress(100)
    return 0


def _one_line(text: str) -> str:
    return " ".join(text.split())
