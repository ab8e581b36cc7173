"""Uncertainty propagation through a kinematic problem, method chosen by name."""

from __future__ import annotations

import time

from .result import PropagationResult

__all__ = ["propagate", "prepare", "dispatch", "METHODS", "DEFAULT_METHOD", "DEFAULT_ORDER"]

DEFAULT_METHOD = "galerkin"
DEFAULT_ORDER = 3


def _propagate_galerkin(problem, **options):
    from .galerkin import galerkin

    return galerkin(problem, **options)


def _propagate_projected_newton(problem, **options):
    from .galerkin import projected_newton

    return projected_newton(problem, **options)


def _propagate_nisp(problem, **options):
    from .nisp import nisp

    return nisp(problem, **options)


def _propagate_regression(problem, **options):
    from .nisp import regression

    return regression(problem, **options)


def _propagate_monte_carlo(problem, **options):
    from .monte_carlo import monte_carlo

    return monte_carlo(problem, **options)


METHODS = {
    "galerkin": _propagate_galerkin,
    "projected-newton": _propagate_projected_newton,
    "nisp": _propagate_nisp,
    "regression": _propagate_regression,
    "monte-carlo": _propagate_monte_carlo,
}


def propagate(problem, method: str | None = None, **options) -> PropagationResult:
    """Propagate the uncertainty of ``problem``'s random variables to its kinematics.

    Parameters
    ----------
    problem : mbuq.model.Problem
        From :func:`mbuq.load`.
    method : str, optional
        One of :data:`METHODS`: ``"galerkin"`` (intrusive stochastic
        Galerkin, default), ``"projected-newton"`` (the thesis's scheme),
        ``"nisp"`` (quadrature projection), ``"regression"`` (least squares),
        ``"monte-carlo"``. Default: the problem file's ``[analysis] method``.
    **options
        Method options: ``order`` for the PCE methods (default: the file's,
        else 3); ``samples``, ``seed``, ``grid``, ``drop_failed`` for Monte
        Carlo; ``quadrature`` and ``nodes`` for NISP; ``oversampling`` and
        ``seed`` for regression. Control problems (``problem.is_control``) go to
        :func:`mbuq.control.propagate`.

    Returns
    -------
    PropagationResult
    """
    if getattr(problem, "is_control", False):  # [dynamics]: a computed-torque closed loop
        from ..control import propagate as propagate_control

        return propagate_control(problem, method, **options)
    return dispatch(problem, method, METHODS, prepare, options)


def dispatch(problem, method, methods: dict, prepare_problem, options: dict,
             kind: str = "") -> PropagationResult:
    """Run ``methods[method]`` (default: the file's, else galerkin) on ``problem``.

    PCE methods get the file's order (else :data:`DEFAULT_ORDER`) when none is given;
    ``prepare_problem`` generates the kernels first, timed as setup, not propagation.
    """
    method = method or problem.analysis.get("method") or DEFAULT_METHOD
    handler = methods.get(method)
    if handler is None:
        raise ValueError(f"unknown method {method!r}{kind}; expected one of {sorted(methods)}")
    if method != "monte-carlo" and options.get("order") is None:
        options["order"] = problem.analysis.get("order", DEFAULT_ORDER)
    start = time.perf_counter()
    prepare_problem(problem)
    prepared = time.perf_counter() - start
    result = handler(problem, **options)
    result.setup_time_s += prepared
    return result


def prepare(problem) -> None:
    """Derive the equations and generate every kernel now, so that propagation
    timings do not include them (they are cached on the problem)."""
    kernels = problem.kernels
    for name in kernels._SPEC:
        getattr(kernels, name).function
