"""The paper's engine: Zhang, Gao, Li, Yuan (2010), exact, for per-axis jerk limits.

* :mod:`.vls`: the bounds on the parametric jerk and the velocity limit surface
  (section 3.1, eqs. 14-18; section 3.3);
* :mod:`.arcs`: the closed-form bang-bang arcs, on which the control axis moves as a
  cubic in time (section 3.2, eqs. 19-27);
* :mod:`.greedy`: the greedy forward pass, its events (CASS, VLS, knots) and switch
  points, the backward pass and the connection (section 3.4).
"""

from .greedy import plan_exact

__all__ = ["plan_exact"]
