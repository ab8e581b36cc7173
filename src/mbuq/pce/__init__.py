"""Polynomial chaos: distributions, orthogonal polynomials, bases, quadrature,
projection and intrusive arithmetic. Knows nothing of mechanics."""

from .distributions import (
    Beta,
    Distribution,
    Exponential,
    Gamma,
    Normal,
    Uniform,
    distribution_from_dict,
)

__all__ = [
    "Distribution",
    "Uniform",
    "Normal",
    "Beta",
    "Exponential",
    "Gamma",
    "distribution_from_dict",
]
