"""The outcome codes of every deterministic solve, shared by solvers and the engine."""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.IntEnum):
    """Per-sample outcome of a deterministic solve (kinematics or closed loop).

    OK
        Solved at all levels.
    NO_CONVERGENCE
        Newton–Raphson used its iteration budget; the residual did get small,
        so more iterations or a better guess may help.
    NO_ASSEMBLY
        Newton–Raphson failed and the constraint residual stayed large: most
        likely the mechanism cannot be assembled (no real solution).
    SINGULAR
        Φ_u is singular (at an iterate or at the solution): a singular
        configuration, where velocities are not determined.
    INVALID_INPUT
        Parameters, driven values or the guess are not finite (e.g. a driven
        expression such as ``asin(2)`` outside its domain), or an output is not finite
        at a solved configuration (e.g. a ratio over a velocity that is zero).
    NON_PHYSICAL
        The parameters describe no physical system: the mass matrix is not
        positive definite along the motion (e.g. a normal mass gone negative).
    BRANCH_LOST
        Continuation along the motion could not follow the assembly branch: even at
        the smallest internal step the solution jumped (a branch change or a winding)
        or Newton–Raphson did not contract.
    """

    OK = 0
    NO_CONVERGENCE = 1
    NO_ASSEMBLY = 2
    SINGULAR = 3
    INVALID_INPUT = 4
    NON_PHYSICAL = 5
    BRANCH_LOST = 6

    @property
    def reason(self) -> str:
        return _REASONS[self]


_REASONS = {
    Status.OK: "ok",
    Status.NO_CONVERGENCE: "Newton-Raphson did not converge within the iteration budget",
    Status.NO_ASSEMBLY: "the mechanism cannot be assembled (no real solution found)",
    Status.SINGULAR: "singular configuration (Phi_u is singular, or det Phi_u changes sign "
                     "along the motion: a singular passage)",
    Status.INVALID_INPUT: "parameters, driven values, guess or an output are not finite (an "
                          "output may be undefined there, e.g. a ratio over a zero velocity, "
                          "or a frame's roll and yaw at gimbal lock)",
    Status.NON_PHYSICAL: "unphysical parameters (the mass matrix is not positive definite, or "
                         "a link's mass or inertia is not physical)",
    Status.BRANCH_LOST: "continuation lost the assembly branch (the solution jumped between "
                        "internal steps: a branch change or a winding)",
}
