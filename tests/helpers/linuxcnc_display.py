"""A headless [DISPLAY] program for LinuxCNC, for the filter test.

LinuxCNC starts it as ``DISPLAY -ini FILE.ini`` once task, motion and HAL are up, and
shuts down when it exits.  It opens programs the way the AXIS GUI opens a file: the
[FILTER] program for the file's extension is run by AXIS's own ``get_filter`` and
``filter_program`` functions, taken from the installed ``/usr/bin/axis`` (only its Tk
progress bar is replaced), and the program AXIS would load is opened with
``program_open`` and run.  While a program runs, HAL's sampler records the commanded
axis positions (signal ``record`` enables it); afterwards ``halsampler`` drains it.

Environment: JERKPOST_DISPLAY_PROGRAMS (files to open, in order, separated by
os.pathsep), JERKPOST_DISPLAY_RESULT (JSON written at the end), JERKPOST_DISPLAY_WORK
(a folder for the filtered files and the recordings).
"""

import ast
import json
import os
import re
import select
import subprocess
import sys
import time

import linuxcnc

AXIS = "/usr/bin/axis"
TIMEOUT = 120.0


class _Progress:
    """Stands in for AXIS's Tk progress bar; keeps what the filter reported."""

    seen = []

    def __init__(self, phases, total):
        pass

    def update(self, count, force=0):
        _Progress.seen.append(int(count))

    def set_text(self, text):
        pass

    def nextphase(self, total):
        pass

    def done(self):
        pass


class _Tk:
    def update(self):
        pass


def axis_filter_functions(inifile):
    """AXIS's ``get_filter`` and ``filter_program``, compiled from /usr/bin/axis."""
    with open(AXIS, encoding="utf-8") as f:
        tree = ast.parse(f.read(), AXIS)
    keep = [n for n in tree.body
            if isinstance(n, ast.FunctionDef) and n.name in ("get_filter", "filter_program")
            or isinstance(n, ast.Assign) and any(getattr(t, "id", None) == "progress_re" for t in n.targets)]
    names = sorted(getattr(n, "name", "progress_re") for n in keep)
    if names != ["filter_program", "get_filter", "progress_re"]:
        raise SystemExit(f"{AXIS}: expected get_filter, filter_program, progress_re; found {names}")
    space = {"os": os, "re": re, "select": select, "sys": sys, "Progress": _Progress, "t": _Tk(), "_": str,
             "inifile": inifile}
    exec(compile(ast.Module(body=keep, type_ignores=[]), AXIS, "exec"), space)
    return space["get_filter"], space["filter_program"]


def wait(predicate, what, timeout=TIMEOUT, stat=None):
    end = time.time() + timeout
    while time.time() < end:
        stat.poll()
        if predicate(stat):
            return
        time.sleep(0.02)
    raise SystemExit(f"timed out waiting for {what}")


def halcmd(*args):
    return subprocess.run(["halcmd", *args], check=True, capture_output=True, text=True).stdout.strip()


def run_program(cmd, stat, path, record):
    """program_open + AUTO_RUN, with the sampler on while it runs; the recording."""
    cmd.mode(linuxcnc.MODE_AUTO)
    cmd.wait_complete()
    cmd.program_open(path)
    cmd.wait_complete()
    stat.poll()
    loaded = stat.file
    halcmd("sets", "record", "1")
    cmd.auto(linuxcnc.AUTO_RUN, 0)
    wait(lambda s: s.interp_state != linuxcnc.INTERP_IDLE, "the program to start", 10, stat)
    wait(lambda s: s.interp_state == linuxcnc.INTERP_IDLE and s.queue == 0, "the program to end", TIMEOUT, stat)
    halcmd("sets", "record", "0")
    n = int(halcmd("getp", "sampler.0.curr-depth"))
    subprocess.run(["halsampler", "-t", "-n", str(n), record], check=True, timeout=60)
    return loaded


def main():
    ini_path = sys.argv[sys.argv.index("-ini") + 1]
    programs = os.environ["JERKPOST_DISPLAY_PROGRAMS"].split(os.pathsep)
    work = os.environ["JERKPOST_DISPLAY_WORK"]
    result = {"opened": []}
    try:
        get_filter, filter_program = axis_filter_functions(linuxcnc.ini(ini_path))
        stat, cmd = linuxcnc.stat(), linuxcnc.command()
        wait(lambda s: True, "task", 30, stat)
        cmd.state(linuxcnc.STATE_ESTOP_RESET)
        cmd.state(linuxcnc.STATE_ON)
        wait(lambda s: s.task_state == linuxcnc.STATE_ON, "machine on", 30, stat)
        for k, program in enumerate(programs):
            entry = {"program": program, "filter": get_filter(program)}
            _Progress.seen = []
            filtered = os.path.join(work, f"filtered_{k}_{os.path.basename(program)}")
            code, stderr = filter_program(entry["filter"], program, filtered)
            entry.update(exit=code, stderr=stderr, progress=list(_Progress.seen), filtered=filtered)
            if code == 0:  # what AXIS does: open the filter's output, not the file
                record = os.path.join(work, f"recorded_{k}.txt")
                entry["loaded"] = run_program(cmd, stat, filtered, record)
                entry["record"] = record
            stat.poll()
            entry["task_file"] = stat.file
            result["opened"].append(entry)
    except BaseException as e:  # noqa: BLE001 - reported to the test through the result
        result["error"] = f"{type(e).__name__}: {e}"
    with open(os.environ["JERKPOST_DISPLAY_RESULT"], "w") as f:
        json.dump(result, f, indent=1)


if __name__ == "__main__":
    main()
