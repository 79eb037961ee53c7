"""Errors about input files, reported to the user as ``FILE:LINE: what is wrong``."""

from jerkpost.planner.errors import JerkpostError


class InputError(JerkpostError):
    """Bad input (G-code, stream, machine profile, option).  Exit status 2."""

    def __init__(self, file: str, line: int | None, message: str):
        self.file = file
        self.line = line
        self.message = message
        where = f"{file}:{line}" if line is not None else file
        super().__init__(f"{where}: {message}")


class GCodeError(InputError):
    """A G-code program that jerkpost cannot read faithfully: syntax, unsupported
    feature, or a geometric inconsistency (e.g. an arc whose radius does not match
    its centre)."""
