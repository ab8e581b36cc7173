"""The intrusive methods (stochastic Galerkin, projected Newton), written once.

The engine builds the basis and the quadrature grid, screens the model at every
node and at probes of the support (its corners, per-variable sweeps and a
space-filling set: :mod:`mbuq.engine.probes`; a Galerkin system over a support where
the model does not exist would return numbers for a mechanism that is not
there), and hands the setup to the model's own scheme
(:meth:`~mbuq.engine.model.Model.galerkin_coefficients`), which returns the
coefficients; the result is built here. Which schemes a model implements, and
their options, are in its ``intrusive`` table; the schemes themselves are in
:mod:`mbuq.models` (kinematic chains: Newton on the block system, or the
thesis's projected Newton; closed loops: PC arithmetic on the exact motion, or
the Galerkin state system).
"""

from __future__ import annotations

import time

from .error_estimate import Estimate, reference_estimate, tail_estimate
from .kinks import kink_warnings
from .spectral import SpectralSetup, basis_of

__all__ = ["intrusive", "intrusive_estimate"]


def intrusive_estimate(setup: SpectralSetup, screened, coefficients: dict) -> Estimate:
    """The error estimate of an intrusive scheme's coefficients: against the quadrature
    moments of the node solves when the screen solved (a kinematic chain), else from the
    coefficients' tail (:mod:`mbuq.engine.error_estimate`)."""
    if screened.values is not None:
        return reference_estimate(coefficients, setup.basis, setup.grid.weights,
                                  screened.values)
    return tail_estimate(coefficients, setup.basis)


def intrusive(method: str):
    """The propagation function of intrusive scheme ``method``."""

    def run(model, *, order, truncation, q, **scheme_options):
        start = time.perf_counter()
        setup = SpectralSetup.build(model, basis_of(model, order, truncation, q))
        prepared = time.perf_counter()
        # Compiled kernels are generated, compiled or loaded here: not propagation time.
        solver, nodes_on, nodes_note = model.node_solver(scheme_options.get("backend", "numpy"),
                                                         setup, required=False)
        scheme_options = model.prepare_scheme(method, setup, scheme_options)
        preparing = time.perf_counter() - prepared
        screened = setup.solve_nodes(screen=True, solver=solver)
        coefficients, extra = model.galerkin_coefficients(method, setup, screened,
                                                          **scheme_options)
        solved = time.perf_counter()
        wall = solved - start - preparing
        estimate = intrusive_estimate(setup, screened, coefficients)
        estimate.info["time_s"] = time.perf_counter() - solved
        warnings = kink_warnings(model, setup, screened)
        result = setup.result(method, coefficients, wall, estimate, samples=None, seed=None,
                              nodes=setup.n_nodes,
                              extra={"quadrature": setup.grid.kind, "backend": "numpy",
                                     "node_solves": nodes_on,
                                     **({"node_solves_note": nodes_note} if nodes_note
                                        else {}), **extra},
                              warnings=warnings)
        result.setup_time_s += preparing  # compiling or loading the compiled kernels
        return result

    run.__name__ = run.__qualname__ = method.replace("-", "_")
    run.__doc__ = (f"The {method} scheme of the model (see :mod:`mbuq.engine.intrusive`): "
                   "order, truncation and q choose the basis; the other options are the "
                   "model's scheme options.")
    return run
