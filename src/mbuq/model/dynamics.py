"""Equations of motion of a fully actuated open chain from its energies
(thesis ch. 4; docs/theory.md).

A control problem gives the kinetic energy T(q, q̇; s), the potential energy
V(q; s) and optionally non-conservative generalized forces Q(q, q̇; s)
(friction). With the Lagrangian L = T - V, Lagrange's equations

    d/dt ∂L/∂q̇ - ∂L/∂q = Q + f

(f the generalized driving forces, one per coordinate, conjugate to it) are
put in the form

    M(q; s) q̈ + N(q, q̇; s) = f,

    M = ∂²T/∂q̇∂q̇,    N = (∂/∂q ∂L/∂q̇) q̇ - ∂L/∂q - Q,

which holds because ∂L/∂q̇ depends on time only through q and q̇ (no explicit
t). M must not depend on q̇ (T quadratic in q̇; a term linear in q̇ is fine,
it ends up in N). The derivation is plain symbolic differentiation (sympy),
checked in the tests against ``sympy.physics.mechanics.LagrangesMethod``.

Kernels (see :mod:`mbuq.model.kernels` for the two calling conventions; both
accept numpy batches and polynomial-chaos numbers):

=================  ==================  ==========
kernel             groups              shape
=================  ==================  ==========
``mass``           ``(q, s)``          ``(n, n)``
``bias``           ``(q, qd, s)``      ``(n,)``
``trajectory``     ``(t,)``            ``(3, n)``: rows q_d, q̇_d, q̈_d
=================  ==================  ==========
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import sympy

from .bodies import inertial_matrix, inertial_violations
from .expressions import differentiate, jacobian
from .kernels import Kernel

__all__ = [
    "Dynamics",
    "ControlSpec",
    "DynamicsModel",
    "lagrange_equations",
    "trajectory_matrix",
    "LAWS",
    "CONTROLLER_MODELS",
]

#: Control laws a problem file may name.
LAWS = ("computed-torque",)
#: What the controller's model of the plant is: the true parameters, or their means.
CONTROLLER_MODELS = ("plant", "nominal")


@dataclass(frozen=True)
class Dynamics:
    """The ``[dynamics]`` and ``[trajectory]`` sections of a control problem.

    Attributes
    ----------
    kinetic : sympy.Expr
        T(q, q̇; s) (J), in coordinates, velocity symbols and parameters.
    potential : sympy.Expr
        V(q; s) (J).
    forces : tuple of sympy.Expr
        Non-conservative generalized forces Q_i(q, q̇; s), one per coordinate
        (N for prismatic, N·m for revolute joints); zero where not given.
    velocities : tuple of sympy.Symbol
        The velocity symbols ``<name>_dot``, coordinate order.
    trajectory : tuple of sympy.Expr
        Desired motions q_d,i(t) (rad or m) of the actuated coordinates (control problems;
        empty for a kinematic problem, whose motion is its driven coordinates').
    bodies : tuple of mbuq.model.bodies.Body
        The ``[bodies]`` the energies were derived from (empty when the file gives the
        energies).
    """

    kinetic: sympy.Expr
    potential: sympy.Expr
    forces: tuple
    velocities: tuple
    trajectory: tuple = ()
    bodies: tuple = ()


@dataclass(frozen=True)
class ControlSpec:
    """The ``[control]`` and ``[time]`` sections: a computed-torque controller.

    Attributes
    ----------
    law : str
        ``"computed-torque"``.
    kp, kd, ki : ndarray, shape (n,)
        Diagonal gains of the outer loop w = -K_d ė - K_p e - K_i ∫e
        (1/s², 1/s, 1/s³); ``ki`` is zero without integral action.
    initial_error : ndarray, shape (n,)
        e(0) = q_d(0) - q(0) (rad or m); ė(0) = 0 and ∫e = 0 at the start.
    controller_model : str
        ``"plant"`` (the controller knows the true, uncertain parameters) or
        ``"nominal"`` (it uses their means).
    start, stop : float
        Time interval (s).
    steps : int
        Number of output time points, both ends included.
    """

    law: str
    kp: np.ndarray
    kd: np.ndarray
    ki: np.ndarray
    initial_error: np.ndarray
    controller_model: str
    start: float
    stop: float
    steps: int

    @property
    def integral(self) -> bool:
        """Whether the outer loop has integral action (some ``ki`` non-zero)."""
        return bool(np.any(self.ki != 0.0))

    @property
    def time(self) -> np.ndarray:
        """The output time points (s), shape ``(steps,)``."""
        return np.linspace(self.start, self.stop, self.steps)


def lagrange_equations(kinetic, potential, forces, q, qd):
    """M and N of M(q) q̈ + N(q, q̇) = f from the energies; see the module docstring.

    Parameters
    ----------
    kinetic, potential : sympy.Expr
    forces : sequence of sympy.Expr
        Non-conservative generalized forces, one per coordinate.
    q, qd : sequence of sympy.Symbol
        Coordinates and their velocities.

    Returns
    -------
    (sympy.Matrix, sympy.Matrix)
        M, shape (n, n), and N, shape (n, 1).
    """
    q, qd = list(q), list(qd)
    lagrangian = kinetic - potential
    # differentiate/jacobian: derivatives of abs(...) away from the kink, no Dirac deltas.
    momentum = sympy.Matrix([differentiate(lagrangian, v) for v in qd])
    mass = jacobian(momentum, qd)
    qd_column = sympy.Matrix(qd)
    grad_q = sympy.Matrix([differentiate(lagrangian, c) for c in q])
    bias = jacobian(momentum, q) * qd_column - grad_q - sympy.Matrix(list(forces))
    # expand(): cheap (unlike simplify) and gives cse a flat sum to share terms from; powers
    # of sums stay powers (multinomial=False: an energy with (L0 + x)**100 stays small).
    return mass.applyfunc(_expand), bias.applyfunc(_expand)


def _expand(expr):
    """Products distributed over sums, powers of sums kept (no multinomial expansion)."""
    return sympy.expand(expr, multinomial=False)


def trajectory_matrix(trajectory, t) -> sympy.Matrix:
    """Rows q_d(t), q̇_d(t), q̈_d(t) of desired motions given as expressions of ``t``."""
    velocity = [differentiate(e, t) for e in trajectory]
    return sympy.Matrix([list(trajectory), velocity, [differentiate(e, t) for e in velocity]])


class DynamicsModel:
    """Symbolic M, N of a control problem and their kernels, generated on first use.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem (``problem.dynamics`` is set).

    Attributes
    ----------
    q, qd : list of sympy.Symbol
        Coordinates and the velocity symbols ``<name>_dot``.
    s : list of sympy.Symbol
        Parameters, ``problem.parameter_names`` order.
    t : sympy.Symbol
    mass_matrix : sympy.Matrix, shape (n, n)
    bias_vector : sympy.Matrix, shape (n, 1)
    trajectory_matrix : sympy.Matrix, shape (3, n)
    """

    def __init__(self, problem):
        dyn = problem.dynamics
        sym = problem.symbols
        self.problem = problem
        self.q = [sym[c.name] for c in problem.coordinates]
        self.qd = list(dyn.velocities)
        self.s = [sym[p.name] for p in problem.parameters]
        self.t = sym["t"]
        self.mass_matrix, self.bias_vector = lagrange_equations(
            dyn.kinetic, dyn.potential, dyn.forces, self.q, self.qd)
        self.trajectory_matrix = trajectory_matrix(dyn.trajectory, self.t) \
            if dyn.trajectory else None

    @property
    def velocity_dependent_mass(self) -> list:
        """Velocity symbols that appear in M (should be none: T quadratic in q̇)."""
        return sorted(self.mass_matrix.free_symbols & set(self.qd), key=str)

    @cached_property
    def mass(self) -> Kernel:
        """M(q; s), kernel groups ``(q, s)``, shape ``(n, n)``."""
        return Kernel("mass", self.mass_matrix, [("q", self.q), ("s", self.s)], vector=False)

    @cached_property
    def bias(self) -> Kernel:
        """N(q, q̇; s), kernel groups ``(q, qd, s)``, shape ``(n,)``."""
        return Kernel("bias", self.bias_vector, [("q", self.q), ("qd", self.qd), ("s", self.s)],
                      vector=True)

    @cached_property
    def trajectory(self) -> Kernel:
        """Rows q_d(t), q̇_d(t), q̈_d(t); kernel group ``(t,)``, shape ``(3, n)``."""
        return Kernel("trajectory", self.trajectory_matrix, [("t", self.t)], vector=False)

    def desired(self, times) -> np.ndarray:
        """q_d, q̇_d, q̈_d at ``times`` (s): shape ``(len(times), 3, n)``."""
        times = np.asarray(times, dtype=float)
        return self.trajectory.numpy(times)

    @cached_property
    def inertials(self) -> Kernel:
        """The ``[bodies]``' masses and inertias (:func:`~mbuq.model.bodies.inertial_matrix`),
        kernel group ``(s,)``."""
        bodies = self.problem.dynamics.bodies
        return Kernel("inertials", inertial_matrix(bodies), [("s", self.s)], vector=True)

    def admissible(self, parameters: np.ndarray) -> np.ndarray:
        """Whether each parameter set (rows of ``parameters``) describes a physical
        plant beyond its mass matrix: the bodies' masses and inertias (energies carry no
        more: always), ``(B,)``."""
        parameters = np.atleast_2d(np.asarray(parameters, dtype=float))
        bodies = self.problem.dynamics.bodies
        if not bodies:
            return np.ones(parameters.shape[0], dtype=bool)
        return ~inertial_violations(bodies, self.inertials.numpy(parameters), False)[0]

    def mass_certainly_positive_definite(self, parameters: np.ndarray) -> np.ndarray:
        """Whether M is known positive definite at every q without evaluating it, per
        parameter set: an energy carries no such certificate (all False), ``(B,)``."""
        return np.zeros(np.atleast_2d(parameters).shape[0], dtype=bool)

    def violations(self, parameters: np.ndarray) -> list:
        """What is unphysical in each parameter set beyond the mass matrix: a body's
        negative mass or inertia (:func:`~mbuq.model.bodies.inertial_violations`; nothing
        for energies)."""
        parameters = np.atleast_2d(np.asarray(parameters, dtype=float))
        bodies = self.problem.dynamics.bodies
        if not bodies:
            return [[] for _ in range(parameters.shape[0])]
        return inertial_violations(bodies, self.inertials.numpy(parameters))[1]

    def fixed_violations(self) -> list:
        """What is unphysical whatever the parameters: nothing an energy can say."""
        return []

    def prepare(self) -> None:
        """Generate every kernel now (so that timings exclude code generation)."""
        for kernel in (self.mass, self.bias) + (
                (self.trajectory,) if self.trajectory_matrix is not None else ()):
            kernel.generate()
