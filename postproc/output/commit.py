"""A run's output files, all or none: temporary files renamed into place together.

Every output is first written to a temporary file ``.NAME.XXXXXXXX.tmp`` in its
target's folder (so the rename is atomic: same file system).  :meth:`OutputSet.commit`
then

1. links each target that exists to a backup ``.NAME.XXXXXXXX.bak`` (a copy where the
   file system has no hard links),
2. renames each temporary file over its target,
3. removes the backups;

and if a rename fails, puts back what it had renamed so far (the backup, or nothing
where there was no file) before it raises.  SIGINT and SIGTERM are held during the
commit (:func:`jerkpost.postproc.interrupts.held`).  Any failure before the commit
removes the temporary files (:meth:`OutputSet.discard`), so an existing output is never
touched.

File-system faults -- a full disk (ENOSPC), a file-size limit (EFBIG), an output folder
that disappeared during the run -- raise :class:`OutputError`: one line naming the
file.  The folders are created at the start of the run (:func:`prepare_folders`), not
when the outputs are written, so that a folder removed meanwhile is a fault and not
silently made again.
"""

from __future__ import annotations

import errno
import glob
import os
import shutil
import sys
import tempfile
from contextlib import contextmanager

from ..interrupts import held

TEMP_SUFFIX = ".tmp"
BACKUP_SUFFIX = ".bak"


class OutputError(Exception):
    """An output could not be written (a fault of the file system, not bad input and not
    a bug): the message names the file and the cause."""


def _folder(final: str) -> str:
    return os.path.dirname(os.path.abspath(final))


def make_folder(folder: str) -> None:
    """Create ``folder`` (and its parents) if it does not exist."""
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{folder}: cannot create the output folder: {e.strerror}") from None


def prepare_folders(paths) -> None:
    """Create the folders of the outputs ``paths`` (None and ``-`` are skipped)."""
    for p in paths:
        if p and p != "-":
            make_folder(_folder(p))


def temp_pattern(final: str) -> str:
    """Glob pattern of the temporary and backup files of the output ``final``."""
    return os.path.join(glob.escape(_folder(final)), "." + glob.escape(os.path.basename(final)) + ".*")


def remove_leftovers(final: str) -> None:
    """Remove the temporary files of ``final`` left by a process that was killed while
    writing it (its backups too: a process killed before its commit made none)."""
    for p in glob.glob(temp_pattern(final)):
        if p.endswith(TEMP_SUFFIX):
            try:
                os.unlink(p)
            except OSError:
                pass


def _describe(final: str, e: OSError) -> str:
    if e.errno == errno.ENOENT:
        return f"{final}: cannot write: the output folder {_folder(final)} disappeared during the run"
    if e.errno == errno.EFBIG:
        return f"{final}: cannot write: the file is larger than the file-size limit (ulimit -f)"
    return f"{final}: cannot write: {e.strerror or e}"


class OutputSet:
    """Temporary files renamed into place together by :meth:`commit` (module docstring)."""

    def __init__(self):
        self._pending = []  # (tmp path, final path or "-")

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            self.discard()

    def _open(self, final: str, binary: bool, encoding: str = "utf-8"):
        folder = _folder(final) if final != "-" else None
        if folder and not os.path.isdir(folder):
            raise OSError(errno.ENOENT, os.strerror(errno.ENOENT), folder)
        base = os.path.basename(final) if final != "-" else "stdout"
        fd, tmp = tempfile.mkstemp(prefix=f".{base}.", suffix=TEMP_SUFFIX, dir=folder)
        self._pending.append((tmp, final))
        if binary:
            return os.fdopen(fd, "wb")
        return os.fdopen(fd, "w", encoding=encoding, newline="\n")

    @contextmanager
    def writing(self, final: str, binary: bool, encoding: str = "utf-8"):
        """The temporary file of ``final``, open for writing (text in ``encoding``) and
        closed after the block; an OSError on the way (full disk, folder gone) becomes
        :class:`OutputError`."""
        try:
            with self._open(final, binary, encoding) as f:
                yield f
        except OSError as e:
            raise OutputError(_describe(final, e)) from e

    def commit(self) -> None:
        """Rename every temporary file into place, all or none (module docstring)."""
        with held():
            to_stdout = [(t, f) for t, f in self._pending if f == "-"]
            files = [(t, f) for t, f in self._pending if f != "-"]
            backups, done, final = [], [], None
            try:
                for _, final in files:
                    backups.append(self._backup(final))
                for (tmp, final), bak in zip(files, backups):
                    os.chmod(tmp, 0o644)
                    os.replace(tmp, final)
                    done.append((final, bak))
            except OSError as e:
                self._roll_back(done)
                for b in backups[len(done):]:
                    _unlink(b)
                self.discard()
                raise OutputError(_describe(final, e)) from e
            for b in backups:
                _unlink(b)
            for tmp, _ in to_stdout:
                _copy_to_stdout(tmp)
            self._pending = []

    @staticmethod
    def _backup(final: str) -> str | None:
        if not os.path.lexists(final):
            return None
        fd, bak = tempfile.mkstemp(prefix=f".{os.path.basename(final)}.", suffix=BACKUP_SUFFIX, dir=_folder(final))
        os.close(fd)
        os.unlink(bak)
        try:
            os.link(final, bak)
        except OSError:
            shutil.copy2(final, bak)
        return bak

    @staticmethod
    def _roll_back(done) -> None:
        for final, bak in reversed(done):
            try:
                if bak is None:
                    os.unlink(final)
                else:
                    os.replace(bak, final)
            except OSError:
                pass

    def discard(self) -> None:
        for tmp, _ in self._pending:
            _unlink(tmp)
        self._pending = []


def _unlink(path: str | None) -> None:
    if path is None:
        return
    try:
        os.unlink(path)
    except OSError:
        pass


def _copy_to_stdout(tmp: str) -> None:
    """The temporary file onto stdout; a stdout that is closed (``| head``) or full is an
    :class:`OutputError` (stdout is then pointed at /dev/null, so that Python's own last
    flush does not fail again)."""
    try:
        with open(tmp, "rb") as f:
            while chunk := f.read(1 << 20):
                sys.stdout.buffer.write(chunk)
        sys.stdout.buffer.flush()
    except OSError as e:
        stdout_lost()
        raise OutputError(stdout_error(e)) from None
    finally:
        _unlink(tmp)


def stdout_error(e: OSError) -> str:
    """One line for a write to stdout that failed."""
    if isinstance(e, BrokenPipeError):
        return "stdout: cannot write: the reader closed the pipe before the output was written"
    return f"stdout: cannot write: {e.strerror or e}"


def stdout_lost() -> None:
    """Point stdout at /dev/null after a failed write (its buffer is dropped)."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):
        pass
