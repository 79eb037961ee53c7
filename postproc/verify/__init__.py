"""Checks any timed motion against per-axis limits from its positions alone
(:mod:`.check`)."""
