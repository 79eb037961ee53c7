"""A LinuxCNC machine INI file as a machine profile (``--machine machine.ini``).

What is read, in the machine's units ([TRAJ] LINEAR_UNITS), converted here, once, to
mm and s:

* per axis X, Y, Z: ``[AXIS_x] MAX_VELOCITY``, ``MAX_ACCELERATION`` and ``MAX_JERK``
  (LinuxCNC 2.10's names).  Where the axis section leaves a value out and the
  machine's kinematics is ``trivkins``, the value of the axis's joint is used
  (``[JOINT_n]``, n from trivkins' ``coordinates=`` letters, XYZABCUVW in order by
  default); an axis driven by several joints (a gantry) takes the smallest;
* the path caps ``[TRAJ] MAX_LINEAR_VELOCITY``, ``MAX_LINEAR_ACCELERATION`` and
  ``MAX_LINEAR_JERK``;
* ``[EMCMOT] SERVO_PERIOD`` (ns): the default interpolation period of the stream;
* ``[RS274NGC] PARAMETER_FILE`` and ``SUBROUTINE_PATH`` (``:``-separated), as
  absolute paths (relative ones are relative to the INI file's folder, where
  LinuxCNC runs its interpreter), for the reader's offsets and subroutines;
* ``[EMC] MACHINE``: the profile's name.

``LINEAR_UNITS`` is ``mm``/``metric``, ``in``/``inch``/``imperial`` or a number of
machine units per mm (1.0 is mm), as LinuxCNC accepts it; it is required.  A zero
``MAX_JERK`` or ``MAX_LINEAR_JERK`` means "no jerk limit" in LinuxCNC 2.10 (the
trapezoidal planner) and is read as such: an axis the program moves then has no jerk
limit, the same error as a TOML profile without one.  Every other value must be a
positive finite number; a bad one is an error naming file, line and key.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

from jerkpost.planner.path import AXES

from .errors import InputError
from .ini_file import IniFile, IniValue, number, read_ini
from .machine_profile import LENGTH_UNITS, MachineProfile, PathCaps, QUANTITIES, positive_limit
from .units import MM_PER_INCH

#: [TRAJ] LINEAR_UNITS names and their mm per machine unit (LinuxCNC's table)
UNIT_NAMES = {"mm": 1.0, "metric": 1.0, "in": MM_PER_INCH, "inch": MM_PER_INCH, "imperial": MM_PER_INCH}
#: the INI key of each quantity, per axis / joint and on the path ([TRAJ])
AXIS_KEYS = {"velocity": "MAX_VELOCITY", "acceleration": "MAX_ACCELERATION", "jerk": "MAX_JERK"}
PATH_KEYS = {"velocity": "MAX_LINEAR_VELOCITY", "acceleration": "MAX_LINEAR_ACCELERATION", "jerk": "MAX_LINEAR_JERK"}
#: trivkins' joint order when its coordinates= parameter is left out
TRIVKINS_DEFAULT = "XYZABCUVW"


def linear_units(ini: IniFile) -> tuple[str, float]:
    """(unit name for messages, mm per machine unit) from [TRAJ] LINEAR_UNITS."""
    v = ini.get("TRAJ", "LINEAR_UNITS")
    if v is None:
        raise InputError(ini.path, None, "[TRAJ] LINEAR_UNITS is missing: LinuxCNC needs it (mm or inch)")
    name = v.text.split()[0].lower()
    if name in UNIT_NAMES:
        scale = UNIT_NAMES[name]
        return ("mm" if scale == 1.0 else "inch"), scale
    per_mm = number(v, "machine units per mm, or mm / inch")
    if not (math.isfinite(per_mm) and per_mm > 0):
        raise v.error(f"LINEAR_UNITS = {v.text!r} must be mm, inch or a positive number of units per mm")
    scale = 1.0 / per_mm
    for unit, mm in LENGTH_UNITS.items():
        if math.isclose(scale, mm, rel_tol=1e-4):
            return unit, mm
    return f"({scale:g} mm)", scale


def joints_of_axes(ini: IniFile) -> dict[str, tuple[int, ...]]:
    """Joint numbers of each axis letter for a trivkins machine; {} for any other
    kinematics (its joints are not the axes)."""
    kins = ini.get("KINS", "KINEMATICS")
    words = kins.text.split() if kins else ["trivkins"]
    if words[0] != "trivkins":
        return {}
    letters = TRIVKINS_DEFAULT
    for w in words[1:]:
        name, _, value = w.partition("=")
        if name.lower() == "coordinates" and value:
            letters = value.upper()
    out: dict[str, list[int]] = {}
    for j, letter in enumerate(letters):
        out.setdefault(letter, []).append(j)
    return {k: tuple(v) for k, v in out.items()}


def _limit(ini: IniFile, section: str, key: str, unit: str, zero_is_none: bool):
    v = ini.get(section, key)
    if v is None:
        return None
    x = number(v, unit, f"[{section}] {key}")
    if x == 0 and zero_is_none:
        return None
    return positive_limit(v.file, v.line, f"[{section}] {key}", x, unit, shown=v.text)


def _axis_value(ini: IniFile, axis: str, joints, q: str, length: str) -> float | None:
    """The limit of quantity q on one axis, in machine units: [AXIS_x], else the
    smallest over its trivkins joints, else None."""
    unit = f"{length}/{QUANTITIES[q]}"
    key = AXIS_KEYS[q]
    value = _limit(ini, f"AXIS_{axis}", key, unit, zero_is_none=(q == "jerk"))
    if value is not None:
        return value
    found = [_limit(ini, f"JOINT_{j}", key, unit, zero_is_none=(q == "jerk")) for j in joints.get(axis, ())]
    found = [f for f in found if f is not None]
    return min(found) if found else None


def _servo_period(ini: IniFile) -> float | None:
    v = ini.get("EMCMOT", "SERVO_PERIOD")
    if v is None:
        return None
    name = "[EMCMOT] SERVO_PERIOD"
    ns = positive_limit(v.file, v.line, name, number(v, "ns", name), "ns", shown=v.text)
    return ns * 1e-9


def _path(ini: IniFile, text: str) -> str:
    p = Path(os.path.expanduser(text.strip()))
    return str(p if p.is_absolute() else (ini.folder / p).resolve())


def _rs274ngc(ini: IniFile) -> tuple[str | None, tuple[str, ...]]:
    var = ini.get("RS274NGC", "PARAMETER_FILE")
    sub = ini.get("RS274NGC", "SUBROUTINE_PATH")
    dirs = tuple(_path(ini, d) for d in sub.text.split(":") if d.strip()) if sub else ()
    return (_path(ini, var.text) if var else None), dirs


def _refuse_numbered_axes(ini: IniFile) -> None:
    """An INI file of LinuxCNC before 2.8 numbers its axes ([AXIS_0]); LinuxCNC 2.9 runs
    such a file only after ``update_ini`` has converted it to joints and axis letters."""
    old = sorted(s for s in ini.sections if s.startswith("AXIS_") and s[5:].isdigit())
    if old:
        raise InputError(*ini.headers[old[0]],
                         f"[{old[0]}]: an INI file of LinuxCNC before 2.8 (numbered axes); convert it "
                         "with LinuxCNC's update_ini, as LinuxCNC does before it runs it")


def load_ini_profile(path) -> MachineProfile:
    """Read a LinuxCNC machine INI file as a :class:`MachineProfile` (module docstring)."""
    ini = read_ini(path)
    if not ini.has("TRAJ"):
        raise InputError(ini.path, None, "no [TRAJ] section: not a LinuxCNC machine INI file")
    _refuse_numbered_axes(ini)
    length, scale = linear_units(ini)
    joints = joints_of_axes(ini)
    limits = {q: [None, None, None] for q in QUANTITIES}
    for k, axis in enumerate(AXES):
        for q in QUANTITIES:
            v = _axis_value(ini, axis, joints, q, length)
            limits[q][k] = None if v is None else v * scale
    caps = {}
    for q, key in PATH_KEYS.items():
        v = _limit(ini, "TRAJ", key, f"{length}/{QUANTITIES[q]}", zero_is_none=(q == "jerk"))
        caps[q] = None if v is None else v * scale
    var_file, sub_path = _rs274ngc(ini)
    machine = ini.get("EMC", "MACHINE")
    return MachineProfile(
        name=machine.text if machine else Path(ini.path).stem,
        path=ini.path,
        limits={q: tuple(v) for q, v in limits.items()},
        source=f"LinuxCNC INI {ini.path}",
        units=length,
        mm_per_unit=scale,
        path_caps=PathCaps(**caps),
        servo_period=_servo_period(ini),
        parameter_file=var_file,
        subroutine_path=sub_path,
        warnings=ini.warnings,
    )


def is_ini(path) -> bool:
    """Whether ``--machine`` names an INI file (by its suffix)."""
    return str(path).lower().endswith(".ini")


__all__ = ["IniValue", "joints_of_axes", "linear_units", "load_ini_profile", "is_ini"]
