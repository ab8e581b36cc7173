"""mbuq: uncertainty propagation through multibody systems with polynomial chaos.

>>> import mbuq
>>> problem = mbuq.load("examples/fourbar_1d.toml")
>>> result = mbuq.propagate(problem, "galerkin", order=3)
>>> result.levels, result.quantities
(('position', 'velocity', 'acceleration'), ('theta2', 'theta3', 'Cx', 'Cy'))
>>> print(f"{result['velocity']['theta3'].std:.4f} rad/s")   # closed form: 0.1242
0.1242 rad/s

:mod:`mbuq.pce` is the polynomial chaos algebra; :mod:`mbuq.engine` the methods
and the model protocol a new problem kind implements (``docs/architecture.md``).
"""

from . import models  # noqa: F401  (registers the problem kinds with the engine)
from .engine import PropagationResult, QuantityResult, propagate
from .io import load, loads
from .pce import Beta, Empirical, Exponential, Gamma, Normal, Uniform
from .version import __version__

__all__ = ["load", "loads", "propagate", "PropagationResult", "QuantityResult",
           "Uniform", "Normal", "Beta", "Exponential", "Gamma", "Empirical", "__version__"]
