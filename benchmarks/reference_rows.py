"""The robust engine's columns of the reference table, without re-running the
reference itself (``reference_optimum.py``, about 40 minutes).

    python3 benchmarks/reference_rows.py

For every row of ``curves.REFERENCE``: T / T_reference of the robust engine with its
default settings, its certified lower bound over T_reference, T / T_lower, the
planning time and the interior point's Newton steps.  The reference values do not
depend on the engines.
"""

from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import curves  # noqa: E402
from curves import REFERENCE  # noqa: E402

from jerkpost.planner.limits import PathConstraints  # noqa: E402


def main() -> int:
    from jerkpost.planner.engines import plan_segment

    warnings.simplefilter("ignore")
    cases = {(c.curve.name, c.limits_name): c for c in curves.cases()}
    plan_segment(cases[next(iter(REFERENCE))].curve.path, cases[next(iter(REFERENCE))].limits,
                 engine="robust")  # start-up (numba cache) outside the figures
    print("| curve | limits | T / T_ref | T_lower / T_ref | T / T_lower | plan s | notes |")
    print("|---|---|---|---|---|---|---|")
    for key, (t_ref, _) in REFERENCE.items():
        case = cases[key]
        pc = case.constraints if case.constraints is not None else PathConstraints()
        t0 = time.perf_counter()
        plan = plan_segment(case.curve.path, case.limits, pc, engine="robust")
        dt = time.perf_counter() - t0
        print(f"| {key[0]} | {key[1]} | {plan.duration / t_ref:.5f} | {plan.lower_bound / t_ref:.4f} | "
              f"{plan.gap:.4f} | {dt:.2f} | {plan.notes[0]} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
