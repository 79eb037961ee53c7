"""The one harness of the tests that start LinuxCNC's realtime: ``halrun`` sessions
(streamer -> sampler) and a headless LinuxCNC (task, motion, a Python display).

* :func:`need` skips a test when the tools are missing, unless
  ``JERKPOST_REQUIRE_LINUXCNC=1`` (CI sets it in ``.ci/run``): then it fails.
* :func:`session` serialises the sessions (LinuxCNC uses fixed shared-memory keys: one
  realtime instance per machine) with a lock file, and gives the environment uspace
  needs: as root, ``RTAPI_UID`` names an unprivileged uid, and ``RTAPI_FIFO_PATH`` (the
  master's socket) lies in a folder that uid can write.
* :func:`play_and_record` plays a hal stream with ``halstreamer`` into
  ``streamer cfg=fff`` and records the three pins, and the streamer's underrun
  counter, with ``sampler`` in the same thread.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

TOOLS = ("halrun", "halcmd", "halstreamer", "halsampler")
#: CI sets this: a test that cannot start halrun / LinuxCNC fails instead of skipping
REQUIRE = os.environ.get("JERKPOST_REQUIRE_LINUXCNC", "") == "1"
#: where the Debian package linuxcnc-uspace puts its sample configurations
SAMPLE_CONFIGS = Path(os.environ.get("JERKPOST_LINUXCNC_CONFIGS", "/usr/share/doc/linuxcnc/examples/sample-configs"))
#: one realtime session at a time on this machine
LOCK = Path(tempfile.gettempdir()) / "jerkpost-linuxcnc.lock"
#: uid that rtapi_app runs as when started by root
NOBODY = "65534"


def need(*tools: str, paths=()) -> None:
    """Skip (or, with JERKPOST_REQUIRE_LINUXCNC=1, fail) unless every program in
    ``tools`` is on the PATH and every path in ``paths`` exists."""
    missing = [t for t in tools if shutil.which(t) is None] + [str(p) for p in paths if not Path(p).exists()]
    if not missing:
        return
    message = f"LinuxCNC (Debian package linuxcnc-uspace) is not installed: missing {', '.join(missing)}"
    if REQUIRE:
        pytest.fail(message + " (JERKPOST_REQUIRE_LINUXCNC=1)")
    pytest.skip(message)


def need_python_module() -> None:
    """The ``linuxcnc`` Python module (LinuxCNC's own INI reader and NML client)."""
    try:
        import linuxcnc  # noqa: F401
    except ImportError:
        if REQUIRE:
            pytest.fail("the linuxcnc Python module is not importable (JERKPOST_REQUIRE_LINUXCNC=1)")
        pytest.skip("the linuxcnc Python module is not installed (linuxcnc-uspace)")


@contextmanager
def session():
    """Hold the machine-wide lock and yield the environment for halrun / linuxcnc."""
    LOCK.touch(exist_ok=True)
    with open(LOCK, "r+") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        sock = tempfile.mkdtemp(prefix="jerkpost-rtapi-")
        os.chmod(sock, 0o777)
        env = dict(os.environ)
        env["RTAPI_FIFO_PATH"] = os.path.join(sock, "rtapi_fifo")
        if os.geteuid() == 0:
            env["RTAPI_UID"] = NOBODY
        env.pop("DISPLAY", None)
        try:
            yield env
        finally:
            shutil.rmtree(sock, ignore_errors=True)
            fcntl.flock(lock, fcntl.LOCK_UN)


def run(cmd, env, cwd, timeout: float) -> subprocess.CompletedProcess:
    """Run a realtime session; on timeout stop the realtime environment and fail."""
    try:
        return subprocess.run(cmd, env=env, cwd=cwd, stdin=subprocess.DEVNULL, capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        subprocess.run(["halrun", "-U"], env=env, capture_output=True, timeout=60)
        pytest.fail(f"{cmd[0]} did not finish in {timeout} s:\n{e.stdout}\n{e.stderr}")


# ----------------------------------------------------------------------------------
# halrun: streamer -> sampler
# ----------------------------------------------------------------------------------
#: seconds halstreamer gets to fill the streamer's FIFO before the stream starts
FILL_TIMEOUT = 30
_WAIT_FILL = """#!/bin/sh
# wait until streamer.0 holds at least $1 samples (at most $2 s)
end=$(( $(date +%s) + $2 ))
while [ "$(halcmd getp streamer.0.curr-depth)" -lt "$1" ]; do
  if [ "$(date +%s)" -ge "$end" ]; then echo "halstreamer did not fill the FIFO" >&2; exit 1; fi
  sleep 0.02
done
"""


@dataclass(frozen=True)
class Recording:
    """What sampler recorded: ``numbers`` (n,) sample numbers, ``tokens`` (n, 3) the
    X Y Z text halsampler printed, ``underruns`` (n,) the streamer's underrun counter
    at each sample, ``lines`` the raw output lines."""

    numbers: np.ndarray
    tokens: list
    underruns: np.ndarray
    lines: list

    @property
    def positions(self) -> np.ndarray:
        return np.array([[float(x) for x in row] for row in self.tokens])


def stream_lines(path) -> list[list[str]]:
    """The data lines of a hal stream (halstreamer skips '#' lines), split in words."""
    with open(path, encoding="ascii") as f:
        return [ln.split() for ln in f if ln.strip() and not ln.lstrip().startswith("#")]


def play_and_record(stream: Path, period_ns: int, workdir: Path, depth: int = 2000,
                    timeout: float = 120.0) -> Recording:
    """Play ``stream`` with halstreamer at ``period_ns`` and record it (module docstring).

    The streamer's FIFO (``depth`` samples, fewer than the stream holds for a long one,
    so that halstreamer keeps feeding it while it plays) is filled to 3/4 while the
    streamer and the sampler are disabled; one signal then enables both in the same
    period, so recorded sample k is stream line k."""
    n = len(stream_lines(stream))
    depth = max(16, min(depth, n + 16))
    (workdir / "wait_fill.sh").write_text(_WAIT_FILL)
    rec = workdir / "recorded.txt"
    hal = f"""
loadrt threads name1=servo period1={int(period_ns)}
loadrt streamer depth={depth} cfg=fff
loadrt sampler depth={n + 1024} cfg=fffs
addf streamer.0 servo
addf sampler.0 servo
net x streamer.0.pin.0 => sampler.0.pin.0
net y streamer.0.pin.1 => sampler.0.pin.1
net z streamer.0.pin.2 => sampler.0.pin.2
net underruns streamer.0.underruns => sampler.0.pin.3
net go streamer.0.enable sampler.0.enable
sets go 0
start
loadusr halstreamer {stream}
loadusr -w sh {workdir / 'wait_fill.sh'} {min(n, depth * 3 // 4)} {FILL_TIMEOUT}
sets underruns 0
sets go 1
loadusr -w halsampler -t -n {n} {rec}
"""
    (workdir / "play.hal").write_text(hal)
    with session() as env:
        proc = run(["halrun", "-f", str(workdir / "play.hal")], env, workdir, timeout)
    if proc.returncode != 0 or not rec.exists():
        pytest.fail(f"halrun failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    lines = rec.read_text().splitlines()
    rows = [ln.split() for ln in lines]
    bad = [ln for ln, r in zip(lines, rows) if len(r) != 5]
    assert not bad, f"halsampler lines that are not 'N x y z underruns' (an 'overrun' is a lost sample): {bad[:3]}"
    return Recording(
        numbers=np.array([int(r[0]) for r in rows]),
        tokens=[r[1:4] for r in rows],
        underruns=np.array([int(r[4]) for r in rows]),
        lines=lines,
    )


def printed_like_halsampler(words) -> list[str]:
    """Stream values as halsampler prints a float pin (C's ``%f``)."""
    return ["%f" % float(w) for w in words]


def write_verify_csv(recording: Recording, period: float, path: Path) -> Path:
    """The recording as a stream ``jerkpost verify`` reads: t = sample number x period
    (the realtime thread computes every sample for the nominal period), the positions
    as halsampler printed them."""
    with open(path, "w") as f:
        f.write("t,x,y,z\n")
        for k, row in zip(recording.numbers, recording.tokens):
            f.write(f"{k * period:.12g},{row[0]},{row[1]},{row[2]}\n")
    return path


def jerkpost_command() -> list[str]:
    """The installed ``jerkpost`` console script of this interpreter (or ``python -m``)."""
    script = Path(sys.executable).with_name("jerkpost")
    if script.exists():
        return [str(script)]
    found = shutil.which("jerkpost")
    return [found] if found else [sys.executable, "-m", "jerkpost.postproc.cli"]
