"""mbuq.dynamics: deterministic dynamics of chains, open and closed, batched
over parameter sets (computed torque control: thesis ch. 4; docs/theory.md).

- :func:`simulate` — the closed loop integrated for a batch of parameter sets;
- :func:`plant_motion`, :func:`error_motion` — the exact motion when the
  controller's model is the plant's;
- :func:`inverse_dynamics` — driving forces along a given motion;
- :func:`constrained_inverse_dynamics` — driving forces and constraint reactions of
  any chain, open or closed, along a motion that satisfies its constraints;
- :class:`ReducedDynamics` — a closed chain's dynamics in its actuated coordinates.
"""

from .closed_form import error_motion, plant_motion
from .closed_loop import ClosedLoopMotion, ClosedLoopSystem, simulate
from .constrained import constrained_inverse_dynamics
from .inverse import inverse_dynamics, mass_positive_definite
from .reduced import ReducedDynamics

__all__ = ["simulate", "ClosedLoopMotion", "ClosedLoopSystem", "error_motion", "plant_motion",
           "inverse_dynamics", "mass_positive_definite", "constrained_inverse_dynamics",
           "ReducedDynamics"]
