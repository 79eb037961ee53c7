"""Programmed blocks to piecewise C2 curves: sampling (:mod:`.sampling`), corner blends
(:mod:`.corners`), the B-spline fit (:mod:`.fit`) and the segments (:mod:`.toolpath`)."""
