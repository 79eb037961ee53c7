"""The robust engine's columns of README's reference table, without re-running the
reference itself (``reference_optimum.py``, about 40 minutes).

    python3 benchmarks/reference_rows.py

For every row of ``curves.REFERENCE``: T / T_reference of the robust engine with
method "discrete" (the fast path alone) and "auto" (the default), and the planning
time of each.  The reference values do not depend on the engines.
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
from jerkpost.planner.robust.engine import plan_robust  # noqa: E402


def main() -> int:
    warnings.simplefilter("ignore")
    cases = {(c.curve.name, c.limits_name): c for c in curves.cases()}
    print("| curve | limits | T_discrete / T_ref | T_auto / T_ref | discrete s | auto s |")
    print("|---|---|---|---|---|---|")
    for key, (t_ref, _) in REFERENCE.items():
        case = cases[key]
        pc = case.constraints if case.constraints is not None else PathConstraints()
        row = []
        for method in ("discrete", "auto"):
            t0 = time.perf_counter()
            plan = plan_robust(case.curve.path, case.limits, pc, method=method)
            row.append((plan.duration / t_ref, time.perf_counter() - t0))
        print(f"| {key[0]} | {key[1]} | {row[0][0]:.5f} | {row[1][0]:.5f} | {row[0][1]:.1f} | {row[1][1]:.1f} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
