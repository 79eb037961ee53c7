"""LinuxCNC's INI file format, read the way LinuxCNC 2.9 reads it.

A machine's INI file is a list of ``[SECTION]`` headers and ``KEY = VALUE`` lines.  The
rules below are those of LinuxCNC's own reader (``IniFile::Find`` in libnml) and of the
``linuxcnc`` launcher (``#INCLUDE``), so that jerkpost sees the values the controller
sees:

* a line whose first non-blank character is ``#`` or ``;`` is a comment; there are no
  comments at the end of a line (``MAX_VELOCITY = 5 # mm/s`` has the value
  ``5 # mm/s``: LinuxCNC's number conversion reads the leading ``5``, and so does
  :func:`number`);
* ``#INCLUDE FILE`` (``~`` and ``$VARIABLES`` expanded, relative to the INI file's
  folder) is replaced by the lines of FILE, as the launcher does before anything reads
  the file; an included file's own ``#INCLUDE`` lines are comments; an ``#INCLUDE``
  without a file name or of a file that cannot be read is skipped with a warning
  (:attr:`IniFile.warnings`), as the launcher skips it;
* a line ending in a backslash continues on the next line;
* sections and keys are case-sensitive; the value is the text after the first ``=``
  with blanks around it removed; a key without ``=`` or with an empty value is not
  set;
* a key that appears twice in a section has its first value (LinuxCNC reads a
  repeated key only when asked for the n-th one: ``HALFILE``, ``APP``); a section
  that appears twice is read from its first header only (LinuxCNC stops at the next
  header).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from .errors import InputError

#: A number at the start of a value, as C's ``sscanf("%lf")`` reads one (no hex floats).
_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:inf(?:inity)?|nan)", re.IGNORECASE)
_SECTION = re.compile(r"\[([^\]]*)\]")


@dataclass(frozen=True)
class IniValue:
    """One ``KEY = VALUE`` line: its text and where it was read (file and line)."""

    key: str
    text: str
    file: str
    line: int

    def error(self, message: str) -> InputError:
        return InputError(self.file, self.line, message)


@dataclass(frozen=True)
class IniFile:
    """The sections of an INI file, each a dict KEY -> first :class:`IniValue`."""

    path: str
    sections: dict = field(default_factory=dict)
    #: "FILE:LINE: what" for each #INCLUDE that was skipped
    warnings: tuple[str, ...] = ()
    #: section name -> (file, line) of its (first) header
    headers: dict = field(default_factory=dict)

    @property
    def folder(self) -> Path:
        return Path(self.path).resolve().parent

    def get(self, section: str, key: str) -> IniValue | None:
        return self.sections.get(section, {}).get(key)

    def has(self, section: str) -> bool:
        return section in self.sections


def _lines_with_includes(path: Path, where: str, warnings: list):
    """(file, line number, text) of every line, ``#INCLUDE`` expanded one level."""
    for file, number, text in _raw_lines(path, where, "machine profile not found"):
        words = text.split(None, 1)
        if not (words and words[0] == "#INCLUDE"):
            yield file, number, text
            continue
        if len(words) < 2:
            warnings.append(f"{file}:{number}: #INCLUDE without a file name is skipped (as LinuxCNC skips it)")
            continue
        name = os.path.expanduser(os.path.expandvars(words[1].strip()))
        target = Path(name) if os.path.isabs(name) else path.resolve().parent / name
        try:
            yield from _raw_lines(target, str(target), "file not found")
        except InputError as e:
            warnings.append(f"{file}:{number}: #INCLUDE {words[1].strip()}: {e.message}; skipped (as LinuxCNC skips it)")


def _raw_lines(path: Path, where: str, missing: str):
    try:
        with open(path, encoding="utf-8", errors="replace", newline="") as f:
            text = f.read()
    except OSError as e:
        what = missing if isinstance(e, FileNotFoundError) else f"cannot read: {e.strerror}"
        raise InputError(where, None, what) from None
    for number, line in enumerate(text.split("\n"), start=1):
        yield where, number, line.rstrip("\r")


def read_ini(path) -> IniFile:
    """Read a LinuxCNC INI file (module docstring); raise :class:`InputError`."""
    where = str(path)
    sections: dict[str, dict] = {}
    headers: dict[str, tuple[str, int]] = {}
    current: dict | None = None
    pending = None  # (file, line, text) of a line continued with a backslash
    warnings: list[str] = []
    for file, number, text in _lines_with_includes(Path(path), where, warnings):
        if pending is not None:
            file, number, text = pending[0], pending[1], pending[2] + text
            pending = None
        if text.endswith("\\"):
            pending = (file, number, text[:-1])
            continue
        body = text.strip()
        if not body or body[0] in "#;":
            continue
        if body[0] == "[":
            m = _SECTION.match(body)
            if not m:
                raise InputError(file, number, f"section header {body!r} has no closing ']'")
            name = m.group(1)
            # a repeated header: LinuxCNC reads the first block only
            current = None if name in sections else sections.setdefault(name, {})
            headers.setdefault(name, (file, number))
            continue
        if current is None:
            continue  # keys before the first section, or in a repeated section
        left, eq, value = body.partition("=")
        words = left.split()
        if not eq or not words or not value.strip():
            continue  # LinuxCNC: no '=' or nothing after it is a key that is not set
        key = words[0]
        current.setdefault(key, IniValue(key, value.strip(), file, number))
    return IniFile(where, sections, tuple(warnings), headers)


def number(value: IniValue, unit: str = "", name: str | None = None) -> float:
    """The number a value starts with (LinuxCNC reads ``5 # mm/s`` as 5); anything else
    after it is an error naming file, line and key (``name``, default the key), as is a
    value that is no number."""
    name = value.key if name is None else name
    in_unit = f" ({unit})" if unit else ""
    m = _NUMBER.match(value.text)
    rest = value.text[m.end():].strip() if m else value.text
    if m is None or (rest and rest[0] not in "#;"):
        raise value.error(f"{name} = {value.text!r} is not a number{in_unit}")
    x = float(m.group(0))
    if math.isnan(x):
        raise value.error(f"{name} is not a number{in_unit}")
    return x
