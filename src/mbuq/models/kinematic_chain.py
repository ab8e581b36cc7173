"""The model of a kinematic chain (closed or open) for the propagation engine.

Solves are the lean batched solver's (:class:`mbuq.kinematics.batch.BatchSolver`:
Newton–Raphson in lockstep over the batch, failures classified by the general
solver); the quantities are the dependent coordinates, the driven coordinates
whose motion depends on a random variable, and the outputs, at the levels
position, velocity and acceleration (outputs in the coordinate velocities have no
acceleration level: :meth:`KinematicChain.settings` names them, and the result leaves
them out). A problem with dynamics (``[bodies]`` or ``[dynamics]``) also reports the
levels ``force`` (the driving force of every driven coordinate) and ``reaction`` (the
multipliers of its constraints), by inverse dynamics along the solved motion
(:mod:`mbuq.dynamics.constrained`). Its intrusive schemes are the stochastic
Galerkin method and the thesis's projected Newton
(:mod:`mbuq.models.kinematic_galerkin`); Monte Carlo can run it through kernels
compiled with numba (:mod:`mbuq.compiled`).
"""

from __future__ import annotations

import weakref
from functools import cached_property
from itertools import product

import numpy as np

from .. import compiled
from ..compiled import backend as compiled_backend
from ..compiled.galerkin import compiled_galerkin
from ..compiled.loader import CompileNotice
from ..compiled.pointwise import scheme_kernels
from ..dynamics.constrained import constrained_inverse_dynamics
from ..engine.model import Model, Solution, register_model
from ..errors import BackendError, MissingDependencyError
from ..kinematics.batch import BatchSolver
from ..kinematics.memory import keep_heap_pad
from ..kinematics.solver import motion_grid
from ..model.options import choose_backend
from ..model.quantities import QuantitySet
from ..status import Status
from .inertials import check_tails, with_violations
from .kinematic_galerkin import (
    COMPILED_FROM,
    NEWTON_KERNELS,
    OUTPUT_KERNELS,
    SCHEME_KERNELS,
    compiled_scheme_applies,
    galerkin_coefficients,
)

__all__ = ["KinematicChain", "KINEMATIC_LEVELS"]

_QUANTITY_SETS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: The numpy solve's cost of one continuation step, and of one point in it (s), measured
#: on the 2-core reference machine (slider-crank, 200 samples: 0.7 ms + 1 µs per point
#: per step); loading a compiled kernel from the cache in a fresh process, numba's
#: import included, takes about LOAD_SECONDS. ``backend="auto"`` solves the nodes
#: compiled when the numpy solve would take longer than that.
STEP_SECONDS = 7e-4
#: Why ``backend="numba"`` runs an open chain on numpy (said in ``extra``, not an error).
OPEN_CHAIN = ("an open chain has no constraints to solve: its quantities are explicit "
              "functions of the parameters, evaluated with numpy")
POINT_STEP_SECONDS = 1e-6
LOAD_SECONDS = 0.6

#: The levels of a kinematic result, in order.
KINEMATIC_LEVELS = ("position", "velocity", "acceleration")
#: Samples per batch for one configuration: measured fastest on a 2-core machine for the
#: four-bar (arrays of 128 KiB stay in the L2 cache; larger batches are ~30 % slower).
BATCH = 2**14
#: Bound on samples × time steps per batch, so a long motion keeps batches within memory
#: (2^19 points: ~40 MB of coordinates for a three-coordinate loop). Over a motion the
#: per-step work of continuation is paid per batch, so batches are larger than for one
#: configuration: on the slider-crank (101 steps) Monte Carlo ran 2.5x faster at 2^19
#: points (5 190 samples) than at 2^16.
BATCH_POINTS = 2**19


#: Supports wider than this (normal tails) are probed at these quantiles.
TAIL = 1e-9


def support_extremes(distributions) -> np.ndarray:
    """Points ``(n_random, P)`` at the extremes of the random variables' supports: the
    means, each variable at both ends of its support with the others at their means,
    and the corners when there are at most 10 variables (unbounded supports end at the
    :data:`TAIL` quantiles)."""
    means = np.array([d.mean for d in distributions], dtype=float)
    ends = []
    for d in distributions:
        low, high = d.support
        low = low if np.isfinite(low) else float(d.ppf(TAIL))
        high = high if np.isfinite(high) else float(d.ppf(1 - TAIL))
        ends.append((low, high))
    points = [means]
    for i, pair in enumerate(ends):
        for value in pair:
            point = means.copy()
            point[i] = value
            points.append(point)
    if 1 < len(ends) <= 10:
        points += [np.array(corner) for corner in product(*ends)]
    return np.array(points).T


@register_model
class KinematicChain(Model):
    """A mechanism given by constraints Φ(q; s) = 0 and outputs Z = Ψ(q; s).

    Parameters
    ----------
    problem : mbuq.model.Problem
        A problem of kind ``"kinematic"`` (a file without ``[dynamics]``).
    """

    kind = "kinematic"
    intrusive = {"galerkin": ("tol", "max_iter", "backend"),
                 "projected-newton": ("tol", "max_iter", "backend")}

    def __init__(self, problem):
        super().__init__(problem)
        self.random_variables = problem.random_variable_names
        self.distributions = problem.distributions
        self.times = problem.time

    @cached_property
    def quantity_set(self) -> QuantitySet:
        # Worked out once per problem (a problem is not changed after loading): it reads
        # the symbolic model's drive expressions.
        found = _QUANTITY_SETS.get(self.problem)
        if found is None:
            found = _QUANTITY_SETS[self.problem] = QuantitySet.of(self.problem)
        return found

    @property
    def quantities(self) -> tuple:
        return self.quantity_set.names

    @property
    def levels(self) -> tuple:
        """:data:`KINEMATIC_LEVELS`, then ``force`` and ``reaction`` with dynamics."""
        return self.quantity_set.levels

    @cached_property
    def solver(self) -> BatchSolver:
        return BatchSolver(self.problem)

    @cached_property
    def steps(self):
        """The continuation's internal grid over the motion, ``(internal, output)``, or
        None without one. Built once from the extremes of the random variables' supports
        (:func:`support_extremes`), so every batch of every method steps alike and a
        sample's result does not depend on the batch it is solved in."""
        if self.times is None:
            return None
        parameters = self.problem.parameter_values(support_extremes(self.distributions).T)
        return motion_grid(self.problem.kernels, parameters, self.times)

    def batch_size(self) -> int:
        return max(64, min(BATCH, BATCH_POINTS // self.n_times))

    def settings(self) -> dict:
        """``{"omitted": {level: [names]}}`` when some output uses coordinate velocities:
        such outputs have no acceleration level, and the result leaves them out there
        (:class:`~mbuq.engine.result.PropagationResult`; the solves hold NaN in their
        place, :class:`~mbuq.model.quantities.QuantitySet`)."""
        omitted = self.quantity_set.omitted
        return {"omitted": {level: list(names) for level, names in omitted.items()}} \
            if omitted else {}

    def prepare(self) -> None:
        self.problem.kernels.generate()
        if self.problem.has_dynamics:  # M and N of the driving forces and reactions
            self.problem.dynamics_model.prepare()
        _ = self.quantity_set, self.steps
        if not self.problem.redundant:  # the lean solver's kernels (square systems only)
            _ = self.solver.staged
        # Chunks then reuse freed memory instead of page-faulting it back.
        keep_heap_pad()

    def solve(self, x) -> Solution:
        x = np.asarray(x, dtype=float)
        size = x.shape[1]
        columns = self.problem.kernels.parameters.function(*x)
        # A failed sample is failed: it is not solved again later in the motion.
        q, qd, qdd, z, zd, zdd, status, _ = self.solver.solve_columns(
            columns, size, self.times, self.steps, restart=False)
        index = self.quantity_set.coordinate_index
        values = {"position": np.concatenate([q[index], z]),
                  "velocity": np.concatenate([qd[index], zd]),
                  "acceleration": np.concatenate([qdd[index], zdd])}
        return self._solution(values, (q, qd, qdd), status, columns, size)

    def node_solver(self, backend, setup, required=True):
        """:meth:`solve_compiled` for ``backend="numba"``, and for ``"auto"`` where the
        numpy solve would take longer than loading the kernel (:data:`LOAD_SECONDS`); else
        None (:meth:`solve`); the kernel is loaded now. Where it cannot be built (numba
        missing, a redundant system, velocity outputs) ``"numba"`` required raises, else
        the numpy solve is used and the reason returned as the note."""
        if backend == "numpy":
            return None, "numpy", None
        if not self.problem.symbolic.u_index:
            return None, "numpy", OPEN_CHAIN if backend == "numba" else None
        if backend == "auto":
            steps = 1 if self.steps is None else self.steps[0].size
            numpy_seconds = steps * (STEP_SECONDS + POINT_STEP_SECONDS * setup.n_nodes)
            if numpy_seconds < LOAD_SECONDS:
                return None, "numpy", (
                    f"auto: solved with numpy (estimated {numpy_seconds:.2g} s, less than "
                    f"the ~{LOAD_SECONDS:g} s a fresh process takes to load compiled code); "
                    "backend='numba' compiles them")
        strict = backend == "numba" and required
        found, name, note = choose_backend(backend if strict else "auto", self._node_kernel)
        return (self.solve_compiled if found else None), name, note

    def _node_kernel(self):
        """The compiled kernel of :meth:`solve_compiled`, loaded (compiling is announced)."""
        if not compiled.available():
            raise MissingDependencyError("numba is not installed (pip install 'mbuq[fast]')")
        if compiled_backend.kernel_loaded(self.problem):
            return compiled_backend.kernel_for(self.problem, self.steps)
        notice = CompileNotice(f"problem {self.problem.name!r} (node solves)")
        try:
            return compiled_backend.kernel_for(self.problem, self.steps)
        finally:
            notice.done()

    def solve_compiled(self, x) -> Solution:
        """:meth:`solve` with the kinematics of every sample solved by the compiled kernel
        (:meth:`CompiledKernel.values <mbuq.compiled.backend.CompiledKernel.values>`): a
        sample it flags (not converged, untrusted continuation step, near a singular
        configuration, a non-finite value) is solved by :meth:`solve`, which classifies
        it, so the statuses are the numpy path's. Forces and reactions are computed
        from the motion as in :meth:`solve`."""
        x = np.asarray(x, dtype=float)
        size = x.shape[1]
        kernel = compiled_backend.kernel_for(self.problem, self.steps)
        found, flagged = kernel.values(x)                         # (3, n_q, n_t, size)
        sm = self.problem.symbolic
        columns = self.problem.kernels.parameters.function(*x)
        parameters = np.empty((size, len(columns)))
        for j, column in enumerate(columns):
            parameters[:, j] = column  # a constant parameter broadcasts
        times = np.zeros(1) if self.times is None else self.times
        drive = self.problem.kernels.drive.numpy(parameters, times[:, None])  # (n_t, B, 3, r)
        n, k = len(sm.q), len(sm.u_index)
        motion = np.empty((3, n, times.size, size))
        motion[:, list(sm.u_index)] = found[:, :k]
        motion[:, list(sm.v_index)] = np.transpose(drive, (2, 3, 0, 1))
        status = np.zeros((times.size, size), dtype=np.int8)
        if flagged.size:
            motion[..., flagged] = np.nan  # undefined there: solved again below
            found[..., flagged] = np.nan
        values = dict(zip(("position", "velocity", "acceleration"), found))
        solution = self._solution(values, tuple(motion), status, columns, size)
        if flagged.size:
            again = self.solve(x[:, flagged])
            for level, array in solution.values.items():
                array[..., flagged] = again.values[level]
            solution.status[..., flagged] = again.status
            solution.state["q"][..., flagged] = again.state["q"]
        return solution

    def _solution(self, values, motion, status, columns, size) -> Solution:
        """The :class:`Solution` of the kinematic ``values`` and the ``motion`` ``(q, qd,
        qdd)`` ``(n, n_t, size)``: with dynamics, the driving forces and reactions, and
        a body's non-physical parameters as the status ``NON_PHYSICAL``."""
        q, qd, qdd = motion
        if self.problem.has_dynamics:
            force, reaction = constrained_inverse_dynamics(self.problem, q, qd, qdd, columns)
            values = self.quantity_set.complete(values, force, reaction)
            # A body's negative mass or inertia describes no mechanism.
            physical = self.problem.dynamics_model.admissible(
                np.stack([np.broadcast_to(c, (size,)) for c in columns], axis=-1)
                if columns else np.zeros((size, 0)))
            status = np.where(physical[None, :], status, Status.NON_PHYSICAL).astype(np.int8)
        return Solution(values, status, {"q": q})

    def check_support(self) -> None:
        """The bodies' masses and inertias stay physical but in the 1e-6 tails
        (:func:`~mbuq.models.inertials.check_tails`)."""
        if self.problem.has_dynamics:
            check_tails(self.problem)

    def describe(self, x) -> list:
        lines = super().describe(x)
        return with_violations(self.problem, x, lines) if self.problem.has_dynamics else lines

    def compiled_kernel(self):
        if not compiled.available():
            raise MissingDependencyError("numba is not installed (pip install 'mbuq[fast]')")
        if self.problem.has_dynamics:
            raise BackendError("the compiled kernel solves kinematics only; the driving "
                               "forces and reactions of a problem with dynamics run on numpy")
        return compiled_backend.kernel_for(self.problem, self.steps)

    def prepare_scheme(self, method, setup, options) -> dict:
        """The scheme's kernels for its ``backend`` option, compiled now (outside the timed
        run; :func:`~mbuq.compiled.pointwise.scheme_kernels`); ``"auto"`` compiles them
        from :data:`~mbuq.models.kinematic_galerkin.COMPILED_FROM` points on."""
        options = dict(options)
        backend = options.pop("backend")
        points = setup.n_nodes * self.n_times
        options["scheme"] = None
        if not self.problem.symbolic.u_index:
            note = OPEN_CHAIN if backend == "numba" else None
            options["kernels"] = (self.problem.kernels, "numpy", note)
            return options
        if backend == "auto" and points < COMPILED_FROM:
            options["kernels"] = (self.problem.kernels, "numpy", (
                f"auto: numpy kernels below {COMPILED_FROM:,} nodes x time steps (here "
                f"{points:,}), where compiled ones would not repay loading them; "
                "backend='numba' compiles them"))
            return options
        # The compiled iteration evaluates Φ, Φ_u, Φ_v and γ itself.
        note = None
        if compiled_scheme_applies(method, setup, len(self.problem.constraints),
                                   len(self.problem.symbolic.u_index)):
            options["scheme"], _, note = choose_backend(backend, lambda: compiled_galerkin(
                self.problem, f"problem {self.problem.name!r} (Galerkin iteration)"))
        iterate = options["scheme"] is not None
        kernels, name, kernels_note = scheme_kernels(
            self.problem, self.problem.kernels, backend,
            OUTPUT_KERNELS if iterate else SCHEME_KERNELS,
            f"problem {self.problem.name!r} (Galerkin kernels)",
            together=() if iterate else (NEWTON_KERNELS,))
        options["kernels"] = (kernels, name, kernels_note or note)
        return options

    def galerkin_coefficients(self, method, setup, screened, *, tol, max_iter, kernels,
                              scheme):
        kernels, backend, note = kernels
        extra = {"backend": backend, **({"backend_note": note} if note else {})}
        if not self.problem.symbolic.u_index:
            # An open chain has no constraints to solve: every quantity is an explicit
            # function of ζ, and both intrusive schemes reduce to its projection.
            return setup.project_solution(screened), {"newton_iterations": 0, **extra}
        q_nodes = np.transpose(screened.state["q"], (2, 1, 0))  # (n_nodes, n_t, n)
        levels, info = galerkin_coefficients(method, self.problem, self.quantity_set, setup,
                                             q_nodes, tol, max_iter, kernels, scheme)
        return levels, {**info, **extra}
