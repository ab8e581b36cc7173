"""mbuq: uncertainty propagation through multibody systems with polynomial chaos."""

from .pce import Beta, Exponential, Gamma, Normal, Uniform

__version__ = "0.1.0"

__all__ = ["Uniform", "Normal", "Beta", "Exponential", "Gamma", "__version__"]
