"""numba's start-up without scipy's BLAS, for the command line.

When numba loads its NumPy support (``numba.np.arraymath``, at the first compiled call
of a process), ``_check_blas`` imports ``scipy.linalg.cython_blas`` to learn whether a
BLAS is there, and that imports all of ``scipy.linalg``: the first compiled call took
0.55-0.59 s with it and 0.23-0.30 s without (docs/results/planner.md), in every
process that plans a curve.  jerkpost's kernels call no BLAS (no ``np.dot`` in them),
and the fit solves its banded systems itself (``spline_kernels.solve_banded_spd``), so
the command line answers that one check as if scipy had no BLAS: the finder refuses
``scipy.linalg`` to it, ``_check_blas`` catches the ImportError, and numba's NumPy
support loads as without scipy.  Nothing else is refused: only an import made from
that function, and the finder removes itself once numba's NumPy support (or
scipy.linalg, for any other reason) is loaded.  The effect on numba is the check's
answer alone (``numba.np.arraymath._HAVE_BLAS`` is False: its inner-product helper
then loops instead of calling ``np.dot``); ``np.dot`` itself still imports the BLAS
when first compiled.  If numba changes, the finder finds no such frame and refuses
nothing.

Installed by the command line only (``cli.console``): a library call leaves the
process's numba as it is.
"""

from __future__ import annotations

import importlib.abc
import sys

#: the package whose import the finder answers (``scipy.linalg.cython_blas`` imports
#: ``scipy.linalg`` first: refusing only the submodule would leave the package's import
#: done and thrown away), and the check inside numba it answers for
_ASKED = "scipy.linalg"
_CHECK = ("_check_blas", "arraymath.py")
_LOADED = "numba.np.arraymath"


class _NoBlasCheck(importlib.abc.MetaPathFinder):
    """Refuses ``scipy.linalg`` to numba's ``_check_blas``, then leaves."""

    def find_spec(self, name, path=None, target=None):
        if (_LOADED in sys.modules and not _initializing(sys.modules[_LOADED])) or _ASKED in sys.modules:
            remove()  # numba's NumPy support is loaded, or scipy.linalg: nothing left to save
            return None
        if (name == _ASKED or name.startswith(_ASKED + ".")) and _asked_by_the_check():
            raise ImportError(f"{name}: not loaded for numba's BLAS check (jerkpost.postproc.numba_blas)")
        return None


def _initializing(module) -> bool:
    return bool(getattr(getattr(module, "__spec__", None), "_initializing", False))


def _asked_by_the_check() -> bool:
    frame = sys._getframe(1)
    while frame is not None:
        code = frame.f_code
        if code.co_name == _CHECK[0] and code.co_filename.endswith(_CHECK[1]):
            return True
        frame = frame.f_back
    return False


def install() -> None:
    """Put the finder first on ``sys.meta_path`` unless numba's NumPy support or
    scipy.linalg is loaded already (then there is nothing to save)."""
    if _LOADED in sys.modules or "scipy.linalg" in sys.modules:
        return
    if not any(isinstance(f, _NoBlasCheck) for f in sys.meta_path):
        sys.meta_path.insert(0, _NoBlasCheck())


def remove() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _NoBlasCheck)]
