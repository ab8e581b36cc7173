"""Non-intrusive polynomial chaos: projection by quadrature (NISP) and regression.

Both solve the model at a set of points in the support of the random variables
(one batched :meth:`~mbuq.engine.model.Model.solve`) and build the expansion of
every quantity from the values found there:

- ``nisp``: Gauss quadrature nodes, then ``r_i = Σ_k w_k f(ζ_k) Λ_i(ζ_k) / c_i²``.
  By default the grid is the one the intrusive methods integrate with
  (:func:`mbuq.engine.spectral.default_grid`: ``2p + 1`` nodes per variable,
  exact to degree ``4p + 1``, or a Smolyak grid for many variables), so
  intrusive and non-intrusive results differ by the method alone. ``nodes=n``
  asks for a tensor grid of ``n`` nodes per variable instead (``p + 1`` is the
  classical minimum: integrands ``f Λ_i`` exact to degree ``2p + 1``),
  ``quadrature="smolyak"`` for a Smolyak grid of level ``level`` (default ``p``,
  exact to total degree ``2p + 1``);
- ``regression``: ``oversampling × n_terms`` random points (default 3, the
  usual 2–3× rule with margin for random designs), drawn with ``seed``, then
  least squares.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import OptionError
from ..pce.quadrature import Grid
from .error_estimate import (
    Estimate,
    combine,
    jackknife_estimate,
    line_sizes,
    quadrature_estimate,
    reference_estimate,
    tail_estimate,
)
from .kinks import kink_warnings
from .spectral import SpectralSetup, basis_of

__all__ = ["nisp", "regression", "nisp_estimate", "regression_estimate", "resolves"]


def _check_resolution(basis, quadrature: str, nodes, level) -> None:
    """Refuse a grid too coarse for the basis: ``n`` Gauss nodes integrate ``f Λ_i`` exactly
    only up to degree ``2n - 1``, so with fewer than ``p + 1`` nodes (a Smolyak level below
    ``p``) the coefficients of degree ``p`` alias and a std can be wrong by orders of
    magnitude, with nothing else to show it."""
    top = int(basis.max_degrees.max(initial=0))
    if quadrature == "tensor" and nodes is not None and int(nodes) < top + 1:
        raise OptionError(f"nodes={nodes} is too few for order {top}: a tensor grid needs at "
                          f"least order + 1 = {top + 1} nodes per variable (its Gauss rules "
                          "are exact to degree 2 nodes - 1; fewer alias the highest terms)")
    if quadrature == "smolyak" and level is not None and int(level) < top:
        raise OptionError(f"level={level} is too low for order {top}: a Smolyak grid needs a "
                          f"level of at least the order ({top}) to resolve the expansion")


def nisp(model, *, order, truncation, q, quadrature, nodes, level, backend="auto"):
    """Non-intrusive spectral projection; see the module docstring.

    Parameters
    ----------
    model : mbuq.engine.Model
    order : int
        Total order of the expansion.
    truncation, q
        Multi-index set of the basis (see :class:`mbuq.pce.Basis`).
    quadrature : {"tensor", "smolyak"}
    nodes : int or None
        Tensor grid nodes per variable (None: the intrusive methods' grid, ``2 order + 1``).
    level : int or None
        Smolyak level (None: ``order``).
    backend : {"numpy", "numba", "auto"}
        How the nodes are solved (:meth:`Model.node_solver
        <mbuq.engine.model.Model.node_solver>`); loading compiled code is not counted in
        the wall time.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    basis = basis_of(model, order, truncation, q, quadrature=quadrature, nodes=nodes,
                     level=level)
    _check_resolution(basis, quadrature, nodes, level)
    setup = SpectralSetup.on(model, basis, quadrature, nodes, level)
    prepared = time.perf_counter()
    solver, nodes_on, note = model.node_solver(backend, setup)
    preparing = time.perf_counter() - prepared
    solution = setup.solve_nodes(solver=solver)
    coefficients = setup.project_solution(solution)
    wall = time.perf_counter() - start - preparing
    # The Smolyak level in force (a user's Smolyak grid: default the order; the default
    # grid's Smolyak fallback, None: order + 1).
    smolyak = (order if level is None else int(level)) if quadrature == "smolyak" else None
    estimate = _timed(nisp_estimate, model, setup, solution, coefficients, smolyak)
    warnings = kink_warnings(model, setup, solution)
    result = setup.result("nisp", coefficients, wall, estimate, samples=None, seed=None,
                          nodes=setup.n_nodes,
                          extra={"quadrature": setup.grid.kind, "backend": nodes_on,
                                 **({"backend_note": note} if note else {})},
                          warnings=warnings)
    result.setup_time_s += preparing  # compiling or loading the compiled node solver
    return result


def nisp_estimate(model, setup, solution, coefficients, level=None):
    """NISP's error estimate: the std against the grid's own quadrature moments when the
    grid resolves more than the basis (else the coefficients' tail), the mean from the
    quadrature's refinement along the centre lines (:mod:`mbuq.engine.error_estimate`)."""
    basis, grid = setup.basis, setup.grid
    if resolves(grid, basis, level):
        std_part = reference_estimate(coefficients, basis, grid.weights, solution.values)
    else:
        std_part = tail_estimate(coefficients, basis)
        std_part.levels = {lv: (np.zeros_like(s), s) for lv, (_, s) in std_part.levels.items()}
    sizes, centre = line_sizes(grid, basis, level)
    mean_part = quadrature_estimate(model, basis, grid, solution.values, sizes, centre)
    return combine(std_part, mean_part)


def resolves(grid, basis, level=None) -> bool:
    """Whether ``grid``'s quadrature moments resolve more than ``basis`` does: a tensor
    grid of at least ``p_j + 2`` nodes in every variable, a Smolyak grid of level at
    least ``P + 1`` (``level`` None: the default grid's, ``P + 1``)."""
    if grid.kind == "tensor":
        return all(np.unique(grid.nodes[:, j]).size >= p + 2
                   for j, p in enumerate(basis.max_degrees))
    if grid.kind == "smolyak":
        return level is None or int(level) >= basis.order + 1
    return False


def _timed(function, *args) -> Estimate:
    """``function(*args)`` with its wall time in the estimate's ``info["time_s"]``."""
    start = time.perf_counter()
    estimate = function(*args)
    estimate.info["time_s"] = time.perf_counter() - start
    return estimate


def regression(model, *, order, truncation, q, oversampling, seed):
    """Least-squares polynomial chaos on random design points; see the module docstring.

    Parameters
    ----------
    model : mbuq.engine.Model
    order : int
    truncation, q
        Multi-index set of the basis.
    oversampling : float
        Design points per basis term (``≥ 1``).
    seed : int or None
        Seed of the design; drawn (and reported) when None.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    if seed is None:
        seed = int(np.random.SeedSequence().entropy)  # reported, so the run can be repeated
    basis = basis_of(model, order, truncation, q)
    count = math.ceil(oversampling * basis.n_terms)
    germ = basis.sample_germ(count, np.random.default_rng(seed))
    # The weights are unused: the projector becomes the least-squares pseudo-inverse.
    setup = SpectralSetup.build(model, basis, Grid(germ, np.full(count, 1.0 / count), "random"))
    solution = setup.solve_nodes()
    # Random design points rarely reach the tails of an unbounded distribution; the
    # Gauss nodes the other PCE methods use do, so the assembly check covers them too.
    # On a kinematic chain the check solves, and its node values are the error
    # estimate's reference.
    gauss_setup = SpectralSetup.build(model, basis)
    gauss, gauss_grid = gauss_setup.solve_nodes(screen=True), gauss_setup.grid
    # Columns scaled to unit norm keep the least-squares problem well conditioned.
    scale = np.sqrt(basis.norms)
    scaled = setup.design / scale
    rank = np.linalg.matrix_rank(scaled)
    if rank < basis.n_terms:
        raise OptionError(f"regression design of {setup.n_nodes} points has rank {rank} < "
                         f"{basis.n_terms} terms; raise the oversampling")
    setup.projector = np.linalg.pinv(scaled) / scale[:, None]
    coefficients = setup.project_solution(solution)
    wall = time.perf_counter() - start
    estimate = _timed(regression_estimate, setup, solution, coefficients, gauss_grid, gauss)
    warnings = kink_warnings(model, setup, solution)
    return setup.result("regression", coefficients, wall, estimate, samples=count, seed=seed,
                        nodes=setup.n_nodes, extra={"oversampling": oversampling},
                        warnings=warnings)


def regression_estimate(setup, solution, coefficients, gauss_grid, gauss):
    """Regression's error estimate: against the quadrature moments of the Gauss nodes
    it checked (when that check solved the model), else the jackknife."""
    if gauss.values is not None:
        return reference_estimate(coefficients, setup.basis, gauss_grid.weights, gauss.values)
    return jackknife_estimate(setup.design, setup.projector, setup.basis, coefficients,
                              solution.values)
