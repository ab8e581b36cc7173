"""M(q; s) and N(q, q̇; s) of a robot from its URDF (thesis ch. 4, with the energies
replaced by the rigid-body algorithms; docs/theory.md).

A control problem with a ``[robot]`` section takes its dynamics from the URDF:
the mass matrix by the composite-rigid-body algorithm and the bias forces by
recursive Newton–Euler, both as straight-line programs
(:class:`~mbuq.model.robot_equations.ChainEquations`) in the parameters, so that
the same kernels serve numpy batches (Monte Carlo, NISP) and polynomial-chaos
numbers (the intrusive plant-setting forces). ``[dynamics] forces`` (friction)
enter as for any control problem: N = N_URDF - Q. The interface is
:class:`~mbuq.model.dynamics.DynamicsModel`'s, so the closed loop, its Galerkin
systems and its checks are the same code for both.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np
import sympy

from .dynamics import DynamicsModel, trajectory_matrix
from .kernels import Kernel

__all__ = ["RobotDynamicsModel"]


class RobotDynamicsModel(DynamicsModel):
    """M, N of a robot control problem and their kernels, generated on first use.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem with ``problem.robot`` set.
    """

    def __init__(self, problem):  # noqa: D107 - DynamicsModel's init derives from energies
        dyn = problem.dynamics
        sym = problem.symbols
        self.problem = problem
        self.q = [sym[c.name] for c in problem.coordinates]
        self.qd = list(dyn.velocities)
        self.s = [sym[p.name] for p in problem.parameters]
        self.t = sym["t"]
        self.trajectory_matrix = trajectory_matrix(dyn.trajectory, self.t)
        self.forces = sympy.Matrix(list(dyn.forces))

    @property
    def velocity_dependent_mass(self) -> list:
        """None: the URDF's mass matrix depends on the coordinates only."""
        return []

    @cached_property
    def mass(self) -> Kernel:
        """M(q; s), kernel groups ``(q, s)``, shape ``(n, n)``."""
        return self.problem.robot_kernels.mass

    @cached_property
    def bias(self) -> Kernel:
        """N(q, q̇; s) = N_URDF - Q, kernel groups ``(q, qd, s)``, shape ``(n,)``."""
        if all(f == 0 for f in self.forces):
            return self.problem.robot_kernels.bias
        program = self.problem.robot_kernels.bias_program()
        return Kernel("bias", program.result - self.forces,
                      [("q", self.q), ("qd", self.qd), ("s", self.s)], vector=True,
                      assignments=program.assignments)

    def admissible(self, parameters: np.ndarray) -> np.ndarray:
        """Whether the uncertain inertials are physical for each parameter set, ``(B,)``
        (:meth:`mbuq.model.robot_spec.RobotKernels.violations`)."""
        return self.problem.robot_kernels.admissible(parameters)

    def mass_certainly_positive_definite(self, parameters: np.ndarray) -> np.ndarray:
        """Whether M is positive definite at every q by the bodies' inertias alone, ``(B,)``
        (:meth:`mbuq.model.robot_spec.RobotKernels.mass_certainly_positive_definite`)."""
        return self.problem.robot_kernels.mass_certainly_positive_definite(parameters)

    def violations(self, parameters: np.ndarray) -> list:
        """Per parameter set, what is unphysical in the uncertain inertials."""
        return self.problem.robot_kernels.violations(parameters)

    def fixed_violations(self) -> list:
        """What is unphysical in the URDF's own inertials (links no uncertain quantity
        touches), at the nominal parameters."""
        return self.problem.robot_kernels.urdf_violations(self.problem.nominal_parameters)
