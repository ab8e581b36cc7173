"""Uncertainty propagation through a computed-torque closed loop, method chosen by name.

:func:`mbuq.uq.propagate.propagate` hands control problems (files with
``[dynamics]``) to :func:`propagate` here, so ``mbuq run FILE`` and the Python
API treat them like kinematic problems.
"""

from __future__ import annotations

from ..uq.result import PropagationResult

__all__ = ["propagate", "prepare", "METHODS", "DEFAULT_METHOD"]

DEFAULT_METHOD = "galerkin"


def _galerkin(problem, **options):
    from .spectral import galerkin

    return galerkin(problem, **options)


def _nisp(problem, **options):
    from .spectral import nisp

    return nisp(problem, **options)


def _monte_carlo(problem, **options):
    from .monte_carlo import monte_carlo

    return monte_carlo(problem, **options)


METHODS = {"galerkin": _galerkin, "nisp": _nisp, "monte-carlo": _monte_carlo}


def propagate(problem, method: str | None = None, **options) -> PropagationResult:
    """Propagate a control problem's parameter uncertainty to its motion and forces.

    Parameters
    ----------
    problem : mbuq.model.Problem
        A control problem (``problem.is_control``).
    method : str, optional
        ``"galerkin"`` (default), ``"nisp"`` or ``"monte-carlo"``; default: the
        file's ``[analysis] method``.
    **options
        ``order`` (PCE methods; default the file's, else 3), ``controller_model``
        (override the file's), ``motion``, ``solver`` (``solve_ivp`` settings);
        ``nodes``, ``quadrature``, ``level`` for NISP; ``samples``, ``seed``,
        ``chunk`` for Monte Carlo. Options of other methods are ignored.

    Returns
    -------
    PropagationResult
        Levels ``position``, ``velocity``, ``error``, ``force``
        (:mod:`mbuq.control.result`).
    """
    from ..uq.propagate import dispatch

    return dispatch(problem, method, METHODS, prepare, options, kind=" for a control problem")


def prepare(problem) -> None:
    """Derive the equations of motion and generate the kernels now, so that propagation
    timings exclude them (they are cached on the problem)."""
    problem.dynamics_model.prepare()
    problem.kernels.parameters.function
