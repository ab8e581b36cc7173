"""mbuq: uncertainty propagation through multibody systems with polynomial chaos."""

from .io import load
from .pce import Beta, Exponential, Gamma, Normal, Uniform

__version__ = "0.1.0"

__all__ = ["Uniform", "Normal", "Beta", "Exponential", "Gamma", "load", "__version__"]
