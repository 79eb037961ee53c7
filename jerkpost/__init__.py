"""jerkpost: re-time G-code so that every machine axis stays within its jerk limit.

The library call::

    from pathlib import Path
    from jerkpost import retime, AxisLimits

    job = retime(Path("part.ngc"), AxisLimits(jerk=[500] * 3, acceleration=[1000] * 3))
    job.duration          # planned cycle time (s)

Sub-packages: :mod:`jerkpost.planner` (the feed-rate planning mathematics, which knows
curves and limits only) and :mod:`jerkpost.postproc` (G-code in and out, the curves
fitted to it, the command line).
"""

from importlib.metadata import PackageNotFoundError, version

from .planner.errors import JerkpostError, LimitError, PathError, PlanningError
from .planner.limits import AxisLimits, PathConstraints
from .planner.path import PiecewisePolyPath
from .planner.plan import NoPlan, Plan
from .postproc.api import JobResult, PlanningFailure, retime
from .postproc.errors import GCodeError, InputError

try:
    __version__ = version("jerkpost")
except PackageNotFoundError:  # pragma: no cover - running from an uninstalled tree
    __version__ = "0+unknown"

__all__ = [
    "AxisLimits",
    "GCodeError",
    "InputError",
    "JerkpostError",
    "JobResult",
    "LimitError",
    "NoPlan",
    "PathConstraints",
    "PathError",
    "PiecewisePolyPath",
    "Plan",
    "PlanningError",
    "PlanningFailure",
    "retime",
]
