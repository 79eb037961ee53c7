"""The robust engine (default settings) against the reference optimum, row by row.

The target: T_robust / T_reference <= 1.002 on the benchmark curves
(``benchmarks/curves.py``), with and without V, A and F.  T_reference and its error
estimate are those of docs/results/reference-optimum.md, measured by
``python3 benchmarks/reference_optimum.py`` (direct transcription, IPOPT; independent
of both engines).  A plan may not be faster than the reference beyond its error.
"""

from tests.helpers.repo import BENCHMARKS
import sys

import pytest

sys.path.insert(0, str(BENCHMARKS))

import curves  # noqa: E402
from curves import REFERENCE  # noqa: E402

from jerkpost.planner.limits import PathConstraints  # noqa: E402
from jerkpost.planner.robust.engine import plan_robust  # noqa: E402

from tests.helpers.plans import assert_holds  # noqa: E402

TARGET = 1.002

CASES = {(c.curve.name, c.limits_name): c for c in curves.cases()}


def test_every_reference_row_is_a_benchmark_case():
    assert set(REFERENCE) <= set(CASES)


@pytest.mark.parametrize("key", list(REFERENCE), ids=[f"{k[0]} [{k[1]}]" for k in REFERENCE])
def test_auto_within_target_of_the_reference(key):
    case = CASES[key]
    T_ref, err = REFERENCE[key]
    constraints = case.constraints if case.constraints is not None else PathConstraints()
    plan = plan_robust(case.curve.path, case.limits, constraints)
    assert T_ref - err <= plan.duration <= TARGET * T_ref, plan.notes
    assert_holds(plan, case.limits, constraints, n=20_001)
