"""A mechanism described by equations: parameters, random variables, coordinates,
constraints Φ(q; s) = 0 and outputs Z = Ψ(q; s) (or Ψ(q, q̇; s): velocity outputs).

A :class:`Problem` is built by :func:`mbuq.io.load` from a problem file (or
directly, by code that already holds sympy expressions). It holds symbolic
expressions only; the derived matrices live in :attr:`Problem.symbolic` and
the generated numeric functions in :attr:`Problem.kernels`, both built on
first use and cached.

Random variables and parameters
-------------------------------
The random variables of a problem are, in this order, the germs declared in
``[germs]`` and then the parameters given as distribution tables, each in
declaration order. Every parameter is a function of them:
:meth:`Problem.parameter_values` maps a batch of random-variable values (in
their physical units) to the values of all parameters, in
:attr:`Problem.parameter_names` order. The *nominal* problem puts every random
variable at its mean.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import sympy

from ..pce.distributions import Distribution
from ..pce.inputs import InputLaw
from .dynamics import DynamicsModel
from .kernels import KernelSet
from .robot_dynamics import RobotDynamicsModel
from .robot_spec import RobotKernels
from .symbolic import SymbolicModel

__all__ = ["Problem", "Parameter", "RandomVariable", "Coordinate", "Equation", "TimeGrid"]


@dataclass(frozen=True)
class RandomVariable:
    """One independent random variable of a problem.

    Attributes
    ----------
    name : str
        Name of the germ (from ``[germs]``) or of the parameter (from ``[parameters]``).
    distribution : Distribution
        Its distribution, in physical units.
    section : str
        ``"germs"`` or ``"parameters"``: where it was declared.
    """

    name: str
    distribution: Distribution
    section: str


@dataclass(frozen=True)
class Parameter:
    """A parameter s_j of the mechanism (SI units).

    Attributes
    ----------
    name : str
    kind : str
        ``"number"``, ``"distribution"`` (itself a random variable) or
        ``"expression"`` (a function of germs and other parameters).
    definition : sympy.Expr
        As written in the file (in germs and other parameters).
    value : sympy.Expr
        Resolved: an expression in the random-variable symbols only, the definitions of
        the parameters it uses substituted unevaluated (as written; no number computed,
        shared subexpressions kept). The kernels compute parameters from the
        definitions instead (:attr:`SymbolicModel.parameter_assignments
        <mbuq.model.symbolic.SymbolicModel.parameter_assignments>`).
    distribution : Distribution or None
        For ``kind == "distribution"``.
    """

    name: str
    kind: str
    definition: sympy.Expr
    value: sympy.Expr
    distribution: Distribution | None = None


@dataclass(frozen=True)
class Coordinate:
    """A joint coordinate (rad for revolute joints, m for prismatic ones).

    Driven coordinates have ``value``, ``velocity`` and ``acceleration``
    (expressions of parameters and, over a motion, of the time ``t``).
    Dependent coordinates have ``guess`` (an expression of parameters), the
    starting point of Newton–Raphson that selects the assembly branch.
    """

    name: str
    driven: bool
    value: sympy.Expr | None = None
    velocity: sympy.Expr | None = None
    acceleration: sympy.Expr | None = None
    guess: sympy.Expr | None = None


@dataclass(frozen=True)
class Equation:
    """A named constraint (``expr = 0``) or output (``Z = expr``), with its source text."""

    name: str
    text: str
    expr: sympy.Expr


#: Most time points a file's ``[motion]`` or ``[time]`` grid may ask for. Far above any
#: mechanism's need (the examples use ~200); beyond it arrays of one sample's motion alone
#: would take gigabytes, and the loader refuses the file instead of failing in numpy.
MAX_TIME_STEPS = 1_000_000


@dataclass(frozen=True)
class TimeGrid:
    """The ``[motion]`` time grid: ``steps`` points from ``start`` to ``stop`` (s), ends
    included."""

    start: float
    stop: float
    steps: int

    @property
    def values(self) -> np.ndarray:
        """The time points (s), shape ``(steps,)``."""
        return np.linspace(self.start, self.stop, self.steps)


@dataclass(eq=False)
class Problem:
    """A mechanism in joint coordinates with uncertain parameters.

    Build one with :func:`mbuq.load`. All names are in declaration order.
    """

    name: str
    source: str
    symbols: dict
    parameters: tuple
    random_variables: tuple
    coordinates: tuple
    constraints: tuple
    outputs: tuple
    motion: TimeGrid | None = None
    analysis: dict = field(default_factory=dict)
    description: str = ""
    #: Problems with dynamics (``[bodies]`` or ``[dynamics]`` in the file): energies,
    #: forces and, for control problems, the trajectory
    #: (:class:`~mbuq.model.dynamics.Dynamics`).
    dynamics: object = None
    #: Control problems only: the controller and time grid
    #: (:class:`~mbuq.model.dynamics.ControlSpec`).
    control: object = None
    #: Problems with a ``[robot]`` section: the URDF and its uncertain quantities
    #: (:class:`~mbuq.model.robot_spec.RobotSpec`).
    robot: object = None
    #: Gaussian copulas coupling some random variables (``[correlation]``), a tuple of
    #: :class:`~mbuq.pce.GaussianCopula`; empty: independent random variables.
    correlation: tuple = ()

    # -- names and sizes ------------------------------------------------------
    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def random_variable_names(self) -> tuple[str, ...]:
        return tuple(rv.name for rv in self.random_variables)

    @property
    def distributions(self) -> tuple[Distribution, ...]:
        """Distributions of the random variables, in :attr:`random_variable_names` order."""
        return tuple(rv.distribution for rv in self.random_variables)

    @property
    def inputs(self) -> InputLaw:
        """The joint law of the random variables (:class:`~mbuq.pce.InputLaw`): their
        marginals and the copulas of :attr:`correlation`."""
        return InputLaw(self.random_variable_names, self.distributions, self.correlation)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.coordinates)

    @property
    def driven_names(self) -> tuple[str, ...]:
        """Independent (driven) coordinates v, in declaration order."""
        return tuple(c.name for c in self.coordinates if c.driven)

    @property
    def dependent_names(self) -> tuple[str, ...]:
        """Dependent coordinates u, in declaration order."""
        return tuple(c.name for c in self.coordinates if not c.driven)

    @property
    def constraint_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.constraints)

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.outputs)

    @property
    def dof(self) -> int:
        """Degrees of freedom: the number of driven coordinates (n - n_c, unless some
        constraints are redundant: more equations than dependent coordinates)."""
        return sum(1 for c in self.coordinates if c.driven)

    @property
    def redundant(self) -> int:
        """Constraints beyond the dependent coordinates' number (0 for a square system);
        they are solved in the least-squares sense and must be consistent."""
        return len(self.constraints) - sum(1 for c in self.coordinates if not c.driven)

    @property
    def is_open_chain(self) -> bool:
        """True when there are no constraints (every coordinate driven)."""
        return not self.constraints

    @property
    def time(self) -> np.ndarray | None:
        """The motion's time grid (s), or None for a single configuration."""
        return None if self.motion is None else self.motion.values

    @property
    def is_control(self) -> bool:
        """True for a control problem (the file has ``[control]``)."""
        return self.control is not None

    @property
    def has_dynamics(self) -> bool:
        """True when the problem has masses (``[bodies]``, ``[dynamics]`` or a URDF robot's
        control): a kinematic one then reports driving forces and reactions."""
        return self.dynamics is not None

    @property
    def kind(self) -> str:
        """Which model of :mod:`mbuq.models` propagates it: ``"control"`` (a
        computed-torque closed loop: the file has ``[control]``), ``"robot"`` (the frames
        of a URDF robot along driven joint motions) or ``"kinematic"``."""
        if self.is_control:
            return "control"
        return "kinematic" if self.robot is None else "robot"

    # -- parameters as functions of the random variables ----------------------
    @property
    def nominal_random(self) -> np.ndarray:
        """Random variables at their means (physical units), shape ``(n_random,)``."""
        return np.array([d.mean for d in self.distributions], dtype=float)

    def parameter_values(self, random=None) -> np.ndarray:
        """Values of all parameters (SI units) for given random-variable values.

        Parameters
        ----------
        random : array_like, optional
            Random-variable values in physical units, shape ``(n_random,)`` or
            ``(n, n_random)``, columns in :attr:`random_variable_names` order.
            Default: the nominal values (:attr:`nominal_random`).

        Returns
        -------
        numpy.ndarray
            Shape ``(m,)`` or ``(n, m)``, columns in :attr:`parameter_names` order.
        """
        x = self.nominal_random if random is None else np.asarray(random, dtype=float)
        n_random = len(self.random_variables)
        if x.ndim not in (1, 2) or x.shape[-1] != n_random:
            raise ValueError(
                f"random-variable values must have shape (n_random,) or (n, n_random) with "
                f"n_random = {n_random} ({list(self.random_variable_names)}), got {x.shape}"
            )
        return self.kernels.parameters.numpy(x)

    @property
    def nominal_parameters(self) -> np.ndarray:
        """Parameter values (SI units) with every random variable at its mean, shape ``(m,)``."""
        return self.parameter_values()

    # -- derived models ---------------------------------------------------------
    @cached_property
    def symbolic(self):
        """The derived symbolic matrices (:class:`mbuq.model.symbolic.SymbolicModel`)."""
        return SymbolicModel(self)

    @cached_property
    def kernels(self):
        """The generated numeric kernels (:class:`mbuq.model.kernels.KernelSet`)."""
        return KernelSet(self.symbolic)

    @cached_property
    def dynamics_model(self):
        """M(q; s), N(q, q̇; s) and their kernels (:class:`mbuq.model.dynamics.DynamicsModel`);
        problems with dynamics only (:attr:`has_dynamics`)."""
        if self.dynamics is None:
            raise AttributeError(f"problem {self.name!r} has no [bodies] or [dynamics]")
        return DynamicsModel(self) if self.robot is None else RobotDynamicsModel(self)

    @cached_property
    def robot_kernels(self):
        """The kernels of a robot problem (:class:`mbuq.model.robot_spec.RobotKernels`)."""
        if self.robot is None:
            raise AttributeError(f"problem {self.name!r} has no [robot] section")
        return RobotKernels(self)

    def __getstate__(self):
        # The derived caches (sympy matrices, generated functions) are rebuilt where the
        # problem is unpickled (a Dask worker), not shipped.
        return {k: v for k, v in self.__dict__.items()
                if k not in ("symbolic", "kernels", "dynamics_model", "robot_kernels")}

    def __repr__(self) -> str:
        return (
            f"Problem({self.name!r}, coordinates={list(self.coordinate_names)}, "
            f"constraints={len(self.constraints)}, random={list(self.random_variable_names)})"
        )
