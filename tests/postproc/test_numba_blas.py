"""jerkpost.postproc.numba_blas: numba's BLAS check answered without scipy.linalg, on the
command line only; nothing else refused."""

from __future__ import annotations

import subprocess
import sys

_KERNEL = ("import numpy as np\n"
           "from jerkpost.postproc.geometry import spline_kernels as sk\n"
           "a = np.zeros((1, 4, 3)); a[0, 1] = 1.0\n"
           "assert sk.evaluate(np.array([0.0, 1.0]), a, np.array([0.5]), 0)[0, 0] == 0.5\n")


def _run(code: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return out.split()


def test_installed_the_first_compiled_call_loads_no_scipy_linalg_and_the_finder_leaves():
    got = _run("import sys\nfrom jerkpost.postproc import numba_blas\nnumba_blas.install()\n" + _KERNEL
               + "import numba.np.arraymath as am\n"
               "print('scipy.linalg' in sys.modules, am._HAVE_BLAS,\n"
               "      any(isinstance(f, numba_blas._NoBlasCheck) for f in sys.meta_path))\n"
               # numba's np.dot still works: it imports the BLAS when compiled
               "import numba\n"
               "f = numba.njit(lambda x: np.dot(x, x))\n"
               "print(f(np.ones(3)), 'scipy.linalg' in sys.modules)\n")
    assert got == ["False", "False", "False", "3.0", "True"]


def test_not_installed_numba_is_left_as_it_is():
    got = _run("import sys\n" + _KERNEL + "import numba.np.arraymath as am\nprint(am._HAVE_BLAS)\n")
    assert got == ["True"]


def test_only_the_check_is_refused():
    got = _run("import sys\nfrom jerkpost.postproc import numba_blas\nnumba_blas.install()\n"
               "import scipy.linalg\nprint('scipy.linalg' in sys.modules)\n"
               "import json\nprint(any(isinstance(f, numba_blas._NoBlasCheck) for f in sys.meta_path))\n"
               "numba_blas.install()\nprint(any(isinstance(f, numba_blas._NoBlasCheck) for f in sys.meta_path))\n")
    # imported; then the finder leaves (nothing to save), and is not installed again
    assert got == ["True", "False", "False"]


def test_the_command_line_installs_it(tmp_path):
    src = tmp_path / "arc.ngc"
    src.write_text("G21 G90 G17\nG0 X0 Y0 Z0\nG2 X10 Y0 I5 J0 F3000\nG1 X20 Y5\nM2\n")
    got = _run("import sys\nfrom jerkpost.postproc import cli\n"
               f"sys.argv = ['jerkpost', {str(src)!r}, '-o', {str(tmp_path / 'out.ngc')!r}, '--jx', '500', "
               "'--jy', '500', '--jz', '500', '-q', '--jobs', '1']\n"
               "import atexit, os\n"
               "real = os._exit\n"
               "def leave(status):\n"
               "    import numba.np.arraymath as am\n"
               "    print(status, 'scipy.linalg' in sys.modules, am._HAVE_BLAS, flush=True)\n"
               "    real(status)\n"
               "os._exit = leave\n"
               "cli.console()\n")
    assert got == ["0", "False", "False"]
