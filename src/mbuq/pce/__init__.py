"""Polynomial chaos: distributions, orthogonal polynomials, bases, quadrature,
projection and intrusive arithmetic. Knows nothing of mechanics."""

# algebra installs the numpy protocol handlers of PolynomialChaos when imported.
from . import algebra, polynomials
from .basis import Basis, as_basis
from .distributions import (
    Beta,
    Distribution,
    Empirical,
    Exponential,
    Gamma,
    Normal,
    Uniform,
    distribution_from_dict,
)
from .expansion import PolynomialChaos
from .inputs import GaussianCopula, InputLaw
from .multi_index import hyperbolic, multi_indices, n_terms_total, tensor, total_order
from .projection import fit, project
from .quadrature import Grid, smolyak_grid, tensor_grid

PCEArray = PolynomialChaos

__all__ = [
    "Distribution",
    "Uniform",
    "Normal",
    "Beta",
    "Exponential",
    "Gamma",
    "Empirical",
    "distribution_from_dict",
    "GaussianCopula",
    "InputLaw",
    "polynomials",
    "Basis",
    "as_basis",
    "total_order",
    "tensor",
    "hyperbolic",
    "multi_indices",
    "n_terms_total",
    "Grid",
    "tensor_grid",
    "smolyak_grid",
    "PolynomialChaos",
    "PCEArray",
    "project",
    "fit",
    "algebra",
]
