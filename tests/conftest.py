"""Shared test configuration.

Hypothesis runs derandomised (a fixed seed per test) so that CI and a developer see
the same examples; set HYPOTHESIS_PROFILE=explore for fresh random examples.
"""

import os

from hypothesis import HealthCheck, settings

settings.register_profile(
    "default",
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile("explore", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))

