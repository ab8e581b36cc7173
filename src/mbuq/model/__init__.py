"""mbuq.model: mechanisms from equations — safe expression parsing, the problem
object, symbolic derivation and generated numeric kernels."""

from .kernels import Kernel, KernelSet
from .problem import Coordinate, Equation, Parameter, Problem, RandomVariable, TimeGrid
from .symbolic import SymbolicModel

__all__ = [
    "Problem",
    "Parameter",
    "RandomVariable",
    "Coordinate",
    "Equation",
    "TimeGrid",
    "SymbolicModel",
    "Kernel",
    "KernelSet",
]
