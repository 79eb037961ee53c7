"""G-code programs generated for the tests (deterministic), and a way to run the
command line in a child process the tests can signal, limit and watch."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

JERK_ONLY = ["--jx", "500", "--jy", "500", "--jz", "500"]


def wavy_passes(passes: int = 10, blocks: int = 70, seed: int = 1) -> str:
    """Wavy 3-D passes of ``blocks`` short G1 moves each (a segment of about 2 knot spans
    per block), joined by G0 retracts and G1 plunges: ``2 * passes`` feed segments.  With
    ``--jobs``, a program of POOL_MIN_PROGRAM blocks or more (passes x blocks above
    about 1,000) is fitted and planned in worker processes too."""
    rng = np.random.default_rng(seed)
    out = ["(wavy passes joined by rapids: many segments)", "G21 G90 G17 G94 G64 P0.01", "G0 Z5"]
    for s in range(passes):
        y0 = 4.0 * s
        out += [f"G0 X0 Y{y0:.3f}", "G1 Z0 F600", "F3000"]
        for x in np.cumsum(rng.uniform(0.3, 0.7, blocks)):
            out.append(f"G1 X{x:.4f} Y{y0 + 1.5 * np.sin(x / 3.0 + s):.4f} Z{-0.5 + 0.5 * np.cos(x / 5.0):.4f}")
        out.append("G0 Z5")
    out.append("M2")
    return "\n".join(out) + "\n"


def long_dwell(seconds: float = 700.0) -> str:
    """A short move then a long dwell: planned in a moment, but its stream has
    1000 x ``seconds`` samples (a CSV of ~15 bytes per row: seconds of writing)."""
    return f"G21 G90\nG0 X0 Y0\nG1 X10 Y5 F6000\nG4 P{seconds:g}\nG1 X0 Y0\nM2\n"


def _default_signals(then=None):
    """A preexec_fn: SIGINT back to its default in the child, then ``then()``.  A test
    run started in the background by a non-interactive shell (``pytest ... &``)
    inherits SIGINT ignored, and Python keeps an ignored SIGINT ignored: the SIGINT
    test then saw its run finish with status 0 (2026-12-21, every such run)."""
    import signal

    def run():
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        if then is not None:
            then()

    return run


def start_cli(args, cwd, preexec_fn=None) -> subprocess.Popen:
    """``jerkpost ARGS`` in a child process (its own session: signals reach only it;
    SIGINT at its default whatever this process inherited), stdout and stderr captured."""
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1", "PYTHONWARNINGS": "ignore"}
    return subprocess.Popen([sys.executable, "-m", "jerkpost.postproc.cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=_default_signals(preexec_fn), start_new_session=True)


def wait_for(condition, timeout: float = 300.0, proc: subprocess.Popen | None = None, step: float = 0.005):
    """Poll ``condition()`` until it returns something true (returned); fail after
    ``timeout`` s or when ``proc`` ends first."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = condition()
        if got:
            return got
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            raise AssertionError(f"the process ended (status {proc.returncode}) before the condition held:\n{err}")
        time.sleep(step)
    raise AssertionError(f"timed out after {timeout} s")


def children(pid: int) -> list[int]:
    """Process ids of the children of ``pid`` (Linux /proc)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            pass
    return out


def open_files(pid: int) -> list[str]:
    """Paths of the files ``pid`` has open (Linux /proc)."""
    out = []
    for fd in Path(f"/proc/{pid}/fd").glob("*"):
        try:
            out.append(os.readlink(fd))
        except OSError:
            pass
    return out


def temp_files(folder: Path) -> list[str]:
    """jerkpost's temporary and backup files in ``folder``."""
    return sorted(p.name for p in Path(folder).iterdir() if p.name.startswith(".") and p.suffix in (".tmp", ".bak"))
