"""Machine profiles: a TOML file naming a machine and its per-axis limits.

A profile states its units once and gives, per axis, the jerk, acceleration and
velocity limits the planner must honour::

    name = "LinuxCNC S-curve sample configuration"
    source = "LinuxCNC 2.10 configs/sim/axis/axis_mm_scurve.ini"

    [units]
    length = "mm"        # "mm" or "inch"; time is always seconds
    time = "s"

    [axis.x]
    jerk = 10000         # length/s^3
    acceleration = 1000  # length/s^2
    velocity = 300       # length/s

Every axis table may leave a quantity out (that axis has no such limit); a jerk limit
is needed for every axis a program moves, which the caller checks against the path.
A value that is zero, negative, not a number (or a boolean, or a string), or a key
that jerkpost does not know is an error naming the file and the key: never a silent
fallback.  Command-line options override profile values axis by axis
(:func:`merge_limits`).  Internally everything is converted to mm and s once, here.

A LinuxCNC machine INI file (``*.ini``) is a profile too: :mod:`.machine_ini` reads it
into the same :class:`MachineProfile`, with what only an INI file says (path caps,
servo period, the interpreter's parameter file and subroutine folders).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from jerkpost.planner.limits import AxisLimits
from jerkpost.planner.path import AXES

from .errors import InputError
from .units import LENGTH_SCALE

#: Quantities a profile may give per axis, with their unit's power of length / time.
QUANTITIES = {"jerk": "s^3", "acceleration": "s^2", "velocity": "s"}
LENGTH_UNITS = LENGTH_SCALE
_TOP_KEYS = {"name", "description", "source", "units", "axis"}


@dataclass(frozen=True)
class PathCaps:
    """Caps on the motion along the path (mm/s, mm/s^2, mm/s^3; None: none), as
    LinuxCNC's [TRAJ] MAX_LINEAR_VELOCITY, MAX_LINEAR_ACCELERATION, MAX_LINEAR_JERK."""

    velocity: float | None = None
    acceleration: float | None = None
    jerk: float | None = None


@dataclass(frozen=True)
class MachineProfile:
    """A machine's name and limits, in mm and s.

    ``limits[q][k]`` is the limit of quantity q ("jerk", "acceleration", "velocity")
    on axis k (0, 1, 2), or None where the profile gives none.  ``units`` and
    ``mm_per_unit`` are the machine's length unit ("mm" or "inch"; a stream for the
    controller is written in it); ``servo_period`` (s) the controller's period, None
    when the profile does not say; ``parameter_file`` and ``subroutine_path`` the
    interpreter's files (absolute paths) from an INI file.
    """

    name: str
    path: str
    limits: dict = field(default_factory=dict)
    description: str = ""
    source: str = ""
    units: str = "mm"
    mm_per_unit: float = 1.0
    path_caps: PathCaps = PathCaps()
    servo_period: float | None = None
    parameter_file: str | None = None
    subroutine_path: tuple[str, ...] = ()
    #: things the user should know about the file ("FILE:LINE: what"), e.g. a skipped #INCLUDE
    warnings: tuple[str, ...] = ()

    def value(self, quantity: str, axis: int) -> float | None:
        return self.limits.get(quantity, (None, None, None))[axis]


def positive_limit(file: str, line: int | None, key: str, value: float, unit: str, shown: str | None = None) -> float:
    """``value`` if it is a positive finite number, else the profile error naming
    file, line and key (the same messages for TOML and INI profiles); ``shown`` is
    the value as the file writes it."""
    v = float(value)
    shown = repr(value) if shown is None else shown
    if math.isnan(v):
        raise InputError(file, line, f"{key} is not a number ({unit})")
    if not math.isfinite(v):
        raise InputError(file, line, f"{key} = {v} is not finite; leave the key out for no limit")
    if v <= 0:
        raise InputError(file, line, f"{key} = {shown} {unit} must be > 0")
    return v


def _positive(where: str, key: str, value, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(where, None, f"{key} = {value!r} is not a number ({unit})")
    return positive_limit(where, None, key, value, unit)


def load_profile(path) -> MachineProfile:
    """Read and validate a machine profile, TOML or LinuxCNC INI (by the suffix
    ``.ini``); raise :class:`InputError` ("FILE: what")."""
    where = str(path)
    if where.lower().endswith(".ini"):
        from .machine_ini import load_ini_profile

        return load_ini_profile(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except FileNotFoundError:
        raise InputError(where, None, "machine profile not found") from None
    except OSError as e:
        raise InputError(where, None, f"cannot read machine profile: {e.strerror}") from None
    text = raw.decode("utf-8", errors="replace")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        at = re.search(r"\(at line (\d+), column \d+\)", str(e))
        raise InputError(where, int(at.group(1)) if at else None, f"not valid TOML: {e}") from None
    try:
        return _profile(where, data)
    except InputError as e:
        if e.line is not None:
            raise
        raise InputError(where, _key_line(text, e.message), e.message) from None


#: the key an error message names first: a dotted key (axis.y.jerk, units.length), a
#: table ([axis.w]) or a top-level key ('unit', name)
_NAMED_KEY = re.compile(r"\[(axis\.\w+)\]|\b((?:axis|units)\.\w+(?:\.\w+)?)\b|'(\w+)'|^(name) = ")


def _key_line(text: str, message: str) -> int | None:
    """The line of ``text`` (a TOML profile) that holds the key ``message`` names: its
    ``key =`` line, or the header of the table it names; None if not found (e.g. a key
    that is missing)."""
    m = _NAMED_KEY.search(message)
    if m is None:
        return None
    wanted = next(g for g in m.groups() if g)
    table = ""
    for number, line in enumerate(text.splitlines(), start=1):
        code = line.split("#", 1)[0].strip()
        h = re.fullmatch(r"\[\s*([\w.\s]+?)\s*\]", code)
        if h:
            table = h.group(1).replace(" ", "")
            if table == wanted:
                return number
            continue
        k = re.match(r"([\w.\s\"-]+?)\s*=", code)
        if k and (f"{table}." if table else "") + k.group(1).replace(" ", "").replace('"', "") == wanted:
            return number
    return None


def _profile(where: str, data: dict) -> MachineProfile:
    """The profile of the parsed TOML ``data`` (errors name no line: the caller finds it)."""
    unknown = sorted(set(data) - _TOP_KEYS)
    if unknown:
        raise InputError(where, None, f"unknown key {unknown[0]!r} (known: {', '.join(sorted(_TOP_KEYS))})")
    name = data.get("name")
    if name is not None and not isinstance(name, str):
        raise InputError(where, None, f"name = {name!r} must be a string (name = \"...\")")
    if not isinstance(name, str) or not name.strip():
        raise InputError(where, None, "name = \"...\" is missing: a profile names its machine")

    units = data.get("units")
    if not isinstance(units, dict):
        raise InputError(where, None, '[units] is missing: state length = "mm" or "inch" and time = "s"')
    bad = sorted(set(units) - {"length", "time"})
    if bad:
        raise InputError(where, None, f"unknown key units.{bad[0]}")
    length = units.get("length")
    if length not in LENGTH_UNITS:
        raise InputError(where, None, f'units.length = {length!r} must be "mm" or "inch"')
    if units.get("time", "s") != "s":
        raise InputError(where, None, f'units.time = {units.get("time")!r}: only "s" is supported')
    scale = LENGTH_UNITS[length]

    axes = data.get("axis")
    if not isinstance(axes, dict) or not axes:
        raise InputError(where, None, "no [axis.x] / [axis.y] / [axis.z] tables: a profile needs limits")
    limits = {q: [None, None, None] for q in QUANTITIES}
    for axis_name, table in axes.items():
        if axis_name.upper() not in AXES or axis_name != axis_name.lower():
            raise InputError(where, None, f"unknown axis [axis.{axis_name}] (x, y or z)")
        if not isinstance(table, dict):
            raise InputError(where, None, f"axis.{axis_name} must be a table")
        k = AXES.index(axis_name.upper())
        for q, value in table.items():
            if q not in QUANTITIES:
                raise InputError(where, None, f"unknown key axis.{axis_name}.{q} (known: {', '.join(QUANTITIES)})")
            unit = f"{length}/{QUANTITIES[q]}"
            limits[q][k] = _positive(where, f"axis.{axis_name}.{q}", value, unit) * scale
    return MachineProfile(
        name=name.strip(),
        path=where,
        limits={q: tuple(v) for q, v in limits.items()},
        description=str(data.get("description", "")),
        source=str(data.get("source", "")),
        units=length,
        mm_per_unit=scale,
    )


def merge_limits(profile: MachineProfile | None, overrides: dict | None = None) -> AxisLimits:
    """AxisLimits from a profile with per-axis overrides (command-line options).

    ``overrides`` maps (quantity, axis index) -> value in mm and s, e.g.
    ``{("jerk", 0): 500.0}``; None values are ignored.  Values are validated by
    :class:`jerkpost.planner.limits.AxisLimits` (its LimitError names quantity and axis).
    """
    arrays = {}
    for q in QUANTITIES:
        vals = []
        for k in range(3):
            v = None
            if overrides and overrides.get((q, k)) is not None:
                v = float(overrides[(q, k)])
            elif profile is not None:
                v = profile.value(q, k)
            vals.append(math.inf if v is None else v)
        arrays[q] = vals
    return AxisLimits(jerk=arrays["jerk"], acceleration=arrays["acceleration"], velocity=arrays["velocity"])


def bundled_profiles() -> dict[str, Path]:
    """The profiles shipped in ``postproc/machines/``, by file stem."""
    d = Path(__file__).with_name("machines")
    return {p.stem: p for p in sorted(d.glob("*.toml"))}


def resolve_profile_path(name_or_path: str) -> Path:
    """A file path as given, or the stem of a bundled profile (``linuxcnc_scurve``)."""
    p = Path(name_or_path)
    if p.exists() or p.suffix:
        return p
    return bundled_profiles().get(name_or_path, p)
