"""How much parallel work this machine gives: two compiled loops in two threads (numba,
``nogil``), and two Python loops in two processes, each against the same work done
one after the other.  (Run by hand.)

    python3 benchmarks/bench_threads.py

The question it answers: would the planner's kernels gain from threads within one
segment, beside the worker processes that ``--jobs`` already uses?  A speed-up near 1
means the machine's second CPU is not a second core's worth of work for these loops.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit


@njit(nogil=True, cache=False)
def _compute(n):
    s = 0.0
    for i in range(n):
        s += np.sqrt(i + 0.5)
    return s


@njit(nogil=True, cache=False)
def _stream(a):
    s = 0.0
    for i in range(a.size):
        s += a[i] * 1.0000001
    return s


def _python_loop(n):
    s = 0
    for i in range(n):
        s += i
    return s


def _pair(fn, args, pool_map):
    t = time.perf_counter()
    for a in args:
        fn(a)
    serial = time.perf_counter() - t
    t = time.perf_counter()
    list(pool_map(fn, args))
    return serial, time.perf_counter() - t


def main() -> int:
    _compute(10)
    a, b = np.random.default_rng(0).random((2, 4_000_000))
    _stream(a)
    rows = []
    with ThreadPoolExecutor(2) as ex:
        for name, fn, args in (("compiled arithmetic, 2 threads", _compute, (20_000_000, 20_000_000)),
                               ("compiled stream of 32 MB, 2 threads", _stream, (a, b))):
            runs = [_pair(fn, args, ex.map) for _ in range(3)]
            rows.append((name, runs))
    with mp.Pool(2) as pool:
        pool.map(_python_loop, [10, 10])
        runs = [_pair(_python_loop, (10_000_000, 10_000_000), pool.map) for _ in range(3)]
        rows.append(("Python loop, 2 processes", runs))
    print("| work | one after the other s | at once s | speed-up (median of 3) |")
    print("|---|---|---|---|")
    for name, runs in rows:
        s = sorted(runs, key=lambda r: r[0] / r[1])[1]
        print(f"| {name} | {s[0]:.3f} | {s[1]:.3f} | {s[0] / s[1]:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
