"""Where things are in the repository, for tests that read fixtures or benchmarks."""

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FIXTURES = REPO / "fixtures"
BENCHMARKS = REPO / "benchmarks"
