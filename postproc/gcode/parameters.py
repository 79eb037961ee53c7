"""RS274/NGC parameters as LinuxCNC keeps them.

Numbered parameters #1 .. #5601 (unset ones read 0); #1 .. #30 are the arguments of a
subroutine call and are saved and restored around it.  Local named parameters
(``#<name>``) live in the current call frame; global ones start with an underscore
(``#<_name>``).  Reading a named parameter that was never set is an error, as in LinuxCNC.

System parameters used here (LinuxCNC's numbering):

    5161-5163  G28 stored position (machine coordinates, X Y Z)
    5181-5183  G30 stored position
    5210       1 when G92 offsets are applied
    5211-5213  G92 offsets
    5220       active coordinate system, 1 (G54) .. 9 (G59.3)
    5221-5230  G54 offsets X Y Z A B C U V W and rotation R; G55 at 5241, ... (step 20)
    5400       tool in the spindle; 5403 its Z length offset (5401-5409 X .. W)
    5420-5428  current position in the active system, program units (read-only)

``read_var_file`` reads a LinuxCNC parameter file (the ``.var`` file: one
``NUMBER VALUE`` pair a line).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError
from .expressions import Context, ExprError

MAX_PARAMETER = 5601
#: parameters rs274 computes when read (never stored): current position, tool, WCS
COMPUTED = frozenset(range(5420, 5429)) | {5220, 5400} | frozenset(range(5401, 5410))
#: call-frame arguments
ARGS = range(1, 31)
#: LinuxCNC's predefined named parameters (read-only; interp_namedparams.cc)
READ_ONLY_NAMED = frozenset(
    [f"_{a}" for a in "xyzabcuvw"] + [f"_abs_{a}" for a in "xyzabcuvw"]
    + ["_vmajor", "_vminor", "_line", "_motion_mode", "_plane", "_ccomp", "_metric", "_imperial",
       "_absolute", "_incremental", "_inverse_time", "_units_per_minute", "_units_per_rev",
       "_coord_system", "_tool_offset", "_retract_r_plane", "_retract_old_z", "_spindle_rpm_mode",
       "_spindle_css_mode", "_ijk_absolute_mode", "_lathe_diameter_mode", "_lathe_radius_mode",
       "_spindle_on", "_spindle_cw", "_mist", "_flood", "_speed_override", "_feed_override",
       "_adaptive_feed", "_feed_hold", "_feed", "_rpm", "_current_tool", "_current_pocket",
       "_selected_tool", "_selected_pocket", "_call_level", "_remap_level", "_task"])


@dataclass
class Frame:
    """One subroutine call level: saved #1 .. #30 of the caller and local names."""

    saved_args: dict = field(default_factory=dict)
    local: dict = field(default_factory=dict)


class Parameters(Context):
    """The parameter store; ``computed`` answers the read-only system parameters and
    the predefined named ones (``#<_x>``, ``#<_metric>`` ...)."""

    def __init__(self, initial: dict[int, float] | None = None):
        self.values: dict[int, float] = dict(initial or {})
        self.globals: dict[str, float] = {}
        self.frames: list[Frame] = [Frame()]
        self.computed_num = None  # callable(index) -> float | None
        self.computed_named = None  # callable(name) -> float | None

    # ------------------------------------------------------------ reads
    def num(self, index: int) -> float:
        if index in COMPUTED and self.computed_num is not None:
            v = self.computed_num(index)
            if v is not None:
                return v
        return self.values.get(index, 0.0)

    def named(self, name: str) -> float:
        if name.startswith("_"):
            v = self.globals.get(name)
            if v is None and self.computed_named is not None:
                v = self.computed_named(name)
        else:
            v = self.frames[-1].local.get(name)
        if v is None:
            raise ExprError(f"named parameter #<{name}> is not defined")
        return v

    def exists(self, name: str) -> bool:
        try:
            self.named(name)
        except ExprError:
            return False
        return True

    # ------------------------------------------------------------ writes
    def set_num(self, index: int, value: float):
        self.values[index] = value

    def set_named(self, name: str, value: float):
        if name in READ_ONLY_NAMED:
            raise ExprError(f"cannot assign to the read-only parameter #<{name}>")
        if name.startswith("_"):
            self.globals[name] = value
        else:
            self.frames[-1].local[name] = value

    # ------------------------------------------------------------ calls
    def push(self, args: list[float]):
        """Enter a subroutine: save #1 .. #30, set them to ``args`` (rest 0)."""
        saved = {i: self.values.get(i, 0.0) for i in ARGS}
        self.frames.append(Frame(saved_args=saved))
        for i in ARGS:
            self.values[i] = args[i - 1] if i <= len(args) else 0.0

    def pop(self):
        frame = self.frames.pop()
        self.values.update(frame.saved_args)

    @property
    def depth(self) -> int:
        return len(self.frames) - 1


def _machine_file(path, what: str) -> tuple[str, str]:
    """(name, text) of a machine file; one that cannot be read is an InputError naming it."""
    name = str(path)
    try:
        return name, Path(path).read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise InputError(name, None, f"cannot read the {what}: {exc.strerror or exc}") from None


def read_var_file(path) -> dict[int, float]:
    """A LinuxCNC ``.var`` file -> {number: value}; blank lines and lines starting with
    a non-digit are skipped, as LinuxCNC's reader does; a bad number line is an error
    naming the line."""
    name, text = _machine_file(path, "parameter file")
    out: dict[int, float] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or not parts[0][0].isdigit():
            continue
        try:
            index = int(parts[0])
            value = float(parts[1])
        except (ValueError, IndexError):
            raise InputError(name, number, "a parameter line must be 'NUMBER VALUE'") from None
        if not 1 <= index <= MAX_PARAMETER:
            raise InputError(name, number, f"parameter number {index} out of range (1 .. {MAX_PARAMETER})")
        out[index] = value
    return out


def read_tool_table(path) -> dict[int, float]:
    """A LinuxCNC tool table (``.tbl``: ``T<n> P<pocket> [D..] [Z<length>] ... ;comment``
    a line) -> {tool number: Z length offset}, in the file's units; a bad line is an
    error naming it."""
    name, text = _machine_file(path, "tool table")
    out: dict[int, float] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        words = line.split(";", 1)[0].split()
        if not words:
            continue
        try:
            fields = {w[0].upper(): float(w[1:]) for w in words}
            tool = int(fields["T"])
        except (ValueError, KeyError, IndexError):
            raise InputError(name, number, "a tool line must be 'T<n> P<pocket> ... Z<length>'") from None
        out[tool] = fields.get("Z", 0.0)
    return out
