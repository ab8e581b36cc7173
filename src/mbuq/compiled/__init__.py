"""Compiled Monte Carlo kernels, generated from the symbolic model (optional: numba).

:mod:`mbuq.compiled.codegen` writes, from the sympy expressions that
:mod:`mbuq.model.symbolic` derived (never from file text), the source of one
numba function per problem that solves every sample — Newton–Raphson position,
velocity and acceleration — and folds it into streaming moments inside the
compiled loop; :mod:`mbuq.compiled.loader` compiles and caches it;
:mod:`mbuq.compiled.backend` runs blocks of samples through it for
:func:`mbuq.engine.monte_carlo.monte_carlo` (``backend="numba"``).

numba is optional (``pip install 'mbuq[fast]'``); without it the numpy path is used.
"""

from __future__ import annotations

import importlib.util

__all__ = ["available"]


def available() -> bool:
    """Whether numba can be imported (the compiled backend's only extra dependency)."""
    return importlib.util.find_spec("numba") is not None
