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


def linuxcnc_python() -> str:
    """A Python interpreter that imports LinuxCNC's ``linuxcnc`` module (LinuxCNC's own
    INI reader and NML client): this one, else the system's python3, which the Debian
    package installs the module for.  Skips or fails (as :func:`need`) without one."""
    for cand in (sys.executable, "/usr/bin/python3"):
        if Path(cand).exists() and subprocess.run([cand, "-c", "import linuxcnc; linuxcnc.ini"],
                                                  capture_output=True, cwd=tempfile.gettempdir()).returncode == 0:
            return cand
    message = "no Python interpreter here imports LinuxCNC's linuxcnc module (linuxcnc-uspace)"
    if REQUIRE:
        pytest.fail(message + " (JERKPOST_REQUIRE_LINUXCNC=1)")
    pytest.skip(message)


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
    """Run a realtime session in a process group of its own; on timeout end that group
    (the session's processes, by its id), stop the realtime environment, and fail."""
    import signal

    proc = subprocess.Popen(cmd, env=env, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=30)
        subprocess.run(["halrun", "-U"], env=env, capture_output=True, timeout=60)
        pytest.fail(f"{cmd[0]} did not finish in {timeout} s:\n{out}\n{err}")
    return subprocess.CompletedProcess(cmd, proc.returncode, out, err)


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


# ----------------------------------------------------------------------------------
# a headless LinuxCNC: a trivkins XYZ mill whose joints follow their commands
# ----------------------------------------------------------------------------------
DISPLAY_PROGRAM = Path(__file__).with_name("linuxcnc_display.py")
#: samples the machine's sampler can hold (at 1 kHz: one minute of motion)
RECORD_DEPTH = 60000


@dataclass(frozen=True)
class SimAxis:
    """One axis of the simulated machine, in mm and s (jerk None: no MAX_JERK)."""

    velocity: float
    acceleration: float
    jerk: float | None


def sim_machine_ini(folder: Path, axes: dict, filter_command: str, servo_period_ns: int = 1_000_000,
                    path_velocity: float = 200.0) -> Path:
    """Write a simulated mill's INI file, HAL file and display wrapper into ``folder``;
    the INI path.  ``axes`` maps "X", "Y", "Z" to :class:`SimAxis`; the [FILTER] runs
    ``filter_command`` on .ngc files."""
    folder.mkdir(parents=True, exist_ok=True)
    display = folder / "display.sh"
    display.write_text(f'#!/bin/sh\nexec "{linuxcnc_python()}" "{DISPLAY_PROGRAM}" "$@"\n')
    display.chmod(0o755)
    (folder / "sim.tbl").write_text("T1 P1 D0.0 Z0.0 ;tool\n")
    (folder / "sim.hal").write_text(f"""# a mill whose joints are where they are told to be
loadrt [KINS]KINEMATICS
loadrt [EMCMOT]EMCMOT servo_period_nsec=[EMCMOT]SERVO_PERIOD num_joints=[KINS]JOINTS
addf motion-command-handler servo-thread
addf motion-controller servo-thread
net j0 joint.0.motor-pos-cmd => joint.0.motor-pos-fb
net j1 joint.1.motor-pos-cmd => joint.1.motor-pos-fb
net j2 joint.2.motor-pos-cmd => joint.2.motor-pos-fb
net estop iocontrol.0.user-enable-out => iocontrol.0.emc-enable-in
net tool-prep iocontrol.0.tool-prepare => iocontrol.0.tool-prepared
net tool-change iocontrol.0.tool-change => iocontrol.0.tool-changed
# the commanded axis positions of every servo period, while signal record is set
loadrt sampler depth={RECORD_DEPTH} cfg=fff
addf sampler.0 servo-thread
net px axis.x.pos-cmd => sampler.0.pin.0
net py axis.y.pos-cmd => sampler.0.pin.1
net pz axis.z.pos-cmd => sampler.0.pin.2
net record sampler.0.enable
sets record 0
""")
    sections = []
    for j, (name, ax) in enumerate(sorted(axes.items())):
        jerk = f"MAX_JERK = {ax.jerk:g}\n" if ax.jerk is not None else ""
        limits = f"MIN_LIMIT = -1000\nMAX_LIMIT = 1000\nMAX_VELOCITY = {ax.velocity:g}\nMAX_ACCELERATION = {ax.acceleration:g}\n"
        sections.append(f"[AXIS_{name}]\n{limits}{jerk}")
        sections.append(f"[JOINT_{j}]\nTYPE = LINEAR\nHOME = 0\n{limits}FERROR = 10\nMIN_FERROR = 10\n")
    ini = folder / "machine.ini"
    ini.write_text(f"""[EMC]
VERSION = 1.1
MACHINE = jerkpost test mill
DEBUG = 0

[DISPLAY]
DISPLAY = {display}

[FILTER]
PROGRAM_EXTENSION = .ngc Jerk-limited G-code
ngc = {filter_command}

[TASK]
TASK = milltask
CYCLE_TIME = 0.010

[RS274NGC]
PARAMETER_FILE = sim.var

[EMCMOT]
EMCMOT = motmod
COMM_TIMEOUT = 1.0
SERVO_PERIOD = {servo_period_ns}

[EMCIO]
EMCIO = io
CYCLE_TIME = 0.100
TOOL_TABLE = sim.tbl

[HAL]
HALFILE = sim.hal

[TRAJ]
COORDINATES = X Y Z
LINEAR_UNITS = mm
ANGULAR_UNITS = degree
DEFAULT_LINEAR_VELOCITY = 10
MAX_LINEAR_VELOCITY = {path_velocity:g}
NO_FORCE_HOMING = 1

[KINS]
KINEMATICS = trivkins coordinates=XYZ
JOINTS = {len(axes)}

""" + "\n".join(sections))
    return ini


def run_linuxcnc(ini: Path, programs, workdir: Path, timeout: float = 180.0) -> dict:
    """Start LinuxCNC on ``ini`` headless; its display opens and runs ``programs`` in
    order (linuxcnc_display.py).  Returns the display's result, with ``log``."""
    import json

    result = workdir / "display_result.json"
    with session() as env:
        env.update(JERKPOST_DISPLAY_PROGRAMS=os.pathsep.join(str(p) for p in programs),
                   JERKPOST_DISPLAY_RESULT=str(result), JERKPOST_DISPLAY_WORK=str(workdir),
                   HOME=str(workdir))
        proc = run(["linuxcnc", str(ini)], env, ini.parent, timeout)
    log = f"linuxcnc exit {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    if not result.exists():
        pytest.fail(f"the display program wrote no result:\n{log}")
    out = json.loads(result.read_text())
    out["log"] = log
    if "error" in out:
        pytest.fail(f"the display program failed: {out['error']}\n{log}")
    return out


def read_recording(path) -> np.ndarray:
    """(n, 4) sample number and X Y Z recorded by halsampler -t."""
    rows = [ln.split() for ln in Path(path).read_text().splitlines() if ln.strip()]
    assert all(len(r) == 4 for r in rows), "halsampler printed a line that is not 'N x y z' (an overrun?)"
    return np.array(rows, dtype=float)
