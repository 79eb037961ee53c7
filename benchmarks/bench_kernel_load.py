"""What numba costs a process that plans a curve: its import, then each compiled kernel's
first call (loading it from numba's cache), run by hand in a fresh process.

    python3 benchmarks/bench_kernel_load.py [--as-command-line]

Times ``import numba``, the import of jerkpost's API, and one retime of a small curved
program (an arc and two lines, the ``linuxcnc_scurve`` limits), with every kernel's first
call timed apart (numba's ``Dispatcher._compile_for_args``, where a cached kernel is
loaded, or compiled if the cache is missing or stale: run it twice after a change).
``--as-command-line``: first install what ``cli.console`` installs before anything
else (:mod:`jerkpost.postproc.numba_blas`: numba's BLAS check answered without
scipy.linalg).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

PROGRAM = "G21 G90 G17\nG0 X0 Y0 Z0\nG2 X10 Y0 I5 J0 F3000\nG1 X20 Y5\nG1 X30 Y0\nM2\n"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    t0 = time.perf_counter()
    if "--as-command-line" in argv:
        from jerkpost.postproc import numba_blas

        numba_blas.install()
    import numba  # noqa: F401
    from numba.core.dispatcher import Dispatcher

    t1 = time.perf_counter()
    first = Dispatcher._compile_for_args
    loads = []

    def timed(self, *args, **kws):
        t = time.perf_counter()
        try:
            return first(self, *args, **kws)
        finally:
            loads.append((self.py_func.__module__.rsplit(".", 1)[-1], self.py_func.__name__, time.perf_counter() - t))

    Dispatcher._compile_for_args = timed
    from jerkpost.postproc import api
    from jerkpost.postproc.machine_profile import load_profile, merge_limits, resolve_profile_path

    t2 = time.perf_counter()
    limits = merge_limits(load_profile(resolve_profile_path("linuxcnc_scurve")))
    api.retime(api.read_program_input(PROGRAM, "arc.ngc"), limits, jobs=1)
    t3 = time.perf_counter()
    print(f"import numba {t1 - t0:.3f} s, import jerkpost.postproc.api {t2 - t1:.3f} s, "
          f"first plan {t3 - t2:.3f} s of which {sum(x for *_, x in loads):.3f} s in {len(loads)} first calls:")
    for module, name, x in loads:
        print(f"  {module + '.' + name:44s} {x * 1e3:7.1f} ms")
    print("scipy.linalg loaded:", "scipy.linalg" in sys.modules)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
