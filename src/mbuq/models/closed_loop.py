"""The model of a computed-torque closed loop for the propagation engine.

Levels, each keyed by coordinate name, with arrays over the ``[time]`` grid:

==============  =====================================================  =============
level           quantity                                               units
==============  =====================================================  =============
``position``    q(t)                                                   rad or m
``velocity``    q̇(t)                                                   rad/s or m/s
``error``       e(t) = q_d(t) - q(t)                                   rad or m
``force``       f(t), the driving force conjugate to the coordinate    N·m or N
==============  =====================================================  =============

A solve integrates the closed loop of a whole batch of plant parameter sets at
once (:func:`mbuq.dynamics.simulate`); with ``motion="closed-form"`` (plant
setting only) the motion is the exact one, the same for every sample, and only
the inverse dynamics along it is evaluated per sample. Parameter sets whose mass
matrix is not positive definite along the desired motion are reported as
``NON_PHYSICAL`` (never integrated). The intrusive scheme ``galerkin`` is in
:mod:`mbuq.models.closed_loop_galerkin`.

A closed chain (``[constraints]``) is controlled through its actuated coordinates with
its reduced dynamics (:mod:`mbuq.dynamics.reduced`); its quantities are the actuated
coordinates, then the dependent ones and the outputs (their errors measured against the
nominal chain on the desired motion; ``force`` has only the actuated coordinates). Its
motion is always integrated; a sample whose chain does not assemble along the desired
motion, or whose reduced mass matrix is not positive definite there, is not integrated
and keeps the kinematic solver's status (``NON_PHYSICAL`` for the mass matrix).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ..compiled.state_rhs import state_rhs
from ..dynamics import inverse_dynamics, mass_positive_definite, plant_motion, simulate
from ..dynamics.closed_loop import SOLVER, ClosedLoopMotion, ClosedLoopSystem
from ..dynamics.reduced import ReducedDynamics
from ..engine.model import Model, Solution, register_model
from ..errors import OptionError
from ..model.options import choose_backend
from ..status import Status
from .closed_loop_galerkin import galerkin_states, plant_forces_pc
from .inertials import check_tails, with_violations
from .kinematic_chain import KinematicChain

__all__ = ["ComputedTorqueLoop", "CONTROL_LEVELS", "STATE_COMPILED_FROM"]

#: Quadrature nodes from which ``backend="auto"`` compiles the Galerkin state system's
#: right-hand side (:mod:`mbuq.compiled.state_rhs`). Compiled, a call costs ~0.7 µs less
#: per node (SCARA, 625 nodes: 350 ms instead of 808 ms for ~1000 calls), and a fresh
#: process loads it from the cache in ~0.7 s: repaid from about a thousand nodes.
STATE_COMPILED_FROM = 1000

#: The levels of a control result, in order.
CONTROL_LEVELS = ("position", "velocity", "error", "force")


@register_model
class ComputedTorqueLoop(Model):
    """A fully actuated chain under computed torque control, with uncertain parameters.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A problem of kind ``"control"`` (a file with ``[dynamics]``).
    controller_model : {"plant", "nominal"}, optional
        The controller's parameters: the plant's own (uncertain) ones, or their
        nominal values; default: the file's ``[control] controller_model``.
    motion : {"closed-form", "integrate"}, optional
        Where the motion comes from: the closed form of the error equation (plant
        setting only; default of ``galerkin`` there) or integration (of each
        sample, or of the Galerkin state system; the default otherwise).
    solver : dict, optional
        ``solve_ivp`` settings overriding :data:`~mbuq.dynamics.closed_loop.SOLVER`.
    """

    kind = "control"
    options = ("controller_model", "motion", "solver")
    intrusive = {"galerkin": ("backend",)}
    levels = CONTROL_LEVELS

    def __init__(self, problem, controller_model=None, motion=None, solver=None):
        super().__init__(problem)
        self.controller_model = controller_model or problem.control.controller_model
        if motion == "closed-form" and self.controller_model != "plant":
            raise OptionError("motion='closed-form' holds only for controller_model='plant'; "
                              "the nominal controller's motion is random")
        self.closed = bool(problem.constraints)
        if motion == "closed-form" and self.closed:
            raise OptionError("motion='closed-form' is for open chains; a closed chain's "
                              "motion is integrated (motion='integrate')")
        self.motion = motion
        self.solver = {**SOLVER, **(solver or {})}
        self.random_variables = problem.random_variable_names
        self.distributions = problem.distributions
        self.quantities = problem.driven_names + problem.dependent_names + problem.output_names
        self.times = problem.control.time

    def batch_size(self) -> int:
        # The closed loop of a batch is one ODE whose cost per step is nearly independent
        # of the batch up to a few thousand samples; 2000 keeps its state small.
        return 2000

    @property
    def controller(self):
        """The controller's parameters (None: the plant's own)."""
        return None if self.controller_model == "plant" else self.problem.nominal_parameters

    def settings(self) -> dict:
        extra = {"controller_model": self.controller_model,
                 "motion": self.motion or "integrate"}
        extra["solver"] = {k: v for k, v in self.solver.items()
                           if isinstance(v, (str, int, float, bool))}
        others = list(self.quantities[len(self.problem.driven_names):])
        if others:
            # Only the actuators have driving forces.
            extra["omitted"] = {"force": others}
        return extra

    def prepare(self) -> None:
        self.problem.dynamics_model.prepare()
        self.problem.parameter_values()  # the first evaluation generates the kernel
        if self.closed:
            self.desired_chain.prepare()
            # The nominal chain along the desired motion: the reference of the errors of
            # the dependent coordinates and outputs (and the nominal controller's model).
            loop = ClosedLoopSystem(self.problem, self.problem.nominal_parameters)
            _ = loop.desired_dependent(self.times)

    @cached_property
    def desired_chain(self) -> KinematicChain:
        """A closed chain's kinematics along the desired motion of its actuators (the
        problem read as a kinematic one: its statuses screen the samples)."""
        return KinematicChain(self.problem)

    def check_support(self) -> None:
        """The plant's inertials stay physical but in the 1e-6 tails
        (:func:`~mbuq.models.inertials.check_tails`)."""
        check_tails(self.problem)

    def screen(self, x) -> Solution:
        x = np.asarray(x, dtype=float)
        return Solution(None, self._status(self.problem.parameter_values(x.T), x))

    def _status(self, parameters, x) -> np.ndarray:
        """``(n_t, B)`` statuses: NON_PHYSICAL where M(q_d; s) is not positive definite, or
        where the plant is unphysical otherwise (a robot link's inertia: at every time);
        a closed chain's kinematic status along the desired motion where it is not OK."""
        if self.closed:
            return self._closed_status(parameters, x)
        ok = mass_positive_definite(self.problem, parameters)
        ok &= self.problem.dynamics_model.admissible(parameters)[None, :]
        return np.where(ok, Status.OK, Status.NON_PHYSICAL).astype(np.int8)

    def _closed_status(self, parameters, x) -> np.ndarray:
        """The closed chain along the desired motion, per sample: assembled (the kinematic
        solver's status), and its reduced mass matrix positive definite there."""
        solution = self.desired_chain.screen(x)
        status = np.array(solution.status, dtype=np.int8)
        q = np.transpose(solution.state["q"], (2, 1, 0))                     # (B, n_t, n)
        assembled = np.all(np.isfinite(q), axis=(1, 2)) & np.all(status == Status.OK, axis=0)
        if np.any(assembled):
            reduced = ReducedDynamics(self.problem)
            q = q[assembled]
            v, u = q[..., reduced.v_index], q[..., reduced.u_index]
            mass = reduced.reduce(v, np.zeros_like(v), u, parameters[assembled][:, None, :])[0]
            with np.errstate(all="ignore"):
                eig = np.linalg.eigvalsh(np.where(np.isfinite(mass), mass, 0.0))
            good = (eig.min(axis=-1) > 0.0).T                                 # (n_t, B_a)
            part = status[:, assembled]
            part[~good] = Status.NON_PHYSICAL
            status[:, assembled] = part
        # A sample that fails somewhere on the motion is not integrated at all (its values
        # are NaN throughout); its statuses say where it fails first.
        return status

    def describe(self, x) -> list:
        return with_violations(self.problem, x, super().describe(x))

    def solve(self, x) -> Solution:
        problem = self.problem
        x = np.asarray(x, dtype=float)
        parameters = problem.parameter_values(x.T)
        status = self._status(parameters, x)
        good = np.all(status == Status.OK, axis=0)
        shape = (len(self.quantities), self.n_times, x.shape[1])
        values = {level: np.full(shape, np.nan) for level in self.levels}
        if np.any(good):
            if self.motion == "closed-form":
                exact = plant_motion(problem)
                forces = inverse_dynamics(problem, parameters[good], exact)      # (B, n_t, n)
                motion = ClosedLoopMotion(
                    self.times, *(np.broadcast_to(exact[k], forces.shape).copy()
                                  for k in ("q", "qd", "error", "error")), None, forces,
                    dependent=self._outputs_along(exact, parameters[good]))
                levels = {level: np.transpose(v, (2, 1, 0))
                          for level, v in motion.levels().items()}
            else:
                loop = simulate(problem, parameters[good], self.controller, solver=self.solver,
                                strict=False)
                levels = {level: np.transpose(v, (2, 1, 0)) for level, v in loop.levels().items()}
                if loop.lost_at is not None:
                    # A plant driven where its chain does not close: failed from there on.
                    lost = self.times[:, None] >= loop.lost_at[None, :]            # (n_t, B_g)
                    part = status[:, good]
                    part[lost] = np.broadcast_to(loop.lost_status[None, :], lost.shape)[lost]
                    status[:, good] = part
            for level in self.levels:
                values[level][..., good] = levels[level]
        return Solution(values, status)

    def prepare_scheme(self, method, setup, options) -> dict:
        """The Galerkin state system's right-hand side for its ``backend`` option, compiled
        now (:mod:`mbuq.compiled.state_rhs`): an open chain's integrated state system;
        ``"auto"`` compiles from :data:`STATE_COMPILED_FROM` nodes on, ``"numba"`` where
        there is none (a closed chain, the plant setting's closed-form motion) is an
        error."""
        options = dict(options)
        backend = options.pop("backend")
        options["compiled"], options["backend"] = None, ("numpy", None)
        if self.closed or self._motion == "closed-form":
            if backend == "numba":
                if self.closed:
                    raise OptionError("backend='numba': a closed chain's Galerkin state system "
                                      "has no compiled kernels; use backend='numpy' or 'auto'")
                raise OptionError("backend='numba': the closed-form motion has no compiled "
                                  "kernels; motion='integrate' integrates the Galerkin state "
                                  "system, which is compiled, or use backend='numpy' or "
                                  "'auto'")
            return options
        if backend == "auto" and setup.n_nodes < STATE_COMPILED_FROM:
            options["backend"] = ("numpy", (
                f"auto: the state system on numpy below {STATE_COMPILED_FROM} nodes (here "
                f"{setup.n_nodes}), where compiling would not repay loading it; "
                "backend='numba' compiles it"))
            return options
        label = f"problem {self.problem.name!r} (Galerkin state system)"
        found, name, note = choose_backend(backend, lambda: state_rhs(self.problem, label))
        options["compiled"], options["backend"] = found, (name, note)
        return options

    @property
    def _motion(self) -> str:
        return self.motion or ("closed-form" if self.controller_model == "plant"
                               and not self.closed else "integrate")

    def galerkin_coefficients(self, method, setup, screened, *, compiled, backend):
        backend, note = backend
        extra = {"backend": backend, **({"backend_note": note} if note else {})}
        coefficients, info = self._galerkin(setup, compiled)
        return coefficients, {**info, **extra}

    def _galerkin(self, setup, compiled):
        problem = self.problem
        motion = self._motion
        if motion == "closed-form":
            exact = plant_motion(problem)
            coefficients = {level: _deterministic(exact[key], setup.basis.n_terms)
                            for level, key in (("position", "q"), ("velocity", "qd"),
                                               ("error", "error"))}
            coefficients["force"] = plant_forces_pc(problem, setup.basis, exact)
            if problem.outputs:
                # The outputs along the exact motion, projected on the engine's grid.
                at_nodes = self._outputs_along(exact, problem.parameter_values(setup.points.T))
                for level, key in (("position", "z"), ("velocity", "zd"), ("error", "error_z")):
                    projected = np.tensordot(setup.projector, at_nodes[key], axes=(1, 0))
                    coefficients[level] = np.concatenate([coefficients[level], projected], -1)
                blank = np.full(coefficients["force"].shape[:-1] + (len(problem.outputs),),
                                np.nan)
                coefficients["force"] = np.concatenate([coefficients["force"], blank], -1)
            return coefficients, {"motion": motion}
        coefficients, info = galerkin_states(problem, setup, self.controller, self.solver,
                                             compiled)
        return coefficients, {"motion": motion, **info}


    def _outputs_along(self, exact: dict, parameters: np.ndarray) -> dict | None:
        """An open chain's outputs along its exact (plant-setting) motion, per parameter set
        ``(B, m)``: :meth:`~mbuq.dynamics.ClosedLoopSystem.dependent_levels` arrays
        ``(B, n_t, ·)``, or None without outputs."""
        if not self.problem.outputs:
            return None
        shape = (parameters.shape[0],) + exact["q"].shape
        q, qd = np.broadcast_to(exact["q"], shape), np.broadcast_to(exact["qd"], shape)
        none = np.zeros(shape[:-1] + (0,))
        loop = ClosedLoopSystem(self.problem, parameters)
        return loop.dependent_levels(self.times, none, none, q, qd, parameters[:, None, :])


def _deterministic(values: np.ndarray, n_terms: int) -> np.ndarray:
    out = np.zeros((n_terms,) + values.shape)
    out[0] = values
    return out
