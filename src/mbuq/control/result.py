"""Control results as :class:`~mbuq.uq.result.PropagationResult` objects.

Levels, each keyed by coordinate name, with arrays over the time grid:

==============  =====================================================  =============
level           quantity                                               units
==============  =====================================================  =============
``position``    q(t)                                                   rad or m
``velocity``    q̇(t)                                                   rad/s or m/s
``error``       e(t) = q_d(t) - q(t)                                   rad or m
``force``       f(t), the driving force conjugate to the coordinate    N·m or N
==============  =====================================================  =============
"""

from __future__ import annotations

import numpy as np

from ..pce import PolynomialChaos
from ..uq.result import PropagationResult, QuantityResult

__all__ = ["CONTROL_LEVELS", "pce_result", "moments_result"]

#: The levels of a control result, in order.
CONTROL_LEVELS = ("position", "velocity", "error", "force")


def pce_result(problem, basis, coefficients: dict, method: str, wall_time_s: float,
               **fields) -> PropagationResult:
    """A result from PCE coefficients ``{level: ndarray (n_terms, n_t, n)}``."""
    names = problem.random_variable_names
    results = {}
    for level in CONTROL_LEVELS:
        c = np.asarray(coefficients[level], dtype=float)
        expansion = PolynomialChaos(c, basis)
        mean, std = expansion.mean, expansion.std
        first, total = expansion.sobol_first(), expansion.sobol_total()
        results[level] = {
            name: QuantityResult(
                mean=mean[:, j], std=std[:, j], coefficients=c[:, :, j],
                sobol_first={v: first[i][:, j] for i, v in enumerate(names)},
                sobol_total={v: total[i][:, j] for i, v in enumerate(names)},
            )
            for j, name in enumerate(problem.coordinate_names)
        }
    return PropagationResult(
        problem=problem.name, method=method, order=basis.order, terms=basis.n_terms,
        wall_time_s=wall_time_s, results=results, random_variables=tuple(names),
        time=problem.control.time, basis=basis, **fields,
    )


def moments_result(problem, moments: dict, method: str, wall_time_s: float,
                   **fields) -> PropagationResult:
    """A Monte Carlo result from ``{level: RunningMoments}`` of arrays ``(n_t, n)``."""
    results = {
        level: {
            name: QuantityResult(
                mean=np.asarray(m.mean)[:, j], std=np.asarray(m.std)[:, j],
                stderr_mean=np.asarray(m.stderr_mean)[:, j],
                stderr_std=np.asarray(m.stderr_std)[:, j],
            )
            for j, name in enumerate(problem.coordinate_names)
        }
        for level, m in moments.items()
    }
    return PropagationResult(
        problem=problem.name, method=method, order=None, terms=None,
        wall_time_s=wall_time_s, results=results,
        random_variables=tuple(problem.random_variable_names), time=problem.control.time,
        **fields,
    )
