"""G-code in: the RS274/NGC reader (:mod:`.reader`) and the program model it builds
(:mod:`.program`)."""
