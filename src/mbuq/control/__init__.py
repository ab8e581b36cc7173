"""mbuq.control: computed torque control of nondeterministic robots (SEED-NOTES §5).

A control problem (a problem file with ``[dynamics]``, see
``docs/problem-files.md``) is a fully actuated open chain given by its
energies, a desired trajectory and a computed-torque controller.

- :func:`simulate` — the deterministic closed loop for a batch of parameter sets;
- :func:`error_motion`, :func:`plant_motion` — the exact motion when the
  controller's model is the plant's;
- :func:`propagate` — ``"galerkin"``, ``"nisp"`` or ``"monte-carlo"``
  propagation of the parameters' uncertainty to motion, error and forces.
"""

from .closed_form import error_motion, plant_motion
from .propagate import METHODS, propagate
from .result import CONTROL_LEVELS
from .simulate import SOLVER, ClosedLoop, ClosedLoopModel, simulate

__all__ = [
    "propagate",
    "METHODS",
    "simulate",
    "ClosedLoop",
    "ClosedLoopModel",
    "SOLVER",
    "error_motion",
    "plant_motion",
    "CONTROL_LEVELS",
]
