"""What the polynomial chaos methods share: the basis and quadrature of a problem,
the parameters and driven motions at the nodes, the assembly check, and the
conversion of coefficient arrays into a :class:`PropagationResult`."""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np

from ..errors import AssemblyError, ConvergenceError, SingularConfigurationError
from ..kinematics import Status, solve
from ..pce import Basis, PolynomialChaos
from ..pce.projection import projection_operator
from ..pce.quadrature import Grid, smolyak_grid, tensor_grid
from .quantities import QuantitySet
from .result import LEVELS, PropagationResult, QuantityResult

__all__ = ["SpectralSetup", "check_order", "default_grid", "quadrature_grid", "failure_message"]

#: Problems with at most this many bounded random variables also probe the
#: corners of the parameter support for assembly (2^d extra deterministic solves).
MAX_CORNER_VARIABLES = 10
#: Largest tensor grid of the PCE methods before they switch to a Smolyak grid.
MAX_TENSOR_NODES = 20_000


def default_grid(basis: Basis) -> Grid:
    """The quadrature grid of the PCE methods' inner products on ``basis``.

    A tensor Gauss grid with ``2 p_j + 1`` nodes in variable ``j`` (``p_j``
    its highest degree), exact to degree ``4 p_j + 1``; beyond
    ``MAX_TENSOR_NODES`` nodes (many random variables), a Smolyak grid of
    level ``P + 1``, exact to total degree ``2P + 3`` — enough for integrands
    ``Φ Λ_l`` in which Φ is up to cubic in the expansions, at a node count that
    grows polynomially, not exponentially, with the number of variables.
    """
    counts = 2 * basis.max_degrees + 1
    if np.prod(counts.astype(float)) <= MAX_TENSOR_NODES:
        return tensor_grid(basis.distributions, counts)
    return smolyak_grid(basis.distributions, basis.order + 1)


def quadrature_grid(basis: Basis, quadrature: str = "tensor", nodes=None, level=None,
                    default=default_grid) -> Grid:
    """The grid a user asked for by name: ``"tensor"`` with ``nodes`` per variable
    (``None``: ``default(basis)``) or ``"smolyak"`` of ``level`` (default the order)."""
    if quadrature == "tensor" and nodes is None:
        return default(basis)
    if quadrature == "tensor":
        if isinstance(nodes, bool) or int(nodes) != nodes or nodes < 1:
            raise ValueError(f"nodes per variable must be a positive integer, got {nodes!r}")
        return tensor_grid(basis.distributions, int(nodes))
    if quadrature == "smolyak":
        return smolyak_grid(basis.distributions, basis.order if level is None else int(level))
    raise ValueError(f"unknown quadrature {quadrature!r}; expected 'tensor' or 'smolyak'")


def check_order(order) -> int:
    """Validate a PCE order (a non-negative integer)."""
    if isinstance(order, bool) or not isinstance(order, (int, np.integer)) or order < 0:
        raise ValueError(f"PCE order must be a non-negative integer, got {order!r}")
    return int(order)


@dataclass(eq=False)
class SpectralSetup:
    """A problem's basis, a quadrature grid and everything evaluated at its nodes.

    Attributes
    ----------
    basis : Basis
    grid : Grid
        Germ-space nodes and weights.
    design : ndarray, shape (n_nodes, n_terms)
        ``Λ_i`` at the nodes.
    projector : ndarray, shape (n_terms, n_nodes)
        ``P[i, k] = w_k Λ_i(ζ_k) / c_i²``: coefficients of a function from
        its node values, ``c = P @ f``.
    parameters : ndarray, shape (n_nodes, m)
        Parameter values at the nodes (SI units).
    times : ndarray, shape (n_t,)
        Time points (s); ``[0.0]`` for a single configuration.
    drive : ndarray, shape (n_t, n_nodes, 3, r)
        Driven values, velocities, accelerations at the nodes.
    """

    problem: object
    basis: Basis
    grid: Grid
    design: np.ndarray
    projector: np.ndarray
    parameters: np.ndarray
    times: np.ndarray
    drive: np.ndarray
    quantities: QuantitySet

    @classmethod
    def build(cls, problem, order: int, grid: Grid | None = None, basis: Basis | None = None,
              truncation: str = "total", q: float | None = None):
        """Set up ``problem`` at ``order`` on ``grid`` (default: :func:`default_grid`).

        ``truncation`` and ``q`` choose the multi-index set when no ``basis`` is given.
        """
        if not problem.random_variables:
            raise ValueError(
                f"problem {problem.name!r} has no random variables: nothing to propagate"
            )
        order = check_order(order)
        basis = basis or Basis(list(problem.distributions), order, truncation=truncation, q=q)
        if grid is None:
            grid = default_grid(basis)
        design, projector = projection_operator(basis, grid)
        parameters = problem.parameter_values(basis.to_physical(grid.nodes))
        times = problem.time if problem.time is not None else np.array([0.0])
        drive = np.stack([problem.kernels.drive.numpy(parameters, float(t)) for t in times])
        return cls(problem, basis, grid, design, projector, parameters, times, drive,
                   QuantitySet.of(problem))

    @property
    def n_nodes(self) -> int:
        return self.grid.n_nodes

    @property
    def timed(self) -> bool:
        return self.problem.time is not None

    def node_solution(self):
        """Deterministic solves at the nodes, all time steps; raises if any fails.

        Also solves at the corners of the support of the bounded random
        variables, so a mechanism that cannot assemble near the edge of the
        support is reported even when every interior node assembles.

        Returns
        -------
        KinematicsResult
            Arrays of shape ``(n_nodes, n_t, ...)``.
        """
        random = self.basis.to_physical(self.grid.nodes)
        corners = self._corners()
        if corners is not None:
            random = np.vstack([random, corners])
        parameters = self.problem.parameter_values(random)
        parameters[: self.n_nodes] = self.parameters
        solution = solve(self.problem, parameters, time=self.times)
        status = solution.status.reshape(parameters.shape[0], -1)
        failed = np.flatnonzero(np.any(status != Status.OK, axis=1))
        if failed.size:
            n_corners = 0 if corners is None else corners.shape[0]
            points = "design points" if self.grid.kind == "random" else "quadrature nodes"
            at_nodes = int(np.count_nonzero(failed < self.n_nodes))
            where = f"{at_nodes} of the {self.n_nodes} {points}" + (
                f" and {failed.size - at_nodes} of the {n_corners} corners of the support"
                if n_corners else "")
            raise_failure(self.problem, random, status, failed, where,
                          self.times if self.timed else None)
        if corners is None:
            return solution
        return _take(solution, slice(0, self.n_nodes))

    def _corners(self):
        """Corners of the support of the bounded random variables (physical values)."""
        dists = self.basis.distributions
        bounds = []
        for d in dists:
            low, high = d.support
            bounds.append([v for v in (low, high) if np.isfinite(v)] or [d.mean])
        if sum(len(b) > 1 for b in bounds) == 0 or len(dists) > MAX_CORNER_VARIABLES:
            return None
        return np.array(list(product(*bounds)), dtype=float)

    def project_solution(self, solution) -> dict:
        """Coefficients ``{level: (n_terms, n_t, n_quantities)}`` of a node solution."""
        values = self.quantities.from_kinematics(solution)
        n_t = self.times.size
        return {
            level: self.project(array.reshape(self.n_nodes, n_t, -1))
            for level, array in values.items()
        }

    def project(self, node_values: np.ndarray) -> np.ndarray:
        """Coefficients ``(n_terms, ...)`` of node values ``(n_nodes, ...)``."""
        return np.tensordot(self.projector, node_values, axes=(1, 0))

    def at_nodes(self, coefficients: np.ndarray) -> np.ndarray:
        """Node values ``(n_nodes, ...)`` of coefficients ``(n_terms, ...)``."""
        return np.tensordot(self.design, coefficients, axes=(1, 0))

    def result(self, method: str, levels: dict, wall_time_s: float, **fields) -> PropagationResult:
        """A :class:`PropagationResult` from coefficient arrays.

        Parameters
        ----------
        levels : dict
            ``{level: ndarray (n_terms, n_t, n_quantities)}``.
        """
        names = self.problem.random_variable_names
        results = {}
        for level in LEVELS:
            coefficients = levels[level]
            if not self.timed:
                coefficients = coefficients[:, 0]
            expansion = PolynomialChaos(coefficients, self.basis)
            mean, std = expansion.mean, expansion.std
            first, total = expansion.sobol_first(), expansion.sobol_total()
            results[level] = {
                name: QuantityResult(
                    mean=mean[..., j],
                    std=std[..., j],
                    coefficients=coefficients[..., j],
                    sobol_first={v: first[i][..., j] for i, v in enumerate(names)},
                    sobol_total={v: total[i][..., j] for i, v in enumerate(names)},
                )
                for j, name in enumerate(self.quantities.names)
            }
        return PropagationResult(
            problem=self.problem.name,
            method=method,
            order=self.basis.order,
            terms=self.basis.n_terms,
            wall_time_s=wall_time_s,
            results=results,
            random_variables=tuple(names),
            time=self.times if self.timed else None,
            basis=self.basis,
            **fields,
        )


def _take(solution, index):
    from dataclasses import replace

    arrays = {k: getattr(solution, k)[index] for k in
              ("parameters", "q", "qd", "qdd", "z", "zd", "zdd", "status", "iterations")}
    return replace(solution, **arrays)


def failure_message(problem, random, status, failed, limit: int = 3, times=None) -> str:
    """Describe failing samples: the random-variable values, the parameters and why."""
    parameters = problem.parameter_values(random[failed[:limit]])
    random_names = problem.random_variable_names
    lines = []
    for row, values in zip(failed[:limit], parameters):
        bad = np.flatnonzero(status[row] != Status.OK)
        reason = Status(int(status[row, bad[0]])).reason
        shown = [f"{n}={v:.6g}" for n, v in zip(random_names, random[row])]
        shown += [f"{n}={v:.6g}" for n, v in zip(problem.parameter_names, values)
                  if n not in random_names]
        when = f" at t={times[bad[0]]:.6g} s" if times is not None else ""
        lines.append(f"  {', '.join(shown)}{when}: {reason}")
    more = f"\n  ... and {failed.size - limit} more" if failed.size > limit else ""
    return "\n".join(lines) + more


def raise_failure(problem, random, status, failed, where: str, times) -> None:
    """Raise the error matching the first failure, naming random variables and values."""
    first = status[failed[0]]
    code = Status(int(first[first != Status.OK][0]))
    message = (
        f"problem {problem.name!r}: the deterministic solve fails at "
        f"{where}; a polynomial chaos expansion needs the mechanism to work everywhere in "
        f"the support of {list(problem.random_variable_names)}:\n"
        + failure_message(problem, random, status, failed, times=times)
    )
    if code in (Status.NO_ASSEMBLY, Status.INVALID_INPUT):
        raise AssemblyError(message)
    if code == Status.SINGULAR:
        raise SingularConfigurationError(message)
    raise ConvergenceError(message)
