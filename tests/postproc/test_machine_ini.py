"""LinuxCNC machine INI files as profiles: the file format, limits and units, the
fallback to joints, errors, and the servo period as the default period."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

from jerkpost.postproc.api import retime
from jerkpost.postproc.errors import InputError
from jerkpost.postproc.ini_file import read_ini
from jerkpost.postproc.machine_profile import load_profile, merge_limits
from tests.helpers.repo import FIXTURES

MILL = """# a test mill
[EMC]
VERSION = 1.1
MACHINE = Test mill

[EMCMOT]
SERVO_PERIOD = 500000

[RS274NGC]
PARAMETER_FILE = mill.var
SUBROUTINE_PATH = subs:~/macros:/opt/ngc

[TRAJ]
COORDINATES = X Y Z
LINEAR_UNITS = mm
MAX_LINEAR_VELOCITY = 80
MAX_LINEAR_ACCELERATION = 1500
MAX_LINEAR_JERK = 30000

[KINS]
KINEMATICS = trivkins coordinates=XYZ
JOINTS = 3

[AXIS_X]
MAX_VELOCITY = 100
MAX_ACCELERATION = 1000
MAX_JERK = 20000

[AXIS_Y]
MAX_VELOCITY = 90
MAX_ACCELERATION = 900
MAX_JERK = 18000

[AXIS_Z]
MAX_VELOCITY = 50
MAX_ACCELERATION = 500
MAX_JERK = 10000
"""


def _write(folder, text, name="machine.ini"):
    p = Path(folder) / name
    p.write_text(text)
    return p


def _line_of(text, needle):
    return next(k for k, ln in enumerate(text.splitlines(), start=1) if needle in ln)


def test_ini_profile_reads_limits_caps_period_and_interpreter_files(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", "/home/machinist")
    prof = load_profile(_write(tmp_path, MILL))
    lim = merge_limits(prof)
    np.testing.assert_array_equal(lim.velocity, [100, 90, 50])
    np.testing.assert_array_equal(lim.acceleration, [1000, 900, 500])
    np.testing.assert_array_equal(lim.jerk, [20000, 18000, 10000])
    assert (prof.path_caps.velocity, prof.path_caps.acceleration, prof.path_caps.jerk) == (80, 1500, 30000)
    assert prof.servo_period == pytest.approx(500e-6)
    assert prof.name == "Test mill" and prof.units == "mm" and prof.mm_per_unit == 1.0
    assert prof.parameter_file == str((tmp_path / "mill.var").resolve())
    assert prof.subroutine_path == (str((tmp_path / "subs").resolve()), "/home/machinist/macros", "/opt/ngc")


@pytest.mark.parametrize("units, scale, name", [
    ("inch", 25.4, "inch"), ("in", 25.4, "inch"), ("imperial", 25.4, "inch"), ("metric", 1.0, "mm"),
    ("1.0", 1.0, "mm"), ("0.03937007874", 25.4, "inch"),
])
def test_linear_units_are_converted_once_at_the_border(tmp_path, units, scale, name):
    prof = load_profile(_write(tmp_path, MILL.replace("LINEAR_UNITS = mm", f"LINEAR_UNITS = {units}")))
    lim = merge_limits(prof)
    np.testing.assert_allclose(lim.jerk, np.array([20000, 18000, 10000]) * scale, rtol=1e-12)
    np.testing.assert_allclose(lim.velocity, np.array([100, 90, 50]) * scale, rtol=1e-12)
    assert prof.path_caps.velocity == pytest.approx(80 * scale, rel=1e-12)
    assert (prof.units, prof.mm_per_unit) == (name, scale)


def test_axis_values_fall_back_to_the_joints_of_a_trivkins_machine(tmp_path):
    text = """[TRAJ]
LINEAR_UNITS = mm
[KINS]
KINEMATICS = trivkins coordinates=XYYZ kinstype=BOTH
[AXIS_X]
MAX_VELOCITY = 100
[JOINT_0]
MAX_VELOCITY = 999
MAX_ACCELERATION = 800
MAX_JERK = 8000
[JOINT_1]
MAX_JERK = 7000
MAX_ACCELERATION = 600
[JOINT_2]
MAX_JERK = 6000
MAX_ACCELERATION = 700
[JOINT_3]
MAX_JERK = 5000
"""
    lim = merge_limits(load_profile(_write(tmp_path, text)))
    np.testing.assert_array_equal(lim.velocity, [100, np.inf, np.inf])  # the axis value wins
    np.testing.assert_array_equal(lim.acceleration, [800, 600, np.inf])  # a gantry: the smaller joint
    np.testing.assert_array_equal(lim.jerk, [8000, 6000, 5000])
    # trivkins without coordinates=: joints in XYZABCUVW order
    lim = merge_limits(load_profile(_write(tmp_path, text.replace(" coordinates=XYYZ kinstype=BOTH", ""))))
    np.testing.assert_array_equal(lim.jerk, [8000, 7000, 6000])
    # other kinematics: joints are not axes, no fallback
    lim = merge_limits(load_profile(_write(tmp_path, text.replace("trivkins coordinates=XYYZ", "corexykins"))))
    np.testing.assert_array_equal(lim.jerk, [np.inf] * 3)


def test_zero_jerk_means_no_jerk_limit_as_in_linuxcnc(tmp_path):
    text = MILL.replace("MAX_JERK = 18000", "MAX_JERK = 0").replace("MAX_LINEAR_JERK = 30000", "MAX_LINEAR_JERK = 0")
    prof = load_profile(_write(tmp_path, text))
    assert prof.value("jerk", 1) is None and prof.path_caps.jerk is None
    prof = load_profile(_write(tmp_path, text + "[JOINT_1]\nMAX_JERK = 4000\n"))
    assert prof.value("jerk", 1) == 4000


def test_a_moving_axis_without_jerk_is_the_same_error_as_with_a_toml_profile(tmp_path):
    prog = "G21 G90\nG0 X0 Y0 Z0\nG1 X5 Z-1 F600\nM2\n"
    ini = load_profile(_write(tmp_path, re.sub(r"\[AXIS_Z\]\n(.*\n){3}", "[AXIS_Z]\nMAX_VELOCITY = 50\n", MILL)))
    toml = load_profile(_write(tmp_path, 'name = "m"\n[units]\nlength = "mm"\n[axis.x]\njerk = 20000\n'
                                         "[axis.y]\njerk = 18000\n", "m.toml"))
    messages = []
    for prof in (ini, toml):
        with pytest.raises(InputError) as e:
            retime(prog, merge_limits(prof), name="part.ngc")
        messages.append(str(e.value))
    assert messages[0] == messages[1]
    assert messages[0].startswith("part.ngc:3: this move drives axis Z but no jerk limit is given")


# ----------------------------------------------------------------------------------
# bad values: the same messages as a bad TOML profile, with file and line
# ----------------------------------------------------------------------------------
TOML = 'name = "m"\n[units]\nlength = "mm"\n[axis.y]\njerk = 18000\n'


_BAD = [("-5", "-5"), ("0", "0"), ("fast", '"fast"'), ("nan", "nan"), ("inf", "inf"), ("12 mm", '"12 mm"')]
_QUANTITIES = [("jerk", "MAX_JERK", "MAX_JERK = 18000"), ("acceleration", "MAX_ACCELERATION", "MAX_ACCELERATION = 900")]


@pytest.mark.parametrize("ini_value, toml_value, quantity, key, ini_old", [
    # a zero MAX_JERK is LinuxCNC's "no jerk limit" (test_zero_jerk_means_no_jerk_limit)
    b + q for q in _QUANTITIES for b in _BAD if not (q[0] == "jerk" and b[0] == "0")
])
def test_bad_values_are_the_toml_profile_errors_with_file_and_line(tmp_path, ini_value, toml_value, quantity,
                                                                   key, ini_old):
    text = MILL.replace(ini_old, f"{key} = {ini_value}")
    ini = _write(tmp_path, text)
    toml_text = TOML.replace("jerk = 18000", f"{quantity} = {toml_value}")
    toml = _write(tmp_path, toml_text, "m.toml")
    with pytest.raises(InputError) as ie:
        load_profile(ini)
    with pytest.raises(InputError) as te:
        load_profile(toml)
    line, tline = _line_of(text, f"{key} = {ini_value}"), _line_of(toml_text, f"{quantity} = {toml_value}")
    ini_msg = str(ie.value).replace(f"[AXIS_Y] {key}", "KEY").replace(f"'{ini_value}'", "V")
    toml_msg = str(te.value).replace(f"axis.y.{quantity}", "KEY").replace(f"'{toml_value.strip(chr(34))}'", "V")
    # the same message, each at its own file and line
    assert ini_msg == toml_msg.replace(f"{toml}:{tline}: ", f"{ini}:{line}: "), (ini_msg, toml_msg)


@pytest.mark.parametrize("edit, message", [
    (("LINEAR_UNITS = mm\n", ""), r"machine\.ini: \[TRAJ\] LINEAR_UNITS is missing"),
    (("LINEAR_UNITS = mm", "LINEAR_UNITS = furlong"), r"machine\.ini:\d+: LINEAR_UNITS = 'furlong' is not a number"),
    (("LINEAR_UNITS = mm", "LINEAR_UNITS = -1"), r"machine\.ini:\d+: LINEAR_UNITS = '-1' must be mm, inch"),
    (("SERVO_PERIOD = 500000", "SERVO_PERIOD = 0"), r"machine\.ini:\d+: \[EMCMOT\] SERVO_PERIOD = 0 ns must be > 0"),
    (("MAX_LINEAR_VELOCITY = 80", "MAX_LINEAR_VELOCITY = -80"),
     r"machine\.ini:\d+: \[TRAJ\] MAX_LINEAR_VELOCITY = -80 mm/s must be > 0"),
    (("[TRAJ]", "[TRAJECTORY]"), r"machine\.ini: no \[TRAJ\] section"),
    (("[AXIS_X]", "[AXIS_0]"), r"machine\.ini:\d+: \[AXIS_0\]: an INI file of LinuxCNC before 2\.8"),
    (("[AXIS_X]", "[AXIS_X"), r"machine\.ini:\d+: section header '\[AXIS_X' has no closing"),
])
def test_bad_ini_files_are_clear_errors(tmp_path, edit, message):
    with pytest.raises(InputError, match=message):
        load_profile(_write(tmp_path, MILL.replace(*edit)))


def test_missing_ini_file(tmp_path):
    with pytest.raises(InputError, match=r"nope\.ini: machine profile not found"):
        load_profile(tmp_path / "nope.ini")


# ----------------------------------------------------------------------------------
# the file format, read as LinuxCNC reads it
# ----------------------------------------------------------------------------------
def test_ini_format_rules(tmp_path):
    (tmp_path / "axes.inc").write_text("[AXIS_Z]\nMAX_VELOCITY = 7\n")
    text = ("; comment\nKEY_BEFORE_SECTIONS = 1\n[TRAJ]\n  # indented comment\nLINEAR_UNITS = mm\r\n"
            "MAX_LINEAR_VELOCITY = 5 # mm/s, LinuxCNC reads the leading number\n"
            "MAX_LINEAR_VELOCITY = 6\n"   # a repeated key: the first one counts
            "MAX_LINEAR_ACCELERATION\n"   # no '=': not set
            "MAX_LINEAR_JERK =   \n"      # empty: not set
            "[AXIS_X]\nMAX_VELOCITY = 1\\\n2\n"  # continued line: "12"
            "[TRAJ]\nMAX_LINEAR_ACCELERATION = 99\n"  # a repeated section is not read
            "#INCLUDE axes.inc\n#INCLUDE missing.inc\n#INCLUDE\n")
    ini = read_ini(_write(tmp_path, text))
    assert ini.get("TRAJ", "MAX_LINEAR_VELOCITY").text == "5 # mm/s, LinuxCNC reads the leading number"
    assert ini.get("TRAJ", "MAX_LINEAR_VELOCITY").line == 6
    assert ini.get("TRAJ", "LINEAR_UNITS").text == "mm"
    assert ini.get("TRAJ", "MAX_LINEAR_ACCELERATION") is None and ini.get("TRAJ", "MAX_LINEAR_JERK") is None
    assert ini.get("AXIS_X", "MAX_VELOCITY").text == "12"
    assert ini.get("AXIS_Z", "MAX_VELOCITY").file == str((tmp_path / "axes.inc").resolve())
    assert len(ini.warnings) == 2 and "missing.inc" in ini.warnings[0] and "without a file name" in ini.warnings[1]
    prof = load_profile(tmp_path / "machine.ini")
    assert prof.path_caps.velocity == 5 and prof.path_caps.acceleration is None
    assert prof.value("velocity", 0) == 12 and prof.value("velocity", 2) == 7
    assert prof.warnings == ini.warnings


def test_path_speed_cap_holds_for_feeds_and_rapids(tmp_path):
    prof = load_profile(_write(tmp_path, MILL.replace("MAX_LINEAR_VELOCITY = 80", "MAX_LINEAR_VELOCITY = 4")))
    job = retime("G21 G90\nG0 X0 Y0 Z0\nG0 X30\nG1 X0 Y10 F1200\nM2\n", merge_limits(prof),
                 path_speed=prof.path_caps.velocity)
    t = np.arange(0.0, job.duration, 0.002)
    speed = np.linalg.norm(job.timeline.sample(t, derivatives=1).velocity, axis=1)
    assert speed.max() <= 4 * (1 + 1e-3) and speed.max() > 3.9
    free = retime("G21 G90\nG0 X0 Y0 Z0\nG0 X30\nG1 X0 Y10 F1200\nM2\n", merge_limits(prof))
    assert free.duration < job.duration / 2  # the cap is what binds


def test_servo_period_is_the_default_period_of_the_command_line(tmp_path):
    from click.testing import CliRunner

    from jerkpost.postproc.cli import main

    ini = _write(tmp_path, MILL)
    prog = _write(tmp_path, "G21 G90\nG0 X0 Y0 Z0\nG1 X2 F600\nM2\n", "p.ngc")
    for extra, period in (([], 500e-6), (["--period", "0.002"], 0.002)):
        out = tmp_path / "s.csv"
        r = CliRunner().invoke(main, [str(prog), "-o", str(out), "--machine", str(ini), "-q", *extra])
        assert r.exit_code == 0, r.output
        t = np.loadtxt(out, delimiter=",", skiprows=1, usecols=0)
        assert np.diff(t) == pytest.approx(np.full(t.size - 1, period), rel=1e-9)


# ----------------------------------------------------------------------------------
# the sample configurations LinuxCNC ships, checked against LinuxCNC's own INI reader
# ----------------------------------------------------------------------------------
_ORACLE = r'''
import json, os, sys, tempfile, linuxcnc
out = {}
for path in sys.argv[1:]:
    src = path
    text = open(path, errors="replace").read()
    if "#INCLUDE" in text:  # what the launcher does before anything reads the file
        lines = []
        for ln in text.splitlines():
            w = ln.split(None, 1)
            if w and w[0] == "#INCLUDE" and len(w) == 2:
                f = os.path.join(os.path.dirname(path), os.path.expanduser(w[1].strip()))
                if os.path.isfile(f):
                    lines.append(open(f, errors="replace").read())
                continue
            lines.append(ln)
        fd, src = tempfile.mkstemp(suffix=".ini")
        os.write(fd, "\n".join(lines).encode()); os.close(fd)
    ini = linuxcnc.ini(src)
    keys = {}
    for sec in ["TRAJ", "KINS", "EMCMOT"] + ["AXIS_" + a for a in "XYZ"] + ["JOINT_%d" % j for j in range(9)]:
        for key in ("LINEAR_UNITS", "COORDINATES", "KINEMATICS", "SERVO_PERIOD", "MAX_VELOCITY",
                    "MAX_ACCELERATION", "MAX_JERK", "MAX_LINEAR_VELOCITY", "MAX_LINEAR_ACCELERATION",
                    "MAX_LINEAR_JERK"):
            v = ini.find(sec, key)
            if v is not None:
                keys[sec + " " + key] = v
    out[path] = keys
    if src != path:
        os.unlink(src)
print(json.dumps(out))
'''


def _leading_number(text):
    m = re.match(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?", text.strip())
    return float(m.group(0)) if m else None


def _expected(keys):
    """The limits in mm of one configuration, from the strings LinuxCNC read."""
    units = keys["TRAJ LINEAR_UNITS"].split()[0].lower()
    scale = {"mm": 1.0, "metric": 1.0, "in": 25.4, "inch": 25.4, "imperial": 25.4}.get(units)
    if scale is None:
        scale = 1.0 / _leading_number(units)
        scale = 25.4 if abs(scale / 25.4 - 1) < 1e-4 else 1.0 if abs(scale - 1) < 1e-4 else scale
    kins = keys.get("KINS KINEMATICS", "trivkins").split()
    letters = "XYZABCUVW"
    for w in kins[1:]:
        if w.lower().startswith("coordinates="):
            letters = w.split("=", 1)[1].upper()
    joints = {a: [j for j, c in enumerate(letters) if c == a] for a in "XYZ"} if kins[0] == "trivkins" else {}
    out = {}
    for q, key in (("velocity", "MAX_VELOCITY"), ("acceleration", "MAX_ACCELERATION"), ("jerk", "MAX_JERK")):
        vals = []
        for a in "XYZ":
            v = keys.get(f"AXIS_{a} {key}")
            v = _leading_number(v) if v is not None else None
            if v in (None, 0.0) and q == "jerk" or v is None:
                js = [_leading_number(keys[f"JOINT_{j} {key}"]) for j in joints.get(a, []) if f"JOINT_{j} {key}" in keys]
                js = [x for x in js if not (q == "jerk" and x == 0)]
                v = min(js) if js else None
            vals.append(None if v is None else v * scale)
        out[q] = vals
    return scale, out


@pytest.mark.slow  # up to 1.2 s (measured 2026-12-21, full suite on 2 cores)
def test_every_sample_configuration_with_three_linear_axes_parses_as_linuxcnc_reads_it():
    import json
    import subprocess

    from tests.helpers.realtime import SAMPLE_CONFIGS, linuxcnc_python, need

    need(paths=[SAMPLE_CONFIGS])
    files = sorted(str(p) for p in SAMPLE_CONFIGS.rglob("*.ini"))
    proc = subprocess.run([linuxcnc_python(), "-c", _ORACLE, *files], capture_output=True, text=True, timeout=300,
                          cwd=os.path.dirname(files[0]))
    assert proc.returncode == 0, proc.stderr
    oracle = json.loads(proc.stdout)
    parsed = 0
    for path in files:
        keys = oracle[path]
        coords = keys.get("TRAJ COORDINATES", "").replace(" ", "").upper()
        if not all(a in coords for a in "XYZ"):
            continue
        text = Path(path).read_text(errors="replace")
        if re.search(r"^\s*\[AXIS_\d\]", text, re.M):  # LinuxCNC before 2.8: LinuxCNC 2.9 runs update_ini first
            with pytest.raises(InputError, match=r"before 2\.8"):
                load_profile(path)
            continue
        prof = load_profile(path)
        scale, want = _expected(keys)
        assert prof.mm_per_unit == pytest.approx(scale, rel=1e-12), path
        for q, vals in want.items():
            got = [prof.value(q, k) for k in range(3)]
            # absent on the same axes (pytest.approx takes no None since pytest 9.2), equal where given
            assert [g is None for g in got] == [v is None for v in vals], (path, q, got, vals)
            assert [g for g in got if g is not None] == pytest.approx([v for v in vals if v is not None],
                                                                      rel=1e-12), (path, q, got, vals)
        for q, key in (("velocity", "MAX_LINEAR_VELOCITY"), ("acceleration", "MAX_LINEAR_ACCELERATION")):
            v = keys.get(f"TRAJ {key}")
            assert getattr(prof.path_caps, q) == (None if v is None else pytest.approx(_leading_number(v) * scale)), path
        period = keys.get("EMCMOT SERVO_PERIOD")
        assert prof.servo_period == (None if period is None else pytest.approx(_leading_number(period) * 1e-9)), path
        parsed += 1
    assert parsed >= 200, f"only {parsed} sample configurations with X, Y and Z found in {SAMPLE_CONFIGS}"


def test_ini_rs274ngc_files_reach_the_reader(tmp_path):
    """[RS274NGC] SUBROUTINE_PATH and PARAMETER_FILE of the machine's INI are what the
    reader uses (LinuxCNC runs its interpreter with them): a subroutine found only in the
    INI's folder, and a G28 position only in its parameter file, in the machine's units."""
    from click.testing import CliRunner

    from jerkpost.postproc.cli import main

    subs = tmp_path / "subs"
    subs.mkdir()
    (subs / "square.ngc").write_text("o<square> sub\nG1 X[#1] F600\nG1 Y[#1]\no<square> endsub\nM2\n")
    (tmp_path / "m.var").write_text("5161\t0.5\n5162\t0.25\n5163\t0.0\n")  # inch
    ini = tmp_path / "m.ini"
    ini.write_text(FIXTURES.joinpath("linuxcnc", "mill_mm.ini").read_text()
                   .replace("LINEAR_UNITS = mm", "LINEAR_UNITS = inch")
                   + "\n[RS274NGC]\nSUBROUTINE_PATH = subs\nPARAMETER_FILE = m.var\n")
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90 G17\nG0 X0 Y0 Z0\no<square> call [10]\nG28\nM2\n")
    out = tmp_path / "o.csv"
    r = CliRunner().invoke(main, [str(prog), "-o", str(out), "--machine", str(ini), "-q"])
    assert r.exit_code == 0, r.output
    rows = np.loadtxt(out, delimiter=",", skiprows=1)
    # the subroutine's square corner (10, 10), then G28 to the stored (0.5, 0.25) inch
    assert np.min(np.hypot(rows[:, 1] - 10.0, rows[:, 2] - 10.0)) < 0.02
    np.testing.assert_allclose(rows[-1, 1:4], [12.7, 6.35, 0.0], atol=1e-9)
    # without the INI's folder the subroutine is not found: the same clear error as ever
    ini.write_text(ini.read_text().replace("SUBROUTINE_PATH = subs", "SUBROUTINE_PATH = elsewhere"))
    r = CliRunner().invoke(main, [str(prog), "-o", str(out), "--machine", str(ini), "-q"])
    assert r.exit_code == 2 and "p.ngc:3" in r.output and "square" in r.output


def _vector_peaks(job, dt=0.0005):
    t = np.arange(0.0, job.duration, dt)
    s = job.timeline.sample(t, derivatives=3)
    return np.linalg.norm(s.acceleration, axis=1).max(), np.linalg.norm(s.jerk, axis=1).max()


@pytest.mark.parametrize("program", [
    "G21 G90\nG0 X0 Y0 Z0\nG1 X20 Y20 F6000\nM2\n",                  # a diagonal: the cap is met exactly
    "G21 G90\nG0 X0 Y0 Z0\nG2 X10 Y0 I5 J0 F6000\nG1 Z-2 F600\nM2\n",  # an arc, then a plunge on one axis
])
def test_path_acceleration_and_jerk_caps_hold_the_vectors(tmp_path, program):
    """[TRAJ] MAX_LINEAR_ACCELERATION / MAX_LINEAR_JERK bound |a| and |j| of the path, through
    the command line's INI (the caps are below what the per-axis limits would give)."""
    from click.testing import CliRunner

    from jerkpost.postproc.cli import main

    text = MILL.replace("MAX_LINEAR_ACCELERATION = 1500", "MAX_LINEAR_ACCELERATION = 300").replace(
        "MAX_LINEAR_JERK = 30000", "MAX_LINEAR_JERK = 3000")
    prof = load_profile(_write(tmp_path, text))
    caps = prof.path_caps
    job = retime(program, merge_limits(prof), path_speed=caps.velocity, path_acceleration=caps.acceleration,
                 path_jerk=caps.jerk)
    acc, jerk = _vector_peaks(job)
    assert acc <= 300 * (1 + 1e-3) and jerk <= 3000 * (1 + 1e-3)
    free = retime(program, merge_limits(prof), path_speed=caps.velocity)
    assert max(_vector_peaks(free)[1] / 3000, _vector_peaks(free)[0] / 300) > 1.5  # without them they break
    assert free.duration < job.duration
    if "G2" not in program:
        assert jerk > 3000 * 0.99  # exact on a diagonal, not merely safe
    prog = _write(tmp_path, program, "p.ngc")
    out = tmp_path / "p.csv"
    r = CliRunner().invoke(main, [str(prog), "-o", str(out), "--machine", str(_write(tmp_path, text)), "-q"])
    assert r.exit_code == 0, r.output
    t = np.loadtxt(out, delimiter=",", skiprows=1, usecols=0)
    assert t[-1] == pytest.approx(job.duration, abs=1e-3)  # the command line takes the caps from the INI
