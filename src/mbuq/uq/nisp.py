"""Non-intrusive polynomial chaos: projection by quadrature (NISP) and regression.

Both run the deterministic batched solver at a set of points in the support
of the random variables and build the expansion of every quantity from the
values found there:

- ``nisp``: Gauss quadrature nodes, then ``r_i = Σ_k w_k f(ζ_k) Λ_i(ζ_k) / c_i²``.
  By default the grid is the one the intrusive methods integrate with
  (:func:`mbuq.uq.spectral.default_grid`: ``2p + 1`` nodes per variable,
  exact to degree ``4p + 1``, or a Smolyak grid for many variables), so
  intrusive and non-intrusive results differ by the method alone. ``nodes=n`` asks for a tensor grid of ``n`` nodes per
  variable instead (``p + 1`` is the classical minimum: integrands
  ``f Λ_i`` exact to degree ``2p + 1``), ``quadrature="smolyak"`` for a
  Smolyak grid of level ``level`` (default ``p``, exact to total degree
  ``2p + 1``);
- ``regression``: ``oversampling × n_terms`` random points (default 3, the
  usual 2–3× rule with margin for random designs), drawn with ``seed``, then
  least squares.
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..pce import Basis
from ..pce.quadrature import Grid
from .spectral import SpectralSetup, check_order, quadrature_grid

__all__ = ["nisp", "regression", "DEFAULT_OVERSAMPLING"]

#: Regression design points per basis term.
DEFAULT_OVERSAMPLING = 3.0


def nisp(problem, *, order: int = 3, quadrature: str = "tensor", nodes=None, level=None,
         truncation: str = "total", q: float | None = None, **unused):
    """Non-intrusive spectral projection; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
    order : int
        Total order of the expansion.
    quadrature : {"tensor", "smolyak"}
        The grid.
    nodes : int, optional
        Tensor grid nodes per variable (default: the intrusive methods' grid,
        ``2 order + 1``).
    level : int, optional
        Smolyak level (default ``order``).
    truncation, q : optional
        Multi-index set of the basis (``"total"``, ``"tensor"``, ``"hyperbolic"``
        with q-norm ``q``); see :class:`mbuq.pce.Basis`.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    order = check_order(order)
    basis = Basis(list(problem.distributions), order, truncation=truncation, q=q)
    grid = quadrature_grid(basis, quadrature, nodes, level)
    return _from_points(problem, basis, grid, "nisp", start, extra={"quadrature": grid.kind})


def regression(problem, *, order: int = 3, oversampling: float = DEFAULT_OVERSAMPLING,
               seed=None, truncation: str = "total", q: float | None = None, **unused):
    """Least-squares polynomial chaos on random design points; see the module docstring.

    Parameters
    ----------
    problem : mbuq.model.Problem
    order : int
        Total order of the expansion.
    oversampling : float
        Design points per basis term (``≥ 1``).
    seed : int, optional
        Seed of the design; drawn (and reported) when omitted.

    Returns
    -------
    PropagationResult
    """
    start = time.perf_counter()
    order = check_order(order)
    if not oversampling >= 1.0:
        raise ValueError(f"oversampling must be >= 1 point per term, got {oversampling!r}")
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % 2**32)
    basis = Basis(list(problem.distributions), order, truncation=truncation, q=q)
    count = math.ceil(oversampling * basis.n_terms)
    germ = basis.sample_germ(count, np.random.default_rng(seed))
    # Placeholder weights: _from_points replaces the quadrature projector by the
    # least-squares pseudo-inverse.
    grid = Grid(germ, np.full(count, 1.0 / count), "random")
    return _from_points(problem, basis, grid, "regression", start, samples=count, seed=seed,
                        extra={"oversampling": oversampling})


def _from_points(problem, basis, grid, method, start, samples=None, seed=None, extra=None):
    setup = SpectralSetup.build(problem, basis.order, grid=grid, basis=basis)
    solution = setup.node_solution()
    if method == "regression":
        # Random design points rarely reach the tails of an unbounded distribution; the
        # Gauss nodes the other PCE methods use do, so the assembly check covers them too.
        SpectralSetup.build(problem, basis.order, basis=basis).node_solution()
        # Columns scaled to unit norm keep the least-squares problem well conditioned.
        scale = np.sqrt(basis.norms)
        scaled = setup.design / scale
        rank = np.linalg.matrix_rank(scaled)
        if rank < basis.n_terms:
            raise ValueError(
                f"regression design of {setup.n_nodes} points has rank {rank} < "
                f"{basis.n_terms} terms; raise the oversampling"
            )
        setup.projector = np.linalg.pinv(scaled) / scale[:, None]
    levels = setup.project_solution(solution)
    wall = time.perf_counter() - start
    return setup.result(method, levels, wall, samples=samples, seed=seed, nodes=setup.n_nodes,
                        extra=extra or {})
